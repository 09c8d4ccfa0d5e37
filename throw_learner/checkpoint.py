"""A run's checkpoint: everything needed to go on after the learner stopped or died.

One file, `checkpoint.npz` in the run folder, replaced after an iteration (at most
every run.CHECKPOINT_EVERY s, and after the last) by writing a new file beside it and
renaming it over (results.replace_file), so that a learner killed at any moment
leaves the previous checkpoint or this one, never half of one. (There is no
fsync: it would double an EM iteration's time, and it guards against the machine
losing power, not against the learner's death.) It is a
numpy zip (each member CRC-checked, so truncation and corruption are caught) of:
- `meta`: JSON with the format tag, the algorithm, its constructor arguments and
  seed, the run's own facts (the model it ran against), and the algorithm's
  scalar state, including the sampling generator's state;
- one array per array of state (the mean, the covariance, the history...);
- the objects a learner keeps pickled (an evolution strategy's own). Only classes of the
  packages the learner names (its PICKLED_FROM) and the few numpy constructors an array
  or a RandomState needs are let through when it is read, so a foreign file cannot make
  the learner run anything else.
The checkpoint checks only this structure and the settings; the learner checks its own
state (throw_learner/algorithms/state.py): the checkpoint names no learner.
"""
from __future__ import annotations

import inspect
import io
import json
import math
import pickle
import zipfile
from pathlib import Path

import numpy as np

from throw_learner.algorithms import ALGORITHMS, MAX_DIM, EpisodicSearch, make_algorithm
from throw_learner.algorithms.state import state_problem as learner_state_problem
from throw_learner.algorithms.state import whole
from throw_learner.run_folder import replace_file

FILE = 'checkpoint.npz'
FORMAT = 'ball_throw.checkpoint/1'


class CheckpointError(ValueError):
    """A checkpoint that is missing, truncated, corrupt or not one of this package's."""


def save(run_dir, algo: EpisodicSearch, run: dict | None = None) -> Path:
    """Write algo's checkpoint into run_dir (atomically) and return its path. `run`
    is JSON-able context a resume checks against (the model, for one)."""
    return write(run_dir, snapshot(algo, run))


def snapshot(algo: EpisodicSearch, run: dict | None = None, rng: dict | None = None) -> dict:
    """The checkpoint's members of algo as it is now, copied, so that the algorithm may
    go on at once (its next ask() while the file is written): arrays copied, objects
    pickled, the meta as JSON. rng: the generator's state to hold in place of its state
    now (that of the tell, for a learner whose ask() draws and changes nothing else)."""
    arrays, values, lists, objects = {}, {}, {}, []
    state = algo.state()
    if rng is not None:
        state['rng'] = rng
    for name, value in state.items():
        if isinstance(value, np.ndarray):
            arrays[f'a:{name}'] = value.copy()
        elif isinstance(value, list):
            lists[name] = len(value)
            for i, item in enumerate(value):
                arrays[f'l:{name}:{i}'] = np.array(item)
        elif value is None or isinstance(value, (bool, int, float, str, dict)):
            values[name] = value
        else:
            objects.append(name)
            arrays[f'o:{name}'] = np.frombuffer(pickle.dumps(value, protocol=4), dtype=np.uint8)
    meta = {'format': FORMAT, 'algorithm': algo.name, 'seed': algo.seed, 'params': algo.params(),
            'iteration': len(algo.history), 'libraries': algo.provenance(), 'run': run or {},
            'values': values, 'lists': lists, 'objects': objects}
    arrays['meta'] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    return arrays


def write(run_dir, members: dict) -> Path:
    """Replace run_dir's checkpoint file, whole, with snapshot()'s members."""
    content = io.BytesIO()
    np.savez(content, **members)  # zip members written in place cost a file many seeks
    path = Path(run_dir) / FILE
    replace_file(path, lambda f: f.write(content.getbuffer()))
    return path


def read_meta(run_dir) -> dict:
    """The checkpoint's meta (CheckpointError naming the problem if it is not sound)."""
    return _open(Path(run_dir) / FILE)[0]


def load(run_dir) -> tuple[EpisodicSearch, dict]:
    """(the algorithm as it was at the checkpoint, meta) of run_dir's checkpoint. Every
    stored setting and every member is checked for its type, range and shape before
    anything is built from it (CheckpointError naming the first problem)."""
    path = Path(run_dir) / FILE
    meta, members = _open(path)
    problem = settings_problem(meta['params'], meta['algorithm']) or run_problem(meta['run'])
    if problem:
        raise CheckpointError(f'{path}: {problem}')
    try:
        algo = make_algorithm(meta['algorithm'], seed=meta['seed'], **meta['params'])
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f'{path}: its settings do not build an algorithm: {exc}') from None
    if meta['libraries'] != algo.provenance():
        raise CheckpointError(f'{path} was written with {meta["libraries"]}, this learner has '
                              f'{algo.provenance()}: its state cannot be read back the same')
    try:
        state = _state(meta, members, algo)
        problem = learner_state_problem(algo, state, meta['iteration'])
    except (KeyError, ValueError, TypeError, pickle.UnpicklingError, EOFError) as exc:
        raise CheckpointError(f'{path} does not hold a {meta["algorithm"]} state: {exc}') from None
    if problem:
        raise CheckpointError(f'{path} does not hold a {meta["algorithm"]} state: {problem}')
    algo.restore(state)
    return algo, meta


def _state(meta: dict, members: dict, algo: EpisodicSearch) -> dict:
    """The algorithm's state() as stored: scalars in the meta, arrays and lists of arrays
    as members, objects through the safe unpickler (of the learner's PICKLED_FROM)."""
    state = dict(meta['values'])
    for name, count in meta['lists'].items():
        if not whole(count) or not 0 <= count <= len(members):
            raise ValueError(f'list {name} has a length of {count!r}')
        state[name] = [members[f'l:{name}:{i}'] for i in range(count)]
    for name in meta['objects']:
        state[name] = _SafeUnpickler(io.BytesIO(members[f'o:{name}'].tobytes()),
                                     algo.PICKLED_FROM).load()
    for key, value in members.items():
        if key.startswith('a:'):
            state[key[2:]] = value
    return state


# ---- the schema: what each stored setting, run fact and state entry may be

def settings_problem(params: dict, algorithm: str) -> str:
    """Why a checkpoint's algorithm settings cannot be used ('' if they can): each within
    the learner's own bounds for it (the node's parameter table), dim within MAX_DIM."""
    from throw_learner.interface import SETTINGS, setting_name

    for name, value in params.items():
        spec = SETTINGS.get(setting_name(algorithm, name)) or SETTINGS.get(name)
        if name == 'dim':
            if not whole(value) or not 1 <= value <= MAX_DIM:
                return f'its setting dim must be an integer in [1, {MAX_DIM}], got {value!r}'
        elif spec is not None and spec.check(value):
            return f'its setting {spec.check(value)}'
    return ''


def run_problem(run: dict) -> str:
    """Why the run facts a checkpoint keeps cannot be used ('' if they can)."""
    wall = run.get('wall_time_s', 0.0)
    if isinstance(wall, bool) or not isinstance(wall, (int, float)) or not 0 <= wall < math.inf:
        return f'its run time wall_time_s must be a number >= 0, got {wall!r}'
    resumed_at = run.get('resumed_at', [])
    if not isinstance(resumed_at, list) or not all(whole(i) and i >= 0 for i in resumed_at):
        return f'its resumed_at must be a list of iterations, got {resumed_at!r}'
    bags = run.get('bags', [])
    if not isinstance(bags, list) or not all(isinstance(b, str) for b in bags):
        return f'its bags must be a list of bag paths, got {bags!r}'
    if not isinstance(run.get('model_fingerprint'), (str, type(None))):
        return f'its model_fingerprint must be a string or null, got {run.get("model_fingerprint")!r}'
    if not isinstance(run.get('model'), (dict, type(None))):
        return f'its model must be a mapping or null, got {run.get("model")!r}'
    return ''


def _open(path: Path) -> tuple[dict, dict]:
    if not path.is_file():
        raise CheckpointError(f'{path.parent} has no checkpoint ({FILE}): not a run folder, or '
                              'a run that ended before its first iteration')
    try:
        with np.load(path, allow_pickle=False) as npz:
            members = {key: npz[key] for key in npz.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError) as exc:
        raise CheckpointError(f'{path} is truncated or corrupt ({exc.__class__.__name__}: '
                              f'{exc})') from None
    try:
        meta = json.loads(members.pop('meta').tobytes().decode())
    except (KeyError, UnicodeDecodeError, json.JSONDecodeError):
        raise CheckpointError(f'{path} is not a ball_throw checkpoint (no readable meta)') from None
    if not isinstance(meta, dict) or meta.get('format') != FORMAT:
        found = meta.get('format') if isinstance(meta, dict) else None
        raise CheckpointError(f'{path} is not a ball_throw checkpoint of format {FORMAT} '
                              f'(format {found!r})')
    shape = {'algorithm': str, 'seed': int, 'params': dict, 'iteration': int, 'libraries': dict,
             'run': dict, 'values': dict, 'lists': dict, 'objects': list}
    wrong = [k for k, kind in shape.items() if not isinstance(meta.get(k), kind)
             or isinstance(meta.get(k), bool)]
    if not wrong and (meta['iteration'] < 0 or not all(isinstance(o, str) for o in meta['objects'])):
        wrong = ['iteration' if meta['iteration'] < 0 else 'objects']
    if wrong:
        raise CheckpointError(f'{path}: its header lacks or misspells {", ".join(wrong)}')
    if meta['algorithm'] not in ALGORITHMS:
        raise CheckpointError(f'{path} is of an unknown algorithm {meta["algorithm"]!r}')
    return meta, members


def _public_attribute(obj, name):
    """The one getattr a pickled object may use: a RandomState's bound method (randn)."""
    if not isinstance(obj, np.random.RandomState) or name.startswith('_'):
        raise pickle.UnpicklingError(f'refusing getattr({type(obj).__name__}, {name!r})')
    return getattr(obj, name)


class _SafeUnpickler(pickle.Unpickler):
    """Only numpy's array and RandomState constructors and the classes and functions of
    the packages a learner names (`packages`, its PICKLED_FROM)."""

    ALLOWED = {('builtins', 'range'), ('numpy', 'dtype'), ('numpy', 'ndarray'),
               ('numpy._core.multiarray', '_reconstruct'), ('numpy._core.multiarray', 'scalar'),
               ('numpy.linalg', 'eigh'), ('numpy.random._mt19937', 'MT19937'),
               ('numpy.random._pickle', '__bit_generator_ctor'),
               ('numpy.random._pickle', '__randomstate_ctor')}

    def __init__(self, file, packages=()):
        super().__init__(file)
        self.packages = tuple(packages)

    def find_class(self, module, name):
        if (module, name) == ('builtins', 'getattr'):
            return _public_attribute
        if (module, name) in self.ALLOWED:
            return super().find_class(module, name)
        package = module.split('.')[0]
        if package in self.packages:
            found = super().find_class(module, name)
            if inspect.isclass(found) or (inspect.isfunction(found)
                                          and found.__module__.split('.')[0] == package):
                return found
        kept = ', '.join(self.packages) or 'no package'
        raise pickle.UnpicklingError(f'it refers to {module}.{name}, which the learner\'s state '
                                     f'does not (it keeps objects of {kept})')
