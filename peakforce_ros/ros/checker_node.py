"""Node `reaction_checker` (executable `checker_node`): checks planned and executed base reaction forces.

Subscribes ``/peakforce_planner/trajectory`` (trajectory_msgs/JointTrajectory) and
``/peakforce_planner/base_wrench_profile`` (peakforce_interfaces/msg/BaseWrenchProfile), both
remappable, and pairs them by ``header.stamp``. For each pair it

- interpolates the trajectory as a joint trajectory controller executes it (quintic in positions,
  velocities, accelerations) at ``check_rate`` (>= 1 kHz) and recomputes the base wrench with
  Pinocchio (RNEA): measured peak vs the profile's planned peak, and the largest deviation from
  the planned profile at its own sample times;
- integrates the commanded velocities and accelerations from the first point's position
  (Hermite end-point rule): the drift is the largest distance from the commanded positions (rad or m);
- publishes a diagnostic_msgs/DiagnosticArray on ``/diagnostics`` (status "reaction_checker:
  planned trajectory", level OK/WARN/ERROR) and the recomputed profile on
  ``~/measured_base_wrench_profile``.

With ``check_executed`` it also records ``/joint_states`` and, ``settle_time`` after the trajectory
should have ended, differentiates the executed positions twice (second-order differences on the
message stamps), recomputes the wrench and publishes status "reaction_checker: executed motion"
and ``~/executed_base_wrench_profile``. A newer trajectory supersedes the pending executed check
of an older one (the arm switches to the newer trajectory).
"""

from __future__ import annotations

import collections
import math
import sys
import threading
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from peakforce_interfaces.msg import BaseWrenchProfile
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.time import Time
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from peakforce_ros.errors import InvalidRequestError
from peakforce_ros.ros import diagnostics, messages
from peakforce_ros.ros.spinning import run_node
from peakforce_ros.ros.parameters import CHECKER_PARAMETERS, declare_parameters, load_robot_from_node, validate_initial

PLANNED_STATUS = "reaction_checker: planned trajectory"
EXECUTED_STATUS = "reaction_checker: executed motion"
#: How many /joint_states samples are kept (at 100 Hz: 10 minutes).
JOINT_STATE_HISTORY = 60_000
#: How many unpaired trajectories or profiles are kept while waiting for their partner.
PENDING_PAIRS = 32


def stamp_key(stamp) -> str:
    """A header stamp as "sec.nanosec" (the key pairing a trajectory with its profile)."""
    return f"{stamp.sec}.{stamp.nanosec:09d}"


def relative_error(measured: float, planned: float) -> float:
    """|measured - planned| / planned; 0 when both are (near) zero, inf when only planned is."""
    if planned > 1e-12:
        return abs(measured - planned) / planned
    return 0.0 if measured <= 1e-9 else math.inf


@dataclass(frozen=True)
class PlannedCheck:
    """Result of checking a planned trajectory against its planned profile (N, rad or m)."""

    planned_peak_force: float
    measured_peak_force: float
    relative_error: float
    drift: float
    profile_max_deviation: float
    samples: int
    profile: object  # WrenchProfile at the check rate


def integration_drift(trajectory: messages.TrajectoryArrays, rate_hz: float | None = None) -> float:
    """Largest |q_integrated - q_commanded| over the points (rad or m).

    q_integrated starts at the first point's position and integrates the commanded velocities
    segment by segment with the end-point (Hermite) rule ``h (v0 + v1) / 2 + h^2 (a0 - a1) / 12``,
    exact when the velocity is a cubic: for consistent positions, velocities and accelerations
    the drift is tiny, for inconsistent ones (wrong scaling or timing) it grows along the motion.
    ``rate_hz`` is unused (kept for a uniform signature).
    """
    t = trajectory.t
    if len(t) < 2:
        return 0.0
    h = np.diff(t)[:, None]
    v, a = trajectory.velocities, trajectory.accelerations
    increments = 0.5 * h * (v[:-1] + v[1:]) + h**2 * (a[:-1] - a[1:]) / 12.0
    integrated = trajectory.positions[0] + np.vstack([np.zeros((1, v.shape[1])), np.cumsum(increments, axis=0)])
    return float(np.max(np.abs(integrated - trajectory.positions)))


def check_planned(robot, trajectory: messages.TrajectoryArrays, planned: messages.WrenchArrays,
                  rate_hz: float, gravity, frame: str = "") -> PlannedCheck:
    """Recompute the base wrench of ``trajectory`` at ``rate_hz`` (quintic interpolation), expressed in
    ``frame`` (a frame fixed to the robot's root; empty: the root), and compare with ``planned``."""
    from peakforce_ros.robot import interpolated_base_wrench

    resampled, profile = interpolated_base_wrench(robot, trajectory.in_joint_order(robot.joint_names), rate_hz, gravity)
    t_fine = resampled.t
    if frame:
        profile = profile.expressed_in(robot.frame_placement(frame), frame)
    measured_peak = profile.peak_force
    planned_peak = float(np.max(np.linalg.norm(planned.force, axis=1))) if len(planned.t) else 0.0
    deviation = 0.0
    if len(planned.t):
        measured_at_planned = np.column_stack([np.interp(planned.t, t_fine, profile.force[:, i]) for i in range(3)])
        deviation = float(np.max(np.linalg.norm(measured_at_planned - planned.force, axis=1)))
    return PlannedCheck(
        planned_peak_force=planned_peak, measured_peak_force=measured_peak,
        relative_error=relative_error(measured_peak, planned_peak), drift=integration_drift(trajectory, rate_hz),
        profile_max_deviation=deviation, samples=len(t_fine), profile=profile,
    )


def peak_force_report(level, subject: str, check, key: str, detail: str, extra: dict) -> tuple[str, dict]:
    """The /diagnostics message and values of a peak-force check (planned or executed): the
    ``subject`` ("measured", "executed") peak against the planned one (N), the relative error,
    then ``detail``; values: the trajectory stamp, the peaks and the error, then ``extra``."""
    message = (
        f"{diagnostics.LEVEL_NAMES[level]}: {subject} peak base force {check.measured_peak_force:.4f} N vs planned "
        f"{check.planned_peak_force:.4f} N (relative error {100 * check.relative_error:.3f} %), {detail}"
    )
    values = {
        "trajectory_stamp": key, "planned_peak_force": check.planned_peak_force,
        "measured_peak_force": check.measured_peak_force, "relative_error": check.relative_error, **extra,
    }
    return message, values


@dataclass(frozen=True)
class ExecutedCheck:
    """Result of checking an executed motion (N, rad or m, s)."""

    planned_peak_force: float
    measured_peak_force: float
    relative_error: float
    final_position_error: float
    samples: int
    profile: object


def check_executed(robot, t, positions, joint_names, planned_peak: float, goal_positions, gravity) -> ExecutedCheck:
    """Differentiate executed positions (``t`` (N,) s, ``positions`` (N, len(joint_names))) twice
    (second-order finite differences), recompute the base wrench and compare its peak with ``planned_peak``."""
    from peakforce_ros.robot import base_wrench

    t = np.asarray(t, dtype=float)
    if len(t) < 5:
        raise InvalidRequestError(f"the executed motion has only {len(t)} /joint_states samples; need at least 5")
    q = messages.reorder_columns(np.asarray(positions, dtype=float), joint_names, robot.joint_names)
    qd = np.gradient(q, t, axis=0, edge_order=2)
    qdd = np.gradient(qd, t, axis=0, edge_order=2)
    profile = base_wrench(robot, t - t[0], q, qd, qdd, gravity)
    final_error = float(np.max(np.abs(q[-1] - np.asarray(goal_positions, dtype=float))))
    return ExecutedCheck(
        planned_peak_force=planned_peak, measured_peak_force=profile.peak_force,
        relative_error=relative_error(profile.peak_force, planned_peak), final_position_error=final_error,
        samples=len(t), profile=profile,
    )


def planned_level(check: PlannedCheck, warn: float, error: float, drift_tolerance: float) -> bytes:
    """OK within ``warn`` (relative peak error and profile deviation) and the drift tolerance, WARN within ``error`` and 10x the drift tolerance, else ERROR."""
    deviation = relative_error(check.planned_peak_force + check.profile_max_deviation, check.planned_peak_force)
    worst = max(check.relative_error, deviation)
    if worst <= warn and check.drift <= drift_tolerance:
        return DiagnosticStatus.OK
    if worst <= error and check.drift <= 10.0 * drift_tolerance:
        return DiagnosticStatus.WARN
    return DiagnosticStatus.ERROR


def executed_level(check: ExecutedCheck, warn: float, error: float, position_tolerance: float) -> bytes:
    """OK within ``warn`` and the final position within ``position_tolerance``, WARN within ``error``, else ERROR."""
    if check.relative_error <= warn and check.final_position_error <= position_tolerance:
        return DiagnosticStatus.OK
    if check.relative_error <= error and check.final_position_error <= 10.0 * position_tolerance:
        return DiagnosticStatus.WARN
    return DiagnosticStatus.ERROR


class ReactionChecker(Node):
    def __init__(self, context=None):
        super().__init__("reaction_checker", context=context)
        declare_parameters(self, CHECKER_PARAMETERS)
        validate_initial(self, CHECKER_PARAMETERS)
        self.robot = load_robot_from_node(self)
        self.base_frame = self.get_parameter("base_frame").value or self.robot.base_frame
        self.base_placement = self.robot.frame_placement(self.base_frame)  # base_frame in the root frame
        self._trajectories = collections.OrderedDict()
        self._profiles = collections.OrderedDict()
        self._joint_states = collections.deque(maxlen=JOINT_STATE_HISTORY)
        self._lock = threading.Lock()
        self._pending_executed = None  # (timer, key)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(JointTrajectory, "/peakforce_planner/trajectory", self._on_trajectory, reliable)
        self.create_subscription(BaseWrenchProfile, "/peakforce_planner/base_wrench_profile", self._on_profile, reliable)
        self.create_subscription(JointState, "/joint_states", self._on_joint_state, qos_profile_sensor_data)
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, "/diagnostics", reliable)
        self.measured_publisher = self.create_publisher(BaseWrenchProfile, "~/measured_base_wrench_profile", reliable)
        self.executed_publisher = self.create_publisher(BaseWrenchProfile, "~/executed_base_wrench_profile", reliable)
        self.get_logger().info(f"ready: robot '{self.robot.name}', check rate {self.value('check_rate'):g} Hz")

    def value(self, name):
        return self.get_parameter(name).value

    # ------------------------------------------------------------------------------ inputs
    def _on_joint_state(self, msg: JointState) -> None:
        self._joint_states.append((Time.from_msg(msg.header.stamp).nanoseconds, list(msg.name), list(msg.position)))

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        key = stamp_key(msg.header.stamp)
        received_ns = self.get_clock().now().nanoseconds
        self._remember(self._trajectories, key, (msg, received_ns))
        self._try_pair(key)

    def _on_profile(self, msg: BaseWrenchProfile) -> None:
        key = stamp_key(msg.header.stamp)
        self._remember(self._profiles, key, msg)
        self._try_pair(key)

    @staticmethod
    def _remember(store, key, item) -> None:
        store[key] = item
        while len(store) > PENDING_PAIRS:
            store.popitem(last=False)

    def _try_pair(self, key: str) -> None:
        if key not in self._trajectories or key not in self._profiles:
            return
        trajectory_msg, received_ns = self._trajectories.pop(key)
        profile_msg = self._profiles.pop(key)
        try:
            trajectory = messages.trajectory_from_msg(trajectory_msg)
            planned = messages.wrench_profile_from_msg(profile_msg)
            # recomputed in the frame the planner labelled its profile with (empty: base_frame)
            check = check_planned(self.robot, trajectory, planned, self.value("check_rate"), self.value("gravity"),
                                  frame=planned.frame or self.base_frame)
            level = planned_level(check, self.value("warn_tolerance"), self.value("error_tolerance"), self.value("drift_tolerance"))
            message, values = peak_force_report(level, "measured", check, key, f"drift {check.drift:.2e} rad", {
                "drift": check.drift, "profile_max_deviation": check.profile_max_deviation,
                "samples": check.samples, "check_rate": float(self.value("check_rate")),
            })
            self.measured_publisher.publish(messages.wrench_profile_to_msg(check.profile, trajectory_msg.header.stamp, check.profile.frame))
            self._publish_status(PLANNED_STATUS, level, message, values)
            if self.value("check_executed"):
                self._schedule_executed(key, trajectory, received_ns, check.planned_peak_force)
        except Exception as exc:  # a bad message must not stop the checker
            self._publish_status(PLANNED_STATUS, DiagnosticStatus.ERROR, f"ERROR: cannot check the trajectory: {exc}",
                                 {"trajectory_stamp": key})

    # ------------------------------------------------------------------------------ executed motion
    def _schedule_executed(self, key, trajectory, received_ns: int, planned_peak: float) -> None:
        if self._pending_executed is not None:
            self._pending_executed[0].cancel()
            self.destroy_timer(self._pending_executed[0])
        delay = trajectory.duration + float(self.value("settle_time"))
        window = (received_ns - 200_000_000, received_ns + int((trajectory.duration + self.value("settle_time")) * 1e9))

        def fire():
            timer, _ = self._pending_executed
            timer.cancel()
            self.destroy_timer(timer)
            self._pending_executed = None
            self._check_executed(key, trajectory, window, planned_peak)

        timer = self.create_timer(max(delay, 0.01), fire)
        self._pending_executed = (timer, key)

    def _check_executed(self, key, trajectory, window, planned_peak: float) -> None:
        try:
            samples = [s for s in list(self._joint_states) if window[0] <= s[0] <= window[1]]
            names = list(trajectory.joint_names)
            times, rows = [], []
            for stamp_ns, joint_names, positions in samples:
                if not set(self.robot.joint_names) <= set(joint_names) or len(positions) != len(joint_names):
                    continue
                if times and stamp_ns <= times[-1]:
                    continue
                index = {n: i for i, n in enumerate(joint_names)}
                times.append(stamp_ns)
                rows.append([positions[index[n]] for n in self.robot.joint_names])
            if not rows:
                raise InvalidRequestError("no /joint_states of the robot's joints arrived during the motion")
            t = (np.array(times, dtype=np.int64) - times[0]) * 1e-9
            goal = messages.reorder_columns(trajectory.positions[-1:], names, self.robot.joint_names)[0]
            check = check_executed(self.robot, t, rows, self.robot.joint_names, planned_peak, goal, self.value("gravity"))
            tolerance = 10.0 * float(self.value("drift_tolerance"))
            level = executed_level(check, self.value("executed_warn_tolerance"), self.value("executed_error_tolerance"), tolerance)
            message, values = peak_force_report(
                level, "executed", check, key, f"final position error {check.final_position_error:.2e} rad",
                {"final_position_error": check.final_position_error, "samples": check.samples})
            stamp = Time(nanoseconds=times[0]).to_msg()
            executed = check.profile.expressed_in(self.base_placement, self.base_frame)
            self.executed_publisher.publish(messages.wrench_profile_to_msg(executed, stamp, self.base_frame))
            self._publish_status(EXECUTED_STATUS, level, message, values)
        except Exception as exc:
            self._publish_status(EXECUTED_STATUS, DiagnosticStatus.ERROR, f"ERROR: cannot check the executed motion: {exc}",
                                 {"trajectory_stamp": key})

    def _publish_status(self, name: str, level: bytes, message: str, values: dict) -> None:
        status = diagnostics.diagnostic_status(name, self.robot.name, level, message, values)
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_publisher.publish(array)
        if level == DiagnosticStatus.OK:
            self.get_logger().info(f"{name}: {message}")
        else:
            self.get_logger().warning(f"{name}: {message}")


def main(args=None):
    return run_node("reaction_checker", ReactionChecker, args=args)


if __name__ == "__main__":
    sys.exit(main())
