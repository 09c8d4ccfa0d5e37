"""Following topics as they appear (msg_utils/follow.py): a publisher and a follower node
in this process, over DDS."""
import time

import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64, String

from msg_utils.follow import TopicFollower

pytestmark = pytest.mark.ros


@pytest.fixture
def nodes(make_nodes):
    return make_nodes('follow_pub', 'follow_sub')


def spin_until(executor, condition, timeout=10.0, step=None):
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        if step:
            step()
        executor.spin_once(timeout_sec=0.05)
    return condition()


def test_a_topic_that_appears_is_followed_with_its_offered_qos_and_raw_bytes(nodes):
    publisher, follower, executor = nodes
    topic = f'/follow_test/{publisher.get_name()}'
    opened, got = [], []

    def open_topic(name, type_name, offered):
        opened.append((name, type_name, [q.reliability for q in offered]))
        return lambda data, _info: got.append(deserialize_message(bytes(data), Float64).data)

    follow = TopicFollower(follower, {topic}, open_topic, skipped=print)
    pub = publisher.create_publisher(Float64, topic,
                                     QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    assert spin_until(executor, lambda: topic in follow.subscriptions, step=follow.discover)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0)
    for value in range(5):
        pub.publish(Float64(data=float(value)))
    assert spin_until(executor, lambda: len(got) == 5)
    assert got == [0.0, 1.0, 2.0, 3.0, 4.0]
    # the offer is best effort, so the follower asked for best effort and matched it
    assert opened == [(topic, 'std_msgs/msg/Float64', [ReliabilityPolicy.BEST_EFFORT])]


def test_topics_not_wanted_are_left_alone_and_a_refused_one_is_not_followed_again(nodes):
    publisher, follower, executor = nodes
    wanted = f'/follow_test/w{publisher.get_name()}'
    other = f'/follow_test/o{publisher.get_name()}'
    refused = []

    def open_topic(name, type_name, offered):
        refused.append(name)
        return None  # not this one

    follow = TopicFollower(follower, {wanted}, open_topic, skipped=print)
    pub = publisher.create_publisher(String, wanted, 10)
    publisher.create_publisher(String, other, 10)
    spin_until(executor, lambda: wanted in follow.subscriptions, step=follow.discover)
    assert other not in follow.subscriptions
    spin_until(executor, lambda: pub.get_subscription_count() > 0)
    pub.publish(String(data='x'))
    assert spin_until(executor, lambda: refused == [wanted])
    follow.discover()
    assert wanted not in follow.subscriptions  # skipped for good


def test_a_type_without_a_python_class_is_skipped_with_the_reason(nodes):
    _publisher, follower, _executor = nodes
    skipped = []
    follow = TopicFollower(follower, None, lambda *a: None,
                           skipped=lambda *a: skipped.append(a))
    follow.follow('/nowhere', 'no_such_pkg/msg/Nothing', [QoSProfile(depth=1)])
    assert skipped and skipped[0][:2] == ('/nowhere', 'no_such_pkg/msg/Nothing')
    assert '/nowhere' not in follow.subscriptions


def test_what_a_follower_hears_is_published_latched_once_its_publisher_has_matched(nodes):
    from msg_utils.follow import HEARS

    publisher, follower, executor = nodes
    topic = f'/follow_test/h{publisher.get_name()}'
    follow = TopicFollower(follower, {topic}, lambda *_a: (lambda *_b: None), skipped=print)
    follow.follow(topic, 'std_msgs/msg/String', [QoSProfile(depth=10)])
    follow.report_heard(0.05)
    reports = []
    publisher.create_subscription(String, HEARS.resolved(follower.get_name()),
                                  lambda m: reports.append(m.data), HEARS.qos)
    # subscribed, but no publisher yet: it hears nothing (the latched first report)
    assert spin_until(executor, lambda: reports)
    assert reports[0] == '' and follow.heard() == []
    publisher.create_publisher(String, topic, 10)
    assert spin_until(executor, lambda: reports[-1] == topic)
    assert follow.heard() == [topic]
