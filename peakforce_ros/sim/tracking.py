"""Offline tracking: run a joint trajectory on the simulated arm at its step rate and record the base.

The reference is what a joint trajectory controller follows: the quintic interpolation of the
trajectory's samples (positions, velocities, accelerations), evaluated at every simulation step
(:func:`peakforce_ros.robot.interpolation.quintic_resample`). After the last sample the controller
holds the final position for ``settle_time`` (s) so that residual motion of the base can be read.

The controller differentiates the reference positions the way the integrator (semi-implicit Euler:
``qd+ = qd + h qdd``, ``q+ = q + h qd+``) integrates, see :func:`step_reference`: with a perfect
model it then tracks the positions exactly at every step. Fed the reference's own velocities and
accelerations at the step's start instead, the zero-order hold of the acceleration over the step
lags the velocity by ``h^2 jerk / 2`` per step, and the feedback answers that lag with a force
transient (2 % of the peak on the paper's plan, whose acceleration ramps up within 10 ms).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from peakforce_ros.errors import InvalidRequestError
from peakforce_ros.robot.interpolation import quintic_resample
from peakforce_ros.sim.arm import BaseSamples, EffortController, ForceTorqueSensor, SimulatedArm
from peakforce_ros.sim.model import DEFAULT_TIMESTEP, BaseMount

#: The residual vibration is read over this long after the motion (s).
RESIDUAL_WINDOW = 2.0


@dataclass(frozen=True)
class SimulationRecord:
    """Every simulation step of one run: ``samples`` (:class:`~peakforce_ros.sim.arm.BaseSamples`,
    time ``t`` from the trajectory's start; its fields ``t``, ``force``, ``base_position``, ...
    are also attributes of the record), ``q_reference`` (N, nq) rad, ``motion_end`` (s: the
    trajectory's last time), ``mount`` (the mount's kind), ``frame`` (the base frame's name)."""

    samples: BaseSamples
    q_reference: np.ndarray
    motion_end: float
    mount: str
    frame: str

    def __getattr__(self, name):
        if name.startswith("__") or name == "samples":
            raise AttributeError(name)
        return getattr(self.samples, name)

    def _during(self) -> np.ndarray:
        return self.t <= self.motion_end + 1e-9

    @property
    def peak_force(self) -> float:
        """Largest measured |F| (N) during the motion."""
        return float(np.linalg.norm(self.force[self._during()], axis=1).max())

    @property
    def peak_torque(self) -> float:
        """Largest measured |torque| (N m) during the motion."""
        return float(np.linalg.norm(self.torque[self._during()], axis=1).max())

    @property
    def peak_tracking_error(self) -> float:
        """Largest joint tracking error (rad) during the motion."""
        return float(np.abs(self.q - self.q_reference)[self._during()].max())

    @property
    def peak_base_deflection(self) -> float:
        """Largest displacement (m) of the base origin from its start position, whole record."""
        return float(np.linalg.norm(self.base_position, axis=1).max())

    def residual_vibration(self, window: float = RESIDUAL_WINDOW) -> float:
        """Largest displacement (m) of the base origin from its final rest position over the
        ``window`` s after the motion (the rest position is the start one: the mount's springs
        hold the base where they held it before the maneuver, up to the arm's new gravity load,
        so the record's last sample is taken as the rest position)."""
        after = (self.t > self.motion_end) & (self.t <= self.motion_end + window + 1e-9)
        if not np.any(after):
            raise InvalidRequestError(f"the record ends at the motion's end ({self.motion_end} s): no residual window")
        rest = self.base_position[-1]
        return float(np.linalg.norm(self.base_position[after] - rest, axis=1).max())

    @property
    def peak_base_acceleration(self) -> float:
        """Largest |linear acceleration| (m/s^2) of the base origin, whole record."""
        return float(np.linalg.norm(self.base_linear_acceleration, axis=1).max())


def step_reference(positions, timestep: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocities and accelerations (N, nq) that make semi-implicit Euler at ``timestep`` (s) pass
    through ``positions`` (N, nq, one row per step, at rest before the first):
    ``v_k = (q_k - q_{k-1}) / h`` and ``a_k = (q_{k+1} - 2 q_k + q_{k-1}) / h^2`` (the last row
    holds: ``q_{N} = q_{N-1}``). ``a_k`` is the reference acceleration at ``t_k`` up to
    ``h^2 / 12`` times its second derivative."""
    positions = np.asarray(positions, dtype=float)
    before = np.vstack([positions[:1], positions[:-1]])
    after = np.vstack([positions[1:], positions[-1:]])
    velocities = (positions - before) / timestep
    accelerations = (after - 2.0 * positions + before) / timestep**2
    return velocities, accelerations


def track_trajectory(robot, trajectory, mount: BaseMount = BaseMount(), gravity=(0.0, 0.0, 0.0), joint_damping=0.0,
                     joint_friction=0.0, controller: EffortController = EffortController(),
                     sensor: ForceTorqueSensor = ForceTorqueSensor(), settle_time: float = 0.0,
                     timestep: float = DEFAULT_TIMESTEP, arm: SimulatedArm | None = None,
                     sensor_state: str = "motion") -> SimulationRecord:
    """Track ``trajectory`` (:class:`~peakforce_ros.robot.interpolation.JointTrajectorySamples`,
    ``robot.joint_names`` order) from rest at its first sample, then hold its last position for
    ``settle_time`` s; record every step (see :class:`SimulationRecord`).

    ``sensor_state``: where the sensor is read (:data:`peakforce_ros.sim.arm.SENSOR_STATES`).
    ``arm``: a :class:`SimulatedArm` of ``robot`` to reuse (reset to the trajectory's start; the
    model settings above are then its own and ignored), else one is built from them."""
    if not settle_time >= 0.0:
        raise InvalidRequestError(f"settle_time must be >= 0 s, got {settle_time!r}")
    if arm is None:
        sim = SimulatedArm(robot, mount, gravity, joint_damping, joint_friction, controller, sensor, timestep,
                           q_start=trajectory.positions[0], sensor_state=sensor_state)
    else:
        sim = arm
        sim.reset(trajectory.positions[0])
    t0 = float(trajectory.t[0])
    t_ref, q_ref, _, _ = quintic_resample(trajectory.t - t0, trajectory.positions, trajectory.velocities,
                                                     trajectory.accelerations, 1.0 / sim.timestep)
    # A duration that is not a whole number of steps ends between two steps: its final point (at
    # rest) is taken at the next step, so the reference never stops short of the goal.
    steps = t_ref / sim.timestep
    if abs(steps[-1] - round(steps[-1])) > 1e-6:
        t_ref = np.append(t_ref[:-1], np.ceil(steps[-1]) * sim.timestep)
    q_ref = q_ref[:len(t_ref)]
    hold = int(round(settle_time / sim.timestep))
    if hold:
        q_ref = np.vstack([q_ref, np.repeat(trajectory.positions[-1][None, :], hold, axis=0)])
    qd_ref, qdd_ref = step_reference(q_ref, sim.timestep)
    step = sim.step
    rows = [step(q_ref[k], qd_ref[k], qdd_ref[k]) for k in range(len(q_ref))]
    return SimulationRecord(
        samples=sim.samples(rows), q_reference=q_ref, motion_end=float(t_ref[-1]), mount=sim.arm.mount.kind, frame=robot.base_frame,
    )
