"""Min-jerk peer: quintic rest-to-rest joint interpolation over a given duration."""

from __future__ import annotations

import time

import numpy as np

from peakforce_ros.compare.trajectory import PeerTrajectory, sample_times


def min_jerk_trajectory(robot, q_start, q_goal, duration, sample_rate_hz=100.0) -> PeerTrajectory:
    """Quintic rest-to-rest motion ``q(t) = q_start + (q_goal - q_start) s(t / duration)``.

    ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``: zero velocity and acceleration at both ends,
    every joint on the straight joint-space line, all joints in step. ``robot`` is only used for
    its joint count; ``duration`` in seconds; samples at ``sample_rate_hz`` (both ends included).
    """
    started = time.perf_counter()
    q_start = np.asarray(q_start, dtype=np.float64)
    q_goal = np.asarray(q_goal, dtype=np.float64)
    nq = robot.model.nq
    if q_start.shape != (nq,) or q_goal.shape != (nq,):
        raise ValueError(
            f"q_start and q_goal must have {nq} entries, got {q_start.shape} and {q_goal.shape}"
        )
    t = sample_times(duration, sample_rate_hz)
    tau = t / duration
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    ds = tau**2 * (30.0 - 60.0 * tau + 30.0 * tau**2) / duration
    dds = tau * (60.0 - 180.0 * tau + 120.0 * tau**2) / duration**2
    dq = q_goal - q_start
    return PeerTrajectory(
        t=t,
        positions=q_start + np.outer(s, dq),
        velocities=np.outer(ds, dq),
        accelerations=np.outer(dds, dq),
        planning_time_s=time.perf_counter() - started,
    )
