# throw_robot's parameters for a real arm (docs/robot.md): the joints theta drives as the
# controller names them, their start, the task, and the timeouts of a throw.
# ros2 launch ball_throw robot.launch.py params_file:=config/robot.yaml
# throw_robot --ros-args --params-file config/robot.yaml
throw_robot:
  ros__parameters:
    joints: [shoulder, elbow]
    start: [-3.141592653589793, 0.0]
    gripper_joint: gripper
    target: [2.0, 1.0]
    landing_frame: world
    position_limits: []
    pace: 1.0
    start_delay: 0.2
    return_time: 3.0
    landing_timeout: 3.0
    joint_state_timeout: 1.0
    ready_timeout: 60.0
