"""OMPL RRTConnect joint paths: around the box, inside the limits, deterministic, honest refusals."""

import numpy as np
import pytest

from peakforce_ros.errors import NoCollisionFreePlanError
from peakforce_ros.robot import CollisionChecker, ObstacleBox, RobotModel
from peakforce_ros.robot.joint_limits import JointLimits
from peakforce_ros.robot.obstacles import validate_boxes
from peakforce_ros.robot.retiming import joint_path, retime_min_peak_force
from peakforce_ros.robot.sampling import sample_collision_free_path

# The two-link paper arm over its table (config/scenarios/paper_two_link.yaml).
TWO_LINK_START = np.array([0.2389, -2.2374])
TWO_LINK_GOAL = np.array([0.5641, -0.9799])
TABLE = ObstacleBox("table", (7.6, -1.0, 0.0), size=(2.8, 2.0, 1.0))
MARGIN = 0.01


@pytest.fixture(scope="module")
def two_link():
    return RobotModel.paper_two_link()


def _checker(robot, boxes):
    return CollisionChecker(robot, validate_boxes(boxes, robot), MARGIN)


def _dense_clear(robot, boxes, positions):
    """Brute force: every configuration clear of every box (a fresh checker, margin as planned)."""
    return _checker(robot, boxes).first_collision(positions) < 0


def test_two_link_path_goes_over_the_table(two_link):
    checker = _checker(two_link, [TABLE])
    assert checker.first_collision(joint_path([TWO_LINK_START, TWO_LINK_GOAL])(np.linspace(0, 1.38, 200))) >= 0
    sampled = sample_collision_free_path(two_link, checker, TWO_LINK_START, TWO_LINK_GOAL, budget_s=2.0, seed=3)
    s = np.linspace(*sampled.path.path_interval, 5001)
    q = sampled.path(s)
    np.testing.assert_allclose(q[0], TWO_LINK_START, atol=1e-12)
    np.testing.assert_allclose(q[-1], TWO_LINK_GOAL, atol=1e-12)
    assert _dense_clear(two_link, [TABLE], q)
    limits = JointLimits.from_robot(two_link)
    assert np.all(q >= limits.lower) and np.all(q <= limits.upper)
    # re-timed along it: still clear, at the controller's rate
    result = retime_min_peak_force(two_link, sampled.path, 5.0)
    fine = result.trajectory.resample(1000.0)
    assert _dense_clear(two_link, [TABLE], fine.positions)


def test_same_seed_same_path_and_no_box_is_the_straight_line(two_link):
    checker = _checker(two_link, [TABLE])
    first = sample_collision_free_path(two_link, checker, TWO_LINK_START, TWO_LINK_GOAL, budget_s=2.0, seed=7)
    again = sample_collision_free_path(two_link, checker, TWO_LINK_START, TWO_LINK_GOAL, budget_s=2.0, seed=7)
    np.testing.assert_array_equal(first.waypoints, again.waypoints)
    free = sample_collision_free_path(two_link, _checker(two_link, []), TWO_LINK_START, TWO_LINK_GOAL, seed=7)
    np.testing.assert_array_equal(free.waypoints, [TWO_LINK_START, TWO_LINK_GOAL])


def test_ur5_around_the_post():
    robot = RobotModel.from_example_robot_data("ur5")
    start = np.array([0.0, -1.2, 1.4, -1.7, -1.57, 0.0])
    goal = np.array([1.5, -1.0, 1.0, -1.5, -1.57, 0.0])
    post = ObstacleBox("post", (0.36, 0.33, 0.2), size=(0.15, 0.15, 0.3))
    # a post straight in the way of the straight joint line
    checker = _checker(robot, [post])
    line = joint_path([start, goal])
    s = np.linspace(*line.path_interval, 400)
    blocked = ObstacleBox("blocker", tuple(_link_point(robot, line(s[200]))), size=(0.12, 0.12, 0.12))
    boxes = [post, blocked]
    checker = _checker(robot, boxes)
    assert checker.first_collision(line(s)) >= 0
    sampled = sample_collision_free_path(robot, checker, start, goal, budget_s=3.0, seed=0)
    q = sampled.path(np.linspace(*sampled.path.path_interval, 4001))
    assert _dense_clear(robot, boxes, q)


def _link_point(robot, q):
    """The origin of the UR5's wrist_1 joint at q (base frame): on the arm, so a box there blocks."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    return np.array(data.oMi[robot.model.getJointId("wrist_1_joint")].translation)


def test_no_path_is_refused_naming_the_box(two_link):
    # a wall across the whole sweep of the arm between start and goal (joint 1 cannot wrap around)
    wall = ObstacleBox("wall", (0.0, 4.5, 0.0), size=(0.2, 7.0, 1.0))
    start, goal = np.array([0.3, 0.5]), np.array([2.8, 0.5])
    checker = _checker(two_link, [wall])
    with pytest.raises(NoCollisionFreePlanError, match="'wall'"):
        sample_collision_free_path(two_link, checker, start, goal, budget_s=0.3, seed=0)


def test_a_cancel_ends_the_draw_at_once_not_at_the_end_of_its_budget(two_link):
    """The same unsolvable wall with a 30 s budget: a cancel 0.3 s in ends RRTConnect at its next iteration."""
    import threading
    import time

    from peakforce_ros.errors import PlanningInterruptedError

    wall = ObstacleBox("wall", (0.0, 4.5, 0.0), size=(0.2, 7.0, 1.0))
    checker = _checker(two_link, [wall])
    cancelled = threading.Event()
    cancelled_at = []
    timer = threading.Timer(0.3, lambda: (cancelled_at.append(time.monotonic()), cancelled.set()))
    timer.start()
    try:
        with pytest.raises(PlanningInterruptedError, match="cancelled"):
            sample_collision_free_path(two_link, checker, np.array([0.3, 0.5]), np.array([2.8, 0.5]), budget_s=30.0,
                                       seed=0, cancelled=cancelled)
        stopped = time.monotonic()
    finally:
        timer.cancel()
    assert stopped - cancelled_at[0] < 2.0


def _ur5_box_scene(index):
    """Scene ``index`` of peakforce-bench-random's UR5 1-3 box row (seed 1)."""
    from peakforce_ros.bench.random_maneuvers import load_robot, make_scenes

    robot = load_robot("ur5")
    return robot, make_scenes(robot, index + 1, (1, 3), 1)[index]


def test_shortened_path_is_shorter_clear_and_the_peer_path_stays_ompls():
    # UR5 scene 1 of the benchmark: RRTConnect seed 2 with OMPL's simplification leaves an 11 rad detour
    robot, scene = _ur5_box_scene(1)
    checker = _checker(robot, scene.boxes)
    plain = sample_collision_free_path(robot, checker, scene.q_start, scene.q_goal, budget_s=5.0, seed=2)
    shortened = sample_collision_free_path(robot, checker, scene.q_start, scene.q_goal, budget_s=5.0, seed=2,
                                           shorten_s=0.5)
    assert not plain.shortened and plain.length == pytest.approx(plain.simplified_length)
    assert shortened.shortened
    assert shortened.simplified_length == pytest.approx(plain.length)  # the same RRTConnect draw
    assert shortened.length < 0.5 * plain.length
    q = shortened.path(np.linspace(*shortened.path.path_interval, 4001))
    np.testing.assert_allclose(q[[0, -1]], [scene.q_start, scene.q_goal], atol=1e-12)
    assert _dense_clear(robot, scene.boxes, q)
    limits = JointLimits.from_robot(robot)
    assert np.all(q >= limits.lower) and np.all(q <= limits.upper)
    # the force-minimal timing of the shorter path needs less force than that of OMPL's path
    assert (retime_min_peak_force(robot, shortened.path, 3.0).peak_base_force
            < 0.5 * retime_min_peak_force(robot, plain.path, 3.0).peak_base_force)


def test_with_boxes_a_shortened_sampled_path_beats_the_fixed_path_and_the_ompl_pipeline():
    # UR5 scene 25 of the benchmark: the joint path near the CM-optimal one is clear of the boxes but
    # its re-timing needs 14 N; OMPL RRTConnect + TOPP-RA (the benchmark's peer, its seed) 8 N
    from peakforce_ros.robot import plan_maneuver

    robot, scene = _ur5_box_scene(25)
    result = plan_maneuver(robot, scene.q_start, scene.q_goal, 3.0, boxes=scene.boxes)
    assert result.strategy == "sampled_path"
    assert "retimed_path" not in result.diagnostics["failed_strategies"]  # it planned, and lost
    fine = result.trajectory.resample(1000.0)
    assert _dense_clear(robot, scene.boxes, fine.positions)
    limits = JointLimits.from_robot(robot)
    assert np.all(np.abs(fine.velocities) <= limits.velocity)
    peer_path = sample_collision_free_path(robot, _checker(robot, scene.boxes), scene.q_start, scene.q_goal,
                                           budget_s=5.0, seed=scene.seed).path
    peer = retime_min_peak_force(robot, peer_path, 3.0).peak_base_force
    assert result.peak_base_force < 0.75 * peer


def test_shortening_stops_after_the_first_round_that_gains_less_than_its_threshold():
    from peakforce_ros.robot import sampling

    lengths = [10.0, 8.0, 7.0, 6.9, 6.0]  # rad after each round: gains 20 %, 14 %, 1.4 % (below 3 %), 15 %
    state = {"round": 0}

    class Solution:
        def getStateCount(self):
            return 2

        def interpolate(self, count):
            assert count >= sampling.SHORTEN_STATES

    class Simplifier:
        def partialShortcutPath(self, solution):
            state["round"] += 1

        def ropeShortcutPath(self, solution):
            pass

        def reduceVertices(self, solution):
            pass

    shortened = sampling._shorten(Simplifier(), Solution(), float("inf"),
                                  lambda: np.array([[0.0], [lengths[state["round"]]]]))
    assert state["round"] == 3 and shortened[-1, 0] == pytest.approx(6.9)


def test_the_straight_line_is_looked_at_once_for_all_seeds(two_link):
    from peakforce_ros.robot.sampling import straight_line_blocked

    table = _checker(two_link, [TABLE])
    assert straight_line_blocked(table, TWO_LINK_START, TWO_LINK_GOAL)
    assert not straight_line_blocked(_checker(two_link, []), TWO_LINK_START, TWO_LINK_GOAL)
    # told that the line is blocked, the sampler plans around it without looking again; the same path
    told = sample_collision_free_path(two_link, table, TWO_LINK_START, TWO_LINK_GOAL, budget_s=2.0, seed=7,
                                      straight_blocked=True)
    looked = sample_collision_free_path(two_link, table, TWO_LINK_START, TWO_LINK_GOAL, budget_s=2.0, seed=7)
    np.testing.assert_array_equal(told.waypoints, looked.waypoints)
