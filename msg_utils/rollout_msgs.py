"""A simulated throw as ROS messages: one JointState and one PoseStamped per model step."""
from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState

from throw_sim.model import Rollout

JOINT_NAMES = ('shoulder', 'elbow')
WORLD_FRAME = 'world'


def stamp(nanoseconds: int) -> Time:
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def rollout_messages(rollout: Rollout, start_ns: int, dt: float):
    """(stamps_ns, joint_states, ball_poses) of a rollout whose step 0 is at start_ns.

    Stamps advance by the model's dt, so the messages carry the model's own timing
    however fast they are published. The model's plane is the world's x-y plane,
    with y up (gravity along -y) as in the spec.
    """
    step_ns = round(dt * 1e9)
    stamps, joints, poses = [], [], []
    for k in range(len(rollout.time)):
        t_ns = start_ns + k * step_ns
        header_stamp = stamp(t_ns)
        js = JointState()
        js.header.stamp = header_stamp
        js.name = list(JOINT_NAMES)
        js.position = [float(v) for v in rollout.q[k]]
        js.velocity = [float(v) for v in rollout.q_dot[k]]
        js.effort = [float(v) for v in rollout.u[k]]
        pose = PoseStamped()
        pose.header.stamp = header_stamp
        pose.header.frame_id = WORLD_FRAME
        pose.pose.position.x = float(rollout.ball[k, 0])
        pose.pose.position.y = float(rollout.ball[k, 1])
        pose.pose.orientation.w = 1.0
        stamps.append(t_ns)
        joints.append(js)
        poses.append(pose)
    return stamps, joints, poses
