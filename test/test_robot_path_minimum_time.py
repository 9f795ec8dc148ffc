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
