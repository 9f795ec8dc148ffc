"""The exact (second-order cone, zero-order hold) CM planner against closed forms and refinement."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from peakforce_ros.cm_planner import CMProblem, PlannerOptions, ViaConstraint, plan

GENERAL_VIA = ViaConstraint([0.5, 0.5])


def general_problem(**changes):
    fields = dict(start=[0.0, 0.0], goal=[1.0, 0.0], duration=1.0, vias=(GENERAL_VIA,))
    fields.update(changes)
    return CMProblem(**fields)


@pytest.mark.parametrize(
    "start, goal, duration",
    [([0.0, 0.0], [1.0, 0.0], 1.0), ([2.5, -0.2], [3.45, 1.2], 5.0), ([0.1, -0.3, 0.2], [1.0, 0.5, -0.4], 2.0)],
)
def test_closed_form_without_vias(start, goal, duration):
    result = plan(CMProblem(start, goal, duration))
    expected = 4.0 * np.linalg.norm(np.subtract(goal, start)) / duration**2
    assert result.feasible
    assert result.peak_accel == pytest.approx(expected, rel=1e-6)
    # bang-bang along the straight line: accelerate for T/2, decelerate for T/2
    direction = np.subtract(goal, start) / np.linalg.norm(np.subtract(goal, start))
    K = result.accelerations.shape[0]
    np.testing.assert_allclose(result.accelerations[: K // 2], expected * direction[None, :] * np.ones((K // 2, 1)), atol=1e-4 * expected)
    np.testing.assert_allclose(result.positions[-1], goal, atol=1e-7)
    np.testing.assert_allclose(result.velocities[-1], 0.0, atol=1e-7)


@pytest.mark.parametrize("time_steps", [4, 5, 20, 99, 100])
@pytest.mark.parametrize(
    "start, goal, duration",
    [([2.5, -0.2], [3.45, 1.2], 4.99), ([0.1, -0.3, 0.2], [1.0, 0.5, -0.4], 2.99), ([0.3, 0.1], [0.3, 0.1], 1.0)],
)
def test_rest_to_rest_closed_form_is_the_cone_programs_optimum(start, goal, duration, time_steps):
    """A rest-to-rest plan without vias, gravity or jerk limit takes its closed-form optimum (no solver
    call): the cone program's solution of the same transcription to Clarabel's tolerance, M to 1e-8."""
    from peakforce_ros.cm_planner.methods import ExactMethod, SolverCallBudget
    from peakforce_ros.cm_planner.transcription import Transcription

    problem = CMProblem(start, goal, duration)
    result = plan(problem, PlannerOptions(time_steps=time_steps))
    solved = ExactMethod().solve(Transcription(problem, time_steps, "zoh"), (), SolverCallBudget(None))
    assert result.solver_calls == 0 and result.feasible
    scale = max(solved.peak_accel, 1e-9)
    assert abs(result.peak_accel - solved.peak_accel) <= 1e-8 * scale + 1e-9  # Clarabel's tol_gap_abs
    np.testing.assert_allclose(result.accelerations.reshape(-1), solved.x[:-1], rtol=0.0, atol=1e-6 * scale + 1e-9)
    np.testing.assert_allclose(result.positions[-1], goal, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(result.velocities[-1], 0.0, rtol=0.0, atol=1e-12)
    assert result.achieved_peak_accel == pytest.approx(result.peak_accel, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("changes", [dict(gravity=[0.0, -9.81]), dict(start_velocity=[0.1, 0.0]),
                                     dict(jerk_limit=50.0), dict(vias=(ViaConstraint([2.82, 1.3]),))])
def test_closed_form_only_where_it_is_the_optimum(changes):
    """Gravity, a moving start, a jerk limit or a via: the cone program plans (solver calls)."""
    problem = CMProblem(**dict(dict(start=[2.5, -0.2], goal=[3.45, 1.2], duration=4.99), **changes))
    assert plan(problem).solver_calls >= 1


def test_general_problem_meets_via_start_and_goal():
    result = plan(general_problem())
    assert result.feasible
    assert len(result.via_times) == 1
    # symmetric problem: the via is reached half-way
    assert result.via_times[0] == pytest.approx(0.5, abs=2e-3)
    c, v, a = result.sample(np.array([0.0, result.via_times[0], 1.0]))
    np.testing.assert_allclose(c[0], [0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(c[1], [0.5, 0.5], atol=1e-6)
    np.testing.assert_allclose(c[2], [1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(v[2], [0.0, 0.0], atol=1e-6)
    assert np.max(np.linalg.norm(result.accelerations, axis=1)) <= result.peak_accel * (1 + 1e-6)
    assert result.peak_force == pytest.approx(result.peak_accel * result.mass)


def test_sample_matches_grid_states():
    result = plan(general_problem(start_velocity=[0.2, -0.1]))
    c, v, a = result.sample(result.times)
    np.testing.assert_allclose(c, result.positions, atol=1e-10)
    np.testing.assert_allclose(v, result.velocities, atol=1e-10)
    np.testing.assert_allclose(a[:-1], result.accelerations, atol=0)
    # accelerations are right-continuous: just after a grid time the next step's value holds
    _, _, a_inside = result.sample(result.times[:-1] + 1e-9)
    np.testing.assert_allclose(a_inside, result.accelerations)


coordinate = st.floats(-5.0, 5.0, allow_nan=False)


@settings(max_examples=25, deadline=None)
@given(
    dim=st.sampled_from([2, 3]),
    data=st.data(),
    duration=st.floats(0.2, 20.0),
    mass=st.floats(0.1, 50.0),
)
def test_closed_form_for_random_rest_to_rest_moves(dim, data, duration, mass):
    start = data.draw(st.lists(coordinate, min_size=dim, max_size=dim))
    goal = data.draw(st.lists(coordinate, min_size=dim, max_size=dim))
    distance = float(np.linalg.norm(np.subtract(goal, start)))
    if distance < 1e-2:
        return
    result = plan(CMProblem(start, goal, duration, mass=mass), PlannerOptions(time_steps=20))
    expected = 4.0 * distance / duration**2
    assert result.peak_accel == pytest.approx(expected, rel=1e-6)
    assert result.peak_force == pytest.approx(mass * expected, rel=1e-6)
    np.testing.assert_allclose(result.positions[-1], goal, atol=1e-6 * max(1.0, distance))


def test_a_plan_after_other_plans_equals_the_same_plan_made_first():
    """The stacked constraint structures are kept between plans (the solvers are not): a plan made
    after plans of other problems of the same shape is the one made first, bit for bit."""
    from peakforce_ros.cm_planner import backends

    backends._STACKED_STRUCTURES.clear()
    first = plan(general_problem())
    for via in ([0.3, 0.6], [0.7, 0.2]):
        plan(general_problem(vias=(ViaConstraint(via),)))
    again = plan(general_problem())
    assert backends._STACKED_STRUCTURES  # kept
    assert again.via_times == first.via_times and again.peak_accel == first.peak_accel
    np.testing.assert_array_equal(again.accelerations, first.accelerations)


@pytest.mark.parametrize("via", [ViaConstraint([2.82, 1.3]), ViaConstraint([2.82, 1.3], "at_least", direction=[-0.6, 0.8])])
def test_a_transcriptions_later_programs_equal_a_new_transcriptions(via):
    """A transcription keeps its via-independent rows (read only) and each via direction's projection:
    every program it builds later equals, bit for bit, the one a new transcription of the same problem
    builds first; the kept rows cannot be written to (so a program's solver can take them as unchanged)."""
    from peakforce_ros.cm_planner.peak_bounds import ConeBound
    from peakforce_ros.cm_planner.transcription import Transcription

    problem = CMProblem([2.5, -0.2], [3.45, 1.2], 4.99, vias=(via,))
    kept = Transcription(problem, 20, "zoh")
    kept.build((1.0,), ConeBound())
    for t in (0.62375, 3.1126, 4.5):
        later, first = kept.build((t,), ConeBound()), Transcription(problem, 20, "zoh").build((t,), ConeBound())
        for name in ("c", "A_eq", "b_eq", "A_ub", "b_ub", "soc_A", "soc_b"):
            a, b = getattr(later, name), getattr(first, name)
            dense = [x.toarray() if hasattr(x, "toarray") else x for x in (a, b)]
            np.testing.assert_array_equal(*dense)
        assert later.via_rows == first.via_rows
    with pytest.raises(ValueError):
        kept.build((1.0,), ConeBound()).soc_A.indices[0] = 1


def test_clarabel_reads_the_listed_matrix_as_the_scipy_one():
    """ClarabelMatrix (lists, for a faster set-up) gives Clarabel the same program: the same solution, bit for bit."""
    import clarabel
    import scipy.sparse as sp

    from peakforce_ros.cm_planner.backends import ClarabelBackend, ClarabelMatrix

    rng = np.random.default_rng(5)
    n = 12
    A = sp.random(20, n, density=0.4, random_state=rng, format="csc") + sp.vstack([sp.eye(n), -sp.eye(n)]).tocsc()[:20]
    A = sp.vstack([A, sp.eye(n), -sp.eye(n)], format="csc")
    b = np.concatenate([rng.uniform(1.0, 2.0, 20), np.ones(2 * n)])
    P = sp.triu(sp.diags(rng.uniform(0.5, 1.5, n)), format="csc")
    c = rng.normal(size=n)
    settings = ClarabelBackend()._settings()
    cones = [clarabel.NonnegativeConeT(A.shape[0])]
    expected = clarabel.DefaultSolver(P, c.tolist(), A, b.tolist(), cones, settings).solve()
    listed = clarabel.DefaultSolver(ClarabelMatrix.of(P), c.tolist(), ClarabelMatrix.of(A), b.tolist(), cones,
                                    settings).solve()
    assert str(listed.status) == str(expected.status) == "Solved"
    assert list(listed.x) == list(expected.x) and list(listed.z) == list(expected.z)
