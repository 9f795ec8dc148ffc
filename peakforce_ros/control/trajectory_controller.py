"""A joint trajectory controller's semantics, without ROS: what ros2_controllers' JointTrajectoryController
does with a trajectory it receives, so that the fake arm, the MuJoCo arm and the planner agree on it.

- A trajectory starts at its start time (the receipt time for a zero stamp), and each segment is
  the quintic through the points' positions, velocities and accelerations.
- A new trajectory replaces the running one at once.
- A trajectory whose first point is farther than ``start_tolerance`` (rad or m, per joint) from the
  current state is refused (:class:`~peakforce_ros.errors.StartNotCurrentError`) and nothing
  moves: the controller never jumps.
- A trajectory whose first point lies ahead (``time_from_start`` > 0) is joined from the state the
  controller commands at its start, as ros2_control's JTC does with the state before a trajectory: the
  quintic from that state (positions, velocities, accelerations) to the first point. It needs no start
  tolerance, so it is accepted whenever it arrives.
- Joints the trajectory does not name hold their position; after the last point every joint holds.

:func:`stopping_trajectory` is the trajectory that brings a moving arm to rest where it is, on a
bounded deceleration; :func:`joining_stop` is its rest point alone, what a cancel sends (stamp zero): it
is joined from wherever the arm is when it arrives, however late.
Times in seconds on any one clock; positions in rad or m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from peakforce_ros.errors import InvalidRequestError, StartNotCurrentError

#: Default start tolerance (rad or m): largest distance of a trajectory's first point from the current state.
DEFAULT_START_TOLERANCE = 0.01
#: Default deceleration of a stop (rad/s^2 or m/s^2), the bound on its peak (see _STOP_DURATION_FACTOR).
DEFAULT_STOP_DECELERATION = 2.0
#: The stop's duration over max|v| / deceleration. Its quintic from (q, v, 0) to (q + v T / 2, 0, 0) has the
#: velocity v (1 - 3 tau^2 + 2 tau^3), tau = t / T (the quintic and quartic terms vanish), whose deceleration
#: peaks at 3/2 v / T: sent on time, the stop decelerates at 0.8 of the asked one. The margin is for a stop
#: that the controller joins late (:func:`joining_stop`): the same rest point from farther along, in the same time.
_STOP_DURATION_FACTOR = 15.0 / 8.0


@dataclass(frozen=True)
class TrajectoryArrays:
    """A joint trajectory as arrays: ``t`` (N,) s from its start, ``positions`` / ``velocities`` /
    ``accelerations`` (N, len(joint_names)) in rad, rad/s, rad/s^2, columns in ``joint_names`` order."""

    joint_names: list
    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0


@dataclass(frozen=True)
class ControllerState:
    """The commanded state of every controller joint (rad, rad/s, rad/s^2); ``moving`` while a trajectory runs."""

    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    moving: bool


class _Running:
    """An accepted trajectory: piecewise quintics in the controller's columns, from ``start_time``."""

    def __init__(self, trajectory, columns, start_time: float, hold: np.ndarray, previous=None, joined=None):
        self.columns = columns
        self.previous = previous  # the trajectory that runs until start_time
        self.start_time = float(start_time)
        self.hold = hold.copy()
        t = np.asarray(trajectory.t, dtype=float)
        positions = np.asarray(trajectory.positions, dtype=float)
        velocities = np.asarray(trajectory.velocities, dtype=float)
        accelerations = np.asarray(trajectory.accelerations, dtype=float)
        if joined is not None and t[0] > 0.0:  # the commanded state at the start is the point before the first
            t = np.concatenate([[0.0], t])
            positions, velocities, accelerations = (np.vstack([np.asarray(state, dtype=float)[None, :], values])
                                                    for state, values in zip(joined, (positions, velocities, accelerations)))
        self.duration = float(t[-1])
        self.first = positions[0]
        self.last = positions[-1]
        self.last_velocity = velocities[-1]
        self.t0 = float(t[0])
        self.curve = None
        if len(t) >= 2:
            # imported here: a process that only converts trajectory messages (a ROS client) need not load scipy
            from scipy.interpolate import BPoly

            knots = np.stack([positions, velocities, accelerations], axis=1)
            self.curve = BPoly.from_derivatives(t, knots)

    def sample(self, now: float):
        """(positions, velocities, accelerations, finished) of the trajectory's joints at ``now``."""
        t = now - self.start_time
        zeros = np.zeros_like(self.first)
        if self.curve is None or t < self.t0:
            return self.first, zeros, zeros, self.curve is None and t >= self.duration
        if t >= self.duration:
            return self.last, zeros, zeros, True
        return self.curve(t), self.curve(t, 1), self.curve(t, 2), False


class TrajectoryController:
    """The JointTrajectoryController semantics for the joints ``joint_names``, starting at rest at ``positions``."""

    def __init__(self, joint_names, positions, start_tolerance: float = DEFAULT_START_TOLERANCE):
        self.joint_names = list(joint_names)
        positions = np.asarray(positions, dtype=float).reshape(-1)
        if len(positions) != len(self.joint_names):
            raise InvalidRequestError(
                f"{len(positions)} initial positions for {len(self.joint_names)} joints {self.joint_names}"
            )
        if not start_tolerance >= 0.0:
            raise InvalidRequestError(f"start_tolerance must be >= 0, got {start_tolerance!r}")
        self.start_tolerance = float(start_tolerance)
        self._hold = positions.copy()
        self._running: _Running | None = None

    def _commanded(self, at: float):
        """(positions, velocities, accelerations, finished) at time ``at`` without changing anything: before
        its start a trajectory lets the one it replaced run on; after its end its last point is held."""
        positions = self._hold.copy()
        velocities = np.zeros_like(positions)
        accelerations = np.zeros_like(positions)
        running = self._running
        finished = True
        if running is not None and at < running.start_time and running.previous is not None:
            running = running.previous
        if running is not None:
            q, qd, qdd, finished = running.sample(at)
            positions[running.columns] = q
            velocities[running.columns] = qd
            accelerations[running.columns] = qdd
        return positions, velocities, accelerations, finished

    def state(self, now: float) -> ControllerState:
        """The commanded state at ``now`` (s); a finished trajectory leaves its last point held."""
        positions, velocities, accelerations, finished = self._commanded(now)
        running = self._running
        if running is not None and finished and now >= running.start_time:
            self._hold = positions.copy()
            self._running = None
            running = None
        moving = running is not None and (now >= running.start_time or running.previous is not None)
        return ControllerState(positions, velocities, accelerations, moving)

    def start_error(self, trajectory, now: float, start_time: float | None = None) -> str | None:
        """Why ``trajectory``, received at ``now`` to start at ``start_time`` (default ``now``), would be refused
        (a sentence naming the joint and distance), or None. Its first point is compared with the state the
        arm is commanded to be in when the trajectory starts."""
        unknown = [name for name in trajectory.joint_names if name not in self.joint_names]
        if unknown:
            return f"trajectory joints {unknown} are not joints of this controller {self.joint_names}"
        if len(trajectory.t) == 0:
            return "the trajectory has no points"
        if float(trajectory.t[0]) > 0.0:
            return None  # joined from the commanded state: nothing to jump
        start = now if start_time is None else max(float(start_time), now)
        current = self._commanded(start)[0]
        columns = [self.joint_names.index(name) for name in trajectory.joint_names]
        offsets = np.abs(np.asarray(trajectory.positions[0], dtype=float) - current[columns])
        worst = int(np.argmax(offsets))
        if offsets[worst] > self.start_tolerance:
            return (
                f"the trajectory's first point is {offsets[worst]:.4g} away from the current state at joint "
                f"{trajectory.joint_names[worst]!r} ({float(trajectory.positions[0][worst]):.6g} vs "
                f"{float(current[columns[worst]]):.6g}), more than start_tolerance {self.start_tolerance:g}"
            )
        return None

    def accept(self, trajectory, now: float, start_time: float | None = None) -> None:
        """Replace whatever runs by ``trajectory`` (a :class:`TrajectoryArrays`-like object) from
        ``start_time`` (default and anything earlier: ``now``, start on receipt); until a later start the
        running trajectory goes on.

        Raises StartNotCurrentError (nothing changes, the arm keeps its motion) when the first point
        is farther than ``start_tolerance`` from the state commanded at the start, or names unknown joints.
        """
        reason = self.start_error(trajectory, now, start_time)
        if reason is not None:
            raise StartNotCurrentError(reason)
        self.state(now)  # retire a finished trajectory
        start = now if start_time is None else max(float(start_time), now)
        columns = [self.joint_names.index(name) for name in trajectory.joint_names]
        hold, velocities, accelerations, _ = self._commanded(start)
        previous = self._running if start > now else None
        if previous is not None:
            previous.previous = None  # at most one trajectory waits behind another
        joined = (hold[columns], velocities[columns], accelerations[columns])
        self._running = _Running(trajectory, columns, start, hold, previous, joined)
        if previous is None:
            self._hold = hold

    @property
    def running(self) -> bool:
        return self._running is not None


def stopping_trajectory(joint_names, positions, velocities, deceleration: float = DEFAULT_STOP_DECELERATION) -> TrajectoryArrays:
    """The trajectory that stops joints moving at ``velocities`` from ``positions``, with every joint's
    deceleration at most ``deceleration`` (rad/s^2 or m/s^2), all joints coming to rest together.

    Each joint follows the quintic from (q, v, 0) to (q + v T / 2, 0, 0), whose velocity falls
    smoothly from v to 0 (``v (1 - 3 tau^2 + 2 tau^3)``, tau = t / T); T = 15/8 max|v| / deceleration,
    so the fastest joint decelerates at most 0.8 ``deceleration`` (at mid-stop), leaving room for a stop
    joined late (:func:`joining_stop`). At rest it is the single point ``positions``.
    """
    if not deceleration > 0.0:
        raise InvalidRequestError(f"deceleration must be > 0, got {deceleration!r}")
    q = np.asarray(positions, dtype=float).reshape(-1)
    v = np.asarray(velocities, dtype=float).reshape(-1)
    if len(v) == 0:
        v = np.zeros_like(q)
    if len(v) != len(q) or len(q) != len(joint_names):
        raise InvalidRequestError(f"{len(joint_names)} joints, {len(q)} positions, {len(v)} velocities")
    speed = float(np.max(np.abs(v))) if len(v) else 0.0
    zeros = np.zeros_like(q)
    if speed == 0.0:
        return TrajectoryArrays(list(joint_names), np.zeros(1), q[None, :], zeros[None, :], zeros[None, :])
    duration = _STOP_DURATION_FACTOR * speed / deceleration
    return TrajectoryArrays(
        list(joint_names), np.array([0.0, duration]), np.vstack([q, q + 0.5 * v * duration]),
        np.vstack([v, zeros]), np.vstack([zeros, zeros]),
    )


def joining_stop(joint_names, positions, velocities, deceleration: float = DEFAULT_STOP_DECELERATION) -> TrajectoryArrays:
    """The stop of a moving arm as a controller that joins a trajectory from its own state takes it: only the
    rest point of :func:`stopping_trajectory` from ``positions`` / ``velocities`` (the state the arm is
    commanded to have when the stop is sent), at that stop's duration. Sent with stamp zero, it is joined
    from whatever state the controller commands on receipt (position, velocity and acceleration go on
    without a step) and needs no start tolerance, so a stop that arrives late is taken all the same; the
    later it arrives, the shorter its way to the rest point, which it still reaches in the same time.
    At rest it is the single point ``positions`` at time 0."""
    stop = stopping_trajectory(joint_names, positions, velocities, deceleration)
    if len(stop.t) == 1:
        return stop
    return TrajectoryArrays(stop.joint_names, stop.t[1:], stop.positions[1:], stop.velocities[1:], stop.accelerations[1:])


def time_along(trajectory, positions, expected: float, window: float = 0.25) -> float:
    """The time (s from the trajectory's start) at which ``trajectory`` passes ``positions`` (rad or m,
    its joint order), searched within ``window`` s of ``expected``: how far a controller has come along
    a trajectory, from one measured state. The nearest sample is refined along its velocity; where
    the motion is too slow to tell (near rest) ``expected`` is returned.
    """
    t = np.asarray(trajectory.t, dtype=float)
    q = np.asarray(trajectory.positions, dtype=float)
    qd = np.asarray(trajectory.velocities, dtype=float)
    measured = np.asarray(positions, dtype=float).reshape(-1)
    near = np.flatnonzero(np.abs(t - expected) <= window)
    if len(near) == 0:
        return float(expected)
    k = int(near[np.argmin(np.linalg.norm(q[near] - measured, axis=1))])
    speed2 = float(qd[k] @ qd[k])
    if speed2 < 1e-8:
        return float(expected)
    step = float(np.max(np.diff(t))) if len(t) > 1 else 0.0
    shift = float((measured - q[k]) @ qd[k]) / speed2
    return float(t[k] + np.clip(shift, -step, step))
