"""Likelihood-ratio policy gradients (docs/theory.md 2 to 4): on the mean with a fixed
covariance (pg), on the mean and a learned diagonal sigma (pg_sigma), and the natural
gradient with a fixed KL step (npg).
"""
from __future__ import annotations

import math

import numpy as np

from throw_learner.algorithms.base import (EpisodicSearch, initial_sigma, or_default,
                                           require_positive)


class PolicyGradient(EpisodicSearch):
    """Likelihood-ratio gradient on the mean with a fixed covariance sigma^2 I.

    grad = (1/N) sum_i cov^-1 (theta_i - mean)(R_i - b), mean <- mean + alpha grad,
    with b = 0 (baseline 'none') or the batch's average return ('mean').
    """

    name = 'pg'
    ASK_DRAWS_ONLY = True
    BASELINES = ('none', 'mean')

    DEFAULT_ALPHA = 0.1  # the spec's
    DEFAULT_VARIANCE = 10.0  # the spec's Sigma = 10 I, exactly (sqrt(10)**2 is not 10)
    DEFAULT_SIGMA = math.sqrt(DEFAULT_VARIANCE)

    def __init__(self, dim, alpha=0.0, baseline='mean', sigma=0.0, **kw):
        given = dict(dim=dim, alpha=alpha, baseline=baseline, sigma=sigma)
        if baseline not in self.BASELINES:
            raise ValueError(f'baseline must be one of {self.BASELINES}, got {baseline!r}')
        alpha = or_default('alpha', alpha, self.DEFAULT_ALPHA)
        variance = initial_sigma(sigma, None)
        variance = self.DEFAULT_VARIANCE if variance is None else variance ** 2
        super().__init__(np.zeros(dim), variance * np.eye(dim), given=given, **kw)
        self.alpha = float(alpha)
        self.baseline = baseline

    def gradient(self, thetas, rewards) -> np.ndarray:
        b = np.mean(rewards) if self.baseline == 'mean' else 0.0
        scores = np.linalg.solve(self.cov, (thetas - self.mean).T).T
        return (scores * (rewards - b)[:, None]).mean(axis=0)

    def _update(self, thetas, rewards, landings):
        self.mean = self.mean + self.alpha * self.gradient(thetas, rewards)



class DiagonalGaussianSearch(EpisodicSearch):
    """A search distribution N(mean, diag(sigma^2)) whose sigma is learned, with a floor."""

    STATE = {**EpisodicSearch.STATE, 'sigma': 'spreads'}

    DEFAULT_SIGMA = 1.0

    def __init__(self, dim, sigma, sigma_min, given, **kw):
        sigma = initial_sigma(sigma, self.DEFAULT_SIGMA)
        require_positive(sigma_min=sigma_min)
        super().__init__(np.zeros(dim), sigma ** 2 * np.eye(dim), given=given, **kw)
        self.sigma = np.full(dim, float(sigma))
        self.sigma_min = float(sigma_min)

    def ask(self):
        return self.mean + self.sigma * self.rng.standard_normal((self.num_samples, self.dim))

    def scores(self, thetas):
        """d log pi / d mean and d log pi / d sigma of each sample, each (N, dim)."""
        d = thetas - self.mean
        return d / self.sigma ** 2, -1.0 / self.sigma + d ** 2 / self.sigma ** 3

    def set_sigma(self, sigma):
        self.sigma = np.maximum(sigma, self.sigma_min)
        self.cov = np.diag(self.sigma ** 2)


class LearnedSigmaPG(DiagonalGaussianSearch):
    """Policy gradient on the mean (as `pg`, mean baseline) that also learns the
    per-dimension standard deviations, with a floor sigma_min.

    The sigma step uses d log pi / d sigma_j = -1/sigma_j + (theta_j - mean_j)^2 / sigma_j^3
    through log sigma (a multiplicative step, sigma d/d sigma) and with the advantages
    divided by their spread: the returns move over five orders of magnitude during
    a run, and a raw sigma step small enough for the first iterations is too small
    to matter in the last ones.

    mean      <- mean + alpha (1/N) sum_i (theta_i - mean)/sigma^2 (R_i - b)
    log sigma <- log sigma + alpha_sigma (1/N) sum_i sigma d log pi_i/d sigma (R_i - b)/std(R)
    """

    name = 'pg_sigma'
    ASK_DRAWS_ONLY = True
    DEFAULT_SIGMA = PolicyGradient.DEFAULT_SIGMA  # the spec's Sigma = 10 I to start from
    DEFAULT_ALPHA = 0.4  # the spec's comparison: fixed sigma at the same alpha

    def __init__(self, dim, alpha=0.0, alpha_sigma=0.1, sigma=0.0, sigma_min=0.05,
                 **kw):
        given = dict(dim=dim, alpha=alpha, alpha_sigma=alpha_sigma, sigma=sigma,
                     sigma_min=sigma_min)
        alpha = or_default('alpha', alpha, self.DEFAULT_ALPHA)
        require_positive(alpha_sigma=alpha_sigma)
        super().__init__(dim, sigma, sigma_min, given, **kw)
        self.alpha = alpha
        self.alpha_sigma = float(alpha_sigma)

    def gradient(self, thetas, rewards):
        """The likelihood-ratio gradients with respect to the mean and to sigma."""
        adv = (rewards - np.mean(rewards))[:, None]
        g_mean, g_sigma = self.scores(thetas)
        return (g_mean * adv).mean(axis=0), (g_sigma * adv).mean(axis=0)

    def _update(self, thetas, rewards, landings):
        g_mean, g_sigma = self.gradient(thetas, rewards)
        spread = float(np.std(rewards)) or 1.0
        self.mean = self.mean + self.alpha * g_mean
        self.set_sigma(self.sigma * np.exp(self.alpha_sigma * self.sigma * g_sigma / spread))



class NaturalPG(DiagonalGaussianSearch):
    """Natural policy gradient with a fixed KL step.

    The Fisher information of N(mean, diag(sigma^2)) is diag(1/sigma^2) for the mean
    and diag(2/sigma^2) for sigma, so the natural gradient is g_nat = F^-1 g. The
    step Delta = sqrt(2 kl / (g^T F^-1 g)) g_nat moves the distribution by about
    kl nats whatever the scale of the returns.
    """

    name = 'npg'
    ASK_DRAWS_ONLY = True
    DEFAULT_SIGMA = 100.0

    def __init__(self, dim, kl=0.5, sigma=0.0, sigma_min=0.05, **kw):
        given = dict(dim=dim, kl=kl, sigma=sigma, sigma_min=sigma_min)
        require_positive(kl=kl)
        super().__init__(dim, sigma, sigma_min, given, **kw)
        self.kl = float(kl)

    def fisher_diagonal(self):
        return np.r_[1.0 / self.sigma ** 2, 2.0 / self.sigma ** 2]

    def natural_step(self, thetas, rewards):
        adv = rewards - np.mean(rewards)
        adv = adv / (np.std(adv) or 1.0)
        g_mean, g_sigma = self.scores(thetas)
        g = np.r_[(g_mean * adv[:, None]).mean(axis=0), (g_sigma * adv[:, None]).mean(axis=0)]
        g_nat = g / self.fisher_diagonal()
        quad = float(g @ g_nat)
        if not quad > 0:
            return np.zeros_like(g)
        return math.sqrt(2.0 * self.kl / quad) * g_nat

    def _update(self, thetas, rewards, landings):
        step = self.natural_step(thetas, rewards)
        self.mean = self.mean + step[:self.dim]
        self.set_sigma(self.sigma + step[self.dim:])
