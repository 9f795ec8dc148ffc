"""The base force and the joint limits along a fixed joint path, in the path's speed and acceleration.

Along a path ``q(s)`` moved with path speed ``sd`` and path acceleration ``sdd``, the CM
acceleration is ``J_cm q' sdd + (J_cm q'' + Jdot_cm q') sd^2``, so the force ``m (a_cm - g)``
(the negative of the force on the base; its norm is the same) is affine in ``(sdd, sd^2)``:
``A(s) sdd + B(s) sd^2 + C``. Joint velocities are ``q' sd`` and joint accelerations
``q' sdd + q'' sd^2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

#: A joint speed bound (rad/s or m/s) for joints without a velocity limit: it conditions TOPP-RA
#: (without any bound on the path speed its seidel solver reports "not controllable" on paths
#: whose CM barely moves over a stretch) and must never bind.
CONDITIONING_SPEED = 1e3
#: Velocity and acceleration limits are imposed on the timing scaled by this factor; the averaged
#: output is checked against the unscaled limits (and re-timed with a smaller factor if needed).
LIMIT_SAFETY = 0.995
#: The acceleration bound (rad/s^2) imposed on joints without an acceleration limit when others have one.
UNLIMITED_ACCELERATION = 1e12


@dataclass(frozen=True)
class PathForce:
    """``A`` (N+1, 3) N s^2, ``B`` (N+1, 3) N s^2 and ``C`` (3,) N of ``m (a_cm - g) = A sdd + B sd^2 + C``
    at the ``grid`` (N+1,) points of the path parameter (base frame)."""

    grid: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray


def path_force(robot, path, grid, gravity) -> PathForce:
    """The affine base-force coefficients of ``path`` (a toppra geometric path) at ``grid`` (N+1,):
    one Pinocchio CM pass per point (``q, q', q''``) gives ``J_cm q'`` and ``J_cm q'' + Jdot_cm q'``."""
    model = robot.model
    data = model.createData()
    mass = float(robot.total_mass)
    grid = np.asarray(grid, dtype=float)
    q, dq, ddq = path(grid), path(grid, 1), path(grid, 2)
    A = np.empty((len(grid), 3))
    B = np.empty((len(grid), 3))
    centre_of_mass = pin.centerOfMass
    velocity, acceleration = data.vcom[0], data.acom[0]  # views of the CM's rates, updated in place by each call
    for k, (q_k, dq_k, ddq_k) in enumerate(zip(q, dq, ddq)):
        centre_of_mass(model, data, q_k, dq_k, ddq_k, False)
        A[k] = velocity
        B[k] = acceleration
    gravity = np.asarray(gravity, dtype=float).reshape(3)
    return PathForce(grid, mass * A, mass * B, -mass * gravity)


def squared_speed_bound(path, grid, velocity_bound) -> np.ndarray:
    """The largest ``sd^2`` (N+1,) at ``grid`` that keeps every joint within ``velocity_bound`` (nq,)
    rad/s (finite): ``min_j (v_j / |q'_j|)^2`` (inf where the path does not move any joint)."""
    dq = np.abs(path(np.asarray(grid, dtype=float), 1))
    with np.errstate(divide="ignore"):
        ratio = np.where(dq > 0.0, np.asarray(velocity_bound, dtype=float)[None, :] / np.maximum(dq, 1e-300), np.inf)
    return np.min(ratio, axis=1) ** 2


def imposed_joint_bounds(limits, velocity_scale=LIMIT_SAFETY, acceleration_scale=LIMIT_SAFETY):
    """The joint velocity bounds (nq,) rad/s and acceleration bounds (nq,) rad/s^2 (None without
    acceleration limits) that a timing is given: ``limits`` (:class:`.joint_limits.JointLimits`)
    scaled, :data:`CONDITIONING_SPEED` for joints without a velocity limit."""
    velocity = np.where(np.isfinite(limits.velocity), limits.velocity * velocity_scale, CONDITIONING_SPEED)
    if not limits.has_acceleration_limits:
        return velocity, None
    acceleration = np.where(np.isfinite(limits.acceleration), limits.acceleration * acceleration_scale,
                            UNLIMITED_ACCELERATION)
    return velocity, acceleration
