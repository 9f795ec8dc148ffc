"""One yardstick for every method: base force and collisions of the motion the arm executes.

The arm's joint trajectory controller interpolates the published samples with quintic
polynomials; :func:`measure` resamples each method's samples the same way and computes the
base wrench by RNEA on every sample (the robot layer's :func:`interpolated_base_wrench`, 1 kHz
by default, the function the checker node and the figures use too) and checks every sample for collision with the boxes (coal, through the
robot layer's :class:`CollisionChecker`). The same code measures the project's planner and
every peer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from peakforce_ros.robot import CollisionChecker, base_wrench, interpolated_base_wrench
from peakforce_ros.robot.obstacles import validate_boxes

#: Rate (Hz) of the resampled motion on which force and collisions are measured.
YARDSTICK_RATE_HZ = 1000.0


@dataclass(frozen=True)
class Measurement:
    """What the yardstick found on one motion.

    ``peak_base_force`` (N): ``max_t |F_base(t)|`` over the resampled motion, with the given
    gravity (base frame). ``peak_time`` (s) where it occurs. ``collision_free``: no resampled
    configuration within ``margin`` of a box (True when there are no boxes);
    ``first_collision_time`` (s) or None. ``duration`` (s) of the motion; ``samples`` checked.
    ``start_error`` / ``goal_error``: max joint deviation (rad) from the requested start and goal;
    ``end_speed``: largest joint speed (rad/s) at either end. ``peak_at_samples`` (N): the peak by
    RNEA on the method's own samples, without resampling (what a planner reporting its samples
    would claim; the difference to ``peak_base_force`` is what the controller's interpolation adds).
    ``speed_over_limit``: the largest ``|qd_j| / v_max_j`` over the resampled motion and the joints
    with a positive velocity limit in the model (nan if none has one); above 1 the motion breaks
    the robot's velocity limits, which no method here is asked to respect.
    """

    peak_base_force: float
    peak_time: float
    collision_free: bool
    first_collision_time: float | None
    duration: float
    samples: int
    start_error: float
    goal_error: float
    end_speed: float
    peak_at_samples: float
    speed_over_limit: float


def measure(robot, trajectory, q_start, q_goal, gravity=(0.0, 0.0, 0.0), boxes=(), margin=0.0,
            rate_hz=YARDSTICK_RATE_HZ) -> Measurement:
    """Measure one motion (``trajectory`` with ``t``, ``positions``, ``velocities``, ``accelerations``).

    ``gravity`` (3,) m/s^2 in the base frame; ``boxes`` obstacle boxes (base frame); ``margin`` (m)
    the clearance that counts as contact (0: touching).
    """
    resampled, wrench = interpolated_base_wrench(robot, trajectory, rate_hz, gravity)
    t, q, qd = resampled.t, resampled.positions, resampled.velocities
    at_samples = base_wrench(robot, trajectory.t, trajectory.positions, trajectory.velocities,
                             trajectory.accelerations, gravity)
    norms = wrench.force_norm
    peak_index = int(np.argmax(norms))
    first = -1
    boxes = validate_boxes(boxes, robot)
    if boxes:
        first = CollisionChecker(robot, boxes, margin).first_collision(q)
    q_start = np.asarray(q_start, dtype=float)
    q_goal = np.asarray(q_goal, dtype=float)
    limits = robot.velocity_limits  # inf where the URDF gives none
    limited = np.isfinite(limits)
    speed_over_limit = float(np.max(np.abs(qd[:, limited]) / limits[limited])) if limited.any() else float("nan")
    return Measurement(
        peak_base_force=float(norms[peak_index]),
        peak_time=float(t[peak_index]),
        collision_free=first < 0,
        first_collision_time=None if first < 0 else float(t[first]),
        duration=float(t[-1] - t[0]),
        samples=len(t),
        start_error=float(np.max(np.abs(q[0] - q_start))),
        goal_error=float(np.max(np.abs(q[-1] - q_goal))),
        end_speed=float(max(np.max(np.abs(qd[0])), np.max(np.abs(qd[-1])))),
        peak_at_samples=at_samples.peak_force,
        speed_over_limit=speed_over_limit,
    )
