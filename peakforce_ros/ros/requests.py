"""Validation of a PlanManeuver request, at the boundary where it enters: start, goal, duration,
obstacle boxes, options.

Raises the shared error types of :mod:`peakforce_ros.errors` with messages that name the field and
the offending value. Plain message objects only: nothing here needs a running ROS graph.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from peakforce_interfaces.msg import ObstacleBox as ObstacleBoxMsg
from sensor_msgs.msg import JointState

from peakforce_ros.cm_planner.options import CIRCLE_SEGMENTS_RANGE, METHODS, TIME_STEPS_RANGE, VIA_SAMPLES_RANGE, range_violation
from peakforce_ros.errors import InvalidObstacleError, InvalidRequestError, InvalidStartError
from peakforce_ros.ros.messages import duration_to_seconds, via_from_msg
from peakforce_ros.ros.parameters import PlannerDefaults

#: Most output samples one trajectory may have (duration x output rate, e.g. 200 s at 100 Hz); refused
#: above it before planning, so that building and sending the messages stays well under a second.
MAX_TRAJECTORY_POINTS = 20_000


@dataclass(frozen=True)
class StartTolerances:
    """How far a real arm's joint state may be from ideal and still count: ``velocity`` (rad/s or m/s),
    below which a joint counts as at rest, and ``joint_limit`` (rad or m), by which a position may lie
    outside its limit and count as on it (a driver at rest reports noise of about 1e-3 rad/s)."""

    velocity: float = 0.01
    joint_limit: float = 1e-3


def joint_state_vector(robot, msg: JointState, role: str, tolerances: StartTolerances = StartTolerances()) -> np.ndarray:
    """The positions of ``msg`` in ``robot.joint_names`` order (rad or m), validated by the robot model.

    Raises InvalidStartError / InvalidGoalError (by ``role``) for unknown, missing, duplicated names,
    length mismatches, non-finite values, positions outside the limits or velocities above
    ``tolerances.velocity``; positions within ``tolerances.joint_limit`` outside a limit are clipped onto it.
    """
    return robot.joint_vector(list(msg.name), list(msg.position), list(msg.velocity), role=role,
                              velocity_tolerance=tolerances.velocity, limit_tolerance=tolerances.joint_limit)


def positions_by_name(msg: JointState, joint_names) -> np.ndarray:
    """The positions of ``joint_names`` in a (well-formed) joint state, in that order (rad or m)."""
    index = {name: i for i, name in enumerate(msg.name)}
    missing = [name for name in joint_names if name not in index]
    if missing:
        raise InvalidStartError(f"the joint state lacks joints {missing} (has {list(msg.name)})")
    return np.array([float(msg.position[index[name]]) for name in joint_names])


def velocities_by_name(msg: JointState, joint_names) -> np.ndarray:
    """The velocities of ``joint_names`` in a joint state (rad/s or m/s); empty if it has none."""
    if not len(msg.velocity):
        return np.zeros(0)
    index = {name: i for i, name in enumerate(msg.name)}
    return np.array([float(msg.velocity[index[name]]) for name in joint_names])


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

    Refuses a duration that is not finite and > 0, one that would need more than
    MAX_TRAJECTORY_POINTS output samples at ``output_rate_hz``, and a ``peak_force_limit`` without
    ``minimum_time`` (a fixed-duration plan does not keep it: the caller would read it as a bound).
    """
    if request.minimum_time:
        limit = float(request.peak_force_limit)
        if not math.isfinite(limit) or limit <= 0.0:
            raise InvalidRequestError(
                f"minimum_time needs peak_force_limit finite and > 0 N, got {request.peak_force_limit!r}"
            )
        return 0.0
    if request.peak_force_limit != 0.0:
        raise InvalidRequestError(
            f"peak_force_limit is used only with minimum_time true (the shortest maneuver within it), got "
            f"{request.peak_force_limit!r} N with minimum_time false: a fixed-duration plan minimises the peak "
            f"base force without a limit; set minimum_time, or leave peak_force_limit 0"
        )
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


def obstacle_from_msg(msg: ObstacleBoxMsg, index: int, base_frame: str, robot):
    """A domain ObstacleBox in ``robot``'s root frame from its message.

    ``header.frame_id`` names a frame fixed to the robot's root (empty: ``base_frame``); the box is
    transformed from it with the model's fixed frame placements. Raises InvalidObstacleError for any
    other frame (naming the known ones; there is no TF here: transform to base_frame with tf2 first)
    and, through the domain validation, for bad sizes or quaternions.
    """
    from peakforce_ros.robot import ObstacleBox

    box_id = msg.id or f"box_{index}"
    p, o, s = msg.pose.position, msg.pose.orientation, msg.size
    box = ObstacleBox(box_id, center=(p.x, p.y, p.z), quaternion=(o.x, o.y, o.z, o.w), size=(s.x, s.y, s.z),
                      frame=msg.header.frame_id or base_frame)
    return box.validated(robot)


def obstacle_boxes_from_request(request, base_frame: str, robot) -> list:
    """All obstacle boxes of a request as domain objects (root frame); ids must be unique within the request."""
    boxes = [obstacle_from_msg(msg, index, base_frame, robot) for index, msg in enumerate(request.obstacles)]
    seen = set()
    for box in boxes:
        if box.id in seen:
            raise InvalidObstacleError(f"obstacle id {box.id!r} is used more than once in the request")
        seen.add(box.id)
    return boxes


def _resolution(value: int, parameter: int, name: str, allowed: tuple[int, int]) -> int | None:
    """A request's resolution option: -1 takes the node's parameter (0 there = method default)."""
    value = int(value)
    if value == -1:
        return None if parameter == 0 else int(parameter)
    reason = range_violation(name, value, allowed, "-1 for the node's default")
    if reason:
        raise InvalidRequestError(reason)
    return value


def maneuver_options(request, defaults: PlannerDefaults, robot, timeout_s: float | None = None, base_frame: str = ""):
    """ManeuverOptions for a request: each option field left at its default takes the node's parameter.

    The request's ``cm_vias`` and the ``gravity`` parameter are given in ``base_frame`` (a frame fixed
    to the robot's root; "" = the root) and transformed into the root frame the robot layer works in.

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
    cm_vias = [via_from_msg(msg, robot, index, base_frame) for index, msg in enumerate(request.cm_vias)] or None
    minimum_time = bool(request.minimum_time)
    return ManeuverOptions(
        method=method,
        circle_segments=circle_segments if circle_segments is not None else defaults.circle_segments,
        time_steps=time_steps,
        via_samples=via_samples,
        gravity=tuple(float(g) for g in robot.vectors_from_frame(defaults.gravity, base_frame)),
        output_rate_hz=float(defaults.output_rate_hz),
        collision_margin=float(defaults.collision_margin),
        timeout_s=float(defaults.planning_timeout if timeout_s is None else timeout_s),
        max_iterations=int(defaults.max_iterations),
        cm_vias=cm_vias,
        minimum_time=minimum_time,
        peak_force_limit=float(request.peak_force_limit) if minimum_time else None,
        joint_limits=defaults.joint_limits,
        sampling_workers=defaults.sampling_workers,
    )



def with_timeout(options, timeout_s: float):
    """A copy of ManeuverOptions with ``timeout_s`` (s) replaced: the time left until the request's deadline."""
    return dataclasses.replace(options, timeout_s=float(timeout_s))
