"""Every QoS profile of the system, in one place."""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_services_default)

# A published rollout is a burst of one message per model step (100 by default);
# the history must hold a whole burst so a reliable subscriber (a recorder) that
# is a little behind loses nothing.
ROLLOUT_STREAM = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                            reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE)

# One message per learner iteration; late joiners get the recent ones.
PROGRESS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)

SERVICE = qos_profile_services_default
