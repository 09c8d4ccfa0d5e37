"""Two hosts on one machine: a simulator in one network namespace, the learner in
another, joined by a veth pair only, DDS over UDP on that link (no shared memory)."""
import json
import os
import shutil
import signal
import subprocess
import time

import pytest

from support import em_reference
from throw_system.processes import executable

pytestmark = pytest.mark.ros


def ip(*args, check=True):
    return subprocess.run(['ip', *args], capture_output=True, text=True, check=check, timeout=20)


@pytest.fixture
def two_hosts():
    """Namespaces A and B joined by a veth pair with 198.18.x.1/30 and .2/30, and a
    multicast route for DDS discovery; removed at teardown, pass or fail."""
    if os.geteuid() != 0 or shutil.which('ip') is None:
        pytest.skip('network namespaces need root and iproute2 (ip)')
    tag = f'{os.getpid() % 100000}'
    a, b, va, vb = f'bta{tag}', f'btb{tag}', f'vta{tag}', f'vtb{tag}'
    subnet = f'198.18.{os.getpid() % 250}'
    try:
        ip('netns', 'add', a)
    except (subprocess.CalledProcessError, OSError) as exc:
        pytest.skip(f'cannot make network namespaces here: {getattr(exc, "stderr", exc)}')
    try:
        ip('netns', 'add', b)
        ip('link', 'add', va, 'type', 'veth', 'peer', 'name', vb)
        ip('link', 'set', va, 'netns', a)
        ip('link', 'set', vb, 'netns', b)
        for ns, dev, address in ((a, va, f'{subnet}.1/30'), (b, vb, f'{subnet}.2/30')):
            ip('-n', ns, 'addr', 'add', address, 'dev', dev)
            ip('-n', ns, 'link', 'set', 'lo', 'up')
            ip('-n', ns, 'link', 'set', dev, 'up')
            ip('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', dev)
        yield a, b, vb
    finally:
        ip('netns', 'del', a, check=False)
        ip('netns', 'del', b, check=False)


def host_env():
    env = {k: v for k, v in os.environ.items() if k != 'ROS_AUTOMATIC_DISCOVERY_RANGE'}
    env['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'  # else the sides meet through /dev/shm
    return env


def start_in(ns, name, params, log):
    args = ['ip', 'netns', 'exec', ns, executable(name), '--ros-args']
    for key, value in params.items():
        args += ['-p', f'{key}:={value}']
    return subprocess.Popen(args, env=host_env(), stdout=log, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, start_new_session=True)


def test_learner_and_simulator_on_two_hosts(two_hosts, tmp_path):
    a, b, vb = two_hosts
    logs = [open(tmp_path / f'{n}.log', 'w+') for n in ('sim', 'learner', 'cut')]
    procs = []
    try:
        procs.append(start_in(a, 'throw_sim', {}, logs[0]))
        learner = start_in(b, 'throw_learner', {'output_dir': str(tmp_path), 'run_name': 'far',
                                                'max_iterations': 10, 'tolerance': 0.0,
                                                'service_timeout': 30.0}, logs[1])
        procs.append(learner)
        assert learner.wait(timeout=90) == 0, open(tmp_path / 'learner.log').read()
        result = json.loads((tmp_path / 'far' / 'result.json').read_text())
        assert (result['mean_returns'], result['final_mean']) == em_reference(10)
        # the link is what carried it: with B's end down, the simulator is not found
        ip('-n', b, 'link', 'set', vb, 'down')
        cut = start_in(b, 'throw_learner', {'output_dir': str(tmp_path), 'run_name': 'cut',
                                            'service_timeout': 3.0}, logs[2])
        procs.append(cut)
        assert cut.wait(timeout=60) == 1
        assert 'did not appear within 3.0 s' in open(tmp_path / 'cut.log').read()
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
        for log in logs:
            log.close()
        time.sleep(0.1)
