"""Ruckig peer: time-synchronised jerk-limited rest-to-rest profiles stretched to a duration.

A ROS user who wants a smooth motion of a given duration from ruckig sets the kinematic limits
and scales them down until the motion takes long enough. Here the limits are
``lambda * (v0, a0, j0)`` with fixed per-joint ratios (``v0`` from the robot's velocity limits,
``a0 = accel_ratio * v0``, ``j0 = jerk_ratio * a0``) and ``lambda`` is found by bisection so
that ruckig's time-optimal duration meets the target to within a relative 1e-6 (the limits of
the last bisection step whose duration is at most the target are kept). Ruckig's own
``minimum_duration`` is not used: with it, ruckig 0.19 drops phase synchronisation.

The default ratios, ``accel_ratio = 2 / T`` and ``jerk_ratio = 20 / T`` for a duration ``T``, are
the ones kindest to the peer: the velocity limit does not bind (a bang-bang rest-to-rest move
peaks at ``v = a T / 2``) and the jerk ramps last ``T / 20``, so each joint's profile is close to
the joint's own minimum-peak-acceleration profile. Larger ratios (a binding velocity limit)
raise the peak base force (on the paper arm, ``accel_ratio = 2 /s``, ``jerk_ratio = 10 /s`` gives
about 2.6 times the default's peak).
"""

from __future__ import annotations

import time

import numpy as np
import ruckig

from peakforce_ros.compare.trajectory import PeerTrajectory, sample_times

#: Velocity limit (rad/s) used for joints whose model has no positive velocity limit.
DEFAULT_VELOCITY_LIMIT = 1.0


def _base_velocity_limits(robot) -> np.ndarray:
    v0 = robot.velocity_limits  # inf where the URDF gives none
    return np.where(np.isfinite(v0), v0, DEFAULT_VELOCITY_LIMIT)


def _calculate(q_start, q_goal, v, a, j, synchronization):
    dof = len(q_start)
    inp = ruckig.InputParameter(dof)
    inp.current_position = list(q_start)
    inp.current_velocity = [0.0] * dof
    inp.current_acceleration = [0.0] * dof
    inp.target_position = list(q_goal)
    inp.target_velocity = [0.0] * dof
    inp.target_acceleration = [0.0] * dof
    inp.max_velocity = list(v)
    inp.max_acceleration = list(a)
    inp.max_jerk = list(j)
    inp.synchronization = synchronization
    trajectory = ruckig.Trajectory(dof)
    result = ruckig.Ruckig(dof).calculate(inp, trajectory)
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise RuntimeError(f"ruckig could not compute the profile: {result}")
    return trajectory


def ruckig_trajectory(
    robot,
    q_start,
    q_goal,
    duration,
    sample_rate_hz=100.0,
    accel_ratio=None,
    jerk_ratio=None,
    synchronization="time",
    rel_tol=1e-6,
    max_steps=200,
) -> PeerTrajectory:
    """Ruckig rest-to-rest motion from ``q_start`` to ``q_goal`` taking ``duration`` seconds.

    ``accel_ratio`` (1/s, default ``2 / duration``) and ``jerk_ratio`` (1/s, default
    ``20 / duration``) fix the ratios ``a0 / v0`` and ``j0 / a0`` of the limits; one scale factor on
    all three is bisected (geometrically) until the time-optimal duration is within
    ``rel_tol * duration`` of the target. ``synchronization``: ``"time"`` (ruckig's default: every
    joint ends together, each on its own profile) or ``"phase"`` (all joints on one profile: a
    straight line in joint space). Samples at ``sample_rate_hz``.
    """
    started = time.perf_counter()
    q_start = np.asarray(q_start, dtype=np.float64)
    q_goal = np.asarray(q_goal, dtype=np.float64)
    if not np.isfinite(duration) or duration <= 0.0:
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    modes = {"time": ruckig.Synchronization.Time, "phase": ruckig.Synchronization.Phase}
    if synchronization not in modes:
        raise ValueError(f"synchronization must be 'time' or 'phase', got {synchronization!r}")
    sync = modes[synchronization]
    accel_ratio = 2.0 / duration if accel_ratio is None else float(accel_ratio)
    jerk_ratio = 20.0 / duration if jerk_ratio is None else float(jerk_ratio)
    v0 = _base_velocity_limits(robot)
    a0 = accel_ratio * v0
    j0 = jerk_ratio * a0

    def optimal_duration(scale):
        return _calculate(q_start, q_goal, scale * v0, scale * a0, scale * j0, sync).duration

    # Bracket: lo too slow (duration > target), hi fast enough (duration <= target).
    lo, hi = 1.0, 1.0
    steps = 0
    while optimal_duration(hi) > duration:
        hi *= 2.0
        steps += 1
    while optimal_duration(lo) <= duration:
        lo *= 0.5
        steps += 1
        if lo < 1e-12:
            raise RuntimeError("ruckig duration does not grow as its limits shrink")
    while steps < max_steps:
        mid = np.sqrt(lo * hi)
        steps += 1
        if optimal_duration(mid) > duration:
            lo = mid
        else:
            hi = mid
        if duration - optimal_duration(hi) <= rel_tol * duration:
            break
    trajectory = _calculate(q_start, q_goal, hi * v0, hi * a0, hi * j0, sync)
    t = sample_times(trajectory.duration, sample_rate_hz)
    states = [trajectory.at_time(float(ti)) for ti in t]
    positions = np.array([s[0] for s in states])
    velocities = np.array([s[1] for s in states])
    accelerations = np.array([s[2] for s in states])
    planning_time = time.perf_counter() - started
    return PeerTrajectory(
        t=t,
        positions=positions,
        velocities=velocities,
        accelerations=accelerations,
        planning_time_s=planning_time,
        info={
            "limit_scale": float(hi),
            "bisection_steps": steps,
            "accel_ratio": accel_ratio,
            "jerk_ratio": jerk_ratio,
            "synchronization": synchronization,
        },
    )
