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
