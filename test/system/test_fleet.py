"""A fleet behind a Fast DDS discovery server: on this host, and on eight hosts (network
namespaces on one bridge, UDP only) with four simulators each, the learner and the
server on a ninth."""
import json
import re
import subprocess
import sys
import time

import pytest

from msg_utils.discovery import SERVER_VARIABLE, DiscoveryServer
from throw_learner.algorithms import make_algorithm, run
from throw_contract.names import EVALUATE
from throw_sim.interface import NAMES as SIM
from throw_sim.model import BatchEvaluator
from throw_system.netns import Hosts, can_make_hosts, host_env
from throw_system.processes import executable

pytestmark = pytest.mark.ros

FOUND = re.compile(r'found a simulator: (\S+)')


def reference(iterations, rows):
    algo = make_algorithm('em', dim=10, seed=0, max_iterations=iterations, tolerance=0.0,
                          num_samples=rows)
    run(algo, BatchEvaluator())
    return [h.mean_return for h in algo.history], algo.mean.tolist()


def outcome(tmp_path, name):
    result = json.loads((tmp_path / name / 'result.json').read_text())
    return result['mean_returns'], result['final_mean']


def serving(procs, timeout):
    """Wait until every simulator says it serves."""
    deadline = time.monotonic() + timeout
    for proc in procs:
        while True:
            proc.log.seek(0)
            if 'serving' in proc.log.read():
                break
            assert proc.proc.poll() is None and time.monotonic() < deadline, 'a simulator failed'
            time.sleep(0.1)


def finished(proc, timeout):
    code = proc.wait(timeout)
    proc.log.seek(0)
    return code, proc.log.read()


@pytest.fixture
def server():
    found = DiscoveryServer('127.0.0.1')
    try:
        assert found.wait_started(0.5), 'the discovery server did not start'
        yield found
    finally:
        found.end()


def test_behind_a_discovery_server_the_learner_finds_every_simulator(start_node, tmp_path,
                                                                     server):
    env = host_env(**{SERVER_VARIABLE: server.address})
    names = [f'/ds_{i}' for i in range(4)]
    # 4 ms a rollout: the run outlasts the first looks at the graph
    serving([start_node('throw_sim', {'real_time_factor': 250.0},
                        extra_args=['-r', f'__ns:={ns}'], env=env) for ns in names], 60)
    learner = start_node('throw_learner', {
        'output_dir': str(tmp_path), 'run_name': 'found', 'discover_simulators': True,
        'evaluate_services': [SIM.resolved_service(EVALUATE, names[0])],
        'max_iterations': 10, 'tolerance': 0.0, 'service_timeout': 30.0}, env=env)
    code, log = finished(learner, 90)
    assert code == 0, log
    assert set(FOUND.findall(log)) == {SIM.resolved_service(EVALUATE, ns) for ns in names[1:]}, log
    assert outcome(tmp_path, 'found') == reference(10, 25)


def test_the_demo_runs_behind_its_own_discovery_server(tmp_path):
    proc = subprocess.run(
        [sys.executable, '-m', 'throw_system.demo', '--sims', '2', '--discovery-server',
         '--results', str(tmp_path / 'results'), '--bags', str(tmp_path / 'bags'),
         '-p', 'max_iterations:=5', '-p', 'run_name:=fleet'],
        capture_output=True, text=True, timeout=120, env=host_env())
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'discovery server on 127.0.0.1:' in proc.stdout
    result = json.loads((tmp_path / 'results' / 'fleet' / 'result.json').read_text())
    assert result['mean_returns'] == reference(5, 25)[0]
    topics = subprocess.run([executable('throw_replay'), 'info', str(tmp_path / 'bags' / 'fleet')],
                            capture_output=True, text=True, timeout=60).stdout
    # the recorder saw both simulators' services through the server
    assert '/sim_1/throw_sim/evaluate/_service_event' in topics, topics


HOSTS, PER_HOST, ROWS = 8, 4, 100


@pytest.fixture
def fleet():
    """Nine hosts on one bridge: the discovery server on host 0, the simulators on
    1 ... 8; removed at teardown, pass or fail."""
    why = can_make_hosts()
    if why:
        pytest.skip(why)
    with Hosts(HOSTS + 1) as hosts:
        server = DiscoveryServer(hosts.address(0), port=11811, prefix=hosts.command(0, []))
        try:
            assert server.wait_started(0.5), 'the discovery server did not start'
            yield hosts, server
        finally:
            server.end()


def test_32_simulators_on_8_hosts_behind_a_discovery_server(start_node, tmp_path, fleet):
    hosts, server = fleet
    env = host_env(**{SERVER_VARIABLE: server.address})
    sims, services = hosts.simulators(1, PER_HOST, lambda name, params, **kw: start_node(
        name, params, env=env, **kw), {'real_time_factor': 250.0})
    serving(sims, 120)

    def learner(name, **params):
        return start_node('throw_learner', {
            'output_dir': str(tmp_path), 'run_name': name, 'num_samples': ROWS,
            'tolerance': 0.0, 'service_timeout': 90.0, **params}, env=env,
            program=hosts.command(0, [executable('throw_learner')]))

    expected = reference(30, ROWS)
    code, log = finished(learner('listed', evaluate_services=services, max_iterations=30), 240)
    assert code == 0, log
    assert outcome(tmp_path, 'listed') == expected

    code, log = finished(learner('found', discover_simulators=True, max_iterations=30,
                                 evaluate_services=services[:1]), 240)
    assert code == 0, log
    assert set(FOUND.findall(log)) == set(services[1:]), log
    assert outcome(tmp_path, 'found') == expected

    # host 1's link cut after a few iterations: its four simulators never answer again
    cut = learner('cut', evaluate_services=services, max_iterations=60, call_timeout=5.0)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        cut.log.seek(0)
        if 'iteration   5:' in cut.log.read():
            break
        time.sleep(0.05)
    assert cut.proc.poll() is None, 'the run ended before the cut'
    hosts.cut(1)
    code, log = finished(cut, 240)
    assert code == 0, log
    assert outcome(tmp_path, 'cut') == reference(60, ROWS)
    # the cut was real: host 1's simulators are out of reach from the learner's host
    code, log = finished(learner('beyond', evaluate_services=services[:PER_HOST],
                                 max_iterations=1, service_timeout=5.0), 60)
    assert code == 1, log
