"""The demo on a ROS 2 install: simulator, recorder and learner, as `make demo` runs them
on the PyPI platform (throw_learner/demo.py; keep the two in step).

    ros2 launch ball_throw demo.launch.py algorithm:=pg alpha:=0.4 run_name:=my_run
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, RegisterEventHandler, Shutdown
from launch.event_handlers import OnProcessExit
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

LEARNER_ARGS = {
    'algorithm': 'em', 'num_samples': '25', 'max_iterations': '100', 'tolerance': '0.001',
    'seed': '0', 'lambda': '7.0', 'alpha': '0.1', 'baseline': 'mean', 'sigma': '0.0',
    'output_dir': 'results',
}


def generate_launch_description():
    run_name = LaunchConfiguration('run_name')
    args = [DeclareLaunchArgument(name, default_value=value,
                                  description=f'throw_learner parameter {name}')
            for name, value in LEARNER_ARGS.items()]
    args += [DeclareLaunchArgument('run_name', default_value='demo',
                                   description='names the results folder and the bag'),
             DeclareLaunchArgument('bag_dir', default_value='bags')]
    sim = Node(package='ball_throw', executable='throw_sim', name='throw_sim')
    recorder = Node(package='ball_throw', executable='throw_record', name='throw_record',
                    parameters=[{'bag_dir': LaunchConfiguration('bag_dir'),
                                 'run_name': run_name}],
                    sigterm_timeout='30')
    learner_params = {name: LaunchConfiguration(name) for name in LEARNER_ARGS}
    learner_params.update({'run_name': run_name, 'publish_mean': True,
                           'bag': [LaunchConfiguration('bag_dir'), '/', run_name]})
    learner = Node(package='ball_throw', executable='throw_learner', name='throw_learner',
                   parameters=[learner_params], output='screen')
    # The learner waits for the service and for the recorder's subscription itself;
    # when it is done, the whole launch shuts down (the recorder finalises its bag).
    stop_when_done = RegisterEventHandler(OnProcessExit(target_action=learner,
                                                        on_exit=[Shutdown()]))
    return LaunchDescription(args + [sim, recorder, learner, stop_when_done])
