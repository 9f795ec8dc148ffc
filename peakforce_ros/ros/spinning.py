"""Spin a node until shutdown, surviving exceptions that escape a callback.

rclpy's executors re-raise, from ``spin``, any exception that escaped a callback or the
middleware call that follows it (for example sending a response to a client that has gone).
:func:`spin_until_shutdown` logs such an exception and keeps spinning, so one bad message or one
vanished client never stops a node. Ctrl-C, SIGTERM-driven shutdown and context shutdown end it.
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from peakforce_ros.errors import PeakforceError


def spin_until_shutdown(node, executor) -> None:
    """Spin ``executor`` (with ``node`` added) until the node's context shuts down."""
    context = node.context
    while context.ok():
        try:
            executor.spin_once(timeout_sec=0.5)
        except (KeyboardInterrupt, ExternalShutdownException):
            raise
        except Exception as exc:  # keep serving: log and go on
            if not context.ok():
                break
            node.get_logger().error(f"a callback raised {type(exc).__name__}: {exc}; the node keeps running")


def run_node(node_name: str, make_node, make_executor=lambda node: SingleThreadedExecutor(), args=None) -> int:
    """The ``main`` of every executable: init, build the node, spin until shutdown, clean up.

    Returns 0 after Ctrl-C or shutdown, 2 when the node cannot start (bad parameters or robot
    description; the reason goes to stderr).
    """
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        executor = make_executor(node)
        executor.add_node(node)
        spin_until_shutdown(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (PeakforceError, ParameterException) as exc:
        print(f"{node_name}: cannot start: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        try:
            rclpy.try_shutdown()
        except RuntimeError:  # rclpy's SIGINT handler shut the context down at the same moment
            pass
    return 0
