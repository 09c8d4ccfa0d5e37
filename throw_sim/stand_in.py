"""throw_sim with interface robot: a stand-in for a real arm behind its controller, to
develop and test throw_robot against, as Gazebo with ros2_control stands in for one.

It follows each trajectory_msgs/JointTrajectory on joint_trajectory at
real_time_factor pace (following.py), publishes sensor_msgs/JointState on joint_states at
every model step (positions, velocities, the controller's efforts; the gripper too),
lets the ball go when the gripper opens, publishes where it came down on ball_landing
(geometry_msgs/PointStamped) after the throw, and says on ready (std_msgs/Bool, latched)
whether it is at the start, still, with the ball in the hand: a trajectory received then
is a throw; any other is a move, and one that ends at the start makes it ready again.
drop_landings, stall_throws and refuse_ready make it fail as a robot can.
"""
from __future__ import annotations

import math
import queue
import threading

import numpy as np
from geometry_msgs.msg import PointStamped
from std_msgs.msg import Bool
from trajectory_msgs.msg import JointTrajectory

from msg_utils.trajectories import (BadTrajectory, joint_state_msg, set_stamp, stamp_ns,
                                    trajectory_arrays)
from throw_contract.names import BALL_LANDING, JOINT_TRAJECTORY, READY
from throw_sim.following import release_step_of, sampled

# A move that ends within this of every start angle (rad or m) ends at the start.
AT_START = 1e-6
# The longest trajectory it follows and the furthest ahead one may be stamped (s): a
# longer or later one is not followed (its samples would not fit in memory, or the arm
# would wait for ever), and it says so.
LONGEST, FURTHEST = 600.0, 60.0
FAULTS = ('drop_landings', 'stall_throws', 'refuse_ready')


class StandIn:
    """The stand-in's topics and the thread that moves the arm; faults[name] counts the
    throws (or moves) still to fail that way."""

    def __init__(self, node, engine, values: dict, joint_pub):
        self.node, self.engine, self.joint_pub = node, engine, joint_pub
        self.joints = list(engine.joint_names)
        self.gripper, self.frame = values['gripper_joint'], values['landing_frame']
        self.step_s = engine.cfg.dt / values['real_time_factor']
        self.faults = {name: int(values[name]) for name in FAULTS}
        self.start = np.asarray(engine.start, dtype=float)
        self.here = self.start.copy()
        self.ready = False
        self.landing_pub = node.create_publisher(PointStamped, BALL_LANDING.name, BALL_LANDING.qos)
        self.ready_pub = node.create_publisher(Bool, READY.name, READY.qos)
        self._commands = queue.Queue()
        node.create_subscription(JointTrajectory, JOINT_TRAJECTORY.name, self._commands.put,
                                 JOINT_TRAJECTORY.qos)
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._run, name='stand-in', daemon=True)
        self._thread.start()
        self._say_ready(True)

    def set_fault(self, name: str, count: int) -> None:
        self.faults[name] = int(count)

    def _fault(self, name: str) -> bool:
        """Whether this throw (or move) fails that way (one fewer to fail)."""
        if self.faults[name] > 0:
            self.faults[name] -= 1
            return True
        return False

    def _say_ready(self, value: bool) -> None:
        self.ready = value
        self.ready_pub.publish(Bool(data=value))

    def _run(self) -> None:
        while not self._stopping.is_set():
            msg = self._commands.get()
            if msg is None:
                return
            try:
                times, positions, velocities = trajectory_arrays(msg, [*self.joints, self.gripper])
            except BadTrajectory as exc:
                self.node.get_logger().warning(f'not following a trajectory: {exc}')
                continue
            # a trajectory stamped in the past (it came late) is followed on its own clock,
            # the steps due already at once: the throw is the same whenever it arrives
            now = self.node.get_clock().now().nanoseconds
            begin = stamp_ns(msg.header.stamp) or now
            if times[-1] > LONGEST or begin - now > FURTHEST * 1e9:
                self.node.get_logger().warning(
                    f'not following a trajectory of {times[-1]:g} s starting in '
                    f'{(begin - now) * 1e-9:g} s: at most {LONGEST:g} s, from at most '
                    f'{FURTHEST:g} s ahead')
                continue
            try:
                (self._throw if self.ready else self._move)(begin, times, positions, velocities)
            except Exception as exc:  # noqa: BLE001 - the arm outlives one trajectory
                self.node.get_logger().error(f'a trajectory could not be followed: {exc!r}')

    def _throw(self, begin: int, times, positions, velocities) -> None:
        cfg = self.engine.cfg
        self._say_ready(False)
        qd, qd_dot = sampled(times, positions, velocities, cfg)
        followed = self.engine.follow(qd[:, :-1], qd_dot[:, :-1], release_step_of(qd[:, -1]))
        shown = cfg.steps // 2 if self._fault('stall_throws') else cfg.steps
        gripper = qd[:, -1]
        for k in range(shown):
            if not self._publish_at(begin, k, followed.q[k], followed.q_dot[k], followed.u[k],
                                    gripper[k]):
                return
        self.here = followed.q[shown - 1]
        if shown < cfg.steps:
            self.node.get_logger().warning('stalled halfway through a throw (stall_throws)')
            return
        if followed.landing is None or not all(map(math.isfinite, followed.landing)):
            return  # the ball never left the hand, or its flight overflowed: none seen
        if self._fault('drop_landings'):
            self.node.get_logger().warning('the landing of a throw was not seen (drop_landings)')
            return
        landing = PointStamped()
        landing.header.frame_id = self.frame
        set_stamp(landing.header.stamp, self.node.get_clock().now().nanoseconds)
        landing.point.x, landing.point.y = followed.landing
        landing.point.z = float(self.engine.floor)
        self.landing_pub.publish(landing)

    def _move(self, begin: int, times, positions, velocities) -> None:
        """A trajectory followed as it says (from where the arm is), at the pace."""
        cfg = self.engine.cfg
        steps = max(2, math.ceil(times[-1] / cfg.dt - 1e-9) + 1)
        with_here = times[0] > 0
        if with_here:  # from where it is to the first point
            times = np.concatenate([[0.0], times])
            positions = np.vstack([np.append(self.here, positions[0, -1]), positions])
            velocities = None
        qd, qd_dot = sampled(times, positions, velocities, cfg, steps)
        for k in range(steps):
            if not self._publish_at(begin, k, qd[k, :-1], qd_dot[k, :-1],
                                    np.zeros(len(self.joints)), qd[k, -1]):
                return
        self.here = qd[-1, :-1]
        home = np.all(np.abs(self.here - self.start) <= AT_START) and qd[-1, -1] < 0.5
        if home and not self._fault('refuse_ready'):
            self.here = self.start.copy()
            self._say_ready(True)
        elif home:
            self.node.get_logger().warning('back at the start, and not ready (refuse_ready)')

    def _publish_at(self, begin: int, k: int, q, q_dot, u, gripper) -> bool:
        """The joint state of step k, at its time; False when the node is stopping."""
        due = begin + round(k * self.step_s * 1e9)
        left = (due - self.node.get_clock().now().nanoseconds) * 1e-9
        if left > 0 and self._stopping.wait(left):
            return False
        self.joint_pub.publish(joint_state_msg(
            [*self.joints, self.gripper], [*q, gripper], [*q_dot, 0.0], [*u, 0.0], due))
        return not self._stopping.is_set()

    def close(self) -> None:
        self._stopping.set()
        self._commands.put(None)
        self._thread.join(timeout=5.0)

