"""Node `fake_arm` (executable `fake_arm`): a simulated arm behind a joint trajectory controller.

Publishes ``/joint_states`` (sensor_msgs/JointState, positions in rad or m, velocities) at
``publish_rate`` (default 100 Hz), starting at rest at ``initial_positions`` (default: the paper's
start for the paper's two-link arm). Listens on ``controller_topic`` (default
``/joint_trajectory_controller/joint_trajectory``, where ros2_control's JointTrajectoryController
listens) and behaves as that controller does (:mod:`peakforce_ros.control.trajectory_controller`):
a trajectory with a zero stamp starts on receipt (a future stamp: at that time), a new trajectory
replaces the running one, and a trajectory whose first point is farther than ``start_tolerance``
from the current state is refused: the arm logs it, publishes an ERROR status "fake_arm: trajectory
refused" on ``/diagnostics`` and does not move. It never jumps. Each /joint_states sample is the
trajectory evaluated at exactly the time in its ``header.stamp``.
"""

from __future__ import annotations

import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from peakforce_ros.errors import InvalidRequestError, PeakforceError
from peakforce_ros.control.trajectory_controller import TrajectoryController
from peakforce_ros.ros import messages
from peakforce_ros.ros.diagnostics import diagnostic_status
from peakforce_ros.ros.robot_description import publish_own_robot_description
from peakforce_ros.ros.spinning import run_node
from peakforce_ros.ros.parameters import FAKE_ARM_PARAMETERS, declare_parameters, load_robot_from_node, parameter_value, validate_initial

REFUSED_STATUS = "fake_arm: trajectory refused"


def default_initial_positions(robot) -> np.ndarray:
    """The paper's start for the paper's two-link arm, else zero clipped to the joint limits (rad or m)."""
    from peakforce_ros.scenarios.paper import PAPER_JOINT_NAMES, PAPER_Q_START

    if list(robot.joint_names) == list(PAPER_JOINT_NAMES) and robot.name == "two_link":
        return np.array(PAPER_Q_START, dtype=float)
    return np.clip(np.zeros(len(robot.joint_names)), robot.lower_limits, robot.upper_limits)


def publish_refusal(node, status_name: str, reason, points: int, start_tolerance: float) -> None:
    """Log a refused trajectory and publish ERROR ``status_name`` on ``node.diagnostics_publisher``."""
    node.get_logger().error(f"trajectory refused: {reason}")
    status = diagnostic_status(status_name, node.get_name(), DiagnosticStatus.ERROR, f"ERROR: trajectory refused: {reason}",
                               {"points": points, "start_tolerance": start_tolerance})
    array = DiagnosticArray(status=[status])
    array.header.stamp = node.get_clock().now().to_msg()
    node.diagnostics_publisher.publish(array)


class FakeArm(Node):
    def __init__(self, context=None):
        super().__init__("fake_arm", context=context)
        declare_parameters(self, FAKE_ARM_PARAMETERS)
        validate_initial(self, FAKE_ARM_PARAMETERS)
        joint_names = parameter_value(self, "joint_names")
        initial = parameter_value(self, "initial_positions")
        robot = None
        if not joint_names or initial is None:
            robot = load_robot_from_node(self)
            joint_names = joint_names or robot.joint_names
            if initial is None:
                initial = default_initial_positions(robot) if list(joint_names) == list(robot.joint_names) else np.zeros(len(joint_names))
        self.joint_names = list(joint_names)
        initial = np.array(initial, dtype=float)
        if len(initial) != len(self.joint_names):
            raise InvalidRequestError(
                f"initial_positions has {len(initial)} values but there are {len(self.joint_names)} joints {self.joint_names}"
            )
        self.controller = TrajectoryController(self.joint_names, initial, float(self.get_parameter("start_tolerance").value))
        self.controller_topic = self.get_parameter("controller_topic").value
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.publisher = self.create_publisher(JointState, "/joint_states", reliable)
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, "/diagnostics", reliable)
        self.create_subscription(JointTrajectory, self.controller_topic, self._on_trajectory, reliable)
        self.description_publisher = publish_own_robot_description(self, robot)
        rate = float(self.get_parameter("publish_rate").value)
        self.create_timer(1.0 / rate, self._publish)
        self._was_moving = False
        self.get_logger().info(
            f"ready: joints {self.joint_names} at {initial.tolist()}, {rate:g} Hz, controller topic {self.controller_topic}"
        )

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        now_ns = self.get_clock().now().nanoseconds
        stamp_ns = Time.from_msg(msg.header.stamp).nanoseconds
        try:
            trajectory = messages.trajectory_from_msg(msg)
            self.controller.accept(trajectory, now_ns * 1e-9, stamp_ns * 1e-9 if stamp_ns else None)
        except (PeakforceError, ValueError) as exc:  # refused: the arm keeps doing what it did
            publish_refusal(self, REFUSED_STATUS, exc, len(msg.points), self.controller.start_tolerance)
            return
        self.get_logger().info(f"executing a trajectory of {len(msg.points)} points, {trajectory.duration:.3f} s")

    def _publish(self) -> None:
        now = self.get_clock().now()
        state = self.controller.state(now.nanoseconds * 1e-9)
        if self._was_moving and not self.controller.running:
            self.get_logger().info(f"trajectory done, holding {state.positions.tolist()}")
        self._was_moving = self.controller.running
        msg = JointState()
        msg.header.stamp = now.to_msg()
        msg.name = self.joint_names
        msg.position = state.positions.tolist()
        msg.velocity = state.velocities.tolist()
        self.publisher.publish(msg)


def main(args=None):
    return run_node("fake_arm", FakeArm, args=args)


if __name__ == "__main__":
    sys.exit(main())
