"""Bags without DDS: the writer and reader round trip (as rosbag2_py's own tests do),
the schemas, the playback schedule and QoS, throws read back from markers, and every
kind of bad bag refused with one line."""
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader

from msg_utils import qos
from msg_utils.params import ParamSpec, parse_override, plain_name_problem
from msg_utils.schemas import SEPARATOR, message_definition
from support import assert_throw_is_the_oracles, call_main
from throw_bag.reader import Bag, BagError
from throw_bag.replay import main as replay_main
from throw_bag.replay import play_schedule, throws_of
from throw_bag.topics import MARKERS, SYSTEM_TOPICS
from throw_bag.writer import BagWriter
from throw_sim.messages import rollout_messages, starts_a_throw
from throw_sim.model import ThrowConfig, simulate

ROOT = Path(__file__).resolve().parent.parent
THETAS = np.array([[0, -200, -900, -1400, -2700, 0, -150, -750, -1050, -2050],
                   np.arange(10, 101, 10)], dtype=float)


def write_throws(directory, thetas=THETAS, start_ns=10**18, compression='none'):
    """A bag of the throws of thetas, written the way the recorder writes: CDR bytes of
    the simulator's own messages, each topic with its system QoS."""
    cfg = ThrowConfig()
    bag = BagWriter(directory, compression=compression, custom_data={'ball_throw.run_name': 'x'})
    records = {name: bag.add_topic(name, SYSTEM_TOPICS[name].type,
                                   [qos.to_dict(SYSTEM_TOPICS[name].qos)])
               for name in ('/joint_states', '/ball_pose', MARKERS)}
    t = start_ns
    for theta in thetas:
        stamps, joints, poses, markers = rollout_messages(simulate(theta), t, cfg.dt, cfg.target)
        for stamp, *messages in zip(stamps, joints, poses, markers):
            for name, msg in zip(('/joint_states', '/ball_pose', MARKERS), messages):
                bag.write(records[name], serialize_message(msg), stamp, stamp)
        t = stamps[-1] + 10**7
    return bag.close()


def test_round_trip_through_our_reader_and_rosbags(tmp_path):
    path = write_throws(tmp_path / 'b', compression='zstd')
    bag = Bag(path)
    assert bag.count('/joint_states') == bag.count('/ball_pose') == bag.count(MARKERS) == 200
    assert bag.custom['ball_throw.run_name'] == 'x'
    joints = [m for _t, m in bag.decoded('/joint_states')]
    poses = [m for _t, m in bag.decoded('/ball_pose')]
    for i, theta in enumerate(THETAS):
        assert_throw_is_the_oracles(theta, joints[100 * i:100 * (i + 1)], poses[100 * i:100 * (i + 1)])
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    with Reader(path) as reader:
        assert reader.message_count == meta['message_count'] == 600
        assert {c.topic: c.msgcount for c in reader.connections} == {
            t['topic_metadata']['name']: t['message_count'] for t in meta['topics_with_message_count']}


def test_message_definition_lists_each_dependency_once_in_short_form():
    text = message_definition('visualization_msgs/msg/MarkerArray')
    sections = [line for line in text.splitlines() if line.startswith('MSG: ')]
    assert len(sections) == len(set(sections))
    assert 'MSG: std_msgs/Header' in sections and 'MSG: visualization_msgs/Marker' in sections
    assert text.count(SEPARATOR) == len(sections)
    event = message_definition('ball_throw_interfaces/srv/EvaluatePolicy_Event')
    assert event.startswith('service_msgs/ServiceEventInfo info\n')
    assert 'MSG: ball_throw_interfaces/EvaluatePolicy_Request' in event


def test_throws_are_found_by_their_first_marker_and_play_at_model_time(tmp_path):
    bag = Bag(write_throws(tmp_path / 'b'))
    throws = throws_of(bag, [])
    assert len(throws) == 2 and [len(t.ball) for t in throws] == [100, 100]
    assert throws[0].dt == pytest.approx(0.01)
    np.testing.assert_array_equal(throws[1].arrays()[2], simulate(THETAS[1]).ball)
    starts = [starts_a_throw(m) for _t, m in bag.decoded(MARKERS)]
    assert starts.count(True) == 2 and starts[0] and starts[100]
    schedule = play_schedule(bag)
    keys = [k for k, _c, _d in schedule]
    assert keys == sorted(keys) and len(schedule) == 600
    assert (keys[-1] - keys[0]) / 1e9 == pytest.approx(2.0 - 0.01 + 0.0, abs=0.02)


def test_recording_qos_matches_every_offer_and_playback_warns_on_disagreement():
    best = qos.reliable(5)
    best.reliability = ReliabilityPolicy.BEST_EFFORT
    assert qos.recording([qos.PROGRESS]).durability == DurabilityPolicy.TRANSIENT_LOCAL
    mixed = qos.recording([qos.PROGRESS, best])
    assert mixed.reliability == ReliabilityPolicy.BEST_EFFORT
    assert mixed.durability == DurabilityPolicy.VOLATILE
    warnings = []
    one = qos.to_dict(qos.PROGRESS)
    assert qos.playback([one, one], 't', warnings.append).durability == \
        DurabilityPolicy.TRANSIENT_LOCAL and warnings == []
    chosen = qos.playback([one, qos.to_dict(best)], '/t', warnings.append)
    assert chosen == qos.PLAYBACK_DEFAULT and '/t' in warnings[0]
    assert qos.playback(qos.from_yaml('not: [a list'), '/t') == qos.PLAYBACK_DEFAULT
    assert qos.from_yaml(qos.to_yaml([one])) == [one]


def test_param_spec_checks_types_ranges_choices_and_plain_names():
    spec = ParamSpec('n', 3, 'x', 1, 10)
    assert spec.check(5) == '' and 'in [1, 10]' in spec.check(11)
    assert 'an integer' in spec.check('five') and 'a number' in ParamSpec('f', 1.0, '').check('a')
    assert ParamSpec('f', 1.0, '', 0.0, 2.0).check(1) == ''
    choice = ParamSpec('mode', 'contents', '', choices=('none', 'contents'))
    assert 'booleans' in choice.check(parse_override('off'))
    assert plain_name_problem('run1') == ''
    for bad in ('..', '.', 'a/b', '../x', ' x', 'a\\b', ''):
        assert plain_name_problem(bad), bad


def replay(*args):
    return call_main(replay_main, *args)


@pytest.mark.parametrize('metadata, words', [
    ('just a string\n', 'no rosbag2_bagfile_information'),
    ('rosbag2_bagfile_information: 5\n', 'no rosbag2_bagfile_information'),
    ('rosbag2_bagfile_information: {custom_data: [1, 2]}\n', 'custom_data is a list'),
    (b'\xff\xfe rosbag2', 'not UTF-8'),
])
def test_bad_metadata_beside_a_good_mcap_is_one_line(tmp_path, metadata, words):
    path = write_throws(tmp_path / 'b')
    target = path / 'metadata.yaml'
    target.write_bytes(metadata if isinstance(metadata, bytes) else metadata.encode())
    done = replay('info', str(path))
    assert done.returncode == 1 and done.stderr.count('\n') == 1, done.stderr
    assert words in done.stderr and 'Traceback' not in done.stderr


def test_zero_filled_file_behind_the_magic_is_refused_without_a_scan(tmp_path):
    path = tmp_path / 'big.mcap'
    with open(path, 'wb') as f:
        f.write(b'\x89MCAP0\r\n')
        f.truncate(200 * 1024 * 1024)
    start = time.monotonic()
    with pytest.raises(BagError, match='unfinished'):
        Bag(path)
    assert time.monotonic() - start < 5.0  # a scan took 0.75 s per MB: 150 s here


@pytest.mark.parametrize('args, words', [
    (['render', '--stride', '-1'], '--stride must be a whole number >= 1'),
    (['render', '--stride', '0'], '--stride must be a whole number >= 1'),
    (['play', '--rate', 'inf'], '--rate must be a positive finite number'),
    (['play', '--rate', 'nan'], '--rate must be a positive finite number'),
    (['play', '--rate', '0'], '--rate must be a positive finite number'),
])
def test_bad_replay_options_are_one_line(tmp_path, args, words):
    path = write_throws(tmp_path / 'b')
    done = replay(args[0], str(path), *args[1:])
    assert done.returncode == 1 and done.stderr.count('\n') == 1, done.stderr
    assert words in done.stderr and 'Infinity' not in done.stdout


def test_render_from_a_written_bag(tmp_path):
    path = write_throws(tmp_path / 'b')
    done = replay('render', str(path), '--all', '--stride', '50', '--out', str(tmp_path / 'r'))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / 'r' / 'throw_all.gif').read_bytes()[:6] == b'GIF89a'
