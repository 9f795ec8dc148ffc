"""The CM-space problem: a point (the robot's centre of mass) with double-integrator dynamics.

All positions are in metres in the base frame, velocities in m/s, accelerations in m/s^2,
times in seconds, masses in kilograms. ``dim`` is 2 (planar) or 3 (spatial).
Every constructor validates its input and raises
:class:`peakforce_ros.errors.InvalidRequestError` with a message naming the bad value.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from peakforce_ros.errors import InvalidRequestError

VIA_KINDS = ("equality", "at_least")


def as_vector(value, name: str, dim: int | None = None) -> np.ndarray:
    """``value`` as a finite float64 vector of length 2 or 3 (or ``dim``), else InvalidRequestError."""
    try:
        vector = np.array(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InvalidRequestError(f"{name} must be a list of numbers, got {value!r}") from exc
    expected = (2, 3) if dim is None else (dim,)
    if vector.size not in expected:
        raise InvalidRequestError(
            f"{name} must have {' or '.join(map(str, expected))} components, got {vector.size}: {value!r}"
        )
    if not np.all(np.isfinite(vector)):
        raise InvalidRequestError(f"{name} must be finite, got {vector.tolist()}")
    return vector


def as_positive_float(value, name: str) -> float:
    """``value`` as a finite float > 0, else InvalidRequestError."""
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidRequestError(f"{name} must be a number, got {value!r}") from exc
    if not np.isfinite(number) or number <= 0.0:
        raise InvalidRequestError(f"{name} must be finite and > 0, got {value!r}")
    return number


@dataclass(frozen=True)
class ViaConstraint:
    """A via constraint on the CM at a free time.

    ``kind="equality"``: the CM is at ``position`` at some time in ``[earliest, latest]``
    (default: the whole maneuver), as in the paper.
    ``kind="at_least"``: at that time the CM equals ``position`` in the components orthogonal
    to the unit vector ``direction``, and ``direction . c >= direction . position`` (the CM
    passes over the obstacle top ``position``, measured along ``direction``).
    """

    position: np.ndarray
    kind: str = "equality"
    direction: np.ndarray | None = None
    earliest: float | None = None
    latest: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "position", as_vector(self.position, "via position"))
        if self.kind not in VIA_KINDS:
            raise InvalidRequestError(f"via kind must be one of {VIA_KINDS}, got {self.kind!r}")
        if self.kind == "at_least":
            if self.direction is None:
                raise InvalidRequestError("an 'at_least' via needs a direction (a unit vector)")
            direction = as_vector(self.direction, "via direction", self.position.size)
            norm = float(np.linalg.norm(direction))
            if norm < 1e-9:
                raise InvalidRequestError(f"via direction must be non-zero, got {direction.tolist()}")
            object.__setattr__(self, "direction", direction / norm)
        elif self.direction is not None:
            raise InvalidRequestError("an 'equality' via takes no direction")
        for name in ("earliest", "latest"):
            value = getattr(self, name)
            if value is not None:
                try:
                    value = float(value)
                except (TypeError, ValueError) as exc:
                    raise InvalidRequestError(f"via {name} must be a number, got {value!r}") from exc
                if not np.isfinite(value):
                    raise InvalidRequestError(f"via {name} must be finite, got {value!r}")
                object.__setattr__(self, name, value)

    @property
    def dim(self) -> int:
        return self.position.size

    def window(self, duration: float) -> tuple[float, float]:
        """The time window ``[earliest, latest]`` in seconds, defaults filled from ``duration``."""
        earliest = 0.0 if self.earliest is None else self.earliest
        latest = duration if self.latest is None else self.latest
        return earliest, latest


def via_satisfied(via: ViaConstraint, position: np.ndarray, tolerance: float = 1e-9) -> bool:
    """True when the CM at ``position`` (m) meets ``via`` (within ``tolerance`` m)."""
    offset = np.asarray(position, dtype=np.float64) - via.position
    if via.kind == "equality":
        return bool(np.linalg.norm(offset) <= tolerance)
    along = float(offset @ via.direction)
    return bool(np.linalg.norm(offset - along * via.direction) <= tolerance and along >= -tolerance)


@dataclass(frozen=True)
class CMProblem:
    """Move the CM from a start state to a goal state in ``duration`` seconds.

    Minimise the peak of ``|a|`` (or ``|a - gravity|`` with a gravity vector, m/s^2) subject to
    the via constraints, in order, and an optional ``jerk_limit`` (m/s^3, per component, on the
    change of the piecewise-constant acceleration between successive time steps).
    Velocities default to zero (rest to rest). ``mass`` (kg) converts accelerations to forces.
    """

    start: np.ndarray
    goal: np.ndarray
    duration: float
    start_velocity: np.ndarray | None = None
    goal_velocity: np.ndarray | None = None
    vias: tuple = field(default_factory=tuple)
    mass: float = 1.0
    gravity: np.ndarray | None = None
    jerk_limit: float | None = None

    def __post_init__(self):
        start = as_vector(self.start, "start position")
        dim = start.size
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "goal", as_vector(self.goal, "goal position", dim))
        object.__setattr__(self, "duration", as_positive_float(self.duration, "duration"))
        for name in ("start_velocity", "goal_velocity"):
            value = getattr(self, name)
            value = np.zeros(dim) if value is None else as_vector(value, name.replace("_", " "), dim)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "mass", as_positive_float(self.mass, "mass"))
        gravity = None if self.gravity is None else as_vector(self.gravity, "gravity", dim)
        object.__setattr__(self, "gravity", gravity)
        if self.jerk_limit is not None:
            object.__setattr__(self, "jerk_limit", as_positive_float(self.jerk_limit, "jerk limit"))
        vias = tuple(self.vias)
        for index, via in enumerate(vias):
            if not isinstance(via, ViaConstraint):
                raise InvalidRequestError(f"via {index} must be a ViaConstraint, got {type(via).__name__}")
            if via.dim != dim:
                raise InvalidRequestError(
                    f"via {index} has {via.dim} components but start has {dim}: {via.position.tolist()}"
                )
            earliest, latest = via.window(self.duration)
            if not 0.0 <= earliest <= latest <= self.duration:
                raise InvalidRequestError(
                    f"via {index} window [{earliest}, {latest}] s must lie in [0, {self.duration}] s "
                    "with earliest <= latest"
                )
        for index, via in enumerate(vias):
            earliest, latest = via.window(self.duration)
            for instant, state, position in ((0.0, "start", self.start), (self.duration, "goal", self.goal)):
                if earliest == latest == instant and not via_satisfied(via, position):
                    raise InvalidRequestError(
                        f"via {index} at {via.position.tolist()} can only be met at t = {instant} s, where the CM "
                        f"is at its {state} {position.tolist()}: widen its window [{earliest}, {latest}] s"
                    )
        previous_earliest = 0.0
        for index, via in enumerate(vias):
            earliest, latest = via.window(self.duration)
            if latest < previous_earliest:
                raise InvalidRequestError(
                    f"via {index} must be reached by {latest} s, before the earliest time "
                    f"{previous_earliest} s of the via before it; vias are met in order"
                )
            previous_earliest = max(previous_earliest, earliest)
        object.__setattr__(self, "vias", vias)

    @property
    def dim(self) -> int:
        """Number of CM coordinates (2 or 3)."""
        return self.start.size

    @property
    def gravity_vector(self) -> np.ndarray:
        """Gravity (m/s^2, base frame); zero without gravity."""
        return np.zeros(self.dim) if self.gravity is None else self.gravity

    def rest_to_rest_peak_accel(self) -> float:
        """Closed-form optimum without vias, gravity or jerk limit, rest to rest: 4 |dc| / T^2 (m/s^2)."""
        return 4.0 * float(np.linalg.norm(self.goal - self.start)) / self.duration**2
