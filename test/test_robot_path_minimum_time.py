"""The shortest timing of a fixed joint path within a peak base force limit."""

import dataclasses

import numpy as np
import pytest

from peakforce_ros.errors import InfeasibleError
from peakforce_ros.robot import RobotModel
from peakforce_ros.robot.path_minimum_time import minimum_time_retiming
from peakforce_ros.robot.retiming import retime_min_peak_force, shortest_duration
from peakforce_ros.robot.joint_limits import JointLimits

Q_START = np.array([0.3, -1.2, 1.0, -0.8, 0.6, 0.2])
Q_GOAL = np.array([1.2, -0.4, 0.2, -1.6, 1.3, -0.5])
PATH = np.array([Q_START, Q_GOAL])


@pytest.fixture(scope="module")
def ur5():
    return RobotModel.from_example_robot_data("ur5")


@pytest.mark.parametrize("gravity", [(0.0, 0.0, 0.0), (0.0, 0.0, -9.81)])
def test_the_shortest_timing_within_the_limit_is_found(ur5, gravity):
    weight = ur5.total_mass * np.linalg.norm(gravity)
    limit = weight + 4.0
    timing = minimum_time_retiming(ur5, PATH, limit, gravity)
    assert limit * 0.995 < timing.peak_base_force <= limit * (1 + 1e-9)
    # 0.2 % faster (twice the search's tolerance) the same path cannot keep within the limit
    assert retime_min_peak_force(ur5, PATH, 0.998 * timing.duration, gravity).peak_base_force > limit


def test_a_loose_limit_gives_the_joint_limits_fastest_motion(ur5):
    limits = dataclasses.replace(JointLimits.from_robot(ur5), velocity=np.full(6, 0.5))
    fastest = shortest_duration(ur5, PATH, limits)
    timing = minimum_time_retiming(ur5, PATH, 1e4, limits=limits)
    assert fastest <= timing.duration <= fastest * 1.001
    assert np.abs(timing.trajectory.velocities).max() <= 0.5 + 1e-9


def test_a_limit_below_the_weight_is_refused_naming_it(ur5):
    weight = ur5.total_mass * 9.81
    with pytest.raises(InfeasibleError, match=rf"does not hold the arm at rest: its weight alone is {weight:.6g} N"):
        minimum_time_retiming(ur5, PATH, 0.9 * weight, (0.0, 0.0, -9.81))


@pytest.fixture(scope="module")
def box_scenes(ur5):
    from peakforce_ros.bench.random_maneuvers import make_scenes

    return make_scenes(ur5, 2, (1, 3), 1)  # the random benchmark's first UR5 box scenes


def _recheck(robot, scene, result):
    from peakforce_ros.bench.random_maneuvers import _samples, measure_motion, recheck_plan

    return recheck_plan(robot, scene, result, measure_motion(robot, _samples(result, 0.0), scene))


def test_a_minimum_time_cm_plan_repaired_around_a_box_keeps_its_vias_on_its_own_time_line(ur5, box_scenes):
    # the repair derives vias from the last minimum-time CM plan (1.36 s here): a window past the
    # first guess of the duration (1 s) was refused as an invalid request
    from peakforce_ros.robot import ManeuverOptions, plan_maneuver

    scene = box_scenes[0]
    result = plan_maneuver(ur5, scene.q_start, scene.q_goal, None, boxes=scene.boxes,
                           options=ManeuverOptions(minimum_time=True, peak_force_limit=3.0))
    assert result.strategy == "cm_optimal" and result.diagnostics["derived_vias"] >= 1
    assert result.peak_base_force <= 3.0 * (1 + 1e-6)
    assert _recheck(ur5, scene, result) == ""


def test_a_minimum_time_maneuver_around_boxes_is_timed_along_a_sampled_path(ur5, box_scenes):
    from peakforce_ros.robot import ManeuverOptions, plan_maneuver

    scene = box_scenes[1]
    result = plan_maneuver(ur5, scene.q_start, scene.q_goal, None, boxes=scene.boxes,
                           options=ManeuverOptions(minimum_time=True, peak_force_limit=3.0))
    assert result.strategy == "sampled_path"
    assert 3.0 * 0.99 < result.peak_base_force <= 3.0 * (1 + 1e-9)
    assert result.duration > result.diagnostics["minimum_duration_lower_bound_s"]
    assert "smoothing" not in result.diagnostics  # the smoothing lowers the peak at a fixed duration
    assert _recheck(ur5, scene, result) == ""
