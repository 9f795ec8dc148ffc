"""The min-jerk, ruckig and TOPP-RA peers: rest to rest between the requested configurations, on time."""

import numpy as np
import pytest

from peakforce_ros.scenarios.paper import PAPER_DURATION, PAPER_Q_GOAL, PAPER_Q_START
from peakforce_ros.compare.min_jerk import min_jerk_trajectory
from peakforce_ros.compare.ruckig_peer import ruckig_trajectory
from peakforce_ros.compare.toppra_peer import joint_path_from_samples, toppra_trajectory
from peakforce_ros.compare.yardstick import measure
from peakforce_ros.robot import RobotModel
from slider import slider

Q0 = np.array(PAPER_Q_START)
Q1 = np.array(PAPER_Q_GOAL)


@pytest.fixture(scope="module")
def two_link():
    return RobotModel.paper_two_link()


def _assert_rest_to_rest(trajectory, q_start, q_goal, duration, duration_tol, smooth_ends=True):
    assert trajectory.t[0] == 0.0
    assert abs(trajectory.duration - duration) <= duration_tol
    np.testing.assert_allclose(trajectory.positions[0], q_start, atol=1e-9)
    np.testing.assert_allclose(trajectory.positions[-1], q_goal, atol=1e-6)
    for end in (0, -1):
        np.testing.assert_allclose(trajectory.velocities[end], 0.0, atol=1e-9)
        if smooth_ends:  # a time-optimal (bang-bang) retiming starts and stops at full acceleration
            np.testing.assert_allclose(trajectory.accelerations[end], 0.0, atol=1e-9)


def test_min_jerk_is_the_quintic_from_rest_to_rest(two_link):
    trajectory = min_jerk_trajectory(two_link, Q0, Q1, PAPER_DURATION, sample_rate_hz=100.0)
    _assert_rest_to_rest(trajectory, Q0, Q1, PAPER_DURATION, 1e-12)
    assert len(trajectory.t) == 501
    # Halfway there at half time, peak speed 15/8 d/T there, peak acceleration 10/sqrt(3) d/T^2.
    d = Q1 - Q0
    np.testing.assert_allclose(trajectory.positions[250], Q0 + 0.5 * d, atol=1e-12)
    np.testing.assert_allclose(trajectory.velocities[250], 1.875 * d / PAPER_DURATION, atol=1e-12)
    peak = np.abs(trajectory.accelerations).max(axis=0)
    np.testing.assert_allclose(peak, 10.0 / np.sqrt(3.0) * np.abs(d) / PAPER_DURATION**2, rtol=1e-3)


@pytest.mark.parametrize("synchronization", ["time", "phase"])
def test_ruckig_is_rest_to_rest_with_the_requested_duration(two_link, synchronization):
    trajectory = ruckig_trajectory(two_link, Q0, Q1, PAPER_DURATION, synchronization=synchronization)
    _assert_rest_to_rest(trajectory, Q0, Q1, PAPER_DURATION, 1e-5)
    assert trajectory.duration <= PAPER_DURATION
    # The profile keeps the scaled limits it was bisected on (jerk-limited, not a quintic).
    scale = trajectory.info["limit_scale"]
    v_limit = scale * 10.0  # the URDF's velocity limit of both joints (rad/s)
    a_limit = trajectory.info["accel_ratio"] * v_limit
    assert np.abs(trajectory.velocities).max() <= v_limit * (1 + 1e-9)
    assert np.abs(trajectory.accelerations).max() <= a_limit * (1 + 1e-9)
    assert np.abs(trajectory.accelerations).max() >= 0.99 * a_limit


def test_ruckig_phase_synchronisation_stays_on_the_straight_joint_line(two_link):
    trajectory = ruckig_trajectory(two_link, Q0, Q1, PAPER_DURATION, synchronization="phase")
    fraction = (trajectory.positions - Q0) / (Q1 - Q0)
    np.testing.assert_allclose(fraction[:, 0], fraction[:, 1], atol=1e-9)


def test_toppra_bisection_matches_the_duration(two_link):
    trajectory = toppra_trajectory(two_link, Q0, Q1, PAPER_DURATION)
    _assert_rest_to_rest(trajectory, Q0, Q1, PAPER_DURATION, 1e-4 * PAPER_DURATION, smooth_ends=False)
    # Straight joint line: every sample on it.
    fraction = (trajectory.positions - Q0) / (Q1 - Q0)
    np.testing.assert_allclose(fraction[:, 0], fraction[:, 1], atol=1e-9)
    # The executed peak is the bound TOPP-RA was given, up to the 64-gon and its grid.
    peak = measure(two_link, trajectory, Q0, Q1).peak_base_force
    assert peak == pytest.approx(trajectory.info["force_bound"], rel=0.03)


def test_toppra_on_a_slider_finds_the_bang_bang_force():
    """One prismatic joint of 2 kg, 1 m in 2 s: the minimal peak force is 4 m d / T^2 = 2 N."""
    trajectory = toppra_trajectory(slider(), np.array([0.0]), np.array([1.0]), 2.0)
    assert trajectory.duration == pytest.approx(2.0, rel=1e-4)
    # The bound and the samples' own peak: the 200-direction polytope is within 0.1 % of the ball
    # along x, the 200-stage grid adds about 0.5 %.
    assert trajectory.info["force_bound"] == pytest.approx(2.0, rel=0.01)
    assert 2.0 * np.abs(trajectory.accelerations).max() == pytest.approx(2.0, rel=0.01)


def test_toppra_retimes_a_given_path_through_its_samples(two_link):
    # A bent joint path: the min-jerk line bowed in joint 1.
    s = np.linspace(0.0, 1.0, 201)[:, None]
    positions = Q0 + s * (Q1 - Q0) + np.sin(np.pi * s) * np.array([0.3, 0.0])
    path = joint_path_from_samples(positions)
    trajectory = toppra_trajectory(two_link, Q0, Q1, PAPER_DURATION, path=path)
    _assert_rest_to_rest(trajectory, Q0, Q1, PAPER_DURATION, 1e-4 * PAPER_DURATION, smooth_ends=False)
    mid = trajectory.positions[np.argmin(np.abs(trajectory.positions[:, 1] - 0.5 * (Q0[1] + Q1[1])))]
    assert mid[0] > 0.5 * (Q0[0] + Q1[0]) + 0.25


@pytest.mark.parametrize("directions, radial_error", [(200, 0.0189), (300, 0.0125)])
def test_force_polytope_circumscribes_the_ball_within_its_stated_radial_error(directions, radial_error):
    # |F| <= F_max is replaced by {F : n_i . F <= F_max}; its farthest vertex is 1/d from the
    # centre, d the smallest distance of a facet of the normals' convex hull (the polar polytope).
    # README and robot/toppra_timing.py state these errors (the peer uses 200, the robot layer 300).
    from scipy.spatial import ConvexHull

    from peakforce_ros.compare.toppra_peer import force_directions

    ur5 = RobotModel.from_example_robot_data("ur5")
    normals = force_directions(ur5, (0.0, 0.0, 0.0), sphere_directions=directions)
    assert normals.shape == (directions, 3)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)
    hull = ConvexHull(normals)
    assert 1.0 / (-hull.equations[:, 3]).min() - 1.0 == pytest.approx(radial_error, abs=5e-5)
