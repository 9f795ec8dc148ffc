"""Node `reaction_checker` (executable `checker_node`): checks planned and executed base reaction forces.

Subscribes ``/peakforce_planner/trajectory`` (trajectory_msgs/JointTrajectory) and
``/peakforce_planner/base_wrench_profile`` (peakforce_interfaces/msg/BaseWrenchProfile), both
remappable, and pairs them by ``header.stamp``; the profile's ``plan_id`` names the plan in every
verdict. For each plan it

- interpolates the trajectory as a joint trajectory controller executes it (quintic in positions,
  velocities, accelerations) at ``check_rate`` (>= 1 kHz) and recomputes the base wrench with
  Pinocchio (RNEA): measured peak vs the profile's planned peak, and the largest deviation from
  the planned profile at its own sample times (relative to the planned peak);
- integrates the commanded velocities and accelerations from the first point's position
  (Hermite end-point rule): the drift is the largest distance from the commanded positions (rad or m);
- publishes a diagnostic_msgs/DiagnosticArray on ``/diagnostics`` (status "reaction_checker:
  planned trajectory", level OK/WARN/ERROR, values ``plan_id``, ``trajectory_stamp``, the figures and
  ``out_of_tolerance``) and the recomputed profile on ``~/measured_base_wrench_profile``. A WARN or
  ERROR message starts with every figure that crossed its limit, e.g. "WARN: profile deviation
  2.6 % > warn limit 1 %; ...".

With ``check_executed``, for each plan announced on ``/peakforce_planner/execution``
(peakforce_interfaces/msg/PlanExecution) it takes the ``/joint_states`` recorded from the moment the
plan was sent until ``settle_time`` after it should have ended, differentiates the positions twice
(second-order differences on the message stamps), recomputes the wrench and publishes status
"reaction_checker: executed motion" (with ``plan_id``) and ``~/executed_base_wrench_profile``. A
newer execution supersedes the pending check of an older one (the controller replaced it).

With ``wrench_topic`` set (a base force/torque sensor's geometry_msgs/WrenchStamped, e.g. ``sim_arm``'s
``/base_ft_sensor/wrench`` or a real sensor driver's; frame: the base frame), each executed plan is also
checked against what the sensor measured over the same window
(:func:`peakforce_ros.robot.sensor_check.compare_sensor_wrench`: the record aligned to the planned
profile by its start delay, then peak force, peak error and RMS error): status "reaction_checker: base
F/T sensor" with ``plan_id``, OK while the peak is within ``sensor_warn_tolerance`` and the RMS error
within ``sensor_rms_tolerance`` of the planned peak. With ``wrench_batch_topic`` set (sim_arm's
``/base_ft_sensor/wrench_batch``: the same samples, a tick's worth per peakforce_interfaces/BaseWrenchProfile),
the record is read from there instead: a hundred messages a second instead of a thousand, which a
Python node receives without falling behind when the machine is busy. The record of a window is
judged once a sample stamped after the window's end has arrived, however late the sensor's stream
is, as long as it keeps coming (it is taken as it is after ``SENSOR_SILENCE`` s without a new sample,
or ``SENSOR_RECORD_TIMEOUT`` s after the window's end); these checks run in a worker of their own.

``/joint_states`` is subscribed reliably with a queue of a whole maneuver at 100 Hz; reception only
stores samples, and the checks (tens of milliseconds each) run in a worker thread, so reception never waits.
"""

from __future__ import annotations

import collections
import concurrent.futures
import math
import sys
import threading
import time
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from peakforce_interfaces.msg import BaseWrenchProfile, PlanExecution
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from peakforce_ros.errors import InvalidRequestError
from peakforce_ros.robot.sensor_check import best_shift, compare_sensor_wrench
from peakforce_ros.ros import messages
from peakforce_ros.ros.diagnostics import LEVEL_NAMES, diagnostic_status
from peakforce_ros.ros.spinning import run_node
from peakforce_ros.ros.requests import MAX_TRAJECTORY_POINTS
from peakforce_ros.ros.parameters import CHECKER_PARAMETERS, declare_parameters, load_robot_from_node, validate_initial

PLANNED_STATUS = "reaction_checker: planned trajectory"
SENSOR_STATUS = "reaction_checker: base F/T sensor"
#: A sensor whose stream brought no new sample for this long (s) is taken as silent: its record is judged as it is.
SENSOR_SILENCE = 5.0
#: Longest wait (s) after a window's end for a stream that keeps coming but never passes the window
#: (a sensor whose clock lags the planner's).
SENSOR_RECORD_TIMEOUT = 60.0
#: How many sensor samples are kept (at 1 kHz: 2 minutes).
SENSOR_HISTORY = 120_000
#: Sensor samples are received reliably with a queue of 10 s at 1 kHz (a busy checker loses none).
SENSOR_QOS = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
#: Sensor batches (sim_arm's ``wrench_batch_topic``, one per 10 ms tick): reliable and transient local on both
#: ends, with the writer keeping the last 10 s. A reader whose match with the writer completes late (discovery
#: on a busy machine takes seconds) still receives what was published before it, so the start of a
#: maneuver sent meanwhile is not missing from the record.
SENSOR_BATCH_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL)
EXECUTED_STATUS = "reaction_checker: executed motion"
#: How many /joint_states samples are kept (at 100 Hz: 10 minutes).
JOINT_STATE_HISTORY = 60_000
#: /joint_states reliably, with a queue that holds a whole maneuver at 100 Hz (the longest one the
#: planner sends, MAX_TRAJECTORY_POINTS samples), so no sample is lost while the node is busy.
JOINT_STATES_QOS = QoSProfile(depth=MAX_TRAJECTORY_POINTS, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
#: An executed motion's samples are taken from this long (ns) before the plan was sent.
EXECUTION_LEAD_NS = 200_000_000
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
    ``frame`` (a frame fixed to the robot's root; empty: the root), and compare with ``planned``.
    ``gravity`` (3,) m/s^2 in the root frame.

    The peak is the largest recomputed one, at ``rate_hz`` and at the planned profile's own times (a
    re-timed plan's force can peak at a sample between two ticks of ``rate_hz``, where the cubic spline
    of its path bends hardest: at ``rate_hz`` alone a correct plan read up to 0.8 % low); the profile deviation compares ``planned`` at its own
    sample times with the wrench of the same interpolation evaluated there (RNEA at the trajectory's
    sample itself where the times coincide), not with the ``rate_hz`` profile interpolated linearly: a
    zero-order-hold CM plan's force reverses at its switching times, which a minimum-time plan's samples
    fall on off the 1 ms grid, and interpolating across the reversal read a correct plan as 3-5 % off."""
    from peakforce_ros.robot import base_wrench, interpolated_base_wrench
    from peakforce_ros.robot.interpolation import quintic_at

    ordered = trajectory.in_joint_order(robot.joint_names)
    resampled, profile = interpolated_base_wrench(robot, ordered, rate_hz, gravity)
    t_fine = resampled.t
    placement = robot.frame_placement(frame) if frame else None
    if frame:
        profile = profile.expressed_in(placement, frame)
    measured_peak = profile.peak_force
    planned_peak = float(np.max(np.linalg.norm(planned.force, axis=1))) if len(planned.t) else 0.0
    deviation = 0.0
    if len(planned.t):
        if len(ordered.t) >= 2:
            at_planned = base_wrench(robot, *quintic_at(ordered.t, ordered.positions, ordered.velocities,
                                                        ordered.accelerations, planned.t), gravity)
            if frame:
                at_planned = at_planned.expressed_in(placement, frame)
            measured_at_planned = at_planned.force
        else:
            measured_at_planned = np.column_stack([np.interp(planned.t, t_fine, profile.force[:, i]) for i in range(3)])
        deviation = float(np.max(np.linalg.norm(measured_at_planned - planned.force, axis=1)))
        measured_peak = max(measured_peak, float(np.max(np.linalg.norm(measured_at_planned, axis=1))))
    return PlannedCheck(
        planned_peak_force=planned_peak, measured_peak_force=measured_peak,
        relative_error=relative_error(measured_peak, planned_peak), drift=integration_drift(trajectory, rate_hz),
        profile_max_deviation=deviation, samples=len(t_fine), profile=profile,
    )


def peak_force_report(level, reasons: list, subject: str, check, ids: dict, detail: str, extra: dict) -> tuple[str, dict]:
    """The /diagnostics message and values of a peak-force check (planned or executed): the figures that
    crossed their limits (``reasons``, for WARN and ERROR), the ``subject`` ("measured", "executed") peak
    against the planned one (N), the relative error, then ``detail``; values: ``ids`` (plan id, stamp),
    the peaks and the error, ``extra`` and ``out_of_tolerance``."""
    reference = getattr(check, "reference_peak_force", None)
    error = f"relative error {100 * check.relative_error:.3f} %"
    if reference is not None:
        error = f"the plan at the same stamps, differentiated alike: {reference:.4f} N; {error} against it"
    message = verdict_message(level, reasons, (
        f"{subject} peak base force {check.measured_peak_force:.4f} N vs planned "
        f"{check.planned_peak_force:.4f} N ({error}), {detail}"
    ))
    values = {
        **ids, "planned_peak_force": check.planned_peak_force,
        "measured_peak_force": check.measured_peak_force, "relative_error": check.relative_error, **extra,
        "out_of_tolerance": ", ".join(reasons) or "none",
    }
    if reference is not None:
        values["reference_peak_force"] = reference
    return message, values


@dataclass(frozen=True)
class ExecutedCheck:
    """Result of checking an executed motion (N, rad or m, s).

    ``reference_peak_force``: the peak of the plan itself sampled at the executed stamps and
    differentiated alike (None when the plan's trajectory was not given); ``relative_error`` is
    against it when given, against ``planned_peak_force`` otherwise."""

    planned_peak_force: float
    measured_peak_force: float
    relative_error: float
    final_position_error: float
    samples: int
    profile: object
    reference_peak_force: float | None = None


#: Rate (Hz) of the plan's quintic resampling from which its positions at the executed stamps are read.
PLAN_AT_STAMPS_RATE = 10000.0
#: Step (s) of the coarse search for the executed motion's start delay; it is then refined to 1 % of this.
START_DELAY_STEP = 0.002


def differentiated_wrench(robot, t, q, gravity):
    """The base wrench (WrenchProfile) of positions ``q`` (N, nq, ``robot.joint_names`` order) at stamps
    ``t`` (N,) s, differentiated twice by second-order finite differences (``np.gradient``)."""
    from peakforce_ros.robot import base_wrench

    qd = np.gradient(q, t, axis=0, edge_order=2)
    qdd = np.gradient(qd, t, axis=0, edge_order=2)
    return base_wrench(robot, t - t[0], q, qd, qdd, gravity)


def plan_at_stamps(plan, t, q) -> tuple[np.ndarray, float]:
    """The planned positions (N, nq) at the executed stamps ``t`` (N,) s, and the start delay (s after
    ``t[0]``) at which the plan was placed: the one that matches the executed positions ``q`` (N, nq)
    best in least squares, the plan held at its first and last points outside it. ``plan``: samples
    (``t``, ``positions``, ``velocities``, ``accelerations``) in the columns of ``q``, interpolated as
    the controller does (piecewise quintic)."""
    from peakforce_ros.robot.interpolation import quintic_resample

    t_plan, q_plan, _, _ = quintic_resample(plan.t, plan.positions, plan.velocities, plan.accelerations,
                                            PLAN_AT_STAMPS_RATE, derivatives=False)
    t_plan = t_plan - t_plan[0]
    local = t - t[0]

    def placed(delay):
        return np.column_stack([np.interp(local - delay, t_plan, q_plan[:, j]) for j in range(q_plan.shape[1])])

    def mismatch(delay):
        return float(np.sum((placed(delay) - q) ** 2))

    latest = max(local[-1] - t_plan[-1], 0.0) + START_DELAY_STEP
    best = best_shift(mismatch, -5 * START_DELAY_STEP, latest, START_DELAY_STEP)
    return placed(best), best


def check_executed(robot, t, positions, joint_names, planned_peak: float, goal_positions, gravity,
                   plan=None) -> ExecutedCheck:
    """Differentiate executed positions (``t`` (N,) s, ``positions`` (N, len(joint_names))) twice
    (second-order finite differences), recompute the base wrench and compare its peak.

    With ``plan`` (the planned trajectory's samples in ``robot.joint_names`` order) the peak is
    compared with the plan's own positions at the same stamps, differentiated alike
    (:func:`plan_at_stamps`): finite differences of 100 Hz positions misjudge the peak by a few per
    cent when large joint accelerations cancel in the CM (6 % on a fast UR5 maneuver), and the same
    estimate of the plan bears the same error, so only the difference between motion and plan remains.
    Without ``plan``, against ``planned_peak``."""
    t = np.asarray(t, dtype=float)
    if len(t) < 5:
        raise InvalidRequestError(f"the executed motion has only {len(t)} /joint_states samples; need at least 5")
    q = messages.reorder_columns(np.asarray(positions, dtype=float), joint_names, robot.joint_names)
    profile = differentiated_wrench(robot, t, q, gravity)
    reference = None
    if plan is not None:
        reference = differentiated_wrench(robot, t, plan_at_stamps(plan, t, q)[0], gravity).peak_force
    final_error = float(np.max(np.abs(q[-1] - np.asarray(goal_positions, dtype=float))))
    return ExecutedCheck(
        planned_peak_force=planned_peak, measured_peak_force=profile.peak_force,
        relative_error=relative_error(profile.peak_force, planned_peak if reference is None else reference),
        final_position_error=final_error, samples=len(t), profile=profile, reference_peak_force=reference,
    )


def _figure_verdict(figures, warn_limits, error_limits):
    """The level and, for every figure above its WARN limit, a sentence naming it, its value and the limit crossed.

    ``figures`` name -> (value, unit scale, unit text); ``warn_limits`` / ``error_limits`` name -> limit.
    """
    level = DiagnosticStatus.OK
    reasons = []
    for name, (value, scale, unit) in figures.items():
        if value > error_limits[name]:
            level = DiagnosticStatus.ERROR
            crossed = f"error limit {scale * error_limits[name]:.4g}{unit}"
        elif value > warn_limits[name]:
            level = max(level, DiagnosticStatus.WARN)
            crossed = f"warn limit {scale * warn_limits[name]:.4g}{unit}"
        else:
            continue
        reasons.append(f"{name} {scale * value:.4g}{unit} > {crossed}")
    return level, reasons


def planned_deviation(check: PlannedCheck) -> float:
    """The largest deviation from the planned profile relative to the planned peak (0 when both vanish)."""
    return relative_error(check.planned_peak_force + check.profile_max_deviation, check.planned_peak_force)


def planned_verdict(check: PlannedCheck, warn: float, error: float, drift_tolerance: float) -> tuple[bytes, list]:
    """(level, reasons): OK while the relative peak error and the relative profile deviation are within
    ``warn`` and the drift within ``drift_tolerance``; WARN within ``error`` and 10x the drift tolerance;
    else ERROR. Each reason names the figure that crossed its limit."""
    figures = {
        "peak force error": (check.relative_error, 100.0, " %"),
        "profile deviation": (planned_deviation(check), 100.0, " %"),
        "drift": (check.drift, 1.0, " rad"),
    }
    return _figure_verdict(
        figures, {"peak force error": warn, "profile deviation": warn, "drift": drift_tolerance},
        {"peak force error": error, "profile deviation": error, "drift": 10.0 * drift_tolerance},
    )


def planned_level(check: PlannedCheck, warn: float, error: float, drift_tolerance: float) -> bytes:
    """The level of :func:`planned_verdict`."""
    return planned_verdict(check, warn, error, drift_tolerance)[0]


def executed_verdict(check: ExecutedCheck, warn: float, error: float, position_tolerance: float) -> tuple[bytes, list]:
    """(level, reasons): OK within ``warn`` and the final position within ``position_tolerance``, WARN within
    ``error`` and 10x the position tolerance, else ERROR; each reason names the figure that crossed its limit."""
    figures = {
        "peak force error": (check.relative_error, 100.0, " %"),
        "final position error": (check.final_position_error, 1.0, " rad"),
    }
    return _figure_verdict(
        figures, {"peak force error": warn, "final position error": position_tolerance},
        {"peak force error": error, "final position error": 10.0 * position_tolerance},
    )


def executed_level(check: ExecutedCheck, warn: float, error: float, position_tolerance: float) -> bytes:
    """The level of :func:`executed_verdict`."""
    return executed_verdict(check, warn, error, position_tolerance)[0]


def sensor_verdict(comparison, warn: float, error: float, rms: float) -> tuple[bytes, list]:
    """(level, reasons) of a sensor record's :class:`~peakforce_ros.robot.sensor_check.SensorComparison`:
    OK while the relative peak error is within ``warn`` and the RMS error within ``rms`` of the planned
    peak; WARN within ``error`` and 3x ``rms``; else ERROR. Each reason names the figure that crossed its limit."""
    return _figure_verdict(
        {"peak force error": (comparison.relative_peak_error, 100.0, " %"),
         "RMS error": (comparison.relative_rms_error, 100.0, " % of the planned peak")},
        {"peak force error": warn, "RMS error": rms}, {"peak force error": error, "RMS error": 3.0 * rms})


def verdict_message(level: bytes, reasons: list, summary: str) -> str:
    """"OK: <summary>" or "WARN: <reasons>; <summary>"."""
    word = LEVEL_NAMES[level]
    return f"{word}: {'; '.join(reasons)}; {summary}" if reasons else f"{word}: {summary}"


class ReactionChecker(Node):
    def __init__(self, context=None):
        super().__init__("reaction_checker", context=context)
        declare_parameters(self, CHECKER_PARAMETERS)
        validate_initial(self, CHECKER_PARAMETERS)
        self.robot = load_robot_from_node(self)
        self.base_frame = self.get_parameter("base_frame").value or self.robot.base_frame
        self.base_placement = self.robot.frame_placement(self.base_frame)  # base_frame in the root frame
        self._trajectories = collections.OrderedDict()  # stamp key -> (JointTrajectory, received ns)
        self._profiles = collections.OrderedDict()  # stamp key -> BaseWrenchProfile
        self._plans = collections.OrderedDict()  # plan id -> (TrajectoryArrays, planned peak force N)
        self._joint_states = collections.deque(maxlen=JOINT_STATE_HISTORY)
        self._wrenches = collections.deque(maxlen=SENSOR_HISTORY)  # (stamp ns, frame, fx, fy, fz)
        self._planned_profiles = collections.OrderedDict()  # plan id -> WrenchArrays
        self._lock = threading.Lock()
        self._pending_executed = None  # (threading.Timer, plan id)
        # Checks take tens of milliseconds: one worker thread runs them in order, reception never waits.
        self._checks = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="checks")
        # Sensor checks wait for the sensor's record of their window: a worker of their own, so they hold up no other check.
        self._sensor_checks = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="sensor_checks")
        self._last_wrench_arrival = time.monotonic()
        self.sensor_topic = self.value("wrench_batch_topic") or self.value("wrench_topic")
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(JointTrajectory, "/peakforce_planner/trajectory", self._on_trajectory, reliable)
        self.create_subscription(BaseWrenchProfile, "/peakforce_planner/base_wrench_profile", self._on_profile, reliable)
        self.create_subscription(PlanExecution, "/peakforce_planner/execution", self._on_execution, reliable)
        self.create_subscription(JointState, "/joint_states", self._on_joint_state, JOINT_STATES_QOS)
        if self.value("wrench_batch_topic"):
            self.create_subscription(BaseWrenchProfile, self.value("wrench_batch_topic"), self._on_wrench_batch, SENSOR_BATCH_QOS)
        elif self.value("wrench_topic"):
            self.create_subscription(WrenchStamped, self.value("wrench_topic"), self._on_wrench, SENSOR_QOS)
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, "/diagnostics", reliable)
        self.measured_publisher = self.create_publisher(BaseWrenchProfile, "~/measured_base_wrench_profile", reliable)
        self.executed_publisher = self.create_publisher(BaseWrenchProfile, "~/executed_base_wrench_profile", reliable)
        self.get_logger().info(f"ready: robot '{self.robot.name}', check rate {self.value('check_rate'):g} Hz")

    def value(self, name):
        return self.get_parameter(name).value

    def gravity(self) -> np.ndarray:
        """The ``gravity`` parameter (m/s^2, given in ``base_frame``) in the root frame the robot layer works in."""
        return self.robot.vectors_from_frame(self.value("gravity"), self.base_frame)

    # ------------------------------------------------------------------------------ inputs
    def _on_joint_state(self, msg: JointState) -> None:
        with self._lock:
            self._joint_states.append((Time.from_msg(msg.header.stamp).nanoseconds, list(msg.name), list(msg.position)))

    def _on_wrench(self, msg: WrenchStamped) -> None:
        force = msg.wrench.force
        stamp = msg.header.stamp
        with self._lock:
            self._wrenches.append((stamp.sec * 1_000_000_000 + stamp.nanosec, msg.header.frame_id, force.x, force.y, force.z))
            self._last_wrench_arrival = time.monotonic()

    def _on_wrench_batch(self, msg: BaseWrenchProfile) -> None:
        """A batch of sensor samples: stamp ``header.stamp + time_from_start[k]``, force ``wrench[k].force``."""
        stamp = msg.header.stamp
        first_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        frame = msg.header.frame_id
        rows = [(first_ns + offset.sec * 1_000_000_000 + offset.nanosec, frame, w.force.x, w.force.y, w.force.z)
                for offset, w in zip(msg.time_from_start, msg.wrench)]
        with self._lock:
            self._wrenches.extend(rows)
            self._last_wrench_arrival = time.monotonic()

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        key = stamp_key(msg.header.stamp)
        received_ns = self.get_clock().now().nanoseconds
        with self._lock:
            self._remember(self._trajectories, key, (msg, received_ns))
        self._try_pair(key)

    def _on_profile(self, msg: BaseWrenchProfile) -> None:
        key = stamp_key(msg.header.stamp)
        with self._lock:
            self._remember(self._profiles, key, msg)
        self._try_pair(key)

    def _on_execution(self, msg: PlanExecution) -> None:
        if self.value("check_executed") or self.sensor_topic:
            self._checks.submit(self._schedule_executed, msg)

    @staticmethod
    def _remember(store, key, item) -> None:
        store[key] = item
        while len(store) > PENDING_PAIRS:
            store.popitem(last=False)

    def _try_pair(self, key: str) -> None:
        with self._lock:
            if key not in self._trajectories or key not in self._profiles:
                return
            trajectory_msg, _ = self._trajectories.pop(key)
            profile_msg = self._profiles.pop(key)
        self._checks.submit(self._check_planned, key, trajectory_msg, profile_msg)

    # ------------------------------------------------------------------------------ planned trajectory
    def _check_planned(self, key: str, trajectory_msg: JointTrajectory, profile_msg: BaseWrenchProfile) -> None:
        plan_id = profile_msg.plan_id
        ids = {"plan_id": plan_id, "trajectory_stamp": key}
        try:
            trajectory = messages.trajectory_from_msg(trajectory_msg)
            planned = messages.wrench_profile_from_msg(profile_msg)
            with self._lock:
                self._remember(self._plans, plan_id or key, (trajectory, None))
                self._remember(self._planned_profiles, plan_id or key, planned)
            # recomputed in the frame the planner labelled its profile with (empty: base_frame)
            check = check_planned(self.robot, trajectory, planned, self.value("check_rate"), self.gravity(),
                                  frame=planned.frame or self.base_frame)
            with self._lock:
                self._remember(self._plans, plan_id or key, (trajectory, check.planned_peak_force))
            level, reasons = planned_verdict(check, self.value("warn_tolerance"), self.value("error_tolerance"), self.value("drift_tolerance"))
            message, values = peak_force_report(
                level, reasons, "measured", check, ids,
                f"profile deviation {100 * planned_deviation(check):.3f} %, drift {check.drift:.2e} rad", {
                    "drift": check.drift, "profile_max_deviation": check.profile_max_deviation,
                    "profile_deviation": planned_deviation(check), "samples": check.samples,
                    "check_rate": float(self.value("check_rate")),
                })
            self.measured_publisher.publish(messages.wrench_profile_to_msg(
                check.profile, trajectory_msg.header.stamp, check.profile.frame, plan_id))
            self._publish_status(PLANNED_STATUS, level, message, values)
        except Exception as exc:  # a bad message must not stop the checker
            self._publish_status(PLANNED_STATUS, DiagnosticStatus.ERROR, f"ERROR: cannot check the trajectory: {exc}", ids)

    # ------------------------------------------------------------------------------ executed motion
    def _schedule_executed(self, execution: PlanExecution) -> None:
        """Check the motion of an executed plan once it should have ended (a newer execution supersedes it:
        the controller replaced the trajectory)."""
        plan_id = execution.plan_id
        sent_ns = Time.from_msg(execution.header.stamp).nanoseconds
        duration = messages.duration_to_seconds(execution.duration)
        settle = float(self.value("settle_time"))
        window = (sent_ns - EXECUTION_LEAD_NS, sent_ns + int((duration + settle) * 1e9))
        with self._lock:
            if self._pending_executed is not None:
                self._pending_executed[0].cancel()
            delay = max((window[1] - self.get_clock().now().nanoseconds) * 1e-9, 0.01)
            timer = threading.Timer(delay, lambda: self._submit_execution_checks(plan_id, window))
            timer.daemon = True
            self._pending_executed = (timer, plan_id)
        timer.start()

    def _submit_execution_checks(self, plan_id: str, window) -> None:
        if self.value("check_executed"):
            self._checks.submit(self._check_executed, plan_id, window)
        if self.sensor_topic:
            self._sensor_checks.submit(self._check_sensor, plan_id, window)

    def _check_sensor(self, plan_id: str, window) -> None:
        """The base F/T sensor's record over ``window`` (ns) against the planned profile of ``plan_id``."""
        topic = self.sensor_topic
        ids = {"plan_id": plan_id, "wrench_topic": topic}
        try:
            self._wait_for_sensor_record(window[1])
            with self._lock:
                planned = self._planned_profiles.get(plan_id)
                samples = [s for s in self._wrenches if window[0] <= s[0] <= window[1]]
            if planned is None:
                raise InvalidRequestError(f"plan {plan_id!r} was executed but its planned profile was not received")
            if not samples:
                raise InvalidRequestError(f"no sensor message arrived on {topic} during the motion")
            expected = planned.frame or self.base_frame
            frames = {s[1] for s in samples} - {"", expected}
            if frames:
                raise InvalidRequestError(f"the sensor's frame {sorted(frames)} is not the planned profile's frame {expected!r}")
            sent_ns = window[0] + EXECUTION_LEAD_NS
            measured_t = (np.array([s[0] for s in samples], dtype=np.int64) - sent_ns) * 1e-9
            measured_force = np.array([s[2:] for s in samples], dtype=float)
            comparison = compare_sensor_wrench(planned.t, planned.force, measured_t, measured_force,
                                               max_shift=float(self.value("sensor_max_shift")))
            warn, error, rms = (float(self.value(name)) for name in
                                ("sensor_warn_tolerance", "sensor_error_tolerance", "sensor_rms_tolerance"))
            level, reasons = sensor_verdict(comparison, warn, error, rms)
            message = verdict_message(level, reasons, (
                f"measured peak base force {comparison.measured_peak_force:.4f} N vs planned "
                f"{comparison.planned_peak_force:.4f} N (relative error {100 * comparison.relative_peak_error:.3f} %), "
                f"peak error {comparison.peak_error:.4f} N, RMS error {comparison.rms_error:.4f} N, "
                f"start delay {1e3 * comparison.shift:.1f} ms, {comparison.samples} samples"
            ))
            values = {
                **ids, "planned_peak_force": comparison.planned_peak_force,
                "measured_peak_force": comparison.measured_peak_force, "relative_error": comparison.relative_peak_error,
                "peak_error": comparison.peak_error, "rms_error": comparison.rms_error, "shift": comparison.shift,
                "coverage": comparison.coverage, "samples": comparison.samples,
                "record_start": float(measured_t.min()), "record_end": float(measured_t.max()),
                "out_of_tolerance": ", ".join(reasons) or "none",
            }
            self._publish_status(SENSOR_STATUS, level, message, values)
        except Exception as exc:
            self._publish_status(SENSOR_STATUS, DiagnosticStatus.ERROR, f"ERROR: cannot check the sensor's record: {exc}", ids)

    def _wait_for_sensor_record(self, end_ns: int) -> None:
        """Return once a sensor sample stamped at or after ``end_ns`` has arrived: the record of the window
        is complete, however far the stream lags the clock (a busy simulator, queued messages). Return
        early when the stream brought nothing new for SENSOR_SILENCE s, or SENSOR_RECORD_TIMEOUT s after the call."""
        deadline = time.monotonic() + SENSOR_RECORD_TIMEOUT
        while time.monotonic() < deadline:
            with self._lock:
                latest = self._wrenches[-1][0] if self._wrenches else 0
                silent_for = time.monotonic() - self._last_wrench_arrival
            if latest >= end_ns or silent_for > SENSOR_SILENCE:
                return
            time.sleep(0.02)

    def _check_executed(self, plan_id: str, window) -> None:
        ids = {"plan_id": plan_id}
        try:
            with self._lock:
                if self._pending_executed is not None and self._pending_executed[1] == plan_id:
                    self._pending_executed = None
                plan = self._plans.get(plan_id)
                samples = [s for s in self._joint_states if window[0] <= s[0] <= window[1]]
            if plan is None or plan[1] is None:
                raise InvalidRequestError(f"plan {plan_id!r} was executed but its trajectory and profile were not received")
            trajectory, planned_peak = plan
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
            goal = messages.reorder_columns(trajectory.positions[-1:], trajectory.joint_names, self.robot.joint_names)[0]
            check = check_executed(self.robot, t, rows, self.robot.joint_names, planned_peak, goal, self.gravity(),
                                   plan=trajectory.in_joint_order(self.robot.joint_names))
            tolerance = 10.0 * float(self.value("drift_tolerance"))
            level, reasons = executed_verdict(check, self.value("executed_warn_tolerance"), self.value("executed_error_tolerance"), tolerance)
            message, values = peak_force_report(
                level, reasons, "executed", check, ids, f"final position error {check.final_position_error:.2e} rad",
                {"final_position_error": check.final_position_error, "samples": check.samples})
            stamp = Time(nanoseconds=times[0]).to_msg()
            executed = check.profile.expressed_in(self.base_placement, self.base_frame)
            self.executed_publisher.publish(messages.wrench_profile_to_msg(executed, stamp, self.base_frame, plan_id))
            self._publish_status(EXECUTED_STATUS, level, message, values)
        except Exception as exc:
            self._publish_status(EXECUTED_STATUS, DiagnosticStatus.ERROR, f"ERROR: cannot check the executed motion: {exc}", ids)

    def _publish_status(self, name: str, level: bytes, message: str, values: dict) -> None:
        status = diagnostic_status(name, self.robot.name, level, message, values)
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_publisher.publish(array)
        if level == DiagnosticStatus.OK:
            self.get_logger().info(f"{name}: {message}")
        else:
            self.get_logger().warning(f"{name}: {message}")

    def wait_for_checks(self, timeout: float = 30.0) -> None:
        """Return once every check queued so far has run (the worker runs them in order); for in-process callers."""
        self._checks.submit(lambda: None).result(timeout)
        self._sensor_checks.submit(lambda: None).result(timeout)

    def destroy_node(self):
        with self._lock:
            if self._pending_executed is not None:
                self._pending_executed[0].cancel()
        self._checks.shutdown(wait=False, cancel_futures=True)
        self._sensor_checks.shutdown(wait=False, cancel_futures=True)
        return super().destroy_node()


def main(args=None):
    return run_node("reaction_checker", ReactionChecker, args=args)


if __name__ == "__main__":
    sys.exit(main())
