"""Node `sim_arm` (executable `sim_arm`): the arm simulated in MuJoCo behind an effort-controlled
joint trajectory controller, with a force/torque sensor under its base.

The robot comes from the same parameters as the other nodes (``robot_description``, ``robot_name``,
``urdf_path``); :mod:`peakforce_ros.sim` builds the MuJoCo model from that URDF on the base ``mount``
(``fixed``, ``compliant``: 6-DoF spring-damper ``mount_stiffness`` / ``mount_damping``, or
``floating``: free platform ``platform_mass`` / ``platform_inertia``). The simulation steps at 1 kHz
(``timestep``) and keeps to the wall clock: a 100 Hz timer runs as many steps as the clock has
advanced, so simulation time ``k * timestep`` is stamped ``start + k * timestep`` on the node's clock.
Each step's sensor sample, joint velocities and base twist belong to the simulated motion at that
stamp (:mod:`peakforce_ros.sim.arm`: the positions with the mean of the Euler velocities before and
after them), which agrees with the motion to second order in ``timestep``, also where the base force
is a small residual of large joint motion (``peakforce-bench-physics --random`` measures it).

- ``controller_topic`` (default ``/joint_trajectory_controller/joint_trajectory``,
  trajectory_msgs/JointTrajectory): trajectories, with a joint trajectory controller's semantics
  (:mod:`peakforce_ros.control.trajectory_controller`: zero stamp = start on receipt, a new trajectory
  replaces the running one, a first point farther than ``start_tolerance`` from the current command
  is refused with an ERROR "sim_arm: trajectory refused" on ``/diagnostics``). Receipt is the
  middleware's reception time of the message, not the later moment its callback runs, so a busy
  process does not start a trajectory late. The effort law is
  ``controller`` (``computed_torque`` or ``pd_feedforward``) with gains ``kp``, ``kd``.
- ``/joint_states`` (sensor_msgs/JointState, the simulated joints) at ``joint_state_rate`` (100 Hz).
- ``wrench_topic`` (default ``/base_ft_sensor/wrench``, geometry_msgs/WrenchStamped, frame = the base
  frame): the wrench the arm exerts on the base, moment about the base origin, at ``wrench_rate``
  (1 kHz: every step), with ``force_noise`` / ``torque_noise`` (standard deviations) and ``sensor_bias``.
- ``wrench_batch_topic`` (default ``/base_ft_sensor/wrench_batch``, peakforce_interfaces/BaseWrenchProfile;
  empty: not published): the same sensor samples, those of one stepping tick per message (10 at 1 kHz):
  ``header.stamp`` is the first sample's stamp, ``time_from_start`` each sample's offset from it, frame
  the base frame, ``plan_id`` empty. A Python reader takes the 1 kHz stream at 100 messages per second
  (the checker reads this one), where the per-sample topic costs it a callback per sample. Reliable and
  transient local, the last 10 s kept (``checker_node.SENSOR_BATCH_QOS``): a reader that matches late
  still gets the samples published before. The per-sample topic is filled only while it has a subscriber.
- ``~/base_pose`` (geometry_msgs/PoseStamped, frame ``world``: the base frame's pose relative to its
  start pose, which is the world's origin) and ``~/base_twist`` (geometry_msgs/TwistStamped, world axes, base origin) at
  ``joint_state_rate``.
Physics parameters: ``gravity`` (m/s^2, base frame), ``joint_damping`` (N m s/rad), ``joint_friction``
(N m). All of them are read once at start (read-only).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from peakforce_interfaces.msg import BaseWrenchProfile
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from peakforce_ros.errors import InvalidRequestError, PeakforceError
from peakforce_ros.control.trajectory_controller import DEFAULT_START_TOLERANCE, TrajectoryController
from peakforce_ros.ros import messages
from peakforce_ros.ros.checker_node import SENSOR_BATCH_QOS
from peakforce_ros.ros.fake_arm import default_initial_positions, publish_refusal
from peakforce_ros.ros.parameters import (
    GRAVITY,
    ROBOT_PARAMETERS,
    ParameterSpec,
    declare_parameters,
    load_robot_from_node,
    parameter_value,
    validate_initial,
)
from peakforce_ros.ros.spinning import run_node
from peakforce_ros.sim import BaseMount, EffortController, ForceTorqueSensor, SimulatedArm
from peakforce_ros.sim.arm import CONTROLLER_KINDS
from peakforce_ros.sim.model import MOUNT_KINDS

REFUSED_STATUS = "sim_arm: trajectory refused"
#: Period of the stepping timer (s); each tick runs the steps the wall clock has advanced.
TICK = 0.01
#: At most this many steps per tick (1 s of simulation): a stalled process resumes instead of spiralling.
MAX_STEPS_PER_TICK = 1000


def _choice(name, allowed):
    return lambda value: None if value in allowed else f"{name} must be one of {list(allowed)}, got {value!r}"


def _components(name, count, positive=False):
    def check(value):
        if len(value) != count:
            return f"{name} must have {count} components, got {len(value)}: {list(value)}"
        if positive and not all(v > 0.0 for v in value):
            return f"{name} must be > 0, got {list(value)}"
        return None

    return check


_BASE = BaseMount()
SIM_ARM_PARAMETERS = ROBOT_PARAMETERS + (
    GRAVITY,
    ParameterSpec("controller_topic", "/joint_trajectory_controller/joint_trajectory", str,
                  "topic of the joint trajectory controller's commands", read_only=True),
    ParameterSpec("start_tolerance", DEFAULT_START_TOLERANCE, float,
                  "largest distance (rad or m) of a trajectory's first point from the current command", value_range=(0.0, 10.0),
                  read_only=True),
    ParameterSpec("initial_positions", None, "float[]", "initial joint positions (rad or m); unset: the fake arm's default",
                  read_only=True),
    ParameterSpec("joint_state_rate", 100.0, float, "rate of /joint_states, ~/base_pose and ~/base_twist (Hz)",
                  value_range=(1.0, 100.0), read_only=True),
    ParameterSpec("wrench_topic", "/base_ft_sensor/wrench", str, "topic of the base F/T sensor (geometry_msgs/WrenchStamped)",
                  read_only=True),
    ParameterSpec("wrench_batch_topic", "/base_ft_sensor/wrench_batch", str,
                  "topic of the sensor's samples in batches, one stepping tick each (peakforce_interfaces/BaseWrenchProfile); "
                  "empty: none", read_only=True),
    ParameterSpec("wrench_rate", 1000.0, float, "sensor rate (Hz); 1/timestep divided by an integer", value_range=(1.0, 10000.0),
                  read_only=True),
    ParameterSpec("timestep", 0.001, float, "simulation and control step (s)", value_range=(1e-4, 0.01), read_only=True),
    ParameterSpec("mount", "fixed", str, "base mount: fixed, compliant or floating", read_only=True,
                  check=_choice("mount", MOUNT_KINDS)),
    ParameterSpec("mount_stiffness", list(_BASE.stiffness), "float[]", "compliant mount springs: 3 x N/m, then 3 x N m/rad",
                  read_only=True, check=_components("mount_stiffness", 6, positive=True)),
    ParameterSpec("mount_damping", list(_BASE.damping), "float[]", "compliant mount dampers: 3 x N s/m, then 3 x N m s/rad",
                  read_only=True, check=_components("mount_damping", 6)),
    ParameterSpec("platform_mass", _BASE.mass, float, "mass of the compliant or floating platform (kg)", value_range=(1e-6, 1e9),
                  read_only=True),
    ParameterSpec("platform_inertia", list(_BASE.inertia), "float[]", "principal inertia of the platform (kg m^2, base axes)",
                  read_only=True, check=_components("platform_inertia", 3, positive=True)),
    ParameterSpec("joint_damping", 0.0, float, "viscous damping of every joint (N m s/rad)", value_range=(0.0, 1e6), read_only=True),
    ParameterSpec("joint_friction", 0.0, float, "dry friction of every joint (N m)", value_range=(0.0, 1e6), read_only=True),
    ParameterSpec("controller", "computed_torque", str, "effort law: computed_torque or pd_feedforward", read_only=True,
                  check=_choice("controller", CONTROLLER_KINDS)),
    ParameterSpec("kp", 400.0, float, "position gain (1/s^2 computed_torque, N m/rad pd_feedforward)", value_range=(0.0, 1e9),
                  read_only=True),
    ParameterSpec("kd", 40.0, float, "velocity gain (1/s computed_torque, N m s/rad pd_feedforward)", value_range=(0.0, 1e9),
                  read_only=True),
    ParameterSpec("force_noise", 0.0, float, "sensor force noise, standard deviation per axis (N)", value_range=(0.0, 1e6),
                  read_only=True),
    ParameterSpec("torque_noise", 0.0, float, "sensor torque noise, standard deviation per axis (N m)", value_range=(0.0, 1e6),
                  read_only=True),
    ParameterSpec("sensor_bias", [0.0] * 6, "float[]", "constant sensor offset: force (N) then torque (N m), base frame",
                  read_only=True, check=_components("sensor_bias", 6)),
    ParameterSpec("noise_seed", 0, int, "seed of the sensor noise", value_range=(0, 2**31 - 1), read_only=True),
)


class SimArm(Node):
    def __init__(self, context=None):
        super().__init__("sim_arm", context=context)
        declare_parameters(self, SIM_ARM_PARAMETERS)
        validate_initial(self, SIM_ARM_PARAMETERS)
        value = self.value
        self.robot = robot = load_robot_from_node(self)
        initial = parameter_value(self, "initial_positions")
        initial = default_initial_positions(robot) if initial is None else np.array(initial, dtype=float)
        if len(initial) != len(robot.joint_names):
            raise InvalidRequestError(
                f"initial_positions has {len(initial)} values but robot '{robot.name}' has joints {robot.joint_names}")
        mount = BaseMount(value("mount"), tuple(value("mount_stiffness")), tuple(value("mount_damping")),
                          float(value("platform_mass")), tuple(value("platform_inertia")))
        self.sim = SimulatedArm(
            robot, mount=mount, gravity=tuple(value("gravity")), joint_damping=value("joint_damping"),
            joint_friction=value("joint_friction"), controller=EffortController(value("controller"), value("kp"), value("kd")),
            sensor=ForceTorqueSensor(value("force_noise"), value("torque_noise"), tuple(value("sensor_bias")), value("noise_seed")),
            timestep=float(value("timestep")), q_start=initial,
        )
        self.timestep = self.sim.timestep
        decimation = (1.0 / self.timestep) / float(value("wrench_rate"))
        if decimation < 1.0 - 1e-9 or abs(decimation - round(decimation)) > 1e-6:
            raise InvalidRequestError(
                f"wrench_rate {value('wrench_rate'):g} Hz must be 1/timestep ({1.0 / self.timestep:g} Hz) divided by an integer")
        self.wrench_every = int(round(decimation))
        self.joint_state_every = max(1, int(round(1.0 / (self.timestep * float(value("joint_state_rate"))))))
        self.controller = TrajectoryController(robot.joint_names, initial, float(value("start_tolerance")))
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        sensor_qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)  # 10 s at 1 kHz: a slow reader loses nothing
        self.joint_state_publisher = self.create_publisher(JointState, "/joint_states", reliable)
        self.wrench_publisher = self.create_publisher(WrenchStamped, value("wrench_topic"), sensor_qos)
        self.wrench_batch_publisher = None
        if value("wrench_batch_topic"):
            self.wrench_batch_publisher = self.create_publisher(BaseWrenchProfile, value("wrench_batch_topic"), SENSOR_BATCH_QOS)
        self._wrench_msg = WrenchStamped()  # filled and published per sample (publish copies it)
        self._wrench_msg.header.frame_id = robot.base_frame
        self.pose_publisher = self.create_publisher(PoseStamped, "~/base_pose", reliable)
        self.twist_publisher = self.create_publisher(TwistStamped, "~/base_twist", reliable)
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, "/diagnostics", reliable)
        self.create_subscription(JointTrajectory, value("controller_topic"), self._on_trajectory, reliable)
        self._start_ns = self.get_clock().now().nanoseconds
        self._steps = 0
        # Reference positions at the previous and the current step (semi-implicit Euler differentiation).
        self._previous = initial.copy()
        self._current = initial.copy()
        self._was_moving = False
        self.create_timer(TICK, self._tick)
        self.get_logger().info(
            f"ready: robot '{robot.name}' in MuJoCo, mount {mount.kind}, {1.0 / self.timestep:g} Hz, "
            f"controller topic {value('controller_topic')}, sensor {value('wrench_topic')} at {value('wrench_rate'):g} Hz")

    def value(self, name):
        return self.get_parameter(name).value

    def step_time(self, step: int) -> float:
        """Time (s) of simulation step ``step`` on the controller's time axis: seconds since the node
        started. (Seconds since the epoch would leave float64 a resolution of 0.2 us, and the
        reference's second differences at 1 ms would amplify that into acceleration noise.)"""
        return step * self.timestep

    def _since_start(self, nanoseconds: int) -> float:
        return (nanoseconds - self._start_ns) * 1e-9

    @property
    def simulation_time(self) -> float:
        """Simulated time (s) since the node started."""
        return self._steps * self.timestep

    # ------------------------------------------------------------------------------ commands
    def _on_trajectory(self, msg: JointTrajectory, info) -> None:
        now_ns = self.get_clock().now().nanoseconds
        received_ns = int(info.get("received_timestamp", 0) or 0)  # rclpy passes the message info to a 2-argument callback
        if 0 < received_ns <= now_ns:  # the middleware's reception time (system clock, as the node's clock)
            now_ns = received_ns
        stamp_ns = Time.from_msg(msg.header.stamp).nanoseconds
        try:
            trajectory = messages.trajectory_from_msg(msg)
            # The reference of the next step is already taken: the trajectory starts no earlier than the step after it.
            start = max(self._since_start(now_ns), self.step_time(self._steps + 1))
            self.controller.accept(trajectory, start, self._since_start(stamp_ns) if stamp_ns else None)
        except (PeakforceError, ValueError) as exc:  # refused: the arm keeps doing what it did
            publish_refusal(self, REFUSED_STATUS, exc, len(msg.points), self.controller.start_tolerance)
            return
        self.get_logger().info(f"executing a trajectory of {len(msg.points)} points, {trajectory.duration:.3f} s")

    # ------------------------------------------------------------------------------ stepping
    def _tick(self) -> None:
        elapsed = (self.get_clock().now().nanoseconds - self._start_ns) * 1e-9
        due = min(int(math.floor(elapsed / self.timestep + 1e-9)) - self._steps, MAX_STEPS_PER_TICK)
        if due <= 0:
            return
        h = self.timestep
        rows, wrench_rows = [], []
        last = None
        for _ in range(due):
            following = self.controller.state(self.step_time(self._steps + 1)).positions
            velocity = (self._current - self._previous) / h
            acceleration = (following - 2.0 * self._current + self._previous) / (h * h)
            row = self.sim.step(self._current, velocity, acceleration)
            if self._steps % self.wrench_every == 0:
                wrench_rows.append(row)
            if self._steps % self.joint_state_every == 0:
                rows.append(row)
            last = row
            self._previous, self._current = self._current, following
            self._steps += 1
        if wrench_rows:
            self._publish_wrenches(self.sim.samples(wrench_rows))
        self._publish_state(self.sim.samples(rows if rows else [last]))
        moving = self.controller.running
        if self._was_moving and not moving:
            self.get_logger().info(f"trajectory done, holding {self._current.tolist()}")
        self._was_moving = moving
        if elapsed - self.simulation_time > 10 * TICK:
            self.get_logger().warning(f"simulation is {elapsed - self.simulation_time:.3f} s behind the clock")

    def _stamp(self, t: float):
        return Time(nanoseconds=self._start_ns + int(round(t * 1e9))).to_msg()

    def _publish_wrenches(self, samples) -> None:
        """The samples of one tick: one WrenchStamped each on ``wrench_topic`` (skipped while it has no
        subscriber), all of them in one BaseWrenchProfile on ``wrench_batch_topic`` (always: its transient
        local history serves a reader that matches late)."""
        stamps_ns = self._start_ns + np.rint(np.asarray(samples.t) * 1e9).astype(np.int64)
        if self.wrench_publisher.get_subscription_count():
            msg = self._wrench_msg
            stamp, force, torque = msg.header.stamp, msg.wrench.force, msg.wrench.torque
            for stamp_ns, f, m in zip(stamps_ns.tolist(), samples.force.tolist(), samples.torque.tolist()):
                stamp.sec, stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
                force.x, force.y, force.z = f
                torque.x, torque.y, torque.z = m
                self.wrench_publisher.publish(msg)
        if self.wrench_batch_publisher is not None:
            batch = SensorBatch((stamps_ns - stamps_ns[0]) * 1e-9, samples.force, samples.torque)
            self.wrench_batch_publisher.publish(messages.wrench_profile_to_msg(
                batch, Time(nanoseconds=int(stamps_ns[0])).to_msg(), self.robot.base_frame))

    def _publish_state(self, samples) -> None:
        for k in range(len(samples.t)):
            stamp = self._stamp(samples.t[k])
            state = JointState()
            state.header.stamp = stamp
            state.name = list(self.robot.joint_names)
            state.position = samples.q[k].tolist()
            state.velocity = samples.qd[k].tolist()
            self.joint_state_publisher.publish(state)
            pose = PoseStamped()
            pose.header.stamp, pose.header.frame_id = stamp, "world"
            _set_xyz(pose.pose.position, samples.base_position[k])
            pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z, pose.pose.orientation.w = (
                float(v) for v in samples.base_quaternion[k])
            self.pose_publisher.publish(pose)
            twist = TwistStamped()
            twist.header.stamp, twist.header.frame_id = stamp, "world"
            _set_xyz(twist.twist.linear, samples.base_linear_velocity[k])
            _set_xyz(twist.twist.angular, samples.base_angular_velocity[k])
            self.twist_publisher.publish(twist)


@dataclass(frozen=True)
class SensorBatch:
    """Sensor samples of one tick: ``t`` (N,) s from the first sample's stamp, ``force`` (N, 3) N,
    ``torque`` (N, 3) N m (base frame, about the base origin)."""

    t: np.ndarray
    force: np.ndarray
    torque: np.ndarray


def _set_xyz(target, values) -> None:
    """Fill a Point or Vector3 message (x, y, z) from three numbers."""
    target.x, target.y, target.z = (float(v) for v in values)


def main(args=None):
    return run_node("sim_arm", SimArm, args=args)


if __name__ == "__main__":
    sys.exit(main())
