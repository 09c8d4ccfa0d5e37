"""gn's models (docs/theory.md 6c), apart from its step (gn.py): the reward model's least
squares, folded a batch at a time (RewardFit); the landing model; and the model return
they make together (ModelReturn). Every tuning constant of gn and cgn is here, each
with its reason.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from throw_learner.algorithms.quadratic import (block_features, block_quadratic_of, block_size,
                                                 fold_rows, least_squares, quadratic_features,
                                                 quadratic_of, quadratic_size, solve_factor)

# ---- tuning, with reasons

# gn's first spread of θ, DMP weights' scale; its landing model's pool, in iterations
# (picked on the tuning seeds 100-114: docs/experiments.md).
DEFAULT_SIGMA = 100.0
DEFAULT_POOL = 4
# Samples beyond the reward model's terms before it is first fitted: its least squares
# then has residuals to spare, and one failed row does not leave it singular.
MODEL_MARGIN = 5
# The landing model is a quadratic once the pool holds this many times its terms (its
# fit then averages over several samples a term), linear before.
QUADRATIC_LANDING = 1.2
# The trust region: a step that lost return halves the radius (SHRINK), one that gained
# as the model said, out to the radius, triples it (GROW); below POOR_RATIO of the
# predicted gain it shrinks to SHRINK x the step, above GOOD_RATIO it grows. The radius
# never falls below MIN_RADIUS (a run converged stays able to move).
SHRINK, GROW = 0.5, 3.0
POOR_RATIO, GOOD_RATIO = 0.25, 0.75
MIN_RADIUS = 1e-9
# The next draws' spread, as a fraction of the step (they must see the model's next
# region, not the whole of the last one), and never below MIN_SPREAD.
SPREAD_OF_STEP = 0.1
MIN_SPREAD = 1e-3
# Under noise, the draws' spread moves the landing by at least this many times the
# landing model's residual, so that its slopes stand out of the noise.
SIGNAL_TO_NOISE = 5.0
# The reward model's effort is one quadratic of all of theta while it has at most this
# many terms (theta in R^10: the homework's runs as they were measured), a sum of one
# per joint (AUTO_BLOCKS, the arm's two) above.
FULL_EFFORT_TERMS = 66
AUTO_BLOCKS = 2
# A model of more terms than R^10's full one is folded by a QR update and solved by back
# substitution, and a batch it already explains is not folded (theory.md 6c); R^10's
# stays the QR of its whole stack, its runs as they were measured.
LARGE_MODEL = quadratic_size(10) + 3
# explained: no row's residual above this many roundings of the largest return folded
EXPLAINED = 1e4
# SLSQP's iterations before Newton's method takes over (a model with a Hessian); a
# model without one (cgn's) is SLSQP's for SEARCH_TO_THE_END.
SEARCH_ITERATIONS = 15
SEARCH_TO_THE_END = 200


def effort_blocks(dim: int, blocks, full_terms: int = FULL_EFFORT_TERMS,
                  auto: int = AUTO_BLOCKS) -> int:
    """The blocks of theta whose efforts add (gn's `blocks`; 0: one while a quadratic of
    all of theta has at most full_terms terms, else `auto` where they divide theta)."""
    if isinstance(blocks, bool) or not isinstance(blocks, int) or blocks < 0 \
            or (blocks and dim % blocks):
        raise ValueError(f'blocks must be a whole number that divides the {dim} parameters '
                         f'(0: the default), got {blocks!r}')
    if blocks:
        return blocks
    return 1 if quadratic_size(dim) <= full_terms or dim % auto else auto


def last_pool(samples, landings, batch_sizes, pool: int) -> tuple[np.ndarray, np.ndarray]:
    """The rows of samples and landings of the last `pool` batches (of batch_sizes)."""
    recent = int(batch_sizes[-pool:].sum())
    return samples[len(samples) - recent:], landings[len(landings) - recent:]


@dataclass
class Samples:
    """What gn's models are fitted to: every sample that ended well, its return and its
    landing, and how many of them each batch gave."""

    thetas: np.ndarray
    returns: np.ndarray
    landings: np.ndarray
    batch_sizes: np.ndarray


@dataclass
class RewardFit:
    """The reward model's least squares so far, kept as the R factor of the QR of
    [terms | returns]: its frame (centre, scale) fixed by the batches up to the first
    with samples enough for a model (a quadratic in any frame spans the same functions),
    then one batch folded in at a time. The folds follow the batches, not the calls, so
    a run restored from its state refits it bit for bit."""

    first: int  # the batches the frame is fixed by
    batches: int  # the batches folded so far
    rows: int  # the samples folded so far
    centre: np.ndarray
    scale: float
    largest: float  # the largest |return| folded
    factor: np.ndarray
    coef: np.ndarray | None = None  # solved once a fold

    def coefficients(self, large: bool) -> np.ndarray:
        if self.coef is None:
            factor = self.factor
            self.coef = solve_factor(factor, factor.shape[1] - 1, triangular=large)[:, 0]
        return self.coef

    def explains(self, batch: np.ndarray, roundings: float) -> bool:
        """Whether the fit predicts the batch's returns to within `roundings` roundings
        of the largest return folded. Rows with no residual leave a least squares where
        it is, so such a batch need not be folded: the effort is exactly quadratic, and
        on this model the fit is exact once it has its terms' samples, until noise or a
        model it does not span (MuJoCo's arm)."""
        residual = batch[:, :-1] @ self.coefficients(True) - batch[:, -1]
        return float(np.abs(residual).max(initial=0.0)) \
            <= roundings * np.finfo(float).eps * self.largest


def reward_rows(samples: Samples, fit: RewardFit, blocks: int, start: int, end: int):
    """[quadratic terms of z, |b|^2, b, R] of samples start..end, z in fit's frame."""
    z = (samples.thetas[start:end] - fit.centre) / fit.scale
    b = samples.landings[start:end]
    return np.hstack([block_features(z, blocks), np.einsum('ij,ij->i', b, b)[:, None], b,
                      samples.returns[start:end, None]])


def reward_fit(samples: Samples, fit: RewardFit | None, blocks: int, terms: int) -> RewardFit:
    """The reward model's fit of every sample so far (`terms` its terms), from `fit` (the
    one of fewer batches, or None) with the batches since folded in."""
    sizes, rows = samples.batch_sizes, len(samples.thetas)
    if int(np.sum(sizes)) != rows:  # samples set by hand: one batch
        sizes = np.array([rows])
    first = min(int(np.searchsorted(np.cumsum(sizes), terms + MODEL_MARGIN)) + 1, len(sizes))
    large = terms > LARGE_MODEL
    if fit is None or fit.first != first or fit.rows > rows:
        head = int(sizes[:first].sum())
        x = samples.thetas[:head]
        fit = RewardFit(first, first, head, x.mean(axis=0), max(float(x.std()), 1e-300),
                        float(np.abs(samples.returns[:head]).max(initial=0.0)), np.zeros((0, 0)))
        fit.factor = np.linalg.qr(reward_rows(samples, fit, blocks, 0, head), mode='r')
    while fit.batches < len(sizes):
        end = fit.rows + int(sizes[fit.batches])
        batch = reward_rows(samples, fit, blocks, fit.rows, end)
        if not large:
            fit.factor, fit.coef = np.linalg.qr(np.vstack([fit.factor, batch]), mode='r'), None
        elif not fit.explains(batch, EXPLAINED):
            fit.factor, fit.coef = fold_rows(fit.factor, batch), None
            fit.largest = max(fit.largest, float(np.abs(batch[:, -1]).max(initial=0.0)))
        fit.batches, fit.rows = fit.batches + 1, end
    fit.coefficients(large)
    return fit


def reward_model(fit: RewardFit, dim: int, blocks: int, mean: np.ndarray):
    """(A, a, alpha, beta) of R ~ s^T A s + a^T s + alpha |b|^2 + beta^T b + const, with
    s the step from the mean."""
    k = block_size(dim, blocks)
    quad, lin, _ = block_quadratic_of(fit.coef[:k] / np.r_[np.full(k - dim - 1, fit.scale ** 2),
                                                          np.full(dim, fit.scale), 1.0],
                                      dim, blocks)
    return quad, 2.0 * quad @ (mean - fit.centre) + lin, fit.coef[k], fit.coef[k + 1:]


def landing_model(samples: Samples, pool: int, mean: np.ndarray):
    """(C, J, b0) of b ~ (s^T C_i s)_i + J s + b0, s the step from the mean, by least
    squares over the last `pool` iterations' samples: a quadratic once they are
    QUADRATIC_LANDING times its terms, linear before."""
    dim = mean.size
    recent = int(samples.batch_sizes[-pool:].sum())
    near, outcome = samples.thetas[-recent:] - mean, samples.landings[-recent:]
    width = max(float(np.sqrt(np.mean(near ** 2))), 1e-300)
    w = near / width
    if recent >= QUADRATIC_LANDING * quadratic_size(dim):
        coef = least_squares(quadratic_features(w), outcome)
        parts = [quadratic_of(c, dim) for c in coef.T]
        return (np.array([p[0] for p in parts]) / width ** 2,
                np.array([p[1] for p in parts]) / width, np.array([p[2] for p in parts]))
    coef = least_squares(np.hstack([w, np.ones((recent, 1))]), outcome)
    return np.zeros((outcome.shape[1], dim, dim)), coef[:-1].T / width, coef[-1]


class ModelReturn:
    """gn's model return m(s) = s^T A s + a^T s + alpha |b(s)|^2 + beta^T b(s) of a step s,
    with the quadratic landing b(s) = (s^T C_k s)_k + J s + b0: a quartic in s."""

    def __init__(self, quad, grad_q, alpha, beta, curv, jac, at):
        self.quad, self.grad_q, self.alpha, self.beta = quad, grad_q, alpha, beta
        self.curv, self.jac, self.at = curv, jac, at
        self.twice_quad = 2.0 * quad  # the gradient's, made once: every call needs it

    def landing(self, step):
        """b(s) and its Jacobian."""
        bent = self.curv @ step  # (k, d): C_k s
        return bent @ step + self.jac @ step + self.at, 2.0 * bent + self.jac

    def __call__(self, step):
        """m(s) and its gradient."""
        value, gradient, _ = self.expanded(step)
        return value, gradient

    def expanded(self, step):
        """m(s), its gradient, and what m's Hessians at s are made of (hessians() takes
        it): Newton's method asks for both at each point it reaches."""
        landing, d_landing = self.landing(step)
        value = step @ self.quad @ step + self.grad_q @ step + self.alpha * landing @ landing \
            + self.beta @ landing
        weights = 2.0 * self.alpha * landing + self.beta
        return value, self.twice_quad @ step + self.grad_q + d_landing.T @ weights, \
            (d_landing, weights)

    def hessians(self, parts):
        """(m's Hessian, its Gauss-Newton part: without the landing's own curvature) at
        the step whose expanded() gave `parts`."""
        d_landing, weights = parts
        gauss_newton = self.quad + self.alpha * d_landing.T @ d_landing
        return 2.0 * (gauss_newton + np.tensordot(weights, self.curv, axes=1)), 2.0 * gauss_newton

    def hessian(self, step, gauss_newton=False):
        """m's Hessian at s; gauss_newton: without the landing's own curvature."""
        return self.hessians(self.expanded(step)[2])[1 if gauss_newton else 0]
