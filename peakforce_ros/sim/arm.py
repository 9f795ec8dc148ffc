"""An effort-controlled arm in MuJoCo: one control step at a time, and what the base feels.

:class:`SimulatedArm` steps the model of :mod:`.model` at its timestep (1 ms by default). Each
:meth:`SimulatedArm.step` takes the reference (q, qd, qdd at the current time) and applies joint
efforts from an :class:`EffortController`:

- ``computed_torque``: ``tau = M_aa (qdd_ref + kp e + kd de) + bias_a - passive_a`` (``kp`` in 1/s^2,
  ``kd`` in 1/s; ``M_aa`` is the arm block of the mass matrix, so a moving base's coupling is left to
  the feedback);
- ``pd_feedforward``: ``tau = M_aa qdd_ref + bias_a - passive_a + kp e + kd de`` (``kp`` in N m/rad,
  ``kd`` in N m s/rad).

The step is ``mj_step1``, the controller, ``mj_step2``: MuJoCo's semi-implicit Euler,
``v+ = v + h a``, ``q+ = q + h v+``. Its velocity is the position's backward difference, so it
belongs half a step before the positions: read as a leapfrog scheme, the integrator carries
``q_k`` at ``t_k`` and ``v_{k-1/2}``, ``v_{k+1/2}`` at the half steps around it, and both agree with
the motion they integrate to second order in ``h``. MuJoCo's own sensors in ``mj_step2`` are
computed at ``(q_k, v_{k-1/2}, a_k)``: a state that mixes two instants, which errs by
``h/2 dF/dqd qdd``, first order in the step (2.7 % at 1 ms on an arm whose base force is a small
residual of large joint motion). So each step reads the sensors again, after ``mj_step2``, on a
second ``MjData`` at the simulated motion's state at ``t_k``: ``q_k``, the mean of the two Euler
velocities ``(v_{k-1/2} + v_{k+1/2}) / 2`` and their difference over the step
``(v_{k+1/2} - v_{k-1/2}) / h`` (``mj_inverse``: MuJoCo's inverse dynamics of that motion and its
force/torque sensors; the wrench through the base flange is fixed by the motion of the bodies
beyond it and gravity, whatever the joint torques). Every figure of a step (readings, the
kinematics that express them, joint and base velocities) then belongs to the step's start time
(:attr:`BaseSamples.t`), and agrees with the motion to second order in ``h``. (The plan enters nowhere: the state is the simulation's.)
``sensor_state="integrator"`` reads MuJoCo's sensors as ``mj_step2`` computes them instead, at the
mixed state (first order in ``h``; kept to measure what the motion's state gains).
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
#: Where the sensors are read (see the module docstring): the simulated motion at the step's start
#: (second order in the step), or the integrator's state inside ``mj_step2`` (first order).
SENSOR_STATES = ("motion", "integrator")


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


def _contiguous(index):
    """``index`` (a sequence of ints) as a slice if it is a run of consecutive addresses, else as an array."""
    index = np.asarray(index, dtype=int).reshape(-1)
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index


class SimulatedArm:
    """``robot`` (a :class:`~peakforce_ros.robot.model.RobotModel`) simulated in MuJoCo on ``mount``.

    ``gravity`` (3,) m/s^2 (base frame at the start), ``joint_damping`` (N m s/rad) and
    ``joint_friction`` (N m), ``controller`` (:class:`EffortController`), ``sensor``
    (:class:`ForceTorqueSensor`), ``timestep`` (s). Starts at rest at ``q_start`` (default: the
    middle of the joint limits, or zero where unlimited). ``sensor_state``: one of
    :data:`SENSOR_STATES` (see the module docstring).
    """

    def __init__(self, robot, mount: BaseMount = BaseMount(), gravity=(0.0, 0.0, 0.0), joint_damping=0.0,
                 joint_friction=0.0, controller: EffortController = EffortController(),
                 sensor: ForceTorqueSensor = ForceTorqueSensor(), timestep: float = DEFAULT_TIMESTEP, q_start=None,
                 sensor_state: str = "motion"):
        if sensor_state not in SENSOR_STATES:
            raise InvalidRequestError(f"sensor_state must be one of {SENSOR_STATES}, got {sensor_state!r}")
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
        self._rate = 1.0 / self.timestep
        self.sensor_state = sensor_state
        self._reads_motion = sensor_state == "motion"
        # The simulated motion at the step's start (see the module docstring), where the sensors are read.
        self._reading = mujoco.MjData(self.model)
        self._velocity_before = np.zeros(self.model.nv)
        # Addresses as slices where they are contiguous (a view instead of a copy per step).
        self._joints = _contiguous(self.arm.qpos_index)
        self._dofs = _contiguous(self.arm.dof_index)
        self._sensor_sites = _contiguous(self.arm.sensor_sites)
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
        model, data, reading = self.model, self.data, self._reading
        mujoco.mj_step1(model, data)
        joints, dofs, nq = self._joints, self._dofs, self._nq
        joint_state = self._joint_state
        q, qd = joint_state[:nq], joint_state[nq:]
        q[:] = data.qpos[joints]
        qd[:] = data.qvel[dofs]
        error = q_ref - q
        error_rate = qd_ref - qd
        acceleration = self._acceleration
        if self._computed_torque:
            acceleration[dofs] = qdd_ref + self._kp * error + self._kd * error_rate
        else:
            acceleration[dofs] = qdd_ref
        inertia_times_acceleration = self._inertia_times_acceleration
        mujoco.mj_mulM(model, data, inertia_times_acceleration, acceleration)
        effort = inertia_times_acceleration[dofs] + data.qfrc_bias[dofs] - data.qfrc_passive[dofs]
        if not self._computed_torque:
            effort += self._kp * error + self._kd * error_rate
        data.qfrc_applied[dofs] = effort
        time_before = data.time
        if not self._reads_motion:
            mujoco.mj_step2(model, data)
            return self._snapshot(time_before, data)
        reading.qpos[:] = data.qpos
        velocity_before = self._velocity_before
        velocity_before[:] = data.qvel
        mujoco.mj_step2(model, data)
        # The motion at the step's start (see the module docstring): there the sensors are read.
        velocity_after = data.qvel
        reading.time = time_before
        np.add(velocity_before, velocity_after, out=reading.qvel)
        reading.qvel *= 0.5
        np.subtract(velocity_after, velocity_before, out=reading.qacc)
        reading.qacc *= self._rate
        mujoco.mj_inverse(model, reading)
        qd[:] = reading.qvel[dofs]
        return self._snapshot(time_before, reading)

    def _snapshot(self, t, reading) -> np.ndarray:
        """One row with everything :meth:`samples` needs at the step's start time ``t`` (s): the joint
        state of the step, and the sensors, the kinematics that express them and the base velocity
        from ``reading`` (the motion's ``MjData``, or the integrator's after ``mj_step2``, whose
        position-stage quantities are still those of the step's start)."""
        arm, sites = self.arm, self._sensor_sites
        mujoco.mj_objectVelocity(self.model, reading, mujoco.mjtObj.mjOBJ_SITE, arm.base_site, self._site_velocity, 0)
        return np.concatenate((
            (t,), self._joint_state, reading.sensordata, reading.site_xpos[sites].ravel(),
            reading.site_xmat[sites].ravel(), reading.xpos[arm.base_body], reading.xmat[arm.base_body],
            self._site_velocity,
        ))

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
