"""What other nodes and tools may know of throw_robot: its name, its parameter table,
and how its parameters make the throw's Task. One home for each."""
from __future__ import annotations

import math

from msg_utils.names import NodeNames
from msg_utils.params import ParameterError, ParamSpec
from throw_contract.evaluate import fingerprint_of
from throw_contract.names import EVALUATE, FINGERPRINT, MODEL_PARAMETERS, ROBOT_TOPICS
from throw_robot.throws import Task
from throw_sim.model import MAX_BASIS, MAX_JOINTS, ThrowConfig

NODE = 'throw_robot'
NAMES = NodeNames(NODE, ROBOT_TOPICS, (EVALUATE,))
_DEFAULT = ThrowConfig()

# What defines the throw a row is (a learner compares them across servers, and records
# them with its run): the robot's joints and start, the task's DMP and return.
MODEL_PARAMS = ('joints', 'start', 'gripper_joint', 'basis', 'target', 'release_step', 'dt',
                'steps', 'landing_frame', 'position_limits')

PARAMS = (
    ParamSpec('joints', ['shoulder', 'elbow'], 'The names of the robot\'s joints that theta '
              'drives, in theta\'s order (basis weights a joint), as its controller and its '
              'joint states name them (read only).', read_only=True, nonempty=True),
    ParamSpec('start', [-math.pi, 0.0], 'The start angle of each joint (rad or m): where a '
              'throw starts and each DMP\'s goal (read only).', read_only=True, nonempty=True),
    ParamSpec('gripper_joint', 'gripper', 'The joint of the trajectory that holds the ball: '
              'closed (0) up to release_step, open (1) from release_step + 1 on, so that '
              'the controller releases the ball on time (read only).', read_only=True,
              nonempty=True),
    ParamSpec('basis', _DEFAULT.basis, 'Gaussian basis functions of each joint\'s DMP '
              '(docs/task.md): num_params is joints x basis (read only).', 2, MAX_BASIS,
              read_only=True),
    ParamSpec('target', list(_DEFAULT.target), 'Target (x, y) in metres of landing_frame that '
              'the return measures the landing against (read only).', read_only=True),
    ParamSpec('release_step', _DEFAULT.release_step, 'The gripper opens at step release_step '
              '+ 1 of the trajectory (read only).', 0, 100_000, read_only=True),
    ParamSpec('dt', _DEFAULT.dt, 'Seconds between the trajectory\'s points (its model step; '
              'read only).', 1e-4, 1.0, read_only=True),
    ParamSpec('steps', _DEFAULT.steps, 'Points of a throw\'s trajectory (read only).', 3,
              100_000, read_only=True),
    ParamSpec('landing_frame', 'world', 'The frame the ball tracker\'s landings must be in; a '
              'landing in another is not taken, and its row is answered failed (read only).',
              read_only=True, nonempty=True),
    ParamSpec('position_limits', [], 'Safety limits of the joints\' measured angles, [low, '
              'high of each joint] (empty: none): a throw whose joint states leave them is '
              'answered failed (status 2) with the joint (read only).', read_only=True,
              any_list=True),
    ParamSpec('pace', 1.0, 'How fast the robot runs a trajectory against its time_from_start: '
              '1 for a real arm, a stand-in\'s real_time_factor; the seconds of a throw and the '
              'window of its joint states follow from it.', 0.01, 1000.0),
    ParamSpec('start_delay', 0.05, 'Seconds from sending a trajectory to its start (its '
              'header.stamp), so that the controller has it before it is due.', 0.0, 10.0),
    ParamSpec('return_time', 1.0, 'Robot seconds the trajectory back to the start takes.',
              0.01, 600.0),
    ParamSpec('landing_timeout', 2.0, 'Seconds after a throw\'s last step to wait for its '
              'landing; none by then: the row is answered failed.', 0.01, 600.0),
    ParamSpec('joint_state_timeout', 1.0, 'Seconds after a throw\'s last step to wait for its '
              'joint states to reach it; they stop short: the row is answered failed.', 0.01,
              600.0),
    ParamSpec('ready_timeout', 10.0, 'Seconds to wait for the robot to say it is ready '
              '(latched true on ready) before a throw; not ready by then: the row is answered '
              'failed, the robot sent back to the start, and the next row goes on.', 0.01,
              3600.0),
    ParamSpec('max_batch', 100, 'Most parameter vectors one evaluate request may carry (each '
              'is one throw on the robot).', 1, 100_000),
    ParamSpec('num_params', 2 * _DEFAULT.basis, 'Length of one parameter vector (read only, '
              'kept by the node: joints x basis).', 1, MAX_JOINTS * MAX_BASIS, read_only=True),
    ParamSpec(FINGERPRINT, '', 'The fingerprint of the throw served (read only, kept by the '
              'node): what each answer\'s message carries, over every model parameter.',
              read_only=True),
    ParamSpec(MODEL_PARAMETERS, list(MODEL_PARAMS), 'The parameters that define the throw '
              'served (read only): what a learner compares across servers.', read_only=True),
)


def task_of(values: dict) -> Task:
    """The Task of a full set of parameter values, or ParameterError naming each problem."""
    joints, start = list(values['joints']), [float(v) for v in values['start']]
    out = []
    if len(joints) > MAX_JOINTS or len(set(joints)) != len(joints):
        out.append(f'joints must be at most {MAX_JOINTS} names, each once, got {joints}')
    if len(start) != len(joints):
        out.append(f'start must have one angle a joint ({len(joints)}), got {start}')
    if values['gripper_joint'] in joints:
        out.append(f'gripper_joint {values["gripper_joint"]!r} is one of the joints')
    limits = list(values['position_limits'])
    if limits and (len(limits) != 2 * len(joints) or not all(
            float(lo) < float(hi) for lo, hi in zip(limits[0::2], limits[1::2]))):
        out.append(f'position_limits must be empty or [low, high] of each of the {len(joints)} '
                   f'joints, each low below its high, got {limits}')
    if len(values['target']) != 2:
        out.append(f'target must be [x, y], got {list(values["target"])}')
    if not all(math.isfinite(v) for v in start):
        out.append(f'start must be finite, got {start}')
    cfg = ThrowConfig(target=tuple(float(v) for v in values['target'][:2]),
                      release_step=values['release_step'], dt=values['dt'],
                      steps=values['steps'], basis=values['basis'])
    out += cfg.problems()
    if out:
        raise ParameterError('; '.join(out))
    return Task(cfg, tuple(joints), tuple(start), values['gripper_joint'])


def fingerprint(values: dict) -> str:
    """The fingerprint of a throw: every model parameter's value."""
    return fingerprint_of(repr({k: values[k] for k in MODEL_PARAMS}))
