"""The live view node `throw_viz`: the system's topics, live, in the Foxglove app.

It subscribes raw, as the recorder does, and relays each message's CDR bytes
unchanged on a Foxglove WebSocket channel with the topic's ros2msg schema,
stamped with the time the publisher sent it. Topics that appear later (another
simulator's namespace) are advertised when they appear. A viewer that does not
keep up loses its oldest messages; the node and the run never wait for it.
"""
from __future__ import annotations

import sys
import time

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import UInt32

from msg_utils import qos
from msg_utils.follow import HEARS, TopicFollower
from msg_utils.foxglove_relay import FoxgloveRelay, RelayError
from msg_utils.node_main import EXIT_OK, run_node
from msg_utils.params import ParameterError, ParamSpec, declare_all
from msg_utils.names import NodeNames, Topic
from msg_utils.schemas import UnknownType
from throw_bag.topics import SYSTEM_TOPICS

NODE = 'throw_viz'
PORT = 8765  # the Foxglove app's default for a Foxglove WebSocket connection
# How many viewers subscribe to something, latched: what `make demo --wait-for-viewer`
# waits on before the run starts.
VIEWERS = Topic('~/viewers', 'std_msgs/msg/UInt32', qos.FACT)
NAMES = NodeNames(NODE, (VIEWERS, HEARS))

PARAMS = (
    ParamSpec('host', '127.0.0.1', 'Address to serve on (127.0.0.1: this machine only; '
              '0.0.0.0: every interface, so anyone who can reach it can watch).', nonempty=True),
    ParamSpec('port', PORT, 'WebSocket port (0: a free one, logged).', 0, 65535),
    ParamSpec('all_topics', True, 'Relay every topic that appears, as foxglove_bridge does; '
              'false: only `topics`.'),
    ParamSpec('topics', list(SYSTEM_TOPICS), 'Topics to relay when all_topics is false.'),
    ParamSpec('backlog', 1024, 'Messages queued per viewer; a viewer further behind loses the '
              'oldest.', 16, 1_000_000),
    ParamSpec('discovery_period', 0.1, 'Seconds between looks for new topics.', 0.01, 60.0),
    ParamSpec('report_period', 5.0, 'Seconds between reports of viewers that fell behind.',
              0.1, 3600.0),
)


class ThrowVizNode(Node):
    def __init__(self, **kwargs):
        super().__init__(NODE, **kwargs)
        v = self.values = declare_all(self, PARAMS, read_only=True)
        try:
            self.relay = FoxgloveRelay(v['host'], v['port'], name='ball_throw live',
                                       backlog=v['backlog'])
        except RelayError as exc:
            raise ParameterError(str(exc)) from None
        self.topics = TopicFollower(self, None if v['all_topics'] else set(v['topics']),
                                    self.open_channel, self.not_relaying)
        for name, topic in SYSTEM_TOPICS.items():
            if self.topics.wanted is None or name in self.topics.wanted:
                # advertised now, so a viewer that connects first sees them and has
                # subscribed by the time their first messages come
                self.relay.advertise(name, topic.type)
                self.topics.follow(name, topic.type, [topic.qos])
        self.topics.discover()
        self.create_timer(v['discovery_period'], self.topics.discover)
        self.topics.report_heard(v['discovery_period'])
        self.reported = {}
        self.create_timer(v['report_period'], self.report_drops)
        self.viewers_pub = self.create_publisher(UInt32, VIEWERS.name, VIEWERS.qos)
        self.viewers = -1
        self.create_timer(0.1, self.count_viewers)
        self.get_logger().info(f'live view on {self.relay.url}: open it in the Foxglove app '
                               '(Open connection, Foxglove WebSocket)')

    def open_channel(self, topic, type_name, _offered):
        try:
            channel = self.relay.advertise(topic, type_name)
        except UnknownType as exc:
            self.not_relaying(topic, type_name, str(exc))
            return None
        self.get_logger().info(f'relaying {topic} ({type_name})')

        def send(data, info):
            stamp = info.get('source_timestamp') or info.get('received_timestamp') \
                or time.time_ns()
            self.relay.send(channel, data, stamp)

        return send

    def not_relaying(self, topic, type_name, why):
        self.get_logger().warning(f'not relaying {topic} ({type_name}): {why}')

    def count_viewers(self) -> None:
        watchers = self.relay.watchers()
        if watchers != self.viewers:
            self.viewers = watchers
            self.viewers_pub.publish(UInt32(data=watchers))

    def report_drops(self) -> None:
        for viewer, times in self.relay.dropped_reports().items():
            if times != self.reported.get(viewer):
                self.reported[viewer] = times
                self.get_logger().warning(f'viewer {viewer} does not keep up: its oldest '
                                          f'messages were dropped ({times} time(s) so far)')

    def relay_until_signalled(self, flag) -> int:
        executor = SingleThreadedExecutor()
        executor.add_node(self)
        while not flag.raised():
            executor.spin_once(timeout_sec=0.1)
        self.report_drops()
        self.get_logger().info(f'relayed {self.relay.sent} messages on '
                               f'{len(self.relay.channels)} channels')
        return EXIT_OK

    def destroy_node(self):
        if hasattr(self, 'relay'):
            self.relay.stop()
        return super().destroy_node()


def main(args=None, flag=None):
    return run_node(NODE, ThrowVizNode, ThrowVizNode.relay_until_signalled, args=args, flag=flag)


if __name__ == '__main__':
    sys.exit(main())
