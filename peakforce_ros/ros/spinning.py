"""Spin a node until shutdown, surviving exceptions that escape a callback.

rclpy's executors re-raise, from ``spin``, any exception that escaped a callback or the
middleware call that follows it (for example sending a response to a client that has gone).
:func:`spin_until_shutdown` logs such an exception and keeps spinning, so one bad message or one
vanished client never stops a node. SIGINT (Ctrl-C), SIGTERM and context shutdown end it.

:func:`run_node` handles SIGINT and SIGTERM itself (not through rclpy's handler, which shuts the
context down under running callbacks): the signal ends the spin loop, then the node's ``stop(executor)``,
if it has one, finishes its work while the context is still up (the planner answers the requests it
is still planning), and only then is the node destroyed.
"""

from __future__ import annotations

import signal
import sys
import threading

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from peakforce_ros.errors import PeakforceError


#: Longest wait (s) of one spin, hence the longest delay before a signal is noticed.
SPIN_PERIOD_S = 0.2


def spin_until_shutdown(node, executor, stop: threading.Event | None = None) -> None:
    """Spin ``executor`` (with ``node`` added) until the node's context shuts down or ``stop`` is set."""
    context = node.context
    while context.ok() and not (stop is not None and stop.is_set()):
        try:
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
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
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    node = executor = None

    def on_signal(signum, frame):
        stop.set()

    previous = {signum: signal.signal(signum, on_signal) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        node = make_node()
        executor = make_executor(node)
        executor.add_node(node)
        spin_until_shutdown(node, executor, stop)
        if hasattr(node, "stop") and node.context.ok():
            node.stop(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (PeakforceError, ParameterException) as exc:
        print(f"{node_name}: cannot start: {exc}", file=sys.stderr)
        return 2
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        if node is not None:
            node.destroy_node()
        try:
            rclpy.try_shutdown()
        except RuntimeError:  # rclpy's SIGINT handler shut the context down at the same moment
            pass
    return 0
