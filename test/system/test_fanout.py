"""One learner over several simulators, each a process: bit-identical to one, through faults."""
import json
import signal
import time

import pytest

from support import ROOT, em_reference, output_of, set_parameters, wait_for_iteration


def assert_same_as_in_process(proc, run_dir, iterations) -> dict:
    """The learner ended well and its run is the in-process run of the same seed, bit for bit."""
    assert proc.wait(timeout=120) == 0, output_of(proc)
    result = json.loads((run_dir / 'result.json').read_text())
    assert (result['mean_returns'], result['final_mean']) == em_reference(iterations)
    return result


def sims(start_node, k, **params):
    return [start_node('throw_sim', params, extra_args=['-r', f'__ns:=/sim_{i}'])
            for i in range(k)]


def learn_over(start_node, tmp_path, k, name, **params):
    services = [f'/sim_{i}/throw_sim/evaluate' for i in range(k)] or ['/throw_sim/evaluate']
    return start_node('throw_learner', {'output_dir': str(tmp_path), 'run_name': name,
                                        'evaluate_services': services, 'tolerance': 0.0,
                                        **params})


@pytest.mark.ros
@pytest.mark.parametrize('k', [1, 2, 4])
def test_bit_identical_over_1_2_and_4_simulators(start_node, tmp_path, k):
    sims(start_node, k)
    proc = learn_over(start_node, tmp_path, k, f'k{k}', max_iterations=15)
    result = assert_same_as_in_process(proc, tmp_path / f'k{k}', 15)
    assert len(result['evaluate_services']) == k


@pytest.mark.ros
def test_gn_which_learns_from_the_landing_points_is_bit_identical_over_3_simulators(
        start_node, tmp_path):
    """gn models each rollout's landing point as well as its return: the three servers'
    answers must come back in the order of the batch."""
    from throw_learner.algorithms import make_algorithm, run
    from throw_sim.model import BatchEvaluator

    sims(start_node, 3)
    proc = learn_over(start_node, tmp_path, 3, 'gn3', algorithm='gn', max_iterations=12)
    assert proc.wait(timeout=120) == 0, output_of(proc)
    result = json.loads((tmp_path / 'gn3' / 'result.json').read_text())
    algo = make_algorithm('gn', dim=10, seed=0, max_iterations=12, tolerance=0.0)
    run(algo, BatchEvaluator())
    assert result['mean_returns'] == [h.mean_return for h in algo.history]
    # its last step was not judged, so the result is the mean before it
    assert result['final_mean'] == algo.final_policy.tolist() and algo._pending.size



@pytest.mark.ros
def test_sigkill_of_one_simulator_of_three_mid_run_is_bit_identical(start_node, tmp_path):
    running = sims(start_node, 3, real_time_factor=200.0)  # 5 ms a rollout
    proc = learn_over(start_node, tmp_path, 3, 'kill1', max_iterations=40, call_timeout=2.0)
    wait_for_iteration(proc, 10)
    running[1].end(signal.SIGKILL)
    assert_same_as_in_process(proc, tmp_path / 'kill1', 40)


@pytest.mark.ros
def test_the_only_simulator_restarted_within_reconnect_timeout_is_bit_identical(start_node,
                                                                                tmp_path):
    """The killed node stays on the graph beside its restart until its lease ends (20 s):
    the run goes on well before that."""
    first = sims(start_node, 1, real_time_factor=100.0)[0]  # 10 ms a rollout
    proc = learn_over(start_node, tmp_path, 1, 'restart', max_iterations=30, call_timeout=1.0,
                      reconnect_timeout=8.0)
    wait_for_iteration(proc, 8)
    first.end(signal.SIGKILL)
    time.sleep(0.5)
    sims(start_node, 1, real_time_factor=100.0)
    assert_same_as_in_process(proc, tmp_path / 'restart', 30)


@pytest.mark.ros
def test_no_simulator_back_within_reconnect_timeout_fails_with_partial_results(start_node,
                                                                              tmp_path):
    only = sims(start_node, 1, real_time_factor=100.0)[0]
    proc = learn_over(start_node, tmp_path, 1, 'gone', max_iterations=1000, call_timeout=0.5,
                      reconnect_timeout=1.0)
    wait_for_iteration(proc, 5)
    only.end(signal.SIGKILL)
    assert proc.wait(timeout=60) == 1
    out = output_of(proc)
    assert 'no simulator answered for 1.5 s' in out and 'Traceback' not in out
    result = json.loads((tmp_path / 'gone' / 'result.json').read_text())
    assert result['status'] == 'failed' and result['iterations'] >= 5


@pytest.mark.ros
def test_a_simulator_with_another_target_is_not_used(start_node, tmp_path):
    start_node('throw_sim', {}, extra_args=['-r', '__ns:=/sim_0'])
    start_node('throw_sim', {'target': [1.5, 0.5]}, extra_args=['-r', '__ns:=/sim_1'])
    proc = learn_over(start_node, tmp_path, 2, 'other', max_iterations=10)
    assert_same_as_in_process(proc, tmp_path / 'other', 10)
    out = output_of(proc)
    assert 'not using /sim_1/throw_sim/evaluate: it serves another model: target' in out


@pytest.mark.ros
def test_a_model_change_mid_run_takes_that_simulator_out(start_node, ros_client, tmp_path):
    sims(start_node, 2, real_time_factor=50.0)  # 20 ms a rollout: about 8 s in all
    proc = learn_over(start_node, tmp_path, 2, 'changed', max_iterations=30)
    wait_for_iteration(proc, 3)
    assert set_parameters(ros_client, '/sim_1/throw_sim', kp=900.0)[0].successful
    assert_same_as_in_process(proc, tmp_path / 'changed', 30)
    assert 'not using /sim_1/throw_sim/evaluate' in output_of(proc)


@pytest.mark.ros
def test_a_simulator_found_by_discovery_joins_mid_run(start_node, tmp_path):
    sims(start_node, 1, real_time_factor=200.0)
    proc = learn_over(start_node, tmp_path, 0, 'joined', max_iterations=30,
                      discover_simulators=True)
    wait_for_iteration(proc, 5)
    start_node('throw_sim', {'real_time_factor': 200.0}, extra_args=['-r', '__ns:=/sim_9'])
    result = assert_same_as_in_process(proc, tmp_path / 'joined', 30)
    assert 'found a simulator: /sim_9/throw_sim/evaluate' in output_of(proc)
    assert result['iterations'] == 30


@pytest.mark.ros
def test_demo_fans_out_over_several_simulators_and_records_every_namespace(tmp_path):
    import subprocess
    import sys

    from throw_bag.reader import Bag

    done = subprocess.run([sys.executable, '-m', 'throw_system.demo', '--sims', '3',
                           '--results', str(tmp_path / 'results'), '--bags', str(tmp_path / 'bags'),
                           '-p', 'max_iterations:=6', '-p', 'tolerance:=0.0', '-p', 'run_name:=s3'],
                          cwd=ROOT, capture_output=True, text=True, timeout=120,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stdout + done.stderr
    result = json.loads((tmp_path / 'results' / 's3' / 'result.json').read_text())
    assert (result['mean_returns'], result['final_mean']) == em_reference(6)
    bag = Bag(tmp_path / 'bags' / 's3')
    assert bag.count('/joint_states') == 600 and bag.count('/throw_learner/progress') == 6
    assert bag.count('/sim_1/throw_sim/evaluate/_service_event') > 0
    assert bag.count('/sim_2/throw_sim/evaluate/_service_event') > 0


@pytest.mark.ros
def test_a_discovered_runs_result_names_every_server_that_served_it_and_each_dropped(
        start_node, tmp_path):
    # 40 ms a rollout: the run lasts seconds, so discovery has found all three before
    # its end even on a loaded machine (at 5 ms the run could end before the third joined)
    sims(start_node, 3, real_time_factor=25.0)
    start_node('throw_sim', {'kp': 900.0}, extra_args=['-r', '__ns:=/other'])
    proc = learn_over(start_node, tmp_path, 1, 'found', max_iterations=12,
                      discover_simulators=True)
    result = assert_same_as_in_process(proc, tmp_path / 'found', 12)
    servers = result['servers']
    for i in range(3):
        assert servers[f'/sim_{i}/throw_sim/evaluate']['rows'] > 0, servers
        assert servers[f'/sim_{i}/throw_sim/evaluate']['dropped'] == ''
    assert sum(s['rows'] for s in servers.values()) == 12 * 25 + 1  # and the final policy
    other = servers['/other/throw_sim/evaluate']
    assert other['rows'] == 0 and 'it serves another model: kp 900.0' in other['dropped']
