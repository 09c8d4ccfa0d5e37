"""The MuJoCo engine (throw_sim/mujoco_engine.py): its batches against its own step-by-step
loop, deterministic and split-invariant, and the spec's conventions in its throws."""
from pathlib import Path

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


def test_a_batch_of_another_basis_count_is_its_step_by_step_loop_bit_for_bit():
    cfg = ThrowConfig(engine='mujoco', basis=15)
    engine = engine_for(cfg)
    thetas = np.random.default_rng(15).normal(0, 300, (3, cfg.num_params))
    rewards, balls = engine.evaluate(thetas)
    for theta, reward, ball in zip(thetas, rewards, balls):
        ref_reward, ref_ball = engine.step_by_step(theta)
        assert reward == ref_reward and np.array_equal(ball, ref_ball)
    assert engine.fingerprint != engine_for(CFG).fingerprint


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


ARM = (Path(__file__).resolve().parents[2] / 'throw_sim' / 'arm.xml').read_text()


def arm_file(tmp_path, *edits, name='arm.xml'):
    """The packaged arm with each (old, new) text replaced, as a file."""
    text = ARM
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize('theta', [1e5, -3e5, 1e7, 1e10, 1e200])
def test_a_rollout_mujoco_found_unstable_is_minus_inf_in_batches_and_step_by_step(engine, theta):
    thetas = np.full((2, 10), theta)
    thetas[1, ::2] *= -1
    rewards, _ = engine.evaluate(thetas)
    assert rewards.tolist() == [-np.inf, -np.inf]
    assert [engine.step_by_step(t)[0] for t in thetas] == [-np.inf, -np.inf]
    assert engine.rollout(thetas[0]).reward == -np.inf


def test_batches_and_step_by_step_agree_at_every_scale_of_theta(engine):
    rng = np.random.default_rng(5)
    thetas = np.vstack([rng.normal(0, scale, (2, 10)) for scale in (1, 1e2, 1e3, 1e4, 3e4, 1e5)])
    rewards, balls = engine.evaluate(thetas)
    for theta, reward, ball in zip(thetas, rewards, balls):
        ref_reward, ref_ball = engine.step_by_step(theta)
        assert reward == ref_reward, theta
        if np.isfinite(reward):
            assert np.array_equal(ball, ref_ball)


def test_an_engine_shared_by_two_threads_answers_as_it_does_alone(engine):
    import threading

    batch = np.random.default_rng(3).normal(0, 300, (40, 10))
    alone = engine.evaluate(batch)
    throws_alone = [engine.rollout(t).ball for t in batch[:6]]
    got, throws, errors = [], [], []

    def batches():
        try:
            got.extend(engine.evaluate(batch) for _ in range(4))
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    def singles():
        try:
            throws.extend(engine.rollout(t).ball for _ in range(3) for t in batch[:6])
        except Exception as exc:  # noqa: BLE001
            errors.append(exc)

    workers = [threading.Thread(target=batches), threading.Thread(target=singles)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    assert not errors
    for rewards, balls in got:
        assert np.array_equal(rewards, alone[0]) and np.array_equal(balls, alone[1])
    for i, ball in enumerate(throws):
        assert np.array_equal(ball, throws_alone[i % 6])


@pytest.mark.parametrize('special', ['/dev/zero', 'fifo', 'folder', 'big'])
def test_a_model_file_that_is_not_a_small_regular_file_is_refused_at_once(tmp_path, special):
    import os
    import time

    path = {'/dev/zero': '/dev/zero', 'fifo': str(tmp_path / 'fifo'), 'folder': str(tmp_path),
            'big': str(tmp_path / 'big.xml')}[special]
    if special == 'fifo':
        os.mkfifo(path)
    if special == 'big':
        Path(path).write_text(ARM + ' ' * (5 << 20))
    start = time.monotonic()
    with pytest.raises(MujocoError) as err:
        engine_for(ThrowConfig(engine='mujoco', model_file=path))
    assert time.monotonic() - start < 2
    assert path in str(err.value)
    assert ('not a regular file' in str(err.value) or 'over the 4 MiB' in str(err.value)
            or 'Is a directory' in str(err.value)), err.value


def test_an_include_that_is_a_fifo_is_refused_at_once(tmp_path):
    import os

    os.mkfifo(tmp_path / 'part.xml')
    path = arm_file(tmp_path, ('<worldbody>', '<include file="part.xml"/>\n  <worldbody>'))
    with pytest.raises(MujocoError, match='part.xml.*not a regular file'):
        engine_for(ThrowConfig(engine='mujoco', model_file=path))


def test_the_fingerprint_covers_what_a_model_includes(tmp_path):
    part = tmp_path / 'links.xml'
    body = ARM[ARM.index('<worldbody>'):ARM.index('</worldbody>') + len('</worldbody>')]
    part.write_text(f'<mujoco>{body}</mujoco>')
    path = arm_file(tmp_path, (body, '<include file="links.xml"/>'), name='main.xml')
    cfg = ThrowConfig(engine='mujoco', model_file=path)
    before = engine_for(cfg)
    assert before.evaluate(SPEC_THETA)[0][0] == engine_for(CFG).evaluate(SPEC_THETA)[0][0]
    part.write_text(part.read_text().replace('size="0.03" mass="0.01"', 'size="0.03" mass="0.5"'))
    after = engine_for(cfg)
    assert after.fingerprint != before.fingerprint
    assert after.evaluate(SPEC_THETA)[0][0] != before.evaluate(SPEC_THETA)[0][0]
    assert engine_for(cfg).fingerprint == after.fingerprint  # and stable


def test_sensors_are_read_by_name_whatever_comes_before_them(tmp_path, engine):
    path = arm_file(tmp_path, ('<sensor>', '<sensor>\n    <framepos name="extra" objtype="body" '
                                           'objname="fore"/>'))
    other = engine_for(ThrowConfig(engine='mujoco', model_file=path))
    assert other.evaluate(SPEC_THETA)[0][0] == engine.evaluate(SPEC_THETA)[0][0]


@pytest.mark.parametrize('edit, says', [
    (('<body name="fore" pos="0 1 0">', '<body name="fore" pos="0.7 1 0">'), 'elbow and hand are at'),
    (('<site name="hand" pos="0 1 0"/>', '<site name="hand" pos="0 1 0.2"/>'), 'elbow and hand are at'),
    (('<position name="shoulder_p" joint="shoulder"', '<position name="shoulder_p" joint="elbow"'),
     'shoulder_p does not drive the joint shoulder'),
    (('<option timestep', '<option><flag gravity="disable"/></option>\n  <option timestep'),
     'disables gravity'),
    (('<joint name="elbow" type="hinge" axis="0 0 -1"/>',
      '<joint name="elbow" type="hinge" axis="0 0 1"/>'), 'elbow turns about'),
    (('fromto="0 0 0 0 1 0" size="0.02" mass="1"/>\n      <body',
      'fromto="0 0 0 0 1 0" size="0.02" mass="50"/>\n      <body'), 'links weigh (50.0, 1.0) kg'),
    (('<jointactuatorfrc name="u_elbow" joint="elbow"/>',
      '<jointactuatorfrc name="u_elbow" joint="shoulder"/>'), 'u_elbow is not the actuator torque'),
    (('<position name="elbow_p" joint="elbow" kp="1400"/>',
      '<position name="elbow_p" joint="elbow" kp="1400" gear="2"/>'), 'elbow_p is not a plain'),
])
def test_a_model_that_is_not_the_arm_is_refused_naming_what_differs(tmp_path, edit, says):
    with pytest.raises(MujocoError) as err:
        engine_for(ThrowConfig(engine='mujoco', model_file=arm_file(tmp_path, edit)))
    assert 'is not the arm this engine drives' in str(err.value) and says in str(err.value), \
        err.value


def test_settings_whose_rollout_cannot_fit_in_memory_are_refused_with_the_reason():
    with pytest.raises(MujocoError, match='100000 x substeps 1000 .* GiB'):
        engine_for(ThrowConfig(engine='mujoco', steps=100_000, substeps=1000))
    big = engine_for(ThrowConfig(engine='mujoco', steps=20_000, substeps=20), threads=1)
    assert big.chunk * big.row_bytes <= 256 << 20 and big.chunk < 256
