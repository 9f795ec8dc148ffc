"""Frames are transforms: boxes in any frame fixed to the robot's root, wrenches and points expressed in such a frame.

The robot: the paper's two-link arm on a table. The URDF root is ``world``; a fixed joint puts a
``table`` link at (1, 2, 0.5) m turned 90 degrees about z, another puts ``base_link`` 0.5 m along the
table's x and 0.25 m up; a ``tool`` link rides on link2 (it moves, so it is not a fixed frame).
"""

import math
import pathlib

import numpy as np
import pinocchio as pin
import pytest

from peakforce_ros.errors import InvalidObstacleError, InvalidRequestError
from peakforce_ros.robot import ObstacleBox, RobotModel
from peakforce_ros.robot.obstacles import CollisionChecker, validate_boxes
from peakforce_ros.robot.wrench import WrenchProfile

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
TABLE_CHAIN = """<link name="world"/>
  <joint name="world_to_table" type="fixed">
    <parent link="world"/><child link="table"/>
    <origin xyz="1 2 0.5" rpy="0 0 1.5707963267948966"/>
  </joint>
  <link name="table"/>
  <joint name="table_to_base" type="fixed">
    <parent link="table"/><child link="base_link"/>
    <origin xyz="0.5 0 0.25" rpy="0 0 0"/>
  </joint>
  <link name="base_link"/>"""
TOOL = """<joint name="tool_mount" type="fixed"><parent link="link2"/><child link="tool"/><origin xyz="4 0 0"/></joint>
  <link name="tool"/>
</robot>"""


def table_urdf() -> str:
    text = (REPO_ROOT / "config" / "urdf" / "two_link.urdf").read_text()
    text = text.replace('<robot name="two_link">', '<robot name="two_link_on_table">')
    text = text.replace('<link name="base_link"/>', TABLE_CHAIN, 1)
    return text.replace("</robot>", TOOL, 1)


@pytest.fixture(scope="module")
def robot():
    return RobotModel.from_urdf_string(table_urdf())


def rotation_z(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_fixed_frames_are_the_links_fixed_to_the_root_with_composed_placements(robot):
    assert robot.base_frame == "world"
    assert robot.fixed_frames == ["world", "table", "base_link"]
    table = robot.frame_placement("table")
    np.testing.assert_allclose(table.translation, [1.0, 2.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(table.rotation, rotation_z(math.pi / 2), atol=1e-12)
    base = robot.frame_placement("base_link")  # 0.5 m along the table's x, which is world's y
    np.testing.assert_allclose(base.translation, [1.0, 2.5, 0.75], atol=1e-12)
    assert robot.frame_placement("") .isIdentity() and robot.frame_placement("world").isIdentity()


def test_unknown_and_moving_frames_are_refused_naming_the_known_ones(robot):
    with pytest.raises(InvalidRequestError, match=r"unknown frame 'camera' \(not a frame of robot 'two_link_on_table'\); "
                                                  r"frames fixed to the root: \['world', 'table', 'base_link'\]"):
        robot.frame_placement("camera")
    with pytest.raises(InvalidRequestError, match=r"unknown frame 'tool' \(a link that moves with the robot's joints\)"):
        robot.frame_placement("tool")
    box = ObstacleBox("shelf", center=(0.0, 0.0, 0.0), size=(1.0, 1.0, 1.0), frame="camera")
    with pytest.raises(InvalidObstacleError, match=r"obstacle box 'shelf': unknown frame 'camera' .*'table', 'base_link'"):
        validate_boxes([box], robot)


def test_a_box_in_the_table_frame_is_transformed_to_the_root(robot):
    quarter = [0.0, 0.0, math.sin(math.pi / 8), math.cos(math.pi / 8)]  # 45 degrees about z
    box = ObstacleBox("crate", center=(1.0, 0.0, 0.0), quaternion=quarter, size=(0.2, 0.4, 0.6), frame="table")
    (root_box,) = validate_boxes([box], robot)
    assert root_box.frame == ""
    np.testing.assert_allclose(root_box.center, [1.0, 3.0, 0.5], atol=1e-12)  # table x is world y
    np.testing.assert_allclose(root_box.placement().rotation, rotation_z(math.pi / 2 + math.pi / 4), atol=1e-12)
    np.testing.assert_allclose(root_box.size, [0.2, 0.4, 0.6])
    # validating again (as plan_maneuver does after the service) changes nothing
    (again,) = validate_boxes([root_box], robot)
    np.testing.assert_allclose(again.center, root_box.center)


def test_collisions_agree_for_the_same_box_given_in_two_frames(robot):
    # at q = 0 link1 lies along base_link's x (world y) from (1, 2.5, 0.75): a box 2 m out along it
    in_base = ObstacleBox("block", center=(2.0, 0.0, 0.0), size=(0.5, 0.5, 0.5), frame="base_link")
    in_world = ObstacleBox("block", center=(1.0, 4.5, 0.75), size=(0.5, 0.5, 0.5), frame="world")
    away = ObstacleBox("block", center=(2.0, 0.0, 0.0), size=(0.5, 0.5, 0.5), frame="world")
    q = np.zeros(2)
    for box, hit in ((in_base, True), (in_world, True), (away, False)):
        checker = CollisionChecker(robot, validate_boxes([box], robot), margin=0.0)
        assert checker.in_collision(q) is hit, box


def test_a_wrench_is_expressed_in_a_fixed_frame(robot):
    force = np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    torque = np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 0.0]])
    profile = WrenchProfile(np.array([0.0, 1.0]), force, torque, robot.base_frame)
    moved = profile.expressed_in(robot.frame_placement("table"), "table")
    assert moved.frame == "table"
    # table axes: x_t = world y, y_t = -world x; torque about the table origin (1, 2, 0.5)
    np.testing.assert_allclose(moved.force, [[0.0, -1.0, 0.0], [2.0, 0.0, 0.0]], atol=1e-12)
    expected = []
    for f, tau in zip(force, torque):
        tau_origin = tau - np.cross([1.0, 2.0, 0.5], f)
        expected.append(rotation_z(math.pi / 2).T @ tau_origin)
    np.testing.assert_allclose(moved.torque, expected, atol=1e-12)
    np.testing.assert_allclose(moved.force_norm, profile.force_norm)
    # and back: the root seen from the table
    back = moved.expressed_in(robot.frame_placement("table").inverse(), "world")
    np.testing.assert_allclose(back.force, force, atol=1e-12)
    np.testing.assert_allclose(back.torque, torque, atol=1e-12)


def test_points_are_expressed_in_a_fixed_frame(robot):
    np.testing.assert_allclose(robot.points_in_frame([[1.0, 3.0, 0.5]], "table"), [[1.0, 0.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(robot.points_in_frame([1.0, 2.5, 0.75], "base_link"), [0.0, 0.0, 0.0], atol=1e-12)


def test_points_and_vectors_come_from_a_fixed_frame_into_the_root(robot):
    np.testing.assert_allclose(robot.points_from_frame([[1.0, 0.0, 0.0]], "table"), [[1.0, 3.0, 0.5]], atol=1e-12)
    np.testing.assert_allclose(robot.points_from_frame([0.0, 0.0, 0.0], "base_link"), [1.0, 2.5, 0.75], atol=1e-12)
    # a vector is rotated only: base_link's x is world y
    np.testing.assert_allclose(robot.vectors_from_frame([1.0, 0.0, 0.0], "base_link"), [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(robot.vectors_in_frame([[0.0, 1.0, 0.0]], "base_link"), [[1.0, 0.0, 0.0]], atol=1e-12)
    points = np.array([[0.3, -1.2, 2.0], [4.0, 0.5, -0.1]])
    for frame in robot.fixed_frames:
        np.testing.assert_allclose(robot.points_in_frame(robot.points_from_frame(points, frame), frame), points, atol=1e-12)
        np.testing.assert_allclose(robot.vectors_in_frame(robot.vectors_from_frame(points, frame), frame), points, atol=1e-12)
