"""CM-space scenarios (YAML) for ``peakforce-plan``.

A scenario with a top-level ``robot`` key is a robot scenario (:mod:`peakforce_ros.scenarios.robot`);
anything else is a CM-space scenario, described here.

CM-space scenario schema (positions in metres in the base frame, seconds, kilograms, m/s^2)::

    name: paper_general                 # optional, free text
    description: ...                    # optional, free text
    duration: 1.0                       # s, > 0 (the first guess when peak_force_limit is given)
    mass: 1.0                           # kg, > 0 (default 1)
    gravity: [0.0, -9.81]               # m/s^2, optional: then |a - g| is bounded
    jerk_limit: 50.0                    # m/s^3, optional, per component
    peak_force_limit: 20.0              # N, optional: minimum-time mode instead of fixed duration
    start: {position: [0, 0], velocity: [0, 0]}    # velocity optional (default rest)
    goal:  {position: [1, 0], velocity: [0, 0]}
    vias:                               # optional, met in this order
      - {position: [0.5, 0.5], kind: equality, earliest: 0.1, latest: 0.9}
      - {position: [0.8, 0.3], kind: at_least, direction: [0, 1]}
    planner:                            # optional
      method: exact                     # exact | paper | lp
      circle_segments: 5
      time_steps: 100
      via_samples: 8
      discretisation: zoh               # euler | zoh
      paper: {via_samples: 18}          # per-method settings, used only with that method

Settings resolve in this order, later wins: built-in defaults, ``planner`` keys, the
``planner.<method>`` block, command-line options. Every error is an InvalidRequestError whose
message names the key and the value.
"""

from __future__ import annotations

from dataclasses import dataclass

from peakforce_ros.cm_planner import CMProblem, PlannerOptions
from peakforce_ros.errors import InvalidRequestError
from peakforce_ros.scenarios.files import check_keys, check_planner_block, planner_settings, via_constraints

CM_KEYS = {
    "name", "description", "duration", "mass", "gravity", "jerk_limit", "peak_force_limit",
    "start", "goal", "vias", "planner",
}
STATE_KEYS = {"position", "velocity"}
PLANNER_KEYS = {"method", "circle_segments", "time_steps", "via_samples", "discretisation", "coarse_time_steps"}


def _state(data, name):
    if name not in data:
        raise InvalidRequestError(f"scenario needs '{name}' with a 'position'")
    state = data[name]
    check_keys(state, STATE_KEYS, f"'{name}'")
    if "position" not in state:
        raise InvalidRequestError(f"'{name}' needs a 'position' (list of 2 or 3 numbers, m)")
    return state["position"], state.get("velocity")


@dataclass(frozen=True)
class CMScenario:
    """A loaded CM-space scenario: the problem, the planner settings, the optional force limit (N)."""

    name: str
    problem: CMProblem
    planner: dict
    peak_force_limit: float | None = None

    def options(self, **overrides) -> PlannerOptions:
        """Planner options: scenario settings, then the method block, then non-None ``overrides``."""
        return PlannerOptions(**planner_settings(self.planner, overrides))


def cm_scenario_from_dict(data: dict, default_name: str = "scenario") -> CMScenario:
    """Build a :class:`CMScenario` from a parsed YAML mapping (see the module docstring)."""
    check_keys(data, CM_KEYS, "the scenario")
    if "duration" not in data:
        raise InvalidRequestError("scenario needs 'duration' (s, > 0)")
    start, start_velocity = _state(data, "start")
    goal, goal_velocity = _state(data, "goal")
    vias = via_constraints(data.get("vias") or [], "vias", "via", need_position=True)
    planner = check_planner_block(data.get("planner"), PLANNER_KEYS)
    problem = CMProblem(
        start=start,
        goal=goal,
        duration=data["duration"],
        start_velocity=start_velocity,
        goal_velocity=goal_velocity,
        vias=vias,
        mass=data.get("mass", 1.0),
        gravity=data.get("gravity"),
        jerk_limit=data.get("jerk_limit"),
    )
    limit = data.get("peak_force_limit")
    if limit is not None:
        try:
            limit = float(limit)
        except (TypeError, ValueError) as exc:
            raise InvalidRequestError(f"'peak_force_limit' must be a number in N, got {limit!r}") from exc
    scenario = CMScenario(str(data.get("name", default_name)), problem, planner, limit)
    scenario.options()  # validate the planner settings now, not at planning time
    return scenario
