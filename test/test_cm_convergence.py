"""The exact method converges under refinement to the continuous optimum, below every polygon value."""

import numpy as np
import pytest

from peakforce_ros.cm_planner import CMProblem, PlannerOptions, ViaConstraint, plan

SCENARIOS = {
    "general": CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, vias=(ViaConstraint([0.5, 0.5]),)),
    "two_link_cm": CMProblem([2.5, -0.2], [3.45, 1.2], 5.0, vias=(ViaConstraint([2.82, 1.3]),)),
}
STEPS = [50, 100, 200, 400, 800]


@pytest.fixture(scope="module", params=sorted(SCENARIOS))
def refinement(request):
    problem = SCENARIOS[request.param]
    values = np.array([plan(problem, PlannerOptions(time_steps=K)).peak_accel for K in STEPS])
    return request.param, problem, values


def test_refinement_converges_at_second_order(refinement):
    _, _, values = refinement
    differences = -np.diff(values)
    # ZOH restricts the controls: refining never raises M, and the gaps shrink about 4x per halving
    assert np.all(differences > 0)
    ratios = differences[:-1] / differences[1:]
    assert np.all((ratios > 3.0) & (ratios < 5.5))


def test_default_resolution_within_a_tenth_of_a_percent(refinement):
    _, problem, values = refinement
    # Richardson extrapolation of the last two values estimates the continuous optimum
    continuous = values[-1] - (values[-2] - values[-1]) / 3.0
    default = plan(problem)
    assert default.peak_accel == pytest.approx(continuous, rel=1e-3)
    assert default.peak_accel >= continuous * (1 - 1e-6)


def test_exact_below_every_polygon_value(refinement):
    name, problem, values = refinement
    exact = values[1]  # the default resolution
    # (the paper method's Table 1 rows are compared in test_cm_paper.py)
    cases = [("lp", n, d) for n in [1, 2, 3, 4, 5] for d in ("euler", "zoh")]
    if name != "general":
        cases.append(("paper", 5, "euler"))  # the paper's settings for the two-link case
    for method, n, discretisation in cases:
        via_samples = 18 if name == "general" else 14
        options = PlannerOptions(method=method, circle_segments=n, via_samples=via_samples, discretisation=discretisation)
        polygon = plan(problem, options)
        assert exact < polygon.peak_accel, (method, n, discretisation)
