"""Weighted maximum likelihood (docs/theory.md 1 and 5): each iteration reweights the
samples by their returns and fits the new Gaussian to them. EM takes its temperature
from the batch's spread of returns (the homework's rule); REPS takes it from the
dual of a KL bound.
"""
from __future__ import annotations

import math

import numpy as np

from throw_learner.algorithms.base import EpisodicSearch, initial_sigma, require_positive


def exponential_weights(rewards: np.ndarray, log_weights) -> np.ndarray:
    """Normalised weights exp(log_weights(R)) of the finite returns; a non-finite return
    gets none, and a batch with no finite return is weighted uniformly."""
    finite = np.isfinite(rewards)
    if not finite.any():
        return np.full(rewards.size, 1.0 / rewards.size)
    w = np.zeros(rewards.size)
    w[finite] = np.exp(log_weights(rewards[finite]))
    return w / w.sum()


def weighted_gaussian_fit(thetas: np.ndarray, w: np.ndarray):
    """The weighted maximum-likelihood mean and covariance of the samples."""
    mean = w @ thetas
    centred = thetas - mean
    return mean, (w[:, None] * centred).T @ centred


class EM(EpisodicSearch):
    """Reward-weighted maximum likelihood (the homework's EM), with the +I regulariser.

    beta = lam / (max R - min R), w_i ∝ exp((R_i - max R) beta);
    mean <- sum w_i theta_i; cov <- sum w_i (theta_i - mean)(theta_i - mean)^T + reg I.
    """

    name = 'em'
    ASK_DRAWS_ONLY = True

    DEFAULT_SIGMA = 1000.0  # the spec's Sigma0 = 1e6 I

    def __init__(self, dim, lam=7.0, sigma=0.0, reg=1.0, **kw):
        given = dict(dim=dim, lam=lam, sigma=sigma, reg=reg)
        sigma = initial_sigma(sigma, self.DEFAULT_SIGMA)
        require_positive(lam=lam)
        if not reg >= 0:
            raise ValueError(f'reg must be >= 0, got {reg}')
        super().__init__(np.zeros(dim), sigma ** 2 * np.eye(dim), given=given, **kw)
        self.lam = float(lam)
        self.reg = float(reg)

    def weights(self, rewards: np.ndarray) -> np.ndarray:
        """Normalised weights; -inf returns get none, equal returns share equally."""
        def log_weights(r):
            spread = r.max() - r.min()
            return np.zeros(r.size) if spread == 0 else (r - r.max()) * (self.lam / spread)

        return exponential_weights(rewards, log_weights)

    def _update(self, thetas, rewards, landings):
        self.mean, cov = weighted_gaussian_fit(thetas, self.weights(rewards))
        self.cov = cov + self.reg * np.eye(self.dim)


def reps_dual(eta, rewards, epsilon):
    """g(eta) = eta epsilon + eta log((1/N) sum exp(R_i/eta)), evaluated stably."""
    top = np.max(rewards)
    return eta * epsilon + top + eta * np.log(np.mean(np.exp((rewards - top) / eta)))


def reps_temperature(rewards, epsilon):
    """The eta minimising the REPS dual (scipy, over log eta)."""
    from scipy.optimize import minimize_scalar

    spread = float(np.max(rewards) - np.min(rewards))
    if not spread > 0:
        return math.inf
    lo, hi = math.log(spread) - 25.0, math.log(spread) + 25.0
    result = minimize_scalar(lambda log_eta: reps_dual(math.exp(log_eta), rewards, epsilon),
                             bounds=(lo, hi), method='bounded', options={'xatol': 1e-10})
    return math.exp(result.x)


class REPS(EpisodicSearch):
    """Episodic relative entropy policy search with a Gaussian, and the temperature
    from the dual: w_i ∝ exp(R_i / eta), eta = argmin g(eta), so the reweighted
    samples stay within KL epsilon of the old ones. The new Gaussian is the
    weighted maximum-likelihood fit, kept positive definite by a small jitter."""

    name = 'reps'
    ASK_DRAWS_ONLY = True
    SOLVERS = ('scipy.optimize',)
    DEFAULT_SIGMA = 1000.0
    STATE = {**EpisodicSearch.STATE, 'eta': 'number'}

    def __init__(self, dim, epsilon=0.5, sigma=0.0, **kw):
        given = dict(dim=dim, epsilon=epsilon, sigma=sigma)
        sigma = initial_sigma(sigma, self.DEFAULT_SIGMA)
        require_positive(epsilon=epsilon)
        super().__init__(np.zeros(dim), sigma ** 2 * np.eye(dim), given=given, **kw)
        self.epsilon = float(epsilon)
        self.eta = math.nan

    def weights(self, rewards):
        def log_weights(r):
            self.eta = reps_temperature(r, self.epsilon)
            return np.zeros(r.size) if math.isinf(self.eta) else (r - r.max()) / self.eta

        return exponential_weights(rewards, log_weights)

    def _update(self, thetas, rewards, landings):
        mean, cov = weighted_gaussian_fit(thetas, self.weights(rewards))
        cov = 0.5 * (cov + cov.T)
        jitter = 1e-10 * max(np.trace(cov) / self.dim, 1e-12)
        self.mean, self.cov = mean, cov + jitter * np.eye(self.dim)
