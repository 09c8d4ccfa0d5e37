"""Hostile but plausible inputs and signals at awkward moments, each safe."""
import os
import resource
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from sensor_msgs.msg import JointState

from ball_throw_interfaces.srv import EvaluatePolicy
from msg_utils import qos
from support import demo, finish, output_of, set_parameters, wait_for_iteration
from throw_system.processes import executable

pytestmark = pytest.mark.ros


@pytest.mark.parametrize('param, words', [('seed:=abc', 'seed must be an integer'),
                                          ('algorithm:=nope', 'algorithm must be one of'),
                                          ('run_name:=a/b', 'plain folder name'),
                                          ('sigma:=1e-200', 'sigma must be 0'),
                                          ('lamda:=3', "unknown throw_learner parameter 'lamda'"),
                                          ('serve:=true', 'the demo runs one learning run')])
def test_demo_refuses_bad_learner_parameters_before_starting_anything(tmp_path, param, words):
    code, out, err = finish(demo(tmp_path, '-p', param), timeout=30)
    assert code == 2 and words in err and err.count('\n') == 1, err
    assert 'Traceback' not in out + err and not (tmp_path / 'bags').exists()


def pids_with(text):
    for pid in os.listdir('/proc'):
        if pid.isdigit():
            try:
                if text in Path(f'/proc/{pid}/cmdline').read_bytes().decode(errors='replace'):
                    yield int(pid)
            except OSError:
                pass


def test_demo_whose_learner_is_killed_exits_1_and_names_no_missing_folder(tmp_path):
    proc = demo(tmp_path, '-p', 'run_name:=killed', '-p', 'algorithm:=pg', '-p',
                'max_iterations:=1000000', '-p', 'tolerance:=0.0', '--no-record')
    try:
        deadline = time.monotonic() + 30
        learners = []
        while not learners and time.monotonic() < deadline:
            learners = [p for p in pids_with('run_name:=killed')
                        if 'throw_learner' in Path(f'/proc/{p}/cmdline').read_text(errors='replace')
                        and p != proc.pid]
            time.sleep(0.2)
        assert learners
        time.sleep(2.0)
        for pid in learners:
            os.kill(pid, signal.SIGKILL)
    finally:
        code, out, err = finish(proc)
    assert code == 1 and 'killed by SIGKILL' in out + err, out + err
    assert 'results in' not in out and 'Traceback' not in err


def test_demo_whose_recorder_cannot_start_fails_at_once(tmp_path):
    (tmp_path / 'bags').write_text('a file where the bags folder should be')
    start = time.monotonic()
    code, out, err = finish(demo(tmp_path, '-p', 'run_name:=taken'), timeout=60)
    assert code == 1 and 'throw_record exited (exit 2)' in err, out + err
    assert time.monotonic() - start < 15 and 'Traceback' not in err
    assert not (tmp_path / 'results' / 'taken').exists()


def test_two_demos_at_once_record_two_separate_bags(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}
    procs = [demo(tmp_path, '-p', 'max_iterations:=5', '-p', 'tolerance:=0.0', env=env)
             for _ in range(2)]
    results = [finish(p) for p in procs]
    assert [r[0] for r in results] == [0, 0], results
    bags = sorted((tmp_path / 'bags').iterdir())
    assert len(bags) == 2
    for bag in bags:
        meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        counts = {t['topic_metadata']['name']: t['message_count']
                  for t in meta['topics_with_message_count']}
        assert counts['/throw_learner/progress'] == 5 and counts['/joint_states'] == 500


@pytest.mark.parametrize('name', ['throw_sim', 'throw_learner', 'throw_record'])
@pytest.mark.parametrize('delay', [0.02, 0.4])
def test_a_signal_during_start_up_is_a_clean_exit(tmp_path, start_node, name, delay):
    params = {'throw_sim': {}, 'throw_learner': {'output_dir': str(tmp_path)},
              'throw_record': {'bag_dir': str(tmp_path)}}[name]
    proc = start_node(name, params)
    time.sleep(delay)
    assert proc.end(signal.SIGINT, timeout=20) == 0, output_of(proc)
    out = output_of(proc)
    assert 'Traceback' not in out and 'ImportError' not in out and 'KeyboardInterrupt' not in out


def test_recorder_with_a_full_disk_stops_cleanly_and_says_so(tmp_path, ros_client):
    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, 64 * 1024))

    proc = subprocess.Popen([executable('throw_record'), '--ros-args', '-p', f'bag_dir:={tmp_path}',
                             '-p', 'run_name:=full', '-p', 'topics:=["/full"]', '-p',
                             'chunk_size:=4096', '-p', 'flush_period:=0.05'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            preexec_fn=limit, start_new_session=True)
    try:
        pub = ros_client.node.create_publisher(JointState, '/full', qos.ROLLOUT_STREAM)
        assert ros_client.spinner.wait_until(lambda: pub.get_subscription_count() > 0, 20)
        for i in range(5000):
            pub.publish(JointState(name=['a'] * 10, position=[float(i)] * 10))
            if proc.poll() is not None:
                break
            if i % 200 == 199:
                ros_client.spinner.wait_until(lambda: False, 0.05)
        code, out, _ = finish(proc, timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert code == 1, out
    assert 'cannot write' in out and 'throw_replay recover' in out and 'Traceback' not in out


def set_param(ros_client, name, text):
    return set_parameters(ros_client, '/throw_sim', **{name: text})[0]


def test_introspection_none_at_start_and_changed_at_run_time(start_node, ros_client):
    events = []
    node = ros_client.node
    node.create_subscription(EvaluatePolicy.Event, '/throw_sim/evaluate/_service_event',
                             events.append, qos.SERVICE_EVENTS)
    sim = start_node('throw_sim', {'introspection': 'none'})
    assert ros_client.wait_for_service(15.0), output_of(sim)
    ros_client.spinner.wait_until(lambda: False, 0.5)
    ros_client.evaluate(np.zeros(10))
    ros_client.spinner.wait_until(lambda: False, 0.5)
    assert events == []
    assert set_param(ros_client, 'introspection', 'contents').successful
    ros_client.evaluate(np.zeros(10))
    assert ros_client.spinner.wait_until(lambda: len(events) >= 2, 5)
    assert len(events[0].request[0].thetas) == 10 if events[0].request else True
    assert set_param(ros_client, 'introspection', 'none').successful
    ros_client.spinner.wait_until(lambda: False, 0.3)
    seen = len(events)
    ros_client.evaluate(np.zeros(10))
    ros_client.spinner.wait_until(lambda: False, 0.5)
    assert len(events) == seen
    refused = set_param(ros_client, 'introspection', 'sometimes')
    assert not refused.successful and 'one of none, metadata, contents' in refused.reason


def test_off_from_yaml_gets_a_clear_message(start_node):
    proc = start_node('throw_sim', {'introspection': False})
    assert proc.wait(timeout=20) == 2
    assert 'introspection' in output_of(proc) and 'Traceback' not in output_of(proc)


def test_a_request_is_answered_while_another_clients_throws_stream(start_node, ros_client):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from msg_utils.spinner import Spinner
    from throw_contract.client import EvaluateClient

    start_node('throw_sim')
    assert ros_client.wait_for_service(15.0)
    other = rclpy.create_node('streaming_client')
    executor = SingleThreadedExecutor()
    executor.add_node(other)
    streamer = EvaluateClient(other, Spinner(executor), '/throw_sim/evaluate', 60.0)
    assert streamer.wait_for_service(15.0)
    finished = []
    thread = threading.Thread(target=lambda: (streamer.evaluate(np.zeros((40, 10)), publish=True),
                                              finished.append(time.monotonic())))
    thread.start()
    time.sleep(0.3)
    answered = []
    for _ in range(5):
        ros_client.evaluate(np.zeros((25, 10)))
        answered.append(time.monotonic())
    stream_done_before = bool(finished)
    thread.join(timeout=60)
    other.destroy_node()
    # all five answers came while the 40-throw stream was still going
    assert not stream_done_before and finished and answered[-1] < finished[0]


def test_a_service_at_the_root_namespace_is_refused_in_one_line(start_node, tmp_path):
    proc = start_node('throw_learner', {'evaluate_service': '/evaluate',
                                        'output_dir': str(tmp_path / 'out')})
    assert proc.wait(timeout=30) == 2
    log = output_of(proc)
    assert '/evaluate is at the root namespace' in log and 'Traceback' not in log
    assert log.count('\n') == 1 and not (tmp_path / 'out').exists()


def test_a_resume_against_an_edited_model_file_is_refused_and_writes_nothing(start_node,
                                                                          tmp_path):
    import json
    import shutil

    from support import ROOT

    arm = tmp_path / 'arm.xml'
    shutil.copy(ROOT / 'throw_sim' / 'arm.xml', arm)
    sim = start_node('throw_sim', {'engine': 'mujoco', 'model_file': str(arm),
                                   'real_time_factor': 20.0})
    first = start_node('throw_learner', {'output_dir': str(tmp_path), 'run_name': 'r',
                                         'max_iterations': 100, 'tolerance': 0.0,
                                         'num_samples': 4})
    wait_for_iteration(first, 2, 60)
    assert first.end() == 0
    before = {p.name: p.read_bytes() for p in (tmp_path / 'r').iterdir()}
    assert json.loads(before['result.json'])['model_fingerprint'].startswith('model ')
    assert sim.end() == 0
    arm.write_text(arm.read_text().replace('mass="0.01"', 'mass="0.02"'))  # the ball's
    start_node('throw_sim', {'engine': 'mujoco', 'model_file': str(arm)})
    again = start_node('throw_learner', {'output_dir': str(tmp_path), 'resume': 'r'})
    assert again.wait(timeout=60) == 1
    assert 'the same parameters, another model (was its model file edited?)' in output_of(again)
    assert {p.name: p.read_bytes() for p in (tmp_path / 'r').iterdir()} == before


@pytest.mark.parametrize('node', ['throw_sim', 'throw_record', 'throw_learner'])
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_in_a_nodes_first_instants_ends_it_never_lost(start_node, tmp_path, node, sig):
    params = {'throw_record': {'bag_dir': str(tmp_path / 'bags')},
              'throw_learner': {'output_dir': str(tmp_path / 'out')}}.get(node, {})
    for delay in (0.0, 0.01, 0.03, 0.08, 0.15, 0.3):
        proc = start_node(node, params)
        time.sleep(delay)
        proc.proc.send_signal(sig)  # once, whatever the node is doing
        try:
            code = proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            pytest.fail(f'{node} ran on after a signal {delay} s after its start')
        assert code == 0, (delay, output_of(proc))
        assert 'Traceback' not in output_of(proc)


def test_a_demo_with_a_discovery_server_variable_that_names_no_server_exits_2_at_once(tmp_path):
    env = {**os.environ, 'ROS_DISCOVERY_SERVER': 'garbage'}
    start = time.monotonic()
    code, out, err = finish(demo(tmp_path, '-p', 'run_name:=g', env=env), timeout=30)
    assert code == 2 and time.monotonic() - start < 10, out + err
    assert "ROS_DISCOVERY_SERVER=garbage: 'garbage': garbage is not an address" in err
    assert err.count('\n') == 1 and not (tmp_path / 'bags').exists()
    assert not (tmp_path / 'results' / 'g').exists()


def test_a_node_given_a_discovery_server_variable_that_names_no_server_exits_2(start_node):
    proc = start_node('throw_sim', env={**os.environ, 'ROS_DISCOVERY_SERVER': '1.2.3.4:0'})
    assert proc.wait(timeout=30) == 2
    assert 'the port must be 1 to 65535' in output_of(proc)


def test_the_demos_wait_names_a_node_that_died_at_its_start_and_its_exit(start_node, tmp_path):
    """The demo's wait (rclpy initialised in a process of its own, as the demo's)."""
    import sys

    recorder = start_node('throw_record', {'bag_dir': str(tmp_path / 'bags'), 'run_name': 'x'})
    sim = start_node('throw_sim', {'engine': 'bullet'})  # refused: exit 2
    assert sim.wait(timeout=30) == 2
    code = """
from types import SimpleNamespace
from throw_bag.record_node import NODE
from throw_sim.interface import NAMES
from throw_system.demo import DemoError, wait_until_heard

class Exited:
    name = 'throw_sim'
    proc = SimpleNamespace(poll=lambda: 2, returncode=2)

class Recorder:
    name = 'throw_record'
    proc = SimpleNamespace(poll=lambda: None)

try:
    wait_until_heard(Recorder(), NODE, list(NAMES.resolved_topics()), [], timeout=30,
                     children=[Exited(), Recorder()])
except DemoError as exc:
    print(exc)
"""
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60)
    assert 'throw_sim exited at its start (exit 2' in done.stdout, done.stdout + done.stderr
    assert recorder.proc.poll() is None


def test_integers_for_numbers_and_on_off_are_taken_as_typed(start_node, tmp_path):
    """`-p sigma:=1 -p tolerance:=0 -p noise:=on`, as the help text and the docs write
    them; `-p failure_rate:=2` is refused by its range, not by rclpy's types."""
    bad = start_node('throw_sim', extra_args=['-p', 'failure_rate:=2'])
    assert bad.wait(timeout=20) == 2
    assert 'failure_rate must be in [0, 1], got 2.0' in output_of(bad), output_of(bad)
    start_node('throw_sim', extra_args=['-p', 'kp:=1400'])
    learner = start_node('throw_learner', {'output_dir': str(tmp_path), 'run_name': 'typed',
                                           'algorithm': 'gn', 'max_iterations': 3},
                         extra_args=['-p', 'sigma:=100', '-p', 'tolerance:=0', '-p', 'noise:=off'])
    assert learner.wait(timeout=60) == 0, output_of(learner)
    assert 'sigma is spelt gn.sigma now' in output_of(learner)  # the flat name, for a release
    import json

    result = json.loads((tmp_path / 'typed' / 'result.json').read_text())
    assert result['params']['sigma'] == 100.0 and result['iterations'] == 3
    own = start_node('throw_learner', {'output_dir': str(tmp_path), 'run_name': 'own',
                                       'algorithm': 'gn', 'max_iterations': 3},
                     extra_args=['-p', 'gn.sigma:=50', '-p', 'gn.pool:=3'])
    assert own.wait(timeout=60) == 0 and 'spelt' not in output_of(own), output_of(own)
    params = json.loads((tmp_path / 'own' / 'result.json').read_text())['params']
    assert (params['sigma'], params['pool']) == (50.0, 3)


def test_the_demo_runs_with_integers_for_numbers_and_noise_off_as_typed(tmp_path):
    code, out, err = finish(demo(tmp_path, '-p', 'algorithm:=gn', '-p', 'sigma:=100', '-p',
                                 'tolerance:=0', '-p', 'noise:=off', '-p', 'max_iterations:=3',
                                 '--sim', 'kp:=1400'), timeout=120)
    assert code == 0, out + err
    assert 'max_iterations after 3 iterations' in out + err, out + err
