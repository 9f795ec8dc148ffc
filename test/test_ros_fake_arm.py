"""The fake arm and the checker as nodes in-process (no other processes): defaults and reception."""

import threading

import numpy as np
import rclpy
from rclpy.qos import ReliabilityPolicy

from peakforce_ros.ros.requests import MAX_TRAJECTORY_POINTS
from peakforce_ros.scenarios.paper import PAPER_Q_START


def in_context(make):
    context = rclpy.Context()
    rclpy.init(context=context)
    return context, make(context=context)


def test_the_fake_arm_starts_at_the_papers_start_without_a_parameter_file():
    from peakforce_ros.ros.fake_arm import FakeArm

    context, arm = in_context(FakeArm)
    try:
        state = arm.controller.state(0.0)
        np.testing.assert_allclose(state.positions, PAPER_Q_START, atol=0.0)
        assert not state.moving
        assert arm.controller_topic == "/joint_trajectory_controller/joint_trajectory"
    finally:
        arm.destroy_node()
        rclpy.try_shutdown(context=context)


def test_the_checker_receives_joint_states_reliably_for_a_whole_maneuver_and_checks_in_a_worker(monkeypatch):
    """The subscription keeps a whole maneuver at 100 Hz, reliably; a slow check does not stop reception."""
    import peakforce_ros.ros.checker_node as checker_node
    from builtin_interfaces.msg import Time
    from peakforce_interfaces.msg import BaseWrenchProfile
    from sensor_msgs.msg import JointState

    started, release, finished = threading.Event(), threading.Event(), threading.Event()

    def slow_check(*args, **kwargs):
        started.set()
        release.wait(5.0)
        finished.set()
        raise RuntimeError("checked")

    monkeypatch.setattr(checker_node, "check_planned", slow_check)
    context, checker = in_context(checker_node.ReactionChecker)
    try:
        (subscription,) = [s for s in checker.subscriptions if s.topic_name == "/joint_states"]
        assert subscription.qos_profile.reliability == ReliabilityPolicy.RELIABLE
        assert subscription.qos_profile.depth >= MAX_TRAJECTORY_POINTS
        from peakforce_ros.control.trajectory_controller import TrajectoryArrays
        from peakforce_ros.ros.messages import trajectory_to_msg

        zeros = np.zeros((2, 2))
        arrays = TrajectoryArrays(["joint1", "joint2"], np.array([0.0, 1.0]), np.array([PAPER_Q_START] * 2), zeros, zeros)
        trajectory = trajectory_to_msg(arrays.joint_names, arrays, Time(sec=1), "base_link")
        checker._on_trajectory(trajectory)
        checker._on_profile(BaseWrenchProfile(header=trajectory.header, plan_id="p1"))
        assert not finished.is_set()  # the callback returned before the check ended
        assert started.wait(5.0)  # the check runs, on the worker ...
        for k in range(100):  # ... while reception goes on
            checker._on_joint_state(JointState(name=["joint1", "joint2"], position=[0.01 * k, 0.0]))
        assert len(checker._joint_states) == 100
    finally:
        release.set()
        checker.destroy_node()
        rclpy.try_shutdown(context=context)
