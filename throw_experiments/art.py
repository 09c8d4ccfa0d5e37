"""Runtimes to a target, as the black-box optimisation community counts them (COCO).

A trial's trace is its best return so far after each batch it evaluated (an
iteration of a learner, one call of a baseline), with the evaluations spent up to
then. For a target regret Δ = R* - R, a trial's runtime is the evaluations up to
the first batch that reached R* - Δ (a batch is counted whole: the robot ran all
of it), or, if it never did, every evaluation it spent. Then

    aRT = (sum of the runtimes of all trials) / (number of trials that reached it),

infinite when none did, and shown with that success count. The same in
iterations (batches) is the figure that sets wall time when one batch is fanned
out over several simulators. The ECDF over (trial, target) pairs is the fraction
reached within a given number of evaluations.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from throw_sim.model import OPTIMUM

# The default model's optimum R* (throw_sim.model.OPTIMUM), and the regrets the tables report.
R_STAR = OPTIMUM
TARGETS = (10.0, 1.0, 0.1, 0.01, 0.001)


@dataclass(frozen=True)
class Trace:
    """One trial: cumulative evaluations and best return so far after each batch."""

    evaluations: tuple[int, ...]
    best: tuple[float, ...]
    # how far the trial's best throw landed from the target (m), where it is known
    miss: float | None = None

    @classmethod
    def of_batches(cls, batch_sizes, batch_best, miss: float | None = None) -> 'Trace':
        """From each batch's size and its best return (non-finite counts as no progress)."""
        sizes = np.asarray(batch_sizes, dtype=int)
        best = np.asarray([r if r is not None and math.isfinite(r) else -math.inf
                           for r in batch_best], dtype=float)
        if sizes.shape != best.shape or (sizes <= 0).any():
            raise ValueError('a trace needs one positive batch size per batch best')
        return cls(tuple(int(n) for n in np.cumsum(sizes)),
                   tuple(float(b) for b in np.maximum.accumulate(best)), miss)

    @property
    def spent(self) -> int:
        return self.evaluations[-1] if self.evaluations else 0

    def first_reach(self, target_return: float) -> tuple[int, int] | None:
        """(evaluations, batches) up to the first batch at or above target_return."""
        for i, best in enumerate(self.best):
            if best >= target_return:
                return self.evaluations[i], i + 1
        return None


@dataclass(frozen=True)
class Runtime:
    """aRT of one configuration for one target, in evaluations and in batches."""

    target: float
    successes: int
    trials: int
    art_evaluations: float
    art_batches: float
    runtimes: tuple[int | None, ...]  # evaluations of each successful trial, None otherwise


def average_runtime(traces, target: float, r_star: float = R_STAR) -> Runtime:
    """COCO's aRT of `traces` for regret target Δ = target (see the module doc)."""
    if not traces:
        raise ValueError('aRT needs at least one trial')
    goal = r_star - target
    hits = [trace.first_reach(goal) for trace in traces]
    successes = sum(h is not None for h in hits)
    spent = sum(h[0] if h else t.spent for h, t in zip(hits, traces))
    batches = sum(h[1] if h else len(t.evaluations) for h, t in zip(hits, traces))
    return Runtime(target, successes, len(traces),
                   spent / successes if successes else math.inf,
                   batches / successes if successes else math.inf,
                   tuple(h[0] if h else None for h in hits))


def ecdf(runtimes: list[Runtime], budgets) -> np.ndarray:
    """Fraction of (trial, target) pairs reached within each budget (evaluations)."""
    reached = np.array([r for rt in runtimes for r in rt.runtimes if r is not None], dtype=float)
    pairs = sum(rt.trials for rt in runtimes)
    budgets = np.asarray(budgets, dtype=float)
    return np.array([(reached <= b).sum() / pairs for b in budgets]) if pairs else \
        np.zeros(budgets.size)


def format_art(value: float, successes: int, trials: int) -> str:
    """'1011 (15/15)' or '– (0/15)', as the tables print it."""
    shown = '–' if math.isinf(value) else f'{value:.0f}'
    return f'{shown} ({successes}/{trials})'
