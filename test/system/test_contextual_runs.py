"""A contextual run over ROS, each node a process: the in-process run of the same seed
over 1 and 3 simulators, its region the simulators' own, through a learner's kill and
resume; a run whose region the simulators do not take is refused naming both."""
import json
import signal

import pytest

from support import REGION, learner_over, output_of, resume_to_the_end, sims_in_namespaces, wait_for_iteration

pytestmark = pytest.mark.ros
SIMS = {'context_region': REGION}
SETTINGS = dict(algorithm='cgn', seed=5, num_samples=3, max_iterations=8, tolerance=0.0,
                anchors=3)


def in_process():
    from throw_learner.algorithms import make_algorithm, run
    from throw_sim.model import BatchEvaluator

    algo = make_algorithm('cgn', dim=10, region=REGION, seed=5, num_samples=3,
                          max_iterations=8, tolerance=0.0, anchors=3)
    run(algo, BatchEvaluator())
    return algo


def assert_is_the_run(run_dir, algo):
    result = json.loads((run_dir / 'result.json').read_text())
    assert result['mean_returns'] == [h.mean_return for h in algo.history]
    assert result['policy']['W'] == algo.W.tolist() and result['policy']['region'] == REGION
    assert result['params']['region'] == REGION and result['params']['num_samples'] == 3
    assert result['final_mean'] == algo.final_policy.tolist()
    assert result['evaluations'] == 8 * 27
    return result


@pytest.mark.parametrize('k', [1, 3])
def test_a_contextual_run_is_its_in_process_run_over_1_and_3_simulators(start_node, tmp_path, k):
    sims_in_namespaces(start_node, k, SIMS)
    proc = learner_over(start_node, tmp_path, k, f'c{k}', SETTINGS)  # its region: the simulators'
    assert proc.wait(timeout=120) == 0, output_of(proc)
    assert_is_the_run(tmp_path / f'c{k}', in_process())


def test_a_contextual_run_is_the_same_through_a_learners_kill_and_resume(start_node, tmp_path):
    sims_in_namespaces(start_node, 3, SIMS)
    proc = learner_over(start_node, tmp_path, 3, 'killed', SETTINGS, region=REGION)
    wait_for_iteration(proc, 3)
    proc.end(signal.SIGKILL)
    resume_to_the_end(start_node, tmp_path, 'killed')
    assert_is_the_run(tmp_path / 'killed', in_process())


def test_a_region_the_simulators_do_not_take_fails_naming_both(start_node, tmp_path):
    sims_in_namespaces(start_node, 1, SIMS)
    proc = learner_over(start_node, tmp_path, 1, 'wide', SETTINGS, region=[0.0, 0.0, 3.0, 3.0])
    assert proc.wait(timeout=60) == 1
    said = output_of(proc)
    assert 'does not hold the run\'s region [0.0, 0.0, 3.0, 3.0]' in said, said
    assert str(REGION) in said and 'Traceback' not in said
