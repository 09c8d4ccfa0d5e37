"""Other arms than the homework's, each node a process: a simulator of a packaged robot
(Gymnasium's reacher and pusher) declares its joints' theta and answers as its engine in
this process; a bad robot stops the node with one line naming what the model has; and a
learner over ROS lands within 1 cm of a target the arm can reach."""
import json

import numpy as np
import pytest

from support import learner_over, output_of, served_model, sims_in_namespaces

pytestmark = pytest.mark.ros


def engine_of(robot: str, **values):
    from throw_sim.engines import engine_for
    from throw_sim.interface import robot_config

    return engine_for(robot_config(robot, **values))


def test_a_simulator_of_the_pusher_serves_its_seven_joints_as_in_process(start_node, ros_client):
    start_node('throw_sim', {'robot': 'pusher'})
    assert ros_client.wait_for_service(15.0)
    cfg, num_params = served_model(ros_client)
    engine = engine_of('pusher')
    assert num_params == 35 == cfg.num_params and cfg.robot == 'pusher'
    assert cfg.target == (0.9, -0.4) and len(cfg.joints) == 7  # the description's
    thetas = np.random.default_rng(2).normal(0, 200, (8, 35))
    rewards, balls = ros_client.evaluate(thetas)
    want = engine.evaluate(thetas)
    assert np.array_equal(rewards, want.rewards) and np.array_equal(balls, want.ball_final)
    from sensor_msgs.msg import JointState

    from throw_contract.names import JOINT_STATES

    seen = []
    ros_client.node.create_subscription(JointState, '/joint_states', seen.append, JOINT_STATES.qos)
    ros_client.spinner.wait_until(lambda: ros_client.node.count_publishers('/joint_states'), 10)
    assert ros_client.evaluate(thetas[:2], publish=True)[0].tolist() == want.rewards[:2].tolist()
    ros_client.spinner.wait_until(lambda: len(seen) >= 200, 10)
    assert len(seen) == 200 and {tuple(m.name) for m in seen} == {cfg.joints}
    assert len(seen[0].position) == 7 and seen[0].position.tolist() == list(engine.built.start)


def test_a_learner_over_two_robots_of_one_size_uses_only_the_first(start_node, tmp_path):
    """The reacher and the homework's arm on MuJoCo both take 10 parameters; their
    models differ, so their answers never mix."""
    start_node('throw_sim', {'robot': 'reacher'}, extra_args=['-r', '__ns:=/sim_0'])
    start_node('throw_sim', {'engine': 'mujoco'}, extra_args=['-r', '__ns:=/sim_1'])
    settings = dict(algorithm='cmaes', seed=1, max_iterations=4, tolerance=0.0)
    proc = learner_over(start_node, tmp_path, 2, 'two', settings)
    assert proc.wait(timeout=120) == 0, output_of(proc)
    said = output_of(proc)
    assert 'not using /sim_1/throw_sim/evaluate: it serves another model: ' in said, said
    assert "robot '' (not 'reacher')" in said, said
    record = json.loads((tmp_path / 'two' / 'result.json').read_text())
    assert record['model']['robot'] == 'reacher' and len(record['final_mean']) == 10
    servers = record['servers']  # the run's rows and its final throw, all the reacher's
    assert servers['/sim_0/throw_sim/evaluate']['rows'] > record['evaluations']
    assert servers['/sim_1/throw_sim/evaluate']['rows'] == 0


@pytest.mark.parametrize('params, says', [
    ({'robot': 'pusher7'}, "robot 'pusher7' is neither a packaged robot (arm, pusher, reacher)"),
    ({'robot': 'reacher', 'joints': ['joint0', 'elbow']},
     "has no joint 'elbow'; its joints: joint0 (hinge), joint1 (hinge)"),
    ({'robot': 'reacher', 'hand': 'palm'}, "the hand 'palm' is neither a site nor a body"),
    ({'robot': 'reacher', 'start': [0.0, 0.0, 1.0]}, 'start has 3 angles for 2 joints'),
    ({'robot': 'reacher', 'engine': 'hw4'}, 'applies only to engine mujoco'),
    ({'engine': 'mujoco', 'joints': ['shoulder']}, 'joints applies to a robot (-p robot:=pusher'),
])
def test_a_bad_robot_stops_the_simulator_with_one_line(start_node, params, says):
    proc = start_node('throw_sim', params)
    assert proc.wait(timeout=30) == 2
    said = output_of(proc)
    assert says in said and 'Traceback' not in said, said


@pytest.mark.parametrize('robot', ['reacher', 'pusher'])
def test_cmaes_lands_within_1_cm_of_a_reachable_target_in_4_of_5_seeds_over_ros(
        start_node, ros_client, tmp_path, robot):
    """The target is where a known theta lands, so the arm can reach it; CMA-ES (the
    learner docs/robots.md recommends on both) learns over ROS in 5000 rollouts (200
    batches of 25), and its final policy, thrown on the simulator, lands within 1 cm of
    it in at least 4 of 5 seeds (the seeds after the verdict is decided are not run)."""
    engine = engine_of(robot)
    known = np.random.default_rng(11).normal(0, 200, engine.cfg.num_params)
    target = [float(v) for v in engine.evaluate(known[None]).ball_final[0]]
    sims_in_namespaces(start_node, 1, {'robot': robot, 'target': target})
    settings = dict(algorithm='cmaes', num_samples=25, max_iterations=200, tolerance=0.0)
    misses = []
    for seed in range(50, 55):
        if sum(m <= 0.01 for m in misses) >= 4 or sum(m > 0.01 for m in misses) >= 2:
            break  # decided: the seeds left cannot change the verdict
        proc = learner_over(start_node, tmp_path, 1, f'{robot}{seed}', {**settings, 'seed': seed})
        assert proc.wait(timeout=300) == 0, output_of(proc)
        result = json.loads((tmp_path / f'{robot}{seed}' / 'result.json').read_text())
        assert result['evaluations'] <= 5000 and len(result['final_mean']) == engine.cfg.num_params
        landing = engine.evaluate(np.array([result['final_mean']])).ball_final[0]
        misses.append(float(np.linalg.norm(landing - np.array(target))))
    assert sum(m <= 0.01 for m in misses) >= 4, misses


def test_a_descriptions_gains_a_joint_are_the_simulators_and_its_models(start_node, ros_client,
                                                                        tmp_path):
    path = tmp_path / 'reacher_gains.yaml'
    path.write_text('model: gymnasium:envs/mujoco/assets/reacher.xml\njoints: [joint0, joint1]\n'
                    'hand: fingertip\nkp: [300.0, 100.0]\nkd: 20.0\nsubsteps: 2\n'
                    'integrator: implicitfast\n')
    start_node('throw_sim', {'robot': str(path)})
    assert ros_client.wait_for_service(15.0)
    cfg, num_params = served_model(ros_client)
    assert cfg.gains == (300.0, 100.0, 20.0, 20.0) and num_params == 10
    thetas = np.random.default_rng(5).normal(0, 200, (4, 10))
    rewards, _balls = ros_client.evaluate(thetas)
    assert np.array_equal(rewards, engine_of(str(path)).evaluate(thetas).rewards)
