"""sim_arm's F/T-sensor stream and the checker's reception of it, as nodes in-process (no other processes):
the batch topic carries exactly the per-sample topic's samples, the checker records both the same way,
a trajectory starts at its reception time, and a sensor check waits for a lagging stream's record."""

import threading
import time

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Duration
from rclpy.time import Time
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from peakforce_ros.ros import messages


class Recorder:
    """Stands in for a publisher with one subscriber: keeps what is published (each message copied)."""

    def __init__(self):
        self.messages = []

    def get_subscription_count(self):
        return 1

    def publish(self, msg):
        copy = type(msg)()
        for field in msg.get_fields_and_field_types():
            setattr(copy, field, _copied(getattr(msg, field)))
        self.messages.append(copy)


def _copied(value):
    if hasattr(value, "get_fields_and_field_types"):
        copy = type(value)()
        for field in value.get_fields_and_field_types():
            setattr(copy, field, _copied(getattr(value, field)))
        return copy
    if isinstance(value, list):
        return [_copied(v) for v in value]
    return value


def in_context(make, *arguments):
    context = rclpy.Context()
    rclpy.init(context=context, args=["--ros-args", *arguments] if arguments else None)
    return context, make(context=context)


@pytest.fixture
def sim_arm():
    from peakforce_ros.ros.sim_arm import SimArm

    context, arm = in_context(SimArm)
    yield arm
    arm.destroy_node()
    rclpy.try_shutdown(context=context)


def _stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_the_batch_topic_carries_the_per_sample_topics_samples(sim_arm):
    sim_arm.wrench_publisher, sim_arm.wrench_batch_publisher = Recorder(), Recorder()
    for _ in range(3):
        time.sleep(0.03)
        sim_arm._tick()
    singles = sim_arm.wrench_publisher.messages
    batches = sim_arm.wrench_batch_publisher.messages
    assert len(singles) >= 60 and len(batches) == 3
    single_stamps = [_stamp_ns(m.header.stamp) for m in singles]
    assert np.all(np.diff(single_stamps) == 1_000_000)  # every 1 ms step, in order
    batch_stamps, batch_forces = [], []
    for batch in batches:
        assert batch.header.frame_id == sim_arm.robot.base_frame and batch.plan_id == ""
        first = _stamp_ns(batch.header.stamp)
        batch_stamps += [first + offset.sec * 1_000_000_000 + offset.nanosec for offset in batch.time_from_start]
        batch_forces += [[w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z] for w in batch.wrench]
    assert batch_stamps == single_stamps
    single_forces = [[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z,
                      m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z] for m in singles]
    assert batch_forces == single_forces  # the same numbers, bit for bit
    assert {m.header.frame_id for m in singles} == {sim_arm.robot.base_frame}


def test_a_topic_without_subscribers_is_not_filled(sim_arm):
    class Silent(Recorder):
        def get_subscription_count(self):
            return 0

    sim_arm.wrench_publisher, sim_arm.wrench_batch_publisher = Silent(), Recorder()
    time.sleep(0.03)
    sim_arm._tick()
    assert sim_arm.wrench_publisher.messages == [] and len(sim_arm.wrench_batch_publisher.messages) == 1


def test_a_trajectory_starts_at_its_reception_time_not_when_its_callback_runs(sim_arm):
    from rclpy.subscription import Subscription

    (subscription,) = [s for s in sim_arm.subscriptions if s.topic_name == "/joint_trajectory_controller/joint_trajectory"]
    assert subscription._callback_type == Subscription.CallbackType.WithMessageInfo  # rclpy hands it the reception time
    time.sleep(0.4)  # the callback runs 0.4 s after the node started; the message arrived at 0.1 s
    received_ns = sim_arm._start_ns + 100_000_000
    trajectory = JointTrajectory(joint_names=list(sim_arm.robot.joint_names))
    start = sim_arm.controller.state(0.0).positions
    for seconds, offset in ((0, 0.0), (1, 0.001)):
        trajectory.points.append(JointTrajectoryPoint(positions=[float(p) + offset for p in start],
                                                      velocities=[0.0] * len(start), time_from_start=Duration(sec=seconds)))
    sim_arm._on_trajectory(trajectory, {"received_timestamp": received_ns, "source_timestamp": received_ns})
    assert sim_arm.controller._running.start_time == pytest.approx(0.1, abs=1e-9)
    # without a reception time (or one from the future) the callback's time is taken
    sim_arm._on_trajectory(trajectory, {"received_timestamp": 0})
    assert sim_arm.controller._running.start_time >= 0.4


def test_the_checker_records_batches_and_single_samples_alike():
    from geometry_msgs.msg import WrenchStamped
    from peakforce_ros.ros.checker_node import ReactionChecker

    context, checker = in_context(ReactionChecker, "-p", "wrench_batch_topic:=/base_ft_sensor/wrench_batch")
    try:
        assert checker.sensor_topic == "/base_ft_sensor/wrench_batch"
        t = np.arange(10) * 1e-3
        force = np.column_stack([np.sin(t), np.cos(t), t])
        first = Time(seconds=1_797_000_000.5).to_msg()
        batch = messages.wrench_profile_to_msg(messages.WrenchArrays(t, force, 0.1 * force, "base_link", 0.0, 0.0),
                                               first, "base_link")
        checker._on_wrench_batch(batch)
        from_batch = list(checker._wrenches)
        checker._wrenches.clear()
        for k in range(len(t)):
            msg = WrenchStamped()
            msg.header.stamp = Time(nanoseconds=_stamp_ns(first) + k * 1_000_000).to_msg()
            msg.header.frame_id = "base_link"
            msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = (float(v) for v in force[k])
            checker._on_wrench(msg)
        assert from_batch == list(checker._wrenches)
    finally:
        checker.destroy_node()
        rclpy.try_shutdown(context=context)


def test_a_sensor_check_waits_for_a_lagging_stream_and_not_for_a_silent_one(monkeypatch):
    import peakforce_ros.ros.checker_node as checker_node

    monkeypatch.setattr(checker_node, "SENSOR_SILENCE", 0.5)
    context, checker = in_context(checker_node.ReactionChecker, "-p", "wrench_topic:=/base_ft_sensor/wrench")
    try:
        end_ns = 10_000_000_000
        feeding = threading.Event()

        def lagging_stream():  # samples arrive every 0.1 s, stamped 0.1 s apart, reaching end_ns after 1.5 s
            for k in range(16):
                with checker._lock:
                    checker._wrenches.append((end_ns - (15 - k) * 100_000_000, "base_link", 0.0, 0.0, 0.0))
                    checker._last_wrench_arrival = time.monotonic()
                feeding.set()
                time.sleep(0.1)

        feeder = threading.Thread(target=lagging_stream)
        feeder.start()
        assert feeding.wait(5.0)
        began = time.monotonic()
        checker._wait_for_sensor_record(end_ns)
        waited = time.monotonic() - began
        feeder.join()
        assert checker._wrenches[-1][0] == end_ns and waited >= 1.2  # the whole record, however late
        began = time.monotonic()
        checker._wait_for_sensor_record(end_ns + 1)  # nothing more comes: judged as it is after SENSOR_SILENCE
        assert 0.3 <= time.monotonic() - began < 3.0
    finally:
        checker.destroy_node()
        rclpy.try_shutdown(context=context)
