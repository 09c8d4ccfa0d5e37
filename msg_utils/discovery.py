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


def server_list_problem(text: str) -> str:
    """Why a ROS_DISCOVERY_SERVER value names no server Fast DDS can reach ('' if it
    does): a ;-separated list, one entry per server id (empty entries allowed), each
    HOST or HOST:PORT with HOST an IPv4 address, [an IPv6 address] or a name this host
    resolves. Fast DDS itself logs a bad entry and goes on, unable to discover anything."""
    import ipaddress
    import re

    entries = [e.strip() for e in text.split(';')]
    if not any(entries):
        return 'names no server (expected HOST:PORT[;HOST:PORT...])'
    for entry in entries:
        if not entry:
            continue
        m = re.fullmatch(r'(?:\[(?P<v6>[0-9A-Fa-f:.]+)\]|(?P<host>[^:\[\]\s]+))(?::(?P<port>\d+))?',
                         entry)
        if m is None:
            return f'{entry!r} is not HOST[:PORT]'
        if m['port'] is not None and not 1 <= int(m['port']) <= 65535:
            return f'{entry!r}: the port must be 1 to 65535'
        host = m['v6'] or m['host']
        try:
            ipaddress.ip_address(host)
            continue
        except ValueError:
            if m['v6']:
                return f'{entry!r}: {host} is not an IPv6 address'
        try:
            socket.getaddrinfo(host, None)
        except (socket.gaierror, UnicodeError):
            return f'{entry!r}: {host} is not an address, nor a name this host resolves'
    return ''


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
