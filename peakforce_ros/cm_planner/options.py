"""Planner options: which method and at which resolution.

Resolutions are validated before anything is allocated, so an absurd request is refused at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from peakforce_ros.errors import InvalidRequestError

METHODS = ("exact", "paper", "lp")
DISCRETISATIONS = ("euler", "zoh")

CIRCLE_SEGMENTS_RANGE = (1, 64)
TIME_STEPS_RANGE = (4, 5000)
VIA_SAMPLES_RANGE = (1, 1000)

# Defaults per method: (time_steps, via_samples). The paper uses the via grid as the time grid
# (the via sits on a step of the discretised dynamics); 18 intervals as in its Table 1.
PAPER_VIA_SAMPLES = 18
EXACT_TIME_STEPS = 100
EXACT_VIA_SAMPLES = 8
# exact: time steps of the coarse pass that locates the via times before the full-resolution search
EXACT_COARSE_TIME_STEPS = 20


def range_violation(name: str, value, allowed: tuple, alternative: str = "") -> str | None:
    """Why ``value`` lies outside the inclusive range ``allowed`` = (low, high), or None if inside.

    The one range check of the project: planner options, request fields and node parameters.
    ``alternative`` names a special value accepted besides the range ("-1 for the node's default").
    """
    low, high = allowed
    if low <= value <= high:
        return None
    return f"{name} must be in {low}..{high}{f' (or {alternative})' if alternative else ''}, got {value}"


def _check_int(value, name: str, allowed: tuple[int, int]) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int,)) and not (
        isinstance(value, float) and value.is_integer()
    ):
        raise InvalidRequestError(f"{name} must be an integer in {allowed[0]}..{allowed[1]}, got {value!r}")
    value = int(value)
    reason = range_violation(name, value, allowed)
    if reason:
        raise InvalidRequestError(reason)
    return value


@dataclass(frozen=True)
class PlannerOptions:
    """How to solve a :class:`~peakforce_ros.cm_planner.problem.CMProblem`.

    - ``method``: ``"exact"`` (second-order cone, continuous via-time search), ``"paper"``
      (polygon, via-time grid, bisection on M over LP feasibility) or ``"lp"`` (polygon, M as an
      LP variable, via-time grid).
    - ``circle_segments``: polygon segments per quadrant, n (paper/lp only), 1..64.
    - ``time_steps``: K steps of the time grid, 4..5000 (default 100 for exact; for paper/lp
      the via grid: ``via_samples``).
    - ``via_samples``: number of intervals of the via-time grid, 1..1000 (default 18 for paper/lp,
      8 for exact's coarse grid).
    - ``discretisation``: ``"euler"`` or ``"zoh"`` (default euler for paper, zoh otherwise).
    - ``coarse_time_steps``: time steps of the exact method's coarse via-time pass, 4..5000
      (default ``min(time_steps, 20)``).
    - ``deadline``: absolute ``time.monotonic()`` value; past it planning raises
      :class:`peakforce_ros.errors.PlanningTimeoutError` (checked before every solver call).
    - ``cancelled``: anything with ``is_set()`` (e.g. a threading.Event), or None; once it is set the
      solver stops at its next iteration and planning raises
      :class:`peakforce_ros.errors.PlanningInterruptedError`.
    """

    method: str = "exact"
    circle_segments: int = 5
    time_steps: int | None = None
    via_samples: int | None = None
    discretisation: str | None = None
    deadline: float | None = None
    coarse_time_steps: int | None = None
    cancelled: object = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        if self.method not in METHODS:
            raise InvalidRequestError(f"method must be one of {METHODS}, got {self.method!r}")
        object.__setattr__(
            self, "circle_segments", _check_int(self.circle_segments, "circle_segments", CIRCLE_SEGMENTS_RANGE)
        )
        if self.circle_segments is None:
            raise InvalidRequestError("circle_segments must be an integer in 1..64, got None")
        object.__setattr__(self, "time_steps", _check_int(self.time_steps, "time_steps", TIME_STEPS_RANGE))
        object.__setattr__(
            self, "coarse_time_steps", _check_int(self.coarse_time_steps, "coarse_time_steps", TIME_STEPS_RANGE)
        )
        object.__setattr__(self, "via_samples", _check_int(self.via_samples, "via_samples", VIA_SAMPLES_RANGE))
        if self.discretisation is not None and self.discretisation not in DISCRETISATIONS:
            raise InvalidRequestError(
                f"discretisation must be one of {DISCRETISATIONS}, got {self.discretisation!r}"
            )
        if self.deadline is not None:
            try:
                object.__setattr__(self, "deadline", float(self.deadline))
            except (TypeError, ValueError) as exc:
                raise InvalidRequestError(f"deadline must be a time.monotonic() value, got {self.deadline!r}") from exc

    @property
    def resolved_via_samples(self) -> int:
        if self.via_samples is not None:
            return self.via_samples
        return EXACT_VIA_SAMPLES if self.method == "exact" else PAPER_VIA_SAMPLES

    @property
    def resolved_time_steps(self) -> int:
        if self.time_steps is not None:
            return self.time_steps
        if self.method == "exact":
            return EXACT_TIME_STEPS
        return max(self.resolved_via_samples, TIME_STEPS_RANGE[0])

    @property
    def resolved_coarse_time_steps(self) -> int:
        if self.coarse_time_steps is not None:
            return min(self.coarse_time_steps, self.resolved_time_steps)
        return min(EXACT_COARSE_TIME_STEPS, self.resolved_time_steps)

    @property
    def resolved_discretisation(self) -> str:
        if self.discretisation is not None:
            return self.discretisation
        return "euler" if self.method == "paper" else "zoh"
