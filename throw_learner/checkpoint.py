"""A run's checkpoint: everything needed to go on after the learner stopped or died.

One file, `checkpoint.npz` in the run folder, replaced after every iteration by
write, flush and rename, so that a learner killed at any moment leaves the
previous iteration's checkpoint or this one, never half of one. (There is no
fsync: it would double an EM iteration's time, and it guards against the machine
losing power, not against the learner's death.) It is a
numpy zip (each member CRC-checked, so truncation and corruption are caught) of:
- `meta`: JSON with the format tag, the algorithm, its constructor arguments and
  seed, the run's own facts (the model it ran against), and the algorithm's
  scalar state, including the sampling generator's state;
- one array per array of state (the mean, the covariance, the history...);
- for CMA-ES, the pickled `cma` object. Only classes of the cma package and the
  few numpy constructors an array or a RandomState needs are let through when it
  is read, so a foreign file cannot make the learner run anything else.
"""
from __future__ import annotations

import inspect
import io
import json
import os
import pickle
import zipfile
from pathlib import Path

import numpy as np

from throw_learner.algorithms import ALGORITHMS, EpisodicSearch, make_algorithm

FILE = 'checkpoint.npz'
FORMAT = 'ball_throw.checkpoint/1'


class CheckpointError(ValueError):
    """A checkpoint that is missing, truncated, corrupt or not one of this package's."""


def save(run_dir, algo: EpisodicSearch, run: dict | None = None) -> Path:
    """Write algo's checkpoint into run_dir (atomically) and return its path. `run`
    is JSON-able context a resume checks against (the model, for one)."""
    arrays, values, lists, objects = {}, {}, {}, []
    for name, value in algo.state().items():
        if isinstance(value, np.ndarray):
            arrays[f'a:{name}'] = value
        elif isinstance(value, list):
            lists[name] = len(value)
            for i, item in enumerate(value):
                arrays[f'l:{name}:{i}'] = np.asarray(item)
        elif value is None or isinstance(value, (bool, int, float, str, dict)):
            values[name] = value
        else:
            objects.append(name)
            arrays[f'o:{name}'] = np.frombuffer(pickle.dumps(value, protocol=4), dtype=np.uint8)
    meta = {'format': FORMAT, 'algorithm': algo.name, 'seed': algo.seed, 'params': algo.params(),
            'iteration': len(algo.history), 'libraries': algo.provenance(), 'run': run or {},
            'values': values, 'lists': lists, 'objects': objects}
    arrays['meta'] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    content = io.BytesIO()
    np.savez(content, **arrays)  # zip members written in place cost a file many seeks
    path = Path(run_dir) / FILE
    part = path.with_name(f'.{FILE}.part')
    with open(part, 'wb') as f:
        f.write(content.getbuffer())
        f.flush()
    os.replace(part, path)
    return path


def read_meta(run_dir) -> dict:
    """The checkpoint's meta (CheckpointError naming the problem if it is not sound)."""
    return _open(Path(run_dir) / FILE)[0]


def load(run_dir) -> tuple[EpisodicSearch, dict]:
    """(the algorithm as it was at the checkpoint, meta) of run_dir's checkpoint."""
    path = Path(run_dir) / FILE
    meta, members = _open(path)
    try:
        algo = make_algorithm(meta['algorithm'], seed=meta['seed'], **meta['params'])
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f'{path}: its settings do not build an algorithm: {exc}') from None
    if meta['libraries'] != algo.provenance():
        raise CheckpointError(f'{path} was written with {meta["libraries"]}, this learner has '
                              f'{algo.provenance()}: its state cannot be read back the same')
    state = dict(meta['values'])
    try:
        for name in meta['lists']:
            state[name] = [members[f'l:{name}:{i}'] for i in range(int(meta['lists'][name]))]
        for name in meta['objects']:
            state[name] = _SafeUnpickler(io.BytesIO(members[f'o:{name}'].tobytes())).load()
        for key, value in members.items():
            if key.startswith('a:'):
                state[key[2:]] = value
        algo.restore(state)
    except (KeyError, ValueError, TypeError, pickle.UnpicklingError, EOFError) as exc:
        raise CheckpointError(f'{path} does not hold a {meta["algorithm"]} state: {exc}') from None
    if len(algo.history) != meta['iteration']:
        raise CheckpointError(f'{path}: its history has {len(algo.history)} iterations, its '
                              f'header says {meta["iteration"]}')
    return algo, meta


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
    wrong = [k for k, kind in shape.items() if not isinstance(meta.get(k), kind)]
    if wrong:
        raise CheckpointError(f'{path}: its header lacks or misspells {", ".join(wrong)}')
    if meta['algorithm'] not in ALGORITHMS:
        raise CheckpointError(f'{path} is of an unknown algorithm {meta["algorithm"]!r}')
    return meta, members


def _public_attribute(obj, name):
    """The one getattr a cma pickle needs: a RandomState's bound randn."""
    if not isinstance(obj, np.random.RandomState) or name.startswith('_'):
        raise pickle.UnpicklingError(f'refusing getattr({type(obj).__name__}, {name!r})')
    return getattr(obj, name)


class _SafeUnpickler(pickle.Unpickler):
    ALLOWED = {('builtins', 'range'), ('numpy', 'dtype'), ('numpy', 'ndarray'),
               ('numpy._core.multiarray', '_reconstruct'), ('numpy._core.multiarray', 'scalar'),
               ('numpy.linalg', 'eigh'), ('numpy.random._mt19937', 'MT19937'),
               ('numpy.random._pickle', '__bit_generator_ctor'),
               ('numpy.random._pickle', '__randomstate_ctor')}

    def find_class(self, module, name):
        if (module, name) == ('builtins', 'getattr'):
            return _public_attribute
        if (module, name) in self.ALLOWED:
            return super().find_class(module, name)
        if module == 'cma' or module.startswith('cma.'):
            found = super().find_class(module, name)
            if inspect.isclass(found) or (inspect.isfunction(found)
                                          and found.__module__.startswith('cma')):
                return found
        raise pickle.UnpicklingError(f'it refers to {module}.{name}, which a cma state does not')
