"""launch/robot.launch.py against stand-ins for `launch` and `launch_ros`: it starts
throw_robot with its parameter file and each of its topics remapped to its argument;
config/robot.yaml is a parameter file throw_robot starts with."""
from pathlib import Path

import pytest

from support import output_of

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def robot_description(launch_file):
    return launch_file(ROOT / 'launch' / 'robot.launch.py')


def test_it_starts_throw_robot_with_its_topics_remapped_to_its_arguments(robot_description):
    actions = robot_description.args[0]
    nodes = [a for a in actions if type(a).__name__ == 'Node']
    assert [n.kwargs['executable'] for n in nodes] == ['throw_robot']
    remapped = {topic: to.args[0] for topic, to in nodes[0].kwargs['remappings']}
    assert remapped == {'joint_trajectory': 'trajectory_topic', 'joint_states': 'joint_states_topic',
                        'ball_landing': 'landing_topic', 'ready': 'ready_topic'}
    declared = {a.args[0]: a.kwargs['default_value'] for a in actions
                if type(a).__name__ == 'DeclareLaunchArgument'}
    assert declared['trajectory_topic'] == '/joint_trajectory_controller/joint_trajectory'
    assert nodes[0].kwargs['parameters'][0].args == ('params_file',)


@pytest.mark.ros
def test_throw_robot_starts_with_the_example_parameter_file(start_node, ros_client):
    proc = start_node('throw_robot', extra_args=['--params-file', str(ROOT / 'config' / 'robot.yaml')])
    assert ros_client.spinner.wait_until(
        lambda: 'serving /throw_robot/evaluate on the robot' in output_of(proc), 20), output_of(proc)
