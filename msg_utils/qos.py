"""Every QoS profile of the system, in one place."""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_services_default)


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

# One message per learner iteration; late joiners get the recent ones.
PROGRESS = reliable(100, latched=True)

SERVICE = qos_profile_services_default

# What rcl offers on /rosout (latched, so late joiners get a node's recent lines).
ROSOUT = reliable(1000, latched=True)

# Service introspection events (~/evaluate/_service_event).
SERVICE_EVENTS = reliable(1000)

# The topics ball_throw publishes: type and offered QoS. The recorder subscribes to
# these before their publishers exist, so a short-lived learner loses nothing.
SYSTEM_TOPICS = {
    '/joint_states': ('sensor_msgs/msg/JointState', ROLLOUT_STREAM),
    '/ball_pose': ('geometry_msgs/msg/PoseStamped', ROLLOUT_STREAM),
    '/throw_sim/markers': ('visualization_msgs/msg/MarkerArray', ROLLOUT_STREAM),
    '/throw_sim/evaluate/_service_event': ('ball_throw_interfaces/srv/EvaluatePolicy_Event',
                                           SERVICE_EVENTS),
    '/throw_learner/progress': ('ball_throw_interfaces/msg/LearningProgress', PROGRESS),
    '/rosout': ('rcl_interfaces/msg/Log', ROSOUT),
}
