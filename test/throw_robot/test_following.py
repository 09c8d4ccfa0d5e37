"""The stand-in's following of a trajectory (following.py, engines' follow()): the DMP's
own trajectory followed gives the engine's answer for that θ, on every engine."""
import numpy as np
import pytest

from throw_robot import throws
from throw_sim.engines import engine_for
from throw_sim.following import release_step_of, sampled
from throw_sim.interface import robot_config
from throw_sim.model import ThrowConfig


@pytest.mark.parametrize('which', ['hw4', 'mujoco', 'reacher'])
def test_the_dmps_trajectory_followed_is_the_engines_answer(which):
    cfg = robot_config('reacher') if which == 'reacher' else ThrowConfig(engine=which)
    engine = engine_for(cfg)
    task = throws.Task(cfg, tuple(engine.joint_names), tuple(engine.start), 'gripper')
    thetas = np.random.default_rng(5).normal(0, 2 if which == 'reacher' else 60,
                                             (3, cfg.num_params))
    want = engine.evaluate(thetas)
    for i, theta in enumerate(thetas):
        qd, qd_dot = sampled(*throws.throw_points(task, theta), cfg)
        followed = engine.follow(qd[:, :-1], qd_dot[:, :-1], release_step_of(qd[:, -1]))
        effort = throws.effort_of(followed.u[:-1], cfg.steps)
        assert np.allclose(followed.landing, want.ball_final[i], rtol=0, atol=1e-9)
        assert np.isclose(throws.return_of(cfg, effort, followed.landing), want.rewards[i],
                          rtol=1e-9)


def test_a_gripper_that_never_opens_lands_nowhere():
    engine = engine_for(ThrowConfig())
    qd = np.tile(ThrowConfig().start, (100, 1))
    assert engine.follow(qd, np.zeros_like(qd), None).landing is None
