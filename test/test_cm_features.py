"""Several vias, the half-space via, gravity, the jerk limit, 3-D and the minimum-time mode."""

import numpy as np
import pytest
from scipy.optimize import brentq

from peakforce_ros.cm_planner import CMProblem, PlannerOptions, ViaConstraint, minimum_time, plan
from peakforce_ros.cm_planner.methods import ExactMethod, SolverCallBudget
from peakforce_ros.cm_planner.transcription import Transcription

G = 9.81


def test_two_vias_met_in_order_and_no_better_pair_on_a_grid():
    vias = (ViaConstraint([0.3, 0.4]), ViaConstraint([0.8, 0.3]))
    problem = CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, vias=vias)
    options = PlannerOptions(time_steps=60)
    result = plan(problem, options)
    assert result.feasible
    t1, t2 = result.via_times
    assert 0.0 < t1 < t2 < 1.0
    c, _, _ = result.sample(np.array([t1, t2]))
    np.testing.assert_allclose(c, [[0.3, 0.4], [0.8, 0.3]], atol=1e-6)
    # each via alone is a relaxation
    for via in vias:
        alone = plan(CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, vias=(via,)), options)
        assert alone.peak_accel <= result.peak_accel * (1 + 1e-7)
    # brute force over a grid of via-time pairs at the same resolution finds nothing better
    transcription = Transcription(problem, 60, "zoh")
    method, calls = ExactMethod(), SolverCallBudget(None)
    grid = np.linspace(0.05, 0.95, 19)
    best = min(
        method.solve(transcription, (a, b), calls).peak_accel for a in grid for b in grid if a < b
    )
    assert result.peak_accel <= best * (1 + 1e-6)


def test_half_space_via_relaxes_the_equality_via():
    top = [0.5, 0.5]
    equality = plan(CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, vias=(ViaConstraint(top),)))
    above = plan(
        CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, vias=(ViaConstraint(top, kind="at_least", direction=[0.0, 1.0]),))
    )
    assert above.feasible
    assert above.peak_accel <= equality.peak_accel * (1 + 1e-7)
    c, _, _ = above.sample(np.array(above.via_times))
    assert c[0, 0] == pytest.approx(0.5, abs=1e-6)
    assert c[0, 1] >= 0.5 - 1e-6


def test_inactive_half_space_via_gives_the_closed_form():
    # the straight line passes above y = -1: the constraint costs nothing
    via = ViaConstraint([0.5, -1.0], kind="at_least", direction=[0.0, 1.0])
    result = plan(CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, vias=(via,)))
    assert result.peak_accel == pytest.approx(4.0, rel=1e-6)


def test_tilted_half_space_via_in_3d():
    via = ViaConstraint([0.5, 0.3, 0.4], kind="at_least", direction=[0.0, 0.6, 0.8])
    result = plan(CMProblem([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0, vias=(via,)))
    assert result.feasible
    c, _, _ = result.sample(np.array(result.via_times))
    offset = c[0] - via.position
    # on the via in the orthogonal components, at or past it along the direction
    np.testing.assert_allclose(offset - (offset @ via.direction) * via.direction, 0.0, atol=1e-6)
    assert offset @ via.direction >= -1e-6


def test_gravity_vertical_lift_closed_form():
    # lift 1 m in 1 s rest to rest: bang-bang in a_y between M - g and -(M + g)
    # => M^2 - a0 M - g^2 = 0 with a0 = 4 d / T^2
    result = plan(CMProblem([0.0, 0.0], [0.0, 1.0], 1.0, gravity=[0.0, -G]), PlannerOptions(time_steps=400))
    a0 = 4.0
    expected = 0.5 * (a0 + np.sqrt(a0**2 + 4 * G**2))
    assert result.peak_accel == pytest.approx(expected, rel=1e-4)
    assert result.peak_accel >= expected * (1 - 1e-9)  # ZOH is a restriction: never below
    norms = np.linalg.norm(result.accelerations - np.array([0.0, -G]), axis=1)
    assert norms.max() <= result.peak_accel * (1 + 1e-6)


def test_gravity_raises_peak_force_above_free_space_and_weight():
    free = plan(CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, mass=2.0))
    heavy = plan(CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, mass=2.0, gravity=[0.0, -G]))
    assert heavy.peak_force > max(free.peak_force, 2.0 * G)
    assert heavy.peak_force < 2.0 * np.hypot(4.0, G)  # the bang-bang along x is not optimal


def test_jerk_limit_matches_trapezoid_closed_form_and_is_respected():
    J = 50.0
    result = plan(CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, jerk_limit=J), PlannerOptions(time_steps=200))
    # symmetric trapezoid: d = M h^2 - M^3 / (3 J^2), h = T / 2
    expected = brentq(lambda M: M * 0.25 - M**3 / (3 * J**2) - 1.0, 3.0, 6.0)
    assert result.peak_accel == pytest.approx(expected, rel=1e-3)
    steps = np.abs(np.diff(result.accelerations, axis=0))
    assert steps.max() <= J * (1.0 / 200) * (1 + 1e-6)
    tighter = plan(CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, jerk_limit=20.0), PlannerOptions(time_steps=200))
    assert tighter.peak_accel > result.peak_accel


def test_jerk_limit_in_lp_and_paper_methods():
    problem = CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, jerk_limit=50.0)
    for method in ("lp", "paper"):
        result = plan(problem, PlannerOptions(method=method, time_steps=40, discretisation="zoh"))
        assert np.abs(np.diff(result.accelerations, axis=0)).max() <= 50.0 / 40 * (1 + 1e-6)
        assert result.peak_accel > 4.0


def test_minimum_time_without_via_closed_form():
    # M = 4 d / T^2  =>  T = sqrt(4 d m / F)
    problem = CMProblem([0.0, 0.0], [3.0, 4.0], 1.0, mass=2.0)
    result = minimum_time(problem, 10.0)
    assert result.feasible
    assert result.duration == pytest.approx(np.sqrt(4 * 5.0 * 2.0 / 10.0), rel=1e-5)
    assert result.peak_force <= 10.0 * (1 + 1e-9)


@pytest.mark.parametrize("gravity", [None, [0.0, -G]])
def test_minimum_time_inverts_fixed_duration(gravity):
    vias = (ViaConstraint([0.5, 0.5]),)
    fixed = plan(CMProblem([0.0, 0.0], [1.0, 0.0], 1.3, vias=vias, mass=3.0, gravity=gravity))
    # start from a wrong guess of the duration
    shortest = minimum_time(CMProblem([0.0, 0.0], [1.0, 0.0], 2.5, vias=vias, mass=3.0, gravity=gravity), fixed.peak_force)
    assert shortest.feasible
    assert shortest.duration == pytest.approx(1.3, rel=1e-4)
    assert shortest.peak_force <= fixed.peak_force * (1 + 1e-9)


def test_minimum_time_below_weight_is_infeasible():
    problem = CMProblem([0.0, 0.0], [0.0, 1.0], 1.0, mass=1.0, gravity=[0.0, -G])
    result = minimum_time(problem, 0.9 * G)
    assert not result.feasible
    assert "N" in result.reason


def test_sphere_is_below_polyhedron_in_3d():
    problem = CMProblem([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0, vias=(ViaConstraint([0.5, 0.3, 0.4]),))
    exact = plan(problem, PlannerOptions(time_steps=36, via_samples=18))
    for n in (1, 3):
        polygon = plan(problem, PlannerOptions(method="lp", circle_segments=n, time_steps=36, via_samples=18))
        assert polygon.feasible
        assert exact.peak_accel < polygon.peak_accel
        assert np.linalg.norm(polygon.accelerations, axis=1).max() <= polygon.peak_accel * (1 + 1e-7)


@pytest.mark.parametrize("method", ["exact", "lp", "paper"])
def test_via_window_is_respected(method):
    # the unconstrained optimum reaches the via at 0.5 s; the window forces it later
    via = ViaConstraint([0.5, 0.5], earliest=0.6, latest=0.8)
    problem = CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, vias=(via,))
    options = PlannerOptions(method=method, via_samples=12)
    free = plan(CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, vias=(ViaConstraint([0.5, 0.5]),)), options)
    result = plan(problem, options)
    assert result.feasible
    assert 0.6 - 1e-12 <= result.via_times[0] <= 0.8 + 1e-12
    assert result.peak_accel > free.peak_accel
    if method == "exact":  # M grows away from 0.5 s: the window's start is the best time
        assert result.via_times[0] == pytest.approx(0.6, abs=1e-9)


def test_via_window_at_a_fixed_instant_that_is_met():
    # a via at the start position, window [0, 0]: met by the start state itself
    problem = CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, vias=(ViaConstraint([0.0, 0.0], earliest=0.0, latest=0.0),))
    result = plan(problem)
    assert result.feasible
    assert result.peak_accel == pytest.approx(4.0, rel=1e-6)


@pytest.mark.parametrize("seed", range(6))
def test_continuous_via_search_finds_the_best_via_time(seed):
    # random states, velocities and via kinds: no via time on a fine grid does better
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=2)
    position = rng.uniform(-1.5, 1.5, 2)
    via = ViaConstraint(position) if seed % 2 else ViaConstraint(position, kind="at_least", direction=direction)
    T = rng.uniform(0.5, 3.0)
    problem = CMProblem(
        rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2), T,
        start_velocity=rng.uniform(-2, 2, 2), goal_velocity=rng.uniform(-2, 2, 2), vias=(via,),
    )
    result = plan(problem, PlannerOptions(time_steps=40))
    transcription = Transcription(problem, 40, "zoh")
    method, calls = ExactMethod(), SolverCallBudget(None)
    grid = np.linspace(0.0, T, 121)[1:-1]
    best = min(method.solve(transcription, (t,), calls).peak_accel for t in grid)
    assert result.peak_accel <= best * (1 + 1e-6)
