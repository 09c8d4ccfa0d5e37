"""Servers that misbehave beside a good simulator, each a process: one that never
answers, one without parameter services, one whose answers break the contract. None
may slow the run or spoil it: it is bit-identical to the in-process run."""
import json
import re
import sys

import pytest

from support import ROOT, em_reference, output_of

pytestmark = pytest.mark.ros

GOOD = '/sim_0/throw_sim/evaluate'
BAD = '/bad/evaluate'
CALL_TIMEOUT = 5.0


def bad_server(start_node, mode):
    return start_node('misbehaving', program=[sys.executable,
                                              str(ROOT / 'test' / 'misbehaving_server.py'), mode])


def learner(start_node, tmp_path, services, iterations=10, **params):
    return start_node('throw_learner', {'output_dir': str(tmp_path), 'run_name': 'r',
                                        'evaluate_services': services, 'tolerance': 0.0,
                                        'max_iterations': iterations,
                                        'call_timeout': CALL_TIMEOUT, **params})


def run_beside_a_good_one(start_node, tmp_path, mode, services):
    """(result.json, log) of an EM run of 10 iterations over a good simulator and a bad
    server of `mode`, in the order services names them; bit-identical to in-process."""
    start_node('throw_sim', extra_args=['-r', '__ns:=/sim_0'])
    bad_server(start_node, mode)
    proc = learner(start_node, tmp_path, services)
    assert proc.wait(timeout=120) == 0, output_of(proc)
    result = json.loads((tmp_path / 'r' / 'result.json').read_text())
    assert (result['mean_returns'], result['final_mean']) == em_reference(10)
    return result, output_of(proc)


@pytest.mark.parametrize('mode, says', [
    ('hang', 'its answers did not reach us within 2 s'),
    ('no-parameters', '/bad did not answer a parameter request within 2 s'),
])
def test_a_server_that_does_not_answer_costs_the_run_nothing(start_node, tmp_path, mode, says):
    result, log = run_beside_a_good_one(start_node, tmp_path, mode, [GOOD, BAD])
    # it was never waited for in a batch: 10 iterations take well under one call_timeout
    # (before, each batch re-vetted it: 8 s an iteration)
    assert result['wall_time_s'] < CALL_TIMEOUT, log
    assert f'starting without {BAD}: {says}' in log, log


@pytest.mark.parametrize('mode, says', [
    # two servers alike: one chunk each, of 13 rows and of 12, whichever it is sent
    ('short', r'it answered (12 rewards for 13|11 rewards for 12) vectors'),
    ('nan', 'it answered a reward of nan'),
    ('inf', 'it answered a reward of inf'),
    ('short-ball', r'it answered (25 ball_final entries for 13|23 ball_final entries for 12) '
                   'vectors'),
    ('nan-ball', 'it answered a NaN ball_final for a vector with a finite return'),
])
def test_a_server_that_breaks_the_contract_is_dropped_and_its_rows_go_elsewhere(
        start_node, tmp_path, mode, says):
    # the bad server is listed first, so it holds the first chunk of the first batch
    _result, log = run_beside_a_good_one(start_node, tmp_path, mode, [BAD, GOOD])
    assert re.search(f'not using {BAD}: {says}', log) and log.count(f'not using {BAD}') == 1, log


def test_with_no_good_server_left_the_run_fails_and_keeps_what_it_did(start_node, tmp_path):
    bad_server(start_node, 'nan')
    proc = learner(start_node, tmp_path, [BAD])
    assert proc.wait(timeout=60) == 1
    log = output_of(proc)
    assert 'no usable simulator is left' in log and 'it answered a reward of nan' in log, log
    assert 'Traceback' not in log
    result = json.loads((tmp_path / 'r' / 'result.json').read_text())
    assert result['status'] == 'failed' and result['iterations'] == 0


def test_batches_over_a_simulators_max_batch_are_split_to_fit(start_node, tmp_path):
    start_node('throw_sim', {'max_batch': 10}, extra_args=['-r', '__ns:=/sim_0'])
    proc = learner(start_node, tmp_path, [GOOD], iterations=6)
    assert proc.wait(timeout=120) == 0, output_of(proc)
    result = json.loads((tmp_path / 'r' / 'result.json').read_text())
    assert (result['mean_returns'], result['final_mean']) == em_reference(6)


@pytest.mark.parametrize('sims', [1, 2])
def test_a_max_batch_lowered_under_a_run_is_read_again_and_the_run_goes_on(
        start_node, tmp_path, ros_client, sims):
    """The batch a simulator then refuses is cut anew to what it declares; the run is
    the in-process one (alone on one simulator, and fanned out over two)."""
    from support import set_parameters, wait_for_iteration

    names = [f'/sim_{i}/throw_sim/evaluate' for i in range(sims)]
    for i in range(sims):
        start_node('throw_sim', {'real_time_factor': 500.0}, extra_args=['-r', f'__ns:=/sim_{i}'])
    proc = learner(start_node, tmp_path, names, iterations=30)
    wait_for_iteration(proc, 5)
    results = set_parameters(ros_client, '/sim_0/throw_sim', max_batch=4)
    assert all(r.successful for r in results), results
    assert proc.wait(timeout=120) == 0, output_of(proc)
    result = json.loads((tmp_path / 'r' / 'result.json').read_text())
    assert (result['mean_returns'], result['final_mean']) == em_reference(30)


def test_the_largest_batch_the_learner_allows_runs_against_a_default_simulator(
        start_node, tmp_path):
    from throw_learner.algorithms import make_algorithm, run
    from throw_sim.model import BatchEvaluator

    start_node('throw_sim', extra_args=['-r', '__ns:=/sim_0'])
    proc = learner(start_node, tmp_path, [GOOD], iterations=2, num_samples=100_000)
    assert proc.wait(timeout=120) == 0, output_of(proc)
    result = json.loads((tmp_path / 'r' / 'result.json').read_text())
    algo = make_algorithm('em', dim=10, seed=0, num_samples=100_000, max_iterations=2, tolerance=0.0)
    run(algo, BatchEvaluator())
    assert result['mean_returns'] == [h.mean_return for h in algo.history]


def test_two_simulators_of_one_name_are_named_with_how_their_models_differ(start_node, tmp_path,
                                                                          ros_client):
    """One left running by hand beside the demo's: both answer at /throw_sim/evaluate."""
    start_node('throw_sim', {'real_time_factor': 1000.0})  # 25 ms a batch: the run lasts
    start_node('throw_sim', {'kp': 1000.0, 'real_time_factor': 1000.0})
    node = ros_client.node
    assert ros_client.spinner.wait_until(lambda: sum(
        n == 'throw_sim' for n, _ns in node.get_node_names_and_namespaces()) == 2, 20)
    proc = learner(start_node, tmp_path, ['/throw_sim/evaluate'], iterations=300)
    assert proc.wait(timeout=120) == 1, output_of(proc)
    log = output_of(proc)
    assert 'two servers answer at /throw_sim/evaluate, the other\'s model of kp ' in log, log
    assert re.search(r'kp 1(000|400)\.0 \(not 1(400|000)\.0\)', log) and '-r __ns:=' in log
