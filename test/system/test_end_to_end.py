"""Both nodes as separate processes over DDS, as `make demo` runs them."""
import json
import signal
import time

import pytest

from ball_throw_interfaces.msg import LearningProgress
from msg_utils import qos
from msg_utils.params import defaults
from support import output_of
from throw_learner.algorithms import ALGORITHMS, CONTEXTUAL_NAMES, make_algorithm, run
from throw_learner.interface import PARAMS, algorithm_from
from throw_learner.run_folder import CURVE_FILE, RESULT_FILE, THROW_FILE
from throw_sim.interface import DEFAULT_CONTEXT_REGION
from throw_sim.model import BatchEvaluator

pytestmark = pytest.mark.ros


def learn(start_node, tmp_path, run_name, timeout=60, **params):
    proc = start_node('throw_learner', {'output_dir': str(tmp_path / 'results'),
                                        'run_name': run_name, **params})
    code = proc.wait(timeout=timeout)
    return proc, code, tmp_path / 'results' / run_name


def read_result(run_dir):
    return json.loads((run_dir / RESULT_FILE).read_text())


def is_png(path):
    return path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and path.stat().st_size > 5000


def test_em_over_ros_learns_and_writes_its_run_folder(start_node, ros_client, tmp_path):
    sim = start_node('throw_sim')
    progress = []
    ros_client.node.create_subscription(LearningProgress, '/throw_learner/progress',
                                        progress.append, qos.PROGRESS)
    assert ros_client.wait_for_service(15.0)
    # `recorder` names the node that must see every progress message (here, this
    # test's), so the learner waits for its subscription before learning
    proc = start_node('throw_learner', {'output_dir': str(tmp_path / 'results'),
                                        'run_name': 'em_run', 'seed': 0,
                                        'recorder': ros_client.node.get_fully_qualified_name()})
    # spin while it runs: its progress is transient-local, so even a subscription
    # matched late gets every message while the learner is alive
    assert ros_client.spinner.wait_until(lambda: proc.proc.poll() is not None, 60)
    code, run_dir = proc.wait(), tmp_path / 'results' / 'em_run'
    out = output_of(proc)
    assert code == 0, out
    assert sim.end(signal.SIGINT) == 0
    assert 'Traceback' not in out + output_of(sim)

    result = read_result(run_dir)
    r = result['mean_returns']
    assert r[0] < -1e5                       # about -6e5 at the start
    assert r[-1] > 100 * r[0]                # two orders of magnitude better
    assert result['algorithm'] == 'em' and result['seed'] == 0
    assert result['params']['lam'] == 7.0 and result['params']['num_samples'] == 25
    assert make_algorithm('em', seed=0, **result['params']).params() == result['params']
    assert result['iterations'] == len(r) <= 100
    assert result['evaluations'] == 25 * len(r)
    assert result['status'] in ('converged', 'max_iterations')
    assert result['converged'] == (result['status'] == 'converged')
    assert len(result['final_mean']) == 10 and len(result['final_cov']) == 10
    assert is_png(run_dir / CURVE_FILE) and is_png(run_dir / THROW_FILE)
    assert f'final average return: {r[-1]}' in out
    assert out.count('iteration ') >= len(r)

    # the same seed in-process gives the very same numbers
    local = make_algorithm('em', dim=10, seed=0)
    run(local, BatchEvaluator())
    assert [h.mean_return for h in local.history] == r
    assert local.mean.tolist() == result['final_mean']

    assert ros_client.spinner.wait_until(lambda: len(progress) >= len(r), 5)
    assert [m.iteration for m in progress] == list(range(1, len(r) + 1))
    assert [m.mean_return for m in progress] == r
    assert progress[-1].evaluations == result['evaluations']
    assert list(progress[-1].mean) == result['final_mean']


def test_pg_without_baseline_is_reported_as_divergence(start_node, tmp_path):
    start_node('throw_sim')
    proc, code, run_dir = learn(start_node, tmp_path, 'pg_none', algorithm='pg',
                                baseline='none')
    out = output_of(proc)
    assert code == 0, out
    assert 'diverged' in out and 'Traceback' not in out
    result = read_result(run_dir)
    assert result['status'] == 'diverged'
    assert 'diverged' in result['stop_reasons']


def test_missing_service_fails_within_the_timeout(start_node, tmp_path):
    t = time.monotonic()
    proc, code, run_dir = learn(start_node, tmp_path, 'none', service_timeout=1.0,
                                evaluate_service='/nobody/evaluate')
    out = output_of(proc)
    assert code == 1
    assert time.monotonic() - t < 15
    assert '/nobody/evaluate did not appear within 1.0 s' in out and 'Traceback' not in out
    assert not run_dir.exists()


@pytest.mark.parametrize('params, words', [
    ({'algorithm': 'sgd'}, 'algorithm must be one of'),
    ({'lam': -1.0}, 'lam'),
    ({'lambda': 3.0}, 'unknown parameter(s) lambda'),
    ({'max_iteration': 5}, 'unknown parameter(s) max_iteration'),
    ({'sigma': 1e-200}, 'sigma must be 0 (the default) or between'),
    ({'run_name': '../../x'}, 'run_name must be a plain folder name'),
    ({'num_samples': 1}, 'num_samples'),
    ({'baseline': 'median'}, 'baseline'),
    ({'seed': 'x'}, 'seed'),
    ({'output_dir': ' '}, 'output_dir'),
])
def test_bad_learner_parameters_exit_2(start_node, tmp_path, params, words):
    proc, code, _ = learn(start_node, tmp_path, params.pop('run_name', 'bad'), timeout=20,
                          **params)
    out = output_of(proc)
    assert code == 2, out
    assert words in out and 'Traceback' not in out
    assert not (tmp_path.parent / 'x').exists() and not (tmp_path / 'results').exists()


@pytest.mark.parametrize('name', ['throw_sim', 'throw_learner', 'throw_record'])
def test_unparsable_ros_arguments_exit_2_with_one_line(start_node, name):
    proc = start_node(name, extra_args=['-p', 'seed:='])
    assert proc.wait(timeout=20) == 2
    out = output_of(proc)
    assert f'{name}: bad ROS arguments: ' in out and "'-p seed:='" in out
    assert 'Traceback' not in out


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_interrupted_run_keeps_its_results(start_node, tmp_path, sig):
    start_node('throw_sim')
    proc = start_node('throw_learner', {'output_dir': str(tmp_path), 'run_name': 'long',
                                        'algorithm': 'pg', 'max_iterations': 1_000_000,
                                        'tolerance': 0.0})
    deadline = time.monotonic() + 20
    while 'iteration  50' not in output_of(proc):
        assert time.monotonic() < deadline, output_of(proc)
        time.sleep(0.1)
    assert proc.end(sig) == 0
    result = read_result(tmp_path / 'long')
    assert result['status'] == 'interrupted'
    assert result['iterations'] >= 50 and len(result['mean_returns']) == result['iterations']
    assert 'Traceback' not in output_of(proc)


def test_simulator_dying_mid_run_is_a_clear_failure_with_partial_results(start_node, tmp_path):
    sim = start_node('throw_sim')
    proc = start_node('throw_learner', {'output_dir': str(tmp_path), 'run_name': 'orphan',
                                        'algorithm': 'pg', 'max_iterations': 1_000_000,
                                        'tolerance': 0.0, 'call_timeout': 1.0,
                                        'reconnect_timeout': 0.5})
    deadline = time.monotonic() + 20
    while 'iteration  20' not in output_of(proc):
        assert time.monotonic() < deadline, output_of(proc)
        time.sleep(0.1)
    sim.end(signal.SIGKILL)
    assert proc.wait(timeout=20) == 1
    out = output_of(proc)
    assert 'no simulator answered for 1.5 s' in out and 'Traceback' not in out
    result = read_result(tmp_path / 'orphan')
    assert result['status'] == 'failed' and result['iterations'] >= 20


@pytest.mark.parametrize('algorithm', sorted(ALGORITHMS))
def test_every_algorithm_runs_from_the_learner_node(start_node, tmp_path, algorithm):
    start_node('throw_sim')
    proc, code, run_dir = learn(start_node, tmp_path, algorithm, algorithm=algorithm,
                                max_iterations=4, tolerance=0.0)
    assert code == 0, output_of(proc)
    result = read_result(run_dir)
    assert result['algorithm'] == algorithm and result['iterations'] == 4
    # a contextual learner's region is the simulator's, as it declares it
    region = list(DEFAULT_CONTEXT_REGION) if algorithm in CONTEXTUAL_NAMES else []
    local = algorithm_from({**defaults(PARAMS), 'algorithm': algorithm, 'max_iterations': 4,
                            'tolerance': 0.0, f'{algorithm}.region': region}, 10)
    run(local, BatchEvaluator())
    assert [h.mean_return for h in local.history] == result['mean_returns']


def test_learner_stops_when_its_recorder_goes_away(start_node, ros_client, tmp_path):
    start_node('throw_sim')
    node = ros_client.node
    sub = node.create_subscription(LearningProgress, '/throw_learner/progress', lambda m: None,
                                   qos.PROGRESS)
    proc = start_node('throw_learner', {'output_dir': str(tmp_path), 'run_name': 'watched',
                                        'algorithm': 'pg', 'max_iterations': 1_000_000,
                                        'tolerance': 0.0,
                                        'recorder': node.get_fully_qualified_name()})
    deadline = time.monotonic() + 30
    while 'iteration  20' not in output_of(proc):
        assert time.monotonic() < deadline, output_of(proc)
        ros_client.spinner.wait_until(lambda: False, 0.1)
    node.destroy_subscription(sub)
    assert ros_client.spinner.wait_until(lambda: proc.proc.poll() is not None, 20)
    out = output_of(proc)
    assert proc.wait() == 1 and 'no longer subscribes' in out and 'Traceback' not in out
    assert read_result(tmp_path / 'watched')['status'] == 'failed'


def test_learner_refuses_to_start_without_its_recorder(start_node, tmp_path):
    start_node('throw_sim')
    proc, code, run_dir = learn(start_node, tmp_path, 'unwatched', service_timeout=1.0,
                                recorder='/nobody_records')
    assert code == 1 and 'did not subscribe' in output_of(proc)
    assert not run_dir.exists()
