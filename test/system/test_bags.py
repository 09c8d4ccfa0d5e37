"""Bags: the demo's three processes record a run; rosbags, an independent reader,
checks it; throw_replay reads, plays, renders and recovers; bad bags are refused."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from sensor_msgs.msg import JointState

from ball_throw_interfaces.msg import LearningProgress
from msg_utils import qos
from support import ROOT, assert_throw_is_the_oracles, call_main, output_of
from throw_bag.reader import Bag, BagError, readable_prefix
from throw_bag.replay import main as replay_main

pytestmark = pytest.mark.ros
ITERATIONS = 12


def run_cmd(*args, timeout=120, **kw):
    return subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL, **kw)


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """One demo run (sim + recorder + learner as processes) into a temporary folder."""
    tmp = tmp_path_factory.mktemp('demo')
    done = run_cmd('-m', 'throw_system.demo', '--results', str(tmp / 'results'),
                   '--bags', str(tmp / 'bags'), '-p', f'max_iterations:={ITERATIONS}',
                   '-p', 'run_name:=run', '-p', 'tolerance:=0.0')
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'Traceback' not in done.stdout + done.stderr
    result = json.loads((tmp / 'results' / 'run' / 'result.json').read_text())
    return tmp / 'bags' / 'run', result


def rosbags_typestore(connections):
    """rosbags' typestore with every type the bag defines, read from the bag itself.

    rosbags names every parsed type pkg/msg/T; a service event is pkg/srv/S_Event,
    so it is registered once more under its real name.
    """
    store = get_typestore(Stores.EMPTY)
    for conn in connections:
        types = get_types_from_msg(conn.msgdef.data, conn.msgtype)
        if '/srv/' in conn.msgtype:
            pkg, _, name = conn.msgtype.split('/')
            types[conn.msgtype] = types.pop(f'{pkg}/srv/msg/{name}')
        store.register(types)
    return store


def rosbags_messages(path, topic):
    with Reader(path) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        store = rosbags_typestore(reader.connections)
        return [store.deserialize_cdr(raw, c.msgtype)
                for c, _t, raw in reader.messages(connections=conns)]


def test_bag_layout_and_links(recorded):
    bag_dir, result = recorded
    assert sorted(p.name for p in bag_dir.iterdir()) == ['metadata.yaml', 'run_0.mcap']
    meta = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['ros_distro'] == 'jazzy' and meta['relative_file_paths'] == ['run_0.mcap']
    assert meta['custom_data']['ball_throw.run_name'] == 'run'
    assert meta['custom_data']['ball_throw.results'].endswith('results/run')
    assert result['bag'].endswith('bags/run')
    for entry in meta['topics_with_message_count']:
        assert isinstance(entry['topic_metadata']['offered_qos_profiles'], list)


def test_mcap_follows_the_rosbag2_conventions(recorded):
    bag_dir, _ = recorded
    with open(bag_dir / 'run_0.mcap', 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
    assert summary.statistics.message_count > 0 and summary.chunk_indexes
    for schema in summary.schemas.values():
        assert schema.encoding == 'ros2msg'
    joint = next(s for s in summary.schemas.values() if s.name == 'sensor_msgs/msg/JointState')
    assert '\n' + '=' * 80 + '\nMSG: std_msgs/Header\n' in joint.data.decode()
    for channel in summary.channels.values():
        assert channel.message_encoding == 'cdr'
        profiles = yaml.safe_load(channel.metadata['offered_qos_profiles'])
        assert profiles and {'history', 'depth', 'reliability', 'durability'} <= set(profiles[0])
        assert channel.metadata['topic_type_hash'].startswith('RIHS01_')


@pytest.mark.parametrize('which', ['directory', 'bare mcap'])
def test_rosbags_reads_counts_that_match_metadata(recorded, which):
    bag_dir, _ = recorded
    path = bag_dir if which == 'directory' else bag_dir / 'run_0.mcap'
    meta = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    expected = {t['topic_metadata']['name']: t['message_count']
                for t in meta['topics_with_message_count']}
    with Reader(path) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert reader.message_count == meta['message_count']
        # the counts come from the index; also read every message through
        seen = {}
        for conn, _t, _raw in reader.messages():
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
    assert counts == expected == seen
    assert expected['/throw_learner/progress'] == ITERATIONS
    assert expected['/joint_states'] == expected['/ball_pose'] == expected['/throw_sim/markers'] \
        == 100 * ITERATIONS


@pytest.mark.parametrize('which', ['directory', 'bare mcap'])
def test_throws_decode_to_what_the_simulator_computed(recorded, which):
    bag_dir, result = recorded
    path = bag_dir if which == 'directory' else bag_dir / 'run_0.mcap'
    progress = rosbags_messages(path, '/throw_learner/progress')
    joints = rosbags_messages(path, '/joint_states')
    poses = rosbags_messages(path, '/ball_pose')
    assert [p.iteration for p in progress] == list(range(1, ITERATIONS + 1))
    assert [p.mean_return for p in progress] == result['mean_returns']
    assert progress[-1].mean.tolist() == result['final_mean']
    for i, p in enumerate(progress):  # after iteration i+1 the mean policy's throw
        assert_throw_is_the_oracles(p.mean, joints[100 * i:100 * (i + 1)],
                                    poses[100 * i:100 * (i + 1)])


def test_service_events_hold_the_thetas_and_rewards_the_learner_saw(recorded):
    bag_dir, result = recorded
    events = rosbags_messages(bag_dir, '/throw_sim/evaluate/_service_event')
    responses = [e for e in events if e.info.event_type == 2]  # RESPONSE_SENT
    requests = [e for e in events if e.info.event_type == 1]   # REQUEST_RECEIVED
    # the learner's probe first (empty, refused), then per iteration the batch and the
    # mean's published throw, then the final mean's
    assert len(requests) == len(responses) == 1 + 2 * ITERATIONS + 1
    assert len(requests[0].request[0].thetas) == 0 and not responses[0].response[0].success
    learning = [(q.request[0], r.response[0]) for q, r in zip(requests, responses)
                if len(q.request[0].thetas) == 25 * 10]
    assert len(learning) == ITERATIONS
    for k, (_req, resp) in enumerate(learning):
        assert resp.success and len(resp.rewards) == 25
        assert float(np.mean(resp.rewards)) == result['mean_returns'][k]
    # the same seed in-process draws the same thetas
    from throw_learner.algorithms import make_algorithm
    from throw_sim.model import BatchEvaluator

    algo = make_algorithm('em', dim=10, seed=0, tolerance=0.0)
    ev = BatchEvaluator()
    for req, resp in learning:
        thetas = algo.ask()
        assert np.array_equal(np.asarray(req.thetas).reshape(25, 10), thetas)
        rewards, _ = ev.evaluate(thetas)
        assert np.array_equal(np.asarray(resp.rewards), rewards)
        algo.tell(thetas, rewards)


def test_replay_info(recorded):
    bag_dir, result = recorded
    done = run_cmd('-m', 'throw_bag.replay', 'info', str(bag_dir))
    assert done.returncode == 0, done.stderr
    out = done.stdout
    counts = {line.split()[0]: int(line.split()[1]) for line in out.splitlines()
              if line.startswith('  /')}
    assert counts['/joint_states'] == counts['/ball_pose'] == 100 * ITERATIONS
    assert counts['/throw_learner/progress'] == ITERATIONS
    for topic in ('/joint_states', '/ball_pose', '/throw_sim/markers', '/throw_learner/progress',
                  '/throw_sim/evaluate/_service_event', '/rosout'):
        assert topic in out
    rows = [line.split() for line in out.splitlines() if line.strip().split(' ')[0].isdigit()]
    assert [int(r[0]) for r in rows] == list(range(1, ITERATIONS + 1))
    assert [float(r[1]) for r in rows] == pytest.approx(result['mean_returns'], rel=1e-5)
    assert [int(r[3]) for r in rows] == [25 * k for k in range(1, ITERATIONS + 1)]
    assert 'duration:' in out


def test_replay_render(recorded, tmp_path):
    bag_dir, _ = recorded
    done = call_main(replay_main, 'render', bag_dir, '--out', tmp_path)
    assert done.returncode == 0, done.stderr
    last = f'throw_iteration{ITERATIONS:03d}'
    for name in (f'{last}.gif', f'{last}_panels.png', 'learning_curve.png'):
        assert (tmp_path / name).stat().st_size > 5000
    assert (tmp_path / f'{last}.gif').read_bytes()[:6] == b'GIF89a'
    done = call_main(replay_main, 'render', bag_dir, '--iteration', '3', '--out', tmp_path)
    assert done.returncode == 0 and (tmp_path / 'throw_iteration003.gif').exists()
    done = call_main(replay_main, 'render', bag_dir, '--all', '--stride', '25', '--out', tmp_path)
    assert done.returncode == 0 and (tmp_path / 'throw_all.gif').exists()
    done = call_main(replay_main, 'render', bag_dir, '--iteration', '999', '--out', tmp_path)
    assert done.returncode == 1 and 'no throw recorded for iteration 999' in done.stderr


def test_replay_play_keeps_timing_qos_and_content(recorded, ros_client):
    bag_dir, _ = recorded
    node = ros_client.node
    got = []
    node.create_subscription(JointState, '/joint_states', lambda m: got.append(time.monotonic()),
                             qos.ROLLOUT_STREAM)
    node.create_subscription(LearningProgress, '/throw_learner/progress', lambda m: None,
                             qos.PROGRESS)
    rate = 8.0
    proc = subprocess.Popen([sys.executable, '-m', 'throw_bag.replay', 'play', str(bag_dir),
                             '--rate', str(rate), '--topics', '/joint_states',
                             '/throw_learner/progress', '--wait-for-subscribers', '20'],
                            cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert ros_client.spinner.wait_until(lambda: proc.poll() is not None, 60)
        ros_client.spinner.wait_until(lambda: len(got) >= 100 * ITERATIONS, 3)
    finally:
        proc.kill()
    out, err = proc.communicate()
    assert proc.returncode == 0, err
    assert len(got) == 100 * ITERATIONS
    # each throw lasts its model time (1 s) divided by the rate, however fast it was recorded
    per_throw = np.diff([got[100 * i] for i in range(ITERATIONS)])
    assert np.median(per_throw) == pytest.approx(1.0 / rate, rel=0.25)
    assert json.loads(out.splitlines()[0])['messages'] == 100 * ITERATIONS + ITERATIONS


def record_some(start_node, ros_client, tmp_path, count, **params):
    """A recorder on /test_stream, and `count` JointStates published to it."""
    rec = start_node('throw_record', {'bag_dir': str(tmp_path), 'run_name': 'some',
                                      'topics': ['/test_stream'], **params})
    pub = ros_client.node.create_publisher(JointState, '/test_stream', qos.ROLLOUT_STREAM)
    assert ros_client.spinner.wait_until(lambda: pub.get_subscription_count() > 0, 20), \
        output_of(rec)
    # and the recorder's side matched too (~/hears): a message published before that is
    # not its to take
    from std_msgs.msg import String

    from msg_utils.follow import HEARS

    heard = []
    sub = ros_client.node.create_subscription(String, HEARS.resolved('throw_record'),
                                              lambda m: heard.append(m.data), HEARS.qos)
    try:
        assert ros_client.spinner.wait_until(
            lambda: heard and '/test_stream' in heard[-1].split('\n'), 20), output_of(rec)
    finally:
        ros_client.node.destroy_subscription(sub)
    for i in range(count):
        pub.publish(JointState(name=['a'], position=[float(i)]))
        if i % 500 == 499:
            ros_client.spinner.wait_until(lambda: False, 0.05)
    return rec, tmp_path / 'some'


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signals_give_a_complete_finalised_bag(start_node, ros_client, tmp_path, sig):
    rec, bag_dir = record_some(start_node, ros_client, tmp_path, 3000)
    assert rec.end(sig, timeout=30) == 0
    assert 'Traceback' not in output_of(rec)
    positions = [m.position[0] for m in rosbags_messages(bag_dir, '/test_stream')]
    assert positions == [float(i) for i in range(3000)]  # none lost, in order


def test_sigkill_leaves_everything_up_to_the_last_flush_readable(start_node, ros_client,
                                                                 tmp_path):
    rec, bag_dir = record_some(start_node, ros_client, tmp_path, 2000, flush_period=0.1,
                               chunk_size=4096)
    time.sleep(1.0)  # several flush periods
    rec.end(signal.SIGKILL)
    mcap_path = bag_dir / 'some_0.mcap'
    assert not (bag_dir / 'metadata.yaml').exists()
    with pytest.raises(BagError, match='unfinished|truncated'):
        Bag(bag_dir)
    _schemas, channels, messages, _error = readable_prefix(mcap_path)
    assert len(messages) == 2000
    done = run_cmd('-m', 'throw_bag.replay', 'recover', str(bag_dir))
    assert done.returncode == 0, done.stderr
    recovered = bag_dir.with_name('some-recovered')
    positions = [m.position[0] for m in rosbags_messages(recovered, '/test_stream')]
    assert positions == [float(i) for i in range(2000)]
    assert Bag(recovered).count('/test_stream') == 2000


def bad_inputs(tmp_path, good_mcap):
    data = good_mcap.read_bytes()
    (tmp_path / 'not_mcap.mcap').write_text('hello, I am not a bag\n')
    (tmp_path / 'truncated.mcap').write_bytes(data[:len(data) // 2])
    corrupt = bytearray(data)
    corrupt[-200:-8] = os.urandom(192)  # the summary section and footer
    (tmp_path / 'corrupt.mcap').write_bytes(bytes(corrupt))
    (tmp_path / 'empty_dir').mkdir()
    return {
        'missing path': (tmp_path / 'nope', 'no such bag'),
        'directory without mcap': (tmp_path / 'empty_dir', 'without an .mcap'),
        'non-MCAP file': (tmp_path / 'not_mcap.mcap', 'not an MCAP file'),
        'truncated file': (tmp_path / 'truncated.mcap', 'unfinished|truncated'),
        'corrupt file': (tmp_path / 'corrupt.mcap', 'corrupt|truncated|unfinished'),
    }


@pytest.mark.parametrize('case', ['missing path', 'directory without mcap', 'non-MCAP file',
                                  'truncated file', 'corrupt file'])
@pytest.mark.parametrize('command', ['info', 'render', 'play'])
def test_bad_bags_get_one_clear_line_and_exit_1(recorded, tmp_path, case, command):
    bag_dir, _ = recorded
    path, words = bad_inputs(tmp_path, bag_dir / 'run_0.mcap')[case]
    done = call_main(replay_main, command, path)
    assert done.returncode == 1
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('throw_replay: '), done.stderr
    import re
    assert re.search(words, lines[0]), lines[0]


def test_bag_without_the_expected_topics(start_node, ros_client, tmp_path):
    rec, bag_dir = record_some(start_node, ros_client, tmp_path, 10)
    assert rec.end(signal.SIGINT) == 0
    done = run_cmd('-m', 'throw_bag.replay', 'render', str(bag_dir))
    assert done.returncode == 1
    assert 'no messages on /throw_sim/markers' in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    done = run_cmd('-m', 'throw_bag.replay', 'play', str(bag_dir), '--topics', '/nothing')
    assert done.returncode == 1 and 'no topic /nothing' in done.stderr
    done = run_cmd('-m', 'throw_bag.replay', 'info', str(bag_dir))
    assert done.returncode == 0 and 'no learner iterations' in done.stdout


@pytest.mark.parametrize('params, words', [
    ({'compression': 'gzip'}, 'compression must be one of'),
    ({'run_name': 'a/b'}, 'plain folder name'),
    ({'chunk_size': 10}, 'chunk_size'),
    ({'bag_dir': ''}, 'bag_dir must not be empty'),
])
def test_bad_recorder_parameters_exit_2(start_node, tmp_path, params, words):
    proc = start_node('throw_record', {'bag_dir': str(tmp_path), 'run_name': 'r', **params})
    assert proc.wait(timeout=20) == 2
    out = output_of(proc)
    assert words in out and 'Traceback' not in out


def test_recorder_never_overwrites_a_bag(start_node, tmp_path):
    (tmp_path / 'taken').mkdir()
    (tmp_path / 'taken' / 'keep.txt').write_text('mine')
    proc = start_node('throw_record', {'bag_dir': str(tmp_path), 'run_name': 'taken'})
    assert proc.wait(timeout=20) == 2
    assert 'already exists' in output_of(proc)
    assert (tmp_path / 'taken' / 'keep.txt').read_text() == 'mine'


def test_all_topics_records_what_it_discovers(start_node, ros_client, tmp_path):
    rec = start_node('throw_record', {'bag_dir': str(tmp_path), 'run_name': 'all',
                                      'all_topics': True, 'discovery_period': 0.05})
    pub = ros_client.node.create_publisher(JointState, '/not_in_any_list', qos.ROLLOUT_STREAM)
    assert ros_client.spinner.wait_until(lambda: pub.get_subscription_count() > 0, 20), \
        output_of(rec)
    for i in range(50):
        pub.publish(JointState(position=[float(i)]))
    ros_client.spinner.wait_until(lambda: False, 0.5)
    assert rec.end(signal.SIGINT) == 0
    positions = [m.position[0] for m in rosbags_messages(tmp_path / 'all', '/not_in_any_list')]
    assert positions == [float(i) for i in range(50)]


def test_replay_play_loops_until_stopped(recorded, ros_client):
    bag_dir, _ = recorded
    got = []
    ros_client.node.create_subscription(LearningProgress, '/throw_learner/progress',
                                        got.append, qos.PROGRESS)
    proc = subprocess.Popen([sys.executable, '-m', 'throw_bag.replay', 'play', str(bag_dir),
                             '--rate', '100', '--loop', '--topics', '/throw_learner/progress',
                             # this subscriber matched first: else the first loop may start
                             # before discovery is done and lose its first messages
                             '--wait-for-subscribers', '20'],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        assert ros_client.spinner.wait_until(lambda: len(got) >= 3 * ITERATIONS, 60)
    finally:
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0 and 'Traceback' not in err
    assert [m.iteration for m in got[:3 * ITERATIONS]] == list(range(1, ITERATIONS + 1)) * 3
