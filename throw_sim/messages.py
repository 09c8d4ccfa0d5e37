"""A simulated throw as ROS messages, one of each per model step: JointState,
PoseStamped of the ball, and a MarkerArray (arm links, ball, target, step counter; for
another arm than the homework's, its model's own bodies too: throw_sim.shapes).

The MarkerArray of a throw's first step begins with a DELETEALL marker: viewers
(RViz, Foxglove) clear what the previous throw left, and a reader of a bag finds
where each throw starts without parsing the label text.
"""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from throw_sim.shapes import shape_markers

JOINT_NAMES = ('shoulder', 'elbow')
WORLD_FRAME = 'world'
MARKER_NS = 'throw'
# Marker ids within each MarkerArray.
ARM, BALL, TARGET, STEP = 0, 1, 2, 3
BALL_DIAMETER = 0.12


def stamp(nanoseconds: int) -> Time:
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def stamp_ns(t: Time) -> int:
    return t.sec * 1_000_000_000 + t.nanosec


def _marker(kind: int, marker_id: int, header_stamp, rgba) -> Marker:
    m = Marker(type=kind, id=marker_id, ns=MARKER_NS, action=Marker.ADD, frame_locked=False)
    m.header.stamp = header_stamp
    m.header.frame_id = WORLD_FRAME
    m.pose.orientation.w = 1.0
    m.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    return m


def _point(p) -> Point:
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]) if len(p) > 2 else 0.0)


def throw_markers(header_stamp, elbow, hand, ball, target, step: int, steps: int,
                  chain=None, scale: float = 1.0) -> MarkerArray:
    """The markers of step `step` (1-based) of a throw of `steps` steps: the homework's
    arm (shoulder, elbow, hand), or another arm's `chain` of points in 3-D, drawn at
    `scale` (its size against the homework's 2 m arm)."""
    arm = _marker(Marker.LINE_STRIP, ARM, header_stamp, (0.12, 0.47, 0.71, 1.0))
    arm.scale.x = 0.06 * scale
    arm.points = [_point(p) for p in ([(0.0, 0.0), elbow, hand] if chain is None else chain)]
    spheres = []
    for marker_id, where, rgba, size in ((BALL, ball, (0.84, 0.15, 0.16, 1.0), BALL_DIAMETER),
                                         (TARGET, target, (0.1, 0.1, 0.1, 0.6), 0.2)):
        m = _marker(Marker.SPHERE, marker_id, header_stamp, rgba)
        m.pose.position = _point(where)
        m.scale.x = m.scale.y = m.scale.z = size * scale
        spheres.append(m)
    text = _marker(Marker.TEXT_VIEW_FACING, STEP, header_stamp, (0.0, 0.0, 0.0, 1.0))
    text.pose.position.x, text.pose.position.y = -1.5, 2.2
    text.scale.z = 0.25
    text.text = f'step {step}/{steps}'
    markers = [arm, *spheres, text]
    if step == 1:
        clear = _marker(Marker.SPHERE, 0, header_stamp, (0.0, 0.0, 0.0, 0.0))
        clear.action = Marker.DELETEALL
        markers.insert(0, clear)
    return MarkerArray(markers=markers)


def starts_a_throw(markers: MarkerArray) -> bool:
    """True for the MarkerArray of a throw's first step."""
    return bool(markers.markers) and markers.markers[0].action == Marker.DELETEALL


def throw_parts(markers: MarkerArray):
    """(arm points (n, 3), ball (3,), target (3,)) drawn by one of our MarkerArrays, or
    None for a MarkerArray that is not a throw's."""
    by_id = {m.id: m for m in markers.markers if m.ns == MARKER_NS and m.action == Marker.ADD}
    if not {ARM, BALL, TARGET} <= set(by_id) or len(by_id[ARM].points) < 2:
        return None

    def xyz(p):
        return (p.x, p.y, p.z)
    return (np.array([xyz(p) for p in by_id[ARM].points]), np.array(xyz(by_id[BALL].pose.position)),
            np.array(xyz(by_id[TARGET].pose.position)))


def rollout_messages(rollout, start_ns: int, dt: float, target):
    """(stamps_ns, joint_states, ball_poses, marker_arrays) of a rollout whose step 0 is at
    start_ns.

    Stamps advance by the model's dt, so the messages carry the model's own timing
    however fast they are published. The homework's plane is the world's x-y plane,
    with y up (gravity along -y) as in the spec; another arm is in its model's world,
    z up, its target on the floor.
    """
    chain = rollout.chain
    names = list(rollout.joint_names or JOINT_NAMES)
    if chain is not None:
        target = (target[0], target[1], rollout.floor)
        reach = float(np.linalg.norm(np.diff(chain[0], axis=0), axis=1).sum())
    scale = 1.0 if chain is None else max(reach, 0.05) / 2.0
    step_ns = round(dt * 1e9)
    steps = len(rollout.time)
    stamps, joints, poses, markers = [], [], [], []
    for k in range(steps):
        t_ns = start_ns + k * step_ns
        header_stamp = stamp(t_ns)
        js = JointState()
        js.header.stamp = header_stamp
        js.name = names
        js.position = [float(v) for v in rollout.q[k]]
        js.velocity = [float(v) for v in rollout.q_dot[k]]
        js.effort = [float(v) for v in rollout.u[k]]
        pose = PoseStamped()
        pose.header.stamp = header_stamp
        pose.header.frame_id = WORLD_FRAME
        pose.pose.position = _point(rollout.ball[k])
        pose.pose.orientation.w = 1.0
        stamps.append(t_ns)
        joints.append(js)
        poses.append(pose)
        markers.append(throw_markers(header_stamp, None if chain is not None else rollout.elbow[k],
                                     None if chain is not None else rollout.hand[k],
                                     rollout.ball[k], target, k + 1, steps,
                                     None if chain is None else chain[k], scale))
        if rollout.shapes is not None:  # the model's own bodies, after the throw's markers
            markers[-1].markers.extend(shape_markers(rollout.shapes, k, header_stamp, WORLD_FRAME))
    return stamps, joints, poses, markers
