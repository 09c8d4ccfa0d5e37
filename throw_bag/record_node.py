"""The recorder node `throw_record`: subscribes over DDS like `ros2 bag record` and
writes a rosbag2 MCAP bag of the raw CDR bytes it receives.

Topics come from the `topics` parameter (by default everything this system
publishes) or, with `all_topics`, from every topic it discovers. Each topic is
subscribed once its publishers appear, with QoS compatible with what they offer,
and recorded with those offered profiles. SIGINT/SIGTERM drain what is still
queued and finalise the bag; a timer flushes the chunk in progress so even a
SIGKILL leaves everything up to the last flush readable.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from msg_utils import qos
from msg_utils.follow import HEARS, TopicFollower
from msg_utils.names import NodeNames
from msg_utils.node_main import EXIT_FAILED, EXIT_OK, run_node
from msg_utils.params import ParameterError, ParamSpec, declare_all
from msg_utils.schemas import UnknownType
from throw_bag.topics import SYSTEM_TOPICS
from throw_bag.writer import COMPRESSION, DEFAULT_CHUNK_SIZE, BagWriter

NODE = 'throw_record'
NAMES = NodeNames(NODE, (HEARS,))

PARAMS = (
    ParamSpec('topics', list(SYSTEM_TOPICS), 'Topics to record (default: everything ball_throw '
              'publishes: throws, markers, service events, learner progress, logs).'),
    ParamSpec('all_topics', False, 'Record every topic that appears, like ros2 bag record -a.'),
    ParamSpec('bag_dir', 'bags', 'Folder under which the bag directory is created.',
              nonempty=True),
    ParamSpec('run_name', '', 'Name of the bag directory, a plain folder name '
              '(empty: run_<date-time>, with -2, -3, ... when a recorder of the same second '
              'took it).', plain_name=True),
    ParamSpec('results', '', 'The results folder of the run this bag holds (kept in the '
              'bag\'s custom_data).'),
    ParamSpec('chunk_size', DEFAULT_CHUNK_SIZE, 'MCAP chunk size in bytes.', 1024, 1 << 30),
    ParamSpec('compression', 'none', 'MCAP chunk compression.', choices=tuple(COMPRESSION)),
    ParamSpec('flush_period', 1.0, 'Seconds between flushes of the chunk in progress '
              '(what a SIGKILL can lose).', 0.01, 3600.0),
    ParamSpec('discovery_period', 0.1, 'Seconds between looks for new topics.', 0.01, 60.0),
)


class ThrowRecordNode(Node):
    def __init__(self, **kwargs):
        super().__init__(NODE, **kwargs)
        v = self.values = declare_all(self, PARAMS, read_only=True)
        self.bag = self.new_bag(v)
        self.failure = ''
        self.topics = TopicFollower(self, None if v['all_topics'] else set(v['topics']),
                                    self.open_channel, self.not_recording)
        self.create_timer(v['discovery_period'], self.topics.discover)
        self.create_timer(v['flush_period'], lambda: self.guarded(self.bag.flush))
        self.get_logger().info(f'recording into {self.bag.directory}')
        for name, topic in SYSTEM_TOPICS.items():
            if self.topics.wanted is None or name in self.topics.wanted:
                self.topics.follow(name, topic.type, [topic.qos])
        self.topics.discover()
        self.topics.report_heard(v['discovery_period'])

    @staticmethod
    def new_bag(v) -> BagWriter:
        """The bag of run_name, never one that exists (a bag is never overwritten); with
        no run_name, the first free one of run_<date-time>, -2, -3, ..."""
        stamp = time.strftime('run_%Y%m%d-%H%M%S')
        names = [v['run_name']] if v['run_name'] else [stamp] + [f'{stamp}-{i}' for i in
                                                                 range(2, 101)]
        for i, name in enumerate(names):
            custom = {'ball_throw.run_name': name}
            if v['results']:
                custom['ball_throw.results'] = v['results']
            try:
                return BagWriter(Path(v['bag_dir']) / name, chunk_size=v['chunk_size'],
                                 compression=v['compression'], custom_data=custom)
            except FileExistsError as exc:
                if i == len(names) - 1:
                    raise ParameterError(f'cannot create the bag: {exc}') from None
            except OSError as exc:
                raise ParameterError(f'cannot create the bag: {exc}') from None

    def open_channel(self, topic, type_name, offered):
        """The bag channel of topic, made at its first message, and the function that
        writes each of its messages (None if the type has no definition to store)."""
        try:
            channel = self.bag.add_topic(topic, type_name, [qos.to_dict(q) for q in offered],
                                         self.topics.publisher_hash(topic))
        except UnknownType as exc:
            self.not_recording(topic, type_name, str(exc))
            return None
        self.get_logger().info(f'recording {topic} ({type_name})')

        def write(data, info):
            if self.failure:
                return
            received = info.get('received_timestamp') or time.time_ns()
            self.guarded(self.bag.write, channel, data, received,
                         info.get('source_timestamp') or received)

        return write

    def not_recording(self, topic, type_name, why):
        self.get_logger().warning(f'not recording {topic} ({type_name}): {why}')

    def guarded(self, write, *args) -> None:
        """Do one write to the bag; the first that fails (a full disk, a file-size limit)
        ends the recording, with what was flushed before it kept readable."""
        if self.failure:
            return
        try:
            write(*args)
        except OSError as exc:
            self.failure = (f'cannot write {self.bag.mcap_path} ({exc.strerror or exc}); '
                            f'stopped after {self.bag.message_count} messages')
            self.get_logger().error(self.failure)

    def record_until_signalled(self, flag) -> int:
        executor = SingleThreadedExecutor()
        executor.add_node(self)
        while not flag.raised() and not self.failure:
            executor.spin_once(timeout_sec=0.1)
        if not self.failure:
            self.drain(executor)
        return EXIT_FAILED if self.failure else EXIT_OK

    def drain(self, executor, quiet: float = 0.3, limit: float = 10.0) -> None:
        """Take what is still queued: spin until nothing new arrives for `quiet` seconds."""
        start = last_change = time.monotonic()
        count = self.bag.message_count
        while time.monotonic() - last_change < quiet and time.monotonic() - start < limit:
            executor.spin_once(timeout_sec=0.02)
            if self.bag.message_count != count:
                count, last_change = self.bag.message_count, time.monotonic()

    def destroy_node(self):
        if not self.bag.closed and not self.failure:
            self.guarded(self.bag.close)
        if self.failure:
            print(f'{NODE}: {self.failure}; the bag is unfinished: `throw_replay recover '
                  f'{self.bag.directory}` saves what was written', file=sys.stderr, flush=True)
        elif self.bag.closed:
            counts = ', '.join(f'{t.name} {t.count}' for t in self.bag.topics.values())
            self.get_logger().info(f'bag {self.bag.directory} closed: {self.bag.message_count} '
                                   f'messages ({counts or "no topics"})')
        return super().destroy_node()


def main(args=None, flag=None):
    return run_node(NODE, ThrowRecordNode, ThrowRecordNode.record_until_signalled, args=args,
                    flag=flag)


if __name__ == '__main__':
    sys.exit(main())
