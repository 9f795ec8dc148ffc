"""Robot scenarios (YAML) for ``peakforce-plan``: loading, planning and the JSON summary.

Schema (radians, metres, seconds, m/s^2, newtons; positions in the robot's base frame)::

    name: paper_two_link                # optional
    description: ...                    # optional
    robot: {urdf_path: config/urdf/two_link.urdf}   # relative to the package root (the folder
                                        # holding config/), the scenario's folder or the cwd;
                                        # or {name: ur5} (example-robot-data); optional
                                        # locked_joints: [names] held fixed (the Panda's fingers)
    duration: 5.0                       # s, > 0 (the first guess when peak_force_limit is given)
    gravity: [0.0, 0.0, 0.0]            # m/s^2, base frame (default zero)
    peak_force_limit: 3.0               # N, optional: minimum-time mode
    start: {joint1: 0.2389, joint2: -2.2374}   # joint name -> position, or a list in joint order
    goal:  {joint1: 0.5641, joint2: -0.9799}
    boxes:                              # optional obstacle boxes
      - {id: table, center: [7.6, -1.0, 0.0], size: [2.8, 2.0, 1.0],
         quaternion: [0, 0, 0, 1], frame: ""}  # quaternion (x, y, z, w), frame optional
    joint_limits: config/ur5_joint_limits.yaml  # optional: MoveIt's joint_limits.yaml (found like
                                        # urdf_path), or its per-joint mapping inline:
                                        # {shoulder_pan_joint: {has_acceleration_limits: true,
                                        #  max_acceleration: 5.0}, ...}
    cm_vias:                            # optional expert CM vias (the paper's d_obs/h_obs)
      - {position: [2.82, 1.3], kind: equality}
    maneuver:                           # optional ManeuverOptions fields
      output_rate_hz: 100
      collision_margin: 0.01
      collision_check_rate_hz: 1000
      timeout_s: 10
      max_iterations: 8
      jerk_limit: null
    planner: {method: exact, circle_segments: 5, time_steps: null, via_samples: null,
              paper: {via_samples: 14}}  # per-method blocks as in CM scenarios

Command-line options (``--method`` ...) override the ``planner`` block.
"""

from __future__ import annotations

import os
from pathlib import Path

from peakforce_ros.errors import (
    InfeasibleError,
    InvalidGoalError,
    InvalidRequestError,
    InvalidStartError,
    NoCollisionFreePlanError,
    PlanningTimeoutError,
)
from peakforce_ros.robot.joint_limits import JointLimits
from peakforce_ros.robot.maneuver import ManeuverOptions, plan_maneuver
from peakforce_ros.robot.model import RobotModel
from peakforce_ros.robot.obstacles import ObstacleBox
from peakforce_ros.scenarios.files import (
    check_keys,
    check_planner_block,
    load_scenario_file,
    package_roots,
    planner_settings,
    scenario_folder,
    via_constraints,
)

ROBOT_SCENARIO_KEYS = {
    "name", "description", "robot", "duration", "gravity", "peak_force_limit", "start", "goal",
    "boxes", "cm_vias", "maneuver", "planner", "joint_limits",
}
ROBOT_KEYS = {"urdf_path", "name", "locked_joints"}
BOX_KEYS = {"id", "center", "quaternion", "size", "frame"}
MANEUVER_KEYS = {"output_rate_hz", "collision_margin", "collision_check_rate_hz", "timeout_s", "max_iterations", "jerk_limit"}
PLANNER_KEYS = {"method", "circle_segments", "time_steps", "via_samples"}
#: ``error_code`` of the JSON summary of a plan that failed as a result (not as bad input): the
#: name of the PlanManeuver response code the service gives for the same failure.
FAILURE_CODES = {
    InfeasibleError: "INFEASIBLE",
    NoCollisionFreePlanError: "NO_COLLISION_FREE_PLAN",
    PlanningTimeoutError: "TIMED_OUT",
}


def _search_roots(scenario_path):
    """Folders a relative ``urdf_path`` is looked up in: the package root above the scenario's
    folder and that folder, the cwd, the source checkout and the installed share directory."""
    roots = []
    if scenario_path is not None:
        folder = Path(scenario_path).resolve().parent
        roots += [folder.parent.parent, folder]
    roots.append(Path.cwd())
    return roots + package_roots()


def resolve_urdf_path(urdf_path, scenario_path=None, key="robot urdf_path") -> Path:
    """The file (a URDF, or another file named by ``key``) named by a scenario: absolute, or
    relative to the package root, the scenario's folder, the cwd, the installed share directory;
    InvalidRequestError if absent."""
    path = Path(os.path.expanduser(str(urdf_path)))
    candidates = [path] if path.is_absolute() else [root / path for root in _search_roots(scenario_path)]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise InvalidRequestError(
        f"{key} {str(urdf_path)!r} not found (looked in {[str(c.parent) for c in candidates]})"
    )


def load_joint_limits(robot, value, scenario_path=None) -> JointLimits | None:
    """The scenario's ``joint_limits``: a MoveIt joint_limits.yaml path, or its per-joint mapping."""
    if value is None:
        return None
    if isinstance(value, str):
        return JointLimits.from_yaml_file(robot, resolve_urdf_path(value, scenario_path, "joint_limits file"))
    if isinstance(value, dict):
        return JointLimits.from_mapping(robot, {"joint_limits": value}, source="the scenario's joint_limits")
    raise InvalidRequestError(f"'joint_limits' must be a joint_limits.yaml path or a mapping of joints, got {value!r}")


def load_robot(spec, scenario_path=None) -> RobotModel:
    """The RobotModel of a scenario's ``robot`` mapping."""
    check_keys(spec, ROBOT_KEYS, "'robot'")
    if ("urdf_path" in spec) == ("name" in spec):
        raise InvalidRequestError(f"'robot' needs exactly one of 'urdf_path' or 'name', got {spec!r}")
    locked = spec.get("locked_joints") or []
    if not isinstance(locked, list) or not all(isinstance(joint, str) for joint in locked):
        raise InvalidRequestError(f"'robot.locked_joints' must be a list of joint names, got {locked!r}")
    if "name" in spec:
        return RobotModel.from_example_robot_data(str(spec["name"]), locked_joints=locked)
    path = resolve_urdf_path(spec["urdf_path"], scenario_path)
    return RobotModel.from_urdf_file(path, name=path.stem, locked_joints=locked)


#: The shipped scenario (config/scenarios) whose ``robot`` mapping configures each robot by name.
SHIPPED_ROBOT_SCENARIOS = {"two_link": "paper_two_link.yaml", "ur5": "ur5_box.yaml", "panda": "panda_box.yaml"}


def shipped_robot(name: str) -> RobotModel:
    """The robot ``name`` (``two_link``, ``ur5``, ``panda``) as its shipped scenario configures it:
    the same URDF or example-robot-data model and the same locked joints (the Panda's fingers)."""
    if name not in SHIPPED_ROBOT_SCENARIOS:
        raise InvalidRequestError(f"no shipped scenario configures robot {name!r}; known: {sorted(SHIPPED_ROBOT_SCENARIOS)}")
    path = scenario_folder() / SHIPPED_ROBOT_SCENARIOS[name]
    return load_robot(load_scenario_file(path)["robot"], path)


def _joints(robot, value, role):
    error = InvalidStartError if role == "start" else InvalidGoalError
    if isinstance(value, dict):
        return robot.joint_vector(list(value.keys()), list(value.values()), role=role)
    if isinstance(value, (list, tuple)):
        if len(value) != robot.nq:
            raise error(f"'{role}' lists {len(value)} positions, robot '{robot.name}' has {robot.nq} joints {robot.joint_names}")
        return robot.joint_vector(robot.joint_names, value, role=role)
    raise error(f"'{role}' must map joint names to positions (rad) or list them in joint order, got {value!r}")


def _gravity(value) -> tuple:
    """The scenario's ``gravity`` (m/s^2, base frame) as 3 floats; absent or null = zero. The
    length and finiteness are :meth:`ManeuverOptions.validated`'s to check, naming the value."""
    if value is None:
        return (0.0, 0.0, 0.0)
    if not isinstance(value, (list, tuple)):
        raise InvalidRequestError(f"'gravity' must be a list of 3 numbers (m/s^2, base frame), got {value!r}")
    try:
        return tuple(float(g) for g in value)
    except (TypeError, ValueError):
        raise InvalidRequestError(f"'gravity' must be a list of 3 numbers (m/s^2, base frame), got {value!r}") from None


class RobotScenario:
    """A loaded robot scenario: robot, start/goal (rad), duration (s), boxes, options."""

    def __init__(self, data: dict, scenario_path=None, default_name="scenario"):
        check_keys(data, ROBOT_SCENARIO_KEYS, "the robot scenario")
        self.name = str(data.get("name", default_name))
        self.robot_spec = dict(data["robot"]) if isinstance(data.get("robot"), dict) else data.get("robot")
        self.robot = load_robot(self.robot_spec, scenario_path)
        if "start" not in data or "goal" not in data:
            raise InvalidRequestError("a robot scenario needs 'start' and 'goal' joint positions")
        self.q_start = _joints(self.robot, data["start"], "start")
        self.q_goal = _joints(self.robot, data["goal"], "goal")
        self.joint_limits = load_joint_limits(self.robot, data.get("joint_limits"), scenario_path)
        self.peak_force_limit = data.get("peak_force_limit")
        if "duration" not in data and self.peak_force_limit is None:
            raise InvalidRequestError("scenario needs 'duration' (s, > 0)")
        self.duration = data.get("duration")
        self.gravity = _gravity(data.get("gravity"))
        raw_boxes = data.get("boxes") or []
        if not isinstance(raw_boxes, list):
            raise InvalidRequestError(f"'boxes' must be a list of mappings, got {raw_boxes!r}")
        boxes = []
        for index, raw in enumerate(raw_boxes):
            check_keys(raw, BOX_KEYS, f"box {index}")
            for key in ("center", "size"):
                if key not in raw:
                    raise InvalidRequestError(f"box {index} needs '{key}'")
            for key in ("center", "size", "quaternion"):
                if key in raw and not isinstance(raw[key], (list, tuple)):
                    raise InvalidRequestError(f"box {index}: '{key}' must be a list of numbers, got {raw[key]!r}")
            boxes.append(ObstacleBox(str(raw.get("id", f"box{index}")), tuple(raw["center"]),
                                     tuple(raw.get("quaternion", (0.0, 0.0, 0.0, 1.0))), tuple(raw["size"]),
                                     str(raw.get("frame", "") or "")))
        self.boxes = tuple(boxes)
        raw_vias = data.get("cm_vias")
        self.cm_vias = None if raw_vias is None else via_constraints(raw_vias, "cm_vias", "cm via")
        maneuver = data.get("maneuver") or {}
        if not isinstance(maneuver, dict):
            raise InvalidRequestError(f"'maneuver' must be a mapping of ManeuverOptions fields, got {maneuver!r}")
        self.maneuver = dict(maneuver)
        check_keys(self.maneuver, MANEUVER_KEYS, "'maneuver'")
        self.planner = check_planner_block(data.get("planner"), PLANNER_KEYS)
        self.options()  # validate now

    def options(self, method=None, circle_segments=None, time_steps=None, via_samples=None) -> ManeuverOptions:
        """ManeuverOptions: scenario planner keys, the method's block, then non-None overrides."""
        settings = planner_settings(self.planner, {"method": method, "circle_segments": circle_segments,
                                                   "time_steps": time_steps, "via_samples": via_samples})
        settings.update(self.maneuver)
        settings["gravity"] = self.gravity
        settings["cm_vias"] = self.cm_vias
        if self.joint_limits is not None:
            settings["joint_limits"] = self.joint_limits
        if self.peak_force_limit is not None:
            settings["minimum_time"] = True
            settings["peak_force_limit"] = self.peak_force_limit
        return ManeuverOptions(**settings).validated()

    def plan(self, options=None):
        """Run :func:`plan_maneuver` on this scenario."""
        return plan_maneuver(self.robot, self.q_start, self.q_goal, self.duration, self.boxes, options or self.options())


def result_dict(scenario: RobotScenario, options: ManeuverOptions, result, solve_time_s: float) -> dict:
    """JSON-ready summary of a robot maneuver (``solve_time_s``: the whole plan_maneuver call)."""
    plan = result.cm_plan
    trajectory = result.trajectory
    return {
        "scenario": scenario.name,
        "robot": dict(scenario.robot_spec),
        "joint_names": list(result.joint_names),
        "method": plan.method,
        "feasible": True,
        "reason": "",
        "mode": "minimum_time" if options.minimum_time else "fixed_duration",
        "duration": float(result.duration),
        "mass": float(scenario.robot.total_mass),
        "gravity": [float(g) for g in options.gravity],
        "peak_accel": float(plan.peak_accel),
        "peak_force": float(plan.peak_force),
        "peak_base_force": float(result.peak_base_force),
        "peak_base_torque": float(result.peak_base_torque),
        "via_times": [float(t) for t in result.via_times],
        "cm_vias": [
            {"position": v.position.tolist(), "kind": v.kind,
             "direction": None if v.direction is None else v.direction.tolist()}
            for v in result.cm_vias
        ],
        "solve_time_s": float(solve_time_s),
        "solver_calls": int(plan.solver_calls),
        "time_steps": int(plan.time_steps),
        "circle_segments": plan.circle_segments,
        "discretisation": plan.discretisation,
        "iterations": int(result.diagnostics.get("iterations", 0)),
        "collision_checks": int(result.diagnostics.get("collision_checks", 0)),
        "timings": {k: float(v) for k, v in result.timings.items()},
        "trajectory": {
            "t": trajectory.t.tolist(),
            "positions": trajectory.positions.tolist(),
            "velocities": trajectory.velocities.tolist(),
            "accelerations": trajectory.accelerations.tolist(),
        },
    }


def failure_dict(scenario: RobotScenario, options: ManeuverOptions, error, solve_time_s: float) -> dict:
    return {
        "scenario": scenario.name,
        "robot": dict(scenario.robot_spec),
        "joint_names": list(scenario.robot.joint_names),
        "method": options.method,
        "feasible": False,
        "reason": str(error),
        "error_code": FAILURE_CODES.get(type(error), "INTERNAL_ERROR"),
        "gravity": [float(g) for g in options.gravity],
        "solve_time_s": float(solve_time_s),
    }
