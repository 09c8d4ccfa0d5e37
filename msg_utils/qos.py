"""Every QoS profile of the system, in one place (as rosbag2's qos.hpp): what the
nodes offer, what the recorder requests, what playback offers, and the text form
of a profile that rosbag2 writes beside each topic."""
from __future__ import annotations

import logging

import yaml
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_parameter_events, qos_profile_services_default)

INFINITE_NS = 9223372036854775807

log = logging.getLogger('ball_throw.qos')


def reliable(depth: int, latched: bool = False) -> QoSProfile:
    """Reliable, keep-last `depth`; latched = transient-local (late joiners get the history)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE))


# A published rollout is a burst of one message per model step (100 by default);
# the history must hold a whole burst so a reliable subscriber (a recorder) that
# is a little behind loses nothing.
ROLLOUT_STREAM = reliable(1000)

# A fact that changes now and then (what a node hears, its model): the last one, to
# late joiners too.
FACT = reliable(1, latched=True)

# One message per learner iteration; late joiners get the recent ones.
PROGRESS = reliable(100, latched=True)

# Services and their clients: reliable and volatile as rmw's default, with a history
# deep enough for every request of a crowd of clients at once and every answer not yet
# acknowledged (the default's 10 drops the oldest: 20 clients with a request each lost
# answers).
SERVICE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                     reliability=qos_profile_services_default.reliability,
                     durability=qos_profile_services_default.durability)

# Action feedback: one message per iteration, which can come faster than a client
# acknowledges (an EM iteration takes about a millisecond); a deep history keeps a
# reliable client from losing any. Its goal, cancel and result services are SERVICE.
ACTION_FEEDBACK = reliable(1000)

# What rcl offers on /rosout (latched, so late joiners get a node's recent lines).
ROSOUT = reliable(1000, latched=True)

# What rclpy offers on /parameter_events.
PARAMETER_EVENTS = qos_profile_parameter_events

# Service introspection events (~/evaluate/_service_event).
SERVICE_EVENTS = reliable(1000)

# The recorder's queue: deep enough for a burst of whole throws while the writer catches up.
RECORD_DEPTH = 10_000

# What playback offers when the recording has no usable offer (rosbag2's default).
PLAYBACK_DEFAULT = QoSProfile(depth=10)


def recording(offered) -> QoSProfile:
    """What a recorder requests: reliable/transient-local only when every publisher
    offers it (rosbag2's rule), so it matches all of them."""
    is_reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if is_reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


# ------------------------------------------------------------ the text form

def _duration(ns) -> dict:
    ns = INFINITE_NS if ns is None or ns >= INFINITE_NS else int(ns)
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def to_dict(profile) -> dict:
    """A QoS profile as rosbag2 writes it in offered_qos_profiles."""
    def name(policy):
        return policy.name.lower() if hasattr(policy, 'name') else str(policy)

    def ns(d):
        return getattr(d, 'nanoseconds', d)

    return {
        'history': name(profile.history),
        'depth': int(profile.depth),
        'reliability': name(profile.reliability),
        'durability': name(profile.durability),
        'deadline': _duration(ns(profile.deadline)),
        'lifespan': _duration(ns(profile.lifespan)),
        'liveliness': name(profile.liveliness),
        'liveliness_lease_duration': _duration(ns(profile.liveliness_lease_duration)),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    }


def to_yaml(profiles: list[dict]) -> str:
    """The channel-metadata text of a list of offered QoS profiles."""
    return yaml.safe_dump(profiles, sort_keys=False, default_flow_style=False)


def from_yaml(text: str | None) -> list[dict]:
    """The offered QoS profiles a channel was recorded with (the inverse of to_yaml);
    [] when the text is empty or not a list of mappings."""
    try:
        profiles = yaml.safe_load(text or '[]') or []
    except yaml.YAMLError:
        return []
    if not isinstance(profiles, list):
        return []
    return [p for p in profiles if isinstance(p, dict)]


def _policies(p: dict) -> tuple:
    return (p.get('history'), p.get('depth'), p.get('reliability'), p.get('durability'))


def _from_dict(p: dict) -> QoSProfile:
    """The publisher profile of one recorded offer; anything unreadable or not a concrete
    policy (unknown, system_default) takes the default's value."""
    def policy(key, choices, default):
        return choices.get(str(p.get(key, '')).lower(), default)

    depth = p.get('depth')
    depth = depth if isinstance(depth, int) and not isinstance(depth, bool) and depth > 0 else 10
    return QoSProfile(
        history=policy('history', {'keep_last': HistoryPolicy.KEEP_LAST,
                                   'keep_all': HistoryPolicy.KEEP_ALL}, HistoryPolicy.KEEP_LAST),
        depth=depth,
        reliability=policy('reliability', {'reliable': ReliabilityPolicy.RELIABLE,
                                           'best_effort': ReliabilityPolicy.BEST_EFFORT},
                           ReliabilityPolicy.RELIABLE),
        durability=policy('durability', {'volatile': DurabilityPolicy.VOLATILE,
                                         'transient_local': DurabilityPolicy.TRANSIENT_LOCAL},
                          DurabilityPolicy.VOLATILE))


def playback(profiles: list[dict], topic: str = '', warn=None) -> QoSProfile:
    """What playback offers on a topic recorded with these offered profiles.

    As rosbag2's player: the recorded offer when all publishers offered the same;
    when they disagree, a warning and the default profile (picking one offer would
    silently leave the others' subscribers unmatched or misconfigured).
    """
    usable = [p for p in profiles if isinstance(p, dict)]
    if not usable:
        return PLAYBACK_DEFAULT
    if len({_policies(p) for p in usable}) > 1:
        (warn or log.warning)(f'{topic or "a topic"} was recorded from publishers with '
                              'different QoS offers; playing it with the default QoS '
                              '(reliable, volatile, keep last 10)')
        return PLAYBACK_DEFAULT
    return _from_dict(usable[0])
