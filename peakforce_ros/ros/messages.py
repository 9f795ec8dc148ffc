"""Domain objects <-> ROS messages: times, joint trajectories, base wrench profiles, CM via constraints.

Plain message objects only: nothing here needs a running ROS graph. Units: seconds, metres,
radians, newtons; positions, wrenches and vias in the robot's base frame.
"""

from __future__ import annotations

import array
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Vector3, Wrench
from peakforce_interfaces.msg import BaseWrenchProfile, CMViaConstraint
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from peakforce_ros.cm_planner.problem import ViaConstraint
from peakforce_ros.errors import InvalidRequestError
from peakforce_ros.control import trajectory_controller

# ---------------------------------------------------------------------------------------- bulk building
#
# A plan has hundreds of samples, each a few messages (a JointTrajectoryPoint and its Duration; a
# Wrench and its two Vector3). The generated constructors first build a default for every field
# (a JointTrajectoryPoint() makes four arrays and a Duration, a Wrench() two Vector3) and then
# replace them: about 11 times slower than setting the fields once. The generated classes keep
# each field in the slot ``_<field>`` and the field checks in ``_check_fields``; where that layout
# holds (checked once, below) the samples are built by setting exactly those slots, from arrays
# converted to Python numbers in one pass. Otherwise the constructors are used.


def _plain_slots(cls) -> bool:
    """Whether generated message class ``cls`` stores every field in slot ``_<field>`` (and its checks flag)."""
    slots = set(getattr(cls, "__slots__", ()))
    fields = getattr(cls, "get_fields_and_field_types", dict)()
    return bool(fields) and "_check_fields" in slots and all(f"_{name}" in slots for name in fields)


#: Message classes filled slot by slot in bulk (all of them, or the constructors for all).
BULK_SLOT_FILLING = all(_plain_slots(cls) for cls in (Duration, JointTrajectoryPoint, Wrench, Vector3, Point))


def nanosecond_parts(seconds) -> tuple[np.ndarray, np.ndarray]:
    """Float seconds (array) as ``(sec, nanosec)`` int64 arrays, nanoseconds rounded as :func:`seconds_to_duration`
    (also the rounding of :mod:`peakforce_ros.ros.serialized`'s durations)."""
    total = np.rint(np.asarray(seconds, dtype=float).reshape(-1) * 1e9).astype(np.int64)
    return np.divmod(total, 1_000_000_000)


def _nanoseconds(seconds) -> tuple[list, list]:
    """Float seconds (array) as ``(sec, nanosec)`` lists of ints (see :func:`nanosecond_parts`)."""
    sec, nanosec = nanosecond_parts(seconds)
    return sec.tolist(), nanosec.tolist()


def durations(seconds) -> list:
    """A list of Durations for an array of float seconds (finite)."""
    sec, nanosec = _nanoseconds(seconds)
    if not BULK_SLOT_FILLING:
        return [Duration(sec=s, nanosec=n) for s, n in zip(sec, nanosec)]
    new = Duration.__new__
    out = []
    for s, n in zip(sec, nanosec):
        duration = new(Duration)
        duration._check_fields = False
        duration._sec = s
        duration._nanosec = n
        out.append(duration)
    return out


def _vector3(x: float, y: float, z: float, cls=Vector3):
    vector = cls.__new__(cls)
    vector._check_fields = False
    vector._x = x
    vector._y = y
    vector._z = z
    return vector


def points(positions) -> list:
    """geometry_msgs/Point list for positions (N, 2 or 3) in metres (a missing z is 0)."""
    if len(positions) == 0:
        return []
    positions = np.asarray(positions, dtype=float).reshape(len(positions), -1)
    padded = np.zeros((len(positions), 3))
    padded[:, : positions.shape[1]] = positions
    if not BULK_SLOT_FILLING:
        return [Point(x=x, y=y, z=z) for x, y, z in padded.tolist()]
    return [_vector3(x, y, z, Point) for x, y, z in padded.tolist()]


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


# ---------------------------------------------------------------------------------------- CM vias


def via_from_msg(msg: CMViaConstraint, robot, index: int = 0, frame: str = "") -> ViaConstraint:
    """A CM-space ViaConstraint (CM coordinates of ``robot``) from its message (metres), given in the
    fixed ``frame`` (the node's ``base_frame``; "" = the root frame): the position is transformed as a
    point, the direction as a vector into the root frame.

    For a planar robot the point is then projected onto its CM plane (for the two-link arm: x and y).
    """
    position = robot.cm_from_base_frame(robot.points_from_frame((msg.position.x, msg.position.y, msg.position.z), frame))
    if msg.kind == CMViaConstraint.EQUALITY:
        return ViaConstraint(position=position, kind="equality")
    if msg.kind == CMViaConstraint.AT_LEAST:
        direction = robot.vectors_from_frame((msg.direction.x, msg.direction.y, msg.direction.z), frame)
        direction = np.asarray(robot.cm_basis).T @ direction
        return ViaConstraint(position=position, kind="at_least", direction=direction)
    raise InvalidRequestError(
        f"cm_vias[{index}].kind must be EQUALITY ({CMViaConstraint.EQUALITY}) or AT_LEAST "
        f"({CMViaConstraint.AT_LEAST}), got {msg.kind}"
    )


def via_to_msg(via, robot, frame: str = "") -> CMViaConstraint:
    """A CM-space via constraint (CM coordinates of ``robot``) as a message (metres) in the fixed
    ``frame`` (the node's ``base_frame``; "" = the root frame): position as a point, direction as a vector."""
    position = robot.points_in_frame(robot.to_base_frame(via.position), frame)
    msg = CMViaConstraint(position=Point(x=float(position[0]), y=float(position[1]), z=float(position[2])))
    if via.kind == "at_least":
        direction = robot.vectors_in_frame(np.asarray(robot.cm_basis) @ np.asarray(via.direction, dtype=float), frame)
        msg.kind = CMViaConstraint.AT_LEAST
        msg.direction = Vector3(x=float(direction[0]), y=float(direction[1]), z=float(direction[2]))
    else:
        msg.kind = CMViaConstraint.EQUALITY
    return msg


# ---------------------------------------------------------------------------------------- trajectories


class TrajectoryArrays(trajectory_controller.TrajectoryArrays):
    """A joint trajectory as arrays (:class:`peakforce_ros.control.trajectory_controller.TrajectoryArrays`),
    as read from a message."""

    def in_joint_order(self, joint_names):
        """The samples (a JointTrajectorySamples) with their columns in ``joint_names`` order;
        InvalidRequestError if a joint is missing."""
        from peakforce_ros.robot.interpolation import JointTrajectorySamples  # the robot layer loads Pinocchio

        return JointTrajectorySamples(self.t, *(
            reorder_columns(values, self.joint_names, joint_names)
            for values in (self.positions, self.velocities, self.accelerations)))


def reorder_columns(values: np.ndarray, from_names, to_names) -> np.ndarray:
    """Columns of ``values`` (N, len(from_names)) rearranged into ``to_names`` order."""
    index = {name: i for i, name in enumerate(from_names)}
    missing = [name for name in to_names if name not in index]
    if missing:
        raise InvalidRequestError(f"joints {missing} are missing (have {list(from_names)})")
    return np.asarray(values)[:, [index[name] for name in to_names]]


def trajectory_to_msg(joint_names, trajectory, stamp: Time, frame_id: str) -> JointTrajectory:
    """JointTrajectorySamples (t, positions, velocities, accelerations) as a JointTrajectory.

    ``stamp`` is left as given (zero means "start on receipt", the controller convention).
    """
    msg = JointTrajectory(header=Header(stamp=stamp, frame_id=frame_id), joint_names=list(joint_names))
    times = durations(trajectory.t)
    positions, velocities, accelerations = (np.asarray(values, dtype=float) for values in (
        trajectory.positions, trajectory.velocities, trajectory.accelerations))
    if not BULK_SLOT_FILLING or positions.ndim != 2 or not positions.size or not (
            positions.shape == velocities.shape == accelerations.shape):
        msg.points = [
            JointTrajectoryPoint(positions=p, velocities=v, accelerations=a, time_from_start=d)
            for p, v, a, d in zip(positions.tolist(), velocities.tolist(), accelerations.tolist(), times)
        ]
        return msg
    # every point's positions, velocities and accelerations side by side in one array.array (the samples' bytes,
    # no conversion), each point's three arrays sliced from it: slicing copies C doubles, where an array.array
    # built from a list of Python floats converts each (6x less CPU for a 6-joint arm's 502 points)
    nq = positions.shape[1]
    rows = array.array("d", np.hstack([positions, velocities, accelerations]).tobytes())
    new = JointTrajectoryPoint.__new__
    points_out = []
    for start, d in zip(range(0, len(rows), 3 * nq), times):
        point = new(JointTrajectoryPoint)
        point._check_fields = False
        point._positions = rows[start:start + nq]
        point._velocities = rows[start + nq:start + 2 * nq]
        point._accelerations = rows[start + 2 * nq:start + 3 * nq]
        point._effort = array.array("d")
        point._time_from_start = d
        points_out.append(point)
    msg.points = points_out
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


def wrench_profile_to_msg(profile, stamp: Time, frame_id: str | None = None, plan_id: str = "") -> BaseWrenchProfile:
    """A WrenchProfile (t, force (N,3), torque (N,3), frame) as BaseWrenchProfile of plan ``plan_id``; peaks from the samples."""
    t = np.asarray(profile.t, dtype=float)
    force = np.asarray(profile.force, dtype=float).reshape(len(t), 3)
    torque = np.asarray(profile.torque, dtype=float).reshape(len(t), 3)
    frame = frame_id if frame_id is not None else getattr(profile, "frame", "")
    msg = BaseWrenchProfile(header=Header(stamp=stamp, frame_id=frame), plan_id=plan_id)
    msg.time_from_start = durations(t)
    if not BULK_SLOT_FILLING:
        msg.wrench = [
            Wrench(force=Vector3(x=f[0], y=f[1], z=f[2]), torque=Vector3(x=m[0], y=m[1], z=m[2]))
            for f, m in zip(force.tolist(), torque.tolist())
        ]
    else:
        new, new_vector = Wrench.__new__, Vector3.__new__
        wrenches = []
        for fx, fy, fz, mx, my, mz in np.hstack([force, torque]).tolist():  # _vector3, written out: a call less each
            wrench = new(Wrench)
            wrench._check_fields = False
            wrench._force = vector = new_vector(Vector3)
            vector._check_fields = False
            vector._x, vector._y, vector._z = fx, fy, fz
            wrench._torque = vector = new_vector(Vector3)
            vector._check_fields = False
            vector._x, vector._y, vector._z = mx, my, mz
            wrenches.append(wrench)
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
