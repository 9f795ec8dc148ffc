"""The paper's method (polygon, via grid, LP bisection) reproduces its Table 1; lp agrees with it."""

import numpy as np
import pytest

from peakforce_ros.cm_planner import CMProblem, PlannerOptions, ViaConstraint, plan

# Table 1 of the paper: general problem, 18 intervals, n segments per quadrant -> (M_min, T_obs)
TABLE_1 = {1: (10.4224, 0.5235), 2: (9.0234, 0.5235), 3: (8.7964, 0.5235), 4: (8.7671, 0.5235), 5: (8.7451, 0.5235)}

GENERAL = CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, vias=(ViaConstraint([0.5, 0.5]),))


@pytest.fixture(scope="module")
def paper_rows():
    return {n: plan(GENERAL, PlannerOptions(method="paper", circle_segments=n, via_samples=18)) for n in TABLE_1}


@pytest.mark.parametrize("n", sorted(TABLE_1))
def test_table_1_row_within_two_percent(paper_rows, n):
    result = paper_rows[n]
    M_paper, T_obs_paper = TABLE_1[n]
    assert result.feasible
    assert result.method == "paper" and result.discretisation == "euler" and result.time_steps == 18
    assert result.peak_accel == pytest.approx(M_paper, rel=0.02)
    # via time on the 18-interval grid, at the grid point next to the paper's T_obs
    assert abs(result.via_times[0] - T_obs_paper) <= 1.0 / 18
    assert len(result.via_curve_times) == 17


# Our rows of Table 1 (M, LP count), recorded with the scipy.optimize.linprog implementation of the
# bisection (one problem built per step): solving through highspy with warm starts must not change them.
OUR_TABLE_1 = {
    1: (10.5, 453),
    2: (8.93939208984375, 447),
    3: (8.726585388183594, 447),
    4: (8.704200744628906, 447),
    5: (8.686546325683594, 447),
}


@pytest.mark.parametrize("n", sorted(OUR_TABLE_1))
def test_table_1_row_and_lp_count_as_recorded(paper_rows, n):
    M, lp_count = OUR_TABLE_1[n]
    assert paper_rows[n].peak_accel == pytest.approx(M, rel=1e-6)
    assert paper_rows[n].solver_calls == lp_count


def test_warm_started_feasibility_answers_equal_fresh_solves():
    # the bisection's model (loaded once, only M's bounds changed, each solve from the last basis)
    # answers every step as a program solved from scratch does, in any order of steps
    from peakforce_ros.cm_planner.backends import HighsBackend
    from peakforce_ros.cm_planner.peak_bounds import PolygonBound
    from peakforce_ros.cm_planner.transcription import Transcription

    transcription = Transcription(GENERAL, 18, "euler")
    program = transcription.build((0.5,), PolygonBound(5))
    program.c = np.zeros_like(program.c)
    index = transcription.peak_index
    model = HighsBackend().load(program)
    for peak in (4.0, 16.0, 8.0, 12.0, 8.7, 8.68, 8.69, 8.6865, 8.6866, 100.0, 1.0):
        model.set_variable_bounds(index, peak, peak)
        warm = model.solve()
        program.lower[index] = program.upper[index] = peak
        fresh = HighsBackend().solve(program)
        assert warm.status == fresh.status == ("optimal" if peak >= 8.6866 else "infeasible"), peak
        if warm.optimal:
            assert warm.x[index] == pytest.approx(peak)
            np.testing.assert_allclose(program.A_eq @ warm.x, program.b_eq, atol=1e-7)
            assert np.all(program.A_ub @ warm.x <= program.b_ub + 1e-7)


def test_paper_method_stops_at_the_deadline_inside_a_long_lp():
    # a fine grid makes every LP slow: HiGHS gets the time left as its limit, so planning ends near
    # the deadline with PlanningTimeoutError instead of finishing the LP (or the bisection)
    import time

    from peakforce_ros.errors import PlanningTimeoutError

    started = time.monotonic()
    options = PlannerOptions(
        method="paper", circle_segments=16, time_steps=3000, via_samples=18, deadline=started + 0.3
    )
    with pytest.raises(PlanningTimeoutError, match="deadline"):
        plan(GENERAL, options)
    assert time.monotonic() - started < 5.0


class CancelledInsideTheSolver:
    """A cancellation that is set from the moment the solver first checks it: the planner checks it once before
    the solver call, then the solver at each of its interrupt checks. Counts the checks."""

    def __init__(self):
        self.checks = 0

    def is_set(self) -> bool:
        self.checks += 1
        return self.checks >= 2


@pytest.mark.parametrize("backend, time_steps", [("highs", 500), ("clarabel", 2000)])
def test_a_cancel_stops_the_solver_inside_one_long_program(backend, time_steps):
    """A cancelled run stops inside the solver call it is in (HiGHS's interrupt callback, Clarabel's termination
    callback), not after it: one large program (tens of seconds with HiGHS, seconds with Clarabel, one solver
    call each) cannot keep a cancelled request planning. The solver stops at its first check after the cancel:
    three checks in all (before the call, the solver's first, after the call), where an ignored cancel would be
    checked at every further iteration."""
    from peakforce_ros.cm_planner.backends import ClarabelBackend, HighsBackend
    from peakforce_ros.errors import PlanningInterruptedError

    cancelled = CancelledInsideTheSolver()
    options = PlannerOptions(method="lp", circle_segments=64, time_steps=time_steps, via_samples=1, cancelled=cancelled)
    with pytest.raises(PlanningInterruptedError, match=r"cancelled \(during CM solver call 1\)"):
        plan(GENERAL, options, backend={"highs": HighsBackend, "clarabel": ClarabelBackend}[backend]())
    assert cancelled.checks == 3


def test_table_1_decreases_with_segments(paper_rows):
    values = [paper_rows[n].peak_accel for n in sorted(TABLE_1)]
    assert all(a > b for a, b in zip(values, values[1:]))


@pytest.mark.parametrize("n", [1, 3, 5])
def test_lp_equals_bisection_on_the_same_transcription(paper_rows, n):
    # M as an LP variable gives the bisection's answer in one LP per via time
    direct = plan(GENERAL, PlannerOptions(method="lp", circle_segments=n, via_samples=18, discretisation="euler"))
    assert direct.peak_accel == pytest.approx(paper_rows[n].peak_accel, rel=2e-6)
    assert direct.solver_calls == 17
    assert paper_rows[n].solver_calls > 10 * direct.solver_calls


def test_paper_closed_form_without_via_approached_from_above():
    # rest to rest along x, polygon with a vertex on the x axis: the polygon costs nothing
    problem = CMProblem([0.0, 0.0], [1.0, 0.0], 1.0)
    for method in ("paper", "lp"):
        result = plan(problem, PlannerOptions(method=method, circle_segments=3, time_steps=20, discretisation="zoh"))
        assert result.peak_accel == pytest.approx(4.0, rel=1e-5)


def test_polygon_controls_stay_inside_circle_of_radius_M(paper_rows):
    result = paper_rows[2]
    norms = np.linalg.norm(result.accelerations, axis=1)
    assert np.all(norms <= result.peak_accel * (1 + 1e-7))
    assert result.achieved_peak_accel <= result.peak_accel * (1 + 1e-7)


def test_converged_exact_below_every_table_row(paper_rows):
    exact = plan(GENERAL, PlannerOptions(time_steps=400))
    for n, (M_paper, _) in TABLE_1.items():
        assert exact.peak_accel < paper_rows[n].peak_accel
        assert exact.peak_accel < M_paper
    # the paper's n = 5 value is about 2 % above the true optimum
    assert M_paper / exact.peak_accel - 1 == pytest.approx(0.024, abs=0.005)


def test_lp_method_gives_the_same_value_with_another_backend():
    # swapping the solver does not touch the method: Clarabel solves the same polygon LP as HiGHS
    from peakforce_ros.cm_planner.backends import ClarabelBackend
    from peakforce_ros.cm_planner.methods import LinearProgramMethod, SolverCallBudget
    from peakforce_ros.cm_planner.transcription import Transcription

    transcription = Transcription(GENERAL, 18, "euler")
    highs = LinearProgramMethod(5).solve(transcription, (0.5,), SolverCallBudget(None))
    clarabel = LinearProgramMethod(5, backend=ClarabelBackend()).solve(transcription, (0.5,), SolverCallBudget(None))
    assert clarabel.peak_accel == pytest.approx(highs.peak_accel, rel=1e-6)
