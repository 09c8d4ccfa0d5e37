"""trajectory_msgs/JointTrajectory and sensor_msgs/JointState <-> numpy, and stamps in
nanoseconds."""
from __future__ import annotations

import numpy as np


def stamp_ns(stamp) -> int:
    """A builtin_interfaces/Time as nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def set_stamp(stamp, ns: int) -> None:
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)


def trajectory_msg(names, times, positions, velocities, start_ns: int = 0):
    """A JointTrajectory of points at `times` (s from its start, stamped start_ns; 0: at
    once), each with every joint's position and velocity."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory(joint_names=list(names))
    set_stamp(msg.header.stamp, start_ns)
    for t, p, v in zip(times, np.asarray(positions, dtype=float),
                       np.asarray(velocities, dtype=float)):
        sec, nanosec = divmod(round(float(t) * 1e9), 1_000_000_000)
        msg.points.append(JointTrajectoryPoint(positions=p.tolist(), velocities=v.tolist(),
                                               time_from_start=Duration(sec=sec, nanosec=nanosec)))
    return msg


class BadTrajectory(ValueError):
    """A trajectory that cannot be followed; the text says why."""


def trajectory_arrays(msg, names) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(times (n,), positions (n, len(names)), velocities or None) of a JointTrajectory,
    its columns in the order of `names`; BadTrajectory when a name is missing, a point
    lacks positions, the times do not increase or a number is not finite."""
    missing = [n for n in names if n not in msg.joint_names]
    if missing:
        raise BadTrajectory(f'the trajectory has no joint {", ".join(missing)} (it has '
                            f'{", ".join(msg.joint_names) or "none"})')
    if not msg.points:
        raise BadTrajectory('the trajectory has no points')
    columns = [list(msg.joint_names).index(n) for n in names]
    width = len(msg.joint_names)
    if any(len(p.positions) != width for p in msg.points):
        raise BadTrajectory(f'every point needs {width} positions')
    times = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points])
    positions = np.array([p.positions for p in msg.points], dtype=float)[:, columns]
    velocities = None
    if all(len(p.velocities) == width for p in msg.points):
        velocities = np.array([p.velocities for p in msg.points], dtype=float)[:, columns]
    if np.any(np.diff(times) <= 0) or times[0] < 0:
        raise BadTrajectory('the points\' time_from_start must increase from 0 on')
    if not (np.isfinite(positions).all() and (velocities is None or np.isfinite(velocities).all())):
        raise BadTrajectory('the trajectory holds a number that is not finite')
    return times, positions, velocities


def joint_state_msg(names, positions, velocities, efforts, ns: int):
    from sensor_msgs.msg import JointState

    msg = JointState(name=list(names), position=[float(v) for v in positions],
                     velocity=[float(v) for v in velocities],
                     effort=[float(v) for v in efforts])
    set_stamp(msg.header.stamp, ns)
    return msg


def joint_state_arrays(msg, names) -> tuple[np.ndarray, np.ndarray | None] | None:
    """(positions, efforts or None) of the joints `names` in a JointState, or None when it
    does not hold them all."""
    index = {n: i for i, n in enumerate(msg.name)}
    if any(n not in index for n in names) or len(msg.position) != len(msg.name):
        return None
    columns = [index[n] for n in names]
    positions = np.asarray(msg.position, dtype=float)[columns]
    efforts = (np.asarray(msg.effort, dtype=float)[columns]
               if len(msg.effort) == len(msg.name) else None)
    return positions, efforts
