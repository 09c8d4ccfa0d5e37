"""The QoS profiles and their rosbag2 text form (msg_utils/qos.py)."""
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from msg_utils import qos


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


def test_the_text_form_is_rosbag2s_with_names_and_infinite_durations():
    text = qos.to_dict(qos.ROLLOUT_STREAM)
    assert text['history'] == 'keep_last' and text['depth'] == 1000
    assert text['reliability'] == 'reliable' and text['durability'] == 'volatile'
    assert qos.from_yaml('- 3\n- {depth: 1}\n') == [{'depth': 1}]  # non-mappings dropped
    # an offer that cannot be read plays with the default's values
    odd = qos.playback([{'history': 'strange', 'depth': -1, 'reliability': 'best_effort'}], '/t')
    assert odd.depth == 10 and odd.reliability == ReliabilityPolicy.BEST_EFFORT
