"""The serialized plan messages (peakforce_ros.ros.serialized) are the messages: rclpy deserialises them into
messages equal, field by field, to the ones peakforce_ros.ros.messages builds from the same arrays; the planner
publishes (and sends to the controller) exactly its response's trajectory and wrench profile."""

import time

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Time
from peakforce_interfaces.msg import BaseWrenchProfile
from peakforce_interfaces.srv import PlanManeuver
from rclpy.serialization import deserialize_message
from trajectory_msgs.msg import JointTrajectory

from peakforce_ros.robot.interpolation import JointTrajectorySamples
from peakforce_ros.robot.wrench import WrenchProfile
from peakforce_ros.ros.client import joint_state, paper_request
from peakforce_ros.ros.messages import trajectory_to_msg, wrench_profile_to_msg
from peakforce_ros.ros.planner_node import PlannerNode
from peakforce_ros.ros.serialized import trajectory_bytes, wrench_profile_bytes
from peakforce_ros.scenarios.paper import PAPER_JOINT_NAMES, PAPER_Q_START


@pytest.mark.parametrize("samples", [0, 1, 2, 3, 4, 7, 502])
@pytest.mark.parametrize("dof", [1, 2, 3, 6, 7])
def test_trajectory_and_profile_bytes_deserialise_to_the_messages_built_from_the_same_arrays(samples, dof):
    rng = np.random.default_rng(100 * samples + dof)
    t = np.sort(rng.uniform(0.0, 20.0, samples))
    trajectory = JointTrajectorySamples(t, *(rng.normal(size=(samples, dof)) for _ in range(3)))
    stamp = Time(sec=int(rng.integers(0, 2**31)), nanosec=int(rng.integers(0, 10**9)))
    for frame in ("", "b", "base_link", "a_frame_of_12"):  # string lengths that move the alignment
        names = [f"{'j' * (index + len(frame) % 3)}{index}" for index in range(dof)]
        expected = trajectory_to_msg(names, trajectory, stamp, frame)
        assert deserialize_message(trajectory_bytes(names, trajectory, stamp, frame), JointTrajectory) == expected
        profile = WrenchProfile(t, rng.normal(size=(samples, 3)), rng.normal(size=(samples, 3)), "profile_frame")
        for frame_id, plan_id in ((None, ""), (frame, "0123456789ab"), (frame, "x")):
            expected = wrench_profile_to_msg(profile, stamp, frame_id, plan_id)
            written = wrench_profile_bytes(profile, stamp, frame_id, plan_id)
            assert deserialize_message(written, BaseWrenchProfile) == expected


@pytest.fixture(scope="module")
def node(in_process_planner):
    return in_process_planner


def test_the_planner_publishes_and_executes_its_responses_own_messages(node, monkeypatch):
    """What goes out on ~/trajectory, ~/base_wrench_profile and the controller topic deserialises to the
    response's trajectory and wrench profile (the command: the trajectory with a zero stamp)."""
    published = {}
    for name in ("trajectory_publisher", "profile_publisher", "controller_publisher"):
        monkeypatch.setattr(getattr(node, name), "publish", lambda msg, name=name: published.setdefault(name, []).append(msg))
    node._on_joint_state(joint_state(PAPER_JOINT_NAMES, PAPER_Q_START))
    response = node.respond(paper_request(execute=True))
    assert response.error_code == PlanManeuver.Response.SUCCESS and response.executed, response.message
    [trajectory], [profile], [command] = (published[name] for name in ("trajectory_publisher", "profile_publisher",
                                                                        "controller_publisher"))
    assert all(isinstance(item, bytes) for item in (trajectory, profile, command))
    assert deserialize_message(trajectory, JointTrajectory) == response.trajectory
    assert deserialize_message(profile, BaseWrenchProfile) == response.base_wrench
    expected = JointTrajectory(joint_names=list(response.trajectory.joint_names), points=response.trajectory.points)
    expected.header.frame_id = response.trajectory.header.frame_id
    assert deserialize_message(command, JointTrajectory) == expected
    assert len(response.trajectory.points) == 502 and len(response.base_wrench.wrench) == 502


def test_the_start_up_check_accepts_this_middleware_and_a_disagreeing_one_makes_the_planner_publish_messages(monkeypatch):
    from peakforce_ros.ros import serialized

    assert serialized.agrees_with_middleware()
    monkeypatch.setattr(serialized, "ENCAPSULATION", b"\x00\x00\x00\x00")  # big-endian CDR: read back wrong
    assert not serialized.agrees_with_middleware()
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = PlannerNode(context=context)
        assert not node.publishes_serialized
        published = []
        monkeypatch.setattr(node.trajectory_publisher, "publish", published.append)
        monkeypatch.setattr(node.profile_publisher, "publish", published.append)
        response, display = node.plan(paper_request(), time.monotonic())
        assert response.error_code == PlanManeuver.Response.SUCCESS
        display()
        assert published == [response.trajectory, response.base_wrench]
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
