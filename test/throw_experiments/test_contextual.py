"""Contextual benchmark configs (throw_experiments/contextual.py): the held-out targets,
the scoring of one learner per target, a small benchmark and bad configs."""
import json

import numpy as np
import pytest

from support import REGION, write_config

SMALL = '''name: small_ctx
trials: 2
seed: 0
budget: 150
baseline_budget: 60
region: [1.5, 0.5, 2.5, 1.5]
held_out: 2
errors: [0.5, 0.05]
configurations:
  cgn: {label: cgn, algorithm: cgn, params: {anchors: 4, features: linear}}
  ccmaes: {label: ccmaes, algorithm: ccmaes, num_samples: 10, params: {features: linear}}
'''


def test_the_held_out_targets_are_cell_centres_on_no_anchor():
    from throw_experiments.contextual import held_out_targets
    from throw_learner.algorithms.contextual import grid

    targets = held_out_targets(REGION, 5)
    assert targets.shape == (25, 2)
    assert sorted(set(targets[:, 0].round(12))) == [1.6, 1.8, 2.0, 2.2, 2.4]
    assert sorted(set(targets[:, 1].round(12))) == [0.6, 0.8, 1.0, 1.2, 1.4]
    for per_side in (2, 4, 6):  # an even count: the region's centre is no anchor
        anchors = grid(REGION, per_side)
        assert np.min(np.linalg.norm(targets[:, None] - anchors[None], axis=2)) > 0.01


def test_learners_per_target_are_scored_as_if_they_took_turns():
    from throw_experiments.contextual import taking_turns

    curve = taking_turns([[(10, 0.5), (30, 0.1)], [(20, 0.4)]])
    # at 10 the second has no recommendation yet; then 2 x 20 and 2 x 30 rollouts in all
    assert curve.points == [(40, 0.45, 0.5), (60, pytest.approx(0.25), 0.4)]
    assert curve.trace().evaluations == (40, 60) and curve.trace().best == (-0.45, -0.25)


def test_a_small_contextual_benchmark_is_deterministic_and_writes_its_report(tmp_path):
    from throw_experiments.cli import main
    from throw_experiments.contextual import load_contextual, run_all
    from throw_learner.algorithms import EachIteration, make_algorithm, run
    from throw_learner.algorithms.contextual import held_out_errors
    from throw_sim.model import BatchEvaluator

    config = load_contextual(write_config(tmp_path, SMALL))
    once, again = run_all(config, jobs=1), run_all(config, jobs=2)
    assert {k: [c.points for c in cs] for k, cs in once.items()} == \
        {k: [c.points for c in cs] for k, cs in again.items()}
    assert set(once) == {'cgn', 'ccmaes', 'gn per target', 'lq_cma per target'}
    # cgn's curve is its policy's held-out errors after each iteration, as recomputed here
    algo = make_algorithm('cgn', dim=10, seed=0, num_samples=3, region=REGION, anchors=4,
                          features='linear', max_iterations=10 ** 9, tolerance=0.0)
    seen = []
    run(algo, BatchEvaluator(), EachIteration(lambda a: seen.append(
        held_out_errors(a, BatchEvaluator(), config.targets))),
        should_stop=lambda: algo.evaluations >= 150)
    assert [p[1] for p in once['cgn'][0].points] == [float(e.mean()) for e in seen]
    assert once['cgn'][0].points[-1][0] == algo.evaluations
    # one per target: 4 targets of 60 rollouts each, in gn's batches of 25 (3: 75)
    assert max(p[0] for c in once['gn per target'] for p in c.points) == 4 * 75
    assert main([str(write_config(tmp_path, SMALL)), '--out', str(tmp_path / 'out'),
                 '--jobs', '1', '--quiet']) == 0
    out = tmp_path / 'out' / 'small_ctx'
    table = (out / 'summary.md').read_text()
    assert '| one gn per held-out target (4, 60 rollouts each) |' in table and '50 mm' in table
    assert (out / 'learning_curve.png').stat().st_size > 1000
    assert len((out / 'summary.csv').read_text().splitlines()) == 1 + 4 * 2
    assert set(json.loads((out / 'curves.json').read_text())) == set(once)


@pytest.mark.parametrize('text, says', [
    (SMALL + 'extra: 1\n', 'unknown key(s) extra'),
    (SMALL.replace('[1.5, 0.5, 2.5, 1.5]', '[1.5, 0.5, 2.5]'), '`region` must be [x lo'),
    (SMALL.replace('[1.5, 0.5, 2.5, 1.5]', '[2.5, 0.5, 1.5, 1.5]'), 'must be below its high'),
    (SMALL.replace('algorithm: cgn,', 'algorithm: gn,'), "algorithm 'gn' is not a contextual"),
    (SMALL.replace('{anchors: 4, features: linear}', '{region: [0, 0, 1, 1]}'),
     'the region is the config'),
    (SMALL.replace('{anchors: 4, features: linear}', '{anchors: 1}'), 'anchors must be'),
    (SMALL + 'baselines: [pycma]\n', '`baselines` must be a list of gn, lq_cma'),
    (SMALL.replace('errors: [0.5, 0.05]', 'errors: [0.5, -1]'), '`errors` must be a list'),
    (SMALL.replace('held_out: 2', 'held_out: 0'), '`held_out` must be an integer in [1, 100]'),
    (SMALL.replace('held_out: 2', 'held_out: 3').replace('anchors: 4,', 'anchors: 3,'),
     'configurations.cgn trains at held-out target (2.0, 1.0)'),
])
def test_bad_contextual_configs_are_refused_by_name(tmp_path, capsys, text, says):
    from throw_experiments.cli import main

    assert main([str(write_config(tmp_path, text)), '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count('\n') == 1, err
    assert not (tmp_path / 'out').exists()


def test_a_contextual_benchmark_on_a_robot_trains_noisy_and_scores_noise_free(tmp_path):
    from throw_experiments.contextual import load_contextual, run_all, write_report

    text = SMALL.replace('baseline_budget: 60', 'baseline_budget: 60\nbaselines: [gn]') + \
        'robot: {landing_noise: 0.01}\n'
    config = load_contextual(write_config(tmp_path, text))
    assert config.robot == (('landing_noise', 0.01),) and config.model().noisy
    once, again = run_all(config, jobs=1), run_all(config, jobs=1)
    assert {k: [c.points for c in cs] for k, cs in once.items()} == \
        {k: [c.points for c in cs] for k, cs in again.items()}
    exact = run_all(load_contextual(write_config(tmp_path, SMALL, 'exact.yaml')), jobs=1)
    assert once['cgn'][0].points != exact['cgn'][0].points  # the noise reached the training
    assert once['cgn'][0].points[-1][1] < once['cgn'][0].points[0][1]  # and cgn learnt
    table = write_report(config, once, tmp_path / 'out').read_text()
    assert 'trained on a robot: landing_noise 0.01 (scored noise-free)' in table
    bad = write_config(tmp_path, SMALL + 'robot: {landing_nose: 0.01}\n', 'bad.yaml')
    from throw_experiments.config_file import ConfigError

    with pytest.raises(ConfigError, match='unknown key'):
        load_contextual(bad)


ARM_CONTEXTUAL = '''
name: reacher_ctx
arm: reacher
trials: 1
seed: 0
budget: 800
region: [0.14, -0.12, 0.21, 0.12]
held_out: 2
baselines: []
configurations:
  cgn: {algorithm: cgn, num_samples: 25}
'''


def test_a_contextual_benchmark_on_another_arm_sizes_its_policy_from_the_arm(tmp_path):
    from throw_experiments.contextual import contextual_trial, load_contextual

    config = load_contextual(write_config(tmp_path, ARM_CONTEXTUAL))
    assert config.arm == 'reacher' and config.engine == 'mujoco' and config.dim == 10
    curve = contextual_trial(config.entries[0], 0, config, threads=1)
    spent = [n for n, _mean, _worst in curve.points]
    assert spent == sorted(spent) and spent[-1] >= 800 and len(spent) == 2
    assert all(np.isfinite(mean) and mean <= worst for _n, mean, worst in curve.points)


@pytest.mark.parametrize('old, new, says', [
    ('arm: reacher', 'arm: nobody', "robot 'nobody' is neither a packaged robot"),
    ('seed: 0', 'seed: 0\nengine: hw4', "an arm's config takes no robot settings and runs on"),
])
def test_bad_arm_contextual_configs_are_refused_by_name(tmp_path, capsys, old, new, says):
    from throw_experiments.cli import main

    path = write_config(tmp_path, ARM_CONTEXTUAL.replace(old, new))
    assert main([str(path), '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count('\n') == 1, err
