"""An experiment grid's config file: loading it strictly, so that a mistake in it is
refused with one line saying where, before anything runs.

    name: hw4                 # output folder name (a plain folder name)
    trials: 10                # seeds seed, seed+1, ...
    seed: 0
    num_samples: 25
    max_iterations: 100
    configurations:           # key: {label, algorithm, params, tolerance}
      em_l7: {label: "EM", algorithm: em, params: {lam: 7.0}, tolerance: 1.0e-3}
    figures:                  # name: {title, configurations: [keys]}
      f: {title: "EM", configurations: [em_l7]}
    checks:                   # findings the summary reports as PASS or MISS
      - {label: "EM final median {value}", configuration: em_l7, stat: final_median,
         min: -300, max: -10}
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from msg_utils.params import plain_name_problem
from throw_experiments.config_file import (ConfigError, finite_number, folder_name, read_mapping,
                                           refuse_unknown_keys, setting, single_target_learner,
                                           text_value)
from throw_learner.algorithms import ALGORITHMS, MAX_SEED, make_algorithm
from throw_sim.model import ENGINES, NUM_PARAMS


@dataclass(frozen=True)
class Configuration:
    key: str
    label: str
    algorithm: str
    params: dict
    tolerance: float = 0.0


# The per-configuration figures a check can name (see grid_stats.summary_rows).
CHECK_STATS = ('final_mean', 'final_median', 'final_q25', 'final_q75', 'final_best',
               'evaluations', 'diverged_fraction', 'converged_fraction')


@dataclass(frozen=True)
class Check:
    """One finding: a configuration's stat within (min, max), configurations in
    increasing order of a stat, or the best configuration's stat at least min."""

    label: str
    stat: str
    configuration: str = ''
    increasing: tuple = ()
    best: bool = False
    low: float | None = None
    high: float | None = None


@dataclass
class Grid:
    name: str
    trials: int
    seed: int
    num_samples: int
    max_iterations: int
    configurations: dict
    figures: dict = field(default_factory=dict)
    checks: list = field(default_factory=list)
    engine: str = 'hw4'  # what computes the in-process runs (throw_sim.engines)

    def build(self, cfg: Configuration, seed: int, dim: int = NUM_PARAMS):
        return make_algorithm(cfg.algorithm, dim=dim, num_samples=self.num_samples,
                              max_iterations=self.max_iterations, tolerance=cfg.tolerance,
                              seed=seed, **cfg.params)

    def seeds(self) -> range:
        return range(self.seed, self.seed + self.trials)


TOP_KEYS = {'name', 'trials', 'seed', 'num_samples', 'max_iterations', 'configurations',
            'figures', 'checks', 'engine'}
CONFIG_KEYS = {'label', 'algorithm', 'params', 'tolerance'}
FIGURE_KEYS = {'title', 'configurations'}
CHECK_KEYS = {'label', 'stat', 'configuration', 'increasing', 'best', 'min', 'max'}


def load_grid(path) -> Grid:
    path = Path(path)
    raw = read_mapping(path)
    where = str(path)
    refuse_unknown_keys(where, raw, TOP_KEYS)

    grid = Grid(name=folder_name(where, raw.get('name')),
                trials=setting(where, raw, 'trials', 2, 100_000),
                seed=setting(where, raw, 'seed', 0, MAX_SEED, 0),
                num_samples=setting(where, raw, 'num_samples', 2, 100_000, 25),
                max_iterations=setting(where, raw, 'max_iterations', 1, 1_000_000, 100),
                configurations={}, engine=text_value(where, raw.get('engine', 'hw4'), 'engine'))
    if grid.engine not in ENGINES:
        raise ConfigError(f'{where}: `engine` must be one of {", ".join(ENGINES)}, '
                          f'got {grid.engine!r}')
    check_seeds(path, grid)
    configs = raw.get('configurations')
    if not isinstance(configs, dict) or not configs:
        raise ConfigError(f'{path}: `configurations` must map names to configurations')
    for key, c in configs.items():
        where = f'{path}: configuration {key!r}'
        if not isinstance(c, dict):
            raise ConfigError(f'{where}: expected a mapping')
        refuse_unknown_keys(where, c, CONFIG_KEYS)
        algorithm = c.get('algorithm')
        if not isinstance(algorithm, str) or algorithm not in ALGORITHMS:
            raise ConfigError(f'{where}: algorithm {algorithm!r} is not one of '
                              f'{", ".join(sorted(ALGORITHMS))}')
        single_target_learner(where, algorithm)
        params = c.get('params') or {}
        if not isinstance(params, dict):
            raise ConfigError(f'{where}: `params` must be a mapping')
        tolerance = c.get('tolerance', 0.0)
        if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or \
                not tolerance >= 0 or not math.isfinite(tolerance):
            raise ConfigError(f'{where}: `tolerance` must be a number >= 0, got {tolerance!r}')
        cfg = Configuration(key=str(key), label=text_value(where, c.get('label', str(key)), 'label'),
                            algorithm=algorithm, params=dict(params), tolerance=float(tolerance))
        for seed in sorted({grid.seed, grid.seed + grid.trials - 1}):
            try:
                grid.build(cfg, seed)
            except (TypeError, ValueError) as exc:
                raise ConfigError(f'{where}: {exc}') from None
        grid.configurations[cfg.key] = cfg
    grid.figures = load_figures(path, raw.get('figures') or {}, grid)
    grid.checks = load_checks(path, raw.get('checks') or [], grid)
    return grid


def check_seeds(path, grid: Grid) -> None:
    last = grid.seed + grid.trials - 1
    if last > MAX_SEED:
        raise ConfigError(f'{path}: seeds {grid.seed}..{last} go past the largest seed '
                          f'{MAX_SEED}; lower `seed` or `trials`')


def load_figures(path, figures, grid: Grid) -> dict:
    if not isinstance(figures, dict):
        raise ConfigError(f'{path}: `figures` must map names to figures')
    out = {}
    for fig, spec in figures.items():
        where = f'{path}: figure {fig!r}'
        if not isinstance(spec, dict):
            raise ConfigError(f'{where}: expected a mapping with `configurations`')
        refuse_unknown_keys(where, spec, FIGURE_KEYS)
        problem = plain_name_problem(str(fig))
        if problem:
            raise ConfigError(f'{where}: a figure name is a file name and {problem}')
        keys = spec.get('configurations')
        if not isinstance(keys, list) or not keys:
            raise ConfigError(f'{where}: needs a list of configurations')
        bad = [k for k in keys if not isinstance(k, str)]
        if bad:
            raise ConfigError(f'{where}: configurations are named by strings, got {bad[0]!r}')
        missing = [k for k in keys if k not in grid.configurations]
        if missing:
            raise ConfigError(f'{where}: names unknown configuration(s) {", ".join(missing)}')
        out[str(fig)] = {'title': text_value(where, spec.get('title', str(fig)), 'title'),
                         'configurations': keys}
    return out


def load_checks(path, checks, grid: Grid) -> list[Check]:
    if not isinstance(checks, list):
        raise ConfigError(f'{path}: `checks` must be a list of checks')
    out = []
    for i, c in enumerate(checks):
        where = f'{path}: check {i + 1}'
        if not isinstance(c, dict):
            raise ConfigError(f'{where}: expected a mapping')
        refuse_unknown_keys(where, c, CHECK_KEYS)
        stat = c.get('stat')
        if stat not in CHECK_STATS:
            raise ConfigError(f'{where}: `stat` must be one of {", ".join(CHECK_STATS)}, '
                              f'got {stat!r}')
        kinds = [k for k in ('configuration', 'increasing', 'best') if c.get(k) is not None]
        if len(kinds) != 1:
            raise ConfigError(f'{where}: give exactly one of `configuration`, `increasing` '
                              'or `best: true`')
        named = ([c['configuration']] if 'configuration' in kinds else
                 c['increasing'] if 'increasing' in kinds else [])
        if 'increasing' in kinds and (not isinstance(named, list) or len(named) < 2):
            raise ConfigError(f'{where}: `increasing` must list at least two configurations')
        missing = [k for k in named if not isinstance(k, str) or k not in grid.configurations]
        if missing:
            raise ConfigError(f'{where}: names unknown configuration(s) '
                              f'{", ".join(map(str, missing))}')
        if 'best' in kinds and c['best'] is not True:
            raise ConfigError(f'{where}: `best` must be true')
        low = None if c.get('min') is None else finite_number(where, c['min'], 'min')
        high = None if c.get('max') is None else finite_number(where, c['max'], 'max')
        out.append(Check(label=text_value(where, c.get('label', stat), 'label'), stat=stat,
                         configuration=c.get('configuration') or '',
                         increasing=tuple(c.get('increasing') or ()), best='best' in kinds,
                         low=low, high=high))
    return out
