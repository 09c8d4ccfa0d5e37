"""`make bench`'s figures of the learners' own cost: each learner's work per iteration
(ask and tell of a batch of 25, the rollouts left out) at d = 10, 30, 70 and 200, beside
pycma's at the same d, and the growth exponent of each over d."""
from __future__ import annotations

import statistics
import time

import numpy as np

from bench.common import ROWS, report

DIMENSIONS = (10, 30, 70, 200)
BATCH = 25
LEARNERS = ('em', 'pg', 'pg_sigma', 'npg', 'reps', 'cmaes', 'more', 'dmore', 'gn')
# The targets: every learner's update at 70 dimensions, and those of the
# model-based learners at the homework's 10.
TARGET_MS = {70: 10.0}
TARGET_AT_10_MS = {'more': 2.0, 'dmore': 2.0, 'gn': 1.5}
# A learner whose update starts later than this many batches is not timed there.
MAX_WARM = 60


class Bowl:
    """A return the learners can work on at any d: R = -(theta - t)^T H (theta - t) / 1000
    with H well conditioned, and a landing (for gn) b = 0.1 sin((theta - t) / 100) of the
    first two coordinates: not a quadratic in theta, as the throw's (trigonometric in the
    joint angles) is not. A landing that is one (linear, or bent by |theta - t|^2) lies in
    the span of gn's quadratic terms, makes its reward model singular, which the throw's
    is not, and would time its least-norm fallback instead of its update."""

    def __init__(self, d: int):
        rng = np.random.default_rng(d)
        a = rng.normal(size=(d, d))
        self.hessian = a @ a.T / d + np.eye(d)
        self.target = rng.normal(0.0, 50.0, d)

    def evaluate(self, thetas):
        z = np.asarray(thetas) - self.target
        return -np.einsum('ni,ij,nj->n', z, self.hessian, z) * 1e-3, 0.1 * np.sin(z[:, :2] / 100)


class Throw:
    """The homework's throw with d / 2 basis functions a joint (5 at d = 10), exact, from
    the fast evaluator."""

    def __init__(self, d: int):
        from throw_sim.model import NUM_JOINTS, BatchEvaluator, ThrowConfig

        if d % NUM_JOINTS:
            raise ValueError(f'the throw has {NUM_JOINTS} joints: {d} parameters do not divide')
        self.evaluator = BatchEvaluator(ThrowConfig(basis=d // NUM_JOINTS))

    def evaluate(self, thetas):
        got = self.evaluator.evaluate(thetas)
        return got[0], got[1]


def timed(ask, tell, d: int, iterations: int, warm: int, problem=Bowl, mean=False,
          precompute=None, pause: float = 0.0):
    """The median over iterations (after `warm` of them; with `mean`, (median, mean) of
    the same iterations) of one ask(), precompute(thetas) if given (a run's, while the
    batch is out: the learner's work all the same) and tell(thetas, rewards, landings)
    on `problem` (the bowl) of d dimensions, its rollouts left out; `pause` s slept
    before each tell, as a run waits for its batch, not counted."""
    bowl = problem(d)
    times = []
    for i in range(warm + iterations):
        start = time.perf_counter()
        thetas = ask()
        if precompute is not None:
            precompute(thetas)
        asked = time.perf_counter()
        rewards, landings = bowl.evaluate(thetas)
        if pause:
            time.sleep(pause)
        told = time.perf_counter()
        tell(thetas, rewards, landings)
        if i >= warm:
            times.append((asked - start) + (time.perf_counter() - told))
    return (statistics.median(times), statistics.mean(times)) if mean else statistics.median(times)


def iteration_seconds(name: str, d: int, iterations: int, warm: int, problem=Bowl,
                      mean=False, pause: float = 0.0):
    """One of the project's learners, a batch of 25 (timed's figure, or figures)."""
    from throw_learner.algorithms import make_algorithm

    algo = make_algorithm(name, dim=d, seed=0, num_samples=BATCH, max_iterations=10 ** 9,
                          tolerance=0.0)
    return timed(algo.ask, algo.tell, d, iterations, warm, problem, mean,
                 getattr(algo, 'precompute', None), pause)


def pycma_seconds(d: int, iterations: int, warm: int, problem=Bowl) -> float:
    """pycma's ask and tell of a population of 25 (it minimises: the negative return)."""
    import cma

    es = cma.CMAEvolutionStrategy(np.zeros(d), 100.0,
                                  {'popsize': BATCH, 'seed': 1, 'verbose': -9})
    return timed(lambda: np.array(es.ask()), lambda xs, rewards, _b: es.tell(list(xs), list(-rewards)),
                 d, iterations, warm, problem)


def growth(seconds: dict) -> float:
    """The exponent k of t ~ d^k, by least squares over log t and log d."""
    d = np.log(np.array(list(seconds)))
    t = np.log(np.array(list(seconds.values())))
    return float(np.polyfit(d, t, 1)[0])


def model_start(name: str, d: int) -> int:
    """The batches of 25 before a learner's update is the one it runs from then on: MORE's
    and dmore's until their pool is full (its cost grows with the pool), gn's until its
    samples hold its reward model's terms (and 5 more; it draws around its mean before)."""
    from throw_learner.algorithms import make_algorithm

    algo = make_algorithm(name, dim=d, seed=0, num_samples=BATCH)
    if name == 'gn':
        return -(-(algo.reward_terms() + 5) // BATCH)
    return int(getattr(algo, 'pool', 0))


def bench_learner_cost(quick):
    iterations, warm = (5, 8) if quick else (15, 12)
    pycma = {d: pycma_seconds(d, iterations, warm) for d in DIMENSIONS}
    pycma_growth = growth(pycma)
    for name in LEARNERS:
        seconds = {}
        for d in DIMENSIONS:
            target = TARGET_MS.get(d)
            if d == 10 and name in TARGET_AT_10_MS:
                target = TARGET_AT_10_MS[name]
            start = model_start(name, d)
            if start > MAX_WARM:
                # timed before its first model, its update would be a draw and look free
                ROWS.append((f'{name} update at d = {d}: not timed, its first model needs '
                             f'{start * BATCH} rollouts', '', '', '', '',
                             f'MISSES target (<= {target:g} ms)' if target else ''))
                print(f'{name} at d = {d}: not timed (its first model after {start} batches)',
                      flush=True)
                continue
            seconds[d] = iteration_seconds(name, d, iterations, max(warm, start + 2))
            report(f'{name} update at d = {d}, batch {BATCH}, rollouts left out', seconds[d] * 1e3,
                   'ms', f'pycma\'s ask and tell at d = {d}', pycma[d] * 1e3, target=target,
                   higher_is_better=False)
        exponent = growth(seconds)
        ROWS.append((f'{name} update: growth exponent over d = {", ".join(map(str, seconds))}',
                     f'd^{exponent:.2f}', 'pycma\'s', f'd^{pycma_growth:.2f}', '', ''))
        print(f'{name}: time ~ d^{exponent:.2f} (pycma d^{pycma_growth:.2f})', flush=True)


def bench_throw_cost(quick):
    """The model-based learners' update on the throw itself (d = 10), and gn's at more
    weights, whose returns its reward model explains (the bowl's it does not: there it
    folds every batch), over a run's 100 iterations from their first model on: the
    median, against pycma's on the throw of the same d, and the mean, which holds gn's
    costlier first steps (far from the optimum, where its landing model bends most)."""
    iterations = 30 if quick else 100
    pycma = {d: pycma_seconds(d, iterations, 0, Throw) for d in (10, *THROW_DIMENSIONS)}
    for name in TARGET_AT_10_MS:
        throw_row(name, 10, iterations, pycma[10], TARGET_AT_10_MS[name])
    for d in THROW_DIMENSIONS:
        throw_row('gn', d, iterations, pycma[d], TARGET_MS.get(d))
    cold_row('gn', iterations)


# the learning loop's wait for a batch of 25 over 8 simulators of 4 ms a rollout
LOOP_WAIT = 0.016


def cold_row(name: str, iterations: int, pause: float = LOOP_WAIT) -> None:
    """A learner's update on the throw at d = 10 after a pause (default: the loop's wait
    for its batch), against the same updates back to back: what the learning loop's
    figure holds of it here (docs/bench.md)."""
    warm = model_start(name, 10)
    # alternated, so that both see the same minutes of a shared machine
    hot, cold = [], []
    for _ in range(3):
        hot.append(iteration_seconds(name, 10, iterations, warm, Throw))
        cold.append(iteration_seconds(name, 10, iterations, warm, Throw, pause=pause))
    report(f'{name} update on the throw (d = 10) {pause * 1e3:g} ms after its batch went out '
           '(as in the learning loop), median', statistics.median(cold) * 1e3, 'ms',
           'the same updates back to back', statistics.median(hot) * 1e3, higher_is_better=False)


# the sizes gn is also timed at on the throw
THROW_DIMENSIONS = (30, 70)


def throw_row(name: str, d: int, iterations: int, pycma: float, target) -> None:
    """One learner's update on the throw of d / 2 basis functions a joint, as
    bench_throw_cost times it, against pycma's seconds there."""
    median, mean = iteration_seconds(name, d, iterations, model_start(name, d), Throw, mean=True)
    report(f'{name} update on the throw (d = {d}), batch {BATCH}, rollouts left out, median',
           median * 1e3, 'ms', f'pycma\'s ask and tell on the throw (d = {d})', pycma * 1e3,
           target=target, higher_is_better=False)
    ROWS.append((f'  {name} on the throw (d = {d}): the mean over those {iterations} iterations',
                 f'{mean * 1e3:.3g} ms', '', '', '', ''))
    print(f'{name} on the throw at d = {d}: median {median * 1e3:.3g} ms, '
          f'mean {mean * 1e3:.3g} ms', flush=True)
