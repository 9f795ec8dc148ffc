"""The planner's ~/markers (visualization_msgs/MarkerArray) for a real plan, built as the node builds
them (no ROS graph): boxes, CM path and vias in the base frame, and a new plan replaces the old one."""

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Quaternion, Vector3
from peakforce_interfaces.msg import ObstacleBox as ObstacleBoxMsg
from visualization_msgs.msg import Marker

from peakforce_ros.robot import RobotModel
from peakforce_ros.scenarios.robot import RobotScenario
from peakforce_ros.ros import requests
from peakforce_ros.ros.markers import plan_markers
from peakforce_ros.ros.planner_node import MARKER_PATH_POINTS, PlannerNode
from peakforce_ros.scenarios.files import load_scenario_file

SCENARIO = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "paper_two_link.yaml"


@pytest.fixture(scope="module")
def planned():
    scenario = RobotScenario(load_scenario_file(SCENARIO), SCENARIO)
    return scenario, scenario.plan()


def node_markers(robot, boxes, result, stamp, frame="base_link"):
    """What PlannerNode.plan publishes on ~/markers for ``result``."""
    node = SimpleNamespace(robot=robot)
    vias = [robot.to_base_frame(v.position) for v in (result.cm_vias or ())]
    return plan_markers(boxes, PlannerNode.cm_path(node, result), vias, frame, stamp).markers


def rviz_display(arrays):
    """The markers RViz shows after receiving ``arrays`` in order (DELETEALL, ADD, DELETE semantics)."""
    shown = {}
    for markers in arrays:
        for marker in markers:
            if marker.action == Marker.DELETEALL:
                shown.clear()
            elif marker.action == Marker.DELETE:
                shown.pop((marker.ns, marker.id), None)
            elif marker.action == Marker.ADD:
                shown[(marker.ns, marker.id)] = marker
    return shown


def point(p):
    return [p.x, p.y, p.z]


def test_markers_of_the_paper_maneuver(planned):
    scenario, result = planned
    robot, box = scenario.robot, scenario.boxes[0]
    markers = node_markers(robot, scenario.boxes, result, Time(sec=7, nanosec=5))
    assert markers[0].action == Marker.DELETEALL
    assert [m.action for m in markers[1:]] == [Marker.ADD] * (len(markers) - 1)
    assert all(m.header.frame_id == "base_link" and (m.header.stamp.sec, m.header.stamp.nanosec) == (7, 5) for m in markers)
    for m in markers[1:]:
        q = m.pose.orientation
        assert math.isclose(q.x**2 + q.y**2 + q.z**2 + q.w**2, 1.0, rel_tol=1e-9)  # RViz rejects zero quaternions
        assert m.color.a > 0.0  # alpha 0 is invisible
        assert (m.lifetime.sec, m.lifetime.nanosec) == (0, 0)  # kept until the next plan replaces it
    keys = [(m.ns, m.id) for m in markers[1:]]
    assert len(set(keys)) == len(keys)

    (cube,) = [m for m in markers if m.ns == "obstacles"]
    assert cube.type == Marker.CUBE and cube.id == 0
    assert point(cube.pose.position) == pytest.approx([7.6, -1.0, 0.0])
    assert [cube.scale.x, cube.scale.y, cube.scale.z] == pytest.approx([2.8, 2.0, 1.0])

    (strip,) = [m for m in markers if m.ns == "cm_path"]
    assert strip.type == Marker.LINE_STRIP and strip.scale.x > 0.0
    path = np.array([point(p) for p in strip.points])
    assert 2 <= len(path) <= MARKER_PATH_POINTS + 1
    np.testing.assert_allclose(path[0], robot.cm_position_3d(result.trajectory.positions[0]), atol=1e-12)
    np.testing.assert_allclose(path[-1], robot.cm_position_3d(result.trajectory.positions[-1]), atol=1e-12)
    np.testing.assert_allclose(path[0, :2], [2.5, -0.2], atol=1e-3)  # the paper's CM start and goal (m)
    np.testing.assert_allclose(path[-1, :2], [3.45, 1.2], atol=1e-3)
    assert np.all(path[:, 2] == 0.0)  # in the arm's plane
    planned_cm = np.array([robot.cm_position_3d(q) for q in result.trajectory.positions])
    distance = np.linalg.norm(path[:, None, :] - planned_cm[None, :, :], axis=2).min(axis=1)
    assert distance.max() < 1e-12  # every point is the CM of a trajectory sample

    spheres = [m for m in markers if m.ns == "cm_vias"]
    assert len(result.cm_vias) >= 1 and len(spheres) == len(result.cm_vias)
    for sphere, via in zip(spheres, result.cm_vias):
        assert sphere.type == Marker.SPHERE and sphere.scale.x > 0.0
        assert point(sphere.pose.position) == pytest.approx([*via.position, 0.0])


def test_box_orientation_and_frame_from_the_request():
    msg = ObstacleBoxMsg(id="tilted")
    msg.pose.position = Point(x=1.0, y=2.0, z=0.5)
    half = math.sqrt(0.5)
    msg.pose.orientation = Quaternion(x=0.0, y=0.0, z=half, w=half)  # 90 degrees about z
    msg.size = Vector3(x=0.3, y=0.2, z=0.1)
    box = requests.obstacle_from_msg(msg, 0, "base_link", RobotModel.paper_two_link())
    path = np.array([[0.0, 0.0, 0.3], [0.1, 0.2, 0.4]])
    markers = plan_markers([box], path, [np.array([0.05, 0.1, 0.35])], "world", Time(sec=1)).markers
    cube = markers[1]
    assert cube.header.frame_id == "world" and cube.type == Marker.CUBE
    q = cube.pose.orientation
    assert [q.x, q.y, q.z, q.w] == pytest.approx([0.0, 0.0, half, half])  # (x, y, z, w), not w first
    assert [cube.scale.x, cube.scale.y, cube.scale.z] == pytest.approx([0.3, 0.2, 0.1])
    strip = [m for m in markers if m.ns == "cm_path"][0]
    np.testing.assert_allclose([point(p) for p in strip.points], path)  # spatial arms keep z
    sphere = [m for m in markers if m.ns == "cm_vias"][0]
    assert point(sphere.pose.position) == pytest.approx([0.05, 0.1, 0.35])


def test_a_new_plan_replaces_the_old_one_in_rviz(planned):
    scenario, result = planned
    robot = scenario.robot
    first = node_markers(robot, scenario.boxes, result, Time(sec=1))
    no_vias = SimpleNamespace(trajectory=result.trajectory, cm_vias=())
    second = node_markers(robot, [], no_vias, Time(sec=2))
    shown = rviz_display([first, second])
    assert set(shown) == {("cm_path", 0)}  # the old box and via spheres are gone
    assert shown[("cm_path", 0)].header.stamp.sec == 2
    again = node_markers(robot, scenario.boxes, result, Time(sec=3))
    shown = rviz_display([first, second, again])
    assert set(shown) == {(m.ns, m.id) for m in first[1:]}  # same namespaces and ids for the same plan
