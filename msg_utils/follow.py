"""Raw subscriptions that follow topics as they appear, as `ros2 bag record` does:
what the recorder writes to a bag and the live view relays to Foxglove.

A topic whose type and QoS are known in advance is subscribed at once (so a
short-lived publisher loses nothing); any other wanted topic once its publishers
appear, with QoS compatible with what they offer. The bytes handed on are the
CDR bytes as they came over the wire.
"""
from __future__ import annotations

from msg_utils import qos
from msg_utils.names import Topic
from msg_utils.schemas import message_class

# The topics a follower hears (its subscription matches a publisher), newline-joined and
# latched. That a follower subscribes, as another participant sees it in the graph, does
# not mean that the publishers have matched it: under load that takes seconds more, and
# what is published meanwhile never reaches it. `make demo` waits on this before the run.
HEARS = Topic('~/hears', 'std_msgs/msg/String', qos.FACT)


class TopicFollower:
    """Follow `wanted` topics (None: every topic) of node.

    open(topic, type_name, offered) is called at a topic's first message, when the
    publishers' offered QoS can be read off the graph; it returns the function that
    takes each message's (data, info), or None to stop following the topic.
    skipped(topic, type_name, why) is told of a topic that cannot be followed.
    """

    def __init__(self, node, wanted, open_topic, skipped):
        self.node = node
        self.wanted = wanted
        self.open_topic = open_topic
        self.skipped = skipped
        self.subscriptions = {}
        self._skipped = set()

    def discover(self) -> None:
        """Subscribe to wanted topics that have appeared since the last look."""
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self.subscriptions or topic in self._skipped:
                continue
            if self.wanted is not None and topic not in self.wanted:
                continue
            publishers = self.node.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # its QoS is known only once someone publishes
            self.follow(topic, types[0], [p.qos_profile for p in publishers])

    def follow(self, topic: str, type_name: str, offered) -> None:
        try:
            msg_type = message_class(type_name)
        except (ImportError, AttributeError, ValueError) as exc:
            self.skip(topic, type_name, str(exc))
            return
        handler = []

        def on_message(data, info):
            if not handler:
                publishers = self.node.get_publishers_info_by_topic(topic)
                take = self.open_topic(topic, type_name,
                                       [p.qos_profile for p in publishers] or offered)
                if take is None:
                    self.skip(topic, type_name, '')
                    return
                handler.append(take)
            handler[0](data, info)
            # Drain what else is queued straight from the subscription: one executor
            # round per message costs ~0.2 ms, a take costs a few microseconds.
            sub = self.subscriptions.get(topic)
            while sub is not None:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    return
                handler[0](*taken)

        self.subscriptions[topic] = self.node.create_subscription(
            msg_type, topic, on_message, qos.recording(offered), raw=True)

    def heard(self) -> list[str]:
        """The followed topics whose subscription has matched a publisher."""
        return sorted(t for t, sub in self.subscriptions.items() if sub.get_publisher_count())

    def report_heard(self, period: float) -> None:
        """Publish heard() on HEARS whenever it changes, looking every `period` s."""
        from std_msgs.msg import String

        pub = self.node.create_publisher(String, HEARS.name, HEARS.qos)
        last = [None]  # so that the first look, hearing nothing, is published too

        def look():
            now = self.heard()
            if now != last[0]:
                last[0] = now
                pub.publish(String(data='\n'.join(now)))

        look()
        self.node.create_timer(period, look)

    def skip(self, topic: str, type_name: str, why: str) -> None:
        self._skipped.add(topic)
        sub = self.subscriptions.pop(topic, None)
        if sub is not None:
            self.node.destroy_subscription(sub)
        if why:
            self.skipped(topic, type_name, why)

    def publisher_hash(self, topic: str):
        """The type hash the topic's publishers agree on, or None."""
        hashes = {str(getattr(p, 'topic_type_hash', ''))
                  for p in self.node.get_publishers_info_by_topic(topic)}
        return hashes.pop() if len(hashes) == 1 else None
