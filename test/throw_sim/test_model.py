"""The model against the spec: test vectors, the oracle's equations, and the fast path."""
import math

import numpy as np
import pytest

from throw_contract.evaluate import fingerprint_of
from throw_sim.model import (NUM_PARAMS, BatchEvaluator, ThrowConfig, dmp_basis, dmp_phase,
                             forward_kinematics, hand_jacobian, model_fingerprint, simulate)

# (theta, R, b_99): the original implementation's test vectors (docs/task.md)
SPEC_VECTORS = [
    (np.zeros(10), -210403.84, (0.0, -3.128)),
    (np.arange(10, 101, 10, dtype=float), -214620.26931855275, (-0.0700369524, -3.1444988102)),
    (np.array([0, -200, -900, -1400, -2700, 0, -150, -750, -1050, -2050], dtype=float),
     -2807.8394324303, (2.2860760202, 0.5541191017)),
]


@pytest.mark.parametrize('theta, reward, ball', SPEC_VECTORS)
def test_oracle_matches_spec_vectors(theta, reward, ball):
    r = simulate(theta)
    assert r.reward == pytest.approx(reward, rel=1e-12)
    np.testing.assert_allclose(r.ball[-1], ball, rtol=0, atol=1e-9)


@pytest.mark.parametrize('theta, reward, ball', SPEC_VECTORS)
def test_fast_evaluator_matches_spec_vectors(theta, reward, ball):
    rewards, final = BatchEvaluator().evaluate(theta[None])
    assert rewards[0] == pytest.approx(reward, rel=1e-12)
    np.testing.assert_allclose(final[0], ball, rtol=0, atol=1e-9)


@pytest.mark.parametrize('scale', [1.0, 100.0, 1000.0, 1e4])
def test_fast_evaluator_matches_oracle_on_random_theta(scale):
    rng = np.random.default_rng(int(scale))
    thetas = rng.normal(0.0, scale, size=(40, NUM_PARAMS))
    rewards, final = BatchEvaluator().evaluate(thetas)
    for theta, r, b in zip(thetas, rewards, final):
        ref = simulate(theta)
        assert abs(r - ref.reward) <= 1e-9 * abs(ref.reward)
        np.testing.assert_allclose(b, ref.ball[-1], rtol=1e-9, atol=1e-9)


def test_fast_evaluator_matches_oracle_on_other_configs():
    cfg = ThrowConfig(target=(1.5, 0.5), release_step=30, kp=900.0, kd=40.0, dt=0.02, steps=80)
    rng = np.random.default_rng(1)
    thetas = rng.normal(0.0, 300.0, size=(20, NUM_PARAMS))
    rewards, _ = BatchEvaluator(cfg).evaluate(thetas)
    expected = [simulate(t, cfg).reward for t in thetas]
    np.testing.assert_allclose(rewards, expected, rtol=1e-9)


def test_a_vectors_result_does_not_depend_on_its_batch():
    rng = np.random.default_rng(2)
    thetas = rng.normal(0.0, 500.0, size=(1000, NUM_PARAMS))
    ev = BatchEvaluator()
    together, ball_together = ev.evaluate(thetas)
    for i in (0, 1, 499, 999):
        alone, ball_alone = ev.evaluate(thetas[i:i + 1])
        assert alone[0] == together[i]  # bit for bit
        assert np.array_equal(ball_alone[0], ball_together[i])


def test_overflowing_theta_gives_finite_or_minus_inf_never_nan():
    thetas = np.array([np.full(10, 1e150), np.full(10, 1e300), np.full(10, -1.7e308),
                       np.r_[np.full(5, 1e308), np.zeros(5)]])
    fast, _ = BatchEvaluator().evaluate(thetas)
    oracle = np.array([simulate(t).reward for t in thetas])
    for r in np.r_[fast, oracle]:
        assert not math.isnan(r)
        assert math.isfinite(r) or r == -math.inf
    np.testing.assert_allclose(fast, oracle, rtol=1e-9)
    assert fast[0] > -np.inf and np.all(fast[1:] == -np.inf)


def test_zero_weights_keep_the_arm_at_rest():
    r = simulate(np.zeros(10))
    np.testing.assert_array_equal(r.u, 0.0)
    np.testing.assert_allclose(r.q, np.tile([-math.pi, 0.0], (100, 1)))
    # the ball falls from the hand at (0, -2): 48 Euler steps, position lagging velocity
    assert r.ball[-1, 1] == pytest.approx(-2.0 - 10 * 0.01 ** 2 * 48 * 47 / 2)


def test_dmp_phase_and_basis_follow_the_spec():
    cfg = ThrowConfig()
    x = dmp_phase(cfg)
    np.testing.assert_allclose(x, (1 - cfg.alpha_z * cfg.dt) ** np.arange(100), rtol=1e-12)
    c, h = dmp_basis(cfg)
    np.testing.assert_allclose(c, np.exp(-cfg.alpha_z * np.arange(5) / 4))
    np.testing.assert_allclose(h[:4], 0.5 / (0.65 * np.diff(c) ** 2))
    assert h[4] == h[3]


@pytest.mark.parametrize('count', [2, 3, 15, 35])
def test_the_basis_of_another_count_follows_the_specs_rule(count):
    """c_i = exp(-alpha_z i / (B - 1)), h_i from the next centre, h_{B-1} = h_{B-2}."""
    cfg = ThrowConfig(basis=count)
    c, h = dmp_basis(cfg)
    assert len(c) == len(h) == count and cfg.num_params == 2 * count
    np.testing.assert_allclose(c, np.exp(-cfg.alpha_z * np.arange(count) / (count - 1)), rtol=1e-15)
    np.testing.assert_allclose(h[:-1], 0.5 / (0.65 * np.diff(c) ** 2), rtol=1e-15)
    assert h[-1] == h[-2] and c[0] == 1.0


@pytest.mark.parametrize('count', [2, 15, 35])
def test_the_fast_evaluator_is_the_oracle_at_every_basis_count(count):
    cfg = ThrowConfig(basis=count)
    thetas = np.random.default_rng(count).normal(0.0, 300.0, size=(12, cfg.num_params))
    rewards, final = BatchEvaluator(cfg).evaluate(thetas)
    for theta, r, b in zip(thetas, rewards, final):
        ref = simulate(theta, cfg)
        assert abs(r - ref.reward) <= 1e-9 * abs(ref.reward)
        np.testing.assert_allclose(b, ref.ball[-1], rtol=1e-9, atol=1e-9)
    alone = BatchEvaluator(cfg).evaluate(thetas[3:4])
    assert alone.rewards[0] == rewards[3]  # bit for bit, whatever the batch


def test_the_homeworks_basis_count_is_the_default_and_keeps_its_fingerprint():
    """A model that predates `basis` is the default one: same answers, same fingerprint."""
    cfg = ThrowConfig()
    assert cfg.basis == 5 and cfg.num_params == NUM_PARAMS == 10
    before = repr(cfg).replace(', basis=5', '').replace(", robot='', joints=(), hand='', gains=()", '')
    assert model_fingerprint(cfg) == fingerprint_of(before)  # as the constants before them
    assert model_fingerprint(ThrowConfig(basis=6)) != model_fingerprint(cfg)


def test_a_theta_of_another_length_than_the_basis_count_says_is_refused():
    with pytest.raises(ValueError):
        simulate(np.zeros(10), ThrowConfig(basis=15))


def test_trajectory_is_linear_in_theta():
    rng = np.random.default_rng(3)
    a, b = rng.normal(0, 100, size=(2, 10))
    start = np.array([-math.pi, 0.0])
    ra, rb, rab = simulate(a), simulate(b), simulate(a + 2 * b)
    np.testing.assert_allclose(rab.q - start, (ra.q - start) + 2 * (rb.q - start), atol=1e-9)
    np.testing.assert_allclose(rab.u, ra.u + 2 * rb.u, atol=1e-7)


def test_joints_are_driven_by_their_own_weights_only():
    theta = np.r_[np.full(5, 300.0), np.zeros(5)]
    r = simulate(theta)
    np.testing.assert_array_equal(r.u[:, 1], 0.0)
    assert np.abs(r.u[:, 0]).max() > 1.0


def test_forward_kinematics_and_jacobian():
    cfg = ThrowConfig()
    elbow, hand = forward_kinematics(np.array([-math.pi, 0.0]), cfg)
    np.testing.assert_allclose(elbow, [0.0, -1.0], atol=1e-15)
    np.testing.assert_allclose(hand, [0.0, -2.0], atol=1e-15)
    _, hand = forward_kinematics(np.array([math.pi / 2, 0.0]), cfg)
    np.testing.assert_allclose(hand, [2.0, 0.0], atol=1e-15)
    rng = np.random.default_rng(4)
    for q in rng.uniform(-4, 4, size=(5, 2)):
        eps = 1e-6
        numeric = np.column_stack([
            (forward_kinematics(q + eps * e, cfg)[1] - forward_kinematics(q - eps * e, cfg)[1])
            / (2 * eps) for e in np.eye(2)])
        np.testing.assert_allclose(hand_jacobian(q, cfg), numeric, atol=1e-8)


def test_ball_rides_in_the_hand_until_release_then_flies_ballistically():
    cfg = ThrowConfig()
    r = simulate(SPEC_VECTORS[2][0])
    release = cfg.release_step + 1
    np.testing.assert_array_equal(r.ball[:release + 1], r.hand[:release + 1])
    assert not np.allclose(r.ball[release + 1], r.hand[release + 1])
    # in flight: constant horizontal velocity, vertical velocity falls by g dt per step
    flight = r.ball_dot[release:]
    np.testing.assert_allclose(flight[:, 0], flight[0, 0])
    np.testing.assert_allclose(np.diff(flight[:, 1]), -cfg.gravity * cfg.dt)


def test_reward_terms():
    r = simulate(SPEC_VECTORS[2][0])
    cfg = ThrowConfig()
    expected = (-cfg.control_weight * np.sum(r.u ** 2)
                - cfg.target_weight * np.sum((np.array(cfg.target) - r.ball[-1]) ** 2))
    assert r.reward == pytest.approx(expected, rel=1e-15)
    np.testing.assert_array_equal(r.u[-1], 0.0)


@pytest.mark.parametrize('kwargs, word', [
    ({'steps': 2}, 'steps'), ({'release_step': 99}, 'release_step'), ({'dt': 0.0}, 'dt'),
    ({'kp': -1.0}, 'gains'), ({'kd': math.nan}, 'kd'), ({'target': (2.0, math.inf)}, 'target'),
    ({'basis': 1}, 'basis'), ({'basis': 101}, 'basis'), ({'basis': 5.0}, 'basis'),
])
def test_bad_configs_are_refused_with_a_reason(kwargs, word):
    cfg = ThrowConfig(**kwargs)
    assert any(word in p for p in cfg.problems())
    with pytest.raises(ValueError, match=word):
        BatchEvaluator(cfg)


def test_default_config_is_valid():
    assert ThrowConfig().problems() == []


def test_the_best_policy_reaches_the_optimum_and_the_transfer_study_starts_from_it():
    import yaml

    from support import ROOT
    from throw_sim.model import BEST_POLICY, OPTIMUM

    assert simulate(np.array(BEST_POLICY)).reward == pytest.approx(OPTIMUM, abs=1e-6)
    config = yaml.safe_load((ROOT / 'config' / 'art_mujoco.yaml').read_text())['configurations']
    starts = [c['start'] for c in config.values() if 'start' in c]
    assert starts and all(tuple(s) == BEST_POLICY for s in starts)
