"""Behind a Fast DDS discovery server: who must see the whole graph, and the server itself.

With ROS_DISCOVERY_SERVER set, a participant is a client of the server and learns only
of the endpoints it matches: enough to call a listed service or to take a topic it
subscribes to, not enough to list the graph. A node that reads the graph (the
learner's discover_simulators and its recorder check, the recorder's all_topics, the
demo's watchers) is therefore a super client, which the server tells everything. The
variable is read when the participant is made (rclpy.init), so it is set before that.
"""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import time

SERVER_VARIABLE = 'ROS_DISCOVERY_SERVER'
SUPER_CLIENT_VARIABLE = 'ROS_SUPER_CLIENT'


def see_the_whole_graph(environ=os.environ) -> None:
    """Make this process a super client when it runs behind a discovery server (unless
    ROS_SUPER_CLIENT says otherwise already)."""
    if environ.get(SERVER_VARIABLE) and SUPER_CLIENT_VARIABLE not in environ:
        environ[SUPER_CLIENT_VARIABLE] = 'TRUE'


def free_udp_port(host: str = '127.0.0.1') -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


class DiscoveryServer:
    """`fastdds discovery` (Fast DDS's server, from the wheels) on host:port, in its own
    process; end() stops it. Nodes reach it with ROS_DISCOVERY_SERVER=address."""

    def __init__(self, host: str = '127.0.0.1', port: int | None = None, server_id: int = 0,
                 prefix: list[str] | None = None, stdout=subprocess.DEVNULL):
        self.host, self.port = host, port or free_udp_port(host)
        self.address = f'{host}:{self.port}'
        cmd = [*(prefix or []), 'fastdds', 'discovery', '-i', str(server_id), '-l', host,
               '-p', str(self.port)]
        try:
            self.proc = subprocess.Popen(cmd, stdout=stdout, stderr=subprocess.STDOUT,
                                         stdin=subprocess.DEVNULL, start_new_session=True)
        except OSError as exc:
            raise RuntimeError(f'cannot start the discovery server ({" ".join(cmd)}): '
                               f'{exc.strerror}; is the venv active (source env.sh)?') from None

    def running(self) -> bool:
        return self.proc.poll() is None

    def wait_started(self, seconds: float = 1.0) -> bool:
        """False if it exits within `seconds` (a port in use, a bad address)."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            if not self.running():
                return False
            time.sleep(0.05)
        return self.running()

    def end(self, timeout: float = 5.0) -> int:
        """Stop it, the server binary that the `fastdds` script starts included."""
        for sig in (signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.proc.wait(timeout)
                break
            except subprocess.TimeoutExpired:
                continue
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)  # what the script left behind
        except ProcessLookupError:
            pass
        return self.proc.wait()
