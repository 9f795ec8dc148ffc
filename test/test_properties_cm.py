"""Property tests (hypothesis) on the pure layers: plans never break their own constraints, and the
peak they report is the peak of the trajectory they return.

CM planner (:func:`peakforce_ros.cm_planner.plan`): random feasible problems (2-D or 3-D, 0-2 vias
of either kind, optional gravity, any mass), methods exact and lp. A double integrator with free
accelerations meets any vias in order at free times, so every drawn problem is feasible.
Robot layer (:func:`peakforce_ros.robot.plan_maneuver`): random paper two-link maneuvers inside the
reachable annulus; the reported peak base force is recomputed from the returned joint trajectory
with Pinocchio (m_total times the CM acceleration, no gravity).
Examples are bounded so the module runs in a few seconds.
"""

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from peakforce_ros.cm_planner import CMProblem, PlannerOptions, ViaConstraint, plan
from peakforce_ros.cm_planner.peak_bounds import polygon_facets
from peakforce_ros.cm_planner.problem import via_satisfied
from peakforce_ros.robot import ManeuverOptions, RobotModel, plan_maneuver

#: Solver tolerance (Clarabel and HiGHS are set to 1e-9 relative; allow headroom), relative to the problem scale.
SOLVER_TOLERANCE = 1e-6

coordinate = st.floats(-5.0, 5.0, allow_nan=False)


@st.composite
def cm_problems(draw):
    dim = draw(st.sampled_from([2, 3]))
    point = st.lists(coordinate, min_size=dim, max_size=dim)
    start, goal = np.array(draw(point)), np.array(draw(point))
    duration = draw(st.floats(0.3, 10.0))
    vias = []
    for _ in range(draw(st.integers(0, 2))):
        position = np.array(draw(point))
        if draw(st.booleans()):
            vias.append(ViaConstraint(position=position))
        else:
            direction = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=dim, max_size=dim)))
            if np.linalg.norm(direction) < 0.1:
                direction = np.eye(dim)[-1]
            vias.append(ViaConstraint(position=position, kind="at_least", direction=direction))
    gravity = draw(st.one_of(st.none(), st.lists(st.floats(-10.0, 10.0), min_size=dim, max_size=dim)))
    mass = draw(st.floats(0.1, 20.0))
    return CMProblem(start=start, goal=goal, duration=duration, vias=tuple(vias), mass=mass, gravity=gravity)


@st.composite
def planner_options(draw):
    method = draw(st.sampled_from(["exact", "lp"]))
    time_steps = draw(st.sampled_from([None, 12, 40]))
    via_samples = draw(st.sampled_from([None, 4]))
    segments = draw(st.integers(1, 6)) if method == "lp" else 5
    return PlannerOptions(method=method, circle_segments=segments, time_steps=time_steps, via_samples=via_samples)


def scale(problem: CMProblem) -> float:
    """Length scale of a problem (m): the spread of its start, goal and via positions."""
    points = [problem.start, problem.goal] + [via.position for via in problem.vias]
    return max(1.0, float(np.ptp(np.array(points), axis=0).max()))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problem=cm_problems(), options=planner_options())
def test_random_cm_plans_keep_their_own_constraints(problem, options):
    result = plan(problem, options)
    assert result.feasible, result.reason
    length = scale(problem)
    position_tolerance = SOLVER_TOLERANCE * length
    c, v, a = result.sample(np.array([0.0, problem.duration]))
    # start and goal, at rest (rest-to-rest problems), in continuous time under the returned controls
    np.testing.assert_allclose(c[0], problem.start, atol=position_tolerance)
    np.testing.assert_allclose(v[0], 0.0, atol=position_tolerance / problem.duration)
    np.testing.assert_allclose(c[1], problem.goal, atol=position_tolerance)
    np.testing.assert_allclose(v[1], 0.0, atol=position_tolerance / problem.duration)
    np.testing.assert_allclose(result.positions[-1], problem.goal, atol=position_tolerance)
    # every via, at its reported time, in order, inside the maneuver
    assert len(result.via_times) == len(problem.vias)
    assert all(0.0 <= t <= problem.duration for t in result.via_times)
    assert list(result.via_times) == sorted(result.via_times)
    for via, via_time in zip(problem.vias, result.via_times):
        at_via = result.sample(np.array([via_time]))[0][0]
        assert via_satisfied(via, at_via, position_tolerance), (via, via_time, at_via)
    # |a - g| <= M at every step, and the reported peak is the returned controls' peak
    relative = result.accelerations - problem.gravity_vector[None, :]
    norms = np.linalg.norm(relative, axis=1)
    peak_scale = max(result.peak_accel, length / problem.duration**2)
    assert np.all(norms <= result.peak_accel + SOLVER_TOLERANCE * peak_scale)
    assert result.peak_force == pytest.approx(problem.mass * result.peak_accel, rel=1e-12)
    assert result.achieved_peak_accel == pytest.approx(norms.max(), rel=1e-12)
    if options.method == "exact":
        assert result.peak_accel == pytest.approx(norms.max(), rel=SOLVER_TOLERANCE, abs=SOLVER_TOLERANCE * peak_scale)
    else:
        # the polygon's own gauge of the controls is M; the Euclidean peak lies between inradius and M
        normals, offsets = polygon_facets(problem.dim, options.circle_segments)
        gauge = np.max((relative @ normals.T) / offsets[None, :])
        assert result.peak_accel == pytest.approx(gauge, rel=SOLVER_TOLERANCE, abs=SOLVER_TOLERANCE * peak_scale)
        assert norms.max() >= offsets.min() * result.peak_accel - SOLVER_TOLERANCE * peak_scale


@settings(max_examples=25, deadline=None)
@given(
    q1=st.floats(-1.0, 1.0), q2=st.floats(-2.3, -0.7),
    dq1=st.floats(-0.6, 0.6), q2_goal=st.floats(-2.3, -0.7),
    duration=st.floats(1.0, 8.0),
)
def test_random_two_link_maneuvers_report_the_peak_of_their_trajectory(q1, q2, dq1, q2_goal, duration):
    """Start and goal on the same elbow branch with the CM chord inside the annulus 2 < |c| < 4 m."""
    robot = RobotModel.paper_two_link()
    q_start, q_goal = np.array([q1, q2]), np.array([q1 + dq1, q2_goal])
    result = plan_maneuver(robot, q_start, q_goal, duration, (), ManeuverOptions())
    samples = result.trajectory
    np.testing.assert_allclose(samples.positions[0], q_start, atol=1e-9)
    np.testing.assert_allclose(samples.positions[-1], q_goal, atol=1e-9)
    np.testing.assert_allclose(samples.velocities[[0, -1]], 0.0, atol=1e-9)
    assert samples.t[0] == 0.0 and samples.t[-1] == pytest.approx(duration, abs=1e-9)
    assert np.all(np.isfinite(samples.positions)) and np.all(np.isfinite(samples.accelerations))
    assert all(robot.within_limits(q) for q in samples.positions)
    # the reported peak is the peak of the returned profile ...
    force_norms = np.linalg.norm(result.base_wrench.force, axis=1)
    assert result.peak_base_force == pytest.approx(force_norms.max(), rel=1e-12)
    # ... and of the force recomputed from the returned joint trajectory: |m_total * a_cm(q, qd, qdd)|
    data = robot.model.createData()
    recomputed = []
    for q, qd, qdd in zip(samples.positions, samples.velocities, samples.accelerations):
        pin.centerOfMass(robot.model, data, q, qd, qdd, False)
        recomputed.append(robot.total_mass * np.linalg.norm(data.acom[0]))
    assert result.peak_base_force == pytest.approx(max(recomputed), rel=1e-6, abs=1e-12)
    # without vias the CM optimum is 4 m |dc| / T^2; the joint plan (smoothed ends) is not below it
    dc = np.linalg.norm(robot.cm_position(q_goal) - robot.cm_position(q_start))
    assert result.peak_base_force >= 4.0 * robot.total_mass * dc / duration**2 * (1.0 - 1e-6)
    assert math.isfinite(result.peak_base_force)
