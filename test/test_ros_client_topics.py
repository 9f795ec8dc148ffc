"""PlannerClient's record of the planner's topics: every plan's markers, not only the latest, up to PLAN_HISTORY.

The planner publishes a plan's markers latched (transient local, depth 1) just after it answers, so a
caller that plans twice in a row gets two marker arrays a few milliseconds apart. The client must record
both: a test (or a user) looking for the first plan's markers after the second call must find them.
In-process: a publisher node with the planner's marker QoS and a client, each in its own context.
"""

import time

import rclpy
from builtin_interfaces.msg import Time
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import Marker, MarkerArray

from peakforce_ros.ros.client import PLAN_HISTORY, TOPICS, PlannerClient

BURST = 20


def _marker_array(index):
    marker = Marker(ns="plan", id=index)
    marker.header.stamp = Time(sec=1, nanosec=index)
    return MarkerArray(markers=[marker])


def test_a_burst_of_latched_marker_arrays_is_recorded_whole():
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("marker_burst", context=context)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    publisher = node.create_publisher(MarkerArray, TOPICS["markers"][0], latched)
    client = PlannerClient("marker_burst_client", topics=("markers",))
    try:
        deadline = time.monotonic() + 20.0
        while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert publisher.get_subscription_count() >= 1, "the client's marker subscription never matched"
        # the latched sample a late joiner gets first
        publisher.publish(_marker_array(0))
        assert client.wait_for("markers", lambda m: m.markers[0].header.stamp.nanosec == 0, timeout=20.0) is not None
        for index in range(1, BURST + 1):  # as fast as publish() returns: faster than the client's spin thread
            publisher.publish(_marker_array(index))
        last = client.wait_for("markers", lambda m: m.markers[0].header.stamp.nanosec == BURST, timeout=20.0)
        assert last is not None, "the last marker array of the burst never arrived"
        with client._condition:
            seen = [msg.markers[0].header.stamp.nanosec for _, msg in client.messages["markers"]]
        assert seen[-BURST:] == list(range(1, BURST + 1)), f"marker arrays recorded: {seen}"
        # bounded: the latest PLAN_HISTORY plans' markers are kept (a plan topic's message is thousands of objects)
        for index in range(BURST + 1, BURST + PLAN_HISTORY + 1):
            publisher.publish(_marker_array(index))
        assert client.wait_for("markers", lambda m: m.markers[0].header.stamp.nanosec == BURST + PLAN_HISTORY, timeout=20.0)
        with client._condition:
            seen = [msg.markers[0].header.stamp.nanosec for _, msg in client.messages["markers"]]
        assert seen == list(range(BURST + 1, BURST + PLAN_HISTORY + 1)), f"marker arrays recorded: {seen}"
    finally:
        client.close()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
