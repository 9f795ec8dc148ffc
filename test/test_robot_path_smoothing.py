"""Path smoothing for the re-timed peak force: lower peaks, the boxes kept out, never worse."""

import numpy as np
import pytest

from peakforce_ros.errors import InfeasibleError, InvalidRequestError
from peakforce_ros.robot import CollisionChecker, ObstacleBox, RobotModel
from peakforce_ros.robot.joint_limits import JointLimits
from peakforce_ros.robot.obstacles import validate_boxes
from peakforce_ros.robot.path_smoothing import smooth_for_peak_force
from peakforce_ros.robot.retiming import retime_min_peak_force
from peakforce_ros.robot.sampling import sample_collision_free_path
from peakforce_ros.robot.wrench import base_wrench

# The two-link paper arm over its table (config/scenarios/paper_two_link.yaml), 5 s.
START = np.array([0.2389, -2.2374])
GOAL = np.array([0.5641, -0.9799])
TABLE = ObstacleBox("table", (7.6, -1.0, 0.0), size=(2.8, 2.0, 1.0))
MARGIN = 0.01
DURATION = 5.0
RATE_HZ = 100.0
GRAVITY = np.zeros(3)


@pytest.fixture(scope="module")
def two_link():
    return RobotModel.paper_two_link()


class Samples:
    def __init__(self, trajectory):
        self.t, self.q = trajectory.t, trajectory.positions
        self.qd, self.qdd = trajectory.velocities, trajectory.accelerations


class Evaluator:
    """Re-times a stepped path as the planner does and accepts it only when clear of ``checker``'s boxes;
    records every path it was given."""

    checks_collisions = True

    def __init__(self, robot, checker, limits):
        self.robot, self.checker, self.limits = robot, checker, limits
        self.paths = []

    def __call__(self, path, below):
        self.paths.append(path)
        try:
            retimed = retime_min_peak_force(self.robot, path, DURATION, GRAVITY, self.limits, RATE_HZ)
        except (InfeasibleError, InvalidRequestError):
            return None
        plan = Samples(retimed.trajectory)
        if retimed.peak_base_force >= below or self.checks_collisions and self.checker.motion_collision_run(
                plan.t, plan.q, plan.qd, plan.qdd, 1000.0) is not None:
            return None
        return retimed.peak_base_force, plan


def _sampled_plan(robot, checker, limits):
    sampled = sample_collision_free_path(robot, checker, START, GOAL, budget_s=2.0, seed=3, limits=limits)
    retimed = retime_min_peak_force(robot, sampled.path, DURATION, GRAVITY, limits, RATE_HZ)
    return sampled.waypoints, Samples(retimed.trajectory), retimed.peak_base_force


def _table_distance(robot, path, samples=2001):
    """Smallest distance (m) of the arm from the table along the geometric ``path`` (plain coal distances)."""
    checker = CollisionChecker(robot, validate_boxes([TABLE], robot), 0.0)
    import pinocchio as pin

    s = np.linspace(*path.path_interval, samples)
    smallest = np.inf
    for q in path(s):
        pin.updateGeometryPlacements(robot.model, checker.model_data, checker.geometry, checker.geometry_data, q)
        for pair in range(len(checker.geometry.collisionPairs)):
            smallest = min(smallest, pin.computeDistance(checker.geometry, checker.geometry_data, pair).min_distance)
    return smallest


def test_smoothing_lowers_the_re_timed_peak_and_the_plan_stays_clear(two_link):
    limits = JointLimits.from_robot(two_link)
    checker = CollisionChecker(two_link, validate_boxes([TABLE], two_link), MARGIN)
    waypoints, plan, peak = _sampled_plan(two_link, checker, limits)
    evaluate = Evaluator(two_link, checker, limits)
    smoothed = smooth_for_peak_force(two_link, checker, waypoints, plan, peak, GRAVITY, limits, evaluate,
                                     cpu_budget_s=10.0, max_evaluations=6)
    assert smoothed.initial_peak == peak
    assert smoothed.accepted >= 1
    assert smoothed.peak < 0.5 * peak  # measured: 1.82 N -> 0.46 N in 6 steps
    # the plan returned is the re-timed smoothed path: its peak is RNEA's, it is clear, within the limits, rest to rest
    result = smoothed.plan
    wrench = base_wrench(two_link, result.t, result.q, result.qd, result.qdd, GRAVITY)
    assert wrench.peak_force == pytest.approx(smoothed.peak, rel=1e-12)
    assert checker.motion_collision_run(result.t, result.q, result.qd, result.qdd, 1000.0) is None
    assert np.all(np.abs(result.qd) <= limits.velocity)
    np.testing.assert_allclose(result.q[0], START, atol=1e-12)
    np.testing.assert_allclose(result.q[-1], GOAL, atol=1e-12)
    np.testing.assert_allclose(result.qd[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(smoothed.path(smoothed.path.path_interval[1]), GOAL, atol=1e-12)


def test_the_table_keeps_every_step_out_and_without_it_the_path_would_enter(two_link):
    limits = JointLimits.from_robot(two_link)
    checker = CollisionChecker(two_link, validate_boxes([TABLE], two_link), MARGIN)
    waypoints, plan, peak = _sampled_plan(two_link, checker, limits)
    evaluate = Evaluator(two_link, checker, limits)
    smooth_for_peak_force(two_link, checker, waypoints, plan, peak, GRAVITY, limits, evaluate, cpu_budget_s=10.0,
                          max_evaluations=6)
    assert evaluate.paths
    # the linearised distance rows keep each stepped path out of the table, not just the acceptance test
    assert min(_table_distance(two_link, path) for path in evaluate.paths) > 0.0
    # with nothing to collide with, the same smoothing takes the path into the table
    nothing = CollisionChecker(two_link, (), MARGIN)
    free = smooth_for_peak_force(two_link, nothing, waypoints, plan, peak, GRAVITY, limits,
                                 Evaluator(two_link, nothing, limits), cpu_budget_s=10.0, max_evaluations=6)
    assert free.accepted >= 1
    assert _table_distance(two_link, free.path) < 0.0


def test_no_acceptable_step_returns_the_plan_it_was_given(two_link):
    limits = JointLimits.from_robot(two_link)
    checker = CollisionChecker(two_link, validate_boxes([TABLE], two_link), MARGIN)
    waypoints, plan, peak = _sampled_plan(two_link, checker, limits)
    smoothed = smooth_for_peak_force(two_link, checker, waypoints, plan, peak, GRAVITY, limits,
                                     lambda path, below: None, cpu_budget_s=10.0, max_evaluations=3)
    assert smoothed.plan is plan and smoothed.peak == peak and smoothed.accepted == 0
    assert smoothed.evaluations == 3


def test_a_cancelled_smoothing_starts_no_step(two_link):
    import threading

    limits = JointLimits.from_robot(two_link)
    checker = CollisionChecker(two_link, validate_boxes([TABLE], two_link), MARGIN)
    waypoints, plan, peak = _sampled_plan(two_link, checker, limits)
    cancelled = threading.Event()
    cancelled.set()
    evaluate = Evaluator(two_link, checker, limits)
    smoothed = smooth_for_peak_force(two_link, checker, waypoints, plan, peak, GRAVITY, limits, evaluate,
                                     cancelled=cancelled)
    assert smoothed.stopped == "cancelled" and smoothed.evaluations == 0 and not evaluate.paths
    assert smoothed.plan is plan


class PeakOnly(Evaluator):
    """Re-times a stepped path and accepts it on its peak alone (the collisions are checked lazily)."""

    checks_collisions = False


def test_lazily_checked_steps_end_on_the_last_clear_plan(two_link):
    limits = JointLimits.from_robot(two_link)
    checker = CollisionChecker(two_link, validate_boxes([TABLE], two_link), MARGIN)
    waypoints, plan, peak = _sampled_plan(two_link, checker, limits)
    checked = []

    def clear(result):
        checked.append(result)
        return checker.motion_collision_run(result.t, result.q, result.qd, result.qdd, 1000.0) is None

    # the same steps as with the collision check in evaluate, one certified check at the end
    lazy = smooth_for_peak_force(two_link, checker, waypoints, plan, peak, GRAVITY, limits,
                                 PeakOnly(two_link, checker, limits), cpu_budget_s=10.0, max_evaluations=6,
                                 collision_free=clear)
    eager = smooth_for_peak_force(two_link, checker, waypoints, plan, peak, GRAVITY, limits,
                                  Evaluator(two_link, checker, limits), cpu_budget_s=10.0, max_evaluations=6)
    assert lazy.accepted >= 2 and len(checked) == 1
    assert lazy.peak == eager.peak and lazy.accepted == eager.accepted
    # a last step found colliding is dropped: the plan before it is the answer, and it is checked too
    rejected = []

    def all_but_first(result):
        rejected.append(result)
        return len(rejected) > 1

    backed = smooth_for_peak_force(two_link, checker, waypoints, plan, peak, GRAVITY, limits,
                                   PeakOnly(two_link, checker, limits), cpu_budget_s=10.0, max_evaluations=6,
                                   collision_free=all_but_first)
    assert backed.accepted == lazy.accepted - 1 and backed.plan is rejected[1] and backed.stopped.endswith("collided")
    assert peak > backed.peak > lazy.peak
    # every step colliding: the plan given (clear) comes back unchecked
    none = smooth_for_peak_force(two_link, checker, waypoints, plan, peak, GRAVITY, limits,
                                 PeakOnly(two_link, checker, limits), cpu_budget_s=10.0, max_evaluations=6,
                                 collision_free=lambda result: False)
    assert none.plan is plan and none.peak == peak and none.accepted == 0


def test_the_cone_steps_local_spline_terms_are_the_natural_splines_cardinal_functions():
    """The cone step writes each sample's joint change with the way-points and second derivatives of its
    knot interval; with the second derivatives of the natural spline that is the spline itself."""
    from scipy.interpolate import CubicSpline

    from peakforce_ros.robot.path_smoothing import _local_spline_rows

    rng = np.random.default_rng(4)
    knots = np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 1.5, 6))])
    waypoints = rng.normal(size=(len(knots), 3))
    spline = CubicSpline(knots, waypoints, bc_type="natural")
    s = np.concatenate([knots, rng.uniform(knots[0], knots[-1], 40)])
    knot, local = _local_spline_rows(knots, s)
    moments = spline(knots, 2)
    terms = np.concatenate([waypoints[knot], moments[knot]], axis=1)  # (M, 4, 3): W_i, W_i+1, m_i, m_i+1
    for order in range(3):
        np.testing.assert_allclose(np.einsum("mt,mtj->mj", local[order], terms), spline(s, order), atol=1e-10)
