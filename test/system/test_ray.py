"""The Ray backend: a sweep's trials as Ray tasks, on a cluster started for the run or on
one of a head and two worker nodes on their own addresses (network namespaces joined by
a bridge, as three hosts would be), one of which is killed mid-sweep. Every result is
bit for bit the local run's."""
import csv
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from throw_system.netns import Hosts, can_make_hosts

ROOT = Path(__file__).resolve().parents[2]
GRID = """name: {name}
trials: 4
seed: 3
num_samples: 25
max_iterations: {iterations}
engine: {engine}
configurations:
  em:    {{label: "EM", algorithm: em, params: {{lam: 7.0}}}}
  cmaes: {{label: "CMA-ES", algorithm: cmaes, params: {{sigma: 100.0}}}}
figures:
  both: {{title: "both", configurations: [em, cmaes]}}
"""


def needs_ray():
    """Ray, which `make test` installs (make ray); a run of pytest without it skips these
    tests, except under CI, where they must run."""
    try:
        import ray  # noqa: F401
    except ImportError:
        if os.environ.get('CI'):
            pytest.fail('the Ray backend\'s tests need Ray under CI: make ray')
        pytest.skip('Ray is not installed: make ray')


@pytest.fixture(autouse=True)
def own_ray_token(tmp_path, monkeypatch):
    """Ray authenticates with a token, kept in ~/.ray/auth_token unless RAY_AUTH_TOKEN_PATH
    names another file: each test's clusters and drivers share one of their own, so that
    tests that run at once do not replace each other's."""
    token = tmp_path / 'ray_auth_token'
    token.write_text(secrets.token_hex(32))
    token.chmod(0o600)
    monkeypatch.setenv('RAY_AUTH_TOKEN_PATH', str(token))


def grid_file(folder: Path, name: str, iterations: int, engine: str = 'mujoco') -> Path:
    path = folder / f'{name}.yaml'
    path.write_text(GRID.format(name=name, iterations=iterations, engine=engine))
    return path


def sweep(*args, prefix=(), **kw):
    return subprocess.Popen([*prefix, sys.executable, '-m', 'throw_experiments', *map(str, args),
                             '--quiet'], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, **kw)


def finished(proc, timeout=300) -> str:
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    assert proc.returncode == 0, err[-3000:]
    return err


def results_of(folder: Path) -> tuple:
    """What two runs of one grid must agree on: every trial's numbers but its wall time,
    the summary's rows but their wall-time column, and the figures."""
    runs = [{k: v for k, v in r.items() if k != 'wall_time_s'}
            for r in json.loads((folder / 'runs.json').read_text())]
    with open(folder / 'summary.csv') as f:
        rows = [{k: v for k, v in r.items() if k != 'wall_time_s'} for r in csv.DictReader(f)]
    figures = {p.name: p.read_bytes() for p in folder.glob('*.png')}
    return runs, rows, (folder / 'both.csv').read_text(), figures


def test_a_local_ray_cluster_gives_the_local_runs_results(tmp_path):
    needs_ray()
    path = grid_file(tmp_path, 'tiny', 30, engine='hw4')
    finished(sweep(path, '--jobs', '1', '--out', tmp_path / 'here'))
    err = finished(sweep(path, '--backend', 'ray', '--jobs', '2', '--out', tmp_path / 'ray'))
    assert 'Traceback' not in err
    assert results_of(tmp_path / 'ray' / 'tiny') == results_of(tmp_path / 'here' / 'tiny')
    assert 'backend ray' in (tmp_path / 'ray' / 'tiny' / 'summary.md').read_text()


def test_an_address_nothing_answers_at_and_a_missing_ray_are_clear_errors(tmp_path):
    needs_ray()
    path = grid_file(tmp_path, 'tiny', 2)
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    start = time.monotonic()
    proc = sweep(path, '--backend', 'ray', '--address', f'127.0.0.1:{port}', '--out', tmp_path)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1 and 'no Ray head answers there' in err, err
    assert 'Traceback' not in err and time.monotonic() - start < 60
    proc = sweep(path, '--backend', 'ray', '--address', 'nowhere', '--out', tmp_path)
    assert proc.wait(timeout=60) == 1 and 'expected HOST:PORT' in proc.stderr.read()
    fake = tmp_path / 'no_ray' / 'ray'
    fake.mkdir(parents=True)
    (fake / '__init__.py').write_text('raise ImportError("no Ray here")\n')
    env = {**os.environ, 'PYTHONPATH': f'{fake.parent}:{os.environ.get("PYTHONPATH", "")}'}
    proc = sweep(path, '--backend', 'ray', '--out', tmp_path, env=env)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1 and 'make ray' in err and 'Traceback' not in err, err


@pytest.fixture
def three_hosts():
    """A head and two worker hosts (throw_system.netns), removed at teardown, pass or
    fail: [(its namespace command prefix, its address)] for each."""
    why = can_make_hosts()
    if why:
        pytest.skip(why)
    with Hosts(3) as hosts:
        yield [(hosts.command(i, []), hosts.address(i)) for i in range(3)]


# The head notices a lost node within a few seconds, not Ray's default half a minute.
HEALTH = {'RAY_health_check_period_ms': '1000', 'RAY_health_check_timeout_ms': '1000',
          'RAY_health_check_failure_threshold': '3', 'RAY_USAGE_STATS_ENABLED': '0'}


class RayNode:
    """`ray start --block` (after `prefix`: a host's command prefix, or none), in a
    session of its own: stopping it stops every process of the node (raylet, object
    store, workers)."""

    def __init__(self, prefix: list, args: list, log: Path):
        # Ray's sockets live under the temp dir: a short path keeps them under 108 bytes
        self.temp = tempfile.mkdtemp(prefix='/tmp/btray')
        self.log = open(log, 'w')
        ray = Path(sys.executable).with_name('ray')
        self.proc = subprocess.Popen(
            [*prefix, str(ray), 'start', '--block',
             f'--temp-dir={self.temp}', '--object-store-memory=100000000', *args],
            env={**os.environ, **HEALTH},
            stdout=self.log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True)

    def kill(self):
        with_signal(self.proc, signal.SIGKILL)
        # a process that left the session (none should) still names the node's folder
        subprocess.run(['pkill', '-9', '-f', self.temp], check=False)

    def close(self):
        if self.proc.poll() is None:
            with_signal(self.proc, signal.SIGTERM)
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                pass
        self.kill()
        self.proc.wait()
        self.log.close()
        shutil.rmtree(self.temp, ignore_errors=True)


def with_signal(proc, sig):
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass


CPUS = """import sys, time, ray
ray.init(address=sys.argv[1], logging_level='error', log_to_driver=False)
deadline = time.monotonic() + 90
while ray.cluster_resources().get('CPU', 0) < int(sys.argv[2]) and time.monotonic() < deadline:
    time.sleep(0.5)
sys.exit(0 if ray.cluster_resources().get('CPU', 0) >= int(sys.argv[2]) else 1)
"""


def test_a_sweep_on_three_hosts_survives_a_lost_worker_node(three_hosts, tmp_path):
    """The head runs no trial (0 CPUs); each worker node has one. Worker node A is
    killed (every process of it, as a host that fails) once the first trial has ended,
    while both nodes run trials: Ray runs A's trial again on B, and the sweep's results
    are the local run's bit for bit."""
    needs_ray()
    (head, head_ip), *workers = three_hosts
    path = grid_file(tmp_path, 'cluster', 12)
    local = sweep(path, '--jobs', '1', '--out', tmp_path / 'here')
    address = f'{head_ip}:6379'
    nodes = [RayNode(head, ['--head', f'--node-ip-address={head_ip}', '--port=6379',
                            '--num-cpus=0', '--include-dashboard=false',
                            '--disable-usage-stats'], tmp_path / 'head.log')]
    try:
        time.sleep(3)
        for i, (prefix, worker_ip) in enumerate(workers):
            nodes.append(RayNode(prefix, [f'--address={address}', f'--node-ip-address={worker_ip}',
                                      '--num-cpus=1'], tmp_path / f'worker{i}.log'))
        ready = subprocess.run([*head, sys.executable, '-c', CPUS, address,
                                '2'], env={**os.environ, **HEALTH}, timeout=150)
        assert ready.returncode == 0, (tmp_path / 'head.log').read_text()[-2000:]
        run = sweep(path, '--backend', 'ray', '--address', address, '--out', tmp_path / 'ray',
                    prefix=head)
        trials = tmp_path / 'ray' / 'cluster' / 'trials'
        deadline = time.monotonic() + 240
        while not list(trials.glob('*.json')) and time.monotonic() < deadline \
                and run.poll() is None:
            time.sleep(0.05)
        nodes[1].kill()
        written = len(list(trials.glob('*.json')))
        assert 1 <= written < 8, f'{written} of 8 trials were written when the node was killed'
        err = finished(run, timeout=300)
        assert 'Traceback' not in err
        gcs = ''.join(p.read_text() for p in Path(nodes[0].temp).glob('session_*/logs/gcs_server.out'))
        assert f'address: {workers[0][1]}' in gcs and 'marked dead' in gcs, 'the head never lost A'
        finished(local)
        assert len(list(trials.glob('*.json'))) == 8
        assert results_of(tmp_path / 'ray' / 'cluster') == results_of(tmp_path / 'here' / 'cluster')
    finally:
        for node in reversed(nodes):
            node.close()
        if local.poll() is None:
            local.kill()
            local.wait()


def test_a_cluster_whose_token_the_sweep_lacks_is_refused_in_one_line(tmp_path):
    """A head started with this test's token; the sweep has another one, or none."""
    needs_ray()
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    head = RayNode([], ['--head', '--node-ip-address=127.0.0.1', f'--port={port}',
                          '--num-cpus=1', '--include-dashboard=false', '--disable-usage-stats'],
                   tmp_path / 'head.log')
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                socket.create_connection(('127.0.0.1', port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.2)
        path = grid_file(tmp_path, 'tiny', 2, engine='hw4')
        other = tmp_path / 'other_token'
        other.write_text(secrets.token_hex(32))
        for token in (other, tmp_path / 'no_such_token'):
            proc = sweep(path, '--backend', 'ray', '--address', f'127.0.0.1:{port}', '--out',
                         tmp_path / 'out', env={**os.environ, 'RAY_AUTH_TOKEN_PATH': str(token)})
            out, err = proc.communicate(timeout=120)
            assert proc.returncode == 1, err[-2000:]
            assert 'cannot join the cluster' in err and 'token' in err.lower(), err[-2000:]
            assert 'Traceback' not in err
        assert not (tmp_path / 'out' / 'tiny' / 'trials').exists() or \
            not list((tmp_path / 'out' / 'tiny' / 'trials').iterdir())
    finally:
        head.close()
