"""base_frame is a transform in the planner and the checker: boxes, CM vias, gravity, wrench profiles and markers.

The two-link arm on a table (test_robot_frames.table_urdf): root ``world``, ``table`` and
``base_link`` fixed to it, ``base_frame`` = base_link, which is turned 90 degrees about z and
displaced from the root, so a relabelled (untransformed) box, wrench or marker is caught.
"""

import math

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Point, Vector3
from peakforce_interfaces.msg import CMViaConstraint
from peakforce_interfaces.msg import ObstacleBox as ObstacleBoxMsg
from peakforce_interfaces.srv import PlanManeuver
from rclpy.parameter import Parameter

from peakforce_ros.robot import RobotModel, base_wrench
from peakforce_ros.ros import client as paper
from peakforce_ros.ros.checker_node import ReactionChecker
from peakforce_ros.ros.messages import trajectory_from_msg
from peakforce_ros.ros.planner_node import PlannerNode
from test_robot_frames import table_urdf

Response = PlanManeuver.Response


class Recorder:
    """Stands in for a publisher: keeps what is published."""

    def __init__(self):
        self.messages = []

    def publish(self, msg):
        self.messages.append(msg)


@pytest.fixture(scope="module")
def urdf_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("frames") / "two_link_on_table.urdf"
    path.write_text(table_urdf())
    return path


@pytest.fixture(scope="module")
def robot(urdf_path):
    return RobotModel.from_urdf_file(urdf_path)


def started(node_class, urdf_path, *extra):
    context = rclpy.Context()
    rclpy.init(context=context, args=["--ros-args", "-p", f"urdf_path:={urdf_path}", "-p", "base_frame:=base_link", *extra])
    return node_class(context=context), context


@pytest.fixture(scope="module")
def planner(urdf_path):
    node, context = started(PlannerNode, urdf_path)
    node.marker_publisher = Recorder()
    yield node
    node.destroy_node()
    rclpy.try_shutdown(context=context)


@pytest.fixture(scope="module")
def root_planner(urdf_path):
    """A planner whose base_frame is the root (world): the reference for the transformed requests."""
    node, context = started(PlannerNode, urdf_path, "-p", "base_frame:=world")
    node.marker_publisher = Recorder()
    yield node
    node.destroy_node()
    rclpy.try_shutdown(context=context)


def box_msg(frame, center, size=(0.5, 0.5, 0.5), box_id="block"):
    msg = ObstacleBoxMsg(id=box_id)
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = center
    msg.pose.orientation.w = 1.0
    msg.size.x, msg.size.y, msg.size.z = size
    return msg


def request(*boxes):
    plan = paper.paper_request(cm_via=None)
    plan.obstacles = list(boxes)
    return plan


def call(node, plan):
    return node.respond(plan)


# where link1 lies at the paper's start, 2 m from the joint, in base_link coordinates
ON_LINK1 = (2.0 * math.cos(paper.PAPER_Q_START[0]), 2.0 * math.sin(paper.PAPER_Q_START[0]), 0.0)


def test_boxes_are_transformed_from_their_frame(planner):
    assert call(planner, request(box_msg("base_link", ON_LINK1))).error_code == Response.START_IN_COLLISION
    assert call(planner, request(box_msg("", ON_LINK1))).error_code == Response.START_IN_COLLISION  # empty: base_frame
    # the same numbers in the root frame are 2.6 m away from the arm
    assert call(planner, request(box_msg("world", ON_LINK1))).error_code == Response.SUCCESS
    unknown = call(planner, request(box_msg("camera", ON_LINK1)))
    assert unknown.error_code == Response.INVALID_OBSTACLE
    assert "'camera'" in unknown.message and "['world', 'table', 'base_link']" in unknown.message


def test_wrench_profile_and_markers_are_in_base_frame(planner, robot):
    far = box_msg("table", (-3.0, -3.0, 0.0), box_id="far")
    response = call(planner, request(far))
    assert response.error_code == Response.SUCCESS, response.message
    profile = response.base_wrench
    assert profile.header.frame_id == "base_link"
    trajectory = trajectory_from_msg(response.trajectory)
    in_root = base_wrench(robot, trajectory.t, trajectory.positions, trajectory.velocities, trajectory.accelerations)
    expected = in_root.expressed_in(robot.frame_placement("base_link"), "base_link")
    force = np.array([[w.force.x, w.force.y, w.force.z] for w in profile.wrench])
    torque = np.array([[w.torque.x, w.torque.y, w.torque.z] for w in profile.wrench])
    np.testing.assert_allclose(force, expected.force, atol=1e-9)
    np.testing.assert_allclose(torque, expected.torque, atol=1e-9)
    assert np.max(np.abs(torque - in_root.torque)) > 0.1  # the frames differ: a relabelled profile fails here
    markers = planner.marker_publisher.messages[-1].markers
    assert {m.header.frame_id for m in markers} == {"base_link"}
    cube = [m for m in markers if m.ns == "obstacles" or m.type == m.CUBE][0]
    # the table's (-3, -3, 0) is base_link's (-3.5, -3, -0.25): both frames are turned alike
    assert (cube.pose.position.x, cube.pose.position.y, cube.pose.position.z) == pytest.approx((-3.5, -3.0, -0.25))
    path = [m for m in markers if m.type == m.LINE_STRIP][0]
    first = path.points[0]
    start_cm = robot.cm_position_3d(np.array(paper.PAPER_Q_START))
    np.testing.assert_allclose([first.x, first.y, first.z], robot.points_in_frame(start_cm, "base_link"), atol=1e-9)


def test_checker_recomputes_in_the_planned_profile_frame(planner, urdf_path):
    response = call(planner, request())
    assert response.error_code == Response.SUCCESS, response.message
    checker, context = started(ReactionChecker, urdf_path, "-p", "check_executed:=false")
    try:
        checker.measured_publisher = Recorder()
        checker.diagnostics_publisher = Recorder()
        checker._on_trajectory(response.trajectory)
        checker._on_profile(response.base_wrench)
        checker.wait_for_checks()  # the check runs on the checker's worker
        measured = checker.measured_publisher.messages[-1]
        assert measured.header.frame_id == "base_link"
        status = checker.diagnostics_publisher.messages[-1].status[0]
        assert status.level != DiagnosticStatus.ERROR, status.message
        values = {pair.key: float(pair.value) for pair in status.values if pair.key == "profile_max_deviation"}
        assert values["profile_max_deviation"] < 0.05 * response.peak_base_force, status.message
        planned_torque = np.array([[w.torque.z for w in response.base_wrench.wrench]])
        measured_peak_torque = measured.peak_torque
        assert measured_peak_torque == pytest.approx(np.max(np.abs(planned_torque)), rel=0.05)
    finally:
        checker.destroy_node()
        rclpy.try_shutdown(context=context)


def test_base_frame_must_be_fixed_to_the_root(urdf_path):
    from peakforce_ros.errors import InvalidRequestError

    context = rclpy.Context()
    rclpy.init(context=context, args=["--ros-args", "-p", f"urdf_path:={urdf_path}", "-p", "base_frame:=tool"])
    try:
        with pytest.raises(InvalidRequestError, match=r"unknown frame 'tool' .*\['world', 'table', 'base_link'\]"):
            PlannerNode(context=context)
        with pytest.raises(InvalidRequestError, match=r"unknown frame 'tool'"):
            ReactionChecker(context=context)
    finally:
        rclpy.try_shutdown(context=context)


def via_msg(kind, position, direction=(0.0, 0.0, 0.0)):
    return CMViaConstraint(kind=kind, position=Point(x=float(position[0]), y=float(position[1]), z=float(position[2])),
                           direction=Vector3(x=float(direction[0]), y=float(direction[1]), z=float(direction[2])))


def via_request(via):
    plan = paper.paper_request(cm_via=None)
    plan.cm_vias = [via]
    return plan


def via_arrays(msg):
    return np.array([msg.position.x, msg.position.y, msg.position.z]), np.array([msg.direction.x, msg.direction.y, msg.direction.z])


@pytest.mark.parametrize("kind", [CMViaConstraint.EQUALITY, CMViaConstraint.AT_LEAST])
def test_cm_vias_are_transformed_from_base_frame_and_back(planner, root_planner, robot, kind):
    # the paper's via relative to the arm's first joint, which sits at base_link's origin
    in_base = (paper.PAPER_CM_VIA[0], paper.PAPER_CM_VIA[1], 0.0)
    direction_base = (0.0, 1.0, 0.0)
    in_root = robot.points_from_frame(in_base, "base_link")
    direction_root = robot.vectors_from_frame(direction_base, "base_link")  # base_link's y is world -x
    np.testing.assert_allclose(direction_root, [-1.0, 0.0, 0.0], atol=1e-12)
    response = call(planner, via_request(via_msg(kind, in_base, direction_base)))
    reference = call(root_planner, via_request(via_msg(kind, in_root, direction_root)))
    assert response.error_code == Response.SUCCESS, response.message
    assert reference.error_code == Response.SUCCESS, reference.message
    assert response.peak_base_force == pytest.approx(reference.peak_base_force, abs=1e-9)
    assert list(response.via_times) == pytest.approx(list(reference.via_times), abs=1e-9)
    # the response's vias come back in each node's base_frame
    (via,), (reference_via,) = response.cm_vias, reference.cm_vias
    assert via.kind == reference_via.kind == kind
    position, direction = via_arrays(via)
    reference_position, reference_direction = via_arrays(reference_via)
    np.testing.assert_allclose(position, in_base, atol=1e-9)
    np.testing.assert_allclose(reference_position, in_root, atol=1e-9)
    if kind == CMViaConstraint.AT_LEAST:
        np.testing.assert_allclose(direction, direction_base, atol=1e-12)
        np.testing.assert_allclose(reference_direction, direction_root, atol=1e-12)
    # the via marker is in base_link too
    spheres = [m for m in planner.marker_publisher.messages[-1].markers if m.ns == "cm_vias"]
    assert [(m.pose.position.x, m.pose.position.y, m.pose.position.z) for m in spheres] == [pytest.approx(in_base, abs=1e-9)]


class gravity_set:
    """Sets a node's gravity parameter for a block, then back to zero."""

    def __init__(self, node, gravity):
        self.node, self.gravity = node, [float(g) for g in gravity]

    def __enter__(self):
        (result,) = self.node.set_parameters([Parameter("gravity", value=self.gravity)])
        assert result.successful, result.reason

    def __exit__(self, *exc):
        self.node.set_parameters([Parameter("gravity", value=[0.0, 0.0, 0.0])])


GRAVITY_IN_BASE = (0.0, -9.81, 0.0)  # in the arm's plane: base_link's -y, world +x


def test_gravity_is_given_in_base_frame(planner, root_planner, robot):
    in_root = robot.vectors_from_frame(GRAVITY_IN_BASE, "base_link")
    np.testing.assert_allclose(in_root, [9.81, 0.0, 0.0], atol=1e-12)
    plan = request()
    with gravity_set(planner, GRAVITY_IN_BASE):
        response = call(planner, plan)
    with gravity_set(root_planner, in_root):
        reference = call(root_planner, plan)
    with gravity_set(root_planner, GRAVITY_IN_BASE):
        relabelled = call(root_planner, plan)  # the same numbers taken as root-frame gravity
    for answer in (response, reference, relabelled):
        assert answer.error_code == Response.SUCCESS, answer.message
    assert response.peak_base_force == pytest.approx(reference.peak_base_force, abs=1e-9)
    # the direction matters: 0.036 N here, far above the 1e-9 N agreement
    assert abs(relabelled.peak_base_force - reference.peak_base_force) > 0.01


def test_checker_gravity_is_given_in_base_frame(root_planner, robot, urdf_path):
    # planned in the root frame under the root-frame gravity; checked by a base_link checker
    with gravity_set(root_planner, robot.vectors_from_frame(GRAVITY_IN_BASE, "base_link")):
        response = call(root_planner, request())
    assert response.error_code == Response.SUCCESS, response.message
    checker, context = started(ReactionChecker, urdf_path, "-p", "check_executed:=false",
                               "-p", "gravity:=[%r, %r, %r]" % GRAVITY_IN_BASE)
    try:
        checker.measured_publisher = Recorder()
        checker.diagnostics_publisher = Recorder()
        checker._on_trajectory(response.trajectory)
        checker._on_profile(response.base_wrench)
        checker.wait_for_checks()
        status = checker.diagnostics_publisher.messages[-1].status[0]
        values = {pair.key: float(pair.value) for pair in status.values if pair.key == "profile_max_deviation"}
        # gravity taken as root-frame would put the recomputed force 9.81 * sqrt(2) N away
        assert values["profile_max_deviation"] < 0.05 * response.peak_base_force, status.message
        assert checker.measured_publisher.messages[-1].peak_force == pytest.approx(response.peak_base_force, rel=1e-3)
    finally:
        checker.destroy_node()
        rclpy.try_shutdown(context=context)
