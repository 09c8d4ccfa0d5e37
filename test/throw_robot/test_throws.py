"""A throw on a robot as plain numpy: its trajectory, its joint states' window, the
return they give, and the stand-in's following of it, against the oracle."""
import numpy as np

from throw_robot import throws
from throw_sim.following import follow_homework, release_step_of, sampled
from throw_sim.model import BEST_POLICY, ThrowConfig, simulate

TASK = throws.Task(ThrowConfig(), ('shoulder', 'elbow'), (-np.pi, 0.0), 'gripper')


def test_the_trajectory_followed_is_the_oracles_throw():
    times, positions, velocities = throws.throw_points(TASK, BEST_POLICY)
    assert times.shape == (100,) and positions.shape == (100, 3)
    assert release_step_of(positions[:, 2]) == 50  # opens at step 51
    qd, qd_dot = sampled(times, positions, velocities, TASK.cfg)
    assert np.array_equal(qd, positions) and np.array_equal(qd_dot, velocities)
    followed = follow_homework(TASK.cfg, qd[:, :2], qd_dot[:, :2], 50)
    oracle = simulate(BEST_POLICY)
    assert np.array_equal(followed.u, oracle.u) and followed.landing == tuple(oracle.ball[-1])
    effort = throws.effort_of(followed.u[:-1], TASK.cfg.steps)  # the states k = 0 ... 98
    assert np.isclose(throws.return_of(TASK.cfg, effort, followed.landing), oracle.reward,
                      rtol=1e-12)


def test_a_trajectory_between_the_model_steps_is_interpolated_and_held_at_its_end():
    cfg = ThrowConfig(steps=5)
    qd, qd_dot = sampled([0.0, 0.025], [[0.0], [1.0]], None, cfg)
    assert np.allclose(qd[:, 0], [0.0, 0.4, 0.8, 1.0, 1.0]) and np.allclose(qd_dot[:3, 0], 40.0)


def test_the_effort_of_states_at_another_rate_is_their_mean_times_the_control_steps():
    u = np.ones((99, 2))
    assert throws.effort_of(u, 100) == 198.0
    assert throws.effort_of(np.ones((198, 2)), 100) == 198.0  # twice the rate


def test_the_window_holds_one_state_a_control_step_and_a_stall_is_named():
    first, last = TASK.window(10**9, pace=20.0)
    h = 0.01 / 20 * 1e9
    stamps = [10**9 + round(k * h) for k in range(100)]
    inside = [s for s in stamps if first <= s <= last]
    assert len(inside) == 99 and throws.coverage_problem(inside, (first, last), h) == ''
    said = throws.coverage_problem(inside[:50], (first, last), h)
    assert said.startswith('the joint states stopped during the throw: 50 came')
    assert throws.coverage_problem([], (first, last), h) == 'no joint states came during the throw'


def test_a_joint_out_of_its_limits_is_named():
    positions = np.zeros((5, 2))
    positions[3, 1] = 2.0
    assert throws.limit_problem(TASK, positions, []) == ''
    said = throws.limit_problem(TASK, positions, [-1, 1, -1, 1])
    assert said.startswith('the elbow joint left its limits [-1, 1] rad at joint state 3')


def test_the_way_back_ends_at_the_start_with_the_gripper_closed():
    times, positions, velocities = throws.back_points(TASK, [0.5, 0.2], 1.5)
    assert times.tolist() == [0.0, 1.5] and positions[-1].tolist() == [-np.pi, 0.0, 0.0]
    assert not velocities.any()


def test_what_is_not_a_number_is_named():
    fine = np.zeros((3, 2))
    assert throws.numbers_problem(fine, fine, (1.0, 2.0)) == ''
    bad = fine.copy()
    bad[1, 0] = np.nan
    assert 'an angle that is not a finite number' in throws.numbers_problem(bad, fine, None)
    assert 'an effort that is not a finite number' in throws.numbers_problem(fine, bad, None)
    assert 'is not a point of finite numbers' in throws.numbers_problem(fine, None, (np.inf, 0.0))
