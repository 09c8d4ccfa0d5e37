"""Starting the package's nodes as separate processes, and stopping them cleanly.

Used by the demo (the PyPI platform has no `launch`), the tests and the benchmarks,
so all three run the installed executables the same way.
"""
from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

PACKAGE = 'ball_throw'


ENDING = (signal.SIGINT, signal.SIGTERM)


def _hold_signals():
    """In the child, before exec: SIGINT and SIGTERM blocked until the node's flag is
    installed (msg_utils.signals unblocks them then).

    A blocked signal is kept pending by the kernel, across exec, until it is
    unblocked, and then delivered to the node's own handler: a Ctrl-C or SIGTERM in
    the first tenth of a second (the interpreter's start-up, before any of our code
    runs) neither ends in a KeyboardInterrupt traceback nor is lost, as it was when
    SIGINT was ignored until then.
    """
    signal.pthread_sigmask(signal.SIG_BLOCK, ENDING)


class MissingExecutable(RuntimeError):
    pass


def executable(name: str) -> str:
    """Path of an installed executable of the package (what `ros2 run ball_throw NAME` runs)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = get_package_prefix(PACKAGE)
    except (PackageNotFoundError, ValueError):
        raise MissingExecutable(f'package {PACKAGE} is not in the ament index: build it '
                                '(make build) and source env.sh') from None
    path = Path(prefix) / 'lib' / PACKAGE / name
    if not os.access(path, os.X_OK):
        raise MissingExecutable(f'{path} is missing: rebuild with make build')
    return str(path)


def ros_args(params: dict | None = None, extra: list[str] | None = None) -> list[str]:
    """--ros-args -p name:=value ... for a parameter dict."""
    args = ['--ros-args']
    for name, value in (params or {}).items():
        if isinstance(value, bool):
            value = 'true' if value else 'false'
        elif value == '':
            value = "''"
        elif isinstance(value, (list, tuple)):
            value = '[' + ', '.join(f'"{v}"' if isinstance(v, str) else repr(float(v))
                                    for v in value) + ']'
        args += ['-p', f'{name}:={value}']
    return args + list(extra or [])


class NodeProcess:
    """One node in its own process; a context manager that always stops it."""

    def __init__(self, name: str, params: dict | None = None, extra_args=None, env=None,
                 stdout=None, stderr=None, program: list[str] | None = None):
        """program: the command of a node that is not one of the package's executables
        (a user's own server), instead of the installed executable `name`."""
        self.name = name
        self.cmd = (program or [executable(name)]) + ros_args(params, extra_args)
        # a program of someone else's would never unblock them: it starts as a shell's would
        self.proc = subprocess.Popen(self.cmd, env=env, stdout=stdout, stderr=stderr,
                                     stdin=subprocess.DEVNULL, start_new_session=True,
                                     preexec_fn=None if program else _hold_signals)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def wait(self, timeout: float | None = None) -> int:
        return self.proc.wait(timeout)

    def end(self, sig=signal.SIGINT, timeout: float = 10.0) -> int:
        """Send sig (a node still starting up gets it once its handler exists) and wait;
        kill the process group if it does not end in time."""
        deadline = time.monotonic() + timeout
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        return self.proc.returncode

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.end()
