"""A grid's outputs: one PNG and CSV per figure, summary.md and summary.csv, runs.json,
and the 5-panel throw of each configuration's best final policy."""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from throw_experiments.grid_stats import check_results, curves, fmt, mean_and_band, summary_rows
from throw_learner.record import json_array, json_number
from throw_sim.engines import engine_for
from throw_sim.model import ThrowConfig, best_return
from msg_utils.plots import pyplot
from throw_sim.render import arm_chain, five_panel_figure


def figure(grid, results, name, spec, out: Path, optimum: float | None = None):
    """One figure of the grid: each configuration's mean curve and band; a line at the
    model's best return where it is known."""
    from matplotlib.ticker import MaxNLocator

    plt = pyplot()
    it = np.arange(1, grid.max_iterations + 1)
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    header, columns = ['iteration'], [it]
    for key in spec['configurations']:
        cfg = grid.configurations[key]
        rows = curves(results, key, grid.max_iterations)
        mean, half, n = mean_and_band(rows)
        # The mean is drawn only where every trial has a value: after a trial
        # diverged, a mean of the survivors would look like recovery.
        shown = np.isfinite(mean) & (mean < 0) & (n == len(rows))
        line, = ax.plot(it[shown], -mean[shown], lw=1.8, label=cfg.label)
        # A t-interval of R̄ that crosses 0 has no image on a log axis of -R̄: its
        # lower edge is then drawn at 5% of the curve.
        lo = np.maximum(-(mean + half), 0.05 * -mean)
        hi = -(mean - half)
        band = shown & np.isfinite(half)
        ax.fill_between(it[band], lo[band], hi[band], color=line.get_color(), alpha=0.2, lw=0)
        ended = [r for r in results if r['configuration'] == key and r['status'] == 'diverged']
        if ended:  # show every trial, and where each one diverged
            for row in rows:
                ok = np.isfinite(row) & (row < 0)
                ax.plot(it[ok], -row[ok], lw=0.7, alpha=0.5, color=line.get_color())
        for r in ended:
            last = [v for v in r['returns'] if math.isfinite(v)]
            if last:
                ax.plot(len(r['returns']), -last[-1], 'x', color=line.get_color(), ms=8, mew=2)
        if ended:
            line.set_label(f'{cfg.label}: {len(ended)}/{len(rows)} diverged (x); '
                           'thin: single trials')
        header += [f'{key}_mean', f'{key}_ci95_low', f'{key}_ci95_high', f'{key}_trials']
        columns += [mean, mean - half, mean + half, n]
    if optimum is not None:
        ax.axhline(-optimum, color='k', ls='--', lw=0.8,
                   label=f'best reachable, −R* = {-optimum:.4g}')
    ax.set_yscale('log')
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel('iteration')
    ax.set_ylabel('−R̄ (average return of the iteration, negated)')
    ax.set_title(f'{spec["title"]}\nmean of {grid.trials} trials, 95% CI (Student t)', fontsize=10)
    ax.grid(alpha=0.3, which='both')
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / f'{name}.png', dpi=100)
    plt.close(fig)
    with open(out / f'{name}.csv', 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(header)
        for values in zip(*columns):
            w.writerow([fmt(float(v), '.10g') if isinstance(v, (float, np.floating)) else int(v)
                        for v in values])


VERDICT = {True: 'PASS', False: 'MISS', None: 'INFO'}

SUMMARY_COLUMNS = ('configuration', 'label', 'trials', 'final_mean', 'final_ci95', 'final_median',
                   'final_q25', 'final_q75', 'final_best', 'converged', 'iterations_to_convergence',
                   'evaluations', 'diverged', 'crashed', 'wall_time_s')


def write_summary(grid, results, rows, out: Path, backend, wall, title_extra='',
                  engine: str = 'hw4'):
    with open(out / 'summary.csv', 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=SUMMARY_COLUMNS, extrasaction='ignore')
        w.writeheader()
        for r in rows:
            w.writerow({k: fmt(v, '.10g') if isinstance(v, float) else v for k, v in r.items()})
    lines = [f'# {grid.name}{title_extra}', '',
             f'{grid.trials} trials per configuration (seeds {grid.seed}..{grid.seed + grid.trials - 1}), '
             f'{grid.num_samples} samples per iteration, at most {grid.max_iterations} iterations; '
             f'engine {engine}, backend {backend}; {len(results)} runs in {wall:.1f} s wall '
             'time.', '',
             'Final R̄ is the average return of the last iteration\'s samples; the 95% CI is '
             'Student t with n − 1 degrees of freedom.', '',
             '| configuration | final R̄ mean ± 95% CI | median | IQR | best | converged (mean iterations) '
             '| evaluations | diverged | crashed | wall time |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        conv = f'{r["converged"]}/{r["trials"]}' + (
            f' ({fmt(r["iterations_to_convergence"], ".1f")})' if r['converged'] else '')
        lines.append(f'| {r["label"]} | {fmt(r["final_mean"])} ± {fmt(r["final_ci95"], ".3g")} | '
                     f'{fmt(r["final_median"])} | {fmt(r["final_q25"])} to {fmt(r["final_q75"])} | '
                     f'{fmt(r["final_best"])} | {conv} | {fmt(r["evaluations"], ".0f")} | '
                     f'{r["diverged"]} | {r["crashed"]} | {r["wall_time_s"]:.2f} s |')
    lines += ['', '## Checks', '']
    lines += [f'- {VERDICT[ok]}: {text}' for text, ok in check_results(grid, rows)]
    text = '\n'.join(lines) + '\n'
    (out / 'summary.md').write_text(text)
    return text


def best_throws(grid, results, out: Path, model: ThrowConfig):
    engine = engine_for(model)
    for key, cfg in grid.configurations.items():
        runs = [r for r in results if r['configuration'] == key and r['returns']
                and math.isfinite(r['returns'][-1]) and np.all(np.isfinite(r['final_mean']))]
        if not runs:
            continue
        best = max(runs, key=lambda r: r['returns'][-1])
        rollout = engine.rollout(np.array(best['final_mean']))
        five_panel_figure(arm_chain(rollout), rollout.ball, model.target,
                          out / f'throw_{key}.png',
                          f'{cfg.label}: best trial (seed {best["seed"]}), final mean policy '
                          f'R = {rollout.reward:.4g}')


def runs_json(results, engine: str = 'hw4') -> str:
    """runs.json: strict JSON, so an overflowed return or mean is null, never NaN; each
    run names the engine it ran on."""
    return json.dumps([{**r, 'engine': engine, 'returns': [json_number(v) for v in r['returns']],
                        'final_mean': json_array(r['final_mean'])} for r in results],
                      indent=1, allow_nan=False) + '\n'


def write_outputs(grid, results, out: Path, backend, wall, figures=True, title_extra='',
                  model: ThrowConfig | None = None):
    model = model or ThrowConfig()
    out.mkdir(parents=True, exist_ok=True)
    (out / 'runs.json').write_text(runs_json(results, model.engine))
    if figures:
        for name, spec in grid.figures.items():
            figure(grid, results, name, spec, out, best_return(model))
        best_throws(grid, results, out, model)
    return write_summary(grid, results, summary_rows(grid, results), out, backend, wall,
                         title_extra, model.engine)
