"""One throw on a robot, with no ROS in it: the trajectory a θ commands, which joint
states are the throw's, and the row's answer by the task's formula (docs/robot.md).

The trajectory is the task's DMP at every model step (time_from_start k dt), each
named joint's desired angle and velocity, and the gripper as one more joint: closed
(0) up to the release step, open (1) from step release_step + 1 on, so that the ball
leaves with the hand's state of step release_step + 1, as in the model.

The robot runs it at its own pace (1 for a real arm; a stand-in's real_time_factor),
so one model step lasts h = dt / pace seconds. The throw's joint states are those
stamped within [t0 - h/2, t0 + (steps - 1.5) h] of its start t0: one a control step
k = 0 ... steps - 2 from a robot that reports at the model's rate. Their measured
efforts give the return's effort term: the mean of sum_j u_j^2 over them, times the
steps - 1 control steps of the task (at the model's rate, exactly the task's sum).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from throw_sim.model import ThrowConfig, desired_trajectory

CLOSED, OPEN = 0.0, 1.0


@dataclass(frozen=True)
class Task:
    """What an adapter knows of the throw: the model's constants (the DMP's, the
    steps, the return's weights and target), the names of the joints θ drives in θ's
    order, their start (each DMP's goal) and the gripper joint's name."""

    cfg: ThrowConfig
    joints: tuple[str, ...]
    start: tuple[float, ...]
    gripper: str

    @property
    def num_params(self) -> int:
        return len(self.joints) * self.cfg.basis

    @property
    def names(self) -> list[str]:
        """The joint names of every trajectory sent: the joints', then the gripper's."""
        return [*self.joints, self.gripper]

    def step_seconds(self, pace: float) -> float:
        return self.cfg.dt / pace

    def window(self, t0_ns: int, pace: float) -> tuple[int, int]:
        """(first, last) stamp, ns, of the joint states that are a throw's started at t0."""
        h = self.step_seconds(pace) * 1e9
        return t0_ns - round(h / 2), t0_ns + round((self.cfg.steps - 1.5) * h)


def throw_points(task: Task, theta) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times (steps,), positions (steps, J + 1), velocities (steps, J + 1)) of the
    trajectory that throws θ: each joint's DMP, then the gripper."""
    cfg = task.cfg
    weights = np.asarray(theta, dtype=float).reshape(len(task.joints), cfg.basis)
    with np.errstate(over='ignore', invalid='ignore'):
        qd, qd_dot = desired_trajectory(weights, np.asarray(task.start, dtype=float), cfg)
    gripper = np.where(np.arange(cfg.steps) > cfg.release_step, OPEN, CLOSED)
    positions = np.column_stack([qd, gripper])
    velocities = np.column_stack([qd_dot, np.zeros(cfg.steps)])
    return np.arange(cfg.steps) * cfg.dt, positions, velocities


def back_points(task: Task, here, seconds: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The trajectory from the angles `here` back to the start in `seconds` (robot time),
    the gripper closed, at rest at both ends."""
    here = np.asarray(here, dtype=float)
    start = np.asarray(task.start, dtype=float)
    positions = np.vstack([np.append(here, CLOSED), np.append(start, CLOSED)])
    return np.array([0.0, seconds]), positions, np.zeros_like(positions)


def effort_of(efforts: np.ndarray, steps: int) -> float:
    """The task's sum over control steps of sum_j u_j^2, from the efforts (M, J) a
    throw's joint states measured: their mean times the steps - 1 control steps."""
    efforts = np.asarray(efforts, dtype=float)
    total = float(np.sum(efforts ** 2))
    return total if len(efforts) == steps - 1 else total * (steps - 1) / len(efforts)


def return_of(cfg: ThrowConfig, effort: float, landing, target=None) -> float:
    """R = -w_u effort - w_x |target - landing|^2 (-inf where it overflows)."""
    tx, ty = cfg.target if target is None else target
    with np.errstate(over='ignore', invalid='ignore'):
        r = -cfg.control_weight * effort - cfg.target_weight * (
            (tx - landing[0]) ** 2 + (ty - landing[1]) ** 2)
    return float(r) if np.isfinite(r) else -np.inf


def limit_problem(task: Task, positions: np.ndarray, limits) -> str:
    """'' when every measured angle (M, J) is within limits [low, high of each joint]
    (empty: none), else which joint left them, where."""
    if not len(limits):
        return ''
    lo, hi = np.asarray(limits[0::2], dtype=float), np.asarray(limits[1::2], dtype=float)
    with np.errstate(invalid='ignore'):
        out = ~((positions >= lo) & (positions <= hi))
    if not out.any():
        return ''
    k, j = np.argwhere(out)[0]
    return (f'the {task.joints[j]} joint left its limits [{lo[j]:g}, {hi[j]:g}] rad at '
            f'joint state {k} of the throw ({positions[k, j]:.4g} rad)')


def numbers_problem(positions: np.ndarray, efforts: np.ndarray | None, landing) -> str:
    """'' when what the robot measured is all numbers, else what is not."""
    if not np.isfinite(positions).all():
        return 'the joint states hold an angle that is not a finite number'
    if efforts is not None and not np.isfinite(efforts).all():
        return 'the joint states hold an effort that is not a finite number'
    if landing is not None and not np.isfinite(landing).all():
        return f'the landing ({landing[0]}, {landing[1]}) is not a point of finite numbers'
    return ''


def coverage_problem(stamps_ns: list[int], window: tuple[int, int], step_ns: float) -> str:
    """'' when a throw's joint states reach from the start of its window to its end
    (within a model step), else what is missing."""
    first, last = window
    if not stamps_ns:
        return 'no joint states came during the throw'
    if stamps_ns[0] > first + 1.5 * step_ns or stamps_ns[-1] < last - step_ns:
        done = (stamps_ns[-1] - first) / (last - first)
        return (f'the joint states stopped during the throw: {len(stamps_ns)} came, the last '
                f'{100 * min(max(done, 0.0), 1.0):.0f} % of the way through it')
    return ''
