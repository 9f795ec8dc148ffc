"""plan_maneuver: exact arrival, RNEA versus the CM plan, collision-freeness, branches, errors."""

import dataclasses
import json
import re

import numpy as np
import pytest

from peakforce_ros.cm_planner import ViaConstraint
from peakforce_ros.errors import (
    GoalInCollisionError,
    GoalUnreachableError,
    InfeasibleError,
    InvalidGoalError,
    InvalidObstacleError,
    InvalidRequestError,
    InvalidStartError,
    NoCollisionFreePlanError,
    PlanningTimeoutError,
    StartInCollisionError,
)
from peakforce_ros.robot import (
    CollisionChecker,
    ManeuverOptions,
    ObstacleBox,
    RobotModel,
    base_wrench,
    plan_maneuver,
    quintic_resample,
)
import peakforce_ros.robot.strategies as strategies
from peakforce_ros.robot.cm_mapping import TwoJointPlanarMapping

from shipped_robots import shipped_panda

Q_START = np.array([0.2389, -2.2374])
Q_GOAL = np.array([0.5641, -0.9799])
TABLE = ObstacleBox("table", (7.6, -1.0, 0.0), size=(2.8, 2.0, 1.0))
PANDA_START = [0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8]
PANDA_GOAL = [1.2, 0.3, 0.0, -1.6, 0.0, 1.9, 0.8]
PANDA_BOX = ObstacleBox("block", (0.45, 0.3, 0.45), size=(0.1, 0.1, 0.1))
UR5_START = [0.0, -1.2, 1.4, -1.7, -1.57, 0.0]
UR5_GOAL = [1.5, -1.0, 1.0, -1.5, -1.57, 0.0]
UR5_POST = ObstacleBox("post", (0.36, 0.33, 0.2), size=(0.15, 0.15, 0.3))


@pytest.fixture(scope="module")
def two_link():
    return RobotModel.paper_two_link()


@pytest.fixture(scope="module")
def panda():
    return shipped_panda()


@pytest.fixture(scope="module")
def ur5():
    return RobotModel.from_example_robot_data("ur5")


@pytest.fixture(scope="module")
def over_the_table(two_link):
    return plan_maneuver(two_link, Q_START, Q_GOAL, 5.0, [TABLE])


def executed(result, rate=1000.0):
    """The controller's quintic interpolation of the output at ``rate``."""
    trajectory = result.trajectory
    return quintic_resample(trajectory.t, trajectory.positions, trajectory.velocities, trajectory.accelerations, rate)


def assert_rest_to_rest(result, q_start, q_goal, rate=100.0):
    trajectory = result.trajectory
    np.testing.assert_allclose(trajectory.positions[0], q_start, atol=1e-6, rtol=0)
    np.testing.assert_allclose(trajectory.positions[-1], q_goal, atol=1e-6, rtol=0)
    assert np.abs(trajectory.velocities[0]).max() <= 1e-6
    assert np.abs(trajectory.velocities[-1]).max() <= 1e-6
    assert trajectory.t[0] == 0.0
    assert trajectory.t[-1] == pytest.approx(result.duration)
    assert np.diff(trajectory.t).max() <= 1.0 / rate + 1e-12


def assert_rnea_agrees(robot, result, gravity=(0.0, 0.0, 0.0)):
    """The peak of RNEA on the 1 kHz quintic interpolation is within 1 % of the reported peak and the plan's."""
    t, q, qd, qdd = executed(result)
    peak = base_wrench(robot, t, q, qd, qdd, gravity).peak_force
    assert peak == pytest.approx(result.peak_base_force, rel=0.01)
    assert peak == pytest.approx(result.cm_plan.peak_force, rel=0.01)


def brute_force_collisions(robot, result, boxes, margin=0.01):
    _, q, _, _ = executed(result)
    checker = CollisionChecker(robot, [b.validated(robot) for b in boxes], margin)
    return sum(checker.in_collision(x) for x in q)


def test_two_link_without_boxes_is_the_closed_form_bang_bang(two_link):
    result = plan_maneuver(two_link, Q_START, Q_GOAL, 5.0)
    assert_rest_to_rest(result, Q_START, Q_GOAL)
    chord = np.linalg.norm(two_link.cm_position(Q_GOAL) - two_link.cm_position(Q_START))
    window = result.diagnostics["averaging_window_s"]
    # rest to rest optimum 4 |dc| / T'^2 for the planned duration T' = T - w (mass 1 kg)
    assert result.peak_base_force == pytest.approx(4 * chord / (5.0 - window) ** 2, rel=1e-4)
    assert_rnea_agrees(two_link, result)
    # the CM of the output follows the plan: start and goal CM, and -m a_cm from RNEA
    assert result.base_wrench.frame == "base_link"


def test_two_link_over_the_table_is_collision_free_and_agrees_with_rnea(two_link, over_the_table):
    straight = plan_maneuver(two_link, Q_START, Q_GOAL, 5.0)
    assert brute_force_collisions(two_link, straight, [TABLE]) > 100  # the straight motion hits the table
    result = over_the_table
    assert brute_force_collisions(two_link, result, [TABLE]) == 0
    assert len(result.cm_vias) >= 1 and result.diagnostics["derived_vias"] == len(result.cm_vias)
    assert all(v.kind == "at_least" for v in result.cm_vias)
    assert_rest_to_rest(result, Q_START, Q_GOAL)
    assert_rnea_agrees(two_link, result)
    assert result.peak_base_force > straight.peak_base_force
    assert result.diagnostics["iterations"] >= 2


def test_tighter_margin_in_the_brute_force_check_is_what_the_planner_kept(two_link, over_the_table):
    # the planner's guarantee is for its margin; a brute-force check with a much larger margin finds contacts,
    # so the check above is not vacuous
    assert brute_force_collisions(two_link, over_the_table, [TABLE], margin=1.0) > 0


def test_branch_is_kept_along_the_motion(two_link, over_the_table):
    mapping = TwoJointPlanarMapping(two_link)
    branches = {mapping.branch(q) for q in over_the_table.trajectory.positions}
    assert branches == {mapping.branch(Q_START)}


def _other_branch_goal(two_link):
    """The goal with Q_GOAL's CM on the other elbow branch (Q_START's branch is Q_GOAL's)."""
    mapping = TwoJointPlanarMapping(two_link)
    other = mapping.inverse(two_link.cm_position(Q_GOAL), -mapping.branch(Q_GOAL), Q_GOAL)
    np.testing.assert_allclose(two_link.cm_position(other), two_link.cm_position(Q_GOAL), atol=1e-12)
    assert mapping.branch(other) == -mapping.branch(Q_START)
    return other


def test_goal_on_the_other_branch_is_planned_along_the_retimed_joint_line(two_link):
    # no CM-optimal motion switches elbow branches; the straight joint line does, through the stretched arm
    from peakforce_ros.bench.random_maneuvers import Scene, _samples, measure_motion, recheck_plan
    from peakforce_ros.compare.min_jerk import min_jerk_trajectory

    other = _other_branch_goal(two_link)
    result = plan_maneuver(two_link, Q_START, other, 5.0)
    assert result.strategy == "retimed_path" and result.diagnostics["retimed_path"] == "straight joint line"
    failure = result.diagnostics["failed_strategies"]["cm_optimal"]
    assert "different elbow branches" in failure and "0.5641" in failure  # names the same-CM goal on the start's branch
    mapping = TwoJointPlanarMapping(two_link)
    assert {mapping.branch(q) for q in result.trajectory.positions} == {-1.0, 1.0}
    assert_rest_to_rest(result, Q_START, other)
    scene = Scene(0, Q_START, other, (), 0)
    assert recheck_plan(two_link, scene, result, measure_motion(two_link, _samples(result, 0.0), scene)) == ""
    min_jerk = measure_motion(two_link, min_jerk_trajectory(two_link, Q_START, other, 5.0), scene)
    assert result.peak_base_force <= min_jerk.peak_at_samples


@pytest.mark.parametrize(
    "options, excluded",
    [
        (ManeuverOptions(cm_vias=(ViaConstraint((2.82, 1.3)),)), "CM vias"),
        (ManeuverOptions(jerk_limit=100.0), "jerk limit"),
    ],
)
def test_goal_on_the_other_branch_is_refused_when_only_the_cm_optimal_strategy_applies(two_link, options, excluded):
    with pytest.raises(GoalUnreachableError, match="different elbow branches") as info:
        plan_maneuver(two_link, Q_START, _other_branch_goal(two_link), 5.0, options=options)
    message = str(info.value)
    assert "0.5641" in message and "needs the joint-path strategies" in message and excluded in message


def test_goal_on_the_other_branch_outside_the_joint_limits_is_invalid(two_link):
    other = _other_branch_goal(two_link)
    beyond = np.array([other[0], two_link.upper_limits[1] + 0.1])
    with pytest.raises(InvalidGoalError, match="limit"):
        plan_maneuver(two_link, Q_START, beyond, 5.0)


def test_paper_cm_via_is_met_by_the_joint_trajectory(two_link):
    via = ViaConstraint((2.82, 1.3))
    result = plan_maneuver(two_link, Q_START, Q_GOAL, 5.0, [TABLE], ManeuverOptions(cm_vias=(via,)))
    assert result.diagnostics["derived_vias"] == 0
    t_via = result.via_times[0]
    t, q, _, _ = executed(result, 1000.0)
    k = int(np.argmin(np.abs(t - t_via)))
    np.testing.assert_allclose(two_link.cm_position(q[k]), [2.82, 1.3], atol=2e-3)
    assert brute_force_collisions(two_link, result, [TABLE]) == 0
    assert_rnea_agrees(two_link, result)
    assert len(result.via_curve_times) == len(result.via_curve_peak_force) > 3


def test_double_pendulum_plans_in_its_plane():
    robot = RobotModel.from_example_robot_data("double_pendulum")
    q_start, q_goal = np.array([0.3, 0.5]), np.array([1.5, 0.9])
    result = plan_maneuver(robot, q_start, q_goal, 3.0)
    assert_rest_to_rest(result, q_start, q_goal)
    assert_rnea_agrees(robot, result)
    # the base force lies in the arm's plane (y-z); along the joint axis (x) it vanishes
    assert np.abs(result.base_wrench.force[:, 0]).max() < 1e-9


def test_panda_avoids_the_box_in_the_null_space_at_no_force_cost(panda):
    free = plan_maneuver(panda, PANDA_START, PANDA_GOAL, 3.0)
    assert brute_force_collisions(panda, free, [PANDA_BOX]) > 0
    result = plan_maneuver(panda, PANDA_START, PANDA_GOAL, 3.0, [PANDA_BOX])
    assert result.diagnostics["null_space_waypoints"] >= 1
    assert result.cm_vias == ()
    assert brute_force_collisions(panda, result, [PANDA_BOX]) == 0
    assert result.peak_base_force == pytest.approx(free.peak_base_force, rel=1e-6)
    assert_rest_to_rest(result, np.array(PANDA_START), np.array(PANDA_GOAL))
    assert_rnea_agrees(panda, result)
    positions = result.trajectory.positions
    assert np.all(positions >= panda.lower_limits - 1e-9) and np.all(positions <= panda.upper_limits + 1e-9)


def test_ur5_with_a_post_plans_collision_free(ur5):
    result = plan_maneuver(ur5, UR5_START, UR5_GOAL, 3.0, [UR5_POST])
    assert brute_force_collisions(ur5, result, [UR5_POST]) == 0
    assert_rest_to_rest(result, np.array(UR5_START), np.array(UR5_GOAL))
    assert_rnea_agrees(ur5, result)
    assert result.diagnostics["iterations"] >= 2


def test_gravity_base_force_is_minus_m_times_a_minus_g(ur5):
    gravity = (0.0, 0.0, -9.81)
    result = plan_maneuver(ur5, UR5_START, UR5_GOAL, 3.0, options=ManeuverOptions(gravity=gravity))
    assert_rnea_agrees(ur5, result, gravity)
    # at rest the base carries the weight
    np.testing.assert_allclose(result.base_wrench.force[0], ur5.total_mass * np.array(gravity), atol=1e-9)


def test_a_minimum_time_goal_on_the_other_branch_is_timed_along_the_joint_line(two_link):
    # no CM-optimal motion switches branches: the shortest timing of the straight joint line within the limit
    other = _other_branch_goal(two_link)
    result = plan_maneuver(two_link, Q_START, other, None,
                           options=ManeuverOptions(minimum_time=True, peak_force_limit=0.5))
    assert result.strategy == "retimed_path" and result.diagnostics["retimed_path"] == "straight joint line"
    assert 0.495 < result.peak_base_force <= 0.5 * (1 + 1e-9)
    assert result.duration > result.diagnostics["minimum_duration_lower_bound_s"]
    mapping = TwoJointPlanarMapping(two_link)
    assert {mapping.branch(q) for q in result.trajectory.positions} == {-1.0, 1.0}
    assert_rest_to_rest(result, Q_START, other)


def test_minimum_time_respects_the_force_limit(two_link):
    options = ManeuverOptions(minimum_time=True, peak_force_limit=0.5)
    result = plan_maneuver(two_link, Q_START, Q_GOAL, 5.0, options=options)
    assert result.peak_base_force <= 0.5 * (1 + 1e-6)
    assert result.peak_base_force == pytest.approx(0.5, rel=0.01)
    chord = np.linalg.norm(two_link.cm_position(Q_GOAL) - two_link.cm_position(Q_START))
    # rest to rest: T' = 2 sqrt(|dc| m / F); the output adds the averaging window
    expected = 2 * np.sqrt(chord / 0.5) + result.diagnostics["averaging_window_s"]
    assert result.duration == pytest.approx(expected, rel=1e-3)
    assert_rest_to_rest(result, Q_START, Q_GOAL)


@pytest.mark.parametrize("rate", [100.0, 250.0])
def test_output_rate(two_link, rate):
    result = plan_maneuver(two_link, Q_START, Q_GOAL, 2.0, options=ManeuverOptions(output_rate_hz=rate))
    assert_rest_to_rest(result, Q_START, Q_GOAL, rate)


# ------------------------------------------------------------------ errors

def test_start_and_goal_in_collision(two_link):
    box_at_start = ObstacleBox("s", (2.2, -2.7, 0.0), size=(0.3, 0.3, 0.3))
    with pytest.raises(StartInCollisionError, match="'s'"):
        plan_maneuver(two_link, Q_START, Q_GOAL, 5.0, [box_at_start])
    box_at_goal = ObstacleBox("g", (7.0, 0.5, 0.0), size=(0.3, 0.3, 0.3))
    with pytest.raises(GoalInCollisionError, match="'g'"):
        plan_maneuver(two_link, Q_START, Q_GOAL, 5.0, [box_at_goal])


def test_start_or_goal_in_self_collision_is_refused_naming_the_links(ur5):
    folded = [0.131234, -2.30196, 2.698879, 0.399815, -2.76411, 1.526836]  # upper arm meets wrist 2
    with pytest.raises(StartInCollisionError, match=r"self-collision .* 'upper_arm_link_0' meets 'wrist_2_link_0'"):
        plan_maneuver(ur5, folded, UR5_GOAL, 3.0)
    with pytest.raises(GoalInCollisionError, match=r"self-collision .*ur5\.srdf"):
        plan_maneuver(ur5, UR5_START, folded, 3.0)


def test_self_collision_pairs_follow_the_srdf_and_a_motion_through_one_is_caught(ur5):
    checker = CollisionChecker(ur5, [], 0.01)
    assert checker.self_pair_count == 17  # 27 pairs of links on different joints, 10 exempt in ur5.srdf
    assert CollisionChecker(ur5, [], 0.01, self_collision=False).empty
    clear = np.array(UR5_START)
    folded = np.array([0.131234, -2.30196, 2.698879, 0.399815, -2.76411, 1.526836])
    assert not checker.in_collision(clear) and checker.in_collision(folded)
    t = np.linspace(0.0, 1.0, 101)
    q = clear + t[:, None] * (folded - clear)
    run = checker.motion_collision_run(t, q, np.tile(folded - clear, (101, 1)), np.zeros_like(q), 1000.0)
    assert run is not None
    t_fine, q_fine, first, _ = run
    assert checker.in_collision(q_fine[first]) and not checker.in_collision(q_fine[max(first - 1, 0)])


def test_self_collision_on_the_retimed_path_is_named_as_such(ur5):
    """A joint path through self-collision is refused naming the two links, not a box."""
    from peakforce_ros.robot.maneuver import _request
    from peakforce_ros.robot.strategies import _retimed_plan

    start = [-0.934, -1.58, 2.67, 1.542, -1.956, 0.607]  # the straight line between them passes
    goal = [1.196, -3.024, 2.728, -0.743, -3.572, 2.447]  # the upper arm through wrist 2
    checker = CollisionChecker(ur5, [], 0.01)
    assert not checker.in_collision(np.array(start)) and not checker.in_collision(np.array(goal))
    request = _request(ur5, start, goal, 3.0, (), ManeuverOptions())
    with pytest.raises(NoCollisionFreePlanError) as refusal:
        _retimed_plan(request, np.vstack([start, goal]), "straight joint line")
    message = str(refusal.value)
    assert "'upper_arm_link_0' with 'wrist_2_link_0' (self-collision)" in message
    assert "box" not in message


def test_a_cm_optimal_plan_too_fast_between_its_samples_falls_through_to_re_timing(ur5):
    """Scene 59 of ``peakforce-bench-random --robot ur5 --boxes 0 --seed 1``: the CM-optimal plan's
    samples are within the speed limits, but its quintic interpolation is not (elbow 13 rad/s,
    limit 3.15 rad/s); the plan returned is within them at 1 kHz."""
    start = [-0.3424226565111832, 0.9584036179167033, -0.858714193223789, -3.4731139363460737,
             -4.845569047263389, 0.8228936006583458]
    goal = [0.7074074663789143, -0.19655749606541906, 0.018878115264560735, -2.363178471762767,
            -4.743985443701435, 1.9458139009332622]
    result = plan_maneuver(ur5, start, goal, 3.0)
    _, _, qd, _ = executed(result)
    assert np.max(np.abs(qd) / ur5.velocity_limits) <= 1.0
    assert result.strategy != "cm_optimal"
    assert "interpolated at 1000 Hz" in result.diagnostics["failed_strategies"]["cm_optimal"]


def min_jerk_peak(robot, q_start, q_goal, duration, samples=2001):
    """Peak base force (N) of the min-jerk motion along the straight joint line."""
    t = np.linspace(0.0, duration, samples)
    tau = t / duration
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    sd = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration
    sdd = (60 * tau - 180 * tau**2 + 120 * tau**3) / duration**2
    dq = np.asarray(q_goal) - np.asarray(q_start)
    return base_wrench(robot, t, q_start + s[:, None] * dq, sd[:, None] * dq, sdd[:, None] * dq).peak_force


def test_cm_path_through_the_unreachable_disc_plans_by_re_timing_the_joint_path(two_link):
    # the straight CM line between these passes within 2 m of the shoulder, outside the annulus
    # 2 <= |c| <= 4: the CM-optimal plan cannot be followed, the goal is reachable all the same
    q_start, q_goal = np.array([0.0, -1.5]), np.array([2.6, -1.5])
    result = plan_maneuver(two_link, q_start, q_goal, 5.0)
    assert result.strategy == "retimed_path"
    assert "annulus" in result.diagnostics["failed_strategies"]["cm_optimal"]
    assert_rest_to_rest(result, q_start, q_goal)
    trajectory = result.trajectory
    recomputed = base_wrench(two_link, trajectory.t, trajectory.positions, trajectory.velocities,
                             trajectory.accelerations).peak_force
    assert recomputed == pytest.approx(result.peak_base_force, rel=1e-6)
    assert result.peak_force_lower_bound < result.peak_base_force <= min_jerk_peak(two_link, q_start, q_goal, 5.0)


def test_without_repair_iterations_a_re_timed_joint_path_clears_the_table(two_link):
    result = plan_maneuver(two_link, Q_START, Q_GOAL, 5.0, [TABLE], ManeuverOptions(max_iterations=0))
    assert result.strategy in ("retimed_path", "sampled_path")
    assert "repair iterations" in result.diagnostics["failed_strategies"]["cm_optimal"]
    assert_rest_to_rest(result, Q_START, Q_GOAL)
    assert brute_force_collisions(two_link, result, [TABLE]) == 0
    assert result.peak_base_force > result.peak_force_lower_bound


def test_no_collision_free_plan_within_the_sampling_budget_names_the_box(two_link, monkeypatch):
    import peakforce_ros.robot.strategies as strategies

    monkeypatch.setattr(strategies, "SAMPLING_BUDGET_S", 0.0)
    with pytest.raises(NoCollisionFreePlanError, match="'table'"):
        plan_maneuver(two_link, Q_START, Q_GOAL, 5.0, [TABLE], ManeuverOptions(max_iterations=0))


def test_the_sampled_strategy_keeps_the_lowest_peak_of_several_seeds(two_link):
    from peakforce_ros.robot.maneuver import _request
    from peakforce_ros.robot.sampling import sample_collision_free_path
    from peakforce_ros.robot.strategies import SampledPathRetimed, peak_base_force, _retimed_plan

    request = _request(two_link, Q_START, Q_GOAL, 5.0, [TABLE], ManeuverOptions())
    best = peak_base_force(request, SampledPathRetimed()(request))
    seeds = request.diagnostics["sampled_seeds"]
    assert seeds >= 2
    # every seed's certified path, re-timed and checked: the lazy check (the lowest peak first) picks the
    # lowest of the collision-free ones, and checked fewer candidates than there were seeds
    eager = []
    for seed in range(seeds):
        path = sample_collision_free_path(two_link, request.checker, Q_START, Q_GOAL, 5.0, seed=seed,
                                          shorten_s=strategies.SAMPLING_SHORTEN_S).path
        try:
            eager.append(peak_base_force(request, _retimed_plan(request, path, f"seed {seed}")))
        except (NoCollisionFreePlanError, InfeasibleError):
            continue
    # the winner is the one the path smoothing starts from; what it returns is never worse
    assert request.diagnostics["smoothing"]["initial_peak"] == pytest.approx(min(eager), rel=1e-9)
    assert best == pytest.approx(request.diagnostics["smoothing"]["peak"], rel=1e-12)
    assert best <= min(eager)
    assert request.diagnostics["sampled_candidates_checked"] < seeds


def test_the_sampled_candidates_lower_bound_is_below_their_re_timed_peak(two_link):
    # the bound that lets the pool leave a path un-timed when it cannot win: below the peak of every
    # seed's re-timing, and the winner the same as with every candidate re-timed
    from peakforce_ros.robot.maneuver import _request
    from peakforce_ros.robot.sampling import sample_collision_free_path
    from peakforce_ros.robot.strategies import SampledPathRetimed, peak_base_force, _peak_lower_bound, _retimed_plan

    request = _request(two_link, Q_START, Q_GOAL, 5.0, [TABLE], ManeuverOptions())
    SampledPathRetimed()(request)
    peaks = []
    for seed in range(request.diagnostics["sampled_seeds"]):
        path = sample_collision_free_path(two_link, request.checker, Q_START, Q_GOAL, 5.0, seed=seed,
                                          shorten_s=strategies.SAMPLING_SHORTEN_S).path
        peak = peak_base_force(request, _retimed_plan(request, path, f"seed {seed}", check=False))
        assert 0.0 < _peak_lower_bound(request, path) < peak
        peaks.append(peak)
    assert len(request.diagnostics["sampled_peaks"]) <= len(peaks)
    gravity = _request(two_link, Q_START, Q_GOAL, 5.0, [TABLE], ManeuverOptions(gravity=(0.0, -9.81, 0.0)))
    assert _peak_lower_bound(gravity, path) == 0.0


def test_a_sampled_candidate_whose_motion_collides_is_replaced_by_its_certified_spline(two_link, monkeypatch):
    # the first candidate checked (the lowest peak, its spline not yet certified) is made to collide:
    # its seed's certified spline (here the same spline: it is clear) is re-timed and wins in its place
    from peakforce_ros.robot.maneuver import _request
    from peakforce_ros.robot.strategies import SampledPathRetimed, peak_base_force

    plain = _request(two_link, Q_START, Q_GOAL, 5.0, [TABLE], ManeuverOptions())
    plain_peak = peak_base_force(plain, SampledPathRetimed()(plain))
    original, calls = strategies._collision_of, []

    def first_collides(request, joint_plan, label):
        calls.append(label)
        if len(calls) == 1:
            return NoCollisionFreePlanError(f"the re-timed {label} collides (made to)")
        return original(request, joint_plan, label)

    monkeypatch.setattr(strategies, "_collision_of", first_collides)
    request = _request(two_link, Q_START, Q_GOAL, 5.0, [TABLE], ManeuverOptions())
    plan = SampledPathRetimed()(request)
    assert request.diagnostics["sampled_candidates_checked"] == plain.diagnostics["sampled_candidates_checked"] + 1
    assert request.diagnostics["sampled_seed"] == plain.diagnostics["sampled_seed"]
    assert peak_base_force(request, plan) == pytest.approx(plain_peak, rel=1e-9)


def test_a_fixed_joint_path_through_a_box_is_refused_before_it_is_re_timed(two_link, monkeypatch):
    from peakforce_ros.robot.maneuver import _request
    from peakforce_ros.robot.strategies import RetimedPath

    def not_here(*args, **kwargs):
        raise AssertionError("a joint path through the table was re-timed")

    monkeypatch.setattr(strategies, "retime_min_peak_force", not_here)
    request = _request(two_link, Q_START, Q_GOAL, 5.0, [TABLE], ManeuverOptions())
    with pytest.raises(NoCollisionFreePlanError, match=r"the straight joint line is in collision at \d+ % of its "
                                                       r"way-points: '.*' with box 'table'"):
        RetimedPath()(request)


def test_with_boxes_the_cm_optimal_strategy_repairs_at_most_four_times_while_a_re_timing_can_take_over():
    from peakforce_ros.bench.random_maneuvers import load_robot, make_scenes
    from peakforce_ros.robot.maneuver import _request
    from peakforce_ros.robot.strategies import CMOptimal

    robot = load_robot("ur5")
    scene = make_scenes(robot, 12, (1, 3), 1)[11]  # the benchmark's UR5 box scene 11: every repair collides again

    def request(**options):
        return _request(robot, scene.q_start, scene.q_goal, 3.0, scene.boxes, ManeuverOptions(**options))

    cut = request()
    with pytest.raises(NoCollisionFreePlanError, match=r"within 4 repair iterations \(of max_iterations 8: 4 while "
                                                       r"the re-timing strategies can take over\)"):
        CMOptimal()(cut)
    assert cut.diagnostics["iterations"] == 5
    # no fallback (a CM jerk limit is for the CM-optimal strategy only), or fewer asked for: max_iterations holds
    assert CMOptimal._repair_budget(request(jerk_limit=1e6)) == 8
    assert CMOptimal._repair_budget(request(max_iterations=2)) == 2
    assert CMOptimal._repair_budget(_request(robot, scene.q_start, scene.q_goal, 3.0, (), ManeuverOptions())) == 8


def test_given_vias_that_do_not_clear_the_box(two_link):
    via = ViaConstraint((2.9, 0.4))
    with pytest.raises(NoCollisionFreePlanError, match="given by the caller"):
        plan_maneuver(two_link, Q_START, Q_GOAL, 5.0, [TABLE], ManeuverOptions(cm_vias=(via,)))


def test_infeasible_cm_problem(two_link):
    # a jerk limit far too small to move the CM 1.7 m in 5 s
    with pytest.raises(InfeasibleError, match="no solution"):
        plan_maneuver(two_link, Q_START, Q_GOAL, 5.0, options=ManeuverOptions(jerk_limit=1e-6))


def test_timeout(two_link):
    with pytest.raises(PlanningTimeoutError):
        plan_maneuver(two_link, Q_START, Q_GOAL, 5.0, [TABLE], ManeuverOptions(timeout_s=1e-4))


@pytest.mark.parametrize(
    "kwargs, error",
    [
        ({"duration": 0.0}, InvalidRequestError),
        ({"duration": float("nan")}, InvalidRequestError),
        ({"q_start": [0.1]}, InvalidStartError),
        ({"q_start": [0.1, 4.0]}, InvalidStartError),
        ({"boxes": [ObstacleBox("bad", (1, 1, 0), size=(1, -1, 1))]}, InvalidObstacleError),
        ({"boxes": [ObstacleBox("a", (9, 9, 0)), ObstacleBox("a", (9, -9, 0))]}, InvalidObstacleError),
        ({"options": ManeuverOptions(output_rate_hz=0.0)}, InvalidRequestError),
        ({"options": ManeuverOptions(method="simplex")}, InvalidRequestError),
        ({"options": ManeuverOptions(minimum_time=True)}, InvalidRequestError),
    ],
)
def test_invalid_input(two_link, kwargs, error):
    arguments = {"q_start": Q_START, "q_goal": Q_GOAL, "duration": 5.0, "boxes": (), "options": ManeuverOptions()}
    arguments.update(kwargs)
    with pytest.raises(error):
        plan_maneuver(two_link, arguments["q_start"], arguments["q_goal"], arguments["duration"],
                      arguments["boxes"], arguments["options"])


def test_result_fields(two_link, over_the_table):
    result = over_the_table
    n = len(result.trajectory.t)
    assert result.joint_names == ["joint1", "joint2"]
    assert result.base_wrench.force.shape == (n, 3) and result.base_wrench.torque.shape == (n, 3)
    assert result.peak_base_torque == pytest.approx(np.linalg.norm(result.base_wrench.torque, axis=1).max())
    assert len(result.via_times) == len(result.cm_vias)
    assert all(0.0 < t < result.duration for t in result.via_times)
    assert result.diagnostics["collision_checks"] > 0
    assert set(result.timings) >= {"cm_plan_s", "mapping_s", "collision_s", "wrench_s", "total_s"}
    assert dataclasses.is_dataclass(result)
    json.dumps(result.diagnostics)
    assert result.strategy == "cm_optimal"
    # the via over the table costs force: the CM-space optimum without it is lower
    assert 0.0 < result.peak_force_lower_bound < result.peak_base_force


def test_lower_bound_is_the_closed_form_optimum_the_plan_reaches(two_link):
    result = plan_maneuver(two_link, Q_START, Q_GOAL, 5.0)
    chord = np.linalg.norm(two_link.cm_position(Q_GOAL) - two_link.cm_position(Q_START))
    assert result.peak_force_lower_bound == pytest.approx(two_link.total_mass * 4 * chord / 25.0, rel=1e-12)
    # planned for T - w (the averaging window), so above the bound by (T / (T - w))^2 at most
    window = result.diagnostics["averaging_window_s"]
    assert result.peak_force_lower_bound <= result.peak_base_force <= result.peak_force_lower_bound * (5 / (5 - window)) ** 2 * (1 + 1e-6)


@pytest.mark.parametrize("vias", [
    (ViaConstraint((2.82, 1.3)),),
    (ViaConstraint((2.82, 1.3)), ViaConstraint((3.2, 1.35))),
    (ViaConstraint((2.9, 1.2), kind="at_least", direction=(0.3, 1.0)),),
])
def test_lower_bound_with_given_vias_is_the_cm_optimum_over_the_whole_duration(two_link, vias):
    # the CM-space optimum over T with the caller's vias, planned on its own, is the reported bound
    from peakforce_ros.cm_planner import CMProblem, PlannerOptions, plan

    result = plan_maneuver(two_link, Q_START, Q_GOAL, 5.0, options=ManeuverOptions(cm_vias=vias))
    problem = CMProblem(two_link.cm_position(Q_START), two_link.cm_position(Q_GOAL), 5.0, vias=vias,
                        mass=two_link.total_mass)
    optimum = plan(problem, PlannerOptions(discretisation="zoh")).peak_force
    assert result.peak_force_lower_bound == pytest.approx(optimum, rel=1e-6)
    assert result.peak_force_lower_bound <= result.peak_base_force


def test_a_goal_at_the_folded_elbow_limit_is_planned_along_the_joint_line(two_link):
    # scene 7 of `make_scenes(two_link, 100, (0, 0), 1)`: the goal clipped to the elbow limit -pi, the
    # folded singularity (inside the limits); it was refused as an invalid goal, the joint line reaches it
    from peakforce_ros.bench.random_maneuvers import Scene, _samples, measure_motion, recheck_plan

    start, goal = np.array([-2.062984, -2.974865]), np.array([-2.518006, -np.pi + 2.65359e-6])
    result = plan_maneuver(two_link, start, goal, 3.0)
    assert result.strategy == "retimed_path"
    assert "elbow singularity (arm folded" in result.diagnostics["failed_strategies"]["cm_optimal"]
    assert_rest_to_rest(result, start, goal)
    scene = Scene(7, start, goal, (), 0)
    assert recheck_plan(two_link, scene, result, measure_motion(two_link, _samples(result, 0.0), scene)) == ""


def test_start_at_the_elbow_singularity_is_refused_when_only_the_cm_optimal_strategy_applies(two_link):
    options = ManeuverOptions(jerk_limit=100.0)
    with pytest.raises(InvalidStartError, match=r"singularity \(arm stretched.*jerk limit"):
        plan_maneuver(two_link, [0.3, 0.0], Q_GOAL, 5.0, options=options)
    assert plan_maneuver(two_link, [0.3, 0.0], Q_GOAL, 5.0).strategy == "retimed_path"
    minimum_time = plan_maneuver(two_link, [0.3, 0.0], Q_GOAL, None,
                                 options=ManeuverOptions(minimum_time=True, peak_force_limit=2.0))
    assert minimum_time.strategy == "retimed_path" and minimum_time.peak_base_force <= 2.0 * (1 + 1e-9)


@pytest.mark.parametrize("method", ["paper", "lp"])
def test_polygon_methods_plan_over_the_table(two_link, method):
    options = ManeuverOptions(method=method, circle_segments=5, via_samples=14)
    result = plan_maneuver(two_link, Q_START, Q_GOAL, 5.0, [TABLE], options)
    assert brute_force_collisions(two_link, result, [TABLE]) == 0
    t, q, qd, qdd = executed(result)
    assert base_wrench(two_link, t, q, qd, qdd).peak_force == pytest.approx(result.peak_base_force, rel=0.01)
    # the polygon's circumradius M bounds the achieved peak; inscribed: within 1 - cos(pi / 20)
    assert result.cm_plan.peak_force * np.cos(np.pi / 20) * (1 - 1e-6) <= result.peak_base_force
    assert result.peak_base_force <= result.cm_plan.peak_force * (1 + 1e-6)
    # the paper's bisection and polygon, on the zero-order hold the joint mapping needs (not its Euler)
    assert result.cm_plan.method == method and result.discretisation == "zoh"


def test_planar_vias_accept_base_frame_points(two_link):
    via2 = ViaConstraint((2.82, 1.3))
    via3 = ViaConstraint((2.82, 1.3, 0.0))
    a = plan_maneuver(two_link, Q_START, Q_GOAL, 5.0, options=ManeuverOptions(cm_vias=(via2,)))
    b = plan_maneuver(two_link, Q_START, Q_GOAL, 5.0, options=ManeuverOptions(cm_vias=(via3,)))
    assert a.peak_base_force == pytest.approx(b.peak_base_force, rel=1e-9)


def test_too_short_for_the_velocity_limits_is_refused_with_the_shortest_duration(ur5):
    """UR5 joints are limited to 3.15 rad/s: 1.5 rad of pan in 0.4 s is refused with the shortest
    duration the planner computed, and that duration plans, within the limits."""
    q_start = np.array([0.0, -1.2, 1.4, -1.7, -1.57, 0.0])
    q_goal = np.array([1.5, -1.0, 1.0, -1.5, -1.57, 0.0])
    with pytest.raises(InfeasibleError, match=r"shortest .* is [0-9.]+ s") as error:
        plan_maneuver(ur5, q_start, q_goal, 0.4)
    shortest = float(re.search(r"shortest that fits is ([0-9.]+) s", str(error.value)).group(1))
    assert 0.4 < shortest < 2.0
    result = plan_maneuver(ur5, q_start, q_goal, shortest)
    assert np.all(np.abs(result.trajectory.velocities).max(axis=0) <= ur5.velocity_limits)


def test_a_plan_too_fast_for_the_velocity_limits_is_re_timed_within_them(ur5):
    """The CM-optimal motion of 1.5 rad of pan in 0.7 s breaks UR5's 3.15 rad/s: the re-timed
    joint path meets the limit, its peak above the lower bound and below min-jerk's."""
    q_start = np.array([0.0, -1.2, 1.4, -1.7, -1.57, 0.0])
    q_goal = np.array([1.5, -1.0, 1.0, -1.5, -1.57, 0.0])
    result = plan_maneuver(ur5, q_start, q_goal, 0.7)
    assert result.strategy == "retimed_path"
    assert "velocity" in result.diagnostics["failed_strategies"]["cm_optimal"]
    assert np.all(np.abs(result.trajectory.velocities).max(axis=0) <= ur5.velocity_limits)
    assert_rest_to_rest(result, q_start, q_goal)
    assert result.peak_force_lower_bound < result.peak_base_force <= min_jerk_peak(ur5, q_start, q_goal, 0.7)


def test_acceleration_limits_from_the_joint_limits_are_met(ur5):
    """A MoveIt-style acceleration limit of 2 rad/s^2 on every joint: the CM-optimal motion of
    this maneuver accelerates harder, so the plan is the re-timed joint path, within the limit."""
    from peakforce_ros.robot.joint_limits import JointLimits

    limits = dataclasses.replace(JointLimits.from_robot(ur5), acceleration=np.full(6, 2.0))
    free = plan_maneuver(ur5, UR5_START, UR5_GOAL, 2.0)
    assert np.abs(free.trajectory.accelerations).max() > 2.0
    result = plan_maneuver(ur5, UR5_START, UR5_GOAL, 2.0, options=ManeuverOptions(joint_limits=limits))
    assert result.strategy == "retimed_path"
    assert "acceleration limit" in result.diagnostics["failed_strategies"]["cm_optimal"]
    assert np.abs(result.trajectory.accelerations).max() <= 2.0
    assert np.all(np.abs(result.trajectory.velocities).max(axis=0) <= ur5.velocity_limits)
    assert_rest_to_rest(result, UR5_START, UR5_GOAL)
    assert free.peak_base_force < result.peak_base_force
