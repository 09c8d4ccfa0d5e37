"""Robot descriptions: what the MuJoCo engine needs to throw with an arm it did not
model, in a small YAML file (docs/robots.md). The packaged ones are this folder's
`<name>.yaml`; `robot` may also be a path to a user's own.

A description names the model file (a path relative to the description, or
`gymnasium:<path in the gymnasium package>` for a model file that package installs),
the joints theta drives in theta's order, the hand (a site or a body) the ball leaves
from, and optionally the start angles, the PD gains, the ball, the floor's height, the
gravity and the default target and context region. Everything else a throw needs (the
DMP, the time steps, the release, the return's weights) is the simulator's.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

FOLDER = Path(__file__).resolve().parent
PACKAGE_ROOT = FOLDER.parent.parent
# The most a description file may hold: one is a few hundred bytes.
MAX_DESCRIPTION_BYTES = 64 << 10
# How a description's model is found in the gymnasium package's files.
GYMNASIUM = 'gymnasium:'
# The homework's rule (the ball at the last step, in the arm's vertical plane), kept by
# the packaged arm; every other arm's ball lands on the floor (z up).
PLANE, FLOOR = 'plane', 'floor'
REQUIRED = ('model', 'joints', 'hand')
OPTIONAL = ('start', 'kp', 'kd', 'ball', 'floor', 'gravity', 'target', 'context_region',
            'substeps', 'integrator', 'rule')
# MuJoCo's integrators a description may choose (its model's own if it names none)
INTEGRATORS = ('euler', 'implicit', 'implicitfast', 'rk4')
BALL_KEYS = ('radius', 'mass')


class RobotError(ValueError):
    """A description that cannot be used, with what is wrong."""


@dataclass(frozen=True)
class Robot:
    """One robot: its model file and what the engine adds to it. Empty or None fields
    take the model's own (start: its keyframe `home`, else qpos0; floor: its lowest
    plane, else z = 0; gravity: the model's) or the simulator's (gains, target, region,
    substeps)."""

    name: str
    model_file: str
    joints: tuple[str, ...]
    hand: str
    start: tuple[float, ...] = ()
    kp: tuple[float, ...] = ()
    kd: tuple[float, ...] = ()
    ball_radius: float = 0.02
    ball_mass: float = 0.05
    floor: float | None = None
    gravity: float | None = None
    target: tuple[float, ...] = ()
    context_region: tuple[float, ...] = ()
    substeps: int | None = None
    integrator: str = ''
    rule: str = FLOOR
    description: str = field(default='', compare=False)

    @property
    def facts(self) -> dict:
        """What identifies the robot's throw, as JSON-able values (the fingerprint's)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()
                if k != 'description'}


def packaged() -> list[str]:
    """The names of the packaged descriptions."""
    return sorted(p.stem for p in FOLDER.glob('*.yaml'))


def description_path(robot: str) -> Path:
    """The file of a packaged description's name, or the path given."""
    if robot in packaged():
        return FOLDER / f'{robot}.yaml'
    if '/' not in robot and not robot.endswith(('.yaml', '.yml')):
        raise RobotError(f'robot {robot!r} is neither a packaged robot ({", ".join(packaged())}) '
                         'nor a path to a description file (.yaml)')
    return Path(robot)


def model_path(name: str, folder: Path) -> Path:
    """The model file a description names: in the gymnasium package, or relative to the
    description's folder (the packaged arm's relative to the package root)."""
    if name.startswith(GYMNASIUM):
        try:
            import gymnasium
        except ImportError:
            raise RobotError(f'the model {name} is a file of the gymnasium package, which is '
                             'not installed (pip install gymnasium)') from None
        return Path(gymnasium.__file__).resolve().parent / name[len(GYMNASIUM):]
    path = Path(name)
    if path.is_absolute():
        return path
    return PACKAGE_ROOT / path if folder == FOLDER else folder / path


def load(robot: str) -> Robot:
    """The description `robot` names (a packaged name or a path), checked for its keys and
    their types; RobotError naming what is wrong. The model itself is checked when the
    engine builds it."""
    import yaml

    from throw_sim.mujoco_engine import MujocoError, read_regular_file

    path = description_path(robot)
    try:
        text = read_regular_file(path, 'the robot description')
        if len(text) > MAX_DESCRIPTION_BYTES:
            raise RobotError(f'{path}: {len(text)} bytes, over the '
                             f'{MAX_DESCRIPTION_BYTES >> 10} KiB a description may hold')
        raw = yaml.safe_load(text.decode('utf-8'))
    except MujocoError as exc:
        raise RobotError(str(exc)) from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise RobotError(f'{path} is not YAML: {" ".join(str(exc).split())}') from None
    return robot_of(raw, path, robot)


def _numbers(where: str, key: str, value, length: int | None = None) -> tuple[float, ...]:
    values = value if isinstance(value, (list, tuple)) else [value]
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
               for v in values) or (length is not None and len(values) != length):
        wanted = f'{length} finite numbers' if length is not None else 'finite numbers'
        raise RobotError(f'{where}: {key} must be {wanted}, got {value!r}')
    return tuple(float(v) for v in values)


def robot_of(raw, path: Path, name: str) -> Robot:
    """A Robot of a description's parsed YAML (a mapping), or RobotError."""
    where = str(path)
    if not isinstance(raw, dict):
        raise RobotError(f'{where}: a description is a mapping of {", ".join(REQUIRED)} and '
                         f'optionally {", ".join(OPTIONAL)}')
    unknown = sorted(set(raw) - set(REQUIRED) - set(OPTIONAL), key=str)
    missing = [k for k in REQUIRED if k not in raw]
    if unknown or missing:
        raise RobotError(f'{where}: ' + '; '.join(
            ([f'unknown keys {", ".join(map(str, unknown))}'] if unknown else [])
            + ([f'missing keys {", ".join(missing)}'] if missing else []))
            + f' (a description takes {", ".join(REQUIRED + OPTIONAL)})')
    joints = raw['joints']
    if not isinstance(joints, list) or not joints or \
            not all(isinstance(j, str) and j for j in joints) or len(set(joints)) != len(joints):
        raise RobotError(f'{where}: joints must be a list of distinct joint names, got {joints!r}')
    for key in ('model', 'hand'):
        if not isinstance(raw[key], str) or not raw[key]:
            raise RobotError(f'{where}: {key} must be a name, got {raw[key]!r}')
    fields = _optional(raw, where, len(joints))
    return Robot(name=name, model_file=str(model_path(raw['model'], path.resolve().parent)),
                 joints=tuple(joints), hand=raw['hand'], description=where, **fields)


def _optional(raw: dict, where: str, count: int) -> dict:
    """The Robot fields of a description's optional keys (`count` joints), checked."""
    ball = raw.get('ball') or {}
    if not isinstance(ball, dict) or set(ball) - set(BALL_KEYS):
        raise RobotError(f'{where}: ball must be a mapping of {" and ".join(BALL_KEYS)}, '
                         f'got {ball!r}')
    values = {k: _numbers(where, f'ball {k}', ball[k], 1)[0] for k in BALL_KEYS if k in ball}
    if any(v <= 0 for v in values.values()):
        raise RobotError(f'{where}: the ball\'s radius and mass must be positive, got {ball!r}')
    fields = {'ball_radius': values.get('radius', Robot.ball_radius),
              'ball_mass': values.get('mass', Robot.ball_mass),
              'start': _numbers(where, 'start', raw['start'], count) if raw.get('start') else ()}
    for key in ('kp', 'kd'):
        if key in raw:
            gains = _numbers(where, key, raw[key])
            if len(gains) not in (1, count) or min(gains) < 0:
                raise RobotError(f'{where}: {key} must be one gain >= 0 or one a joint '
                                 f'({count}), got {raw[key]!r}')
            fields[key] = gains
    for key in ('floor', 'gravity'):
        if raw.get(key) is not None:
            fields[key] = _numbers(where, key, raw[key], 1)[0]
    if 'target' in raw:
        fields['target'] = _numbers(where, 'target', raw['target'], 2)
    if 'context_region' in raw:
        fields['context_region'] = _numbers(where, 'context_region', raw['context_region'], 4)
    if 'substeps' in raw:
        substeps = raw['substeps']
        if isinstance(substeps, bool) or not isinstance(substeps, int) or not 1 <= substeps <= 1000:
            raise RobotError(f'{where}: substeps must be a whole number from 1 to 1000, '
                             f'got {substeps!r}')
        fields['substeps'] = substeps
    if 'integrator' in raw:
        if raw['integrator'] not in INTEGRATORS:
            raise RobotError(f'{where}: integrator must be one of {", ".join(INTEGRATORS)}, '
                             f'got {raw["integrator"]!r}')
        fields['integrator'] = raw['integrator']
    rule = raw.get('rule', FLOOR)
    if rule not in (PLANE, FLOOR):
        raise RobotError(f'{where}: rule must be {FLOOR} (the ball lands on the floor, z up) '
                         f'or {PLANE} (the homework arm\'s), got {rule!r}')
    fields['rule'] = rule
    return fields

