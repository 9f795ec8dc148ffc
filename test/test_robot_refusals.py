"""Refusals that say what is true: a sampled path too long for the duration is not the last word, a local
solver's failure is neither GOAL_UNREACHABLE nor NO_COLLISION_FREE_PLAN."""

import dataclasses
import math
import re

import numpy as np
import pytest

from peakforce_ros.bench.random_maneuvers import Scene, _samples, load_robot, measure_motion, recheck_plan
from peakforce_ros.errors import InfeasibleError, InvalidRequestError
from peakforce_ros.robot import ManeuverOptions, ObstacleBox, RobotModel, plan_maneuver
from peakforce_ros.robot import maneuver, strategies

# scene 83 of `make_scenes(ur5, 100, (1, 3), 1)`: three boxes over the forearm's straight motion; the
# first three RRTConnect paths (seeds 0-2) detour 12-20 rad and need 3.4-5.1 s under the velocity
# limits, the fifth (seed 4) 2.5 s. It was refused as "3 s is too short for the joint limits".
UR5_START = [0.17309160126553103, 4.766774674801436, -1.0478439226993288, -2.5614534219714242,
             3.6738555022419686, -5.607092598318905]
UR5_GOAL = [0.38748297024166267, 5.37920533280405, -0.1760170673153738, -1.3688846780362767,
            3.5487292321012984, -4.855471847290059]
UR5_BOXES = (
    ObstacleBox("box0", (-0.02369516708381538, 0.08804475842743717, 0.9476339593292827), size=(0.08866758345165858,) * 3),
    ObstacleBox("box1", (0.06045322399570789, 0.13668154221431744, 0.9345961606366948), size=(0.06906652476372949,) * 3),
    ObstacleBox("box2", (0.040916434412563665, 0.11814367359862656, 0.8639040183360446), size=(0.06056176638796118,) * 3),
)


@pytest.fixture(scope="module")
def ur5():
    return load_robot("ur5")


@pytest.fixture
def roomy_sampling(monkeypatch):
    # the sampling budget is wall time: a generous one keeps the seeds tried independent of the load
    monkeypatch.setattr(strategies, "SAMPLING_BUDGET_S", 60.0)


def test_further_seeds_are_sampled_while_every_path_is_too_long(ur5, roomy_sampling, monkeypatch):
    # OMPL's paths as they are (no shortening) and three seeds first, as described above
    monkeypatch.setattr(strategies, "SAMPLING_SEEDS", 3)
    monkeypatch.setattr(strategies, "SAMPLING_SHORTEN_S", 0.0)
    # the sampled strategy's seeds are the subject: the clear-path rescue (which wins here, the sampled
    # plan being 7.4x the CM lower bound) is kept out
    monkeypatch.setattr(maneuver, "CLEAR_PATH_RESCUE_FACTOR", math.inf)
    result = plan_maneuver(ur5, UR5_START, UR5_GOAL, 3.0, boxes=UR5_BOXES)
    assert result.strategy == "sampled_path"
    assert result.diagnostics["sampled_seeds"] > strategies.SAMPLING_SEEDS
    scene = Scene(83, np.array(UR5_START), np.array(UR5_GOAL), UR5_BOXES, 0)
    assert recheck_plan(ur5, scene, result, measure_motion(ur5, _samples(result, 0.0), scene)) == ""


def test_when_every_sampled_path_is_too_long_the_refusal_says_so_and_offers_the_fastest(ur5, roomy_sampling,
                                                                                        monkeypatch):
    monkeypatch.setattr(strategies, "SAMPLING_MAX_SEEDS", 3)
    # the sampled strategy's refusal: without the clear-path rescue, which plans this request (below)
    monkeypatch.setattr(maneuver, "_clear_path_rescue", lambda request, limits, best: best)
    with pytest.raises(InfeasibleError, match=r"too short for the joint limits along every collision-free joint path "
                                              r"found \(3 sampled by RRTConnect, 3 seeds.*fastest of them fits in "
                                              r"(\d\.\d+) s") as refusal:
        plan_maneuver(ur5, UR5_START, UR5_GOAL, 1.0, boxes=UR5_BOXES)
    offered = float(refusal.value.args[0].rsplit("fits in ", 1)[1].split(" s")[0])
    # the fastest of seeds 0-2: at most seed 0's 3.443 s time-optimal (+1 %), and not below the 1 s asked for
    assert 1.0 < offered <= 3.478
    monkeypatch.undo()
    monkeypatch.setattr(strategies, "SAMPLING_MAX_SEEDS", 3)
    monkeypatch.setattr(strategies, "SAMPLING_BUDGET_S", 60.0)
    # the straight joint line pushed clear of the boxes fits in the 1 s: planned, honest
    result = plan_maneuver(ur5, UR5_START, UR5_GOAL, 1.0, boxes=UR5_BOXES)
    assert result.strategy == "clear_path" and result.diagnostics["clear_path_rescue"]["won"]
    scene = Scene(83, np.array(UR5_START), np.array(UR5_GOAL), UR5_BOXES, 0)
    assert recheck_plan(ur5, scene, result, measure_motion(ur5, _samples(result, 0.0), scene)) == ""


# scene 9 of `make_scenes(ur5, 100, (0, 0), 1)`: the straight CM line passes within 7 cm of the base
# axis, where the SCP finds no joint path whose CM follows it (the closest keeps it 1.5 cm off)
UR5_AXIS_START = [-1.662536239714684, -4.9042188500295785, -1.8645883699714936, -2.716767784347785,
                  -2.3356623525087974, -2.3493098932168173]
UR5_AXIS_GOAL = [-1.478456920707599, -3.7721629085421675, -1.205394446154537, -2.0180463087330525,
                 -1.7134179512138055, -2.116539339959802]


def test_a_cm_path_the_local_joint_path_solver_does_not_follow_is_not_called_unreachable(ur5):
    # a CM jerk limit is served by the CM-optimal strategy alone, so its failure is the answer
    options = ManeuverOptions(jerk_limit=1e3)
    with pytest.raises(InfeasibleError, match=r"no joint path .* whose CM follows the CM path: .*a local method"):
        plan_maneuver(ur5, UR5_AXIS_START, UR5_AXIS_GOAL, 3.0, options=options)
    result = plan_maneuver(ur5, UR5_AXIS_START, UR5_AXIS_GOAL, 3.0)  # the goal is reachable
    assert result.strategy == "retimed_path"
    scene = Scene(9, np.array(UR5_AXIS_START), np.array(UR5_AXIS_GOAL), (), 0)
    assert recheck_plan(ur5, scene, result, measure_motion(ur5, _samples(result, 0.0), scene)) == ""


def test_a_minimum_time_maneuver_the_cm_optimal_strategy_cannot_map_is_timed_along_a_fixed_joint_path(ur5):
    """Where no joint path follows the minimum-time CM path, the shortest timing of a fixed joint path within
    the force limit answers: at most the limit, no shorter than the CM-space minimum time, and the same
    path 0.2 % faster would break the limit (the search's tolerance is 0.1 %)."""
    from peakforce_ros.robot.retiming import retime_min_peak_force

    limit = 5.0
    options = ManeuverOptions(minimum_time=True, peak_force_limit=limit)
    result = plan_maneuver(ur5, UR5_AXIS_START, UR5_AXIS_GOAL, None, options=options)
    assert result.strategy == "retimed_path"
    assert "whose CM follows the CM path" in result.diagnostics["failed_strategies"]["cm_optimal"]
    assert limit * 0.99 < result.peak_base_force <= limit * (1 + 1e-9)
    assert result.peak_force_lower_bound == result.peak_base_force
    bound = result.diagnostics["minimum_duration_lower_bound_s"]
    assert bound < result.duration < 1.3 * bound
    scene = Scene(9, np.array(UR5_AXIS_START), np.array(UR5_AXIS_GOAL), (), 0)
    assert recheck_plan(ur5, scene, result, measure_motion(ur5, _samples(result, 0.0), scene)) == ""
    label = result.diagnostics["retimed_path"]
    assert label in ("straight joint line", "joint path nearest the CM-optimal one")
    if label == "straight joint line":
        faster = retime_min_peak_force(ur5, np.array([UR5_AXIS_START, UR5_AXIS_GOAL]), 0.998 * result.duration)
        assert faster.peak_base_force > limit


def test_a_cm_solver_that_did_not_converge_is_not_a_missing_collision_free_plan(monkeypatch):
    two_link = RobotModel.paper_two_link()
    table = ObstacleBox("table", (7.6, -1.0, 0.0), size=(2.8, 2.0, 1.0))
    original = strategies.CMOptimal._plan_cm

    def failing_with_vias(request, vias):  # the solver stops without a verdict once vias are derived
        plan = original(request, vias)
        if not vias:
            return plan
        return dataclasses.replace(plan, feasible=False, reason=f"stopped {strategies.CM_SOLVER_FAILED}")

    monkeypatch.setattr(strategies.CMOptimal, "_plan_cm", staticmethod(failing_with_vias))
    options = ManeuverOptions(jerk_limit=1e6)  # the CM-optimal strategy alone
    with pytest.raises(InfeasibleError, match=r"the CM solver did not converge: stopped \(solver status: failed\)"):
        plan_maneuver(two_link, [0.2389, -2.2374], [0.5641, -0.9799], 5.0, [table], options)


def test_a_seed_without_a_clear_spline_lets_the_next_seed_try(roomy_sampling):
    # scene 78 of `make_scenes(two_link, 100, (1, 3), 1)`: no spline through seed 0's RRTConnect path
    # stays clear of the boxes (after 0.6 s); it was the answer, as if RRTConnect had found nothing in 5 s
    two_link = RobotModel.paper_two_link()
    start, goal = np.array([-2.166311282877258, -0.2644641616340917]), np.array([-2.5865122310266795, -0.7245738933277989])
    boxes = (ObstacleBox("box0", (-4.178852840171402, -3.0440059101716495, 0.0), size=(0.24262589663529055,) * 3),
             ObstacleBox("box1", (-3.8724199652826554, -3.3394482029571333, 0.0), size=(0.5949853239946036,) * 3))
    result = plan_maneuver(two_link, start, goal, 3.0, boxes=boxes)
    assert result.strategy == "sampled_path" and result.diagnostics["sampled_seed"] > 0
    scene = Scene(78, start, goal, boxes, 0)
    assert recheck_plan(two_link, scene, result, measure_motion(two_link, _samples(result, 0.0), scene)) == ""


@pytest.mark.parametrize("gravity", ["down", [[0.0, 0.0, -9.8]], (0.0, -9.8), (0.0, 0.0, float("inf")), None])
def test_gravity_that_is_not_three_finite_numbers_is_refused_naming_it(gravity):
    with pytest.raises(InvalidRequestError, match=r"gravity must be 3 finite numbers \(m/s\^2, base frame\), got "
                       + re.escape(repr(gravity))):
        ManeuverOptions(gravity=gravity).validated()
