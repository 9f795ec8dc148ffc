"""The robot description on the ``/robot_description`` topic, as in ROS 2 Jazzy.

robot_state_publisher publishes the URDF text as std_msgs/String on ``/robot_description``,
reliable and transient local (depth 1), so a node that starts later still receives it. With the
parameter ``robot_description_from_topic`` the planner, the checker and the fake arm take their
robot from there (:func:`wait_for_robot_description`, at start-up, within
``robot_description_timeout``); with ``publish_robot_description`` the fake arm publishes the
URDF of its own robot there the same way (``RobotModel.urdf_text``), so one description
serves every node. The topic is remappable (``-r /robot_description:=/my_robot/robot_description``).
"""

from __future__ import annotations

import time

from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from peakforce_ros.errors import InvalidRequestError

ROBOT_DESCRIPTION_TOPIC = "/robot_description"
#: robot_state_publisher's QoS: a late subscriber still receives the last description.
ROBOT_DESCRIPTION_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def wait_for_robot_description(node, timeout_s: float) -> str:
    """The URDF text of the first message on ``/robot_description``, waited for up to ``timeout_s`` (s).

    Spins ``node`` on an executor of its own for the wait (before the node's own executor runs).
    Raises InvalidRequestError naming the topic and the timeout when none (or an empty one) arrives.
    """
    received = []
    subscription = node.create_subscription(String, ROBOT_DESCRIPTION_TOPIC, lambda msg: received.append(msg.data),
                                            ROBOT_DESCRIPTION_QOS)
    topic = node.resolve_topic_name(ROBOT_DESCRIPTION_TOPIC)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + timeout_s
        while not received and node.context.ok() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=min(0.1, max(deadline - time.monotonic(), 0.0)))
    finally:
        executor.remove_node(node)
        executor.shutdown(timeout_sec=0.0)
        node.destroy_subscription(subscription)
    if not received:
        raise InvalidRequestError(
            f"no robot description arrived on {topic} within robot_description_timeout {timeout_s:g} s "
            "(is robot_state_publisher, or the fake arm with publish_robot_description, running?)"
        )
    if not received[0].strip():
        raise InvalidRequestError(f"the robot description on {topic} is empty")
    return received[0]


def publish_robot_description(node, text: str):
    """Publish ``text`` once on ``/robot_description`` (transient local: it stays for late subscribers)."""
    publisher = node.create_publisher(String, ROBOT_DESCRIPTION_TOPIC, ROBOT_DESCRIPTION_QOS)
    publisher.publish(String(data=text))
    return publisher


def publish_own_robot_description(node, robot=None):
    """With the fake arm's ``publish_robot_description``: publish the URDF of its robot (``robot``, else
    the one its robot parameters choose) and return the publisher to keep; else None. Refused
    together with ``robot_description_from_topic``."""
    if not node.get_parameter("publish_robot_description").value:
        return None
    if node.get_parameter("robot_description_from_topic").value:
        raise InvalidRequestError("publish_robot_description and robot_description_from_topic exclude each other")
    if robot is None:
        from peakforce_ros.ros.parameters import load_robot_from_node

        robot = load_robot_from_node(node)
    return publish_robot_description(node, robot.urdf_text())
