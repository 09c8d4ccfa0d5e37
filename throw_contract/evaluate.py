"""An EvaluatePolicy request and answer as Python: packing, unpacking, and the checks
each side makes (docs/contract.md states the rules, each with its test).

A request carries B parameter vectors of the server's length, concatenated; an empty
one is a client's probe, which a server refuses at once and quietly: its answer tells
the client that the server's answers reach it (Fast DDS can drop the first answers to
a new client, so a client probes before it sends what must be sent once). A
successful answer carries one return per vector, in order, each finite or -inf, two
landing coordinates per vector, and in `message` the fingerprint of the model that
computed it, or nothing; a refusal carries the reason in `message` and nothing else.
"""
from __future__ import annotations

import array
import hashlib

import numpy as np

from msg_utils.arrays import from_float64_array, to_float64_array
from throw_protocols import OK, STATUS_NAMES, Evaluated

FINGERPRINT_PREFIX = 'model '


class BadRequest(ValueError):
    """A request a server refuses; the text goes back in the answer's message."""


def request_type():
    from ball_throw_interfaces.srv import EvaluatePolicy

    return EvaluatePolicy


def probe():
    """The empty request: a server refuses it, at once and quietly."""
    return request_type().Request()


def is_probe(request) -> bool:
    return len(request.thetas) == 0


def request_of(thetas, publish: bool = False, seeds=None, contexts=None):
    """The request of a (B, n) batch, with its rows' seeds (B,) and contexts (B, k) if
    given."""
    thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
    request = request_type().Request(num_params=thetas.shape[1], publish=publish)
    request.thetas = to_float64_array(thetas.ravel())
    if seeds is not None:
        request.seeds = array.array('Q', np.asarray(seeds, dtype=np.uint64).tobytes())
    if contexts is not None:
        request.contexts = to_float64_array(np.asarray(contexts, dtype=float).ravel())
    return request


def region_problem(region, size: int) -> str:
    """What is wrong with a context region of contexts of `size` numbers ('' if
    nothing): 2 * size finite numbers, the lows then the highs, each low <= its high."""
    region = np.asarray(region, dtype=float).ravel()
    if size < 1:
        return f'a context has at least 1 number, not {size}'
    if region.size != 2 * size:
        return (f'the region of contexts of {size} numbers has {2 * size} entries (the lows, '
                f'then the highs), not {region.size}')
    if not np.isfinite(region).all():
        return 'the region of contexts holds a number that is not finite'
    if not (region[:size] < region[size:]).all():
        return f'each low of the region of contexts must be below its high: {region.tolist()}'
    return ''


def outside(contexts, region) -> np.ndarray:
    """Which of contexts (B, k) lie outside the box region [lows, highs] (NaN is)."""
    contexts = np.atleast_2d(np.asarray(contexts, dtype=float))
    region = np.asarray(region, dtype=float).ravel()
    k = contexts.shape[1]
    with np.errstate(invalid='ignore'):
        return ~((contexts >= region[:k]) & (contexts <= region[k:])).all(axis=1)


def contexts_of(request, rows: int, size: int, region) -> np.ndarray | None:
    """The rows' contexts (B, size) of a request to a server that reads contexts of
    `size` numbers in the box `region` (size 0: it reads none); None: it carries none.
    BadRequest names what is wrong: a count other than rows * size, a number that is
    not finite, a context outside the region."""
    flat = from_float64_array(request.contexts)
    if flat.size == 0:
        return None
    if size == 0:
        raise BadRequest('this server reads no contexts (its context_size is 0): send none')
    if flat.size != rows * size:
        raise BadRequest(f'contexts has {flat.size} entries for {rows} vectors: send '
                         f'{size} per vector (context_size), or none')
    contexts = flat.reshape(rows, size)
    bad = outside(contexts, region)
    if bad.any():
        first = int(np.argmax(bad))
        region = np.asarray(region, dtype=float).ravel()
        raise BadRequest(f'{int(bad.sum())} contexts are outside this server\'s context_region '
                         f'(lows {region[:size].tolist()}, highs {region[size:].tolist()}); '
                         f'the first is vector {first}\'s, {contexts[first].tolist()}')
    return contexts


def seeds_of(request, rows: int) -> np.ndarray | None:
    """The rows' seeds of a request (None: it carries none), or BadRequest."""
    if len(request.seeds) == 0:
        return None
    if len(request.seeds) != rows:
        raise BadRequest(f'seeds has {len(request.seeds)} entries for {rows} vectors: send one '
                         'per vector, or none')
    return np.asarray(request.seeds, dtype=np.uint64)


def rows_of(request, num_params: int, max_batch: int) -> np.ndarray:
    """The (B, num_params) batch of a request to a server of vectors of num_params, or
    BadRequest naming what is wrong. A request's num_params of 0 means the server's."""
    flat = from_float64_array(request.thetas)
    n = num_params if request.num_params == 0 else int(request.num_params)
    if n != num_params:
        raise BadRequest(f'num_params is {request.num_params}, but this server takes '
                         f'{num_params} parameters per vector (or pass 0)')
    if flat.size == 0:
        raise BadRequest('thetas is empty: send at least one parameter vector')
    if flat.size % n:
        raise BadRequest(f'thetas has {flat.size} entries, not a multiple of num_params={n}')
    batch = flat.size // n
    if batch > max_batch:
        raise BadRequest(f'batch of {batch} vectors is over this server\'s max_batch of '
                         f'{max_batch}; split it into several requests')
    bad = ~np.isfinite(flat)
    if bad.any():
        first = int(np.argmax(bad))
        raise BadRequest(f'thetas holds {int(bad.sum())} non-finite entries (NaN or inf); '
                         f'the first is entry {first} (vector {first // n}, parameter {first % n})')
    return flat.reshape(batch, n)


def refusal(message: str):
    return request_type().Response(success=False, message=message)


def answer_of(rewards, ball_final, fingerprint: str = '', status=None, why=None):
    """The successful answer of a batch's returns (B,) and landings (B, 2), and each
    row's status and reason where one did not end well (the fields left empty when
    every row did)."""
    response = request_type().Response(success=True, message=fingerprint)
    response.rewards = to_float64_array(rewards)
    response.ball_final = to_float64_array(np.asarray(ball_final, dtype=float).ravel())
    if status is not None and np.any(np.asarray(status) != OK):
        response.status = array.array('B', np.asarray(status, dtype=np.uint8).tobytes())
        response.failures = [str(w) for w in why]
    return response


def answer_problem(response, rows: int) -> str:
    """How a successful answer to `rows` vectors breaks the contract ('' if it keeps it):
    one return per vector, each finite or -inf (an overflow, a diverged rollout), and
    two landing coordinates per vector, numbers wherever the return is finite."""
    rewards = from_float64_array(response.rewards)
    if rewards.size != rows:
        return f'it answered {rewards.size} rewards for {rows} vectors'
    if len(response.ball_final) != 2 * rows:
        return f'it answered {len(response.ball_final)} ball_final entries for {rows} vectors'
    bad = np.isnan(rewards) | (rewards == np.inf)
    if bad.any():
        return f'it answered a reward of {rewards[bad][0]} (only finite values and -inf are returns)'
    if len(response.status) not in (0, rows) or len(response.failures) != len(response.status):
        return (f'it answered {len(response.status)} status and {len(response.failures)} '
                f'failures entries for {rows} vectors (none, or one each per vector)')
    status = np.asarray(response.status, dtype=int)
    if len(status) and not np.isin(status, list(STATUS_NAMES)).all():
        return f'it answered a status of {status[~np.isin(status, list(STATUS_NAMES))][0]}'
    if len(status) and not (rewards[status != OK] == -np.inf).all():
        return 'it answered a finite return for a vector whose status is not ok'
    ball = from_float64_array(response.ball_final).reshape(-1, 2)
    if np.isnan(ball[np.isfinite(rewards)]).any():
        return 'it answered a NaN ball_final for a vector with a finite return (only a -inf ' \
               'return, a failed or overflowed rollout, has no landing)'
    return ''


def unpack(response) -> Evaluated:
    """(rewards (B,), ball_final (B, 2)), with each row's status, of an answer that keeps
    the contract."""
    return Evaluated(from_float64_array(response.rewards),
                     from_float64_array(response.ball_final).reshape(-1, 2),
                     np.asarray(response.status, dtype=np.uint8), list(response.failures),
                     response.message)


def split(rows: int, max_batch: int | None) -> list[tuple[int, int]]:
    """The (start, stop) of each request a batch of `rows` goes out in to a server that
    takes at most max_batch vectors a request (None: any), in order."""
    size = rows if not max_batch else max(1, int(max_batch))
    return [(start, min(rows, start + size)) for start in range(0, rows, size)] or [(0, 0)]


def fingerprint_of(text: str) -> str:
    """A model fingerprint: what identifies a model (its constants, the hash of its
    compiled files) in the form answers carry it."""
    return FINGERPRINT_PREFIX + hashlib.sha256(text.encode()).hexdigest()[:16]
