"""SIGINT/SIGTERM as a flag, with nothing heavy imported.

A console entry point installs the flag first and only then imports its node
(rclpy and numpy take about a second to import): a Ctrl-C during those imports
would otherwise end in a KeyboardInterrupt traceback, and one landing inside
rclpy's import of its C extension is even reported as a false ImportError.
"""
from __future__ import annotations

import os
import signal
import threading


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
        # a launcher may have held them blocked until now (throw_system.processes): one
        # that came meanwhile is delivered here, to the handler just installed
        signal.pthread_sigmask(signal.SIG_UNBLOCK, (signal.SIGINT, signal.SIGTERM))
        return self

    def wake_on_signal(self, trigger) -> None:
        """Have trigger() called, from a thread of its own, the moment a signal comes.

        The handler above runs only once the main thread is back in Python, which a
        wait inside rcl is not: a wait woken by trigger() (a guard condition) ends at
        the signal, not at its timeout, so the wait can be long and an idle node
        cheap. Call from the main thread, after install()."""
        read_end, write_end = os.pipe()
        os.set_blocking(write_end, False)
        signal.set_wakeup_fd(write_end, warn_on_full_buffer=False)

        def watch():
            while os.read(read_end, 64):
                try:
                    trigger()
                except Exception:  # what it wakes is gone (a second Ctrl-C, at exit)
                    return

        threading.Thread(target=watch, name='signal wake', daemon=True).start()
