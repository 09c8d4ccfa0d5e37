"""The statistics of a grid's runs: learning curves with Student-t bands, final
returns, and the findings its config declares (checks)."""
from __future__ import annotations

import math

import numpy as np

from throw_experiments.grid_config import Check, Grid


def curves(results, key, max_iterations):
    """(trials x iterations) of average returns. A run that converged holds its last
    value (its policy stays put); one that diverged or crashed ends (NaN)."""
    rows = []
    for r in results:
        if r['configuration'] != key:
            continue
        row = np.full(max_iterations, np.nan)
        values = np.array(r['returns'], dtype=float)
        row[:len(values)] = values
        if r['status'] in ('converged', 'max_iterations') and len(values):
            row[len(values):] = values[-1]
        row[~np.isfinite(row)] = np.nan
        rows.append(row)
    return np.array(rows)


def mean_and_band(rows):
    """Per iteration: mean over the trials that have a value, and the 95% Student-t
    half-width (n - 1 degrees of freedom; 9 for 10 trials)."""
    from scipy import stats

    n = np.sum(np.isfinite(rows), axis=0)
    filled = np.where(np.isfinite(rows), rows, 0.0)
    with np.errstate(invalid='ignore', divide='ignore'):
        mean = np.where(n > 0, filled.sum(axis=0) / n, np.nan)
        var = np.where(n > 1, np.where(np.isfinite(rows), (rows - mean) ** 2, 0.0).sum(axis=0)
                       / (n - 1), np.nan)
        half = stats.t.ppf(0.975, np.maximum(n - 1, 1)) * np.sqrt(var) / np.sqrt(n)
    return mean, np.where(n >= 2, half, np.nan), n


def final_stats(results, key):
    from scipy import stats

    runs = [r for r in results if r['configuration'] == key]
    finals = np.array([r['returns'][-1] if r['returns'] else np.nan for r in runs], dtype=float)
    ok = np.isfinite(finals)
    n = int(ok.sum())
    f = finals[ok]
    half = float(stats.t.ppf(0.975, n - 1) * f.std(ddof=1) / math.sqrt(n)) if n >= 2 else math.nan
    converged = [r['iterations'] for r in runs if r['status'] == 'converged']
    return {
        'trials': len(runs), 'finite': n,
        'mean': float(f.mean()) if n else math.nan, 'ci95': half,
        'median': float(np.median(f)) if n else math.nan,
        'q25': float(np.percentile(f, 25)) if n else math.nan,
        'q75': float(np.percentile(f, 75)) if n else math.nan,
        'best': float(f.max()) if n else math.nan,
        'converged': len(converged),
        'iterations_to_convergence': float(np.mean(converged)) if converged else math.nan,
        'evaluations': float(np.mean([r['evaluations'] for r in runs])),
        'diverged': sum(r['status'] == 'diverged' for r in runs),
        'crashed': sum(r['status'] == 'crashed' for r in runs),
        'wall_time_s': float(sum(r['wall_time_s'] for r in runs)),
    }


def summary_rows(grid, results):
    rows = []
    for key, cfg in grid.configurations.items():
        s = final_stats(results, key)
        rows.append({'configuration': key, 'label': cfg.label, 'trials': s['trials'],
                     'final_mean': s['mean'], 'final_ci95': s['ci95'], 'final_median': s['median'],
                     'final_q25': s['q25'], 'final_q75': s['q75'], 'final_best': s['best'],
                     'converged': s['converged'],
                     'iterations_to_convergence': s['iterations_to_convergence'],
                     'evaluations': s['evaluations'], 'diverged': s['diverged'],
                     'crashed': s['crashed'], 'wall_time_s': s['wall_time_s'],
                     'diverged_fraction': s['diverged'] / s['trials'] if s['trials'] else math.nan,
                     'converged_fraction': s['converged'] / s['trials'] if s['trials'] else math.nan})
    return rows


def check_results(grid: Grid, rows) -> list[tuple[str, bool | None]]:
    """(text, passed) of each configured check, then the crash count (always checked).
    passed is None for a check with no bounds: a figure reported for scale."""
    by = {r['configuration']: r for r in rows}
    out = []
    for check in grid.checks:
        out.append(evaluate(check, by, rows))
    crashed = sum(r['crashed'] for r in rows)
    out.append((f'crashed runs: {crashed}', crashed == 0))
    return out


class _Fields(dict):
    """Label fields; a name the row does not have stays as written, never a KeyError
    after the whole grid has run."""

    def __missing__(self, key):
        return '{' + key + '}'


def _label(check: Check, row: dict, **extra) -> str:
    fields = _Fields({k: fmt(v) if isinstance(v, float) else v for k, v in row.items()})
    fields['evaluations'] = fmt(row.get('evaluations', math.nan), '.0f')
    fields.update(extra)
    return check.label.format_map(fields)


def evaluate(check: Check, by: dict, rows) -> tuple[str, bool | None]:
    def within(value):
        if check.low is None and check.high is None:
            return None
        return math.isfinite(value) and (check.low is None or value >= check.low) and \
            (check.high is None or value <= check.high)

    if check.increasing:
        values = [by[k][check.stat] for k in check.increasing]
        return (_label(check, {}, values=', '.join(fmt(v) for v in values)),
                all(a < b for a, b in zip(values, values[1:])))
    if check.best:
        row = max(rows, key=lambda r: r[check.stat] if math.isfinite(r[check.stat]) else -math.inf)
    else:
        row = by[check.configuration]
    return _label(check, row, value=fmt(row[check.stat])), within(row[check.stat])


def fmt(x, spec='.4g'):
    return 'n/a' if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)
