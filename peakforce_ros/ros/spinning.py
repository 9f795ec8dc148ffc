"""Spin a node until shutdown, surviving exceptions that escape a callback.

rclpy's executors re-raise, from ``spin``, any exception that escaped a callback or the
middleware call that follows it (for example sending a response to a client that has gone).
:func:`spin_until_shutdown` logs such an exception and keeps spinning, so one bad message or one
vanished client never stops a node. Ctrl-C, SIGTERM-driven shutdown and context shutdown end it.
"""

from __future__ import annotations

from rclpy.executors import ExternalShutdownException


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
