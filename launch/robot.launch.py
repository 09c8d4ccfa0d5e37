"""throw_robot in front of a real arm on a ROS 2 install (docs/robot.md): its topics
remapped to the controller's, the tracker's and the robot's, its parameters from a file.

    ros2 launch ball_throw robot.launch.py params_file:=my_arm.yaml \
        trajectory_topic:=/joint_trajectory_controller/joint_trajectory

A learner then learns on the robot as on a simulator:
    ros2 run ball_throw throw_learner --ros-args -p evaluate_service:=/throw_robot/evaluate \
        -p noise:=on -p call_timeout:=120.0
"""
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription
from throw_contract.names import BALL_LANDING, JOINT_STATES, JOINT_TRAJECTORY, READY
from throw_robot.interface import NODE

# launch argument -> (the adapter's topic it remaps, where it goes by default)
TOPICS = {
    'trajectory_topic': (JOINT_TRAJECTORY.name, '/joint_trajectory_controller/joint_trajectory'),
    'joint_states_topic': (JOINT_STATES.name, '/joint_states'),
    'landing_topic': (BALL_LANDING.name, '/ball_landing'),
    'ready_topic': (READY.name, '/ready'),
}


def generate_launch_description():
    args = [DeclareLaunchArgument('params_file', default_value='',
                                  description='a parameter file of throw_robot (its joints, '
                                  'start, target, timeouts): config/robot.yaml shows one')]
    args += [DeclareLaunchArgument(name, default_value=default,
                                   description=f'the topic throw_robot\'s {topic} is remapped to')
             for name, (topic, default) in TOPICS.items()]
    adapter = Node(package='ball_throw', executable=NODE, name=NODE, output='screen',
                   parameters=[LaunchConfiguration('params_file')],
                   remappings=[(topic, LaunchConfiguration(name))
                               for name, (topic, _default) in TOPICS.items()])
    return LaunchDescription(args + [adapter])
