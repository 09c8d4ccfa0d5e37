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
from support import demo, finish, output_of, set_parameters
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

    from throw_learner.clients import EvaluateClient, Spinner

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
