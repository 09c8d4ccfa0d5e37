"""Starting the package's nodes as separate processes, and stopping them cleanly.

Used by the demo (the PyPI platform has no `launch`), the tests and the benchmarks,
so all three run the installed executables the same way.
"""
from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

PACKAGE = 'ball_throw'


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
                 stdout=None, stderr=None):
        self.name = name
        self.cmd = [executable(name)] + ros_args(params, extra_args)
        self.proc = subprocess.Popen(self.cmd, env=env, stdout=stdout, stderr=stderr,
                                     stdin=subprocess.DEVNULL, start_new_session=True)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def wait(self, timeout: float | None = None) -> int:
        return self.proc.wait(timeout)

    def end(self, sig=signal.SIGINT, timeout: float = 10.0) -> int:
        """Send sig and wait; kill the process group if it does not end in time."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        return self.proc.returncode

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.end()
