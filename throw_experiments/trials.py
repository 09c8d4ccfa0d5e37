"""One benchmark trial: a learner or one of pycma's baselines against an engine, for a
budget of rollouts, recorded as a trace (throw_experiments.art).

On the exact model a trace is the best return so far after each batch, unless it is
asked for the policy's. On a robot's model (noise, failures, limits: throw_sim.robot)
what a trial evaluated is noisy, so its quality is measured as COCO measures it on
noisy functions: after each iteration, the noise-free return and landing of the
learner's current recommendation (its final policy; a baseline's mean), evaluated
in-process and not counted as a rollout. That is the policy's quality, on any model.
"""
from __future__ import annotations

import math

import numpy as np

from throw_experiments.art import Trace
from throw_learner.algorithms import EachIteration, cma_seeding, make_algorithm, row_seeds, run
from throw_protocols import EvaluatesAtOnce
from throw_sim.engines import engine_for
from throw_sim.model import NUM_BASIS, ThrowConfig

# The baselines that are pycma's, not the learner registry's, and their spread's default.
BASELINES = ('pycma', 'lq_cma', 'uh_cma')
BASELINE_SIGMA = 100.0
# the seed stream of a baseline's rows (a learner's are its run's: algorithms.row_seeds)
BASELINE_STREAM = 3


class RecordingEvaluator(EvaluatesAtOnce):
    """An engine's evaluate(), keeping each batch's size and best return: a trace."""

    def __init__(self, engine: str = 'hw4', threads: int | None = None, basis: int = NUM_BASIS):
        self.model = engine_for(ThrowConfig(engine=engine, basis=basis), threads)
        self.sizes, self.best = [], []
        self.best_ball = None  # where the best throw so far landed

    def evaluate(self, thetas, seeds=None, targets=None):
        got = self.model.evaluate(np.atleast_2d(thetas), seeds, targets)
        rewards, ball = got
        self.sizes.append(len(rewards))
        best = int(np.argmax(rewards))
        if self.best_ball is None or rewards[best] > max(self.best):
            self.best_ball = ball[best]
        self.best.append(float(rewards[best]))
        return got

    def recommend(self, theta) -> None:
        """Nothing: on the exact model a trace is of the samples themselves."""

    @property
    def spent(self) -> int:
        return sum(self.sizes)

    def trace(self) -> Trace:
        target = np.asarray(self.model.cfg.target)
        miss = None if self.best_ball is None else float(np.linalg.norm(target - self.best_ball))
        return Trace.of_batches(self.sizes, self.best, miss)


class RobotEvaluator(EvaluatesAtOnce):
    """An engine's evaluate() on a robot's model (each row's seed the learner's, or a
    baseline's own), and the noise-free quality of each recommendation, as a trace."""

    def __init__(self, engine: str, robot: dict, seed: int, threads: int | None = None,
                 basis: int = NUM_BASIS):
        self.model = engine_for(ThrowConfig(engine=engine, basis=basis, **robot), threads)
        # no robot settings: the model is already the noise-free one
        self.clean = engine_for(ThrowConfig(engine=engine, basis=basis), threads) if robot \
            else self.model
        self.seed = seed
        self.spent, self.sizes, self.quality, self.miss = 0, [], [], None
        self._since = 0  # rollouts since the last recommendation

    def evaluate(self, thetas, seeds=None, targets=None):
        thetas = np.atleast_2d(thetas)
        if seeds is None:
            seeds = row_seeds(self.seed, self.spent, len(thetas), BASELINE_STREAM)
        got = self.model.evaluate(thetas, seeds, targets)
        self.spent += len(thetas)
        self._since += len(thetas)
        return got

    def recommend(self, theta) -> None:
        """The recommendation after the rollouts since the last one: its noise-free
        return, and where it lands."""
        if not self._since:
            return
        rewards, ball = self.clean.evaluate(np.asarray(theta, dtype=float)[None])
        self.sizes.append(self._since)
        self._since = 0
        self.quality.append(float(rewards[0]))
        self.miss = float(np.linalg.norm(np.asarray(self.clean.cfg.target) - ball[0]))

    def trace(self) -> Trace:
        if not self.sizes:
            return Trace((), (), None)
        return Trace.of_batches(self.sizes, self.quality, self.miss)


class MissEvaluator(RobotEvaluator):
    """Another arm's (a robot description's) evaluate(), and minus the landing miss (m)
    of each recommendation, as a trace."""

    def __init__(self, arm: str, seed: int, threads: int | None = None):
        from throw_sim.interface import robot_config

        self.model = self.clean = engine_for(robot_config(arm), threads)
        self.seed = seed
        self.spent, self.sizes, self.quality, self.miss = 0, [], [], None
        self._since = 0

    def recommend(self, theta) -> None:
        super().recommend(theta)
        if self.miss is not None and len(self.quality) == len(self.sizes) and self.quality:
            self.quality[-1] = -self.miss


def trial(entry, seed: int, budget: int, engine: str = 'hw4', threads: int | None = None,
          robot: dict | None = None, basis: int = NUM_BASIS, policy: bool = False,
          arm: str = '') -> Trace:
    """One trial of entry from its θ0 (0 unless it says), on `engine` (its rollouts on
    `threads` threads; None: one per core), on a robot's model where `robot` sets one,
    with `basis` functions a joint; its trace the quality of each recommendation where
    `policy` or a robot says, else of the best rollout so far; on another `arm`, minus
    each recommendation's landing miss."""
    if arm:
        evaluator = MissEvaluator(arm, seed, threads)
    elif robot or policy:
        evaluator = RobotEvaluator(engine, robot or {}, seed, threads, basis)
    else:
        evaluator = RecordingEvaluator(engine, threads, basis)
    dim = evaluator.model.cfg.num_params
    start = np.asarray(entry.start if entry.start is not None else np.zeros(dim))
    if entry.algorithm in BASELINES:
        {'pycma': pycma_default, 'lq_cma': lq_cma, 'uh_cma': uh_cma}[entry.algorithm](
            evaluator, seed, budget, entry.params['sigma'], start)
    else:
        algo = make_algorithm(entry.algorithm, dim=dim, seed=seed, num_samples=entry.num_samples,
                              max_iterations=10 ** 9, tolerance=0.0, noisy=bool(robot),
                              **entry.params)
        algo.start_at(start)
        run(algo, evaluator, EachIteration(lambda a: evaluator.recommend(a.final_policy)),
            should_stop=lambda: evaluator.spent >= budget)
    return evaluator.trace()


def cma_options(seed: int, budget: int) -> dict:
    return {**cma_seeding(seed), 'maxfevals': budget, 'tolflatfitness': 10 ** 9}


class Costs:
    """cma minimises: -R for each row. A non-finite return costs 1e300 (ranked last); a
    failed row costs the worst cost of a successful rollout so far (ranked last with it,
    and no 1e300 to wreck lq-CMA-ES's surrogate where limits stop many rows), 1e300
    before the first."""

    def __init__(self):
        self.worst = -math.inf

    def __call__(self, got) -> list[float]:
        rewards, failed = got.rewards, got.failed
        cost = np.where(np.isfinite(rewards), -rewards, 1e300)
        if (~failed).any():
            self.worst = max(self.worst, float(cost[~failed].max()))
        return list(np.where(failed, self.worst if math.isfinite(self.worst) else 1e300, cost))


def pycma_default(evaluator, seed: int, budget: int, sigma: float, start) -> None:
    """pycma's CMA-ES as it comes (its default population), minimising -R."""
    import cma

    es, costs = cma.CMAEvolutionStrategy(start, sigma, cma_options(seed, budget)), Costs()
    while evaluator.spent < budget and not es.stop():
        xs = es.ask()[:budget - evaluator.spent]
        got = evaluator.evaluate(np.array(xs))
        if len(xs) == es.popsize:
            es.tell(xs, costs(got))
            evaluator.recommend(es.mean)


def uh_cma(evaluator, seed: int, budget: int, sigma: float, start) -> None:
    """UH-CMA-ES: pycma's CMA-ES with its noise handler (cma.NoiseHandler), which
    re-evaluates some samples each iteration and, when their ranks change, raises the
    step size and the number of evaluations per sample."""
    import cma

    es = cma.CMAEvolutionStrategy(start, sigma, cma_options(seed, budget))
    handler, costs = cma.NoiseHandler(es.N, maxevals=[1, 1, 30]), Costs()

    def cost(x):
        return costs(evaluator.evaluate(np.asarray(x)[None]))[0]

    # the handler picks how many to re-evaluate with numpy's global generator: seeded
    # here for the trial, and given back as it was
    saved = np.random.get_state()
    np.random.seed(seed + 1)
    try:
        while evaluator.spent < budget and not es.stop():
            xs, fit = es.ask_and_eval(cost, evaluations=handler.evaluations)
            es.tell(xs, fit)
            es.sigma *= handler(xs, fit, cost, es.ask)
            evaluator.recommend(es.mean)
    finally:
        np.random.set_state(saved)


def lq_cma(evaluator, seed: int, budget: int, sigma: float, start) -> None:
    """cma.fmin_lq_surr2 (lq-CMA-ES: CMA-ES with a linear-quadratic surrogate), one
    evaluation per call of the objective."""
    import cma

    costs = Costs()

    def cost(x):
        if evaluator.spent >= budget:
            return math.inf  # never happens before maxfevals stops it; a guard
        return costs(evaluator.evaluate(np.asarray(x)))[0]

    # pycma's check of an injected candidate's length overflows to inf for one far out
    # (where a limit stops most rows) and takes inf as too long, which it is
    with np.errstate(over='ignore'):
        cma.fmin_lq_surr2(cost, start, sigma, cma_options(seed, budget),
                          callback=lambda es: evaluator.recommend(es.mean))
