"""A robot's rollouts (throw_sim/robot.py) on both engines: noise on the landing and on
the torques, failures and limits, each row's drawn from its seed; the batches against
the step-by-step references, and off by default."""
import numpy as np
import pytest

from throw_protocols import FAILED, JOINT_LIMIT, OK, TORQUE_LIMIT
from throw_sim.engines import engine_for
from throw_sim.model import BEST_POLICY, BatchEvaluator, ThrowConfig, simulate

THETAS = np.random.default_rng(5).normal(0, 300, (24, 10))
SEEDS = np.arange(24, dtype=np.uint64) * 104729 + 17
ROBOTS = {'landing': dict(landing_noise=0.01), 'action': dict(action_noise=3.0),
          'failures': dict(failure_rate=0.3),
          'limits': dict(joint_limits=(-4.0, 0.5, -2.5, 2.5), torque_limit=500.0),
          'all': dict(landing_noise=0.01, action_noise=2.0, failure_rate=0.2, torque_limit=900.0)}


@pytest.mark.parametrize('robot', sorted(ROBOTS))
def test_the_batches_are_the_oracle_row_by_row_and_do_not_depend_on_their_batch(robot):
    cfg = ThrowConfig(**ROBOTS[robot])
    got = BatchEvaluator(cfg).evaluate(THETAS, SEEDS)
    for theta, seed, reward, ball, status, why in zip(THETAS, SEEDS, *got, got.status, got.why):
        ref = simulate(theta, cfg, int(seed))
        assert (ref.status, ref.why) == (status, why)
        if status == OK:
            assert reward == pytest.approx(ref.reward, rel=1e-9)
            np.testing.assert_allclose(ball, ref.landing, rtol=1e-9, atol=1e-9)
        else:
            assert reward == -np.inf and np.isnan(ball).all() and why
    alone = BatchEvaluator(cfg).evaluate(THETAS[7:8], SEEDS[7:8])
    assert np.array_equal(alone[0], got[0][7:8]) and alone.status[0] == got.status[7]


def test_each_rows_draws_are_a_fresh_pcg64s_of_its_seed_in_the_documented_order():
    """The batch's seeding (throw_sim/seeding.py, every row at once) against numpy's own
    PCG64(seed), a row at a time, for seeds of one and two 32-bit words."""
    from throw_sim.robot import draws
    from throw_sim.seeding import pcg64_states

    seeds = np.r_[np.array([0, 1, 2 ** 32 - 1, 2 ** 32, 2 ** 63, 2 ** 64 - 1], dtype=np.uint64),
                  np.random.default_rng(3).integers(0, 2 ** 64 - 1, 40, dtype=np.uint64), SEEDS]
    assert pcg64_states(seeds) == [np.random.PCG64(int(s)).state for s in seeds]
    cfg = ThrowConfig(**ROBOTS['all'])
    got = draws(cfg, seeds, len(seeds))
    for i, seed in enumerate(seeds):
        rng = np.random.Generator(np.random.PCG64(int(seed)))
        assert got.failed[i] == (rng.random() < cfg.failure_rate)
        assert np.array_equal(got.disturbance[i],
                              cfg.action_noise * rng.standard_normal((cfg.steps - 1, 2)))
        assert np.array_equal(got.landing[i], cfg.landing_noise * rng.standard_normal(2))


def test_with_everything_off_the_answers_are_the_homework_models_seeds_or_not():
    exact = BatchEvaluator()
    plain = exact.evaluate(THETAS)
    seeded = exact.evaluate(THETAS, SEEDS)
    assert np.array_equal(plain[0], seeded[0]) and np.array_equal(plain[1], seeded[1])
    assert (seeded.status == OK).all() and ThrowConfig().exact
    assert simulate(THETAS[0]).reward == simulate(THETAS[0], ThrowConfig(), 99).reward


def test_the_landings_scatter_has_the_std_asked_and_rows_are_independent():
    cfg = ThrowConfig(landing_noise=0.01)
    thetas = np.repeat(np.array(BEST_POLICY)[None], 2000, axis=0)
    got = BatchEvaluator(cfg).evaluate(thetas, np.arange(2000, dtype=np.uint64))
    true = BatchEvaluator().evaluate(thetas[:1])[1][0]
    scatter = got[1] - true
    np.testing.assert_allclose(scatter.std(axis=0), 0.01, rtol=0.05)
    assert abs(np.corrcoef(scatter[:-1, 0], scatter[1:, 0])[0, 1]) < 0.1  # seed by seed
    assert abs(np.corrcoef(scatter[:, 0], scatter[:, 1])[0, 1]) < 0.1
    again = BatchEvaluator(cfg).evaluate(thetas[:5], np.arange(5, dtype=np.uint64))
    assert np.array_equal(again[0], got[0][:5])  # the same seed, the same answer


def test_the_torque_noise_goes_through_the_dynamics_so_its_scatter_depends_on_theta():
    cfg = ThrowConfig(action_noise=2.0)
    seeds = np.arange(500, dtype=np.uint64)
    spreads = []
    for theta in (np.array(BEST_POLICY), np.zeros(10)):  # released high, or hanging
        got = BatchEvaluator(cfg).evaluate(np.repeat(theta[None], 500, axis=0), seeds)
        spreads.append(got[1].std(axis=0))
    # thrown, the scatter is mostly in height; hanging, sideways
    assert spreads[0][1] > 3 * spreads[0][0] and spreads[1][0] > 3 * spreads[1][1]


def test_failures_come_at_the_rate_asked_and_are_answered_as_failed():
    cfg = ThrowConfig(failure_rate=0.3)
    got = BatchEvaluator(cfg).evaluate(np.zeros((3000, 10)), np.arange(3000, dtype=np.uint64))
    assert got.failed.mean() == pytest.approx(0.3, abs=0.03)
    assert set(got.status) == {OK, FAILED} and (got[0][got.failed] == -np.inf).all()
    assert 'a reason θ does not control' in got.why[int(np.argmax(got.failed))]


def test_a_limit_reached_stops_the_rollout_and_a_theta_that_reaches_none_is_unaffected():
    cfg = ThrowConfig(joint_limits=(-4.0, 0.5, -2.5, 2.5), torque_limit=500.0)
    got = BatchEvaluator(cfg).evaluate(THETAS, SEEDS)
    exact = BatchEvaluator().evaluate(THETAS)
    assert {JOINT_LIMIT, TORQUE_LIMIT} <= set(got.status)
    kept = got.status == OK
    assert kept.sum() >= 10
    assert np.array_equal(got[0][kept], exact[0][kept]) and np.array_equal(got[1][kept], exact[1][kept])
    joint = got.why[int(np.argmax(got.status == JOINT_LIMIT))]
    assert joint.startswith('safety stop at step ') and 'joint reached its' in joint
    torque = got.why[int(np.argmax(got.status == TORQUE_LIMIT))]
    assert 'beyond the limit of 500 N m' in torque and (' shoulder ' in torque or ' elbow ' in torque)


@pytest.mark.parametrize('robot', ['all', 'limits'])
def test_mujoco_batches_are_its_step_by_step_loop_and_its_throws(robot):
    cfg = ThrowConfig(engine='mujoco', **ROBOTS[robot])
    engine = engine_for(cfg)
    thetas, seeds = THETAS[:6], SEEDS[:6]
    got = engine.evaluate(thetas, seeds)
    for theta, seed, reward, ball, status in zip(thetas, seeds, *got, got.status):
        ref_reward, ref_ball = engine.step_by_step(theta, int(seed))
        throw = engine.rollout(theta, int(seed))
        assert reward == ref_reward and throw.status == status
        assert np.array_equal(ball, ref_ball, equal_nan=True)
    if robot == 'limits':
        assert (got.status != OK).any()
        exact = engine_for(ThrowConfig(engine='mujoco')).evaluate(thetas)
        kept = got.status == OK
        assert np.array_equal(got[0][kept], exact[0][kept])


@pytest.mark.parametrize('bad, says', [
    (dict(landing_noise=-1.0), 'landing_noise must be >= 0'),
    (dict(failure_rate=1.5), 'failure_rate must be in [0, 1]'),
    (dict(joint_limits=(1.0, 0.0, -1.0, 1.0)), 'each low below its high'),
    (dict(joint_limits=(1.0, 2.0)), 'joint_limits must be empty or'),
])
def test_bad_robot_settings_are_refused_with_the_reason(bad, says):
    assert any(says in p for p in ThrowConfig(**bad).problems())
