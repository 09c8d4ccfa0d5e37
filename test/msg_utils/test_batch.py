"""The EvaluatePolicy request contract, checked without ROS."""
import array

import numpy as np
import pytest

from msg_utils.batch import BadRequest, from_float64_array, parse_batch, to_float64_array


def test_round_trip_is_bit_exact():
    x = np.random.default_rng(0).normal(size=30) * 1e6
    a = to_float64_array(x)
    assert isinstance(a, array.array) and a.typecode == 'd'
    assert np.array_equal(from_float64_array(a), x)


def test_parse_good_batch_and_default_num_params():
    flat = np.arange(30, dtype=float)
    assert parse_batch(flat, 0, 10, 100).shape == (3, 10)
    assert parse_batch(flat, 10, 10, 100).shape == (3, 10)


@pytest.mark.parametrize('thetas, num_params, max_batch, words', [
    ([], 0, 10, 'empty'),
    ([1.0] * 15, 0, 10, 'multiple'),
    ([1.0] * 12, 6, 10, 'num_params is 6'),
    ([1.0] * 9 + [float('nan')], 0, 10, 'non-finite'),
    ([float('inf')] + [1.0] * 9, 0, 10, 'non-finite'),
    ([1.0] * 30, 0, 2, 'max_batch'),
])
def test_bad_batches_name_the_problem(thetas, num_params, max_batch, words):
    with pytest.raises(BadRequest, match=words):
        parse_batch(to_float64_array(thetas), num_params, 10, max_batch)
