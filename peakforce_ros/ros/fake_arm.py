"""Node `fake_arm` (executable `fake_arm`): a simulated arm that publishes /joint_states and executes trajectories.

Publishes ``/joint_states`` (sensor_msgs/JointState, positions in rad or m, velocities) at
``publish_rate`` (default 100 Hz) from ``initial_positions``. On a trajectory_msgs/JointTrajectory
on ``/peakforce_planner/trajectory`` (remap it with ``-r /peakforce_planner/trajectory:=...``) it
follows the trajectory as a joint trajectory controller would (quintic interpolation of the points'
positions, velocities and accelerations), starting at ``header.stamp`` if that lies in the future,
else on receipt, and then holds the last point. Each /joint_states sample is the trajectory
evaluated at exactly the time in its ``header.stamp``.
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from scipy.interpolate import BPoly
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from peakforce_ros.errors import InvalidRequestError
from peakforce_ros.ros import messages
from peakforce_ros.ros.spinning import run_node
from peakforce_ros.ros.robot_description import publish_own_robot_description
from peakforce_ros.ros.parameters import FAKE_ARM_PARAMETERS, declare_parameters, load_robot_from_node, parameter_value, validate_initial


class TrajectoryExecution:
    """A received trajectory as piecewise quintics (in the arm's joint order) and the time it starts (ns, ROS clock)."""

    def __init__(self, trajectory: messages.TrajectoryArrays, joint_names, start_ns: int, hold_positions):
        self.start_ns = start_ns
        self.duration = trajectory.duration
        positions = np.array(hold_positions, dtype=float)
        self.columns = [list(joint_names).index(name) for name in trajectory.joint_names]
        self.base_positions = positions
        if len(trajectory.t) >= 2:
            knots = np.stack([trajectory.positions, trajectory.velocities, trajectory.accelerations], axis=1)
            self.curve = BPoly.from_derivatives(trajectory.t, knots)
            self.velocity_curve = self.curve.derivative(1)
        else:
            self.curve = self.velocity_curve = None
        self.t0 = float(trajectory.t[0])
        self.first = trajectory.positions[0]
        self.last = trajectory.positions[-1]

    def state(self, now_ns: int):
        """(positions, velocities, finished) of every arm joint at ROS time ``now_ns``."""
        t = (now_ns - self.start_ns) * 1e-9
        positions = self.base_positions.copy()
        velocities = np.zeros_like(positions)
        if t <= self.t0 or self.curve is None:
            positions[self.columns] = self.first if t <= self.t0 else self.last
            return positions, velocities, t >= self.duration
        if t >= self.duration:
            positions[self.columns] = self.last
            return positions, velocities, True
        positions[self.columns] = self.curve(t)
        velocities[self.columns] = self.velocity_curve(t)
        return positions, velocities, False


class FakeArm(Node):
    def __init__(self, context=None):
        super().__init__("fake_arm", context=context)
        declare_parameters(self, FAKE_ARM_PARAMETERS)
        validate_initial(self, FAKE_ARM_PARAMETERS)
        joint_names = parameter_value(self, "joint_names")
        initial = parameter_value(self, "initial_positions")
        lower = upper = robot = None
        if not joint_names:
            robot = load_robot_from_node(self)
            joint_names = robot.joint_names
            lower, upper = robot.lower_limits, robot.upper_limits
        self.joint_names = list(joint_names)
        if initial is None:
            initial = np.zeros(len(self.joint_names))
            if lower is not None:
                initial = np.clip(initial, lower, upper)
        initial = np.array(initial, dtype=float)
        if len(initial) != len(self.joint_names):
            raise InvalidRequestError(
                f"initial_positions has {len(initial)} values but there are {len(self.joint_names)} joints {self.joint_names}"
            )
        self.positions = initial
        self.velocities = np.zeros_like(initial)
        self.execution: TrajectoryExecution | None = None
        self.publisher = self.create_publisher(JointState, "/joint_states", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.description_publisher = publish_own_robot_description(self, robot)
        self.create_subscription(
            JointTrajectory, "/peakforce_planner/trajectory", self._on_trajectory,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE),
        )
        rate = float(self.get_parameter("publish_rate").value)
        self.create_timer(1.0 / rate, self._publish)
        self.get_logger().info(f"ready: joints {self.joint_names} at {self.positions.tolist()}, {rate:g} Hz")

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        try:
            trajectory = messages.trajectory_from_msg(msg)
            unknown = [name for name in trajectory.joint_names if name not in self.joint_names]
            if unknown:
                raise InvalidRequestError(f"trajectory joints {unknown} are not joints of this arm {self.joint_names}")
        except Exception as exc:  # a malformed trajectory is ignored, the arm keeps its state
            self.get_logger().error(f"ignoring trajectory: {exc}")
            return
        now_ns = self.get_clock().now().nanoseconds
        stamp_ns = Time.from_msg(msg.header.stamp).nanoseconds
        start_ns = stamp_ns if stamp_ns > now_ns else now_ns
        try:
            self.execution = TrajectoryExecution(trajectory, self.joint_names, start_ns, self.positions)
        except Exception as exc:
            self.get_logger().error(f"ignoring trajectory: {exc}")
            return
        jump = float(np.max(np.abs(self.execution.first - self.positions[self.execution.columns])))
        if jump > 1e-3:
            self.get_logger().warning(f"the trajectory starts {jump:.4g} rad away from the current state: the arm jumps there")
        self.get_logger().info(f"executing a trajectory of {len(msg.points)} points, {trajectory.duration:.3f} s")

    def _publish(self) -> None:
        now = self.get_clock().now()
        if self.execution is not None:
            self.positions, self.velocities, finished = self.execution.state(now.nanoseconds)
            if finished:
                self.execution = None
                self.get_logger().info(f"trajectory done, holding {self.positions.tolist()}")
        msg = JointState()
        msg.header.stamp = now.to_msg()
        msg.name = self.joint_names
        msg.position = self.positions.tolist()
        msg.velocity = self.velocities.tolist()
        self.publisher.publish(msg)


def main(args=None):
    return run_node("fake_arm", FakeArm, args=args)


if __name__ == "__main__":
    sys.exit(main())
