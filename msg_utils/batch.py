"""Packing parameter batches into the flat float64[] of EvaluatePolicy, and checking them.

Pure Python and numpy, so the service contract is testable without ROS.
"""
from __future__ import annotations

import array

import numpy as np


class BadRequest(ValueError):
    """A request the simulator refuses; the text goes back in the response's message."""


def to_float64_array(values) -> array.array:
    """A float64[] field value. array.array is what rclpy stores for float64[], and
    filling one from bytes avoids rclpy's per-element checks on lists and ndarrays."""
    out = array.array('d')
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def from_float64_array(values) -> np.ndarray:
    """A float64[] field as a numpy array (a copy, so the message may be reused)."""
    if isinstance(values, array.array):
        return np.frombuffer(values, dtype=np.float64).copy()
    return np.asarray(values, dtype=np.float64)


def parse_batch(thetas, num_params: int, model_params: int, max_batch: int) -> np.ndarray:
    """The (B, model_params) batch of an EvaluatePolicy request, or BadRequest naming the problem."""
    flat = from_float64_array(thetas)
    n = model_params if num_params == 0 else int(num_params)
    if n != model_params:
        raise BadRequest(f'num_params is {num_params}, but the model takes {model_params} '
                         f'parameters per vector (or pass 0)')
    if flat.size == 0:
        raise BadRequest('thetas is empty: send at least one parameter vector')
    if flat.size % n:
        raise BadRequest(f'thetas has {flat.size} entries, not a multiple of num_params={n}')
    batch = flat.size // n
    if batch > max_batch:
        raise BadRequest(f'batch of {batch} vectors is over this simulator\'s max_batch of '
                         f'{max_batch}; split it into several requests')
    bad = ~np.isfinite(flat)
    if bad.any():
        first = int(np.argmax(bad))
        raise BadRequest(f'thetas holds {int(bad.sum())} non-finite entries (NaN or inf); '
                         f'the first is entry {first} (vector {first // n}, parameter {first % n})')
    return flat.reshape(batch, n)
