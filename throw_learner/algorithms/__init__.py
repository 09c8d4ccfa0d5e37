"""Episodic policy-search algorithms as ask/tell objects, in the style of pycma, by
family (docs/theory.md): weighted maximum likelihood (em, reps), policy gradients (pg,
pg_sigma, npg), CMA-ES (cmaes), model-based relative entropy search (more, dmore) and
Gauss-Newton on the landing point (gn), their contextual forms (creps, ccmaes, cgn:
one policy over a region of targets), and those other packages install (plugins.py).
This module holds the registry, the one factory and the loop that drives any of them;
base.py says what they share.
"""
from __future__ import annotations

from typing import Callable, Protocol

import numpy as np

from throw_learner.algorithms import plugins
from throw_learner.algorithms.base import (COMMON, MAX_DIM, MAX_SEED, EpisodicSearch,
                                           IterationRecord, safe_cholesky)
from throw_learner.algorithms.cmaes import CMAES, cma_seeding
from throw_learner.algorithms.cgn import ContextualGN
from throw_learner.algorithms.contextual import ContextualCMAES, ContextualREPS, ContextualSearch
from throw_learner.algorithms.gn import LandingGaussNewton
from throw_learner.algorithms.gradients import LearnedSigmaPG, NaturalPG, PolicyGradient
from throw_learner.algorithms.more import MORE, DecoupledMORE
from throw_learner.algorithms.weighted_ml import EM, REPS
from throw_protocols import Evaluator

CONTEXTUAL = (ContextualREPS, ContextualCMAES, ContextualGN)

__all__ = ['ALGORITHMS', 'BUILT_IN', 'CMAES', 'COMMON', 'CONTEXTUAL_NAMES', 'ContextualSearch',
           'DecoupledMORE', 'EM', 'EpisodicSearch', 'IterationRecord', 'LandingGaussNewton',
           'LearnedSigmaPG', 'MAX_DIM', 'MAX_SEED', 'MORE', 'NaturalPG', 'PLUGINS',
           'LearnerError', 'PolicyGradient', 'REFUSED', 'REPS', 'cma_seeding', 'constructor_default',
           'EachIteration', 'IterationObserver', 'hyperparameters', 'make_algorithm', 'owners',
           'row_seeds', 'run', 'safe_cholesky']

BUILT_IN = {cls.name: cls for cls in (EM, PolicyGradient, LearnedSigmaPG, NaturalPG, REPS, CMAES,
                                      MORE, DecoupledMORE, LandingGaussNewton, *CONTEXTUAL)}
# The contextual learners: one policy over a region of targets (a run of one of them
# asks each row's target), benchmarked on held-out targets, not in a single-target grid.
CONTEXTUAL_NAMES = frozenset(cls.name for cls in CONTEXTUAL)
# Learners installed by other packages (plugins.py), and why others were refused.
PLUGINS, REFUSED = plugins.load(BUILT_IN)
ALGORITHMS = {**BUILT_IN, **PLUGINS}


def hyperparameters(name: str) -> tuple[str, ...]:
    """The names of an algorithm's own hyperparameters (what its constructor takes
    besides COMMON), in the constructor's order."""
    if name not in ALGORITHMS and name in REFUSED:
        raise ValueError(REFUSED[name])
    if name not in ALGORITHMS:
        raise ValueError(f'unknown algorithm {name!r}; choose one of {", ".join(sorted(ALGORITHMS))}')
    return tuple(plugins.own_hyperparameters(ALGORITHMS[name]))


def make_algorithm(name: str, **params) -> EpisodicSearch:
    """The one factory: build algorithm `name` from COMMON settings and its own
    hyperparameters. A hyperparameter it does not take is refused, naming the ones
    it does (a misspelling must not silently run with the default)."""
    accepted = hyperparameters(name)
    unknown = sorted(set(params) - set(accepted) - set(COMMON))
    if unknown:
        raise ValueError(f'{name} takes no parameter(s) {", ".join(unknown)} '
                         f'(it takes: {", ".join(accepted)})')
    if 'dim' not in params:
        raise ValueError(f'{name} needs dim, the length of a parameter vector')
    dim = params['dim']
    if isinstance(dim, bool) or not isinstance(dim, int) or not 1 <= dim <= MAX_DIM:
        raise ValueError(f'dim must be an integer in [1, {MAX_DIM}], got {dim!r}')
    algo = ALGORITHMS[name](**params)
    rows = algo.num_samples * algo.reevaluate
    if rows * algo.dim * 8 > MAX_BATCH_BYTES:
        raise ValueError(f'a batch of {algo.num_samples} samples x reevaluate {algo.reevaluate} '
                         f'= {rows:,} rollouts of {algo.dim} parameters would hold '
                         f'{rows * algo.dim * 8 / 2 ** 20:,.0f} MiB; a run asks at most '
                         f'{MAX_BATCH_BYTES >> 20} MiB of parameter vectors a batch (fewer '
                         'samples, or fewer rollouts each)')
    return algo


# The most a batch's parameter vectors may hold (3.3 million rollouts at 10 parameters):
# a run that asks more is refused before it starts, not ended by a MemoryError.
MAX_BATCH_BYTES = 256 << 20


class IterationObserver(Protocol):
    """What run() tells of a run's iterations, for the work beside the learning (a
    checkpoint, progress, a trace): told(algorithm) after each tell, with what the
    iteration came to; sent() once the next batch is out, and once when the run ends
    (also when a batch fails), for the work that needs only what was known at the tell,
    done while the simulators work."""

    def told(self, algorithm: EpisodicSearch) -> None: ...

    def sent(self) -> None: ...


class EachIteration:
    """An observer that hears of each iteration, and has no work to do while a batch is
    out: told(algorithm) calls heard(algorithm)."""

    def __init__(self, heard: Callable[[EpisodicSearch], None]):
        self.heard = heard

    def told(self, algorithm: EpisodicSearch) -> None:
        self.heard(algorithm)

    def sent(self) -> None:
        pass


def run(algorithm: EpisodicSearch, evaluator: Evaluator,
        observer: IterationObserver | None = None, should_stop=None) -> dict:
    """Drive an ask/tell algorithm until it stops, and return its stop() dict.

    Each batch goes to evaluator.submit(rows, seeds, targets) (throw_protocols.Evaluator):
    the model's BatchEvaluator in-process, or a FanOutEvaluator over the simulators'
    service; the same seed gives the same run through either. Each row carries its seed
    (row_seeds: from the run's seed and the row's place in the run, so that a noisy
    model's run is the same over any servers, through a resume), and a contextual
    learner's rows their contexts. Each sample is evaluated algorithm.reevaluate times,
    its returns and landings averaged over the rollouts that did not fail, and its
    failed rows told as such. While a batch is out, the algorithm's precompute(thetas)
    does the part of its next update that needs no returns (MORE's; the same numbers as
    the update would compute itself), and the observer its sent() work. should_stop()
    true ends the run early (between iterations).
    """
    try:
        while not algorithm.stop() and not (should_stop and should_stop()):
            thetas = learner_call(algorithm, 'ask')
            rows = np.repeat(thetas, algorithm.reevaluate, axis=0)
            seeds = row_seeds(algorithm.seed, algorithm.evaluations, len(rows))
            contexts = algorithm.asked_contexts
            targets = None if contexts is None else np.repeat(contexts, algorithm.reevaluate,
                                                              axis=0)
            batch = evaluator.submit(rows, seeds, targets)
            if observer is not None:
                observer.sent()
            learner_call(algorithm, 'precompute', thetas)
            got = batch.result()
            learner_call(algorithm, 'tell', thetas, *averaged(got, algorithm.reevaluate),
                         rollouts=len(rows))
            if observer is not None:
                observer.told(algorithm)
    finally:
        if observer is not None:
            observer.sent()
    return algorithm.stop()


class LearnerError(Exception):
    """The learner itself failed (its ask() or tell() raised, or ask() gave what is not a
    batch of its vectors): the text names it, the iteration and what went wrong."""


def learner_call(algorithm: EpisodicSearch, method: str, *args, **kw):
    """algorithm.ask() or .tell(...), any exception of it a LearnerError; an ask() that is
    not (num_samples, dim) finite numbers one too, before any of it reaches a server."""
    iteration = len(algorithm.history) + 1
    try:
        out = getattr(algorithm, method)(*args, **kw)
    except Exception as exc:  # noqa: BLE001 - a learner's fault of any kind ends its run
        raise LearnerError(f'{algorithm.name}.{method}() failed in iteration {iteration}: '
                           f'{type(exc).__name__}: {exc}') from exc
    if method == 'ask':
        shape = np.shape(out)
        if len(shape) != 2 or shape[1] != algorithm.dim or not shape[0]:
            raise LearnerError(f'{algorithm.name}.ask() in iteration {iteration} gave an array '
                               f'of shape {shape}, not rows of its {algorithm.dim} parameters')
        out = np.asarray(out, dtype=float)
        if not np.isfinite(out).all():
            raise LearnerError(f'{algorithm.name}.ask() in iteration {iteration} gave rows that '
                               'are not finite (NaN or inf): its distribution broke down')
    return out


def row_seeds(run_seed: int, first: int, count: int, stream: int = 0) -> np.ndarray:
    """The seeds of rows first ... first + count - 1 of a run (each row's place among
    every rollout the run asked for, streams apart: 0 the learning's, 1 the final
    policy's evaluations): splitmix64 of the run's seed, the stream and the place, so
    that each row's seed is its own however the run is cut into batches."""
    index = np.arange(first, first + count, dtype=np.uint64)
    with np.errstate(over='ignore'):
        x = (np.uint64(run_seed) << np.uint64(32)) ^ (np.uint64(stream) << np.uint64(60)) ^ index
        x = x + np.uint64(0x9E3779B97F4A7C15)
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return x ^ (x >> np.uint64(31))


def averaged(got, repeats: int):
    """(rewards, landings, failed) of N samples from their N * repeats rows: the means
    over each sample's rollouts that did not fail (a sample fails when all did)."""
    rewards, landings, failed = got.rewards, got.ball_final, got.failed
    if repeats == 1:
        return rewards, landings, failed
    ok = ~failed.reshape(-1, repeats)
    count = np.maximum(ok.sum(axis=1), 1)
    with np.errstate(over='ignore', invalid='ignore'):
        mean = np.where(ok, rewards.reshape(-1, repeats), 0.0).sum(axis=1) / count
        where = np.where(ok[:, :, None], landings.reshape(-1, repeats, landings.shape[-1]), 0.0)
        landing = where.sum(axis=1) / count[:, None]
    return mean, landing, ~ok.any(axis=1)


def constructor_default(name: str, hyperparameter: str):
    """The default of an argument of algorithm `name`'s constructor (COMMON included)."""
    import inspect

    for cls in ALGORITHMS[name].__mro__:
        found = inspect.signature(cls.__init__).parameters.get(hyperparameter)
        if found is not None and found.default is not inspect.Parameter.empty:
            return found.default
    raise KeyError(f'{name} takes no {hyperparameter}')


def owners(hyperparameter: str) -> tuple[str, ...]:
    """The built-in algorithms that take a hyperparameter, in registry order (a plugin's
    hyperparameters are its own: interface.py names them after it)."""
    return tuple(name for name in BUILT_IN if hyperparameter in hyperparameters(name))

