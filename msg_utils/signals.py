"""SIGINT/SIGTERM as a flag, with nothing heavy imported.

A console entry point installs the flag first and only then imports its node
(rclpy and numpy take about a second to import): a Ctrl-C during those imports
would otherwise end in a KeyboardInterrupt traceback, and one landing inside
rclpy's import of its C extension is even reported as a false ImportError.
"""
from __future__ import annotations

import signal


class SignalFlag:
    """Raised by SIGINT/SIGTERM; nodes look at it between units of work.

    A KeyboardInterrupt can land anywhere, even half-way through rclpy's own
    bookkeeping; a flag is looked at only where ending is safe, and the context
    stays valid so a node can still finish its work (write results, close a bag).
    """

    def __init__(self):
        self.signum = None

    def raised(self) -> bool:
        return self.signum is not None

    def install(self) -> 'SignalFlag':
        def handler(signum, _frame):
            self.signum = signum

        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGTERM, handler)
        return self
