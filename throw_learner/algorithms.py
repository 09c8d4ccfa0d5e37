"""Episodic policy-search algorithms as ask/tell objects, in the style of pycma.

``ask()`` returns the parameter vectors to try, ``tell(thetas, rewards)`` updates
the search distribution from their returns, and ``stop()`` returns a dict of the
termination criteria that hold (empty while the run should go on). None of them
knows how the returns were computed, so the same object runs in-process, in an
experiment grid, or behind the ROS learner node.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class IterationRecord:
    iteration: int
    evaluations: int
    mean_return: float
    min_return: float
    max_return: float


class EpisodicSearch:
    """What every algorithm shares: a Gaussian search distribution, the iteration
    log, and the stopping rules (iteration budget, |R̄_k - R̄_{k-1}| < tolerance,
    divergence)."""

    name = 'base'

    # A run whose average return falls this many times below its first
    # iteration's is reported as diverged (PG without a baseline gets there in a
    # few dozen iterations, on its way to overflowing float64).
    DIVERGENCE_FACTOR = 1e6

    def __init__(self, mean, cov, num_samples=25, max_iterations=100, tolerance=1e-3, seed=0):
        self.mean = np.array(mean, dtype=float)
        self.cov = np.array(cov, dtype=float)
        if num_samples < 2:
            raise ValueError(f'num_samples must be at least 2, got {num_samples}')
        if max_iterations < 1:
            raise ValueError(f'max_iterations must be at least 1, got {max_iterations}')
        if not tolerance >= 0:
            raise ValueError(f'tolerance must be >= 0, got {tolerance}')
        self.num_samples = int(num_samples)
        self.max_iterations = int(max_iterations)
        self.tolerance = float(tolerance)
        self.seed = int(seed)
        self.rng = np.random.default_rng(seed)
        self.history: list[IterationRecord] = []
        self.evaluations = 0
        self.diverged_reason = ''

    @property
    def dim(self) -> int:
        return self.mean.size

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.diag(self.cov))

    def ask(self) -> np.ndarray:
        """num_samples parameter vectors drawn from N(mean, cov), shape (N, dim)."""
        return self.rng.multivariate_normal(self.mean, self.cov, size=self.num_samples,
                                            method='cholesky')

    def tell(self, thetas, rewards) -> None:
        thetas = np.asarray(thetas, dtype=float)
        rewards = np.asarray(rewards, dtype=float)
        if thetas.shape != (rewards.size, self.dim):
            raise ValueError(f'tell() needs thetas of shape ({rewards.size}, {self.dim}), '
                             f'got {thetas.shape}')
        self.evaluations += rewards.size
        with np.errstate(over='ignore', invalid='ignore'):
            mean_return = float(np.mean(rewards))
        self.history.append(IterationRecord(
            iteration=len(self.history) + 1, evaluations=self.evaluations,
            mean_return=mean_return, min_return=float(np.min(rewards)),
            max_return=float(np.max(rewards))))
        with np.errstate(over='ignore', invalid='ignore'):
            self._update(thetas, rewards)
        first = self.history[0].mean_return
        if not math.isfinite(mean_return):
            self.diverged_reason = f'the average return is {mean_return} (overflow)'
        elif first < 0 and mean_return < self.DIVERGENCE_FACTOR * first:
            self.diverged_reason = (f'the average return fell to {mean_return:.3g}, over '
                                    f'{self.DIVERGENCE_FACTOR:.0e} times below the first '
                                    f"iteration's {first:.3g}")
        elif not (np.all(np.isfinite(self.mean)) and np.all(np.isfinite(self.cov))):
            self.diverged_reason = 'the search distribution overflowed to inf/nan'

    def _update(self, thetas: np.ndarray, rewards: np.ndarray) -> None:
        raise NotImplementedError

    def stop(self) -> dict:
        out = {}
        if self.diverged_reason:
            out['diverged'] = self.diverged_reason
        if len(self.history) >= self.max_iterations:
            out['max_iterations'] = self.max_iterations
        if len(self.history) >= 2 and self.tolerance > 0:
            change = abs(self.history[-1].mean_return - self.history[-2].mean_return)
            if change < self.tolerance:
                out['tolerance'] = self.tolerance
        return out

    @property
    def converged(self) -> bool:
        return 'tolerance' in self.stop() and not self.diverged_reason

    def params(self) -> dict:
        """The hyperparameters, for result files."""
        return {'num_samples': self.num_samples, 'max_iterations': self.max_iterations,
                'tolerance': self.tolerance}


class EM(EpisodicSearch):
    """Reward-weighted maximum likelihood (the homework's EM), with the +I regulariser.

    beta = lam / (max R - min R), w_i ∝ exp((R_i - max R) beta);
    mean <- sum w_i theta_i; cov <- sum w_i (theta_i - mean)(theta_i - mean)^T + reg I.
    """

    name = 'em'

    def __init__(self, dim=10, lam=7.0, sigma=1000.0, reg=1.0, **kw):
        if not lam > 0:
            raise ValueError(f'lambda must be positive, got {lam}')
        if not sigma > 0:
            raise ValueError(f'sigma must be positive, got {sigma}')
        super().__init__(np.zeros(dim), sigma ** 2 * np.eye(dim), **kw)
        self.lam = float(lam)
        self.sigma0 = float(sigma)
        self.reg = float(reg)

    def weights(self, rewards: np.ndarray) -> np.ndarray:
        """Normalised weights; -inf returns get none, equal returns share equally."""
        finite = np.isfinite(rewards)
        if not finite.any():
            return np.full(rewards.size, 1.0 / rewards.size)
        r = np.where(finite, rewards, -np.inf)
        spread = r[finite].max() - r[finite].min()
        if spread == 0:
            w = finite.astype(float)
        else:
            w = np.exp((r - r[finite].max()) * (self.lam / spread))
        return w / w.sum()

    def _update(self, thetas, rewards):
        w = self.weights(rewards)
        self.mean = w @ thetas
        centred = thetas - self.mean
        self.cov = (w[:, None] * centred).T @ centred + self.reg * np.eye(self.dim)

    def params(self):
        return {**super().params(), 'lambda': self.lam, 'sigma0': self.sigma0,
                'regularisation': self.reg}


class PolicyGradient(EpisodicSearch):
    """Likelihood-ratio gradient on the mean with a fixed covariance sigma^2 I.

    grad = (1/N) sum_i cov^-1 (theta_i - mean)(R_i - b), mean <- mean + alpha grad,
    with b = 0 (baseline 'none') or the batch's average return ('mean').
    """

    name = 'pg'
    BASELINES = ('none', 'mean')

    DEFAULT_VARIANCE = 10.0  # the spec's Sigma = 10 I, exactly (sqrt(10)**2 is not 10)

    def __init__(self, dim=10, alpha=0.1, baseline='mean', sigma=None, **kw):
        if baseline not in self.BASELINES:
            raise ValueError(f'baseline must be one of {self.BASELINES}, got {baseline!r}')
        if not alpha > 0:
            raise ValueError(f'alpha must be positive, got {alpha}')
        if sigma is not None and not sigma > 0:
            raise ValueError(f'sigma must be positive, got {sigma}')
        variance = self.DEFAULT_VARIANCE if sigma is None else sigma ** 2
        super().__init__(np.zeros(dim), variance * np.eye(dim), **kw)
        self.alpha = float(alpha)
        self.baseline = baseline
        self.sigma = math.sqrt(variance)

    def gradient(self, thetas, rewards) -> np.ndarray:
        b = np.mean(rewards) if self.baseline == 'mean' else 0.0
        scores = np.linalg.solve(self.cov, (thetas - self.mean).T).T
        return (scores * (rewards - b)[:, None]).mean(axis=0)

    def _update(self, thetas, rewards):
        self.mean = self.mean + self.alpha * self.gradient(thetas, rewards)

    def params(self):
        return {**super().params(), 'alpha': self.alpha, 'baseline': self.baseline,
                'sigma': self.sigma}


ALGORITHMS = {cls.name: cls for cls in (EM, PolicyGradient)}


def make_algorithm(name: str, *, num_samples=25, max_iterations=100, tolerance=1e-3, seed=0,
                   lam=7.0, alpha=0.1, baseline='mean', sigma=0.0, dim=10) -> EpisodicSearch:
    """Build an algorithm by name from the learner's flat parameter set.

    sigma = 0 picks the algorithm's own default (1000 for em, sqrt(10) for pg).
    """
    common = dict(dim=dim, num_samples=num_samples, max_iterations=max_iterations,
                  tolerance=tolerance, seed=seed)
    if sigma:
        common['sigma'] = sigma
    if name == 'em':
        return EM(lam=lam, **common)
    if name == 'pg':
        return PolicyGradient(alpha=alpha, baseline=baseline, **common)
    raise ValueError(f'unknown algorithm {name!r}; choose one of {sorted(ALGORITHMS)}')


def run(algorithm: EpisodicSearch, evaluator, on_iteration=None, should_stop=None) -> dict:
    """Drive an ask/tell algorithm until it stops, and return its stop() dict.

    evaluator.evaluate(thetas) -> (rewards, ball_final) is the model's BatchEvaluator
    in-process or a RosEvaluator over the simulator's service: the same seed gives
    the same run through either. on_iteration(algorithm) is called after every tell;
    should_stop() true ends the run early (between iterations).
    """
    while not algorithm.stop() and not (should_stop and should_stop()):
        thetas = algorithm.ask()
        rewards, _ = evaluator.evaluate(thetas)
        algorithm.tell(thetas, rewards)
        if on_iteration is not None:
            on_iteration(algorithm)
    return algorithm.stop()
