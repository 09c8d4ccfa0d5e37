"""Hosts on one machine: Linux network namespaces on one bridge, for the tests and the
bench of a fleet (root and iproute2 needed).

Host i is namespace <tag>h<i> with one veth, address 198.18.<subnet>.<i + 1>/24; the
other ends of the veths are ports of bridge br0 in a switch namespace <tag>sw. Each
host has its loopback up and a multicast route on its veth. Processes started in a
host reach the others over UDP only if Fast DDS's shared-memory transport is off
(FASTDDS_BUILTIN_TRANSPORTS=UDPv4, which host_env() sets): else they meet through
/dev/shm and the links prove nothing.
"""
from __future__ import annotations

import os
import shutil
import subprocess


class NetnsError(RuntimeError):
    pass


def can_make_hosts() -> str:
    """'' if this process can make network namespaces, else why not."""
    if os.geteuid() != 0:
        return 'network namespaces need root'
    if shutil.which('ip') is None:
        return 'network namespaces need iproute2 (ip)'
    return ''


def ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    result = subprocess.run(['ip', *args], capture_output=True, text=True, timeout=20)
    if check and result.returncode != 0:
        raise NetnsError(f'ip {" ".join(args)}: {result.stderr.strip()}')
    return result


def host_env(base=None, **extra: str) -> dict:
    """The environment of a process on a host: UDP only, discovery not kept to the
    host's own loopback."""
    env = {k: v for k, v in (base or os.environ).items()
           if k != 'ROS_AUTOMATIC_DISCOVERY_RANGE'}
    env['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
    env.update(extra)
    return env


class Hosts:
    """`count` hosts on one bridge; a context manager that removes them, pass or fail."""

    def __init__(self, count: int, tag: str | None = None, subnet: int | None = None):
        if not 1 <= count <= 200:
            raise ValueError(f'1 to 200 hosts, not {count}')
        self.count = count
        self.tag = tag or f'bt{os.getpid() % 100000}'
        self.subnet = subnet if subnet is not None else os.getpid() % 250
        self.switch = f'{self.tag}sw'
        self.made: list[str] = []

    def name(self, i: int) -> str:
        return f'{self.tag}h{i}'

    def address(self, i: int) -> str:
        return f'198.18.{self.subnet}.{i + 1}'

    def port(self, i: int) -> str:
        """The switch's end of host i's link."""
        return f'{self.tag}p{i}'

    def __enter__(self) -> 'Hosts':
        try:
            self._make()
        except BaseException:
            self.remove()
            raise
        return self

    def _make(self) -> None:
        ip('netns', 'add', self.switch)
        self.made.append(self.switch)
        ip('-n', self.switch, 'link', 'add', 'br0', 'type', 'bridge')
        ip('-n', self.switch, 'link', 'set', 'br0', 'up')
        for i in range(self.count):
            host, veth, port = self.name(i), f'{self.tag}v{i}', self.port(i)
            ip('netns', 'add', host)
            self.made.append(host)
            ip('link', 'add', veth, 'type', 'veth', 'peer', 'name', port)
            ip('link', 'set', veth, 'netns', host)
            ip('link', 'set', port, 'netns', self.switch)
            ip('-n', self.switch, 'link', 'set', port, 'master', 'br0')
            ip('-n', self.switch, 'link', 'set', port, 'up')
            ip('-n', host, 'addr', 'add', f'{self.address(i)}/24', 'dev', veth)
            ip('-n', host, 'link', 'set', 'lo', 'up')
            ip('-n', host, 'link', 'set', veth, 'up')
            ip('-n', host, 'route', 'add', '224.0.0.0/4', 'dev', veth)

    def command(self, i: int, cmd: list[str]) -> list[str]:
        """cmd run in host i."""
        return ['ip', 'netns', 'exec', self.name(i), *cmd]

    def simulators(self, first: int, per_host: int, start, params=None) -> tuple[list, list[str]]:
        """per_host throw_sim nodes on each host from `first` on, in namespaces
        /h<host>_<k>, each started by start(name, params, extra_args=..., program=...)
        (a NodeProcess, or a test's start_node); (the processes, their services)."""
        from throw_contract.names import EVALUATE
        from throw_sim.interface import NAMES as SIM
        from throw_system.processes import executable

        procs, services = [], []
        try:
            for h in range(first, self.count):
                for k in range(per_host):
                    ns = f'/h{h}_{k}'
                    services.append(SIM.resolved_service(EVALUATE, ns))
                    procs.append(start('throw_sim', params, extra_args=['-r', f'__ns:={ns}'],
                                       program=self.command(h, [executable('throw_sim')])))
        except BaseException:
            for proc in procs:  # a process outlives its namespace: stop what was started
                proc.end()
            raise
        return procs, services

    def cut(self, i: int) -> None:
        """Host i's link down, at the switch: its processes stay up, unreachable."""
        ip('-n', self.switch, 'link', 'set', self.port(i), 'down')

    def remove(self) -> None:
        for name in reversed(self.made):
            ip('netns', 'del', name, check=False)
        self.made.clear()

    def __exit__(self, *exc) -> None:
        self.remove()
