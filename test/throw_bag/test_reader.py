"""Bags written and read back in-process, no DDS (throw_bag/writer.py, reader.py), by our
reader and by rosbags."""
import time

import pytest
import yaml
from rosbags.rosbag2 import Reader

from support import THETAS, assert_throw_is_the_oracles, replay, write_throws
from throw_bag.reader import Bag, BagError
from throw_bag.topics import MARKERS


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


def test_a_bag_recorded_before_a_field_existed_reads_it_empty(tmp_path, monkeypatch):
    """A service event recorded under the definition that had no `contexts` (an older
    bag) reads as the installed type with contexts empty, its other fields intact."""
    import numpy as np

    from msg_utils.schemas import message_definition
    from throw_bag import writer
    from throw_bag.older import typestore_of
    from throw_bag.reader import Bag

    event = 'ball_throw_interfaces/srv/EvaluatePolicy_Event'
    old = message_definition(event).replace('float64[] contexts\n', '')
    assert old != message_definition(event)
    store = typestore_of(event, old)
    types = store.types
    Time = types['builtin_interfaces/msg/Time']
    info = types['service_msgs/msg/ServiceEventInfo'](
        event_type=0, stamp=Time(sec=5, nanosec=7), client_gid=np.arange(16, dtype=np.uint8),
        sequence_number=3)
    thetas = np.linspace(-1.0, 1.0, 20)
    request = types['ball_throw_interfaces/msg/EvaluatePolicy_Request'](
        thetas=thetas, num_params=10, publish=False, seeds=np.array([4, 5], dtype=np.uint64))
    data = store.serialize_cdr(types[event](info=info, request=[request], response=[]), event)
    monkeypatch.setattr(writer, 'message_definition', lambda name: old)
    bag = writer.BagWriter(tmp_path / 'old')
    topic = bag.add_topic('/throw_sim/evaluate/_service_event', event, [])
    bag.write(topic, bytes(data), 10, 10)
    bag.close()
    [(_, msg)] = list(Bag(tmp_path / 'old').decoded('/throw_sim/evaluate/_service_event'))
    [got] = msg.request
    assert list(got.thetas) == thetas.tolist() and list(got.seeds) == [4, 5]
    assert len(got.contexts) == 0 and got.num_params == 10
    assert msg.info.sequence_number == 3 and msg.info.stamp.nanosec == 7
