"""Node `fake_arm` (executable `fake_arm`): placeholder until its behaviour lands; starts, spins, stops on SIGINT."""

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def main(args=None):
    rclpy.init(args=args)
    node = Node("fake_arm")
    node.get_logger().info("started")
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
