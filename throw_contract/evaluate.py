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

import hashlib

import numpy as np

from msg_utils.arrays import from_float64_array, to_float64_array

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


def request_of(thetas, publish: bool = False):
    """The request of a (B, n) batch."""
    thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
    request = request_type().Request(num_params=thetas.shape[1], publish=publish)
    request.thetas = to_float64_array(thetas.ravel())
    return request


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


def answer_of(rewards, ball_final, fingerprint: str = ''):
    """The successful answer of a batch's returns (B,) and landings (B, 2)."""
    response = request_type().Response(success=True, message=fingerprint)
    response.rewards = to_float64_array(rewards)
    response.ball_final = to_float64_array(np.asarray(ball_final, dtype=float).ravel())
    return response


def answer_problem(response, rows: int) -> str:
    """How a successful answer to `rows` vectors breaks the contract ('' if it keeps it):
    one return per vector, each finite or -inf (an overflow, a diverged rollout), and
    two landing coordinates per vector."""
    rewards = from_float64_array(response.rewards)
    if rewards.size != rows:
        return f'it answered {rewards.size} rewards for {rows} vectors'
    if len(response.ball_final) != 2 * rows:
        return f'it answered {len(response.ball_final)} ball_final entries for {rows} vectors'
    bad = np.isnan(rewards) | (rewards == np.inf)
    if bad.any():
        return f'it answered a reward of {rewards[bad][0]} (only finite values and -inf are returns)'
    return ''


def unpack(response) -> tuple[np.ndarray, np.ndarray]:
    """(rewards (B,), ball_final (B, 2)) of an answer that keeps the contract."""
    return (from_float64_array(response.rewards),
            from_float64_array(response.ball_final).reshape(-1, 2))


def split(rows: int, max_batch: int | None) -> list[tuple[int, int]]:
    """The (start, stop) of each request a batch of `rows` goes out in to a server that
    takes at most max_batch vectors a request (None: any), in order."""
    size = rows if not max_batch else max(1, int(max_batch))
    return [(start, min(rows, start + size)) for start in range(0, rows, size)] or [(0, 0)]


def fingerprint_of(text: str) -> str:
    """A model fingerprint: what identifies a model (its constants, the hash of its
    compiled files) in the form answers carry it."""
    return FINGERPRINT_PREFIX + hashlib.sha256(text.encode()).hexdigest()[:16]
