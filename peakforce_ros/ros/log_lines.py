"""Log lines of a node without rclpy's caller lookup: the same rcutils call, for lines on a request's path.

rclpy's ``RcutilsLogger.log`` identifies its caller with ``inspect.getframeinfo`` and ``os.path.realpath``
(source-file look-ups, several per line): 0.2-0.4 ms of Python a line on this project's machines, before
the line is written. :func:`log_line` hands the message, with the caller's function, file and line taken
from its frame, to the same rcutils function that ``RcutilsLogger.log`` ends in, so the line goes where
every line of the node goes (console, ``/rosout``, the log file) with the same severity filter, in about
5 us. Without that function (another rclpy) it falls back to the logger.
"""

from __future__ import annotations

import sys

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.impl.logging_severity import LoggingSeverity

_RCUTILS_LOG = getattr(_rclpy, "rclpy_logging_rcutils_log", None)

INFO = LoggingSeverity.INFO
WARN = LoggingSeverity.WARN


def log_line(logger, severity: LoggingSeverity, message: str) -> None:
    """Log ``message`` at ``severity`` on ``logger`` (an rclpy node's ``get_logger()``), as ``logger.log`` would,
    naming the function, file and line of the caller."""
    if _RCUTILS_LOG is None:
        logger.log(message, severity)
        return
    if not logger.is_enabled_for(severity):
        return
    caller = sys._getframe(1)
    _RCUTILS_LOG(severity, logger.name, message, caller.f_code.co_name, caller.f_code.co_filename, caller.f_lineno)
