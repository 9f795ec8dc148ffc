"""Force-minimal re-timing of a fixed joint path: closed forms on a slider, limits, gravity, real arms."""

import dataclasses
import math

import numpy as np
import pytest

from peakforce_ros.errors import InfeasibleError, InvalidRequestError
from peakforce_ros.robot import RobotModel, base_wrench, quintic_resample
from peakforce_ros.robot.joint_limits import JointLimits
from peakforce_ros.robot.interpolation import quintic_at
from peakforce_ros.robot.retiming import (DEFAULT_GRIDPOINTS, LIMIT_SAFETY, METHODS, joint_path, retime_min_peak_force,
                                          shortest_duration)
from peakforce_ros.robot.toppra_timing import _TimingProblem, time_optimal_duration
from shipped_robots import shipped_panda
from slider import SLIDER_MASS as MASS
from slider import slider

RATE = 100.0
WINDOW = 1.0 / RATE


def _check_samples(robot, result, q_start, q_goal, duration, gravity=(0.0, 0.0, 0.0), limits=None):
    """What every user of a re-timing relies on: rest to rest, on time, within limits, honest peak."""
    samples = result.trajectory
    assert samples.t[0] == 0.0 and samples.t[-1] == pytest.approx(duration, abs=1e-12)
    assert np.max(np.diff(samples.t)) <= 1.0 / RATE + 1e-12
    np.testing.assert_allclose(samples.positions[0], q_start, atol=1e-9)
    np.testing.assert_allclose(samples.positions[-1], q_goal, atol=1e-9)
    for end in (0, -1):
        np.testing.assert_allclose(samples.velocities[end], 0.0, atol=1e-9)
        np.testing.assert_allclose(samples.accelerations[end], 0.0, atol=1e-9)
    limits = limits or JointLimits.from_robot(robot)
    assert np.all(samples.positions >= limits.lower - 1e-9) and np.all(samples.positions <= limits.upper + 1e-9)
    assert np.all(np.abs(samples.velocities) <= limits.velocity)
    assert np.all(np.abs(samples.accelerations) <= limits.acceleration)
    wrench = base_wrench(robot, samples.t, samples.positions, samples.velocities, samples.accelerations, gravity)
    assert result.peak_base_force == pytest.approx(wrench.peak_force, rel=1e-6)
    # acceleration-continuous output: the controller's quintic interpolation adds next to nothing
    fine = quintic_resample(samples.t, samples.positions, samples.velocities, samples.accelerations, 1000.0)
    assert base_wrench(robot, *fine, gravity).peak_force <= result.peak_base_force * (1.0 + 1e-6)


@pytest.mark.parametrize("method", METHODS)
def test_slider_gets_the_bang_bang_force(method):
    """1 m in 2 s: bang-bang over the averaged duration T - w, peak 4 m d / (T - w)^2."""
    robot = slider()
    result = retime_min_peak_force(robot, [[0.0], [1.0]], 2.0, output_rate_hz=RATE, method=method)
    _check_samples(robot, result, [0.0], [1.0], 2.0)
    assert result.peak_base_force == pytest.approx(4.0 * MASS * 1.0 / (2.0 - WINDOW) ** 2, rel=1e-3)


@pytest.mark.parametrize("method", METHODS)
def test_slider_at_its_velocity_limit_gets_the_trapezoid(method):
    """v_max = 0.6 m/s: bang-bang would reach 1 m/s; the optimum cruises at the limit,
    a = v^2 / (v T - d) (with the imposed limit LIMIT_SAFETY v_max and T - w)."""
    robot = slider(velocity=0.6)
    result = retime_min_peak_force(robot, [[0.0], [1.0]], 2.0, output_rate_hz=RATE, method=method)
    _check_samples(robot, result, [0.0], [1.0], 2.0)
    v = 0.6 * LIMIT_SAFETY
    assert np.abs(result.trajectory.velocities).max() == pytest.approx(v, rel=1e-4)
    assert result.peak_base_force == pytest.approx(MASS * v**2 / (v * (2.0 - WINDOW) - 1.0), rel=1e-3)


@pytest.mark.parametrize("method", METHODS)
def test_slider_with_gravity_along_its_axis(method):
    """|F| = m |a + g| for gravity -g along the axis: accelerate gently against gravity, brake hard
    with it; the optimum p = P / m solves 1/(p - g) + 1/(p + g) = T^2 / (2 d):
    p = 2 d / T^2 + sqrt(4 d^2 / T^4 + g^2)."""
    robot = slider()
    g = 9.81
    result = retime_min_peak_force(robot, [[0.0], [1.0]], 2.0, gravity=(-g, 0.0, 0.0), output_rate_hz=RATE, method=method)
    _check_samples(robot, result, [0.0], [1.0], 2.0, gravity=(-g, 0.0, 0.0))
    T = 2.0 - WINDOW
    p = 2.0 / T**2 + math.sqrt(4.0 / T**4 + g**2)
    assert result.peak_base_force == pytest.approx(MASS * p, rel=1e-3)


@pytest.mark.parametrize("method", METHODS)
def test_too_short_a_duration_is_infeasible_with_the_shortest_that_fits(method):
    """Acceleration limit 0.8 m/s^2: 1 m takes at least 2 sqrt(d / a) = 2.236 s (plus the window)."""
    robot = slider()
    urdf = JointLimits.from_robot(robot)
    limits = dataclasses.replace(urdf, acceleration=np.array([0.8]))
    shortest = shortest_duration(robot, [[0.0], [1.0]], limits, output_rate_hz=RATE)
    assert shortest == pytest.approx(2.0 * math.sqrt(1.0 / (0.8 * LIMIT_SAFETY)) * 1.001 + WINDOW, rel=1e-4)
    # the message rounds up to the millisecond: asking for that duration then fits
    with pytest.raises(InfeasibleError, match=f"shortest that fits is {math.ceil(shortest * 1000) / 1000:.3f} s"):
        retime_min_peak_force(robot, [[0.0], [1.0]], 2.0, limits=limits, output_rate_hz=RATE, method=method)
    for gravity in ((0.0, 0.0, 0.0), (-9.81, 0.0, 0.0), (0.0, 0.0, -9.81)):
        result = retime_min_peak_force(robot, [[0.0], [1.0]], shortest, gravity=gravity, limits=limits,
                                       output_rate_hz=RATE, method=method)
        _check_samples(robot, result, [0.0], [1.0], shortest, gravity=gravity, limits=limits)


@pytest.mark.parametrize("method", METHODS)
def test_velocity_limit_alone_gives_the_shortest_duration(method):
    """TOPP-RA's N uniform stages at the limit, the first and last from or to rest taking twice
    their time: (N + 2) / N d / v."""
    robot = slider(velocity=0.6)
    shortest = shortest_duration(robot, [[0.0], [1.0]], output_rate_hz=RATE)
    n = DEFAULT_GRIDPOINTS
    assert shortest == pytest.approx((n + 2) / n / (0.6 * LIMIT_SAFETY) * 1.001 + WINDOW, rel=1e-6)
    with pytest.raises(InfeasibleError, match="shortest that fits"):
        retime_min_peak_force(robot, [[0.0], [1.0]], 0.95 * shortest, output_rate_hz=RATE, method=method)
    result = retime_min_peak_force(robot, [[0.0], [1.0]], shortest, output_rate_hz=RATE, method=method)
    _check_samples(robot, result, [0.0], [1.0], shortest)


def test_two_link_straight_line_beats_min_jerk_and_keeps_its_path():
    robot = RobotModel.paper_two_link()
    q0, q1 = np.array([0.3, 1.2]), np.array([1.2, 0.6])
    result = retime_min_peak_force(robot, [q0, q1], 5.0, output_rate_hz=RATE)
    _check_samples(robot, result, q0, q1, 5.0)
    fraction = (result.trajectory.positions - q0) / (q1 - q0)
    np.testing.assert_allclose(fraction[:, 0], fraction[:, 1], atol=1e-9)
    # min-jerk on the same line, same duration
    t = result.trajectory.t
    tau = t / 5.0
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = tau**2 * (30 - 60 * tau + 30 * tau**2) / 5.0
    dds = tau * (60 - 180 * tau + 120 * tau**2) / 25.0
    d = q1 - q0
    min_jerk = base_wrench(robot, t, q0 + np.outer(s, d), np.outer(ds, d), np.outer(dds, d)).peak_force
    assert result.peak_base_force < 0.9 * min_jerk


@pytest.mark.parametrize("method", METHODS)
def test_ur5_bent_path_with_gravity_and_acceleration_limits(method):
    robot = RobotModel.from_example_robot_data("ur5")
    q0 = np.array([0.2, -1.2, 1.0, -1.4, -1.5, 0.1])
    q1 = np.array([1.1, -0.6, 0.4, -0.8, -1.0, 0.9])
    waypoints = [q0, 0.5 * (q0 + q1) + np.array([0.3, -0.2, 0.0, 0.2, 0.0, 0.0]), q1]
    limits = dataclasses.replace(JointLimits.from_robot(robot), acceleration=np.full(6, 1.5))
    gravity = (0.0, 0.0, -9.81)
    result = retime_min_peak_force(robot, waypoints, 2.5, gravity=gravity, limits=limits, output_rate_hz=RATE, method=method)
    _check_samples(robot, result, q0, q1, 2.5, gravity=gravity, limits=limits)
    path = joint_path(waypoints)
    # every sample lies on the given path
    s = np.linspace(*path.path_interval, 4001)
    on_path = path(s)
    gaps = np.min(np.linalg.norm(result.trajectory.positions[:, None, :] - on_path[None, :, :], axis=2), axis=1)
    assert gaps.max() < 2e-3
    assert result.peak_base_force > robot.total_mass * 9.81


def test_bad_paths_are_refused_by_name():
    robot = RobotModel.paper_two_link()
    with pytest.raises(InvalidRequestError, match="at least two"):
        retime_min_peak_force(robot, [[0.0, 0.0]], 1.0)
    with pytest.raises(InvalidRequestError, match="zero length"):
        retime_min_peak_force(robot, [[0.1, 0.2], [0.1, 0.2]], 1.0)
    with pytest.raises(InvalidRequestError, match="position limit .* of joint 'joint1'"):
        retime_min_peak_force(robot, [[3.0, 0.5], [3.2, 0.6], [3.0, 0.7]], 1.0)
    with pytest.raises(InvalidRequestError, match="duration"):
        retime_min_peak_force(robot, [[0.1, 0.2], [0.3, 0.4]], -1.0)


@pytest.fixture(scope="module")
def arms():
    """The robots of the fixed paths by name."""
    return {"two_link": RobotModel.paper_two_link(), "ur5": RobotModel.from_example_robot_data("ur5"),
            "panda": shipped_panda()}


# The cone program and the TOPP-RA search solve the same discretised problem, the cone program with the
# force ball itself, TOPP-RA with a circumscribing polytope (at most this much larger radially).
POLYTOPE_ERROR = {"two_link": 1.3e-3, "ur5": 1.3e-2, "panda": 1.3e-2}


def _fixed_paths():
    """(robot name, way-points, duration s, gravity) on which no joint limit binds."""
    ur5_q0 = np.array([0.2, -1.2, 1.0, -1.4, -1.5, 0.1])
    ur5_q1 = np.array([1.1, -0.6, 0.4, -0.8, -1.0, 0.9])
    panda_q0 = np.array([0.1, -0.4, 0.2, -2.0, 0.1, 1.6, 0.5])
    panda_q1 = np.array([0.9, 0.2, -0.3, -1.4, 0.6, 2.2, 1.2])
    return [
        ("two_link", [[0.3, 1.2], [1.2, 0.6]], 2.0, (0.0, 0.0, 0.0)),
        ("ur5", [ur5_q0, ur5_q1], 3.0, (0.0, 0.0, 0.0)),
        ("ur5", [ur5_q0, 0.5 * (ur5_q0 + ur5_q1) + np.array([0.3, -0.2, 0.0, 0.2, 0.0, 0.0]), ur5_q1], 2.5,
         (0.0, 0.0, -9.81)),
        ("panda", [panda_q0, 0.5 * (panda_q0 + panda_q1) + np.array([0.2, 0.1, -0.2, 0.0, 0.0, 0.1, 0.0]), panda_q1],
         3.0, (0.0, 0.0, 0.0)),
    ]


@pytest.mark.parametrize("name, waypoints, duration, gravity", _fixed_paths())
def test_cone_program_finds_the_toppra_search_optimum(name, waypoints, duration, gravity, arms):
    robot = arms[name]
    cone = retime_min_peak_force(robot, waypoints, duration, gravity=gravity, output_rate_hz=RATE, method="cone")
    search = retime_min_peak_force(robot, waypoints, duration, gravity=gravity, output_rate_hz=RATE, method="toppra")
    for result in (cone, search):
        _check_samples(robot, result, waypoints[0], waypoints[-1], duration, gravity=gravity)
    # same optimum: TOPP-RA's bound is the polytope's inscribed radius, its force up to the circumscribed one
    assert search.force_bound * (1.0 - 1e-4) <= cone.force_bound <= search.force_bound * (1.0 + POLYTOPE_ERROR[name])
    # the cone program's timing keeps its bound at the output samples; the search's exceeds it by up to the error
    assert cone.peak_base_force <= cone.force_bound * (1.0 + 1e-3)
    assert cone.peak_base_force <= search.peak_base_force * (1.0 + 1e-4)
    assert cone.toppra_runs == 1


def test_gravity_out_of_the_plane_of_a_planar_arm():
    """The weight is perpendicular to every force the motion adds: |F| = sqrt(W^2 + |m a_cm|^2), so
    the peak is just above the weight, and exactly the bang-bang peak's combination with it."""
    robot = RobotModel.paper_two_link()
    q0, q1 = np.array([0.3, 1.2]), np.array([1.2, 0.6])
    gravity = (0.0, 0.0, -9.81)
    flat = retime_min_peak_force(robot, [q0, q1], 3.0, output_rate_hz=RATE)
    result = retime_min_peak_force(robot, [q0, q1], 3.0, gravity=gravity, output_rate_hz=RATE)
    _check_samples(robot, result, q0, q1, 3.0, gravity=gravity)
    weight = robot.total_mass * 9.81
    assert result.peak_base_force == pytest.approx(math.hypot(weight, flat.peak_base_force), rel=1e-4)


def test_a_slow_maneuver_with_gravity_is_timed_by_the_toppra_search_below_the_weight():
    """Out-of-plane gravity: TOPP-RA's polytope (a sphere of normals) circumscribes the force ball, so a
    slow maneuver needs a polytope bound below the weight; the search reaches it and matches the cone
    program's optimum within the polytope's radial error (it used to stop at the weight, 4.3 s short of 5 s)."""
    robot = RobotModel.paper_two_link()
    q0, q1 = np.array([0.3, 1.2]), np.array([1.2, 0.6])
    gravity = (0.0, 0.0, -9.81)
    search = retime_min_peak_force(robot, [q0, q1], 5.0, gravity=gravity, output_rate_hz=RATE, method="toppra")
    cone = retime_min_peak_force(robot, [q0, q1], 5.0, gravity=gravity, output_rate_hz=RATE, method="cone")
    _check_samples(robot, search, q0, q1, 5.0, gravity=gravity)
    weight = robot.total_mass * 9.81
    sphere_error = POLYTOPE_ERROR["ur5"]  # the sphere of normals, as for the spatial arms
    assert weight / (1.0 + sphere_error) <= search.force_bound < weight
    assert cone.peak_base_force <= search.peak_base_force * (1.0 + 1e-4)
    assert search.peak_base_force <= cone.peak_base_force * (1.0 + sphere_error)


def test_shortest_duration_without_acceleration_limits_is_toppra_s(arms):
    """The closed form (the velocity bound at every inner grid point) against a TOPP-RA run."""
    q0 = np.array([0.2, -1.2, 1.0, -1.4, -1.5, 0.1])
    waypoints = [q0, q0 + np.array([0.9, 0.4, -0.6, 0.6, 0.5, 0.8]), q0 + np.array([1.5, 0.2, -0.9, 1.2, 0.4, 1.1])]
    path = joint_path(waypoints)
    ur5 = arms["ur5"]
    limits = JointLimits.from_robot(ur5)
    toppra_run, _, _ = _TimingProblem(ur5, path, (0.0, 0.0, 0.0), limits, DEFAULT_GRIDPOINTS, "interpolation",
                                      with_force=False).solve()
    assert time_optimal_duration(ur5, path, limits) == pytest.approx(toppra_run, rel=1e-6)


def test_unknown_method_is_refused_by_name():
    with pytest.raises(InvalidRequestError, match="'fastest'"):
        retime_min_peak_force(slider(), [[0.0], [1.0]], 2.0, method="fastest")


def _densified_polyline():
    """A densified polyline through four corners (the planner's near-optimal joint paths are such):
    its natural spline bends hardest at its 25 knots."""
    q0 = np.array([0.2, -1.2, 1.0, -1.4, -1.5, 0.1])
    corners = q0 + np.array([[0.0] * 6, [0.4, 0.3, -0.2, 0.1, 0.2, 0.3], [0.5, 0.8, -0.3, 0.5, 0.1, 0.6],
                             [1.0, 0.9, -0.6, 0.6, 0.5, 0.8]])
    fine = np.linspace(0.0, len(corners) - 1.0, 8 * (len(corners) - 1) + 1)
    return joint_path(np.column_stack([np.interp(fine, np.arange(len(corners)), corners[:, j]) for j in range(6)]))


def _interpolated_peak(robot, trajectory, rate_hz):
    """The base force peak (N) of the controller's quintic interpolation of ``trajectory`` at ``rate_hz``."""
    _, q, qd, qdd = quintic_resample(trajectory.t, trajectory.positions, trajectory.velocities,
                                     trajectory.accelerations, rate_hz)
    return base_wrench(robot, np.arange(len(q)), q, qd, qdd).peak_force


def test_the_grid_through_the_spline_knots_keeps_the_peak_near_the_bound(arms):
    """With the knots in the grid the output's peak is within 2 % of the bound (1.41 %: the bound holds at
    the grid points of a timing with steps in path acceleration, the output is its acceleration-continuous
    average as the controller interpolates it); on the uniform grid alone it exceeds it by 7.4 %."""
    path = _densified_polyline()
    through_knots = retime_min_peak_force(arms["ur5"], path, 3.0, output_rate_hz=RATE)
    uniform = retime_min_peak_force(arms["ur5"], path, 3.0, output_rate_hz=RATE,
                                    gridpoints=np.linspace(*path.path_interval, DEFAULT_GRIDPOINTS + 1))
    assert through_knots.peak_base_force <= through_knots.force_bound * 1.02
    assert uniform.peak_base_force > uniform.force_bound * 1.05
    assert through_knots.peak_base_force < 0.95 * uniform.peak_base_force


@pytest.mark.parametrize("uniform_grid", [False, True])
def test_the_reported_peak_is_the_peak_of_the_controllers_interpolation(arms, uniform_grid):
    """The output gets a sample where the base force of its quintic interpolation peaks between samples:
    at 10 kHz the interpolation peaks at the reported force to 1e-5 and never above it, nor at 1 kHz (without
    that sample the interpolation at 1 kHz peaked 0.9 % above the reported force on the grid through the
    knots, where it smooths over the spline's corners). The sample leaves the interpolation as it was."""
    ur5 = arms["ur5"]
    path = _densified_polyline()
    grid = np.linspace(*path.path_interval, DEFAULT_GRIDPOINTS + 1) if uniform_grid else DEFAULT_GRIDPOINTS
    result = retime_min_peak_force(ur5, path, 3.0, output_rate_hz=RATE, gridpoints=grid)
    samples = result.trajectory
    reported = result.peak_base_force
    assert base_wrench(ur5, samples.t, samples.positions, samples.velocities, samples.accelerations).peak_force == \
        pytest.approx(reported, rel=1e-12)
    fine = np.linspace(0.0, 3.0, 30001)
    _, q, qd, qdd = quintic_at(samples.t, samples.positions, samples.velocities, samples.accelerations, fine)
    interpolated = base_wrench(ur5, fine, q, qd, qdd).force_norm
    assert np.max(interpolated) == pytest.approx(reported, rel=1e-5)
    assert np.max(interpolated) <= reported * (1.0 + 1e-9)
    assert _interpolated_peak(ur5, samples, 1000.0) <= reported * (1.0 + 1e-9)
    # the uniform samples without the peak sample interpolate to the same motion
    uniform = np.abs(samples.t / WINDOW - np.round(samples.t / WINDOW)) < 1e-9
    assert np.count_nonzero(~uniform) <= 1
    _, q_u, qd_u, qdd_u = quintic_at(samples.t[uniform], samples.positions[uniform], samples.velocities[uniform],
                                     samples.accelerations[uniform], fine)
    np.testing.assert_allclose(q_u, q, atol=1e-12)
    np.testing.assert_allclose(qdd_u, qdd, atol=1e-8)



def test_a_peak_bar_below_the_samples_peak_leaves_out_the_search_between_them(arms):
    """A caller that refuses a timing whose peak is not below ``peak_bar`` gets the output samples' own
    peak when it reaches the bar (``peak_searched`` False, no sample added): a lower bound of the full
    search's peak, on the same samples; a bar above the peak changes nothing."""
    ur5 = arms["ur5"]
    path = _densified_polyline()
    full = retime_min_peak_force(ur5, path, 3.0, output_rate_hz=RATE)
    assert full.peak_searched
    uniform = np.abs(full.trajectory.t / WINDOW - np.round(full.trajectory.t / WINDOW)) < 1e-9
    samples_peak = base_wrench(ur5, full.trajectory.t[uniform], full.trajectory.positions[uniform],
                               full.trajectory.velocities[uniform], full.trajectory.accelerations[uniform]).peak_force
    assert samples_peak < full.peak_base_force  # (the search found a higher peak between the samples)
    barred = retime_min_peak_force(ur5, path, 3.0, output_rate_hz=RATE, peak_bar=0.5 * samples_peak)
    assert not barred.peak_searched
    assert barred.peak_base_force == samples_peak and len(barred.trajectory.t) == np.count_nonzero(uniform)
    np.testing.assert_array_equal(barred.trajectory.positions, full.trajectory.positions[uniform])
    above = retime_min_peak_force(ur5, path, 3.0, output_rate_hz=RATE, peak_bar=2.0 * full.peak_base_force)
    assert above.peak_searched and above.peak_base_force == full.peak_base_force
    np.testing.assert_array_equal(above.trajectory.t, full.trajectory.t)

def test_the_peak_sample_is_found_inside_a_suspect_interval_away_from_the_sampled_maxima():
    """Samples whose quintic interpolation bulges inside two intervals (one sample moved by 1 urad, as the
    interpolation departs from the motion where the path has a spline knot) on the flank of the sampled
    force's peak (5.6 % below it): searched as suspects, the intervals give the interpolation's true peak
    (a 100 kHz reference, to 1e-6) as a new sample, and the interpolation stays as it was; not searched, the bulge
    is missed."""
    from peakforce_ros.robot.retiming import with_peak_sample

    robot = RobotModel.paper_two_link()
    t = np.linspace(0.0, 2.0, 201)
    s = t / 2.0
    dq = np.array([0.3, 0.6])
    q = np.array([0.2, -2.0]) + np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, dq)
    qd = np.outer((30 * s**2 - 60 * s**3 + 30 * s**4) / 2.0, dq)
    qdd = np.outer((60 * s - 180 * s**2 + 120 * s**3) / 4.0, dq)
    q[150] += 1e-6  # t = 1.5 s; min-jerk's force peaks at 1.61 s here
    force = base_wrench(robot, t, q, qd, qdd).force_norm
    fine = np.linspace(1.49, 1.51, 2001)
    _, q_f, qd_f, qdd_f = quintic_at(t, q, qd, qdd, fine)
    reference = base_wrench(robot, fine, q_f, qd_f, qdd_f).force_norm.max()
    assert reference > 1.03 * force.max()  # the bulge is the motion's peak; the samples do not show it
    missed = with_peak_sample(robot, t, q, qd, qdd, force)  # (a sample at min-jerk's own smooth peak only)
    assert missed[4] == pytest.approx(force.max(), rel=1e-4) and missed[4] < reference / 1.03
    t_new, q_new, qd_new, qdd_new, peak = with_peak_sample(robot, t, q, qd, qdd, force, suspects=[149, 150])
    added = np.setdiff1d(t_new, t)
    assert len(t_new) == len(t) + 1 and 1.49 < added[0] < 1.51
    assert peak == pytest.approx(reference, rel=1e-6)  # (the reference: a 10 us grid)
    _, q_again, _, qdd_again = quintic_at(t_new, q_new, qd_new, qdd_new, fine)
    np.testing.assert_allclose(q_again, q_f, atol=1e-12)
    np.testing.assert_allclose(qdd_again, qdd_f, rtol=1e-7, atol=1e-7)


def test_the_cone_program_reuses_its_solver_with_the_same_answers():
    """A second program with the same sparsity pattern (the same path, another duration) updates the solver
    set up for the first one: its timing is a new solver's, bit for bit."""
    from peakforce_ros.robot import cone_timing
    from peakforce_ros.robot.path_dynamics import imposed_joint_bounds
    from peakforce_ros.robot.path_timing import timing_grid

    robot = shipped_panda()
    q0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])
    path = joint_path(np.array([q0, q0 + 0.4, q0 + np.array([0.8, 0.2, -0.3, 0.5, 0.1, -0.2, 0.3])]))
    grid = timing_grid(path, DEFAULT_GRIDPOINTS)
    velocity, acceleration = imposed_joint_bounds(JointLimits.from_robot(robot))

    def timing(duration):
        return cone_timing.min_force_timing_cone(robot, path, duration, np.zeros(3), velocity, acceleration, grid)

    timing(3.0)
    kept = len(cone_timing._KEPT.solvers)
    reused = timing(2.5)
    assert len(cone_timing._KEPT.solvers) == kept  # the same pattern: no new solver
    cone_timing._KEPT.solvers.clear()
    fresh = timing(2.5)
    assert np.array_equal(reused.speeds, fresh.speeds) and reused.force_bound == fresh.force_bound
