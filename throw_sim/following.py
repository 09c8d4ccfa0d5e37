"""A commanded trajectory followed by the model, with no ROS in it: what the robot
stand-in (stand_in.py) does with a trajectory_msgs/JointTrajectory.

A trajectory is sampled at every model step k dt (a point at that time as it is, else
linear interpolation between its neighbours, the last point held after its end); its
last column is the gripper, whose first step at 0.5 or more is the step the ball leaves
with (the model's release_step + 1). The engine's PD controller then follows the
samples from rest at the start, as it follows a DMP's (engines' follow()).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from throw_sim.model import ThrowConfig, ball_trajectory, track
from throw_sim.robot import JOINT_NAMES

GRIPPER_OPEN = 0.5


class HomeworkArm:
    """What a stand-in reads of an engine of the homework's arm (throw_protocols.Engine):
    its two joints, their start, and the homework's rule (the ball where it is at the
    last step, at height 0). The engine brings cfg and follow()."""

    joint_names = JOINT_NAMES
    floor = 0.0

    @property
    def start(self):
        return self.cfg.start


@dataclass(frozen=True)
class Followed:
    """A throw at every model step: angles, velocities, torques (steps, J), and where the
    ball came down ((x, y), None when the gripper never opened)."""

    q: np.ndarray
    q_dot: np.ndarray
    u: np.ndarray
    landing: tuple | None


def sampled(times, positions, velocities, cfg: ThrowConfig, steps: int | None = None):
    """(positions (steps, n), velocities (steps, n)) of a trajectory at k dt, k = 0 ...
    steps - 1 (cfg.steps by default); velocities None: the positions' differences."""
    steps = cfg.steps if steps is None else steps
    times = np.asarray(times, dtype=float)
    at = np.arange(steps) * cfg.dt
    if velocities is None:
        velocities = (np.gradient(positions, times, axis=0) if len(times) > 1
                      else np.zeros_like(positions))
    out = []
    for table in (np.asarray(positions, dtype=float), np.asarray(velocities, dtype=float)):
        column = np.column_stack([np.interp(at, times, table[:, j]) for j in range(table.shape[1])])
        nearest = np.clip(np.searchsorted(times, at - 1e-9), 0, len(times) - 1)
        exact = np.abs(times[nearest] - at) <= 1e-9
        column[exact] = table[nearest[exact]]  # a point of the trajectory: as it is
        out.append(column)
    return out[0], out[1]


def release_step_of(gripper: np.ndarray) -> int | None:
    """The model's release_step of a gripper column sampled at the model's steps: one
    before its first open step (None: it never opens)."""
    opened = np.flatnonzero(np.asarray(gripper) >= GRIPPER_OPEN)
    return None if not opened.size else max(int(opened[0]) - 1, 0)


def follow_homework(cfg: ThrowConfig, qd, qd_dot, release_step: int | None) -> Followed:
    """The homework's arm following (qd, qd_dot) from rest at its start: the oracle's
    own controller and plant; the ball at the last step is where it came down."""
    start = np.asarray(cfg.start, dtype=float)
    with np.errstate(over='ignore', invalid='ignore'):
        q, q_dot, u = track(qd, qd_dot, start, np.asarray(cfg.masses), cfg)
        if release_step is None:
            return Followed(q, q_dot, u, None)
        ball, _ = ball_trajectory(q, q_dot, replace(cfg, release_step=min(
            release_step, cfg.steps - 2)))
    return Followed(q, q_dot, u, (float(ball[-1, 0]), float(ball[-1, 1])))
