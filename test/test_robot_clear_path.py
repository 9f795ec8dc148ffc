"""clear_joint_path: the straight joint line pushed clear of a box in its way, start and goal kept, inside the limits."""

import numpy as np
import pinocchio as pin
import pytest

from peakforce_ros.robot import CollisionChecker, ObstacleBox, RobotModel
from peakforce_ros.robot.clear_path import clear_joint_path
from peakforce_ros.robot.joint_path import LIMIT_MARGIN, straight_joint_line
from peakforce_ros.robot.obstacles import validate_boxes
from peakforce_ros.robot.retiming import joint_path
from peakforce_ros.robot.sampling import _pieces, path_collision

MARGIN = 0.01
UR5_START = np.array([0.0, -1.2, 1.4, -1.7, -1.57, 0.0])
UR5_GOAL = np.array([1.5, -1.0, 1.0, -1.5, -1.57, 0.0])


@pytest.fixture(scope="module")
def ur5():
    return RobotModel.from_example_robot_data("ur5")


def _wrist_point(robot, q):
    """The origin of the UR5's wrist_1 joint at q (base frame): on the arm, so a box there blocks."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    return np.array(data.oMi[robot.model.getJointId("wrist_1_joint")].translation)


def _blocked_scene(robot, start, goal):
    """A checker with a 12 cm box on the wrist at the middle of the straight joint line."""
    box = ObstacleBox("blocker", tuple(_wrist_point(robot, 0.5 * (start + goal))), size=(0.12, 0.12, 0.12))
    return CollisionChecker(robot, validate_boxes([box], robot), MARGIN)


def _polyline(q, step=0.005):
    """The path along the polyline through the way-points ``q``: a spline through pieces of at most
    ``step`` rad, which hugs it."""
    return joint_path(_pieces(np.asarray(q, dtype=float), step))


def test_the_straight_line_through_a_box_is_pushed_clear(ur5):
    checker = _blocked_scene(ur5, UR5_START, UR5_GOAL)
    line = straight_joint_line(np.linspace(0.0, 1.0, 17), UR5_START, UR5_GOAL)
    assert path_collision(checker, _polyline(line)) is not None  # the old path: through the box
    path = clear_joint_path(ur5, checker, line)
    assert path.clear
    np.testing.assert_array_equal(path.q[0], UR5_START)
    np.testing.assert_array_equal(path.q[-1], UR5_GOAL)
    # the certified check (between samples too) of the polyline and of the spline through the way-points
    assert path_collision(checker, _polyline(path.q)) is None
    assert path_collision(checker, joint_path(path.q)) is None
    # around the box, not far off: the polyline is at most twice the straight line's length
    length = np.linalg.norm(np.diff(path.q, axis=0), axis=1).sum()
    assert length < 2.0 * np.linalg.norm(UR5_GOAL - UR5_START)


def test_the_way_points_keep_the_limit_margin(ur5):
    # the start a little inside the shoulder-lift limit: the way-points keep the margin from it
    start = UR5_START.copy()
    goal = UR5_GOAL.copy()
    start[4] = ur5.lower_limits[4] + 0.5 * LIMIT_MARGIN
    checker = _blocked_scene(ur5, start, goal)
    path = clear_joint_path(ur5, checker, straight_joint_line(np.linspace(0.0, 1.0, 17), start, goal))
    lower = np.minimum(ur5.lower_limits + LIMIT_MARGIN, np.minimum(start, goal))
    upper = np.maximum(ur5.upper_limits - LIMIT_MARGIN, np.maximum(start, goal))
    assert np.all(path.q[1:-1] >= lower - 1e-12) and np.all(path.q[1:-1] <= upper + 1e-12)
    np.testing.assert_array_equal(path.q[0], start)


def test_a_goal_on_a_limit_leaves_the_inner_way_points_inside_the_margin(ur5):
    """The goal on the upper limit of the base joint (as the random scenes clip goals): the inner way-points
    keep the limit margin, or no less than their warm start keeps, not the goal's bound; the spline through
    them stays inside the limits."""
    from peakforce_ros.robot.geometric_path import path_limit_violation
    from peakforce_ros.robot.joint_limits import JointLimits

    start, goal = UR5_START.copy(), UR5_GOAL.copy()
    start[0], goal[0] = ur5.upper_limits[0] - 1.5, ur5.upper_limits[0]
    checker = _blocked_scene(ur5, start, goal)
    line = straight_joint_line(np.linspace(0.0, 1.0, 17), start, goal)
    path = clear_joint_path(ur5, checker, line)
    assert path.clear
    upper = np.maximum(ur5.upper_limits - LIMIT_MARGIN, line[1:-1])
    lower = np.minimum(ur5.lower_limits + LIMIT_MARGIN, line[1:-1])
    assert np.all(path.q[1:-1] <= upper + 1e-12) and np.all(path.q[1:-1] >= lower - 1e-12)
    assert path_limit_violation(joint_path(path.q), JointLimits.from_robot(ur5)) is None


def test_a_clear_straight_line_is_kept_and_the_result_repeats(ur5):
    box = ObstacleBox("far", (2.0, 2.0, 2.0), size=(0.1, 0.1, 0.1))
    checker = CollisionChecker(ur5, validate_boxes([box], ur5), MARGIN)
    line = straight_joint_line(np.linspace(0.0, 1.0, 9), UR5_START, UR5_GOAL)
    path = clear_joint_path(ur5, checker, line)
    assert path.clear
    np.testing.assert_allclose(path.q, line, atol=1e-6)  # already the shortest path: no step
    blocked = _blocked_scene(ur5, UR5_START, UR5_GOAL)
    first = clear_joint_path(ur5, blocked, line)
    again = clear_joint_path(ur5, blocked, line)
    np.testing.assert_array_equal(first.q, again.q)


def _ur5_box_scene(robot, index):
    """Scene ``index`` of peakforce-bench-random's UR5 1-3 box row (seed 1)."""
    from peakforce_ros.bench.random_maneuvers import make_scenes

    return make_scenes(robot, index + 1, (1, 3), 1)[index]


def _clear_at_1khz(robot, result, boxes):
    """The controller's 1 kHz interpolation of the plan is clear of every box (a fresh checker, the
    planner's margin) and inside the joint speed limits."""
    from peakforce_ros.robot.joint_limits import JointLimits

    fine = result.trajectory.resample(1000.0)
    assert np.all(np.abs(fine.velocities) <= JointLimits.from_robot(robot).velocity)
    checker = CollisionChecker(robot, validate_boxes(boxes, robot), MARGIN)
    return checker.first_collision(fine.positions) < 0


def test_a_sampled_plan_far_above_the_cm_bound_is_rescued_by_the_clear_path(ur5):
    # UR5 scene 24 of the benchmark: the sampled winner needs about 7.7x the CM lower bound, the
    # straight joint line pushed clear of the box about a fifth of that
    from peakforce_ros.robot import plan_maneuver
    from peakforce_ros.robot.maneuver import CLEAR_PATH_RESCUE_FACTOR

    scene = _ur5_box_scene(ur5, 24)
    result = plan_maneuver(ur5, scene.q_start, scene.q_goal, 3.0, boxes=scene.boxes)
    rescue = result.diagnostics["clear_path_rescue"]
    assert rescue["applied"] and rescue["factor"] > CLEAR_PATH_RESCUE_FACTOR
    assert rescue["won"] and result.strategy == "clear_path"
    sampled_peak = rescue["factor"] * rescue["lower_bound"]
    assert result.peak_base_force <= sampled_peak
    assert result.peak_base_force >= rescue["lower_bound"]
    assert _clear_at_1khz(ur5, result, scene.boxes)


def test_a_sampled_plan_within_the_factor_of_the_cm_bound_is_not_rescued(ur5):
    # UR5 scene 25 of the benchmark: the sampled winner within 1.2x of the CM lower bound
    from peakforce_ros.robot import plan_maneuver
    from peakforce_ros.robot.maneuver import CLEAR_PATH_RESCUE_FACTOR

    scene = _ur5_box_scene(ur5, 25)
    result = plan_maneuver(ur5, scene.q_start, scene.q_goal, 3.0, boxes=scene.boxes)
    rescue = result.diagnostics["clear_path_rescue"]
    assert result.strategy == "sampled_path"
    assert not rescue["applied"] and not rescue["won"]
    assert rescue["factor"] <= CLEAR_PATH_RESCUE_FACTOR
    assert result.peak_base_force == pytest.approx(rescue["factor"] * rescue["lower_bound"], rel=1e-12)
    assert "clear_path" not in result.diagnostics and "clear_path_s" not in result.timings
