"""Episodic policy-search algorithms as ask/tell objects, in the style of pycma, by
family (docs/theory.md): weighted maximum likelihood (em, reps), policy gradients (pg,
pg_sigma, npg), CMA-ES (cmaes), model-based relative entropy search (more, dmore) and
Gauss-Newton on the landing point (gn), and those other packages install
(plugins.py). This module holds the registry, the one factory and the loop that drives
any of them; base.py says what they share.
"""
from __future__ import annotations

from throw_learner.algorithms import plugins
from throw_learner.algorithms.base import (COMMON, MAX_DIM, MAX_SEED, EpisodicSearch,
                                           IterationRecord, safe_cholesky)
from throw_learner.algorithms.cmaes import CMAES, cma_seeding
from throw_learner.algorithms.gn import LandingGaussNewton
from throw_learner.algorithms.gradients import LearnedSigmaPG, NaturalPG, PolicyGradient
from throw_learner.algorithms.more import MORE, DecoupledMORE
from throw_learner.algorithms.weighted_ml import EM, REPS

__all__ = ['ALGORITHMS', 'BUILT_IN', 'CMAES', 'COMMON', 'EM', 'MAX_DIM', 'MAX_SEED', 'MORE',
           'PLUGINS', 'REFUSED', 'REPS', 'DecoupledMORE', 'EpisodicSearch', 'IterationRecord',
           'LandingGaussNewton', 'LearnedSigmaPG', 'NaturalPG', 'PolicyGradient', 'cma_seeding',
           'constructor_default', 'hyperparameters', 'make_algorithm', 'owners', 'run',
           'safe_cholesky']

BUILT_IN = {cls.name: cls for cls in (EM, PolicyGradient, LearnedSigmaPG, NaturalPG, REPS, CMAES,
                                      MORE, DecoupledMORE, LandingGaussNewton)}
# Learners installed by other packages (plugins.py), and why others were refused.
PLUGINS, REFUSED = plugins.load(BUILT_IN)
ALGORITHMS = {**BUILT_IN, **PLUGINS}


def hyperparameters(name: str) -> tuple[str, ...]:
    """The names of an algorithm's own hyperparameters (what its constructor takes
    besides COMMON), in the constructor's order."""
    if name in REFUSED:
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
    return ALGORITHMS[name](**params)


def run(algorithm: EpisodicSearch, evaluator, on_iteration=None, should_stop=None) -> dict:
    """Drive an ask/tell algorithm until it stops, and return its stop() dict.

    evaluator.evaluate(thetas) -> (rewards, ball_final) is the model's BatchEvaluator
    in-process or a FanOutEvaluator over the simulators' service: the same seed gives
    the same run through either. on_iteration(algorithm) is called after every tell;
    should_stop() true ends the run early (between iterations).

    An evaluator with submit(thetas) -> a batch whose result() waits for it lets the
    run overlap: whatever on_iteration returns, if not None, is called once the next
    batch is out (or when the run ends), so that work which needs only what was known
    at the tell (writing a checkpoint, publishing progress) is done while the
    simulators work. It is always called, also when the batch fails.
    """
    submit = getattr(evaluator, 'submit', None)
    later = None
    try:
        while not algorithm.stop() and not (should_stop and should_stop()):
            thetas = algorithm.ask()
            batch = submit(thetas) if submit is not None else None
            if later is not None:
                due, later = later, None
                due()
            rewards, ball_final = batch.result() if batch is not None \
                else evaluator.evaluate(thetas)
            algorithm.tell(thetas, rewards, ball_final)
            if on_iteration is not None:
                later = on_iteration(algorithm)
    finally:
        if later is not None:
            later()
    return algorithm.stop()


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

