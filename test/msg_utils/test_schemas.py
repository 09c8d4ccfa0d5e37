"""Message definitions as rosbag2 stores them (msg_utils/schemas.py)."""
from msg_utils.schemas import SEPARATOR, message_definition


def test_message_definition_lists_each_dependency_once_in_short_form():
    text = message_definition('visualization_msgs/msg/MarkerArray')
    sections = [line for line in text.splitlines() if line.startswith('MSG: ')]
    assert len(sections) == len(set(sections))
    assert 'MSG: std_msgs/Header' in sections and 'MSG: visualization_msgs/Marker' in sections
    assert text.count(SEPARATOR) == len(sections)
    event = message_definition('ball_throw_interfaces/srv/EvaluatePolicy_Event')
    assert event.startswith('service_msgs/ServiceEventInfo info\n')
    assert 'MSG: ball_throw_interfaces/EvaluatePolicy_Request' in event
