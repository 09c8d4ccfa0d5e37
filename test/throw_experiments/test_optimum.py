"""The best-return estimate (throw_experiments/optimum.py): the polish and the carry-over."""
import numpy as np
import pytest


def test_the_polish_climbs_back_to_the_homeworks_optimum_from_a_nudged_best_policy():
    from throw_experiments.optimum import polish
    from throw_sim.engines import engine_for
    from throw_sim.model import BEST_POLICY, OPTIMUM, ThrowConfig

    engine = engine_for(ThrowConfig())
    start = np.array(BEST_POLICY) + np.random.default_rng(0).normal(0.0, 20.0, 10)
    assert engine.evaluate(start[None])[0][0] < OPTIMUM - 10
    reached = engine.evaluate(polish(engine, start)[None])[0][0]
    assert abs(reached - OPTIMUM) < 1e-6, reached


def test_weights_carried_over_to_more_basis_functions_keep_the_throw(capsys):
    from throw_experiments.optimum import carried_over, main
    from throw_sim.engines import engine_for
    from throw_sim.model import BEST_POLICY, ThrowConfig

    same = carried_over(BEST_POLICY, ThrowConfig(), ThrowConfig())
    assert np.allclose(same, BEST_POLICY, atol=1e-8)
    six = ThrowConfig(basis=6)
    theta = carried_over(BEST_POLICY, ThrowConfig(), six)
    _reward, ball = engine_for(six).evaluate(theta[None])
    assert theta.shape == (12,) and np.linalg.norm(ball[0] - np.asarray(six.target)) < 0.25
    # the benchmark across sizes takes its R* from here
    import yaml

    from support import ROOT

    sizes = yaml.safe_load((ROOT / 'config' / 'art_dims.yaml').read_text())['sizes']
    assert main(['--basis', '15', '--seeds', '0']) == 0
    out = capsys.readouterr().out
    carried = float(out.split('carried over: R = ')[1].split(',')[0])
    best = float(out.split('R* = ')[1].split(' ')[0])
    assert best > carried and 'basis 15' in out
    assert best == pytest.approx(sizes['d30']['r_star'], abs=1e-9)
    # lq-CMA-ES's run of that size alone is of the same size (basis, budget, R*)
    alone = yaml.safe_load((ROOT / 'config' / 'art_dims_lq.yaml').read_text())['sizes']
    assert alone == {'d30': {k: v for k, v in sizes['d30'].items() if k != 'skip'}}


def test_the_optimum_refuses_a_run_with_nothing_to_polish(capsys):
    from throw_experiments.optimum import main

    with pytest.raises(SystemExit) as exit_:
        main(['--seeds', '0'])
    assert exit_.value.code == 2 and 'nothing to polish' in capsys.readouterr().err
