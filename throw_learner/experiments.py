"""`throw_experiments`: the homework's grid of algorithms x trials, its figures and tables.

    throw_experiments config/hw4.yaml                 # in-process, all cores
    throw_experiments config/hw4.yaml --backend ros   # through a running throw_sim
    throw_experiments config/hw4.yaml --sweep 100     # every configuration on 100 seeds

Writes results/experiments/<name>/: one PNG and CSV per figure, summary.md and
summary.csv, the 5-panel throw of each configuration's best final policy, and
runs.json with every trial's numbers.
"""
from __future__ import annotations

import throw_learner.single_thread_blas  # noqa: F401  (before numpy)

import argparse  # noqa: E402
import csv  # noqa: E402
import inspect  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import yaml  # noqa: E402

from throw_learner.algorithms import ALGORITHMS, run  # noqa: E402
from throw_learner.results import status_of  # noqa: E402


class ConfigError(ValueError):
    """A config file that cannot be run; the text says where and why."""


@dataclass(frozen=True)
class Configuration:
    key: str
    label: str
    algorithm: str
    params: dict
    tolerance: float = 0.0


@dataclass
class Grid:
    name: str
    trials: int
    seed: int
    num_samples: int
    max_iterations: int
    configurations: dict
    figures: dict = field(default_factory=dict)

    def build(self, cfg: Configuration, seed: int):
        return ALGORITHMS[cfg.algorithm](
            dim=10, num_samples=self.num_samples, max_iterations=self.max_iterations,
            tolerance=cfg.tolerance, seed=seed, **cfg.params)


def load_grid(path) -> Grid:
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ConfigError(f'{path}: cannot read ({exc.strerror})') from None
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path}: not valid YAML ({str(exc).splitlines()[0]})') from None
    if not isinstance(raw, dict):
        raise ConfigError(f'{path}: expected a mapping at the top level')

    def need(key, kind, low=None, default=None):
        value = raw.get(key, default)
        if value is None or isinstance(value, bool) or not isinstance(value, kind):
            noun = {int: 'an integer', str: 'a string'}[kind]
            raise ConfigError(f'{path}: `{key}` must be {noun}, got {value!r}')
        if low is not None and value < low:
            raise ConfigError(f'{path}: `{key}` must be at least {low}, got {value}')
        return value

    grid = Grid(name=str(need('name', str)), trials=need('trials', int, 2),
                seed=need('seed', int, 0, 0), num_samples=need('num_samples', int, 2, 25),
                max_iterations=need('max_iterations', int, 1, 100), configurations={})
    if not grid.name.strip() or '/' in grid.name:
        raise ConfigError(f'{path}: `name` must be a plain folder name, got {grid.name!r}')
    configs = raw.get('configurations')
    if not isinstance(configs, dict) or not configs:
        raise ConfigError(f'{path}: `configurations` must map names to configurations')
    for key, c in configs.items():
        where = f'{path}: configuration {key!r}'
        if not isinstance(c, dict):
            raise ConfigError(f'{where}: expected a mapping')
        unknown = set(c) - {'label', 'algorithm', 'params', 'tolerance'}
        if unknown:
            raise ConfigError(f'{where}: unknown key(s) {", ".join(sorted(unknown))}')
        algorithm = c.get('algorithm')
        if algorithm not in ALGORITHMS:
            raise ConfigError(f'{where}: algorithm {algorithm!r} is not one of '
                              f'{", ".join(sorted(ALGORITHMS))}')
        params = c.get('params') or {}
        if not isinstance(params, dict):
            raise ConfigError(f'{where}: `params` must be a mapping')
        accepted = set(inspect.signature(ALGORITHMS[algorithm].__init__).parameters) - \
            {'self', 'dim', 'kw'}
        bad = set(params) - accepted
        if bad:
            raise ConfigError(f'{where}: {algorithm} takes no parameter(s) '
                              f'{", ".join(sorted(bad))} (it takes: {", ".join(sorted(accepted))})')
        tolerance = c.get('tolerance', 0.0)
        if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or tolerance < 0:
            raise ConfigError(f'{where}: `tolerance` must be a number >= 0, got {tolerance!r}')
        cfg = Configuration(key=str(key), label=str(c.get('label', key)), algorithm=algorithm,
                            params=dict(params), tolerance=float(tolerance))
        try:
            grid.build(cfg, 0)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f'{where}: {exc}') from None
        grid.configurations[cfg.key] = cfg
    figures = raw.get('figures') or {}
    if not isinstance(figures, dict):
        raise ConfigError(f'{path}: `figures` must map names to figures')
    for fig, spec in figures.items():
        keys = (spec or {}).get('configurations') if isinstance(spec, dict) else None
        if not isinstance(keys, list) or not keys:
            raise ConfigError(f'{path}: figure {fig!r} needs a list of configurations')
        missing = [k for k in keys if k not in grid.configurations]
        if missing:
            raise ConfigError(f'{path}: figure {fig!r} names unknown configuration(s) '
                              f'{", ".join(map(str, missing))}')
        grid.figures[str(fig)] = {'title': str(spec.get('title', fig)), 'configurations': keys}
    return grid


# ------------------------------------------------------------------ running

_EVALUATOR = None


def in_process_evaluator():
    global _EVALUATOR
    if _EVALUATOR is None:
        from throw_sim.model import BatchEvaluator

        _EVALUATOR = BatchEvaluator()
    return _EVALUATOR


def run_trial(grid: Grid, key: str, trial: int, evaluator=None) -> dict:
    """One trial; an exception is recorded, not raised, so a sweep can count crashes."""
    cfg = grid.configurations[key]
    seed = grid.seed + trial
    evaluator = evaluator or in_process_evaluator()
    start = time.perf_counter()
    algo = grid.build(cfg, seed)
    try:
        stop = run(algo, evaluator)
        error = ''
    except Exception as exc:  # noqa: BLE001 - a crash is a result of the sweep
        stop, error = {}, f'{type(exc).__name__}: {exc}'
    returns = [h.mean_return for h in algo.history]
    return {'configuration': key, 'trial': trial, 'seed': seed, 'returns': returns,
            'status': 'crashed' if error else status_of(stop),
            'error': error, 'iterations': len(returns), 'evaluations': algo.evaluations,
            'final_mean': algo.mean.tolist(), 'wall_time_s': time.perf_counter() - start}


def _run_task(args):
    grid, key, trial = args
    return run_trial(grid, key, trial)


def run_grid(grid: Grid, backend: str = 'in-process', jobs: int = 1, service=None,
             progress=True) -> list[dict]:
    from tqdm import tqdm

    tasks = [(grid, key, t) for key in grid.configurations for t in range(grid.trials)]
    bar = tqdm(total=len(tasks), desc=f'{grid.name} ({backend})', unit='run',
               disable=not progress, file=sys.stderr, dynamic_ncols=True)
    results = []
    try:
        if backend == 'ros':
            with ros_evaluator(service) as evaluator:
                for task in tasks:
                    results.append(run_trial(*task, evaluator=evaluator))
                    bar.update()
        elif jobs > 1:
            with ProcessPoolExecutor(max_workers=jobs) as pool:
                for result in pool.map(_run_task, tasks, chunksize=1):
                    results.append(result)
                    bar.update()
        else:
            for task in tasks:
                results.append(_run_task(task))
                bar.update()
    finally:
        bar.close()
    return results


class ros_evaluator:
    """A RosEvaluator on its own node, for the duration of a grid."""

    def __init__(self, service):
        self.service = service

    def __enter__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from throw_learner.ros_evaluator import RosEvaluator

        rclpy.init()
        self.node = rclpy.create_node('throw_experiments')
        executor = SingleThreadedExecutor()
        executor.add_node(self.node)
        evaluator = RosEvaluator(self.node, executor, self.service, call_timeout=30.0)
        if not evaluator.wait_for_service(15.0):
            self.__exit__()
            raise ConfigError(f'{self.service} did not appear within 15 s: start throw_sim '
                              '(same ROS_DOMAIN_ID) or use --backend in-process')
        return evaluator

    def __exit__(self, *exc):
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown()


# ------------------------------------------------------------------ statistics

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


# ------------------------------------------------------------------ output

def fmt(x, spec='.4g'):
    return 'n/a' if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def figure(grid, results, name, spec, out: Path):
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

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
    ax.set_yscale('log')
    ax.set_xlabel('iteration')
    ax.set_ylabel('−R̄ (average return of the iteration, negated)')
    ax.set_title(f'{spec["title"]}: mean of {grid.trials} trials, 95% CI (Student t)')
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


SUMMARY_COLUMNS = ('configuration', 'label', 'trials', 'final_mean', 'final_ci95', 'final_median',
                   'final_q25', 'final_q75', 'final_best', 'converged', 'iterations_to_convergence',
                   'evaluations', 'diverged', 'crashed', 'wall_time_s')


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
                     'crashed': s['crashed'], 'wall_time_s': s['wall_time_s']})
    return rows


def quality_checks(rows):
    """The homework's findings and the project's target, as measured in this grid."""
    by = {r['configuration']: r for r in rows}
    checks = []

    def add(text, ok):
        checks.append((text, ok))

    if 'em_l7' in by:
        m = by['em_l7']['final_median']
        add(f'EM λ = 7 final median {fmt(m)} (spec ballpark about −73, wide spread)', -300 < m < -10)
    if 'pg_none' in by:
        d = by['pg_none']
        add(f'PG without baseline: {d["diverged"]}/{d["trials"]} trials diverged '
            f'({d["crashed"]} crashed)', d['diverged'] > d['trials'] // 2 and not d['crashed'])
    if all(k in by for k in ('pg_a01', 'pg_a02', 'pg_a04')):
        a = [by[k]['final_median'] for k in ('pg_a01', 'pg_a02', 'pg_a04')]
        add(f'PG with baseline: larger α is better (medians {", ".join(fmt(v) for v in a)})',
            a[0] < a[1] <= a[2] * 0.9 or a[0] < a[1] < a[2])
        add(f'PG α = 0.4 final median {fmt(a[2])} (spec about −11)', -20 < a[2] < -5)
    if 'pg_sigma' in by and 'pg_a04' in by:
        add(f'learned σ {fmt(by["pg_sigma"]["final_median"])} beats fixed σ at α = 0.4 '
            f'{fmt(by["pg_a04"]["final_median"])} (medians)',
            by['pg_sigma']['final_median'] > by['pg_a04']['final_median'])
    best = max(rows, key=lambda r: r['final_median'] if math.isfinite(r['final_median']) else -math.inf)
    add(f'best algorithm: {best["label"]}, final median {fmt(best["final_median"])} at '
        f'{fmt(best["evaluations"], ".0f")} evaluations (target ≥ −3.0)', best['final_median'] >= -3.0)
    if 'cmaes' in by:
        c = by['cmaes']
        add(f'for scale: CMA-ES median {fmt(c["final_median"])} (IQR {fmt(c["final_q25"])} to '
            f'{fmt(c["final_q75"])}); spec: −3.6 (−5.8 to −2.9)', True)
    crashed = sum(r['crashed'] for r in rows)
    add(f'crashed runs: {crashed}', crashed == 0)
    return checks


def write_summary(grid, results, rows, out: Path, backend, wall, title_extra=''):
    with open(out / 'summary.csv', 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=SUMMARY_COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: fmt(v, '.10g') if isinstance(v, float) else v for k, v in r.items()})
    lines = [f'# {grid.name}{title_extra}', '',
             f'{grid.trials} trials per configuration (seeds {grid.seed}..{grid.seed + grid.trials - 1}), '
             f'{grid.num_samples} samples per iteration, at most {grid.max_iterations} iterations; '
             f'backend {backend}; {len(results)} runs in {wall:.1f} s wall time.', '',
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
    lines += [f'- {"PASS" if ok else "MISS"}: {text}' for text, ok in quality_checks(rows)]
    text = '\n'.join(lines) + '\n'
    (out / 'summary.md').write_text(text)
    return text


def best_throws(grid, results, out: Path):
    from throw_sim.model import simulate
    from throw_sim.render import five_panel_figure

    for key, cfg in grid.configurations.items():
        runs = [r for r in results if r['configuration'] == key and r['returns']
                and math.isfinite(r['returns'][-1]) and np.all(np.isfinite(r['final_mean']))]
        if not runs:
            continue
        best = max(runs, key=lambda r: r['returns'][-1])
        rollout = simulate(np.array(best['final_mean']))
        five_panel_figure(rollout.elbow, rollout.hand, rollout.ball, (2.0, 1.0),
                          out / f'throw_{key}.png',
                          f'{cfg.label}: best trial (seed {best["seed"]}), final mean policy '
                          f'R = {rollout.reward:.4g}')


def write_outputs(grid, results, out: Path, backend, wall, figures=True, title_extra=''):
    out.mkdir(parents=True, exist_ok=True)
    (out / 'runs.json').write_text(json.dumps(
        [{**r, 'returns': [v if math.isfinite(v) else None for v in r['returns']]}
         for r in results], indent=1) + '\n')
    if figures:
        for name, spec in grid.figures.items():
            figure(grid, results, name, spec, out)
        best_throws(grid, results, out)
    return write_summary(grid, results, summary_rows(grid, results), out, backend, wall,
                         title_extra)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='throw_experiments', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('config', help='grid config (YAML), e.g. config/hw4.yaml')
    p.add_argument('--backend', choices=('in-process', 'ros'), default='in-process')
    p.add_argument('--service', default='/throw_sim/evaluate', help='ros backend: the service')
    p.add_argument('--jobs', type=int, default=os.cpu_count() or 1,
                   help='in-process worker processes (default: all cores)')
    p.add_argument('--out', default='results/experiments', help='parent folder of the output')
    p.add_argument('--sweep', type=int, metavar='SEEDS',
                   help='run every configuration on this many seeds (no figures) to show '
                        'that nothing crashes')
    p.add_argument('--trials', type=int, help='override the config\'s trials')
    p.add_argument('--max-iterations', type=int, help='override the config\'s max_iterations')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    args = p.parse_args(argv)
    try:
        grid = load_grid(args.config)
        if args.trials is not None or args.sweep is not None:
            grid.trials = args.sweep if args.sweep is not None else args.trials
        if args.max_iterations is not None:
            grid.max_iterations = args.max_iterations
        if grid.trials < 2 or grid.max_iterations < 1 or args.jobs < 1:
            raise ConfigError('trials must be >= 2, max-iterations and jobs >= 1')
        start = time.perf_counter()
        results = run_grid(grid, args.backend, 1 if args.backend == 'ros' else args.jobs,
                           args.service, progress=not args.quiet)
        wall = time.perf_counter() - start
        name = grid.name + (f'_sweep{grid.trials}' if args.sweep else '') + \
            ('_ros' if args.backend == 'ros' else '')
        out = Path(args.out) / name
        text = write_outputs(grid, results, out, args.backend, wall, figures=not args.sweep,
                             title_extra=f' — seeds sweep over {grid.trials} seeds'
                             if args.sweep else '')
    except ConfigError as exc:
        print(f'throw_experiments: {exc}', file=sys.stderr)
        return 2
    print(text)
    print(f'wrote {out}/ in {time.perf_counter() - start:.1f} s (grid {wall:.1f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
