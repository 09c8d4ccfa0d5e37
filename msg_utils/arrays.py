"""float64[] message fields and numpy arrays, both ways, without rclpy's per-element
checks."""
from __future__ import annotations

import array

import numpy as np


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
