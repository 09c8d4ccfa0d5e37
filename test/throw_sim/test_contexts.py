"""A request's contexts: each row's return and landing are those of a simulator whose
target is that row's, bit for bit, on both engines, exact and noisy, batched and step
by step; no contexts is the simulator's own target."""
import dataclasses

import numpy as np
import pytest

from throw_sim.engines import engine_for
from throw_sim.model import ThrowConfig

ROBOT = dict(landing_noise=0.01, action_noise=1.0, failure_rate=0.2)
MODELS = [ThrowConfig(), ThrowConfig(**ROBOT),
          ThrowConfig(torque_limit=400.0, joint_limits=(-4.0, 0.5, -2.5, 2.5)),
          ThrowConfig(engine='mujoco'),
          ThrowConfig(engine='mujoco', landing_noise=0.01, action_noise=0.5)]


def batch(rows=12, seed=0):
    rng = np.random.default_rng(seed)
    return (rng.normal(0, 40, (rows, 10)), rng.uniform([0.5, -0.5], [3.5, 2.5], (rows, 2)),
            np.arange(rows, dtype=np.uint64) * 7919 + 3)


def same(a, b) -> bool:
    return all(np.array_equal(x, y, equal_nan=True) for x, y in zip(a, b)) and \
        np.array_equal(a.status, b.status) and a.why == b.why


@pytest.mark.parametrize('cfg', MODELS)
def test_each_row_is_answered_as_by_a_simulator_of_its_target(cfg):
    thetas, targets, seeds = batch()
    engine = engine_for(cfg)
    got = engine.evaluate(thetas, seeds, targets)
    for i in range(len(thetas)):
        own = engine_for(dataclasses.replace(cfg, target=tuple(targets[i])))
        assert same(got.rows(i, i + 1), own.evaluate(thetas[i:i + 1], seeds[i:i + 1])), i
        rollout, alone = engine.rollout(thetas[i], int(seeds[i]), targets[i]), \
            own.rollout(thetas[i], int(seeds[i]))
        assert rollout.reward == alone.reward
        assert np.array_equal(rollout.landing, alone.landing, equal_nan=True)


@pytest.mark.parametrize('cfg', MODELS)
def test_without_contexts_a_batch_is_of_the_simulators_own_target(cfg):
    thetas, _, seeds = batch(6, seed=1)
    engine = engine_for(cfg)
    own = np.tile(cfg.target, (len(thetas), 1))
    assert same(engine.evaluate(thetas, seeds), engine.evaluate(thetas, seeds, own))


@pytest.mark.parametrize('cfg', MODELS)
def test_the_landing_does_not_depend_on_the_target(cfg):
    thetas, targets, seeds = batch(6, seed=2)
    engine = engine_for(cfg)
    here, there = engine.evaluate(thetas, seeds, targets), engine.evaluate(thetas, seeds)
    assert np.array_equal(here.ball_final, there.ball_final, equal_nan=True)
    moved = ~np.all(targets == np.asarray(cfg.target), axis=1) & ~here.failed
    assert (here.rewards[moved] != there.rewards[moved]).all()


def test_the_oracle_agrees_with_the_batch_at_each_rows_target():
    from throw_sim.model import BatchEvaluator, simulate

    thetas, targets, _ = batch(8, seed=3)
    got = BatchEvaluator().evaluate(thetas, targets=targets)
    for i in range(len(thetas)):
        one = simulate(thetas[i], ThrowConfig(), target=targets[i])
        assert one.reward == pytest.approx(got.rewards[i], rel=1e-12)


def test_the_mujoco_step_by_step_reference_takes_a_target():
    thetas, targets, _ = batch(3, seed=4)
    engine = engine_for(ThrowConfig(engine='mujoco'))
    got = engine.evaluate(thetas, targets=targets)
    for i in range(3):
        reward, ball = engine.step_by_step(thetas[i], target=targets[i])
        assert reward == got.rewards[i] and np.array_equal(ball, got.ball_final[i])
