"""The names the contract fixes: the service, the topics a throw streams on, and the
parameters the node that owns a service declares. Relative names, so that a server in a
namespace (`-r __ns:=/sim_1`) serves and streams there."""
from __future__ import annotations

from msg_utils import qos
from msg_utils.names import Topic

SERVICE_TYPE = 'ball_throw_interfaces/srv/EvaluatePolicy'
# A server serves it in the namespace of its node, so that the node owning the
# service's namespace (/sim_1/throw_sim for /sim_1/throw_sim/evaluate) is the one whose
# parameters describe it.
EVALUATE = '~/evaluate'
# What a service's introspection publishes (rcl names it <service>/_service_event).
SERVICE_EVENTS = Topic(f'{EVALUATE}/_service_event', f'{SERVICE_TYPE}_Event', qos.SERVICE_EVENTS)

# The topics a published throw streams on, one message per model step each.
JOINT_STATES = Topic('joint_states', 'sensor_msgs/msg/JointState', qos.ROLLOUT_STREAM)
BALL_POSE = Topic('ball_pose', 'geometry_msgs/msg/PoseStamped', qos.ROLLOUT_STREAM)
MARKERS = Topic('~/markers', 'visualization_msgs/msg/MarkerArray', qos.ROLLOUT_STREAM)
THROW_TOPICS = (JOINT_STATES, BALL_POSE, MARKERS)

# A robot's own interfaces (throw_robot serves the contract over them; throw_sim with
# interface robot stands in for the robot): the trajectory a throw commands, with the
# gripper's opening in it; where the ball came down (a ball tracker's); whether the robot
# is ready for the next throw (at the start, still, the ball in the hand), latched.
JOINT_TRAJECTORY = Topic('joint_trajectory', 'trajectory_msgs/msg/JointTrajectory',
                         qos.reliable(10))
BALL_LANDING = Topic('ball_landing', 'geometry_msgs/msg/PointStamped', qos.reliable(10))
READY = Topic('ready', 'std_msgs/msg/Bool', qos.FACT)
ROBOT_TOPICS = (JOINT_TRAJECTORY, JOINT_STATES, BALL_LANDING, READY)

# The parameters of the node that owns the service: the length of one parameter vector
# (required), the most vectors one request may carry, and the fingerprint of the model
# it serves (both optional).
NUM_PARAMS = 'num_params'
MAX_BATCH = 'max_batch'
FINGERPRINT = 'model_fingerprint'
# A server that reads a request's contexts declares the length of one (> 0; undeclared
# or 0: it reads none) and the box it accepts them in, [low_1 ... low_n, high_1 ...
# high_n].
CONTEXT_SIZE = 'context_size'
CONTEXT_REGION = 'context_region'
# A server says it has noise by these (docs/contract.md): any above 0, and what it draws
# for a row comes from the row's seed.
NOISE_PARAMS = ('landing_noise', 'action_noise', 'failure_rate')
# The names of the parameters that define the model a server serves (optional): what a
# client compares across servers, records with a run, and names when two differ. A
# server that declares none is judged by its fingerprint alone.
MODEL_PARAMETERS = 'model_parameters'

# The node name of the simulator this package ships (throw_sim): a client's default
# server is its ~/evaluate.
SIMULATOR = 'throw_sim'


def server_node(service: str) -> str:
    """The node whose namespace holds a service (/sim_1/throw_sim/evaluate ->
    /sim_1/throw_sim), as ~/evaluate puts it there; '/' for a service at the root,
    which no node owns."""
    return service.rsplit('/', 1)[0] or '/'
