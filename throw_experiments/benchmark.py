"""A benchmark config (`throw_experiments config/art.yaml`): the learners' runtimes to a
target, as COCO reports them (aRT with success counts, and an ECDF over targets), with
pycma's default CMA-ES, lq-CMA-ES and UH-CMA-ES as baselines through the same
evaluator and budget.

Every trial starts at θ0 = 0 and spends `budget` evaluations (no stopping rule);
its trace is the best return so far after each batch (throw_experiments.trials). A
config's `robots` (named settings of throw_sim's robot parameters: landing_noise,
action_noise, failure_rate, joint_limits, torque_limit) runs every configuration on
each of them, where a trace is the noise-free quality of the learner's
recommendation after each iteration. A config's `sizes` (named throws of more basis
functions a joint, each with its own budget and R*: `basis`, `budget`, `r_star`, and
`skip`, the configurations it leaves out) runs every configuration at each of them.
`quality: policy` measures, on the exact model too, each iteration's recommendation
rather than the best rollout so far.
Output, in <out>/<name>/: summary.md and summary.csv (aRT per configuration and target,
in evaluations and in iterations, for each robot and size), an ECDF picture of each,
and traces.json.
"""
from __future__ import annotations

import msg_utils.process_setup  # noqa: F401  (before numpy: trials run in processes)

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from throw_experiments.art import R_STAR, TARGETS, Trace, average_runtime, ecdf, format_art
from throw_experiments.config_file import (ConfigError, finite_number, folder_name, read_mapping,
                                           refuse_unknown_keys, setting, single_target_learner,
                                           text_value)
from throw_experiments.sweep import Backend, Trial, TrialStore, model_of_arm, run_trials
from throw_experiments.trials import BASELINE_SIGMA, BASELINES, trial
from throw_learner.algorithms import MAX_SEED, make_algorithm
from throw_learner.algorithms.base import initial_sigma
from throw_sim.model import ENGINES, MAX_BASIS, NUM_BASIS, NUM_PARAMS, ThrowConfig

# Baselines: outside optimisers run through the same evaluator and budget, with their
# initial step size (sigma, 0 for this default) their one setting.
ROBOT_KEYS = ('landing_noise', 'action_noise', 'failure_rate', 'joint_limits', 'torque_limit')


@dataclass(frozen=True)
class Entry:
    key: str
    label: str
    algorithm: str
    params: dict
    num_samples: int
    start: tuple[float, ...] | None = None  # θ0; None: 0


@dataclass(frozen=True)
class Size:
    """One throw of the benchmark: its basis functions a joint, budget and best return,
    and the configurations it leaves out (by key)."""
    name: str
    basis: int
    budget: int
    r_star: float
    skip: tuple[str, ...] = ()


@dataclass(frozen=True)
class ArtConfig:
    name: str
    trials: int
    seed: int
    budget: int
    r_star: float
    targets: tuple[float, ...]
    entries: tuple[Entry, ...]
    engine: str = 'hw4'
    # (name, settings) of the robots a config runs on; ('', {}): the exact model alone
    robots: tuple = (('', ()),)
    # the throws it runs at; (): the homework's alone, of the config's budget and r_star
    sizes: tuple[Size, ...] = ()
    # what a trace measures on the exact model: 'samples', the best rollout so far, or
    # 'policy', the return of each iteration's recommendation (always, on a robot)
    quality: str = 'samples'
    # another arm than the homework's (a robot description, docs/robots.md): its traces
    # are minus the landing miss (m) of each recommendation, R* = 0, targets in metres
    arm: str = ''

    @property
    def throws(self) -> tuple[Size, ...]:
        return self.sizes or (Size('', NUM_BASIS, self.budget, self.r_star),)

    def sections(self):
        """(robot name, its settings, size) of every part the report has, in order."""
        return [(name, settings, size) for name, settings in self.robots for size in self.throws]

    def keys(self, robot: str, size: Size) -> list[str]:
        """The trace keys of one part: its configurations that size does not skip."""
        return [key_of(e.key, robot, size.name) for e in self.entries if e.key not in size.skip]


TOP_KEYS = {'name', 'trials', 'seed', 'budget', 'r_star', 'targets', 'configurations', 'engine',
            'robots', 'sizes', 'quality', 'arm'}
QUALITIES = ('samples', 'policy', 'miss')
# an arm's default targets: landings within 5 cm, 1 cm and 2 mm of the target
MISS_TARGETS = (0.05, 0.01, 0.002)
ENTRY_KEYS = {'label', 'algorithm', 'params', 'num_samples', 'start'}
SIZE_KEYS = {'basis', 'budget', 'r_star', 'skip'}


def is_benchmark(raw) -> bool:
    """A benchmark config has a budget of evaluations; a grid config has none."""
    return isinstance(raw, dict) and 'budget' in raw


def load_art(path, trials: int | None = None) -> ArtConfig:
    """The strict config (ConfigError naming the place of the first problem); `trials`
    overrides the config's."""
    path = Path(path)
    raw = read_mapping(path)
    where = str(path)
    refuse_unknown_keys(where, raw, TOP_KEYS)
    name = folder_name(where, raw.get('name'))
    if trials is not None:
        raw = {**raw, 'trials': trials}
    trials = setting(where, raw, 'trials', 1, 10_000)
    seed = setting(where, raw, 'seed', 0, MAX_SEED - trials + 1)
    budget = setting(where, raw, 'budget', 2, 10_000_000)
    if raw.get('arm'):
        return arm_config(where, raw, name, trials, seed, budget)
    engine = text_value(where, raw.get('engine', 'hw4'), 'engine')
    if engine not in ENGINES:
        raise ConfigError(f'{where}: `engine` must be one of {", ".join(ENGINES)}, got {engine!r}')
    if engine != 'hw4' and 'r_star' not in raw:
        raise ConfigError(f'{where}: `r_star` must be given for engine {engine}: the default is '
                          'the homework model\'s best return (docs/experiments.md says how the '
                          'MuJoCo one was estimated)')
    r_star = finite_number(where, raw.get('r_star', R_STAR), 'r_star')
    targets = targets_of(where, raw, TARGETS, 'positive regrets')
    configurations = configurations_of(where, raw)
    entries = [entry_of(f'{path}: configurations.{key}', key, c, 'sizes' in raw)
               for key, c in configurations.items()]
    sizes = sizes_of(str(path), raw, budget, r_star, engine, entries)
    return ArtConfig(name, trials, seed, budget, r_star, targets, tuple(entries), engine,
                     robots_of(str(path), raw.get('robots'), engine), sizes,
                     quality_of(str(path), raw, entries, sizes))


def targets_of(where: str, raw: dict, default, what: str) -> tuple[float, ...]:
    """A config's targets, positive numbers (`what` they are), or ConfigError."""
    targets = raw.get('targets', list(default))
    if not isinstance(targets, list) or not targets or not all(
            isinstance(t, (int, float)) and not isinstance(t, bool) and t > 0 for t in targets):
        raise ConfigError(f'{where}: targets must be a list of {what}, got {targets!r}')
    return tuple(float(t) for t in targets)


def configurations_of(where: str, raw: dict) -> dict:
    """A config's configurations, a non-empty mapping, or ConfigError."""
    configurations = raw.get('configurations')
    if not isinstance(configurations, dict) or not configurations:
        raise ConfigError(f'{where}: configurations must be a non-empty mapping')
    return configurations


def arm_config(where: str, raw: dict, name: str, trials: int, seed: int, budget: int):
    """The config of a benchmark on another arm (`arm`: a robot description): runtimes
    to a landing within each of `targets` metres of the robot's target, each trace the
    miss of each iteration's recommendation."""
    from throw_sim.interface import robot_config

    arm = text_value(where, raw['arm'], 'arm')
    bad = sorted(set(raw) & {'robots', 'sizes', 'r_star', 'engine', 'quality'})
    if bad:
        raise ConfigError(f'{where}: an arm\'s benchmark takes no {", ".join(bad)} (its '
                          'quality is the landing miss, R* = 0, on the MuJoCo engine)')
    try:
        dim = robot_config(arm).num_params
    except ValueError as exc:
        raise ConfigError(f'{where}: `arm`: {exc}') from None
    targets = targets_of(where, raw, MISS_TARGETS, 'landing misses (m)')
    configurations = configurations_of(where, raw)
    entries = [entry_of(f'{where}: configurations.{key}', key, c, True, dim)
               for key, c in configurations.items()]
    return ArtConfig(name, trials, seed, budget, 0.0, targets, tuple(entries), 'mujoco',
                     quality='miss', arm=arm)


def entry_of(where: str, key, c, sized: bool, dim: int = NUM_PARAMS) -> Entry:
    """One configuration of a config, checked as its learner (or pycma's baseline) would
    check it; `sized`: the config has sizes, whose basis counts check its start."""
    if not isinstance(c, dict):
        raise ConfigError(f'{where} must be a mapping')
    refuse_unknown_keys(where, c, ENTRY_KEYS)
    algorithm, params = c.get('algorithm'), c.get('params', {})
    if not isinstance(params, dict):
        raise ConfigError(f'{where}.params must be a mapping')
    num_samples = setting(where, c, 'num_samples', 2, 100_000, 25)
    single_target_learner(where, algorithm)
    if algorithm in BASELINES:
        bad = sorted(set(params) - {'sigma'})
        if bad:
            raise ConfigError(f'{where}.params: {algorithm} takes only sigma, not '
                              f'{", ".join(bad)}')
        if 'num_samples' in c:
            raise ConfigError(f'{where}: {algorithm} takes no num_samples (pycma sets its '
                              'own population, lq_cma and uh_cma evaluate one point at a '
                              'time)')
        try:
            params = {'sigma': initial_sigma(params.get('sigma', 0.0), BASELINE_SIGMA)}
        except ValueError as exc:
            raise ConfigError(f'{where}.params: {exc}') from None
    else:
        try:
            make_algorithm(algorithm, dim=dim, num_samples=num_samples, **params)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f'{where}: {exc}') from None
    start = c.get('start')
    if start is not None:
        if not isinstance(start, list) or (not sized and len(start) != NUM_PARAMS):
            raise ConfigError(f'{where}.start must be a list of {NUM_PARAMS} numbers')
        start = tuple(finite_number(where, v, 'start') for v in start)
    return Entry(key, text_value(where, c.get('label', str(key)), 'label'), algorithm,
                 dict(params), num_samples, start)


def quality_of(where: str, raw: dict, entries: list, sizes) -> str:
    """What the config's traces measure (ConfigError if it cannot be that), once each
    entry's start is checked against every size's basis count."""
    # on a robot a rollout is noisy: only the policy's noise-free quality measures it
    quality = raw.get('quality', 'policy' if 'robots' in raw else 'samples')
    if quality not in QUALITIES or ('robots' in raw and quality != 'policy'):
        raise ConfigError(f'{where}: quality must be samples (the best rollout so far, on the '
                          'exact model alone) or policy (the noise-free return of each '
                          f'iteration\'s recommendation), got {quality!r}')
    for e in entries:
        if e.start is not None and any(len(e.start) != 2 * s.basis for s in sizes):
            raise ConfigError(f'{where}: configurations.{e.key}.start has {len(e.start)} '
                              'numbers, not two for each basis function of every size')
    return quality


def sizes_of(where: str, raw: dict, budget: int, r_star: float, engine: str,
             entries: list) -> tuple[Size, ...]:
    """The config's sizes (ConfigError naming the first that is not one): each a basis
    count, a budget (the config's unless it says) and a best return (the config's only
    at the homework's basis count: another throw's R* is its own)."""
    if raw.get('sizes') is None:
        return ()
    keys = {e.key for e in entries}
    out = []
    for name, place, c in named_parts(where, raw['sizes'], 'sizes', SIZE_KEYS):
        basis = setting(place, c, 'basis', 2, MAX_BASIS)
        if (basis != NUM_BASIS or engine != 'hw4') and 'r_star' not in c:
            raise ConfigError(f'{place}: `r_star` must be given: the config\'s is the best '
                              'return of one throw (throw_experiments.optimum --basis finds '
                              'another\'s)')
        skip = c.get('skip', [])
        if not isinstance(skip, list) or not set(skip) <= keys or set(skip) == keys:
            raise ConfigError(f'{place}.skip must be a list of some of the configurations '
                              f'({", ".join(sorted(keys))}), not all, got {skip!r}')
        out.append(Size(name, basis, setting(place, c, 'budget', 2, 10_000_000, budget),
                        finite_number(place, c.get('r_star', r_star), 'r_star'),
                        tuple(skip)))
    return tuple(out)


def named_parts(where: str, raw, what: str, allowed: set):
    """(name, its place in the config, its mapping) of each entry of a config's mapping
    of named parts (robots, sizes), ConfigError naming the first that is not one."""
    if not isinstance(raw, dict) or not raw:
        raise ConfigError(f'{where}: {what} must be a non-empty mapping of names to '
                          f'{", ".join(sorted(allowed))}')
    for name, c in raw.items():
        place = f'{where}: {what}.{name}'
        folder_name(place, str(name))
        if not isinstance(c, dict):
            raise ConfigError(f'{place} must be a mapping of {", ".join(sorted(allowed))}')
        refuse_unknown_keys(place, c, allowed)
        yield str(name), place, c


def robots_of(where: str, raw, engine: str) -> tuple:
    """The config's robots: ((name, ((setting, value), ...)), ...), each a model the
    simulator makes (ConfigError naming the first that is not)."""
    if raw is None:
        return (('', ()),)
    out = []
    for name, place, settings in named_parts(where, raw, 'robots', set(ROBOT_KEYS)):
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in settings.items()}
        try:
            problems = ThrowConfig(engine=engine, **values).problems()
        except TypeError as exc:
            problems = [str(exc)]
        if problems:
            raise ConfigError(f'{place}: {"; ".join(problems)}')
        out.append((name, tuple(sorted(values.items()))))
    return tuple(out)


def key_of(entry_key: str, robot: str, size: str = '') -> str:
    """A trace's key: its configuration's, after its robot's and its size's names where
    they have one (robot/size/configuration)."""
    return '/'.join(part for part in (robot, size, entry_key) if part)


def run_all(config: ArtConfig, jobs: int = 1, progress: bool = False,
            backend: Backend | None = None, store_in: Path | None = None,
            fresh: bool = False) -> dict[str, list[Trace]]:
    """Every trial's trace, by configuration, on `backend` (default: `jobs` worker
    processes here); each trial's file in `store_in` where given; progress: bars on stderr."""
    parts = [(e, name, settings, size) for name, settings, size in config.sections()
             for e in config.entries if e.key not in size.skip]
    trials = []
    for e, name, settings, size in parts:
        key = key_of(e.key, name, size.name)
        for i in range(config.trials):
            args = (e, config.seed + i, size.budget, config.engine, dict(settings), size.basis,
                    config.quality == 'policy', config.arm)
            trials.append(Trial(key, repr(('art', key, *args, model_of_arm(config.arm))), args))
    store = TrialStore(store_in, TRACES) if store_in is not None else None
    traces = run_trials(_benchmark_trial, trials, backend or Backend(jobs=jobs),
                        f'{config.name} (aRT)', 'run', progress, store, fresh)
    out = {}
    for t, trace in zip(trials, traces):
        out.setdefault(t.group, []).append(trace)
    return out


def _benchmark_trial(entry, seed, budget, engine, robot, basis, policy, arm, threads) -> Trace:
    return trial(entry, seed, budget, engine, threads, robot, basis, policy, arm)


class TRACES:
    """A trace in its trial's file."""

    @staticmethod
    def encode(trace: Trace) -> dict:
        return {'evaluations': list(trace.evaluations), 'best': list(trace.best),
                'miss': trace.miss}

    @staticmethod
    def decode(data: dict) -> Trace:
        return Trace(tuple(int(n) for n in data['evaluations']),
                     tuple(float(b) for b in data['best']),
                     None if data['miss'] is None else float(data['miss']))


def write_report(config: ArtConfig, traces: dict, out_dir: Path) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    labels, table = {}, {}
    for name, _settings, size in config.sections():
        for e in config.entries:
            key = key_of(e.key, name, size.name)
            labels[key] = e.label
            if key in traces:
                table[key] = [average_runtime(traces[key], t, size.r_star)
                              for t in config.targets]
    starts = ' (θ0 = 0 unless a configuration names its start)' if any(
        e.start is not None for e in config.entries) else ', θ0 = 0'
    lines = [f'# aRT, {config.trials} trials (seeds {config.seed}–{config.seed + config.trials - 1}), '
             + (f'budget {config.budget} evaluations{starts}, engine {config.engine}, '
                f'R* = {config.r_star}' if not config.sizes
                else f'engine {config.engine}{starts}')]
    for name, settings, size in config.sections():
        keys = config.keys(name, size)
        if name:
            lines += ['', f'## {name}: ' + ', '.join(f'{k} {v}' for k, v in settings)]
        if config.arm:
            lines += ['', f'The arm {config.arm} (docs/robots.md): the landing miss (m) of each '
                      'iteration\'s recommendation (a learner\'s final policy, a baseline\'s '
                      'mean), noise-free, not counted as a rollout; Δ is the miss.']
        if name or (config.quality == 'policy' and size is config.throws[0]):
            lines += ['', 'The noise-free return of each iteration\'s recommendation (a learner\'s '
                      'final policy, a baseline\'s mean), not counted as a rollout.']
        if size.name:
            lines += ['', f'{"###" if name else "##"} {size.name}: {size.basis} basis functions '
                      f'a joint (θ ∈ ℝ^{2 * size.basis}), budget {size.budget} evaluations, '
                      f'R* = {size.r_star}']
        lines += report_tables(config, {k: table[k] for k in keys if k in table},
                               {k: traces[k] for k in keys if k in traces}, labels,
                               'the last recommendation landed (noise-free)'
                               if config.quality == 'policy' else 'each trial\'s best throw landed')
    (out_dir / 'summary.md').write_text('\n'.join(lines) + '\n')
    with open(out_dir / 'summary.csv', 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['configuration', 'target', 'successes', 'trials', 'art_evaluations',
                    'art_iterations'])
        for key, rows in table.items():
            for r in rows:
                w.writerow([key, r.target, r.successes, r.trials,
                            '' if math.isinf(r.art_evaluations) else f'{r.art_evaluations:.1f}',
                            '' if math.isinf(r.art_batches) else f'{r.art_batches:.2f}'])
    # one picture a part: ecdf.png, or ecdf_<robot>.png, ecdf_<size>.png, ecdf_<robot>_<size>.png
    for name, _settings, size in config.sections():
        keys = config.keys(name, size)
        stem = '_'.join(part for part in ('ecdf', name, size.name) if part)
        ecdf_figure(config, {k: table[k] for k in keys if k in table}, labels,
                    out_dir / f'{stem}.png', name, size)
    (out_dir / 'traces.json').write_text(json.dumps(
        {k: [{'evaluations': list(t.evaluations),
              'best': [b if math.isfinite(b) else None for b in t.best],
              'miss': t.miss if t.miss is not None and math.isfinite(t.miss) else None}
             for t in ts]
         for k, ts in traces.items()}) + '\n')
    return out_dir / 'summary.md'


def report_tables(config: ArtConfig, table: dict, traces: dict, labels: dict,
                  landed: str) -> list[str]:
    """The aRT tables (in evaluations and in iterations) and the landings of one robot's
    configurations."""
    head = ' | '.join(f'Δ ≤ {t:g}' for t in config.targets)
    lines = ['', 'Evaluations (success count):', '',
             f'| configuration | {head} |', '|---|' + '---|' * len(config.targets)]
    lines += [f'| {labels[k]} | ' + ' | '.join(format_art(r.art_evaluations, r.successes,
                                                          r.trials) for r in rows) + ' |'
              for k, rows in table.items()]
    lines += ['', 'Iterations (batches of num_samples; one evaluation each for lq-CMA-ES):', '',
              f'| configuration | {head} |', '|---|' + '---|' * len(config.targets)]
    lines += [f'| {labels[k]} | ' + ' | '.join(format_art(r.art_batches, r.successes, r.trials)
                                               for r in rows) + ' |'
              for k, rows in table.items()]
    lines += ['', f'Where {landed}, within the budget:', '',
              '| configuration | median miss | trials within 1 cm |', '|---|---|---|']
    for key, ts in traces.items():
        misses = [t.miss for t in ts if t.miss is not None and math.isfinite(t.miss)]
        if misses:
            lines.append(f'| {labels[key]} | {1000 * float(np.median(misses)):.3g} mm | '
                         f'{sum(m <= 0.01 for m in misses)}/{len(ts)} |')
    return lines


def ecdf_figure(config: ArtConfig, table: dict, labels: dict, path: Path,
                robot: str = '', size: Size | None = None) -> list[str]:
    """COCO's runtime ECDF: fraction of (trial, target) pairs reached, evaluations on a
    log axis from the decade of the first pair reached, one line per configuration, each
    its own colour and, past ten, its own dash; the legend beside the plot, inside the
    picture. A configuration that reached no pair has no line (lines at 0 would hide
    each other) but its entry says so. Returns the legend's entries."""
    from msg_utils.plots import pyplot

    plt = pyplot()
    budget = size.budget if size else config.budget
    budgets = np.unique(np.geomspace(1, budget, 400).round())
    fig, ax = plt.subplots(figsize=(9.0, 4.4))
    colours = plt.get_cmap('tab20').colors
    first = budget
    for i, (key, rows) in enumerate(table.items()):
        fractions = ecdf(rows, budgets)
        style = dict(color=colours[(2 * i) % 20 if i < 10 else (2 * i + 1) % 20],
                     ls='-' if i < 10 else '--', lw=1.6)
        if not (fractions > 0).any():
            ax.plot([], [], label=f'{labels[key]}: reached no pair', **{**style, 'ls': ':'})
            continue
        first = min(first, budgets[np.argmax(fractions > 0)])
        ax.step(budgets, fractions, where='post', label=labels[key], **style)
    ax.set_xscale('log')
    ax.set_xlim(10 ** math.floor(math.log10(max(1, first))), budget)
    ax.set_ylim(0, 1)
    ax.set_xlabel('evaluations (rollouts)')
    ax.set_ylabel('fraction of (trial, target) pairs reached')
    ax.set_title(f'runtime ECDF, targets Δ ∈ {{{", ".join(f"{t:g}" for t in config.targets)}}}, '
                 f'{config.trials} trials' + (f', robot {robot} (noise-free quality)'
                                              if robot else '')
                 + (f', θ ∈ ℝ^{2 * size.basis}' if size and size.name else ''), fontsize=9)
    ax.grid(alpha=0.3, which='both')
    legend = ax.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=90, bbox_inches='tight', bbox_extra_artists=[legend])
    plt.close(fig)
    return [t.get_text() for t in legend.get_texts()]
