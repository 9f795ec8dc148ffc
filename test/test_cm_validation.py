"""Bad input to the CM planner: typed errors that name the problem; infeasible is a result."""

import time

import numpy as np
import pytest

from peakforce_ros.cm_planner import CMProblem, PlannerOptions, ViaConstraint, minimum_time, plan
from peakforce_ros.errors import InvalidRequestError, PlanningTimeoutError


@pytest.mark.parametrize(
    "changes, words",
    [
        (dict(duration=0.0), "duration"),
        (dict(duration=-1.0), "duration"),
        (dict(duration=float("inf")), "duration"),
        (dict(duration=float("nan")), "duration"),
        (dict(start=[0.0, float("nan")]), "start position"),
        (dict(goal=[1.0, float("inf")]), "goal position"),
        (dict(goal=[1.0, 0.0, 0.0]), "goal position"),
        (dict(start_velocity=[0.0, float("nan")]), "start velocity"),
        (dict(mass=0.0), "mass"),
        (dict(mass=-2.0), "mass"),
        (dict(gravity=[0.0, 0.0, -9.81]), "gravity"),
        (dict(jerk_limit=0.0), "jerk limit"),
        (dict(vias=(ViaConstraint([0.5, 0.5], latest=2.0),)), "window"),
        (dict(vias=(ViaConstraint([0.5, 0.5], earliest=0.8, latest=0.2),)), "window"),
        (dict(vias=(ViaConstraint([0.5, 0.5, 0.0]),)), "components"),
        (dict(vias=(ViaConstraint([0.5, 0.5], earliest=0.6), ViaConstraint([0.7, 0.5], latest=0.4))), "order"),
        (dict(vias=(ViaConstraint([0.5, 0.5], earliest=0.0, latest=0.0),)), "can only be met at t = 0.0 s"),
        (dict(vias=(ViaConstraint([0.5, 0.5], earliest=1.0),)), "can only be met at t = 1.0 s"),
    ],
)
def test_bad_problem_is_refused(changes, words):
    fields = dict(start=[0.0, 0.0], goal=[1.0, 0.0], duration=1.0)
    fields.update(changes)
    with pytest.raises(InvalidRequestError, match=words):
        CMProblem(**fields)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(position=[0.5, float("nan")]), "via position"),
        (dict(position=[0.5, 0.5], kind="above"), "kind"),
        (dict(position=[0.5, 0.5], kind="at_least"), "direction"),
        (dict(position=[0.5, 0.5], kind="at_least", direction=[0.0, 0.0]), "non-zero"),
        (dict(position=[0.5, 0.5], earliest=float("nan")), "earliest"),
    ],
)
def test_bad_via_is_refused(kwargs, words):
    with pytest.raises(InvalidRequestError, match=words):
        ViaConstraint(**kwargs)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(method="magic"), "method"),
        (dict(circle_segments=0), r"circle_segments must be in 1\.\.64"),
        (dict(circle_segments=1000), r"1\.\.64"),
        (dict(time_steps=10**9), r"time_steps must be in 4\.\.5000"),
        (dict(time_steps=2), r"4\.\.5000"),
        (dict(via_samples=10**7), r"via_samples must be in 1\.\.1000"),
        (dict(time_steps=12.5), "integer"),
        (dict(discretisation="rk4"), "discretisation"),
    ],
)
def test_bad_options_are_refused(kwargs, words):
    with pytest.raises(InvalidRequestError, match=words):
        PlannerOptions(**kwargs)


def test_infeasible_is_a_result_with_reason():
    # a jerk limit far too tight for 1 m in 1 s with a via 0.5 m off the line
    problem = CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, vias=(ViaConstraint([0.5, 0.5]),), jerk_limit=1e-3)
    for method in ("exact", "lp", "paper"):
        result = plan(problem, PlannerOptions(method=method, time_steps=20, via_samples=4))
        assert not result.feasible
        assert "jerk" in result.reason


def test_deadline_in_the_past_times_out():
    problem = CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, vias=(ViaConstraint([0.5, 0.5]),))
    with pytest.raises(PlanningTimeoutError):
        plan(problem, PlannerOptions(deadline=time.monotonic() - 1.0))


@pytest.mark.parametrize("limit", [0.0, -1.0, float("nan")])
def test_bad_force_limit_is_refused(limit):
    with pytest.raises(InvalidRequestError, match="force limit"):
        minimum_time(CMProblem([0.0, 0.0], [1.0, 0.0], 1.0), limit)


def test_at_least_via_direction_is_normalised():
    via = ViaConstraint([0.5, 0.5], kind="at_least", direction=[0.0, 2.0])
    np.testing.assert_allclose(via.direction, [0.0, 1.0])


def test_absurd_combined_resolution_is_refused_quickly():
    # each setting is within its range, together they would need gigabytes: refused before building
    problem = CMProblem([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0, vias=(ViaConstraint([0.5, 0.5, 0.0]),))
    with pytest.raises(InvalidRequestError, match="non-zeros"):
        plan(problem, PlannerOptions(method="paper", circle_segments=64, time_steps=5000, via_samples=1000))
    with pytest.raises(InvalidRequestError, match="time_steps"):
        minimum_time(problem, 10.0, PlannerOptions(method="lp", circle_segments=64, time_steps=5000))
    planar = CMProblem([0.0, 0.0], [1.0, 0.0], 1.0, vias=(ViaConstraint([0.5, 0.5]),))
    with pytest.raises(InvalidRequestError, match=r"about 3\.9e\+06 non-zeros \(limit 2e\+06\)"):
        plan(planar, PlannerOptions(method="lp", circle_segments=64, time_steps=5000, via_samples=1))
