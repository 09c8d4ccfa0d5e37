"""float64[] fields and numpy arrays (msg_utils/arrays.py)."""
import array

import numpy as np

from msg_utils.arrays import from_float64_array, to_float64_array


def test_round_trip_is_bit_exact():
    x = np.random.default_rng(0).normal(size=30) * 1e6
    a = to_float64_array(x)
    assert isinstance(a, array.array) and a.typecode == 'd'
    assert np.array_equal(from_float64_array(a), x)
