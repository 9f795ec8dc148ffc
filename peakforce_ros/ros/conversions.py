"""Conversions between ROS messages and the domain objects of the robot and CM-planner layers.

Every function here works on plain message objects: nothing needs a running ROS graph, so all
of it is unit-tested directly. Input validation happens here, at the boundary where a request
enters, and raises the shared error types of :mod:`peakforce_ros.errors` with messages that
name the field and the offending value. Units: seconds, metres, radians, newtons; every
position, wrench and marker is in the robot's base frame.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3, Wrench
from peakforce_interfaces.msg import BaseWrenchProfile, CMViaConstraint
from peakforce_interfaces.msg import ObstacleBox as ObstacleBoxMsg
from peakforce_interfaces.srv import PlanManeuver
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, Header
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from peakforce_ros.cm_planner.options import CIRCLE_SEGMENTS_RANGE, METHODS, TIME_STEPS_RANGE, VIA_SAMPLES_RANGE
from peakforce_ros.cm_planner.problem import ViaConstraint
from peakforce_ros.errors import (
    InvalidObstacleError,
    InvalidRequestError,
    InvalidStartError,
    PeakforceError,
)

#: Most output samples one trajectory may have (duration x output rate, e.g. 200 s at 100 Hz); refused
#: above it before planning, so that building and sending the messages stays well under a second.
MAX_TRAJECTORY_POINTS = 20_000

# ---------------------------------------------------------------------------------------- time


def duration_to_seconds(msg: Duration) -> float:
    """A builtin_interfaces Duration (or Time) as float seconds."""
    return float(msg.sec) + 1e-9 * float(msg.nanosec)


def seconds_to_duration(seconds: float) -> Duration:
    """Float seconds (finite) as a builtin_interfaces Duration, nanoseconds rounded."""
    total_ns = int(round(float(seconds) * 1e9))
    sec, nanosec = divmod(total_ns, 1_000_000_000)
    return Duration(sec=int(sec), nanosec=int(nanosec))


def seconds_to_time(seconds: float) -> Time:
    """Float seconds since the epoch as a builtin_interfaces Time."""
    duration = seconds_to_duration(seconds)
    return Time(sec=duration.sec, nanosec=duration.nanosec)


# ---------------------------------------------------------------------------------------- request


def joint_state_vector(robot, msg: JointState, role: str) -> np.ndarray:
    """The positions of ``msg`` in ``robot.joint_names`` order (rad or m), validated by the robot model.

    Raises InvalidStartError / InvalidGoalError (by ``role``) for unknown, missing, duplicated names,
    length mismatches, non-finite values, positions outside the limits or non-zero velocities.
    """
    return robot.joint_vector(list(msg.name), list(msg.position), list(msg.velocity), role=role)


def select_robot_joints(msg: JointState, joint_names) -> JointState:
    """The entries of a /joint_states message that belong to ``joint_names`` (others, e.g. grippers, dropped).

    Raises InvalidStartError if the message is malformed (lengths differ) so the caller learns
    that the published joint state, not its request, is at fault.
    """
    names = list(msg.name)
    positions = list(msg.position)
    velocities = list(msg.velocity)
    if len(positions) != len(names) or len(velocities) not in (0, len(names)):
        raise InvalidStartError(
            f"the latest /joint_states is malformed: {len(names)} names, {len(positions)} positions, "
            f"{len(velocities)} velocities"
        )
    wanted = set(joint_names)
    keep = [i for i, name in enumerate(names) if name in wanted]
    selected = JointState(header=msg.header)
    selected.name = [names[i] for i in keep]
    selected.position = [float(positions[i]) for i in keep]
    selected.velocity = [float(velocities[i]) for i in keep] if velocities else []
    return selected


def request_duration(request, output_rate_hz: float) -> float:
    """The requested maneuver duration (s), validated; in minimum-time mode the field is ignored (0 returned).

    Refuses a duration that is not finite and > 0, and one that would need more than
    MAX_TRAJECTORY_POINTS output samples at ``output_rate_hz``.
    """
    if request.minimum_time:
        limit = float(request.peak_force_limit)
        if not math.isfinite(limit) or limit <= 0.0:
            raise InvalidRequestError(
                f"minimum_time needs peak_force_limit finite and > 0 N, got {request.peak_force_limit!r}"
            )
        return 0.0
    duration = duration_to_seconds(request.duration)
    if not math.isfinite(duration) or duration <= 0.0:
        raise InvalidRequestError(f"duration must be > 0 s, got {duration!r} s")
    points = duration * output_rate_hz
    if points > MAX_TRAJECTORY_POINTS:
        raise InvalidRequestError(
            f"duration {duration:g} s at output_rate {output_rate_hz:g} Hz gives {points:.0f} trajectory points, "
            f"more than {MAX_TRAJECTORY_POINTS}; shorten the maneuver or lower output_rate"
        )
    return duration


def check_result_size(result, request, output_rate_hz: float) -> None:
    """Refuse a plan with more than MAX_TRAJECTORY_POINTS samples (a minimum-time maneuver with a tiny force
    limit can last hours) before it is turned into messages."""
    points = len(result.trajectory.t)
    if points > MAX_TRAJECTORY_POINTS:
        raise InvalidRequestError(
            f"the planned maneuver lasts {result.duration:g} s: {points} trajectory points at output_rate "
            f"{output_rate_hz:g} Hz, more than {MAX_TRAJECTORY_POINTS}; raise peak_force_limit "
            f"(got {request.peak_force_limit:g} N) or lower output_rate"
        )


def obstacle_from_msg(msg: ObstacleBoxMsg, index: int, base_frame: str):
    """A domain ObstacleBox from its message; ``header.frame_id`` must be empty or ``base_frame``.

    Raises InvalidObstacleError for an unknown frame (there is no TF here) and, through the
    domain constructor, for bad sizes or quaternions.
    """
    from peakforce_ros.robot import ObstacleBox

    box_id = msg.id or f"box_{index}"
    frame = msg.header.frame_id
    if frame not in ("", base_frame):
        raise InvalidObstacleError(
            f"obstacle {box_id!r} is in frame {frame!r}, which is unknown: give boxes in the base frame "
            f"{base_frame!r} (or leave frame_id empty)"
        )
    p, o, s = msg.pose.position, msg.pose.orientation, msg.size
    # Past the frame check the box is in the robot's base frame: the domain object's frame is "".
    box = ObstacleBox(box_id, center=(p.x, p.y, p.z), quaternion=(o.x, o.y, o.z, o.w), size=(s.x, s.y, s.z), frame="")
    return box.validated(base_frame)


def obstacle_boxes_from_request(request, base_frame: str) -> list:
    """All obstacle boxes of a request as domain objects; ids must be unique within the request."""
    boxes = [obstacle_from_msg(msg, index, base_frame) for index, msg in enumerate(request.obstacles)]
    seen = set()
    for box in boxes:
        if box.id in seen:
            raise InvalidObstacleError(f"obstacle id {box.id!r} is used more than once in the request")
        seen.add(box.id)
    return boxes


def via_from_msg(msg: CMViaConstraint, robot, index: int = 0) -> ViaConstraint:
    """A CM-space ViaConstraint (CM coordinates of ``robot``) from its message (base frame, metres).

    For a planar robot the point is projected onto its CM plane (for the two-link arm: x and y).
    """
    position = robot.cm_from_base_frame((msg.position.x, msg.position.y, msg.position.z))
    if msg.kind == CMViaConstraint.EQUALITY:
        return ViaConstraint(position=position, kind="equality")
    if msg.kind == CMViaConstraint.AT_LEAST:
        direction = np.asarray(robot.cm_basis).T @ np.array([msg.direction.x, msg.direction.y, msg.direction.z])
        return ViaConstraint(position=position, kind="at_least", direction=direction)
    raise InvalidRequestError(
        f"cm_vias[{index}].kind must be EQUALITY ({CMViaConstraint.EQUALITY}) or AT_LEAST "
        f"({CMViaConstraint.AT_LEAST}), got {msg.kind}"
    )


def via_to_msg(via, robot) -> CMViaConstraint:
    """A CM-space via constraint (CM coordinates of ``robot``) as a message in the base frame (metres)."""
    position = np.asarray(robot.to_base_frame(via.position), dtype=float)
    msg = CMViaConstraint(position=Point(x=float(position[0]), y=float(position[1]), z=float(position[2])))
    if via.kind == "at_least":
        direction = np.asarray(robot.cm_basis) @ np.asarray(via.direction, dtype=float)
        msg.kind = CMViaConstraint.AT_LEAST
        msg.direction = Vector3(x=float(direction[0]), y=float(direction[1]), z=float(direction[2]))
    else:
        msg.kind = CMViaConstraint.EQUALITY
    return msg


@dataclass(frozen=True)
class PlannerDefaults:
    """The planner node's parameters that a request may override (see config/planner.yaml).

    ``time_steps`` / ``via_samples`` 0 mean "the method's default"; ``gravity`` in m/s^2, base frame;
    ``output_rate_hz`` in Hz; ``collision_margin`` in metres; ``planning_timeout`` in seconds.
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


def _resolution(value: int, parameter: int, name: str, allowed: tuple[int, int]) -> int | None:
    """A request's resolution option: -1 takes the node's parameter (0 there = method default)."""
    value = int(value)
    if value == -1:
        return None if parameter == 0 else int(parameter)
    if not allowed[0] <= value <= allowed[1]:
        raise InvalidRequestError(f"{name} must be in {allowed[0]}..{allowed[1]} (or -1 for the node's default), got {value}")
    return value


def maneuver_options(request, defaults: PlannerDefaults, robot, timeout_s: float | None = None):
    """ManeuverOptions for a request: each option field left at its default takes the node's parameter.

    Ranges are checked here, before anything is allocated (circle_segments 1..64, time_steps
    4..5000, via_samples 1..1000, method one of exact/paper/lp).
    """
    from peakforce_ros.robot import ManeuverOptions

    method = request.method or defaults.method
    if method not in METHODS:
        raise InvalidRequestError(f"method must be one of {list(METHODS)} (or empty for the node's default), got {method!r}")
    circle_segments = _resolution(request.circle_segments, defaults.circle_segments, "circle_segments", CIRCLE_SEGMENTS_RANGE)
    time_steps = _resolution(request.time_steps, defaults.time_steps, "time_steps", TIME_STEPS_RANGE)
    via_samples = _resolution(request.via_samples, defaults.via_samples, "via_samples", VIA_SAMPLES_RANGE)
    cm_vias = [via_from_msg(msg, robot, index) for index, msg in enumerate(request.cm_vias)] or None
    minimum_time = bool(request.minimum_time)
    return ManeuverOptions(
        method=method,
        circle_segments=circle_segments if circle_segments is not None else defaults.circle_segments,
        time_steps=time_steps,
        via_samples=via_samples,
        gravity=tuple(float(g) for g in defaults.gravity),
        output_rate_hz=float(defaults.output_rate_hz),
        collision_margin=float(defaults.collision_margin),
        timeout_s=float(defaults.planning_timeout if timeout_s is None else timeout_s),
        max_iterations=int(defaults.max_iterations),
        cm_vias=cm_vias,
        minimum_time=minimum_time,
        peak_force_limit=float(request.peak_force_limit) if minimum_time else None,
    )


# ---------------------------------------------------------------------------------------- trajectories


@dataclass(frozen=True)
class TrajectoryArrays:
    """A joint trajectory as arrays: ``t`` (N,) s from start, ``positions`` / ``velocities`` /
    ``accelerations`` (N, dof) in rad, rad/s, rad/s^2, columns in ``joint_names`` order."""

    joint_names: list
    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0


def _row(values) -> list:
    return np.asarray(values, dtype=float).tolist()


def trajectory_to_msg(joint_names, trajectory, stamp: Time, frame_id: str) -> JointTrajectory:
    """JointTrajectorySamples (t, positions, velocities, accelerations) as a JointTrajectory.

    ``stamp`` is left as given (zero means "start on receipt", the controller convention).
    """
    msg = JointTrajectory(header=Header(stamp=stamp, frame_id=frame_id), joint_names=list(joint_names))
    t = np.asarray(trajectory.t, dtype=float)
    positions = np.asarray(trajectory.positions, dtype=float)
    velocities = np.asarray(trajectory.velocities, dtype=float)
    accelerations = np.asarray(trajectory.accelerations, dtype=float)
    points = []
    for k in range(len(t)):
        point = JointTrajectoryPoint()
        point.positions = positions[k].tolist()
        point.velocities = velocities[k].tolist()
        point.accelerations = accelerations[k].tolist()
        point.time_from_start = seconds_to_duration(t[k])
        points.append(point)
    msg.points = points
    return msg


def trajectory_from_msg(msg: JointTrajectory) -> TrajectoryArrays:
    """A JointTrajectory as arrays. Missing velocities/accelerations become zero when no point has them.

    Raises InvalidRequestError for no points, ragged points, non-finite values or times that
    do not strictly increase.
    """
    names = list(msg.joint_names)
    dof = len(names)
    if not msg.points:
        raise InvalidRequestError("trajectory has no points")
    if dof == 0 or len(set(names)) != dof:
        raise InvalidRequestError(f"trajectory joint_names must be non-empty and unique, got {names}")
    t = np.array([duration_to_seconds(p.time_from_start) for p in msg.points])
    arrays = {}
    for field in ("positions", "velocities", "accelerations"):
        lengths = {len(getattr(p, field)) for p in msg.points}
        if field != "positions" and lengths == {0}:
            arrays[field] = np.zeros((len(t), dof))
            continue
        if lengths != {dof}:
            raise InvalidRequestError(f"trajectory {field} must have {dof} values in every point, got lengths {sorted(lengths)}")
        arrays[field] = np.array([np.asarray(getattr(p, field), dtype=float) for p in msg.points])
    for field, values in arrays.items():
        if not np.all(np.isfinite(values)):
            raise InvalidRequestError(f"trajectory {field} contain non-finite values")
    if len(t) > 1 and not np.all(np.diff(t) > 0.0):
        raise InvalidRequestError("trajectory time_from_start must strictly increase")
    return TrajectoryArrays(names, t, arrays["positions"], arrays["velocities"], arrays["accelerations"])


def reorder_columns(values: np.ndarray, from_names, to_names) -> np.ndarray:
    """Columns of ``values`` (N, len(from_names)) rearranged into ``to_names`` order."""
    index = {name: i for i, name in enumerate(from_names)}
    missing = [name for name in to_names if name not in index]
    if missing:
        raise InvalidRequestError(f"joints {missing} are missing (have {list(from_names)})")
    return np.asarray(values)[:, [index[name] for name in to_names]]


# ---------------------------------------------------------------------------------------- wrenches


@dataclass(frozen=True)
class WrenchArrays:
    """A base wrench profile as arrays: ``t`` (N,) s, ``force`` (N, 3) N, ``torque`` (N, 3) N m, base frame."""

    t: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    frame: str
    peak_force: float
    peak_torque: float


def wrench_profile_to_msg(profile, stamp: Time, frame_id: str | None = None) -> BaseWrenchProfile:
    """A WrenchProfile (t, force (N,3), torque (N,3), frame) as BaseWrenchProfile; peaks from the samples."""
    t = np.asarray(profile.t, dtype=float)
    force = np.asarray(profile.force, dtype=float).reshape(len(t), 3)
    torque = np.asarray(profile.torque, dtype=float).reshape(len(t), 3)
    frame = frame_id if frame_id is not None else getattr(profile, "frame", "")
    msg = BaseWrenchProfile(header=Header(stamp=stamp, frame_id=frame))
    msg.time_from_start = [seconds_to_duration(tk) for tk in t]
    wrenches = []
    for f, m in zip(force.tolist(), torque.tolist()):
        wrenches.append(Wrench(force=Vector3(x=f[0], y=f[1], z=f[2]), torque=Vector3(x=m[0], y=m[1], z=m[2])))
    msg.wrench = wrenches
    msg.peak_force = float(np.max(np.linalg.norm(force, axis=1))) if len(t) else 0.0
    msg.peak_torque = float(np.max(np.linalg.norm(torque, axis=1))) if len(t) else 0.0
    return msg


def wrench_profile_from_msg(msg: BaseWrenchProfile) -> WrenchArrays:
    """A BaseWrenchProfile as arrays (times and wrench lists must have equal lengths)."""
    if len(msg.time_from_start) != len(msg.wrench):
        raise InvalidRequestError(
            f"base wrench profile has {len(msg.time_from_start)} times but {len(msg.wrench)} wrenches"
        )
    t = np.array([duration_to_seconds(d) for d in msg.time_from_start])
    force = np.array([[w.force.x, w.force.y, w.force.z] for w in msg.wrench]).reshape(-1, 3)
    torque = np.array([[w.torque.x, w.torque.y, w.torque.z] for w in msg.wrench]).reshape(-1, 3)
    return WrenchArrays(t, force, torque, msg.header.frame_id, float(msg.peak_force), float(msg.peak_torque))


# ---------------------------------------------------------------------------------------- responses


def error_code(exc: BaseException) -> int:
    """The PlanManeuver response constant for an exception: a PeakforceError's own code, else INTERNAL_ERROR."""
    if isinstance(exc, PeakforceError):
        return int(getattr(PlanManeuver.Response, exc.code, PlanManeuver.Response.INTERNAL_ERROR))
    return PlanManeuver.Response.INTERNAL_ERROR


def error_response(exc: BaseException) -> PlanManeuver.Response:
    """A fresh failure response for ``exc``: its code and a message naming the problem."""
    response = PlanManeuver.Response()
    response.error_code = error_code(exc)
    if isinstance(exc, PeakforceError):
        response.message = str(exc)
    else:
        response.message = f"internal error ({type(exc).__name__}): {exc}"
    return response


def _floats(values) -> list:
    return [] if values is None else [float(v) for v in np.asarray(values, dtype=float).reshape(-1)]


def success_response(result, robot, method: str, stamp: Time, frame_id: str, planning_time: float):
    """The SUCCESS response, and the trajectory and profile messages it carries, for a ManeuverResult.

    Returns ``(response, trajectory_msg, profile_msg)``; the same message objects are meant to be
    published, so published and returned data are identical.
    """
    trajectory = trajectory_to_msg(result.joint_names, result.trajectory, stamp, frame_id)
    profile = wrench_profile_to_msg(result.base_wrench, stamp, frame_id)
    response = PlanManeuver.Response()
    response.error_code = PlanManeuver.Response.SUCCESS
    response.trajectory = trajectory
    response.base_wrench = profile
    response.peak_base_force = float(result.peak_base_force)
    cm_plan = getattr(result, "cm_plan", None)
    response.peak_cm_acceleration = float(getattr(cm_plan, "peak_accel", float("nan")))
    response.planned_duration = seconds_to_duration(result.duration)
    response.via_times = _floats(result.via_times)
    response.via_time_samples = _floats(getattr(result, "via_curve_times", None))
    response.via_time_sample_peak_forces = _floats(getattr(result, "via_curve_peak_force", None))
    response.cm_vias = [via_to_msg(via, robot) for via in (result.cm_vias if result.cm_vias is not None else ())]
    response.method = method
    response.planning_time = float(planning_time)
    via_text = ", ".join(f"{v:.3f}" for v in response.via_times) or "none"
    response.message = (
        f"planned {result.duration:.3f} s, peak base force {response.peak_base_force:.4f} N, "
        f"via times [{via_text}] s, {planning_time * 1000:.1f} ms"
    )
    return response, trajectory, profile


# ---------------------------------------------------------------------------------------- markers

MARKER_NAMESPACES = ("obstacles", "cm_path", "cm_vias")


def plan_markers(boxes, cm_positions, via_positions, frame_id: str, stamp: Time) -> MarkerArray:
    """RViz markers of one plan, in the base frame: obstacle boxes, the CM path, the CM via points.

    The array starts with a DELETEALL marker, so each new plan replaces the previous one
    completely; the other markers never expire (lifetime 0) and have ids 0..n-1 per namespace.
    ``cm_positions`` is (N, 2 or 3) metres, ``via_positions`` (V, 2 or 3) metres.
    """
    header = Header(stamp=stamp, frame_id=frame_id)
    markers = [Marker(header=header, action=Marker.DELETEALL)]
    for index, box in enumerate(boxes):
        center = np.asarray(box.center, dtype=float)
        quaternion = np.asarray(box.quaternion, dtype=float)
        size = np.asarray(box.size, dtype=float)
        markers.append(
            Marker(
                header=header, ns="obstacles", id=index, type=Marker.CUBE, action=Marker.ADD,
                pose=Pose(
                    position=Point(x=center[0], y=center[1], z=center[2]),
                    orientation=Quaternion(x=quaternion[0], y=quaternion[1], z=quaternion[2], w=quaternion[3]),
                ),
                scale=Vector3(x=size[0], y=size[1], z=size[2]),
                color=ColorRGBA(r=0.8, g=0.3, b=0.2, a=0.6), text=str(box.id),
            )
        )

    def as_points(positions) -> list:
        if len(positions) == 0:
            return []
        positions = np.asarray(positions, dtype=float).reshape(len(positions), -1)
        padded = np.zeros((len(positions), 3))
        padded[:, : positions.shape[1]] = positions
        return [Point(x=p[0], y=p[1], z=p[2]) for p in padded.tolist()]

    identity = Pose(orientation=Quaternion(w=1.0))
    if cm_positions is not None and len(cm_positions) >= 2:
        markers.append(
            Marker(
                header=header, ns="cm_path", id=0, type=Marker.LINE_STRIP, action=Marker.ADD, pose=identity,
                scale=Vector3(x=0.02), color=ColorRGBA(r=0.1, g=0.4, b=0.9, a=1.0), points=as_points(cm_positions),
            )
        )
    if via_positions is not None:
        for index, point in enumerate(as_points(via_positions)):
            markers.append(
                Marker(
                    header=header, ns="cm_vias", id=index, type=Marker.SPHERE, action=Marker.ADD,
                    pose=Pose(position=point, orientation=Quaternion(w=1.0)),
                    scale=Vector3(x=0.08, y=0.08, z=0.08), color=ColorRGBA(r=0.1, g=0.8, b=0.2, a=1.0),
                )
            )
    return MarkerArray(markers=markers)


# ---------------------------------------------------------------------------------------- diagnostics

LEVEL_NAMES = {DiagnosticStatus.OK: "OK", DiagnosticStatus.WARN: "WARN", DiagnosticStatus.ERROR: "ERROR"}


def diagnostic_status(name: str, hardware_id: str, level: bytes, message: str, values: dict) -> DiagnosticStatus:
    """A DiagnosticStatus; ``values`` (name -> number or text) become KeyValue pairs (numbers with 6 significant digits)."""
    pairs = []
    for key, value in values.items():
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        pairs.append(KeyValue(key=key, value=text))
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id, values=pairs)


def diagnostic_values(status: DiagnosticStatus) -> dict:
    """The KeyValue pairs of a DiagnosticStatus as a dict of strings."""
    return {pair.key: pair.value for pair in status.values}


def with_timeout(options, timeout_s: float):
    """A copy of ManeuverOptions with ``timeout_s`` (s) replaced: the time left until the request's deadline."""
    return dataclasses.replace(options, timeout_s=float(timeout_s))
