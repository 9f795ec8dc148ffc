"""The wrench an arm exerts on its base, by inverse dynamics (Pinocchio: the rate of change of the arm's momentum).

Sign convention: ``force`` and ``torque`` are what the arm exerts ON the base (the reaction the
base must resist), in the base frame, torque about the base-frame origin. It is the negative of
the spatial force that the base transmits to the arm through the root joints. With gravity
``g`` (m/s^2, base frame) the force is ``F = -m (a_cm - g)``; with zero gravity ``F = -m a_cm``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from peakforce_ros.robot.interpolation import JointTrajectorySamples, quintic_resample


@dataclass(frozen=True)
class WrenchProfile:
    """Samples of the base wrench: ``t`` (N,) s, ``force`` (N, 3) N, ``torque`` (N, 3) N m, ``frame``."""

    t: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    frame: str

    @property
    def force_norm(self) -> np.ndarray:
        return np.linalg.norm(self.force, axis=1)

    @property
    def torque_norm(self) -> np.ndarray:
        return np.linalg.norm(self.torque, axis=1)

    @property
    def peak_force(self) -> float:
        """Largest force magnitude over the samples (N)."""
        return float(self.force_norm.max()) if len(self.t) else 0.0

    @property
    def peak_torque(self) -> float:
        """Largest torque magnitude over the samples (N m)."""
        return float(self.torque_norm.max()) if len(self.t) else 0.0

    def expressed_in(self, placement, frame: str) -> "WrenchProfile":
        """This profile (root frame, torque about the root origin) in ``frame``, whose pose in the root
        frame is ``placement`` (pin.SE3): force rotated into it, torque taken about its origin."""
        rotation = np.asarray(placement.rotation)
        origin = np.asarray(placement.translation)
        force = self.force @ rotation
        torque = (self.torque - np.cross(origin, self.force)) @ rotation
        return WrenchProfile(self.t, force, torque, frame)


def base_wrench(robot, t, q, qd, qdd, gravity=(0.0, 0.0, 0.0)) -> WrenchProfile:
    """Wrench the arm exerts on its base at each sample (q, qd, qdd: rad, rad/s, rad/s^2).

    ``t`` (N,), ``q``/``qd``/``qdd`` (N, nq) in ``robot.joint_names`` order, ``gravity`` (3,) m/s^2
    in the base frame. Returns a :class:`WrenchProfile` in ``robot.base_frame``.

    The base carries every moving body through the root joints, so the sum of the spatial forces
    that RNEA finds in the root joints is the rate of change of the arm's momentum: Pinocchio's
    centroidal momentum rate ``dh_G`` (about the CM; one call per sample), moved to the base
    origin (``torque += c x dh_lin``), and negated for the reaction on the base.
    """
    model = robot.model
    data = model.createData()
    t = np.asarray(t, dtype=float).reshape(-1)
    q = np.atleast_2d(np.asarray(q, dtype=float))
    qd = np.atleast_2d(np.asarray(qd, dtype=float))
    qdd = np.atleast_2d(np.asarray(qdd, dtype=float))
    gravity = np.asarray(gravity, dtype=float).reshape(3)
    n = len(t)
    if not len(q) == len(qd) == len(qdd) == n:
        raise ValueError(f"base_wrench needs one q, qd and qdd row per time, got {n} times and "
                         f"{len(q)}, {len(qd)}, {len(qdd)} rows")
    momentum_rate = np.empty((n, 6))  # linear, angular (about the CM), base frame
    com = np.empty((n, 3))
    centroidal_rate = pin.computeCentroidalMomentumTimeVariation
    center = data.com[0]  # a view of the arm's CM, updated in place by each call
    for k, (q_k, qd_k, qdd_k) in enumerate(zip(q, qd, qdd)):
        momentum_rate[k] = centroidal_rate(model, data, q_k, qd_k, qdd_k).vector
        com[k] = center
    linear = momentum_rate[:, :3]
    force = -linear
    torque = -(momentum_rate[:, 3:] + np.cross(com, linear))
    if np.any(gravity != 0.0):
        # The model's gravity is zero; a uniform field adds m g at the CM.
        weight = robot.total_mass * gravity
        force += weight
        torque += np.cross(com, weight)
    return WrenchProfile(t, force, torque, robot.base_frame)


def base_force_norms(robot, q, qd, qdd, gravity=(0.0, 0.0, 0.0), data=None) -> np.ndarray:
    """|F| (N) of the force the arm exerts on its base at each sample (q, qd, qdd: (N, nq) rad, rad/s,
    rad/s^2, ``gravity`` (3,) m/s^2 base frame): the magnitude of :func:`base_wrench`'s force alone, for
    searches that evaluate it at many points (no torque, no profile). ``data``: a pin.Data of the model
    to reuse (default: a new one)."""
    model = robot.model
    data = model.createData() if data is None else data
    centroidal_rate = pin.computeCentroidalMomentumTimeVariation
    linear = np.empty((len(q), 3))
    rate = data.dhg.linear  # a view of the momentum rate's linear part, updated in place by each call
    for k, (q_k, qd_k, qdd_k) in enumerate(zip(q, qd, qdd)):
        centroidal_rate(model, data, q_k, qd_k, qdd_k)
        linear[k] = rate
    gravity = np.asarray(gravity, dtype=float).reshape(3)
    if np.any(gravity != 0.0):
        linear = linear - robot.total_mass * gravity
    return np.linalg.norm(linear, axis=1)


def interpolated_base_wrench(robot, trajectory, rate_hz: float, gravity=(0.0, 0.0, 0.0)):
    """The wrench on the base of the motion a joint trajectory controller executes.

    ``trajectory`` (``t``, ``positions``, ``velocities``, ``accelerations``; ``robot.joint_names``
    order) is resampled at ``rate_hz`` with the controller's quintic interpolation
    (:func:`~peakforce_ros.robot.interpolation.quintic_resample`), then RNEA runs on every
    sample (:func:`base_wrench`, ``gravity`` (3,) m/s^2 base frame). A trajectory of fewer than
    two samples is used as it is. Returns ``(resampled JointTrajectorySamples, WrenchProfile)``.
    """
    arrays = (trajectory.t, trajectory.positions, trajectory.velocities, trajectory.accelerations)
    resampled = JointTrajectorySamples(*(quintic_resample(*arrays, rate_hz) if len(trajectory.t) >= 2 else arrays))
    profile = base_wrench(robot, resampled.t, resampled.positions, resampled.velocities, resampled.accelerations, gravity)
    return resampled, profile
