"""An effort-controlled arm in MuJoCo: one control step at a time, and what the base feels.

:class:`SimulatedArm` steps the model of :mod:`.model` at its timestep (1 ms by default). Each
:meth:`SimulatedArm.step` takes the reference (q, qd, qdd at the current time) and applies joint
efforts from an :class:`EffortController`:

- ``computed_torque``: ``tau = M_aa (qdd_ref + kp e + kd de) + bias_a - passive_a`` (``kp`` in 1/s^2,
  ``kd`` in 1/s; ``M_aa`` is the arm block of the mass matrix, so a moving base's coupling is left to
  the feedback);
- ``pd_feedforward``: ``tau = M_aa qdd_ref + bias_a - passive_a + kp e + kd de`` (``kp`` in N m/rad,
  ``kd`` in N m s/rad).

The step is ``mj_step1``, the controller, ``mj_step2``. MuJoCo computes the force/torque sensors
inside ``mj_step2`` before it integrates, so after a step the readings, the kinematics used to
express them and the base state all belong to the same instant: the time at the start of the step
(:attr:`BaseSamples.t`). Reading them later (``mj_rnePostConstraint`` after ``mj_step2``)
would mix the new velocities with the old positions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from peakforce_ros.errors import InvalidRequestError
from peakforce_ros.sim.model import DEFAULT_TIMESTEP, BaseMount, build_mujoco_arm

CONTROLLER_KINDS = ("computed_torque", "pd_feedforward")


@dataclass(frozen=True)
class EffortController:
    """Joint effort law (see the module docstring): ``kind``, ``kp``, ``kd`` (scalars or per joint)."""

    kind: str = "computed_torque"
    kp: float | tuple = 400.0
    kd: float | tuple = 40.0

    def validated(self, nq: int) -> "EffortController":
        if self.kind not in CONTROLLER_KINDS:
            raise InvalidRequestError(f"controller must be one of {CONTROLLER_KINDS}, got {self.kind!r}")
        for name, value in (("kp", self.kp), ("kd", self.kd)):
            array = np.asarray(value, dtype=float).reshape(-1)
            if array.size not in (1, nq) or not np.all(np.isfinite(array)) or np.any(array < 0.0):
                raise InvalidRequestError(f"controller gain {name} needs 1 or {nq} finite values >= 0, got {value!r}")
        return self


@dataclass(frozen=True)
class ForceTorqueSensor:
    """The F/T sensor's imperfections: ``force_noise`` (N) and ``torque_noise`` (N m) standard
    deviations of white Gaussian noise per axis, ``bias`` (6,) constant offset (N, N m) in the
    base frame, ``seed`` of the noise."""

    force_noise: float = 0.0
    torque_noise: float = 0.0
    bias: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    seed: int = 0

    def validated(self) -> "ForceTorqueSensor":
        bias = np.asarray(self.bias, dtype=float).reshape(-1)
        if bias.size != 6 or not np.all(np.isfinite(bias)):
            raise InvalidRequestError(f"sensor bias needs 6 finite values (N, N m), got {list(self.bias)}")
        for name, value in (("force_noise", self.force_noise), ("torque_noise", self.torque_noise)):
            if not (math.isfinite(float(value)) and float(value) >= 0.0):
                raise InvalidRequestError(f"sensor {name} must be finite and >= 0, got {value!r}")
        return self


@dataclass(frozen=True)
class BaseSamples:
    """What the base felt at the times ``t`` (N,) s (simulation time); arrays with N rows.

    ``force`` (N, 3) N and ``torque`` (N, 3) N m: the wrench the arm exerts on the base, in the
    base frame, moment about the base origin, as the sensor reports it (with noise and bias);
    ``true_force`` / ``true_torque`` without them. ``base_position`` (N, 3) m and ``base_rotation``
    (N, 3) rad (rotation vector): the base frame's displacement from its start pose, in the start
    frame; ``base_quaternion`` (N, 4) (x, y, z, w) the same rotation as a quaternion.
    ``base_linear_velocity`` / ``base_angular_velocity`` (N, 3) m/s, rad/s and
    ``base_linear_acceleration`` (N, 3) m/s^2 of the base origin, world axes. ``q`` / ``qd``
    (N, nq): the arm's joints, rad and rad/s.
    """

    t: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    true_force: np.ndarray
    true_torque: np.ndarray
    base_position: np.ndarray
    base_rotation: np.ndarray
    base_quaternion: np.ndarray
    base_linear_velocity: np.ndarray
    base_angular_velocity: np.ndarray
    base_linear_acceleration: np.ndarray
    q: np.ndarray
    qd: np.ndarray


class SimulatedArm:
    """``robot`` (a :class:`~peakforce_ros.robot.model.RobotModel`) simulated in MuJoCo on ``mount``.

    ``gravity`` (3,) m/s^2 (base frame at the start), ``joint_damping`` (N m s/rad) and
    ``joint_friction`` (N m), ``controller`` (:class:`EffortController`), ``sensor``
    (:class:`ForceTorqueSensor`), ``timestep`` (s). Starts at rest at ``q_start`` (default: the
    middle of the joint limits, or zero where unlimited).
    """

    def __init__(self, robot, mount: BaseMount = BaseMount(), gravity=(0.0, 0.0, 0.0), joint_damping=0.0,
                 joint_friction=0.0, controller: EffortController = EffortController(),
                 sensor: ForceTorqueSensor = ForceTorqueSensor(), timestep: float = DEFAULT_TIMESTEP, q_start=None):
        self.robot = robot
        self.arm = build_mujoco_arm(robot, mount, gravity, joint_damping, joint_friction, timestep)
        self.model = self.arm.model
        self.data = mujoco.MjData(self.model)
        nq = len(robot.joint_names)
        self.controller = controller.validated(nq)
        self.sensor = sensor.validated()
        self._kp = np.broadcast_to(np.asarray(controller.kp, dtype=float), (nq,)).copy()
        self._kd = np.broadcast_to(np.asarray(controller.kd, dtype=float), (nq,)).copy()
        self._computed_torque = controller.kind == "computed_torque"
        self._bias = np.asarray(sensor.bias, dtype=float).reshape(6)
        self._rng = np.random.default_rng(sensor.seed)
        self._noise = np.array([sensor.force_noise] * 3 + [sensor.torque_noise] * 3, dtype=float)
        self._acceleration = np.zeros(self.model.nv)
        self._inertia_times_acceleration = np.zeros(self.model.nv)
        self._site_velocity = np.zeros(6)
        self._nq = nq
        self._joint_state = np.zeros(2 * nq)
        self.timestep = float(self.model.opt.timestep)
        if q_start is None:
            lower, upper = robot.lower_limits, robot.upper_limits
            bounded = np.isfinite(lower) & np.isfinite(upper)
            q_start = np.where(bounded, 0.5 * (np.where(bounded, lower, 0.0) + np.where(bounded, upper, 0.0)), 0.0)
        self.reset(q_start)

    # ----------------------------------------------------------------- state
    @property
    def time(self) -> float:
        """Simulation time (s) of the next step's start."""
        return float(self.data.time)

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self.arm.qpos_index].copy()

    @property
    def qd(self) -> np.ndarray:
        return self.data.qvel[self.arm.dof_index].copy()

    def reset(self, q, qd=None) -> None:
        """Arm at ``q`` (rad) with velocity ``qd`` (default 0), base at its start pose and at rest,
        time 0. On the compliant mount the springs' rest positions are set so that this
        configuration at rest is an equilibrium under gravity (no initial sag or swing)."""
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.size != len(self.robot.joint_names) or not np.all(np.isfinite(q)):
            raise InvalidRequestError(f"simulated arm needs {len(self.robot.joint_names)} finite joint positions, got {list(q)}")
        model, data, arm = self.model, self.data, self.arm
        mujoco.mj_resetData(model, data)
        data.qpos[arm.qpos_index] = q
        if qd is not None:
            data.qvel[arm.dof_index] = np.asarray(qd, dtype=float).reshape(-1)
        if arm.mount.kind == "compliant":
            stiffness = np.asarray(arm.mount.stiffness, dtype=float)
            saved = data.qvel.copy()
            data.qvel[:] = 0.0
            mujoco.mj_forward(model, data)
            model.qpos_spring[:6] = data.qfrc_bias[:6] / stiffness
            data.qvel[:] = saved
        mujoco.mj_forward(model, data)
        self._base_position0 = data.xpos[arm.base_body].copy()
        self._base_rotation0 = data.xmat[arm.base_body].reshape(3, 3).copy()

    def set_state(self, q, qd) -> None:
        """Overwrite the arm's joint state (rad, rad/s) at the current time; the base is unchanged."""
        self.data.qpos[self.arm.qpos_index] = np.asarray(q, dtype=float)
        self.data.qvel[self.arm.dof_index] = np.asarray(qd, dtype=float)

    # ----------------------------------------------------------------- stepping
    def step(self, q_ref, qd_ref, qdd_ref) -> np.ndarray:
        """One control step towards the reference (rad, rad/s, rad/s^2 at :attr:`time`); returns
        a row of raw readings at the step's start time: give the rows to :meth:`samples`."""
        model, data, arm = self.model, self.data, self.arm
        mujoco.mj_step1(model, data)
        dofs = arm.dof_index
        joint_state = self._joint_state
        joint_state[:self._nq] = data.qpos[arm.qpos_index]
        joint_state[self._nq:] = data.qvel[dofs]
        error = q_ref - joint_state[:self._nq]
        error_rate = qd_ref - joint_state[self._nq:]
        acceleration = self._acceleration
        if self._computed_torque:
            acceleration[dofs] = qdd_ref + self._kp * error + self._kd * error_rate
        else:
            acceleration[dofs] = qdd_ref
        mujoco.mj_mulM(model, data, self._inertia_times_acceleration, acceleration)
        effort = self._inertia_times_acceleration[dofs] + data.qfrc_bias[dofs] - data.qfrc_passive[dofs]
        if not self._computed_torque:
            effort += self._kp * error + self._kd * error_rate
        data.qfrc_applied[dofs] = effort
        time_before = float(data.time)
        mujoco.mj_step2(model, data)
        return self._snapshot(time_before)

    def _snapshot(self, t) -> np.ndarray:
        """One row with everything :meth:`samples` needs, at the state the sensors were computed
        at (after ``mj_step2``: positions-stage quantities are still those of the step's start)."""
        data, arm = self.data, self.arm
        mujoco.mj_objectVelocity(self.model, data, mujoco.mjtObj.mjOBJ_SITE, arm.base_site, self._site_velocity, 0)
        return np.concatenate([
            (t,), self._joint_state, data.sensordata, data.site_xpos[arm.sensor_sites].ravel(),
            data.site_xmat[arm.sensor_sites].ravel(), data.xpos[arm.base_body], data.xmat[arm.base_body],
            self._site_velocity,
        ])

    def samples(self, rows) -> BaseSamples:
        """:class:`BaseSamples` from the rows that :meth:`step` returned (a list or (N, L) array)."""
        rows = np.atleast_2d(np.asarray(rows, dtype=float))
        arm, nq = self.arm, len(self.robot.joint_names)
        count, sites = len(rows), len(arm.sensor_sites)
        column = 0

        def take(width):
            nonlocal column
            block = rows[:, column:column + width]
            column += width
            return block

        t = take(1)[:, 0]
        q, qd = take(nq), take(nq)
        sensordata = take(self.model.nsensordata)
        site_position = take(3 * sites).reshape(count, sites, 3)
        site_rotation = take(9 * sites).reshape(count, sites, 3, 3)
        base_position = take(3)
        base_rotation = take(9).reshape(count, 3, 3)
        site_velocity = take(6)
        force_sites = np.stack([sensordata[:, a:a + 3] for a in arm.force_addresses], axis=1)
        torque_sites = np.stack([sensordata[:, a:a + 3] for a in arm.torque_addresses], axis=1)
        force_world = np.einsum("nsij,nsj->nsi", site_rotation, force_sites)
        lever = site_position - base_position[:, None, :]
        torque_world = np.einsum("nsij,nsj->nsi", site_rotation, torque_sites) + np.cross(lever, force_world)
        # The sensors give the wrench the base exerts on the arm; the arm exerts its negative.
        true_force = -np.einsum("nji,nj->ni", base_rotation, force_world.sum(axis=1))
        true_torque = -np.einsum("nji,nj->ni", base_rotation, torque_world.sum(axis=1))
        measured = np.hstack([true_force, true_torque]) + self._bias
        if np.any(self._noise > 0.0):
            measured = measured + self._noise * self._rng.standard_normal((count, 6))
        relative = np.einsum("ji,njk->nik", self._base_rotation0, base_rotation)
        address = arm.base_acceleration_address
        return BaseSamples(
            t=t, force=measured[:, :3], torque=measured[:, 3:], true_force=true_force, true_torque=true_torque,
            base_position=(base_position - self._base_position0) @ self._base_rotation0,
            base_rotation=Rotation.from_matrix(relative).as_rotvec(),
            base_quaternion=Rotation.from_matrix(relative).as_quat(),
            base_linear_velocity=site_velocity[:, 3:], base_angular_velocity=site_velocity[:, :3],
            base_linear_acceleration=sensordata[:, address:address + 3], q=q, qd=qd,
        )

    def mass_matrix(self) -> np.ndarray:
        """The arm block of the joint-space mass matrix (kg m^2) at the current state."""
        mujoco.mj_forward(self.model, self.data)
        dense = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, dense)
        dofs = self.arm.dof_index
        return dense[np.ix_(dofs, dofs)]
