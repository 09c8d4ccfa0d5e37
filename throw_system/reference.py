"""docs/nodes.md, made from the nodes' own tables and the interface files, so that it
cannot drift from them (a test compares the committed file with what this makes).

    python -m throw_system.reference docs/nodes.md
"""
from __future__ import annotations

import sys
from pathlib import Path

from msg_utils.schemas import share_dir
from throw_bag import record_node
from throw_contract import names
from throw_learner import interface as learner
from throw_learner import learner_node, policy_node
from throw_robot import interface as robot
from throw_robot import node as robot_node
from throw_sim import interface as sim
from throw_sim import sim_node
from throw_viz import viz_node

INTERFACES = ('srv/EvaluatePolicy.srv', 'srv/ThrowAt.srv', 'msg/LearningProgress.msg',
              'action/Learn.action')


def cell(text: str) -> str:
    return str(text).replace('|', '\\|').replace('\n', ' ')


def parameter_table(specs) -> list[str]:
    rows = ['| parameter | type | default | range | what |', '|---|---|---|---|---|']
    for spec in specs:
        kind = type(spec.default).__name__
        bounds = (f'{spec.low:g} … {spec.high:g}' if spec.low is not None else
                  ', '.join(spec.choices) if spec.choices else '')
        if spec.read_only:
            bounds += ' (read only)'
        rows.append(f'| `{spec.name}` | {kind} | `{spec.default!r}` | {cell(bounds)} | '
                    f'{cell(spec.description)} |')
    return rows


def topics_of(names, namespace='/') -> list[str]:
    rows = [f'- `{name}` ({t.type}): published' for name, t in
            names.resolved_topics(namespace).items()]
    rows += [f'- `{names.resolved_service(s, namespace)}`: service' for s in names.services]
    return rows


def summary(module) -> str:
    return ' '.join((module.__doc__ or '').strip().split('\n\n')[0].split())


# the robot interface's topics, in the root namespace
TRAJECTORY, STATES, LANDING, READY = (t.resolved(robot.NODE) for t in (
    names.JOINT_TRAJECTORY, names.JOINT_STATES, names.BALL_LANDING, names.READY))


def nodes_markdown() -> str:
    lines = ['# The nodes: parameters, topics, services and interfaces', '',
             'Made by `make docs` from the nodes\' parameter tables and the interface files '
             '(`python -m throw_system.reference docs/nodes.md`); `test/throw_system/'
             'test_reference.py` fails when this file and they disagree. Every node also '
             'prints its table with `--help`.', '']
    nodes = (
        ('throw_sim', sim_node, sim.PARAMS,
         topics_of(sim.NAMES)
         + [f'- with `interface:=robot`: no service; subscribes to `{TRAJECTORY}`, publishes '
            f'`{STATES}` at every step, `{LANDING}` and `{READY}` (latched)']),
        ('throw_robot', robot_node, robot.PARAMS,
         [f'- `{robot.NAMES.resolved_service(robot.NAMES.services[0])}`: service',
          f'- `{TRAJECTORY}` ({names.JOINT_TRAJECTORY.type}): published, a throw and the way back',
          f'- subscribes to `{STATES}` ({names.JOINT_STATES.type}), `{LANDING}` '
          f'({names.BALL_LANDING.type}) and `{READY}` ({names.READY.type}, latched)']),
        ('throw_learner', learner_node, learner.PARAMS,
         topics_of(learner.NAMES) + [f'- `{learner.NAMES.resolved_service(learner.LEARN)}` '
                                     f'({learner.LEARN_TYPE}): action, with `serve:=true`']),
        ('throw_policy', policy_node, policy_node.PARAMS,
         topics_of(learner.POLICY_NAMES)),
        ('throw_record', record_node, record_node.PARAMS,
         topics_of(record_node.NAMES)
         + ['- subscribes to `topics` (or every topic), writes the bag']),
        ('throw_viz', viz_node, viz_node.PARAMS,
         topics_of(viz_node.NAMES) + ['- a Foxglove WebSocket server on `host`:`port`']),
    )
    for name, module, specs, endpoints in nodes:
        lines += [f'## `{name}`', '', summary(module), '', *endpoints, '',
                  *parameter_table(specs), '']
    lines += ['## Interfaces (package `ball_throw_interfaces`)', '']
    root = share_dir('ball_throw_interfaces')
    for path in INTERFACES:
        lines += [f'### `{path}`', '', '```', (root / path).read_text().rstrip('\n'), '```', '']
    return '\n'.join(lines)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1 or argv[0] in ('-h', '--help'):
        print('usage: python -m throw_system.reference FILE  (writes docs/nodes.md there)')
        return 0 if argv and argv[0] in ('-h', '--help') else 2
    Path(argv[0]).write_text(nodes_markdown())
    return 0


if __name__ == '__main__':
    sys.exit(main())
