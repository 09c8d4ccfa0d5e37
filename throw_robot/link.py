"""What throw_robot hears from its robot, kept for the thread that throws: the joint
states of the throw under way, the last joint angles, the landings and the ready
signal; each callback runs on the executor, the throwing thread waits on them."""
from __future__ import annotations

import threading

import numpy as np

from msg_utils.trajectories import joint_state_arrays, stamp_ns


class RobotLink:
    """The robot's messages, under one condition variable."""

    def __init__(self, joints, clock):
        self.joints, self.clock = list(joints), clock
        self.changed = threading.Condition()
        self.here = None  # the last joint angles heard
        self.window = None  # (first, last) stamps of the throw's joint states, ns
        self.states = []  # (stamp, positions, efforts) in the window
        self.last_stamp = None  # the newest joint state's stamp
        self.landings = []  # (stamp, frame, x, y) stamped at or after the throw's start
        self.since = None  # a throw's start, ns: landings before it are an earlier throw's
        self.ready = (False, -1)  # (value, when heard, ns)

    def now(self) -> int:
        return self.clock.now().nanoseconds

    def on_joint_state(self, msg) -> None:
        got = joint_state_arrays(msg, self.joints)
        if got is None:
            return  # not all of the throw's joints: another controller's
        with self.changed:
            positions, efforts = got
            stamp = stamp_ns(msg.header.stamp)
            self.here, self.last_stamp = positions, stamp
            if self.window is not None and self.window[0] <= stamp <= self.window[1]:
                self.states.append((stamp, positions, efforts))
            self.changed.notify_all()

    def on_landing(self, msg) -> None:
        stamp = stamp_ns(msg.header.stamp)
        with self.changed:
            if self.since is not None and stamp >= self.since:
                self.landings.append((stamp, msg.header.frame_id, msg.point.x, msg.point.y))
                self.changed.notify_all()

    def on_ready(self, msg) -> None:
        with self.changed:
            self.ready = (bool(msg.data), self.now())
            self.changed.notify_all()

    def begin(self, window: tuple[int, int], start_ns: int) -> None:
        """Collect the joint states of a throw and the landings from its start on."""
        with self.changed:
            self.window, self.states = window, []
            self.since, self.landings = start_ns, []

    def end(self) -> None:
        with self.changed:
            self.window, self.since = None, None

    def wait(self, condition, deadline_ns: int, stop) -> bool:
        """Wait until condition() (called under the lock) holds, the clock passes
        deadline_ns, or stop() holds; whether condition() held."""
        with self.changed:
            while not condition():
                left = (deadline_ns - self.now()) * 1e-9
                if left <= 0 or stop():
                    return False
                self.changed.wait(min(left, 0.1))
            return True

    def ready_since(self, ns: int) -> bool:
        value, heard = self.ready
        return value and heard >= ns

    def throw_states(self) -> tuple[list[int], np.ndarray, np.ndarray | None]:
        """(stamps, positions (M, J), efforts (M, J) or None if one lacked them)."""
        with self.changed:
            states = sorted(self.states, key=lambda s: s[0])
        stamps = [s[0] for s in states]
        positions = np.array([s[1] for s in states]).reshape(len(states), len(self.joints))
        efforts = None if any(s[2] is None for s in states) else \
            np.array([s[2] for s in states]).reshape(len(states), len(self.joints))
        return stamps, positions, efforts

