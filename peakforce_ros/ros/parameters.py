"""Node parameters: one declarative spec per parameter (default, description, range, read-only),
their validation (used by the nodes' set-parameters callbacks), and the robot model they select.

Validation is plain Python: :func:`check_value` returns the reason a value is refused, or None,
so it is unit-tested without a ROS graph.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult

from peakforce_ros.cm_planner.options import CIRCLE_SEGMENTS_RANGE, METHODS, TIME_STEPS_RANGE, VIA_SAMPLES_RANGE, range_violation
from peakforce_ros.errors import InvalidRequestError
from peakforce_ros.control.trajectory_controller import DEFAULT_START_TOLERANCE, DEFAULT_STOP_DECELERATION

#: The command topic of ros2_control's JointTrajectoryController named joint_trajectory_controller.
DEFAULT_CONTROLLER_TOPIC = "/joint_trajectory_controller/joint_trajectory"

@dataclass(frozen=True)
class PlannerDefaults:
    """The planner node's parameters that a request may override (see config/planner.yaml).

    ``time_steps`` / ``via_samples`` 0 mean "the method's default"; ``gravity`` in m/s^2, base frame;
    ``output_rate_hz`` in Hz; ``collision_margin`` in metres; ``planning_timeout`` in seconds;
    ``joint_limits``: the ``JointLimits`` read from ``joint_limits_file`` at start-up, or None.
    ``sampling_workers``: worker processes for the sampled strategy's draws (None: one per further core).
    """

    method: str = "exact"
    circle_segments: int = 5
    time_steps: int = 0
    via_samples: int = 0
    gravity: tuple = (0.0, 0.0, 0.0)
    output_rate_hz: float = 100.0
    collision_margin: float = 0.01
    planning_timeout: float = 10.0
    max_iterations: int = 8
    joint_limits: Any = None  # JointLimits from joint_limits_file, or None (the URDF's limits)
    sampling_workers: int | None = None




_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
    "float[]": ParameterType.PARAMETER_DOUBLE_ARRAY,
    "str[]": ParameterType.PARAMETER_STRING_ARRAY,
}


@dataclass(frozen=True)
class ParameterSpec:
    """One node parameter. ``kind`` is bool, int, float, str, "float[]" or "str[]";
    ``value_range`` an inclusive (low, high) for int/float; ``check`` an extra test returning a reason."""

    name: str
    default: Any
    kind: Any
    description: str
    value_range: tuple | None = None
    read_only: bool = False
    constraints: str = ""
    check: Callable[[Any], str | None] | None = field(default=None, compare=False)

    @property
    def parameter_type(self) -> int:
        return _TYPES[self.kind]

    def descriptor(self) -> ParameterDescriptor:
        descriptor = ParameterDescriptor(
            name=self.name, type=self.parameter_type, description=self.description,
            read_only=self.read_only, additional_constraints=self.constraints,
        )
        if self.value_range is not None and self.kind is int:
            descriptor.integer_range = [IntegerRange(from_value=self.value_range[0], to_value=self.value_range[1], step=0)]
        if self.value_range is not None and self.kind is float:
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=float(self.value_range[0]), to_value=float(self.value_range[1]), step=0.0)
            ]
        return descriptor


def check_value(spec: ParameterSpec, value) -> str | None:
    """Why ``value`` is not acceptable for ``spec`` (a sentence naming the value), or None if it is.

    A spec whose default is None (declared by type only) also accepts None (unset)."""
    kind = spec.kind
    if value is None and spec.default is None:
        return None
    if kind is bool:
        if not isinstance(value, bool):
            return f"{spec.name} must be a bool, got {value!r}"
    elif kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            return f"{spec.name} must be an integer, got {value!r}"
    elif kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"{spec.name} must be a number, got {value!r}"
        if not math.isfinite(value):
            return f"{spec.name} must be finite, got {value!r}"
    elif kind is str:
        if not isinstance(value, str):
            return f"{spec.name} must be a string, got {value!r}"
    elif kind == "float[]":
        try:
            values = [float(v) for v in value]
        except (TypeError, ValueError):
            return f"{spec.name} must be a list of numbers, got {value!r}"
        if not all(math.isfinite(v) for v in values):
            return f"{spec.name} must contain finite numbers, got {list(value)!r}"
    elif kind == "str[]":
        if isinstance(value, str) or not all(isinstance(v, str) for v in value):
            return f"{spec.name} must be a list of strings, got {value!r}"
    if spec.value_range is not None and kind in (int, float):
        reason = range_violation(spec.name, value, spec.value_range)
        if reason:
            return reason
    if spec.check is not None:
        return spec.check(value)
    return None


def _one_of(name: str, allowed) -> Callable[[Any], str | None]:
    def check(value):
        return None if value in allowed else f"{name} must be one of {list(allowed)}, got {value!r}"

    return check


def _zero_or_range(name: str, allowed: tuple[int, int]) -> Callable[[Any], str | None]:
    def check(value):
        return None if value == 0 else range_violation(name, value, allowed, "0 for the method's default")

    return check


def _length(name: str, length: int) -> Callable[[Any], str | None]:
    def check(value):
        return None if len(value) == length else f"{name} must have {length} components, got {len(value)}: {list(value)}"

    return check


ROBOT_PARAMETERS = (
    ParameterSpec("robot_description", "", str, "URDF of the robot (the ROS convention); empty: robot_name, urdf_path or the paper's two-link arm", read_only=True),
    ParameterSpec("robot_name", "", str, "example-robot-data robot (e.g. ur5, panda) used when robot_description is empty", read_only=True),
    ParameterSpec("urdf_path", "", str, "URDF file used when robot_description and robot_name are empty", read_only=True),
    ParameterSpec("locked_joints", None, "str[]", "joints held fixed at the robot's reference configuration "
                  "(e.g. panda_finger_joint1, panda_finger_joint2 for the Panda arm); unset (default): none", read_only=True),
    ParameterSpec("robot_description_from_topic", False, bool,
                  "take the robot's URDF from /robot_description (std_msgs/String, transient local, as robot_state_publisher "
                  "publishes it) instead of robot_description, robot_name or urdf_path", read_only=True),
    ParameterSpec("robot_description_timeout", 30.0, float,
                  "how long a node with robot_description_from_topic waits for /robot_description at start-up (s)",
                  value_range=(0.1, 3600.0), read_only=True),
)

GRAVITY = ParameterSpec(
    "gravity", [0.0, 0.0, 0.0], "float[]", "gravity vector in base_frame (m/s^2; rotated into the robot's root frame); the paper's setting is zero",
    constraints="3 finite components", check=_length("gravity", 3),
)

BASE_FRAME = ParameterSpec(
    "base_frame", "", str,
    "frame of boxes without a frame_id, of CM vias, gravity, wrench profiles and markers: a link fixed to the robot's root (e.g. world, "
    "base_link, a fixed table link); values are transformed into it; empty: the root link", read_only=True,
)
CONTROLLER_TOPIC = ParameterSpec(
    "controller_topic", DEFAULT_CONTROLLER_TOPIC, str,
    "command topic of the joint trajectory controller (trajectory_msgs/JointTrajectory) that executes plans", read_only=True,
)
START_TOLERANCE = ParameterSpec(
    "start_tolerance", DEFAULT_START_TOLERANCE, float,
    "largest distance of a trajectory's start from the arm's current state for it to be executed (rad or m)",
    value_range=(0.0, 1.0),
)

PLANNER_PARAMETERS = ROBOT_PARAMETERS + (
    BASE_FRAME,
    ParameterSpec("method", "exact", str, "planning method: exact (cone program), paper (LP bisection), lp (one LP per via time)",
                  constraints="one of " + ", ".join(METHODS), check=_one_of("method", METHODS)),
    ParameterSpec("circle_segments", 5, int, "polygon segments per quadrant for the paper and lp methods", value_range=CIRCLE_SEGMENTS_RANGE),
    ParameterSpec("time_steps", 0, int, "time steps of the transcription; 0: the method's default",
                  value_range=(0, TIME_STEPS_RANGE[1]), constraints=f"0 or {TIME_STEPS_RANGE[0]}..{TIME_STEPS_RANGE[1]}",
                  check=_zero_or_range("time_steps", TIME_STEPS_RANGE)),
    ParameterSpec("via_samples", 0, int, "intervals of the via-time grid; 0: the method's default",
                  value_range=(0, VIA_SAMPLES_RANGE[1]), constraints=f"0 or {VIA_SAMPLES_RANGE[0]}..{VIA_SAMPLES_RANGE[1]}",
                  check=_zero_or_range("via_samples", VIA_SAMPLES_RANGE)),
    GRAVITY,
    ParameterSpec("output_rate", 100.0, float, "sample rate of the returned trajectory and wrench profile (Hz)", value_range=(1.0, 1000.0)),
    ParameterSpec("collision_margin", 0.01, float, "clearance kept from every obstacle box (m)", value_range=(0.0, 1.0)),
    ParameterSpec("planning_timeout", 10.0, float, "a request not planned within this wall time is answered TIMED_OUT (s)", value_range=(0.01, 300.0)),
    ParameterSpec("max_iterations", 8, int, "collision-repair iterations of the robot layer", value_range=(1, 100)),
    ParameterSpec("joint_limits_file", "", str, "MoveIt-style joint_limits.yaml (velocity and acceleration limits per joint); "
                  "empty: the URDF's limits, no acceleration limits", read_only=True),
    ParameterSpec("joint_state_timeout", 1.0, float, "an empty start uses /joint_states only if it is younger than this (s)", value_range=(0.001, 3600.0)),
    ParameterSpec("max_concurrent_plans", 2, int, "requests planned at the same time; more wait their turn", value_range=(1, 16), read_only=True),
    ParameterSpec("sampling_workers", -1, int, "worker processes that draw the sampled strategy's RRTConnect seeds beside the "
                  "planner (the same plans, in less wall time); -1: one per further core, at most 4; 0: none",
                  value_range=(-1, 16), read_only=True),
    CONTROLLER_TOPIC,
    START_TOLERANCE,
    ParameterSpec("start_velocity_tolerance", 0.01, float,
                  "a start (given or /joint_states) whose joints are all slower than this counts as at rest (rad/s or m/s)",
                  value_range=(0.0, 1.0)),
    ParameterSpec("stop_deceleration", DEFAULT_STOP_DECELERATION, float,
                  "deceleration of the stop sent when a plan_and_execute goal is cancelled during execution (rad/s^2)",
                  value_range=(0.01, 100.0)),
    ParameterSpec("joint_limit_tolerance", 1e-3, float,
                  "a start or goal this far outside a joint limit counts as on the limit (rad or m)", value_range=(0.0, 0.1)),
)

CHECKER_PARAMETERS = ROBOT_PARAMETERS + (
    BASE_FRAME,
    GRAVITY,
    ParameterSpec("check_rate", 1000.0, float, "rate at which the trajectory is interpolated and the wrench recomputed (Hz)", value_range=(1000.0, 100000.0)),
    ParameterSpec("warn_tolerance", 0.01, float, "relative peak-force error above which the verdict is WARN", value_range=(0.0, 1.0)),
    ParameterSpec("error_tolerance", 0.05, float, "relative peak-force error above which the verdict is ERROR", value_range=(0.0, 10.0)),
    ParameterSpec("drift_tolerance", 1e-3, float, "largest drift (rad or m) between integrated and commanded positions for OK", value_range=(0.0, 10.0)),
    ParameterSpec("executed_warn_tolerance", 0.05, float, "relative peak-force error of an executed motion above which it is WARN", value_range=(0.0, 1.0)),
    ParameterSpec("executed_error_tolerance", 0.15, float, "relative peak-force error of an executed motion above which it is ERROR", value_range=(0.0, 10.0)),
    ParameterSpec("settle_time", 0.5, float, "time after a trajectory's end before its executed motion is checked (s)", value_range=(0.0, 60.0)),
    ParameterSpec("check_executed", True, bool, "also check the motion executed on /joint_states"),
    ParameterSpec("wrench_topic", "", str, "geometry_msgs/WrenchStamped topic of a base F/T sensor (e.g. /base_ft_sensor/wrench); "
                  "empty: no sensor check", read_only=True),
    ParameterSpec("wrench_batch_topic", "", str, "peakforce_interfaces/BaseWrenchProfile topic carrying the same sensor's samples in "
                  "batches (sim_arm's /base_ft_sensor/wrench_batch); when set, the sensor record is read from it instead of "
                  "wrench_topic", read_only=True),
    ParameterSpec("sensor_warn_tolerance", 0.02, float, "relative error of the sensor's peak force above which it is WARN", value_range=(0.0, 1.0)),
    ParameterSpec("sensor_error_tolerance", 0.1, float, "relative error of the sensor's peak force above which it is ERROR", value_range=(0.0, 10.0)),
    ParameterSpec("sensor_rms_tolerance", 0.05, float, "RMS sensor-vs-plan force difference over the planned peak above which it is WARN "
                  "(ERROR above 3x)", value_range=(0.0, 10.0)),
    ParameterSpec("sensor_max_shift", 0.25, float, "largest delay (s) searched between sending a plan and the sensor's record of it",
                  value_range=(0.0, 10.0)),
)

FAKE_ARM_PARAMETERS = ROBOT_PARAMETERS + (
    ParameterSpec("joint_names", None, "str[]", "joints to publish, unset (default): the robot model's joints", read_only=True),
    ParameterSpec("initial_positions", None, "float[]",
                  "initial joint positions (rad or m), one per joint; unset (default): the paper's start for the paper's "
                  "two-link arm, else zero clipped to the limits", read_only=True),
    ParameterSpec("publish_rate", 100.0, float, "rate of /joint_states (Hz)", value_range=(1.0, 1000.0), read_only=True),
    ParameterSpec("publish_robot_description", False, bool,
                  "publish the arm's URDF on /robot_description (transient local), as robot_state_publisher does", read_only=True),
    CONTROLLER_TOPIC,
    START_TOLERANCE,
)


def spec_by_name(specs) -> dict:
    return {spec.name: spec for spec in specs}


def declare_parameters(node, specs) -> None:
    """Declare every spec on ``node`` with its descriptor and install a set-parameters callback
    that refuses invalid values with a reason (the node keeps its previous value)."""
    from rclpy.parameter import Parameter

    for spec in specs:
        default = spec.default if spec.default is not None else Parameter.Type(spec.parameter_type)
        node.declare_parameter(spec.name, default, spec.descriptor())
    by_name = spec_by_name(specs)

    def on_set_parameters(parameters) -> SetParametersResult:
        reasons = []
        for parameter in parameters:
            spec = by_name.get(parameter.name)
            if spec is None:
                continue
            reason = check_value(spec, parameter.value)
            if reason is not None:
                reasons.append(reason)
        return SetParametersResult(successful=not reasons, reason="; ".join(reasons))

    node.add_on_set_parameters_callback(on_set_parameters)


def parameter_value(node, name: str):
    """The value of a declared parameter, None if it was declared by type only and never set."""
    from rclpy.exceptions import ParameterUninitializedException

    try:
        return node.get_parameter(name).value
    except ParameterUninitializedException:
        return None


def validate_initial(node, specs) -> None:
    """Check the values the node started with (from YAML or --ros-args) and raise
    InvalidRequestError naming every invalid one; the set-parameters callback only sees later changes."""
    reasons = []
    for spec in specs:
        reason = check_value(spec, parameter_value(node, spec.name))
        if reason is not None:
            reasons.append(reason)
    if reasons:
        raise InvalidRequestError("invalid parameters: " + "; ".join(reasons))


def load_robot(robot_description: str = "", robot_name: str = "", urdf_path: str = "", locked_joints=None):
    """The RobotModel the robot parameters select: at most one of the first three may be set; none:
    the paper's two-link arm. ``locked_joints`` (names) are held fixed."""
    from peakforce_ros.robot import RobotModel

    given = [name for name, value in (("robot_description", robot_description), ("robot_name", robot_name),
                                       ("urdf_path", urdf_path)) if value]
    if len(given) > 1:
        raise InvalidRequestError(f"set only one of robot_description, robot_name, urdf_path; got {given}")
    locked = tuple(locked_joints or ())
    if robot_description:
        return RobotModel.from_urdf_string(robot_description, locked_joints=locked)
    if robot_name:
        return RobotModel.from_example_robot_data(robot_name, locked_joints=locked)
    if urdf_path:
        return RobotModel.from_urdf_file(urdf_path, locked_joints=locked)
    if locked:
        raise InvalidRequestError(f"locked_joints {list(locked)} given without a robot (robot_description, robot_name or urdf_path)")
    return RobotModel.paper_two_link()


#: The parameters that choose a robot by value (at most one of them may be set).
ROBOT_CHOICE = ("robot_description", "robot_name", "urdf_path")


def robot_choice(node) -> dict:
    """``node``'s values of the ROBOT_CHOICE parameters."""
    return {name: parameter_value(node, name) for name in ROBOT_CHOICE}


def load_joint_limits(robot, joint_limits_file: str = ""):
    """The JointLimits of ``joint_limits_file`` for ``robot``, or None when the file parameter is empty."""
    if not joint_limits_file:
        return None
    from peakforce_ros.robot.joint_limits import JointLimits

    return JointLimits.from_yaml_file(robot, joint_limits_file)


def load_robot_from_node(node):
    """The RobotModel selected by ``node``'s robot parameters; with ``robot_description_from_topic``
    the URDF on /robot_description (then none of ROBOT_CHOICE may be set)."""
    choice = robot_choice(node)
    locked_joints = parameter_value(node, "locked_joints")
    if parameter_value(node, "robot_description_from_topic"):
        given = [name for name, value in choice.items() if value]
        if given:
            raise InvalidRequestError(f"robot_description_from_topic takes the robot from the topic; do not also set {given}")
        from peakforce_ros.ros.robot_description import wait_for_robot_description

        urdf = wait_for_robot_description(node, float(parameter_value(node, "robot_description_timeout")))
        return load_robot(robot_description=urdf, locked_joints=locked_joints)
    return load_robot(**choice, locked_joints=locked_joints)
