"""A grid's statistics and checks (throw_experiments/grid_stats.py)."""
import json

import pytest

from throw_experiments.grid import run_grid
from throw_experiments.grid_config import load_grid
from support import TINY, write_config


def test_checks_are_declared_in_the_config_and_can_fail(tmp_path):
    from throw_experiments.grid_stats import check_results, summary_rows

    data = json.loads(json.dumps(TINY))
    data['checks'] = [{'label': 'em median {value}', 'configuration': 'em',
                       'stat': 'final_median', 'min': 0.0},
                      {'label': 'pg diverges', 'configuration': 'pg_none',
                       'stat': 'diverged_fraction', 'min': 0.5},
                      {'label': 'order {values}', 'increasing': ['em', 'more'],
                       'stat': 'final_median'}]
    grid = load_grid(write_config(tmp_path, data))
    results = run_grid(grid, jobs=1, progress=False)
    verdicts = check_results(grid, summary_rows(grid, results))
    assert verdicts[0][0].startswith('em median -') and verdicts[0][1] is False
    assert verdicts[-1] == ('crashed runs: 0', True)


def test_curves_hold_a_converged_run_and_end_a_diverged_one():
    from scipy import stats

    from throw_experiments.grid_stats import curves, mean_and_band

    results = [{'configuration': 'a', 'returns': [-4.0, -2.0], 'status': 'converged'},
               {'configuration': 'a', 'returns': [-6.0, float('-inf')], 'status': 'diverged'},
               {'configuration': 'a', 'returns': [-5.0, -3.0, -1.0], 'status': 'max_iterations'},
               {'configuration': 'b', 'returns': [-1.0], 'status': 'converged'}]
    rows = curves(results, 'a', 3)
    assert rows.tolist()[0] == [-4.0, -2.0, -2.0] and rows[1, 0] == -6.0
    assert all(v != v for v in rows[1, 1:])  # NaN after divergence
    mean, half, n = mean_and_band(rows)
    assert n.tolist() == [3, 2, 2] and mean[0] == pytest.approx(-5.0)
    assert half[0] == pytest.approx(stats.t.ppf(0.975, 2) * 1.0 / 3 ** 0.5)
