"""The yardstick: peak base force by RNEA on the quintic resampling agrees with m * a_cm by finite differences."""

import numpy as np
import pinocchio as pin
import pytest

from peakforce_ros.compare.harness import format_table, ours_over_peer, MethodResult
from peakforce_ros.compare.min_jerk import min_jerk_trajectory
from peakforce_ros.compare.trajectory import PeerTrajectory
from peakforce_ros.compare.yardstick import measure
from peakforce_ros.robot import ObstacleBox, RobotModel
from peakforce_ros.scenarios.paper import PAPER_DURATION, PAPER_Q_GOAL, PAPER_Q_START


def _finite_difference_peak(robot, q_of_t, duration, gravity, dt=1e-3):
    """max_t m |a_cm(t) - g| with a_cm from central second differences of pin.centerOfMass."""
    data = robot.model.createData()
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    cm = np.array([np.array(pin.centerOfMass(robot.model, data, q_of_t(ti), False)) for ti in t])
    a_cm = (cm[2:] - 2.0 * cm[1:-1] + cm[:-2]) / dt**2
    return robot.total_mass * np.linalg.norm(a_cm - np.asarray(gravity), axis=1).max()


def _sine_motion(q0, amplitude, period):
    """q(t) = q0 + amplitude sin(2 pi t / period): analytic q, qd, qdd."""
    w = 2.0 * np.pi / period

    def q_of_t(t):
        return q0 + amplitude * np.sin(w * t)

    def samples(t):
        s, c = np.sin(w * t)[:, None], np.cos(w * t)[:, None]
        return q0 + amplitude * s, amplitude * w * c, -amplitude * w**2 * s

    return q_of_t, samples


@pytest.mark.parametrize("name, gravity", [("two_link", (0.0, 0.0, 0.0)), ("ur5", (0.0, 0.0, 0.0)),
                                           ("ur5", (0.0, 0.0, -9.81))])
def test_peak_base_force_agrees_with_finite_differences_of_the_cm(name, gravity):
    robot = RobotModel.paper_two_link() if name == "two_link" else RobotModel.from_example_robot_data(name)
    nq = robot.model.nq
    q0 = np.linspace(0.2, -0.4, nq)
    amplitude = np.linspace(0.6, 0.3, nq)
    duration = 2.0
    q_of_t, samples = _sine_motion(q0, amplitude, period=1.3)
    t = np.linspace(0.0, duration, 201)  # 100 Hz samples, as a planner publishes them
    q, qd, qdd = samples(t)
    trajectory = PeerTrajectory(t, q, qd, qdd, 0.0)
    measured = measure(robot, trajectory, q[0], q[-1], gravity=gravity)
    reference = _finite_difference_peak(robot, q_of_t, duration, gravity)
    assert measured.peak_base_force == pytest.approx(reference, rel=2e-3)
    assert measured.samples == 2001
    assert measured.collision_free


def test_min_jerk_peak_on_the_two_link_arm_matches_finite_differences():
    robot = RobotModel.paper_two_link()
    q0, q1, T = np.array(PAPER_Q_START), np.array(PAPER_Q_GOAL), PAPER_DURATION
    trajectory = min_jerk_trajectory(robot, q0, q1, T)

    def q_of_t(t):
        tau = t / T
        return q0 + (q1 - q0) * tau**3 * (10 - 15 * tau + 6 * tau**2)

    reference = _finite_difference_peak(robot, q_of_t, T, (0.0, 0.0, 0.0))
    assert measure(robot, trajectory, q0, q1).peak_base_force == pytest.approx(reference, rel=1e-3)


def test_collision_with_a_box_in_the_way_is_reported():
    robot = RobotModel.paper_two_link()
    q0, q1 = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    trajectory = min_jerk_trajectory(robot, q0, q1, 1.0)
    # A box at 45 degrees, 6 m out: the stretched arm sweeps through it halfway.
    box = ObstacleBox("wall", (6.0 * np.cos(0.5), 6.0 * np.sin(0.5), 0.0), (0, 0, 0, 1), (0.5, 0.5, 0.5))
    measured = measure(robot, trajectory, q0, q1, boxes=(box,))
    assert not measured.collision_free
    assert 0.2 < measured.first_collision_time < 0.5
    far = ObstacleBox("far", (20.0, 0.0, 0.0), (0, 0, 0, 1), (0.5, 0.5, 0.5))
    assert measure(robot, trajectory, q0, q1, boxes=(far,)).collision_free


def test_table_shows_ratios_ours_over_peer():
    robot = RobotModel.paper_two_link()
    q0, q1 = np.array(PAPER_Q_START), np.array(PAPER_Q_GOAL)
    m_mj = measure(robot, min_jerk_trajectory(robot, q0, q1, 5.0), q0, q1)
    m_fast = measure(robot, min_jerk_trajectory(robot, q0, q1, 2.5), q0, q1)
    results = [MethodResult("two_link", "peakforce", m_fast, 0.1), MethodResult("two_link", "min-jerk", m_mj, 0.0),
               MethodResult("two_link", "ruckig", None, float("nan"), "RuntimeError: boom")]
    ratios = ours_over_peer(results)
    # Half the duration, four times the force.
    assert ratios == {("two_link", "min-jerk"): pytest.approx(4.0, rel=1e-3)}
    table = format_table(results)
    assert "4.000" in table and "failed" in table
    assert format_table(results, markdown=True).startswith("| maneuver | method |")
