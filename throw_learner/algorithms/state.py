"""What a learner's checkpointed state may hold, and the check of each kind: a learner
declares its state's entries and their kinds (its STATE) and validates its own state when
it is restored (EpisodicSearch.state_problem, and its own invariants beside); the
checkpoint stores and checks only generic structure (throw_learner/checkpoint.py).

The kinds, each checked against the learner's length of theta (dim):
  vector, spreads   floats of shape (dim,), finite (spreads: positive)
  matrix            floats (dim, dim), finite, symmetric, positive semi-definite
  number, count     a number; a whole number >= 0
  text              a string
  rows, values      finite floats of shape (n, dim); (n,)
  floats            floats of shape (n,), any values (-inf where a rollout failed)
  table             finite floats (n, m)
  counts            whole numbers >= 0, shape (n,)
  row_list, value_list   a list of rows / values
  object            anything the learner pickles (only from its PICKLED_FROM packages)
The distribution of a run that diverged may hold what made it diverge (NaN, inf).
"""
from __future__ import annotations

import numpy as np

KIND_TEXT = {'vector': 'a finite float vector of length {dim}',
             'spreads': 'a vector of {dim} positive floats',
             'matrix': 'a symmetric positive semi-definite {dim} x {dim} matrix',
             'count': 'a whole number >= 0',
             'text': 'a string', 'number': 'a number', 'rows': 'finite float rows of length {dim}',
             'values': 'a finite float vector', 'floats': 'a float vector',
             'table': 'a finite float table', 'counts': 'a vector of whole numbers >= 0',
             'row_list': 'a list of finite float rows of length {dim}',
             'value_list': 'a list of finite float vectors', 'object': 'an object'}

# numpy's PCG64 state: a 128-bit state and increment, and one buffered 32-bit draw.
_BITS128 = 2 ** 128


def whole(x) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_))


def floats(a, ndim: int) -> bool:
    return isinstance(a, np.ndarray) and a.dtype.kind == 'f' and a.ndim == ndim


def _distribution(kind: str, value, dim: int, diverged: bool) -> bool:
    if diverged:
        return floats(value, 2 if kind == 'matrix' else 1) and value.shape == \
            ((dim, dim) if kind == 'matrix' else (dim,))
    if kind in ('vector', 'spreads'):
        ok = floats(value, 1) and value.shape == (dim,) and np.isfinite(value).all()
        return ok and (kind == 'vector' or bool((value > 0).all()))
    ok = floats(value, 2) and value.shape == (dim, dim) and np.isfinite(value).all() \
        and np.allclose(value, value.T, rtol=1e-8, atol=0.0)
    if ok:
        eigen = np.linalg.eigvalsh(value)
        ok = bool(eigen[-1] > 0 and eigen[0] >= -1e-8 * eigen[-1])
    return ok


def _is_kind(kind: str, value, dim: int, diverged: bool) -> bool:
    if kind in ('vector', 'spreads', 'matrix'):
        return _distribution(kind, value, dim, diverged)
    checks = {
        'count': lambda: whole(value) and value >= 0,
        'text': lambda: isinstance(value, str),
        'number': lambda: isinstance(value, (int, float)) and not isinstance(value, bool),
        'rows': lambda: floats(value, 2) and value.shape[1] == dim and np.isfinite(value).all(),
        'values': lambda: floats(value, 1) and np.isfinite(value).all(),
        'floats': lambda: floats(value, 1),
        'table': lambda: floats(value, 2) and np.isfinite(value).all(),
        'counts': lambda: isinstance(value, np.ndarray) and value.dtype.kind in 'iu'
        and value.ndim == 1 and bool((value >= 0).all()),
        'row_list': lambda: isinstance(value, list)
        and not any(kind_problem('rows', v, dim) for v in value),
        'value_list': lambda: isinstance(value, list)
        and not any(kind_problem('values', v, dim) for v in value),
        'object': lambda: True,
    }
    if kind not in checks:
        raise ValueError(f'no such kind of state: {kind}')
    return bool(checks[kind]())


def kind_problem(kind: str, value, dim: int, diverged: bool = False) -> str:
    """Why a state entry is not of its kind ('' if it is)."""
    if _is_kind(kind, value, dim, diverged):
        return ''
    if isinstance(value, np.ndarray):
        shown = f'an array of {value.dtype} and shape {value.shape}'
    elif isinstance(value, list):
        shown = f'a list of {len(value)} ' + ', '.join(sorted({type(v).__name__ for v in value}))
    else:
        shown = ' '.join(repr(value).split())[:60]
    return f'must be {KIND_TEXT[kind].format(dim=dim)}, got {shown}'


def generator_problem(rng) -> str:
    """Why a stored generator state is not a PCG64 state ('' if it is)."""
    try:
        inner = rng['state']
        ok = (rng['bit_generator'] == 'PCG64' and set(rng) == {'bit_generator', 'state',
                                                                 'has_uint32', 'uinteger'}
              and set(inner) == {'state', 'inc'}
              and all(whole(inner[k]) and 0 <= inner[k] < _BITS128 for k in ('state', 'inc'))
              and rng['has_uint32'] in (0, 1) and whole(rng['has_uint32'])
              and whole(rng['uinteger']) and 0 <= rng['uinteger'] < 2 ** 32)
    except (KeyError, TypeError):
        ok = False
    return '' if ok else 'its generator state is not a PCG64 state'


def state_problem(algorithm, state: dict, iterations: int) -> str:
    """Why a stored state is not the learner's ('' if it is): each of its STATE entries
    of its kind, the generator's state, the iteration log of `iterations` rows, then the
    learner's own invariants (its state_problem)."""
    from throw_learner.algorithms.base import HISTORY_COLUMNS

    diverged = isinstance(state.get('diverged_reason'), str) and state['diverged_reason'] != ''
    for name, kind in algorithm.STATE.items():
        if name not in state:
            return f'it lacks {name}'
        problem = kind_problem(kind, state[name], algorithm.dim, diverged)
        if problem:
            return f'{name} {problem}'
    history = state.get('history')
    if not floats(history, 2) or history.shape[1] not in (5, HISTORY_COLUMNS) \
            or len(history) != iterations or \
            not np.isfinite(history[:, :2]).all() or (history[:, :2] < 0).any():
        return f'its history must be {iterations} rows of {HISTORY_COLUMNS} numbers (iteration, ' \
               'evaluations, returns, failures, spread), as its header says'
    return generator_problem(state.get('rng')) or algorithm.state_problem(state)
