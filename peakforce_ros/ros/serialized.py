"""A plan's JointTrajectory and BaseWrenchProfile as serialized messages (CDR bytes), written from its arrays.

The planner publishes every plan on ``~/trajectory`` and ``~/base_wrench_profile`` (and sends its trajectory
to the controller when asked to execute). ``Publisher.publish(msg)`` reads the message's 502 points (and 502
wrenches) back from their Python objects, one attribute at a time, before the middleware serialises them:
about 1.3 ms (trajectory) and 1.7 ms (profile) of CPU for the paper maneuver. The functions here write the
serialized form of the same messages from the arrays the messages are built from
(:func:`peakforce_ros.ros.messages.trajectory_to_msg`, :func:`~peakforce_ros.ros.messages.wrench_profile_to_msg`:
same values, same nanosecond rounding), the samples placed with numpy, and ``Publisher.publish(bytes)`` sends
them as they are (rclpy's ``publish_raw``): about 0.1 ms each. Subscribers receive the same messages.

The bytes are CDR as rmw_fastrtps writes it (XCDR1, little endian): a 4-byte encapsulation header, then the
fields in order, every primitive aligned to its size counted from after that header, sequences and strings
as a uint32 count (a string's includes its terminating NUL) and their elements; padding is zero.
test/test_ros_serialized.py deserialises them with rclpy and compares them with the messages.
"""

from __future__ import annotations

import struct

import numpy as np

from peakforce_ros.ros.messages import nanosecond_parts, trajectory_to_msg, wrench_profile_to_msg

#: CDR_LE encapsulation (representation identifier 0x0001, options 0).
ENCAPSULATION = b"\x00\x01\x00\x00"


class CdrWriter:
    """CDR bytes in the making: ``offset`` counts from after the encapsulation header, as alignment does."""

    def __init__(self):
        self.parts = [ENCAPSULATION]
        self.offset = 0

    def align(self, size: int) -> None:
        pad = -self.offset % size
        if pad:
            self.raw(bytes(pad))

    def raw(self, data: bytes) -> None:
        self.parts.append(data)
        self.offset += len(data)

    def uint32(self, value: int) -> None:
        self.align(4)
        self.raw(struct.pack("<I", value))

    def int32(self, value: int) -> None:
        self.align(4)
        self.raw(struct.pack("<i", value))

    def float64(self, value: float) -> None:
        self.align(8)
        self.raw(struct.pack("<d", value))

    def string(self, text: str) -> None:
        data = text.encode("utf-8") + b"\x00"
        self.uint32(len(data))
        self.raw(data)

    def header(self, stamp, frame_id: str) -> None:
        """std_msgs/Header: stamp (builtin_interfaces/Time: sec, nanosec), frame_id."""
        self.int32(int(stamp.sec))
        self.uint32(int(stamp.nanosec))
        self.string(frame_id)

    def records(self, layouts: dict, count: int, columns: dict) -> None:
        """``count`` records of fixed fields, placed with numpy.

        ``layouts`` maps a record's start offset modulo 8 (0 or 4) to ``(size, {field: offset in the
        record})``; ``columns`` maps each field to a (count, k) array of one little-endian dtype, row ``i``
        written contiguously at the field's offset in record ``i`` (the layout aligns its first byte)."""
        if count == 0:
            return
        sizes = np.empty(count, dtype=np.int64)
        start = self.offset % 8
        for index in range(min(count, 2)):  # where a record starts sets its padding: period 1 or 2 after the first
            sizes[index] = layouts[start][0]
            start = (start + layouts[start][0]) % 8
        if count > 2:
            sizes[2::2] = sizes[0] if (self.offset + sizes[0] + sizes[1]) % 8 == self.offset % 8 else sizes[1]
            sizes[3::2] = sizes[1]
        starts = np.concatenate(([0], np.cumsum(sizes[:-1])))
        block = np.zeros(int(sizes.sum()), dtype=np.uint8)
        aligned = (starts + self.offset) % 8 == 0
        for field, values in columns.items():
            values = np.ascontiguousarray(values)
            if values.size == 0:
                continue
            offsets = starts + np.where(aligned, layouts[0][1][field], layouts[4][1][field])
            width = values.shape[1] * values.dtype.itemsize
            block[(offsets[:, None] + np.arange(width)).ravel()] = values.view(np.uint8).ravel()
        self.raw(block.tobytes())

    def bytes(self) -> bytes:
        return b"".join(self.parts)


def _nanoseconds(seconds) -> np.ndarray:
    """(N, 2) '<i4' rows (sec, nanosec) of float seconds, rounded as :func:`peakforce_ros.ros.messages.durations`."""
    return np.stack(nanosecond_parts(seconds), axis=1).astype("<i4")


def _point_layout(start: int, lengths) -> tuple[int, dict]:
    """Size (bytes) and field offsets of a JointTrajectoryPoint that starts at ``start`` (modulo 8), with
    ``lengths`` values in positions, velocities, accelerations, effort."""
    fields = {}
    offset = start
    for name, length in zip(("positions", "velocities", "accelerations", "effort"), lengths):
        offset += -offset % 4
        fields[f"{name}_count"] = offset - start
        offset += 4
        if length:
            offset += -offset % 8
            fields[name] = offset - start
            offset += 8 * length
    offset += -offset % 4
    fields["time_from_start"] = offset - start
    offset += 8
    return offset - start, fields


def trajectory_bytes(joint_names, trajectory, stamp, frame_id: str) -> bytes:
    """The serialized trajectory_msgs/JointTrajectory that :func:`peakforce_ros.ros.messages.trajectory_to_msg`
    builds from the same arguments: ``trajectory`` with ``t`` (N,) s and ``positions``, ``velocities``,
    ``accelerations`` (N, nq) in rad (or m), rad/s, rad/s^2; no efforts; ``stamp`` a builtin_interfaces Time."""
    writer = CdrWriter()
    writer.header(stamp, frame_id)
    names = list(joint_names)
    writer.uint32(len(names))
    for name in names:
        writer.string(name)
    t = np.asarray(trajectory.t, dtype=float).reshape(-1)
    count = len(t)
    writer.uint32(count)
    if count == 0:
        return writer.bytes()
    columns = {}
    lengths = []
    for name in ("positions", "velocities", "accelerations"):
        values = np.asarray(getattr(trajectory, name), dtype="<f8").reshape(count, -1)
        lengths.append(values.shape[1])
        columns[f"{name}_count"] = np.full((count, 1), values.shape[1], dtype="<u4")
        columns[name] = values
    lengths.append(0)
    columns["effort_count"] = np.zeros((count, 1), dtype="<u4")
    columns["time_from_start"] = _nanoseconds(t)
    writer.records({start: _point_layout(start, lengths) for start in (0, 4)}, count, columns)
    return writer.bytes()


def wrench_profile_bytes(profile, stamp, frame_id: str | None = None, plan_id: str = "") -> bytes:
    """The serialized peakforce_interfaces/BaseWrenchProfile that :func:`peakforce_ros.ros.messages.wrench_profile_to_msg`
    builds from the same arguments: ``profile`` with ``t`` (N,) s, ``force`` (N, 3) N, ``torque`` (N, 3) N m."""
    t = np.asarray(profile.t, dtype=float).reshape(-1)
    force = np.asarray(profile.force, dtype=float).reshape(len(t), 3)
    torque = np.asarray(profile.torque, dtype=float).reshape(len(t), 3)
    writer = CdrWriter()
    writer.header(stamp, frame_id if frame_id is not None else getattr(profile, "frame", ""))
    writer.string(plan_id)
    writer.uint32(len(t))
    writer.raw(_nanoseconds(t).tobytes())  # 4-byte values after a 4-aligned count: no padding
    writer.uint32(len(t))
    if len(t):
        writer.align(8)
        writer.raw(np.ascontiguousarray(np.hstack([force, torque]), dtype="<f8").tobytes())
    writer.float64(float(np.max(np.linalg.norm(force, axis=1))) if len(t) else 0.0)
    writer.float64(float(np.max(np.linalg.norm(torque, axis=1))) if len(t) else 0.0)
    return writer.bytes()


def agrees_with_middleware() -> bool:
    """Whether this process's middleware reads the bytes written here as the messages built from the same
    arrays (:func:`peakforce_ros.ros.messages.trajectory_to_msg`, :func:`~peakforce_ros.ros.messages.wrench_profile_to_msg`).

    Checked by the planner node once at start-up, on small samples whose string and sequence lengths move
    every field's alignment: a middleware with another serialized form (none of ROS 2 Jazzy's, which all
    write XCDR1) makes the node publish the messages themselves instead. Any error of the check counts as
    disagreement."""
    from builtin_interfaces.msg import Time
    from peakforce_interfaces.msg import BaseWrenchProfile
    from rclpy.serialization import deserialize_message
    from trajectory_msgs.msg import JointTrajectory

    from peakforce_ros.robot.interpolation import JointTrajectorySamples
    from peakforce_ros.robot.wrench import WrenchProfile

    stamp = Time(sec=12, nanosec=345_678_901)
    try:
        for samples, dof, frame in ((3, 2, "base_link"), (2, 7, ""), (5, 1, "b")):
            t = np.linspace(0.0, 1.2345678901, samples)
            values = [np.arange(samples * dof, dtype=float).reshape(samples, dof) * scale for scale in (0.1, -2.5, 3e-7)]
            trajectory = JointTrajectorySamples(t, *values)
            names = [f"joint_{'x' * index}" for index in range(dof)]
            if deserialize_message(trajectory_bytes(names, trajectory, stamp, frame), JointTrajectory) != \
                    trajectory_to_msg(names, trajectory, stamp, frame):
                return False
            profile = WrenchProfile(t, values[0][:, :1].repeat(3, axis=1), values[1][:, :1].repeat(3, axis=1), frame)
            if deserialize_message(wrench_profile_bytes(profile, stamp, frame, "plan7"), BaseWrenchProfile) != \
                    wrench_profile_to_msg(profile, stamp, frame, "plan7"):
                return False
    except Exception:  # noqa: BLE001 - a middleware that cannot read the bytes disagrees
        return False
    return True
