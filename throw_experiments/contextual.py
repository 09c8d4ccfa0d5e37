"""A contextual benchmark config (`throw_experiments config/contextual.yaml`): how many
rollouts a contextual learner needs before its one policy throws well at targets it
never trained on, against one single-target learner per held-out target.

A config names the region of targets, the training budget, the held-out targets (the
centres of a `held_out` x `held_out` grid of cells over the region: none is on the
region's edge, where cgn's anchors and a grid with its edges lie) and the mean landing
errors to report runtimes to. A contextual trial trains for `budget` rollouts; after
each iteration its policy's mean theta(c) is thrown at every held-out target c,
noise-free, in-process and not counted: the mean and the worst landing error. A
baseline (`gn`, `lq_cma`) runs one single-target trial per held-out target, each for
`baseline_budget` rollouts, and is scored as if the targets took turns: after k
rollouts each, held_out^2 * k in all, its mean error is that of each target's last
recommendation. Runtimes are COCO's aRT (throw_experiments.art) with the quality the
negative mean error, R* = 0.

Output, in <out>/<name>/: summary.md (aRT per configuration and error, final mean and
worst errors), summary.csv, learning_curve.png (the median over trials of the mean
error against rollouts) and curves.json.
"""
from __future__ import annotations

import msg_utils.process_setup  # noqa: F401  (before numpy: trials run in processes)

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from throw_experiments.art import Trace, average_runtime, format_art
from throw_experiments.benchmark import Entry
from throw_experiments.config_file import (ConfigError, finite_number, folder_name, read_mapping,
                                           refuse_unknown_keys, setting, text_value)
from throw_experiments.sweep import Backend, Trial, TrialStore, model_of_arm, run_trials
from throw_learner.algorithms import (CONTEXTUAL_NAMES, MAX_SEED, EachIteration, make_algorithm,
                                      run)
from throw_learner.algorithms.contextual import check_region, held_out_errors
from throw_sim.engines import engine_for
from throw_sim.model import ENGINES, NUM_PARAMS, ThrowConfig
from throw_protocols import EvaluatesAtOnce

BASELINES = ('gn', 'lq_cma')
TOP_KEYS = {'name', 'trials', 'seed', 'budget', 'baseline_budget', 'region', 'held_out',
            'errors', 'engine', 'configurations', 'baselines', 'robot', 'arm'}
ENTRY_KEYS = {'label', 'algorithm', 'params', 'num_samples'}


@dataclass(frozen=True)
class ContextualConfig:
    name: str
    trials: int
    seed: int
    budget: int
    baseline_budget: int  # per held-out target
    region: tuple[float, ...]
    held_out: int  # per side
    errors: tuple[float, ...]  # mean landing errors (m) to report runtimes to
    entries: tuple[Entry, ...]
    baselines: tuple[str, ...]
    engine: str = 'hw4'
    # a robot's settings (throw_sim.robot) the training rollouts meet; the held-out
    # scoring is noise-free
    robot: tuple = ()
    # another arm than the homework's: a robot description (docs/robots.md)
    arm: str = ''

    def model(self, noisy: bool = True) -> ThrowConfig:
        if self.arm:
            from throw_sim.interface import robot_config

            return robot_config(self.arm)
        return ThrowConfig(engine=self.engine, **(dict(self.robot) if noisy else {}))

    @property
    def dim(self) -> int:
        return self.model().num_params

    @property
    def targets(self) -> np.ndarray:
        return held_out_targets(self.region, self.held_out)


def is_contextual(raw) -> bool:
    """A contextual benchmark config names a region of targets."""
    return isinstance(raw, dict) and 'region' in raw


def held_out_targets(region, per_side: int) -> np.ndarray:
    """The centres of a per_side x per_side grid of cells over the box region."""
    box = np.asarray(region, dtype=float).reshape(2, -1)
    axes = [lo + (hi - lo) * (np.arange(per_side) + 0.5) / per_side for lo, hi in box.T]
    return np.array(np.meshgrid(*axes, indexing='ij')).reshape(len(axes), -1).T


def load_contextual(path, trials: int | None = None) -> ContextualConfig:
    """The strict config (ConfigError naming the place of the first problem)."""
    path = Path(path)
    raw = read_mapping(path)
    where = str(path)
    refuse_unknown_keys(where, raw, TOP_KEYS)
    if trials is not None:
        raw = {**raw, 'trials': trials}
    name = folder_name(where, raw.get('name'))
    trials = setting(where, raw, 'trials', 1, 10_000)
    seed = setting(where, raw, 'seed', 0, MAX_SEED - trials + 1)
    budget = setting(where, raw, 'budget', 2, 10_000_000)
    baseline_budget = setting(where, raw, 'baseline_budget', 2, 10_000_000, 2500)
    held_out = setting(where, raw, 'held_out', 1, 100, 5)
    engine = text_value(where, raw.get('engine', 'hw4'), 'engine')
    if engine not in ENGINES:
        raise ConfigError(f'{where}: `engine` must be one of {", ".join(ENGINES)}, got {engine!r}')
    region = raw.get('region')
    if not isinstance(region, list) or len(region) != 4:
        raise ConfigError(f'{where}: `region` must be [x lo, y lo, x hi, y hi], got {region!r}')
    region = tuple(finite_number(where, v, 'region') for v in region)
    try:
        check_region(region)
    except ValueError as exc:
        raise ConfigError(f'{where}: `region`: {exc}') from None
    errors = raw.get('errors', [0.05, 0.01, 0.002])
    if not isinstance(errors, list) or not errors or not all(
            isinstance(e, (int, float)) and not isinstance(e, bool) and e > 0 for e in errors):
        raise ConfigError(f'{where}: `errors` must be a list of positive landing errors (m), '
                          f'got {errors!r}')
    baselines = raw.get('baselines', list(BASELINES))
    if not isinstance(baselines, list) or not set(baselines) <= set(BASELINES):
        raise ConfigError(f'{where}: `baselines` must be a list of {", ".join(BASELINES)}, got '
                          f'{baselines!r}')
    configurations = raw.get('configurations')
    if not isinstance(configurations, dict) or not configurations:
        raise ConfigError(f'{where}: `configurations` must be a non-empty mapping')
    entries = tuple(entry_of(f'{where}: configurations.{key}', key, c, region)
                    for key, c in configurations.items())
    for entry in entries:
        trained = trained_on(entry, region, held_out_targets(region, held_out))
        if trained is not None:
            raise ConfigError(f'{where}: configurations.{entry.key} trains at held-out target '
                              f'{trained} (one of its anchors): take an even number of '
                              'anchors per side, or of held_out')
    robot = ()
    if raw.get('robot') is not None:
        from throw_experiments.benchmark import robots_of

        robot = robots_of(where, {'robot': raw['robot']}, engine)[0][1]
    arm, engine = arm_of(where, raw, engine)
    return ContextualConfig(name, trials, seed, budget, baseline_budget, region, held_out,
                            tuple(float(e) for e in errors), entries, tuple(baselines), engine,
                            robot, arm)


def arm_of(where: str, raw: dict, engine: str) -> tuple[str, str]:
    """(the config's arm, its engine): another arm's (a robot description) runs on MuJoCo
    and takes no robot settings; ConfigError naming what is wrong."""
    arm = text_value(where, raw.get('arm', ''), 'arm')
    if not arm:
        return '', engine
    from throw_sim.interface import robot_config

    if raw.get('robot') is not None or raw.get('engine', 'mujoco') != 'mujoco':
        raise ConfigError(f'{where}: an arm\'s config takes no robot settings and runs on '
                          'the MuJoCo engine')
    try:
        robot_config(arm)
    except ValueError as exc:
        raise ConfigError(f'{where}: `arm`: {exc}') from None
    return arm, 'mujoco'


def entry_of(where: str, key, c, region) -> Entry:
    if not isinstance(c, dict):
        raise ConfigError(f'{where} must be a mapping')
    refuse_unknown_keys(where, c, ENTRY_KEYS)
    algorithm, params = c.get('algorithm'), c.get('params', {})
    if algorithm not in CONTEXTUAL_NAMES:
        raise ConfigError(f'{where}: algorithm {algorithm!r} is not a contextual learner '
                          f'({", ".join(sorted(CONTEXTUAL_NAMES))}); a single-target one goes '
                          'in `baselines`')
    if not isinstance(params, dict) or 'region' in params:
        raise ConfigError(f'{where}.params must be a mapping of hyperparameters (the region is '
                          'the config\'s)')
    num_samples = setting(where, c, 'num_samples', 2, 100_000, 3 if algorithm == 'cgn' else 25)
    try:
        make_algorithm(algorithm, dim=NUM_PARAMS, num_samples=num_samples, region=list(region),
                       **params)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f'{where}: {exc}') from None
    return Entry(str(key), text_value(where, c.get('label', str(key)), 'label'), algorithm,
                 dict(params), num_samples)


def trained_on(entry: Entry, region, targets) -> tuple | None:
    """A held-out target that a learner choosing its contexts (cgn: its anchors) trains
    at, if any (the others draw theirs from the region)."""
    if entry.algorithm != 'cgn':
        return None
    from throw_learner.algorithms.contextual import grid

    anchors = grid(region, entry.params.get('anchors', 4))
    near = np.linalg.norm(targets[:, None] - anchors[None], axis=2).min(axis=1)
    return tuple(float(v) for v in targets[np.argmin(near)]) if near.min() < 1e-9 else None


# ---- trials

class Curve:
    """(rollouts, mean error, worst error) after each iteration of one trial."""

    def __init__(self):
        self.points: list[tuple[int, float, float]] = []

    def trace(self) -> Trace:
        sizes = np.diff([0] + [p[0] for p in self.points])
        return Trace.of_batches(sizes, [-p[1] for p in self.points],
                                self.points[-1][1] if self.points else None)


class Counting(EvaluatesAtOnce):
    """An engine's evaluate() that counts the rollouts asked of it; on a robot's model,
    rows asked without seeds (a baseline's) get seeds of the trial's own."""

    def __init__(self, engine, target=None, seed: int = 0):
        self.engine, self.target, self.seed, self.spent = engine, target, seed, 0

    def evaluate(self, thetas, seeds=None, targets=None):
        from throw_experiments.trials import BASELINE_STREAM
        from throw_learner.algorithms import row_seeds

        thetas = np.atleast_2d(thetas)
        if targets is None and self.target is not None:
            targets = np.repeat(self.target[None], len(thetas), axis=0)
        if seeds is None and self.engine.cfg.noisy:
            seeds = row_seeds(self.seed, self.spent, len(thetas), BASELINE_STREAM)
        self.spent += len(thetas)
        return self.engine.evaluate(thetas, seeds, targets)


def contextual_trial(entry: Entry, seed: int, config: ContextualConfig, threads=None) -> Curve:
    """One training of a contextual learner for the config's budget."""
    clean = engine_for(config.model(noisy=False), threads)
    engine = engine_for(config.model(), threads) if config.robot else clean
    evaluator, curve, targets = Counting(engine, seed=seed), Curve(), config.targets
    algo = make_algorithm(entry.algorithm, dim=config.dim, seed=seed, num_samples=entry.num_samples,
                          region=list(config.region), max_iterations=10 ** 9, tolerance=0.0,
                          noisy=bool(config.robot), **entry.params)

    def scored(learner):
        errors = held_out_errors(learner, clean, targets)
        curve.points.append((evaluator.spent, float(errors.mean()), float(errors.max())))
    run(algo, evaluator, EachIteration(scored),
        should_stop=lambda: evaluator.spent >= config.budget)
    return curve


class Recommendations(EvaluatesAtOnce):
    """A single-target trial's evaluator: its rollouts at its target, and the landing
    error of each recommendation, noise-free, with the rollouts spent before it."""

    def __init__(self, engine, clean, target, seed: int):
        self.counting = Counting(engine, np.asarray(target, dtype=float), seed)
        self.clean, self.target = clean, np.asarray(target, dtype=float)
        self.steps: list[tuple[int, float]] = []

    @property
    def spent(self) -> int:
        return self.counting.spent

    def evaluate(self, thetas, seeds=None, targets=None):
        return self.counting.evaluate(thetas, seeds, targets)

    def recommend(self, theta) -> None:
        got = self.clean.evaluate(np.asarray(theta, dtype=float)[None],
                                  targets=self.target[None])
        self.steps.append((self.spent, float(np.linalg.norm(got[1][0] - self.target))))


def per_target_trial(baseline: str, seed: int, config: ContextualConfig, threads=None) -> Curve:
    """One single-target trial per held-out target, scored as if they took turns."""
    from throw_experiments.trials import BASELINE_SIGMA, lq_cma

    clean = engine_for(config.model(noisy=False), threads)
    engine = engine_for(config.model(), threads) if config.robot else clean
    runs = []
    for target in config.targets:
        rec = Recommendations(engine, clean, target, seed)
        if baseline == 'gn':
            algo = make_algorithm('gn', dim=config.dim, seed=seed, max_iterations=10 ** 9,
                                  tolerance=0.0, noisy=bool(config.robot))
            run(algo, rec, EachIteration(lambda a, rec=rec: rec.recommend(a.final_policy)),
                should_stop=lambda rec=rec: rec.spent >= config.baseline_budget)
        else:
            lq_cma(rec, seed, config.baseline_budget, BASELINE_SIGMA, np.zeros(config.dim))
        runs.append(rec.steps)
    return taking_turns(runs)


def taking_turns(runs: list[list[tuple[int, float]]]) -> Curve:
    """The curve of several single-target trials that take turns: after k rollouts each
    (at every k where one of them recommended anew), the mean and worst over targets of
    each one's last recommendation's error; a target with none yet is not scored."""
    curve = Curve()
    marks = sorted({k for steps in runs for k, _e in steps})
    for k in marks:
        last = [next((e for s, e in reversed(steps) if s <= k), None) for steps in runs]
        if None in last:
            continue
        curve.points.append((k * len(runs), float(np.mean(last)), float(np.max(last))))
    return curve


def _work(kind, what, seed, config, threads):
    return (contextual_trial if kind == 'learner' else per_target_trial)(what, seed, config,
                                                                         threads)


def run_all(config: ContextualConfig, jobs: int = 1, progress: bool = False,
            backend: Backend | None = None, store_in: Path | None = None,
            fresh: bool = False) -> dict:
    """Every trial's curve, by configuration key (a baseline's key is its name), on
    `backend` (default: `jobs` worker processes here); each trial's file in `store_in`."""
    work = [('learner', e, config.seed + i, config) for e in config.entries
            for i in range(config.trials)]
    work += [('baseline', b, config.seed + i, config) for b in config.baselines
             for i in range(config.trials)]
    trials = [Trial(w[1].key if w[0] == 'learner' else f'{w[1]} per target',
                    repr(('contextual', *w, model_of_arm(config.arm))), w) for w in work]
    store = TrialStore(store_in, CURVES) if store_in is not None else None
    curves = run_trials(_work, trials, backend or Backend(jobs=jobs),
                        f'{config.name} (held-out)', 'trial', progress, store, fresh)
    out: dict[str, list[Curve]] = {}
    for t, curve in zip(trials, curves):
        out.setdefault(t.group, []).append(curve)
    return out


class CURVES:
    """A curve in its trial's file."""

    @staticmethod
    def encode(curve: Curve) -> list:
        return [list(p) for p in curve.points]

    @staticmethod
    def decode(data: list) -> Curve:
        curve = Curve()
        curve.points = [(int(k), float(mean), float(worst)) for k, mean, worst in data]
        return curve


# ---- the report

def write_report(config: ContextualConfig, curves: dict, out_dir: Path) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    labels = {e.key: e.label for e in config.entries}
    labels.update({f'{b} per target': f'one {b} per held-out target ({config.held_out ** 2}, '
                   f'{config.baseline_budget} rollouts each)' for b in config.baselines})
    table = {key: [average_runtime([c.trace() for c in cs], e, 0.0) for e in config.errors]
             for key, cs in curves.items()}
    r0, r1 = config.region[:2], config.region[2:]
    lines = [f'# Held-out targets: {config.trials} trials (seeds {config.seed}–'
             f'{config.seed + config.trials - 1}), engine {config.engine}, region '
             f'[{r0[0]:g}, {r1[0]:g}] x [{r0[1]:g}, {r1[1]:g}] m, {config.held_out ** 2} held-out '
             f'targets (cell centres), training budget {config.budget} rollouts'
             + (', trained on a robot: ' + ', '.join(f'{k} {v}' for k, v in config.robot)
                + ' (scored noise-free)' if config.robot else ''), '',
             'aRT in rollouts to a mean landing error over the held-out targets (the policy\'s '
             'mean, noise-free, not counted), with the trials that reached it:', '',
             '| configuration | ' + ' | '.join(f'{1000 * e:g} mm' for e in config.errors)
             + ' | final mean (median) | final worst (median) |',
             '|---|' + '---|' * (len(config.errors) + 2)]
    for key, rows in table.items():
        final = np.median([c.points[-1][1] for c in curves[key]])
        worst = np.median([c.points[-1][2] for c in curves[key]])
        lines.append(f'| {labels.get(key, key)} | ' + ' | '.join(
            format_art(r.art_evaluations, r.successes, r.trials) for r in rows)
            + f' | {1000 * final:.2f} mm | {1000 * worst:.2f} mm |')
    (out_dir / 'summary.md').write_text('\n'.join(lines) + '\n')
    with open(out_dir / 'summary.csv', 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['configuration', 'mean_error_m', 'successes', 'trials', 'art_rollouts'])
        for key, rows in table.items():
            for r in rows:
                w.writerow([key, r.target, r.successes, r.trials,
                            '' if math.isinf(r.art_evaluations) else f'{r.art_evaluations:.1f}'])
    (out_dir / 'curves.json').write_text(json.dumps(
        {k: [c.points for c in cs] for k, cs in curves.items()}) + '\n')
    curve_figure(curves, labels, out_dir / 'learning_curve.png', config)
    return out_dir / 'summary.md'


def curve_figure(curves: dict, labels: dict, path: Path, config: ContextualConfig) -> None:
    """The median over trials of the mean held-out error against rollouts."""
    from msg_utils.plots import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 5))
    for key, cs in curves.items():
        cs = [c for c in cs if c.points]
        if not cs:
            continue
        grid_x = np.unique(np.concatenate([[p[0] for p in c.points] for c in cs]))
        # a trial not yet scored at x counts as no better than its first score
        ys = [np.interp(grid_x, [p[0] for p in c.points], [p[1] for p in c.points]) for c in cs]
        ax.plot(grid_x, np.median(ys, axis=0), label=labels.get(key, key))
    for e in config.errors:
        ax.axhline(e, color='grey', lw=0.5, ls=':')
    ax.set(xscale='log', yscale='log', xlabel='rollouts', ylabel='mean held-out landing error (m)',
           title=f'{config.name}: median over {config.trials} trials')
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
