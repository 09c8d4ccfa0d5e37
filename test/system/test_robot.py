"""throw_robot over a robot stand-in (throw_sim -p interface:=robot), each a process,
through standard messages only: a row's answer is the simulator's for the same θ, a
robot's faults answer rows failed and the next goes on, throw_check passes, and a learner
over two robots lands as over two simulators."""
import json

import numpy as np
import pytest

from support import output_of, set_parameters

pytestmark = pytest.mark.ros

PACE = 20.0
# seconds: the throw starts soon after it is sent, and the way back is short
QUICK = {'start_delay': 0.02, 'return_time': 0.2}


def robot_pair(start_node, ns='', stand_in=None, adapter=None):
    """A stand-in and its adapter, in namespace ns ('' the root): (the adapter's node name,
    the stand-in's process)."""
    extra = ['-r', f'__ns:={ns}'] if ns else []
    stand = start_node('throw_sim', {'interface': 'robot', 'real_time_factor': PACE, **(stand_in or {})},
               extra_args=extra)
    start_node('throw_robot', {'pace': PACE, **QUICK, **(adapter or {})}, extra_args=extra)
    return f'{ns}/throw_robot', stand


def client_of(ros_client, node: str):
    from throw_contract.client import EvaluateClient

    client = EvaluateClient(ros_client.node, ros_client.spinner, f'{node}/evaluate',
                            call_timeout=60.0)
    assert client.wait_for_service(20.0)
    return client


def test_a_row_through_the_adapter_is_the_simulators_answer(start_node, ros_client):
    from throw_sim.model import BEST_POLICY, BatchEvaluator

    client = client_of(ros_client, robot_pair(start_node)[0])
    thetas = np.vstack([BEST_POLICY, np.zeros(10),
                        np.random.default_rng(3).normal(0, 60, (4, 10))])
    got = client.evaluate(thetas)
    want = BatchEvaluator().evaluate(thetas)
    assert np.allclose(got.rewards, want.rewards, rtol=1e-9, atol=0)
    assert np.allclose(got.ball_final, want.ball_final, rtol=0, atol=1e-12)
    assert not got.status.any() and got.fingerprint.startswith('model ')


@pytest.mark.parametrize('arm', ['mujoco', 'reacher'])
def test_a_row_on_mujoco_through_the_adapter_lands_within_a_millimetre(start_node, ros_client, arm):
    from throw_sim.engines import engine_for
    from throw_sim.interface import robot_config
    from throw_sim.model import ThrowConfig

    engine = engine_for(robot_config('reacher') if arm == 'reacher' else ThrowConfig(engine=arm))
    cfg = engine.cfg
    node, _ = robot_pair(start_node, stand_in={'robot': 'reacher'} if arm == 'reacher' else {
        'engine': 'mujoco'}, adapter={
        'joints': list(engine.joint_names), 'start': [float(v) for v in engine.start],
        'target': list(cfg.target), 'landing_frame': 'world'})
    client = client_of(ros_client, node)
    thetas = np.random.default_rng(4).normal(0, 2 if arm == 'reacher' else 60, (4, cfg.num_params))
    got, want = client.evaluate(thetas), engine.evaluate(thetas)
    assert np.abs(got.ball_final - want.ball_final).max() < 1e-3
    assert np.allclose(got.rewards, want.rewards, rtol=1e-3)


def test_a_robots_faults_answer_their_rows_failed_and_the_next_goes_on(start_node, ros_client):
    from throw_sim.model import BEST_POLICY

    node, _ = robot_pair(start_node, adapter={'ready_timeout': 1.0, 'landing_timeout': 0.5,
                                           'joint_state_timeout': 0.5})
    client = client_of(ros_client, node)
    thetas = np.tile(BEST_POLICY, (2, 1))
    for fault, why in (('drop_landings', 'no landing on /ball_landing within 0.5 s'),
                       ('stall_throws', 'the joint states stopped during the throw')):
        assert [r.successful for r in set_parameters(ros_client, '/throw_sim', **{fault: 1})] == [True]
        got = client.evaluate(thetas)
        failed = np.flatnonzero(got.status)
        assert len(failed) == 1 and why in got.why[failed[0]], (fault, got.why)
        assert got.rewards[failed[0]] == -np.inf and np.isnan(got.ball_final[failed[0]]).all()
        ok = got.status == 0
        assert np.allclose(got.rewards[ok], -1.5979644, atol=1e-6), (fault, got.rewards)
    # not ready: that row failed, the request's later rows not thrown; the next request
    # (the robot sent back again) thrown
    assert [r.successful for r in set_parameters(ros_client, '/throw_sim', refuse_ready=1)] == [True]
    got = client.evaluate(np.tile(BEST_POLICY, (3, 1)))
    first = int(np.argmax(got.status != 0))
    assert got.why[first].startswith('the robot did not say it is ready within 1 s'), got.why
    assert all(w.startswith('not thrown: the robot did not') for w in got.why[first + 1:]), got.why
    assert np.allclose(client.evaluate(thetas).rewards, -1.5979644, atol=1e-6)


def test_throw_check_passes_against_the_adapter(start_node):
    from system.test_check import check, verdicts

    robot_pair(start_node, adapter={'max_batch': 8})
    done = check('/throw_robot/evaluate', '--rows', '4', '--timeout', '60')
    assert done.returncode == 0, done.stdout + done.stderr
    seen = verdicts(done.stdout)
    assert seen and set(seen.values()) <= {'PASS', '----'}, done.stdout


def test_gn_over_two_robots_lands_within_a_centimetre_as_over_two_simulators(start_node, tmp_path):
    for i in range(2):
        robot_pair(start_node, f'/robot_{i}')
    settings = {'algorithm': 'gn', 'seed': 0, 'max_iterations': 30, 'call_timeout': 30.0}
    proc = start_node('throw_learner', {
        'output_dir': str(tmp_path), 'run_name': 'robots', **settings,
        'evaluate_services': [f'/robot_{i}/throw_robot/evaluate' for i in range(2)]})
    assert proc.wait(timeout=300) == 0, output_of(proc)
    record = json.loads((tmp_path / 'robots' / 'result.json').read_text())
    miss = np.hypot(*(np.array(record['final_policy_landing']) - [2.0, 1.0]))
    assert miss < 0.01, (miss, record['iterations'])
    assert all(s['rows'] > 0 for s in record['servers'].values()), record['servers']


def test_a_stand_in_killed_mid_run_fails_its_rows_and_is_used_again_once_restarted(
        start_node, tmp_path, ros_client):
    import signal

    from geometry_msgs.msg import PointStamped

    from support import wait_for_iteration
    from throw_contract.names import BALL_LANDING

    stand_ins = [robot_pair(start_node, f'/robot_{i}', adapter={'ready_timeout': 1.0})[1]
                 for i in range(2)]
    proc = start_node('throw_learner', {
        'output_dir': str(tmp_path), 'run_name': 'kill', 'algorithm': 'em', 'seed': 0,
        'max_iterations': 15, 'tolerance': 0.0, 'call_timeout': 20.0,
        'evaluate_services': [f'/robot_{i}/throw_robot/evaluate' for i in range(2)]})
    wait_for_iteration(proc, 3)
    stand_ins[1].end(signal.SIGKILL)
    wait_for_iteration(proc, 6)
    heard = []
    ros_client.node.create_subscription(PointStamped, '/robot_1/ball_landing', heard.append,
                                        BALL_LANDING.qos)
    start_node('throw_sim', {'interface': 'robot', 'real_time_factor': PACE},
               extra_args=['-r', '__ns:=/robot_1'])
    assert ros_client.spinner.wait_until(lambda: len(heard) >= 10, 120), output_of(proc)
    assert proc.wait(timeout=300) == 0, output_of(proc)
    record = json.loads((tmp_path / 'kill' / 'result.json').read_text())
    assert record['status'] == 'max_iterations' and record['iterations'] == 15, record['status']
    assert sum(record['failures']) > 0 and record['servers']['/robot_1/throw_robot/evaluate']['rows']


def test_the_demo_learns_over_two_robots_and_its_bag_holds_their_messages(tmp_path):
    import subprocess
    import sys

    from support import ROOT
    from throw_bag.reader import Bag

    done = subprocess.run([sys.executable, '-m', 'throw_system.demo', '--robots', '2',
                           '--results', str(tmp_path / 'results'), '--bags', str(tmp_path / 'bags'),
                           '-p', 'max_iterations:=3', '-p', 'run_name:=r2'],
                          cwd=ROOT, capture_output=True, text=True, timeout=180,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'throw_robot /robot_1 exit 0' in done.stdout
    bag = Bag(tmp_path / 'bags' / 'r2')
    for i in range(2):  # a throw and the way back a row, one joint state a step
        trajectories = bag.count(f'/robot_{i}/joint_trajectory')
        assert trajectories >= 2 * 30 and bag.count(f'/robot_{i}/ball_landing') * 2 == trajectories
        assert bag.count(f'/robot_{i}/joint_states') >= 100 * trajectories // 2
    _stamp, first = next(bag.decoded('/robot_0/joint_trajectory'))
    assert list(first.joint_names) == ['shoulder', 'elbow', 'gripper'] and len(first.points) == 100


@pytest.mark.parametrize('params, words', [
    ({'joints': ['a', 'a']}, 'joints must be at most 32 names, each once'),
    ({'start': [0.0]}, 'start must have one angle a joint (2), got [0.0]'),
    ({'gripper_joint': 'elbow'}, "gripper_joint 'elbow' is one of the joints"),
    ({'position_limits': [1.0, 0.0, -1.0, 1.0]}, 'position_limits must be empty or [low, high]'),
    ({'model_fingerprint': 'x'}, 'model_fingerprint: computed by the node, not given'),
])
def test_a_bad_adapter_parameter_exits_2_with_one_line(start_node, params, words):
    proc = start_node('throw_robot', params)
    assert proc.wait(timeout=30) == 2
    out = output_of(proc)
    assert words in out and 'Traceback' not in out, out


def test_a_landing_in_another_frame_and_a_bad_trajectory_are_named_and_survived(start_node,
                                                                                ros_client):
    from trajectory_msgs.msg import JointTrajectory

    from throw_contract.names import JOINT_TRAJECTORY
    from throw_sim.model import BEST_POLICY

    node, stand_in = robot_pair(start_node, stand_in={'landing_frame': 'map'},
                                adapter={'landing_timeout': 0.5})
    client = client_of(ros_client, node)
    got = client.evaluate(np.array(BEST_POLICY)[None])
    assert got.why[0] == "the landing came in frame 'map', not 'world' (landing_frame)"
    publisher = ros_client.node.create_publisher(JointTrajectory, '/joint_trajectory',
                                                 JOINT_TRAJECTORY.qos)
    assert ros_client.spinner.wait_until(lambda: publisher.get_subscription_count() >= 1, 10)
    publisher.publish(JointTrajectory(joint_names=['shoulder']))  # no elbow, no gripper, no points
    assert ros_client.spinner.wait_until(lambda: 'not following a trajectory: the trajectory '
                                         'has no joint elbow, gripper' in output_of(stand_in), 10)
    assert stand_in.proc.poll() is None
    assert client.evaluate(np.array(BEST_POLICY)[None]).why[0].startswith('the landing came in frame')


def test_a_run_over_a_robot_interrupted_and_resumed_is_the_run_uninterrupted(start_node,
                                                                              tmp_path):
    """A robot stand-in answers alike whenever it is asked: a run's checkpoint and resume
    over a robot repeat the run bit for bit."""
    import signal

    from support import wait_for_iteration

    robot_pair(start_node, '/robot_0')
    service = ['/robot_0/throw_robot/evaluate']
    settings = {'output_dir': str(tmp_path), 'algorithm': 'em', 'seed': 2, 'max_iterations': 6,
                'num_samples': 12, 'tolerance': 0.0, 'evaluate_services': service}
    whole = start_node('throw_learner', {**settings, 'run_name': 'whole'})
    assert whole.wait(timeout=300) == 0, output_of(whole)
    cut = start_node('throw_learner', {**settings, 'run_name': 'cut'})
    wait_for_iteration(cut, 2)
    cut.end(signal.SIGINT)
    again = start_node('throw_learner', {'output_dir': str(tmp_path), 'resume': 'cut',
                                         'evaluate_services': service})
    assert again.wait(timeout=300) == 0, output_of(again)
    runs = [json.loads((tmp_path / n / 'result.json').read_text()) for n in ('whole', 'cut')]
    assert runs[1]['resumed_at'] and runs[0]['iterations'] == runs[1]['iterations'] == 6
    assert runs[0]['mean_returns'] == runs[1]['mean_returns']
    assert runs[0]['final_mean'] == runs[1]['final_mean']


def test_a_trajectory_too_long_or_too_far_ahead_is_not_followed(start_node, ros_client):
    from msg_utils.trajectories import trajectory_msg
    from trajectory_msgs.msg import JointTrajectory

    from throw_contract.names import JOINT_TRAJECTORY

    stand_in = start_node('throw_sim', {'interface': 'robot', 'real_time_factor': PACE})
    publisher = ros_client.node.create_publisher(JointTrajectory, '/joint_trajectory',
                                                 JOINT_TRAJECTORY.qos)
    assert ros_client.spinner.wait_until(lambda: publisher.get_subscription_count() >= 1, 20)
    names = ['shoulder', 'elbow', 'gripper']
    now = ros_client.node.get_clock().now().nanoseconds
    publisher.publish(trajectory_msg(names, [0.0, 1e7], np.zeros((2, 3)), np.zeros((2, 3))))
    publisher.publish(trajectory_msg(names, [0.0, 1.0], np.zeros((2, 3)), np.zeros((2, 3)),
                                     now + 10**15))
    said = 'not following a trajectory of 1e+07 s'
    assert ros_client.spinner.wait_until(lambda: said in output_of(stand_in) and output_of(
        stand_in).count('not following a trajectory of') == 2, 20), output_of(stand_in)
    assert stand_in.proc.poll() is None
