"""A run folder's record (throw_learner/results.py)."""
import numpy as np

from throw_learner.results import json_number


def test_json_number():
    assert json_number(-np.inf) is None and json_number(np.nan) is None
    assert json_number(np.float64(-2.5)) == -2.5
