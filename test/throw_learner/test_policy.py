"""A learned contextual policy read from its run folder (throw_learner/policy.py): theta
for a target is W phi(target), its predicted landing the model's, and every flaw of the
folder or of a target is one line naming it."""
import json
import os

import numpy as np
import pytest

from support import REGION, declared_model
from throw_learner.algorithms import make_algorithm, run
from throw_learner.algorithms.contextual import context_features
from throw_learner.policy import PolicyError, load_policy
from throw_system.model_view import VIEW
from throw_sim.model import BatchEvaluator, ThrowConfig


def learnt(tmp_path, name='run', **model):
    """A run folder of a short cgn run, as the learner writes its policy and model."""
    cfg = ThrowConfig(**model)
    algo = make_algorithm('cgn', dim=10, region=REGION, anchors=3, num_samples=3, seed=1,
                          max_iterations=6, tolerance=0.0)
    run(algo, BatchEvaluator(cfg))

    (tmp_path / name).mkdir()
    record = {'algorithm': 'cgn', 'policy': algo.result(), 'model': declared_model(cfg)}
    (tmp_path / name / 'result.json').write_text(json.dumps(record))
    return algo


def test_theta_is_the_policys_mean_and_the_landing_the_models(tmp_path):
    algo = learnt(tmp_path)
    policy = load_policy(str(tmp_path), 'run', VIEW)
    target = np.array([2.13, 0.87])
    theta = policy.theta(target)
    assert np.array_equal(theta, algo.policy(target[None])[0])
    phi = context_features(target[None], REGION, 'quadratic')
    assert np.allclose(theta, (phi @ algo.W.T)[0], rtol=1e-12, atol=0)
    landing = BatchEvaluator().evaluate(theta[None], targets=target[None])[1][0]
    assert np.array_equal(policy.predicted_landing(theta, target), landing)


def test_a_noisy_runs_prediction_is_noise_free(tmp_path):
    learnt(tmp_path, landing_noise=0.05, failure_rate=0.5)
    policy = load_policy(str(tmp_path), 'run', VIEW)
    target = np.array([2.0, 1.0])
    theta = policy.theta(target)
    exact = BatchEvaluator().evaluate(theta[None], targets=target[None])[1][0]
    assert np.array_equal(policy.predicted_landing(theta, target), exact)


@pytest.mark.parametrize('target, says', [
    ([2.0], 'a target has 2 numbers'), ([2.0, np.nan], 'must be finite'),
    ([2.6, 1.0], 'outside the region the policy was learned over, [1.5, 0.5, 2.5, 1.5]')])
def test_a_target_it_was_not_learnt_for_is_refused_naming_why(tmp_path, target, says):
    learnt(tmp_path)
    policy = load_policy(str(tmp_path), 'run', VIEW)
    assert says in policy.target_problem(target)
    with pytest.raises(PolicyError, match=says.split(',')[0]):
        policy.theta(target)


@pytest.mark.parametrize('edit, says', [
    (lambda r: r.pop('policy'), "holds no contextual policy: 'cgn'"),
    (lambda r: r['policy'].update(W=[[1.0, 2.0]]), 'of 6 columns for quadratic features'),
    (lambda r: r['policy'].update(W='none'), 'its policy is not sound'),
    (lambda r: r['policy'].update(features='quintic'), 'features must be one of'),
    (lambda r: r['policy'].update(region=[1.0, 2.0, 3.0]), 'even count'),
    (lambda r: r['policy'].update(cov=[[1.0]]), 'cov must be a finite 10 x 10'),
    (lambda r: r['model'].update(dt=-1.0), 'its model is not a throw model'),
    (lambda r: r.update(policy=[1.0, 2.0]), 'its policy must be a mapping (W, cov, features, '
                                            'region), got list'),
    (lambda r: r['policy'].update(W=np.ones((12, 6)).tolist(), cov=np.eye(12).tolist()),
     'its policy\'s W has 12 rows, but its model takes 10'),
    (lambda r: r['model'].update(basis=6), 'its policy\'s W has 10 rows, but its model takes 12'),
    (lambda r: r['model'].update(steps=10 ** 7), 'steps must be in [3, 100000], got 10000000'),
    (lambda r: r['model'].update(gravity='down'), 'gravity must be numbers'),
])
def test_a_result_whose_policy_is_not_sound_is_refused_naming_what(tmp_path, edit, says):
    learnt(tmp_path)
    path = tmp_path / 'run' / 'result.json'
    record = json.loads(path.read_text())
    edit(record)
    path.write_text(json.dumps(record))
    with pytest.raises(PolicyError, match=None) as err:
        load_policy(str(tmp_path), 'run', VIEW)
    assert says in str(err.value) and '\n' not in str(err.value)


def test_a_folder_that_is_not_a_finished_run_is_refused(tmp_path):
    (tmp_path / 'empty').mkdir()
    with pytest.raises(PolicyError, match='has no result.json'):
        load_policy(str(tmp_path), 'empty')
    (tmp_path / 'junk').mkdir()
    (tmp_path / 'junk' / 'result.json').write_bytes(b'\x00' * 100)
    with pytest.raises(PolicyError, match='cannot be read as JSON'):
        load_policy(str(tmp_path), 'junk')
    with pytest.raises(PolicyError, match="there is no run folder 'gone'"):
        load_policy(str(tmp_path), 'gone')
    outside = tmp_path / 'elsewhere'
    outside.mkdir()
    (tmp_path / 'inner').mkdir()
    os.symlink(outside, tmp_path / 'inner' / 'link')
    with pytest.raises(PolicyError, match='leads out of'):
        load_policy(str(tmp_path / 'inner'), 'link')
