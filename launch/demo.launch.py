"""The demo on a ROS 2 install: simulator, recorder and learner, as `make demo` runs them
on the PyPI platform (throw_system/demo.py; keep the two in step).

    ros2 launch ball_throw demo.launch.py algorithm:=pg alpha:=0.4 run_name:=my_run

Every learner parameter is a launch argument, with the learner's own default.
"""
from launch.actions import DeclareLaunchArgument, RegisterEventHandler, Shutdown
from launch.event_handlers import OnProcessExit
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription
from throw_bag.record_node import NODE as RECORDER
from throw_learner.interface import PARAMS

# Set by the launch itself, below, not by launch arguments.
WIRED = {'run_name', 'publish_mean', 'bag', 'recorder'}


def text(value) -> str:
    return str(value).lower() if isinstance(value, bool) else str(value)


def generate_launch_description():
    run_name = LaunchConfiguration('run_name')
    learner_args = [spec for spec in PARAMS if spec.name not in WIRED]
    args = [DeclareLaunchArgument(spec.name, default_value=text(spec.default),
                                  description=spec.description)
            for spec in learner_args if not isinstance(spec.default, list)]
    args += [DeclareLaunchArgument('run_name', default_value='demo',
                                   description='names the results folder and the bag'),
             DeclareLaunchArgument('bag_dir', default_value='bags')]
    sim = Node(package='ball_throw', executable='throw_sim', name='throw_sim')
    recorder = Node(package='ball_throw', executable='throw_record', name=RECORDER,
                    parameters=[{'bag_dir': LaunchConfiguration('bag_dir'),
                                 'run_name': run_name}],
                    sigterm_timeout='30')
    learner_params = {spec.name: LaunchConfiguration(spec.name) for spec in learner_args
                      if not isinstance(spec.default, list)}
    learner_params.update({'run_name': run_name, 'publish_mean': True,
                           'bag': [LaunchConfiguration('bag_dir'), '/', run_name],
                           'recorder': '/' + RECORDER})
    learner = Node(package='ball_throw', executable='throw_learner', name='throw_learner',
                   parameters=[learner_params], output='screen')
    # The learner waits for the service and for the recorder's subscription itself;
    # when it is done, the whole launch shuts down (the recorder finalises its bag).
    stop_when_done = RegisterEventHandler(OnProcessExit(target_action=learner,
                                                        on_exit=[Shutdown()]))
    return LaunchDescription(args + [sim, recorder, learner, stop_when_done])
