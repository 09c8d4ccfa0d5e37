"""A node's logger without rclpy's cost per call.

rclpy's RcutilsLogger.log() names its caller with inspect.getframeinfo(), which reads
the caller's source line from its file: about 0.6 ms a call here, more than a round
trip to a simulator. A learner logs a line per iteration, so its logger goes through
FastLogger, which takes the caller's function, file and line from the frame itself and
hands the message to the same rcutils call (stderr and /rosout as before).
"""
from __future__ import annotations

import sys

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.logging import LoggingSeverity


class FastLogger:
    """debug/info/warning/error of a node's logger (no rclpy log filters)."""

    def __init__(self, logger):
        self.logger = logger
        self.name = logger.name

    def _log(self, severity: LoggingSeverity, message: str) -> bool:
        if not self.logger.is_enabled_for(severity):
            return False
        caller = sys._getframe(2)
        _rclpy.rclpy_logging_rcutils_log(severity, self.name, str(message),
                                         caller.f_code.co_name, caller.f_code.co_filename,
                                         caller.f_lineno)
        return True

    def debug(self, message: str) -> bool:
        return self._log(LoggingSeverity.DEBUG, message)

    def info(self, message: str) -> bool:
        return self._log(LoggingSeverity.INFO, message)

    def warning(self, message: str) -> bool:
        return self._log(LoggingSeverity.WARN, message)

    def error(self, message: str) -> bool:
        return self._log(LoggingSeverity.ERROR, message)
