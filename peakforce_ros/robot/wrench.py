"""The wrench an arm exerts on its base, by inverse dynamics (Pinocchio RNEA).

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
    """Wrench the arm exerts on its base at each sample (RNEA on q, qd, qdd: rad, rad/s, rad/s^2).

    ``t`` (N,), ``q``/``qd``/``qdd`` (N, nq) in ``robot.joint_names`` order, ``gravity`` (3,) m/s^2
    in the base frame. Returns a :class:`WrenchProfile` in ``robot.base_frame``.
    """
    model = robot.model
    data = model.createData()
    t = np.asarray(t, dtype=float).reshape(-1)
    q = np.atleast_2d(np.asarray(q, dtype=float))
    qd = np.atleast_2d(np.asarray(qd, dtype=float))
    qdd = np.atleast_2d(np.asarray(qdd, dtype=float))
    gravity = np.asarray(gravity, dtype=float).reshape(3)
    with_gravity = bool(np.any(gravity != 0.0))
    n = len(t)
    mass = robot.total_mass
    roots = list(robot.root_joints)
    # per sample only RNEA and a copy of each root joint's spatial force (local frame) and placement;
    # the change to the base frame and the sum over roots are done on all samples at once
    local = np.empty((len(roots), n, 6))
    rotation = np.empty((len(roots), n, 3, 3))
    translation = np.empty((len(roots), n, 3))
    com = np.empty((n, 3)) if with_gravity else None
    rnea = pin.rnea
    for k in range(n):
        rnea(model, data, q[k], qd[k], qdd[k])
        for r, j in enumerate(roots):
            local[r, k] = data.f[j].vector
            placement = data.liMi[j]
            rotation[r, k] = placement.rotation
            translation[r, k] = placement.translation
        if with_gravity:
            com[k] = pin.centerOfMass(model, data, q[k], False)
    linear = np.einsum("rkij,rkj->rki", rotation, local[..., :3])
    angular = np.einsum("rkij,rkj->rki", rotation, local[..., 3:]) + np.cross(translation, linear)
    force = -linear.sum(axis=0)
    torque = -angular.sum(axis=0)
    if with_gravity:
        # The model's gravity is zero; a uniform field adds m g at the CM.
        force += mass * gravity
        torque += np.cross(com, mass * gravity)
    return WrenchProfile(t, force, torque, robot.base_frame)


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
