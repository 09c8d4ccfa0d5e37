"""The MuJoCo engine (throw_sim/mujoco_engine.py): its batches against its own step-by-step
loop, deterministic and split-invariant, and the spec's conventions in its throws."""
import numpy as np
import pytest

from throw_sim.engines import engine_for
from throw_sim.model import ThrowConfig, forward_kinematics
from throw_sim.mujoco_engine import MujocoError

CFG = ThrowConfig(engine='mujoco')
THETAS = np.random.default_rng(11).normal(0, 300, (9, 10))
SPEC_THETA = np.array([0, -200, -900, -1400, -2700, 0, -150, -750, -1050, -2050], dtype=float)


@pytest.fixture(scope='module')
def engine():
    return engine_for(CFG)


def test_a_batch_is_the_step_by_step_loop_bit_for_bit(engine):
    rewards, balls = engine.evaluate(THETAS[:4])
    for theta, reward, ball in zip(THETAS[:4], rewards, balls):
        ref_reward, ref_ball = engine.step_by_step(theta)
        assert reward == ref_reward and np.array_equal(ball, ref_ball)


def test_a_rows_answer_does_not_depend_on_its_batch_its_split_or_the_threads(engine):
    whole = engine.evaluate(THETAS)
    one_thread = engine_for(CFG, threads=1)
    parts = [one_thread.evaluate(THETAS[i:i + 2]) for i in range(0, len(THETAS), 2)]
    assert np.array_equal(whole[0], np.concatenate([p[0] for p in parts]))
    assert np.array_equal(whole[1], np.concatenate([p[1] for p in parts]))
    again = engine.evaluate(THETAS[::-1])
    assert np.array_equal(again[0][::-1], whole[0])


def test_the_ball_rides_at_the_hand_then_flies_under_ten_metres_per_second_squared(engine):
    throw = engine.rollout(SPEC_THETA)
    held = CFG.release_step + 2  # steps 0 ... release_step + 1: at the hand
    _elbow, hand = forward_kinematics(throw.q, CFG)
    assert np.abs(throw.ball[:held] - hand[:held]).max() < 5e-4  # the weld: a tenth of a mm
    # in flight: semi-implicit Euler of a free body, so the position's second difference
    # over a control step is exactly -g dt^2 in y and 0 in x (to rounding)
    flight = throw.ball[held:]
    second = flight[2:] - 2 * flight[1:-1] + flight[:-2]
    np.testing.assert_allclose(second[:, 1], -CFG.gravity * CFG.dt ** 2, rtol=1e-6)
    np.testing.assert_allclose(second[:, 0], 0.0, atol=1e-12)
    reward, ball = engine.evaluate(SPEC_THETA)
    assert np.array_equal(ball[0], throw.ball[-1]) and reward[0] == throw.reward


def test_the_arm_starts_hanging_at_rest_with_the_specs_angles(engine):
    throw = engine.rollout(np.zeros(10))
    np.testing.assert_allclose(throw.q[0], CFG.start)
    np.testing.assert_allclose(throw.hand[0], [0.0, -2.0], atol=1e-12)
    assert throw.u[-1].tolist() == [0.0, 0.0]  # no control at the last step
    # at theta = 0 the DMP holds the start, and the PD holds the arm against gravity
    assert np.abs(throw.q - CFG.start).max() < 0.05


def test_the_models_gains_and_target_are_the_configs():
    base = engine_for(CFG).evaluate(SPEC_THETA)
    softer = engine_for(ThrowConfig(engine='mujoco', kp=900.0)).evaluate(SPEC_THETA)
    elsewhere = engine_for(ThrowConfig(engine='mujoco', target=(1.5, 0.5))).evaluate(SPEC_THETA)
    assert softer[0][0] != base[0][0] and not np.array_equal(softer[1], base[1])
    assert np.array_equal(elsewhere[1], base[1]) and elsewhere[0][0] != base[0][0]


@pytest.mark.parametrize('text, says', [
    ('<mujoco><worldbody><body', 'cannot load the MuJoCo model'),
    ('<mujoco><worldbody><body name="x"><joint/><geom size="1"/></body></worldbody></mujoco>',
     'is not the arm this engine drives'),
])
def test_a_model_file_that_cannot_be_used_is_refused_with_the_reason(tmp_path, text, says):
    path = tmp_path / 'arm.xml'
    path.write_text(text)
    with pytest.raises(MujocoError) as err:
        engine_for(ThrowConfig(engine='mujoco', model_file=str(path)))
    assert says in str(err.value) and str(path) in str(err.value)
    with pytest.raises(MujocoError, match='cannot load'):
        engine_for(ThrowConfig(engine='mujoco', model_file=str(tmp_path / 'missing.xml')))


def test_an_overflowing_theta_is_minus_inf_never_nan(engine):
    rewards, _ = engine.evaluate(np.full((2, 10), 1e200))
    assert not np.isnan(rewards).any()


def test_an_unstable_rollout_writes_no_log_file_where_the_process_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    engine_for(CFG).evaluate(np.full((1, 10), 1e200))
    assert list(tmp_path.iterdir()) == []
