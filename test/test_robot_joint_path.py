"""optimise_joint_path: a joint path over the whole maneuver whose CM follows a CM path within the limits."""

import numpy as np
import pytest
from shipped_robots import shipped_panda

from peakforce_ros.robot.joint_path import (
    CM_PATH_TOLERANCE,
    LIMIT_MARGIN,
    optimise_joint_path,
    straight_joint_line,
)
from shipped_robots import shipped_panda

PANDA_START = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])
PANDA_GOAL = np.array([1.2, 0.3, 0.0, -1.6, 0.0, 1.9, 0.8])


@pytest.fixture(scope="module")
def panda():
    return shipped_panda()


def bang_bang_cm_path(robot, q_start, q_goal, times):
    """The via-free CM-optimal path: the straight CM line, rest-to-rest bang-bang progress."""
    fraction = times / times[-1]
    progress = np.where(fraction < 0.5, 2 * fraction**2, 1 - 2 * (1 - fraction) ** 2)
    c0, c1 = robot.cm_position(q_start), robot.cm_position(q_goal)
    return c0 + progress[:, None] * (c1 - c0)


def test_way_points_follow_the_cm_path_inside_the_limits(panda):
    times = np.linspace(0.0, 3.0, 17)
    targets = bang_bang_cm_path(panda, PANDA_START, PANDA_GOAL, times)
    path = optimise_joint_path(panda, times, targets, straight_joint_line(times, PANDA_START, PANDA_GOAL), [0, 16])
    assert path.on_cm_path
    cm = np.array([panda.cm_position(q) for q in path.q])
    assert np.abs(cm - targets).max() <= CM_PATH_TOLERANCE
    np.testing.assert_array_equal(path.q[0], PANDA_START)
    np.testing.assert_array_equal(path.q[-1], PANDA_GOAL)
    assert np.all(path.q[1:-1] >= panda.lower_limits + LIMIT_MARGIN - 1e-12)
    assert np.all(path.q[1:-1] <= panda.upper_limits - LIMIT_MARGIN + 1e-12)
    # a smooth path: no way-point step much longer than the straight line's
    assert np.linalg.norm(np.diff(path.q, axis=0), axis=1).max() < 3 * np.linalg.norm(PANDA_GOAL - PANDA_START) / 16


def test_a_pinned_way_point_is_kept(panda):
    times = np.linspace(0.0, 3.0, 17)
    targets = bang_bang_cm_path(panda, PANDA_START, PANDA_GOAL, times)
    first = optimise_joint_path(panda, times, targets, straight_joint_line(times, PANDA_START, PANDA_GOAL), [0, 16])
    q_init = straight_joint_line(times, PANDA_START, PANDA_GOAL)
    q_init[8] = first.q[8]
    pinned = optimise_joint_path(panda, times, targets, q_init, [0, 8, 16])
    np.testing.assert_array_equal(pinned.q[8], first.q[8])
    assert pinned.on_cm_path


def test_a_cm_path_out_of_reach_is_reported_not_met(panda):
    times = np.linspace(0.0, 3.0, 9)
    targets = bang_bang_cm_path(panda, PANDA_START, PANDA_GOAL, times)
    targets[4] += np.array([0.0, 0.0, 2.0])  # 2 m above: no configuration has its CM there
    path = optimise_joint_path(panda, times, targets, straight_joint_line(times, PANDA_START, PANDA_GOAL), [0, 8])
    assert not path.on_cm_path
    assert path.cm_error[4] > 1.0


def test_a_path_planned_after_others_of_its_shape_equals_one_planned_first(panda):
    """The subproblem structure is built once per shape and shared: a plan of another CM path of the
    same shape in between leaves no trace in the next one."""
    from peakforce_ros.robot import joint_path

    times = np.linspace(0.0, 3.0, 17)
    targets = bang_bang_cm_path(panda, PANDA_START, PANDA_GOAL, times)
    other_goal = PANDA_GOAL + np.array([-0.4, 0.1, 0.2, 0.0, 0.1, 0.0, 0.0])
    other = bang_bang_cm_path(panda, PANDA_START, other_goal, times)
    joint_path._subproblem_structure.cache_clear()
    first = optimise_joint_path(panda, times, targets, straight_joint_line(times, PANDA_START, PANDA_GOAL), [0, 16])
    optimise_joint_path(panda, times, other, straight_joint_line(times, PANDA_START, other_goal), [0, 16])
    again = optimise_joint_path(panda, times, targets, straight_joint_line(times, PANDA_START, PANDA_GOAL), [0, 16])
    assert joint_path._subproblem_structure.cache_info().hits >= 2
    np.testing.assert_array_equal(again.q, first.q)
    assert again.iterations == first.iterations


def test_a_settled_iteration_stops_where_further_steps_would_barely_move_it(panda, monkeypatch):
    """The SCP stops once its steps predict a next step below SETTLED_STEP (rad): one iteration fewer
    here than when only its gain test stops it, and the way-points within SETTLED_STEP of that run's."""
    from peakforce_ros.robot import joint_path

    goal = np.array([0.063, -0.566, 0.32, -1.948, -0.268, 1.781, 1.452])
    times = np.linspace(0.0, 3.0, 17)
    targets = bang_bang_cm_path(panda, PANDA_START, goal, times)
    q_init = straight_joint_line(times, PANDA_START, goal)
    settled = optimise_joint_path(panda, times, targets, q_init, [0, 16])
    step = joint_path.SETTLED_STEP
    monkeypatch.setattr(joint_path, "SETTLED_STEP", 0.0)
    full = optimise_joint_path(panda, times, targets, q_init, [0, 16])
    assert settled.on_cm_path and full.on_cm_path
    assert settled.iterations == full.iterations - 1
    assert np.abs(settled.q - full.q).max() <= step
