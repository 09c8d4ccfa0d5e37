"""A grid's outputs (throw_experiments/grid_report.py)."""
import json


def test_runs_json_is_strict_json_even_with_an_overflowed_mean():
    from throw_experiments.grid_report import runs_json

    text = runs_json([{'configuration': 'x', 'returns': [-1.0, float('-inf')],
                       'final_mean': [float('nan'), 1.0, float('inf')]}])
    assert 'NaN' not in text and 'Infinity' not in text
    assert json.loads(text)[0]['final_mean'] == [None, 1.0, None]
