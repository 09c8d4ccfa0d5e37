"""Episodic policy-search algorithms as ask/tell objects, in the style of pycma.

``ask()`` returns the parameter vectors to try, ``tell(thetas, rewards, landings)``
updates the search distribution from their returns (gn also from the landing points,
which the others ignore), and ``stop()`` returns a dict of the
termination criteria that hold (empty while the run should go on). None of them
knows how the returns were computed, so the same object runs in-process, in an
experiment grid, or behind the ROS learner node.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np


# Seeds go to numpy's generators and to cma, whose own seeding takes 32 bits (cma
# gets seed + 1); the ROS parameter is an int64, so the range is set here.
MAX_SEED = 2 ** 31 - 1


@dataclass
class IterationRecord:
    iteration: int
    evaluations: int
    mean_return: float
    min_return: float
    max_return: float


def require_positive(**values) -> None:
    for name, value in values.items():
        if not value > 0:
            raise ValueError(f'{name} must be positive, got {value}')


def initial_sigma(sigma, default):
    """The initial standard deviation: `sigma`, or the algorithm's default for 0.

    sigma^2 must be a normal positive float: a sigma of 1e-200 squares to 0, and a
    zero covariance has no Cholesky factor and no inverse.
    """
    if isinstance(sigma, bool) or not isinstance(sigma, (int, float)) or not sigma >= 0:
        raise ValueError(f'sigma must be a number >= 0 (0: the default), got {sigma!r}')
    if sigma == 0:
        return default
    if not math.sqrt(sys.float_info.min) <= float(sigma) <= math.sqrt(sys.float_info.max):
        raise ValueError(f'sigma must be 0 (the default) or between {math.sqrt(sys.float_info.min):.3g} '
                         f'and {math.sqrt(sys.float_info.max):.3g}, so that sigma^2 is a normal '
                         f'float; got {sigma!r}')
    return float(sigma)


def pool_iterations(pool, default: int) -> int:
    """The iterations of samples a model is fitted to: `pool`, or the algorithm's
    default for 0."""
    if isinstance(pool, bool) or not isinstance(pool, int) or pool < 0:
        raise ValueError(f'pool must be a whole number of iterations >= 1 (0: the '
                         f'default, {default}), got {pool!r}')
    return pool or default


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


class EpisodicSearch:
    """What every algorithm shares: a Gaussian search distribution, the iteration
    log, and the stopping rules (iteration budget, |R̄_k - R̄_{k-1}| < tolerance,
    divergence)."""

    name = 'base'

    # What a run changes as it goes, besides the generator and the history: a
    # checkpoint holds these, so that a resumed run is the run that never stopped.
    STATE = ('mean', 'cov', 'evaluations', 'diverged_reason')

    # A run whose average return falls this many times below its first
    # iteration's is reported as diverged (PG without a baseline gets there in
    # about five iterations, on its way to overflowing float64).
    DIVERGENCE_FACTOR = 1e6

    def __init__(self, mean, cov, num_samples=25, max_iterations=100, tolerance=1e-3, seed=0,
                 *, given: dict):
        """`given` holds the subclass's own constructor arguments as passed, so that
        params() can hand them back (one spelling: the constructor's)."""
        self.mean = np.array(mean, dtype=float)
        self.cov = np.array(cov, dtype=float)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) \
                or not 0 <= seed <= MAX_SEED:
            raise ValueError(f'seed must be an integer in [0, {MAX_SEED}], got {seed!r}')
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
        self._given = dict(given)


    @property
    def dim(self) -> int:
        return self.mean.size

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.diag(self.cov))

    def ask(self) -> np.ndarray:
        """num_samples parameter vectors drawn from N(mean, cov), shape (N, dim).

        Through a Cholesky factor that survives a numerically singular cov; where the
        factor exists this is bit for bit numpy's multivariate_normal(method='cholesky').
        """
        return self.mean + self.rng.standard_normal((self.num_samples, self.dim)) @ \
            safe_cholesky(self.cov).T

    def tell(self, thetas, rewards, landings=None) -> None:
        """landings, each rollout's final ball position, are used only by the learners
        that model them (gn)."""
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
            self._update(thetas, rewards, landings)
        first = self.history[0].mean_return
        if not math.isfinite(mean_return):
            self.diverged_reason = f'the average return is {mean_return} (overflow)'
        elif first < 0 and mean_return < self.DIVERGENCE_FACTOR * first:
            self.diverged_reason = (f'the average return fell to {mean_return:.3g}, over '
                                    f'{self.DIVERGENCE_FACTOR:.0e} times below the first '
                                    f"iteration's {first:.3g}")
        elif not (np.all(np.isfinite(self.mean)) and np.all(np.isfinite(self.cov))):
            self.diverged_reason = 'the search distribution overflowed to inf/nan'

    def _update(self, thetas: np.ndarray, rewards: np.ndarray, landings) -> None:
        """Move the search distribution; landings as tell() got them (None if not)."""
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
        """Every constructor argument but the seed, as given (sigma 0 = the default):
        make_algorithm(name, seed=seed, **params()) builds the same algorithm."""
        return {**self._given, 'num_samples': self.num_samples,
                'max_iterations': self.max_iterations, 'tolerance': self.tolerance}

    def provenance(self) -> dict:
        """Versions of outside libraries the run depends on, for result files."""
        return {}

    def state(self) -> dict:
        """Everything the rest of the run depends on, beyond the constructor's arguments:
        the STATE attributes, the generator's state and the iteration log."""
        out = {name: getattr(self, name) for name in self.STATE}
        out['rng'] = self.rng.bit_generator.state
        out['history'] = np.array([[h.iteration, h.evaluations, h.mean_return, h.min_return,
                                    h.max_return] for h in self.history]).reshape(-1, 5)
        return out

    def restore(self, state: dict) -> None:
        """Go on from state(), taken from an algorithm built with the same arguments."""
        missing = sorted(set(self.STATE) - set(state))
        if missing:
            raise ValueError(f'the state of {self.name} lacks {", ".join(missing)}')
        for name in self.STATE:
            setattr(self, name, state[name])
        self.rng.bit_generator.state = state['rng']
        self.history = [IterationRecord(int(row[0]), int(row[1]), *map(float, row[2:]))
                        for row in np.asarray(state['history'], dtype=float)]


class EM(EpisodicSearch):
    """Reward-weighted maximum likelihood (the homework's EM), with the +I regulariser.

    beta = lam / (max R - min R), w_i ∝ exp((R_i - max R) beta);
    mean <- sum w_i theta_i; cov <- sum w_i (theta_i - mean)(theta_i - mean)^T + reg I.
    """

    name = 'em'

    DEFAULT_SIGMA = 1000.0  # the spec's Sigma0 = 1e6 I

    def __init__(self, dim=10, lam=7.0, sigma=0.0, reg=1.0, **kw):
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



class PolicyGradient(EpisodicSearch):
    """Likelihood-ratio gradient on the mean with a fixed covariance sigma^2 I.

    grad = (1/N) sum_i cov^-1 (theta_i - mean)(R_i - b), mean <- mean + alpha grad,
    with b = 0 (baseline 'none') or the batch's average return ('mean').
    """

    name = 'pg'
    BASELINES = ('none', 'mean')

    DEFAULT_VARIANCE = 10.0  # the spec's Sigma = 10 I, exactly (sqrt(10)**2 is not 10)

    def __init__(self, dim=10, alpha=0.1, baseline='mean', sigma=0.0, **kw):
        given = dict(dim=dim, alpha=alpha, baseline=baseline, sigma=sigma)
        if baseline not in self.BASELINES:
            raise ValueError(f'baseline must be one of {self.BASELINES}, got {baseline!r}')
        require_positive(alpha=alpha)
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

    STATE = EpisodicSearch.STATE + ('sigma',)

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
    DEFAULT_SIGMA = math.sqrt(10.0)

    def __init__(self, dim=10, alpha=0.4, alpha_sigma=0.1, sigma=0.0, sigma_min=0.05, **kw):
        given = dict(dim=dim, alpha=alpha, alpha_sigma=alpha_sigma, sigma=sigma,
                     sigma_min=sigma_min)
        require_positive(alpha=alpha, alpha_sigma=alpha_sigma)
        super().__init__(dim, sigma, sigma_min, given, **kw)
        self.alpha = float(alpha)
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
    DEFAULT_SIGMA = 100.0

    def __init__(self, dim=10, kl=0.5, sigma=0.0, sigma_min=0.05, **kw):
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
    DEFAULT_SIGMA = 1000.0
    STATE = EpisodicSearch.STATE + ('eta',)

    def __init__(self, dim=10, epsilon=0.5, sigma=0.0, **kw):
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



def safe_cholesky(cov):
    """Cholesky factor of cov, or of its nearest PD matrix (clipped eigenvalues) if it
    is numerically semi-definite."""
    try:
        return np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        vals, vecs = np.linalg.eigh(0.5 * (cov + cov.T))
        floor = max(vals.max(), 1e-300) * 1e-12
        return vecs * np.sqrt(np.maximum(vals, floor))


def cma_seeding(seed: int) -> dict:
    """cma options for a run of `seed`: quiet, and seeded with a generator of its own.

    cma draws from numpy's global generator, seeded by 'seed'; a generator of its own,
    seeded alike, gives the same numbers and keeps two runs in one process (a grid
    worker, a learner serving goals, a benchmark worker) from drawing each other's.
    """
    return {'seed': seed + 1, 'randn': np.random.RandomState(seed + 1).randn, 'verbose': -9}


class CMAES(EpisodicSearch):
    """CMA-ES from the `cma` package behind the same ask/tell (it minimises -R)."""

    name = 'cmaes'
    DEFAULT_SIGMA = 100.0
    # The cma object carries its own generator (randn) and its whole adaptation.
    STATE = EpisodicSearch.STATE + ('es',)

    def __init__(self, dim=10, sigma=0.0, **kw):
        import cma

        given = dict(dim=dim, sigma=sigma)
        sigma = initial_sigma(sigma, self.DEFAULT_SIGMA)
        super().__init__(np.zeros(dim), sigma ** 2 * np.eye(dim), given=given, **kw)
        self.es = cma.CMAEvolutionStrategy(np.zeros(dim), sigma, {
            **cma_seeding(self.seed), 'popsize': self.num_samples,
            'maxiter': 10 ** 9, 'tolfun': 0, 'tolx': 0, 'tolfunhist': 0, 'tolflatfitness': 10 ** 9,
            'tolstagnation': 10 ** 9, 'tolconditioncov': 1e300})
        self._asked = None

    def ask(self):
        self._asked = self.es.ask()
        return np.array(self._asked)

    def _update(self, thetas, rewards, landings):
        # cma needs finite values: an overflowed return ranks below every finite one
        finite = np.isfinite(rewards)
        worst_cost = -np.min(rewards[finite]) if finite.any() else 0.0
        costs = np.where(finite, -rewards, worst_cost + abs(worst_cost) + 1.0)
        asked = self._asked if self._asked is not None and len(self._asked) == len(thetas) \
            else list(thetas)
        self.es.tell(asked, list(costs))
        self.mean = np.array(self.es.mean)
        self.cov = self.es.sigma ** 2 * np.array(self.es.C)

    def provenance(self):
        import cma

        return {'cma': cma.__version__}


def quadratic_size(d: int) -> int:
    """The number of quadratic_features of a point in d dimensions."""
    return (d + 1) * (d + 2) // 2


def quadratic_features(z):
    """[z_i z_j (i <= j), z, 1] of each row of z: a full quadratic in d dimensions."""
    rows, cols = np.triu_indices(z.shape[1])
    return np.hstack([z[:, rows] * z[:, cols], z, np.ones((len(z), 1))])


def fit_quadratic(z, y, ridge, weights=None):
    """R(z) ~ z^T A z + a^T z + c by ridge least squares, each sample's squared error
    counted `weights` times (once if None); returns (A symmetric, a, c)."""
    phi = quadratic_features(z)
    weighted = phi if weights is None else phi * weights[:, None]
    penalty = ridge * np.eye(phi.shape[1])
    penalty[-1, -1] = 0.0  # the constant is not shrunk
    return quadratic_of(np.linalg.solve(weighted.T @ phi + penalty, weighted.T @ y), z.shape[1])


def quadratic_of(coef, d):
    """(A symmetric, a, c) of z^T A z + a^T z + c from its quadratic_features coefficients."""
    rows, cols = np.triu_indices(d)
    upper = np.zeros((d, d))
    upper[rows, cols] = coef[:rows.size]
    return 0.5 * (upper + upper.T), coef[rows.size:rows.size + d], coef[rows.size + d]


class MORE(EpisodicSearch):
    """Model-based relative entropy stochastic search (Abdolmaleki et al., 2015).

    Each iteration fits a quadratic model of the return to the recent samples, in
    the coordinates where the current search distribution is N(0, I), and moves to
    the Gaussian that maximises the model's expected return subject to
    KL(new || old) <= epsilon and an entropy loss of at most `entropy_loss` nats.
    Both bounds enter through the dual variables eta and omega, found with scipy;
    the new Gaussian is then in closed form.
    """

    name = 'more'
    DEFAULT_SIGMA = 100.0
    DEFAULT_POOL = 4
    STATE = EpisodicSearch.STATE + ('_samples', '_returns')

    def __init__(self, dim=10, epsilon=0.5, entropy_loss=0.5, pool=0, ridge=1e-6,
                 sigma=0.0, **kw):
        given = dict(dim=dim, epsilon=epsilon, entropy_loss=entropy_loss, pool=pool,
                     ridge=ridge, sigma=sigma)
        sigma = initial_sigma(sigma, self.DEFAULT_SIGMA)
        require_positive(epsilon=epsilon, entropy_loss=entropy_loss)
        pool = pool_iterations(pool, self.DEFAULT_POOL)
        if not ridge >= 0:
            raise ValueError(f'ridge must be >= 0, got {ridge}')
        super().__init__(np.zeros(dim), sigma ** 2 * np.eye(dim), given=given, **kw)
        self.epsilon, self.entropy_loss = float(epsilon), float(entropy_loss)
        self.pool, self.ridge = int(pool), float(ridge)
        self._samples, self._returns = [], []

    def _update(self, thetas, rewards, landings):
        finite = np.isfinite(rewards)
        self._samples.append(thetas[finite])
        self._returns.append(rewards[finite])
        del self._samples[:-self.pool], self._returns[:-self.pool]
        x, r = np.vstack(self._samples), np.concatenate(self._returns)
        if len(r) < 2 or not np.std(r) > 0:
            return
        chol = safe_cholesky(self.cov)
        z = np.linalg.solve(chol, (x - self.mean).T).T
        quad, lin, _ = fit_quadratic(z, (r - r.mean()) / r.std(), self.ridge,
                                     self.fit_weights(z))
        mean_z, cov_z = self.step(quad, lin)
        self.mean = self.mean + chol @ mean_z
        self.cov = chol @ cov_z @ chol.T
        self.cov = 0.5 * (self.cov + self.cov.T)

    def fit_weights(self, z):
        """Each pooled sample's weight in the model's fit (None: all alike)."""
        return None

    def step(self, quad, lin):
        """(mean, covariance) of the new Gaussian in the old one's N(0, I) coordinates."""
        eta, omega = self.dual(quad, lin)
        precision = (eta * np.eye(self.dim) - 2.0 * quad) / (eta + omega)
        cov_z = np.linalg.inv(precision)
        cov_z = 0.5 * (cov_z + cov_z.T)
        return cov_z @ lin / (eta + omega), cov_z

    def dual(self, quad, lin):
        """(eta, omega) minimising MORE's dual for an old distribution N(0, I)."""
        from scipy.optimize import minimize

        d = self.dim
        # In the eigenbasis of the model's quadratic term every matrix below is
        # diagonal, so the dual costs O(d) to evaluate.
        lam, vecs = np.linalg.eigh(quad)
        lin2 = (vecs.T @ lin) ** 2
        eta_min = max(0.0, 2.0 * float(lam.max())) + 1e-6
        beta = 0.5 * d * math.log(2 * math.pi * math.e) - self.entropy_loss
        log2pi = math.log(2 * math.pi)

        def g(x):
            """The dual and its gradient in x = (log(eta - eta_min), log omega)."""
            eta, omega = eta_min + math.exp(x[0]), math.exp(x[1])
            m = eta - 2.0 * lam  # eigenvalues of eta I - 2 A, all > 0 by eta_min
            logdet_new = d * (log2pi + math.log(eta + omega)) - np.log(m).sum()
            value = (eta * self.epsilon - omega * beta
                     + 0.5 * (float((lin2 / m).sum()) - eta * d * log2pi
                              + (eta + omega) * logdet_new))
            d_eta = self.epsilon + 0.5 * (-float((lin2 / m ** 2).sum()) - d * log2pi + logdet_new
                                          + (eta + omega) * (d / (eta + omega)
                                                             - float((1.0 / m).sum())))
            d_omega = -beta + 0.5 * (logdet_new + d)
            return value, np.array([d_eta * (eta - eta_min), d_omega * omega])

        best = minimize(g, np.array([0.0, -3.0]), jac=True, method='L-BFGS-B',
                        bounds=[(-30.0, 30.0), (-30.0, 30.0)])
        return eta_min + math.exp(best.x[0]), math.exp(best.x[1])



def eta_for_bound(kl_of, bound: float, eta_min: float) -> float:
    """The eta > eta_min at which the decreasing function kl_of(eta) equals bound
    (eta_min itself, or 0 when eta_min is 0, if kl_of is already within it there)."""
    from scipy.optimize import brentq

    floor = eta_min + 1e-12 * max(1.0, eta_min) if eta_min > 0 else 0.0
    if floor == 0.0:
        with np.errstate(divide='ignore', invalid='ignore'):
            at_zero = kl_of(0.0)
        if np.isfinite(at_zero) and at_zero <= bound:
            return 0.0
        floor = 1e-300
    if kl_of(floor) <= bound:
        return floor
    hi = max(1.0, 2.0 * eta_min)
    while kl_of(hi) > bound:
        hi *= 4.0
    return math.exp(brentq(lambda log_eta: math.log(kl_of(math.exp(log_eta))) - math.log(bound),
                           math.log(floor), math.log(hi), xtol=1e-12))


class DecoupledMORE(MORE):
    """MORE with the mean and the covariance updated under separate KL bounds
    (the decoupled update of Hüttenrauch & Neumann, JMLR 25, 2024; docs/theory.md).

    The same quadratic model R(z) ~ z^T A z + a^T z of the recent samples, in the
    coordinates where the search distribution is N(0, I), but fitted with each sample
    weighted by how near it lies (fit_weights). Then
      mean: m = (eta_m I - 2A)^-1 a, the best mean with 1/2 |m|^2 <= epsilon_mean
            (a one-dimensional root in the eigenbasis of A);
      cov:  S = (eta + omega) (eta I - 2A)^-1, the best covariance with
            KL(N(0, S) || N(0, I)) <= epsilon_cov and an entropy loss of at most
            entropy_loss (MORE's dual without its linear term).
    The mean's step no longer spends the covariance's KL budget.
    """

    name = 'dmore'
    DEFAULT_POOL = 6

    def __init__(self, dim=10, epsilon_mean=1.0, epsilon_cov=0.2, entropy_loss=0.5, pool=0,
                 fit_width=1.0, ridge=1e-6, sigma=0.0, **kw):
        require_positive(epsilon_mean=epsilon_mean, epsilon_cov=epsilon_cov, fit_width=fit_width)
        super().__init__(dim=dim, epsilon=epsilon_cov, entropy_loss=entropy_loss, pool=pool,
                         ridge=ridge, sigma=sigma, **kw)
        self._given = dict(dim=dim, epsilon_mean=epsilon_mean, epsilon_cov=epsilon_cov,
                           entropy_loss=entropy_loss, pool=pool, fit_width=fit_width,
                           ridge=ridge, sigma=sigma)
        self.epsilon_mean, self.fit_width = float(epsilon_mean), float(fit_width)

    @property
    def epsilon_cov(self) -> float:
        """The covariance's KL bound: MORE's epsilon, which its dual reads."""
        return self.epsilon

    def fit_weights(self, z):
        """exp(-|z|^2 / (2 fit_width^2 d)), scaled to a mean of 1: the current Gaussian's
        density flattened to a radius of fit_width * sqrt(d), so that the pooled samples
        of earlier, farther Gaussians count less in the model of where the next one
        samples (docs/theory.md, 6b)."""
        w = np.exp(-0.5 * np.einsum('ij,ij->i', z, z) / (self.fit_width ** 2 * self.dim))
        return w / w.mean()

    def step(self, quad, lin):
        """(mean, covariance) of the new Gaussian in the old one's N(0, I) coordinates."""
        lam, vecs = np.linalg.eigh(quad)
        lin_e = vecs.T @ lin
        eta_min = max(0.0, 2.0 * float(lam.max()))

        def mean_kl(eta):
            return 0.5 * float(((lin_e / (eta - 2.0 * lam)) ** 2).sum())

        eta_m = eta_for_bound(mean_kl, self.epsilon_mean, eta_min)
        mean_z = vecs @ (lin_e / (eta_m - 2.0 * lam))
        # MORE's dual with no linear term is the covariance problem alone: KL <=
        # epsilon_cov (self.epsilon) and an entropy loss of at most entropy_loss. Without
        # the entropy bound the covariance collapsed within 60 iterations (tuning seeds).
        eta_s, omega = self.dual(quad, np.zeros_like(lin))
        cov_z = (vecs * ((eta_s + omega) / (eta_s - 2.0 * lam))) @ vecs.T
        return mean_z, 0.5 * (cov_z + cov_z.T)


class LandingGaussNewton(EpisodicSearch):
    """Gauss-Newton on the ball's landing point: a gray-box learner (docs/theory.md, 6c).

    Besides each rollout's return it uses the ball's final position b, which the
    simulator reports with it (a camera would on a robot), and the form of the return,
    R = -E(theta) - w |t - b|^2 with an effort E that is quadratic in theta (the
    closed loop is linear), but none of the return's constants. Each iteration
      reward model:  R ~ q(theta) + alpha |b|^2 + beta^T b, fitted to every sample so
                     far (exact on this model once it has as many samples as terms);
      landing model: b ~ a quadratic in theta, fitted to the last `pool` iterations;
      step:          the mean that maximises the two models together within the trust
                     radius of the current one.
    A batch is the mean itself and num_samples - 1 draws around it, so the mean's own
    return judges the last step (the trust-region ratio test): a step that lost return
    is taken back and the radius halved, one that gained as the model said, out to the
    radius, triples it. The draws' spread follows the step's length.
    """

    name = 'gn'
    DEFAULT_SIGMA = 100.0
    DEFAULT_POOL = 4
    SHRINK, GROW = 0.5, 3.0
    SPREAD_OF_STEP = 0.1  # the next draws' spread, as a fraction of the step
    MIN_SPREAD = 1e-3
    MIN_RADIUS = 1e-9
    # a ratio of actual to predicted gain below this shrinks the radius; above GOOD_RATIO
    # (with the step out at the radius) grows it
    POOR_RATIO, GOOD_RATIO = 0.25, 0.75
    STATE = EpisodicSearch.STATE + ('radius', '_samples', '_returns', '_landings',
                                    '_batch_sizes', '_pending')

    def __init__(self, dim=10, pool=0, sigma=0.0, **kw):
        given = dict(dim=dim, pool=pool, sigma=sigma)
        self.sigma0 = initial_sigma(sigma, self.DEFAULT_SIGMA)
        pool = pool_iterations(pool, self.DEFAULT_POOL)
        super().__init__(np.zeros(dim), self.sigma0 ** 2 * np.eye(dim), given=given, **kw)
        self.pool = pool
        self.radius = self.sigma0 * math.sqrt(dim)
        self._samples, self._returns = np.zeros((0, dim)), np.zeros(0)
        self._landings = np.zeros((0, 0))
        self._batch_sizes = np.zeros(0, dtype=int)
        # (return at the mean, predicted gain, step length, the mean before it) of the
        # step taken last, until the next batch's first row has judged it
        self._pending = np.zeros(0)

    # The reward model's terms: a full quadratic in theta, |b|^2 and b.
    def reward_terms(self) -> int:
        return quadratic_size(self.dim) + 1 + self._landings.shape[1]

    def ask(self):
        thetas = super().ask()
        thetas[0] = self.mean
        return thetas

    def tell(self, thetas, rewards, landings=None) -> None:
        """landings: each rollout's landing point, shape (N, k); the first row of
        thetas must be the mean, as ask() returns it."""
        if landings is None:
            raise ValueError('gn needs the landing point of each rollout: '
                             'tell(thetas, rewards, landings)')
        thetas, landings = np.asarray(thetas, dtype=float), np.asarray(landings, dtype=float)
        if landings.ndim != 2 or len(landings) != np.size(rewards) \
                or (len(self._landings) and landings.shape[1] != self._landings.shape[1]):
            raise ValueError(f'tell() needs one landing point per return, got an array of '
                             f'shape {landings.shape} for {np.size(rewards)} returns')
        if len(thetas) == 0 or not np.array_equal(thetas[0], self.mean):
            raise ValueError('gn: the first row of thetas must be the mean, as ask() returns it')
        if not len(self._landings):
            self._landings = np.zeros((0, landings.shape[1]))
        super().tell(thetas, rewards, landings)

    def _update(self, thetas, rewards, landings):
        finite = np.isfinite(rewards) & np.isfinite(landings).all(axis=1)
        self._samples = np.vstack([self._samples, thetas[finite]])
        self._returns = np.concatenate([self._returns, rewards[finite]])
        self._landings = np.vstack([self._landings, landings[finite]])
        self._batch_sizes = np.append(self._batch_sizes, int(finite.sum()))
        at_mean = float(rewards[0]) if finite[0] else -math.inf
        if self._pending.size:
            at_mean = self.judge_last_step(at_mean)
        if len(self._returns) < self.reward_terms() + 5:
            self._pending = np.zeros(0)  # too few samples for a model: draw again here
            return
        model = self.model()
        step, gain = self.best_step(model)
        length = float(np.linalg.norm(step))
        self._pending = np.concatenate([[at_mean, gain, length], self.mean])
        self.mean = self.mean + step
        spread = max(self.MIN_SPREAD, min(self.sigma0, self.SPREAD_OF_STEP * length))
        self.cov = spread ** 2 * np.eye(self.dim)

    def judge_last_step(self, at_mean: float) -> float:
        """Update the radius from the last step's actual and predicted gain, taking the
        step back if it lost return; the return at the mean kept."""
        before, gain, length = self._pending[:3]
        ratio = (at_mean - before) / gain if gain > 0 and math.isfinite(at_mean) else -math.inf
        if not ratio > 0:
            self.mean = self._pending[3:].copy()
            at_mean = float(before)
            self.radius = self.SHRINK * min(self.radius, length)
        elif ratio < self.POOR_RATIO:
            self.radius = self.SHRINK * length
        elif ratio > self.GOOD_RATIO and length >= 0.99 * self.radius:
            self.radius = self.GROW * self.radius
        self.radius = max(self.radius, self.MIN_RADIUS)
        return at_mean

    def reward_model(self):
        """(A, a, alpha, beta) of R ~ s^T A s + a^T s + alpha |b|^2 + beta^T b + const, with
        s the step from the mean, by least squares over every sample so far."""
        x, r, b = self._samples, self._returns, self._landings
        centre, scale = x.mean(axis=0), max(float(x.std()), 1e-300)
        z = (x - centre) / scale
        terms = np.hstack([quadratic_features(z), np.einsum('ij,ij->i', b, b)[:, None], b])
        coef = np.linalg.lstsq(terms, r, rcond=None)[0]
        k = quadratic_size(self.dim)
        quad, lin, _ = quadratic_of(coef[:k] / np.r_[np.full(k - self.dim - 1, scale ** 2),
                                                       np.full(self.dim, scale), 1.0], self.dim)
        return quad, 2.0 * quad @ (self.mean - centre) + lin, coef[k], coef[k + 1:]

    def landing_model(self):
        """(C, J, b0) of b ~ (s^T C_i s)_i + J s + b0, s the step from the mean, by least
        squares over the last `pool` iterations' samples: a quadratic once they are 1.2
        times its terms, linear before."""
        recent = int(self._batch_sizes[-self.pool:].sum())
        near, outcome = self._samples[-recent:] - self.mean, self._landings[-recent:]
        width = max(float(np.sqrt(np.mean(near ** 2))), 1e-300)
        w = near / width
        if recent >= 1.2 * quadratic_size(self.dim):
            coef = np.linalg.lstsq(quadratic_features(w), outcome, rcond=None)[0]
            parts = [quadratic_of(c, self.dim) for c in coef.T]
            return (np.array([p[0] for p in parts]) / width ** 2,
                    np.array([p[1] for p in parts]) / width, np.array([p[2] for p in parts]))
        coef = np.linalg.lstsq(np.hstack([w, np.ones((recent, 1))]), outcome, rcond=None)[0]
        return np.zeros((outcome.shape[1], self.dim, self.dim)), coef[:-1].T / width, coef[-1]

    def model(self):
        """The model return of a step s from the mean, and its gradient: the reward model
        with the landing model in place of b."""
        quad, grad_q, alpha, beta = self.reward_model()
        curv, jac, at = self.landing_model()

        def value_and_gradient(step):
            landing = np.einsum('i,kij,j->k', step, curv, step) + jac @ step + at
            d_landing = 2.0 * np.einsum('kij,j->ki', curv, step) + jac
            value = step @ quad @ step + grad_q @ step + alpha * landing @ landing \
                + beta @ landing
            gradient = 2.0 * quad @ step + grad_q + d_landing.T @ (2.0 * alpha * landing + beta)
            return value, gradient

        return value_and_gradient

    def best_step(self, model):
        """(step, predicted gain): the model's best step of length <= radius (SLSQP on the
        step in units of the radius); no step if the model promises no gain."""
        from scipy.optimize import minimize

        base = model(np.zeros(self.dim))[0]

        def loss(x):
            value, gradient = model(self.radius * x)
            return base - value, -self.radius * gradient

        best = minimize(loss, np.zeros(self.dim), jac=True, method='SLSQP',
                        constraints=[{'type': 'ineq', 'fun': lambda x: 1.0 - x @ x,
                                      'jac': lambda x: -2.0 * x}],
                        options={'ftol': 1e-14, 'maxiter': 200})
        x = best.x / max(1.0, float(np.linalg.norm(best.x)))
        gain = -loss(x)[0]
        if not (np.all(np.isfinite(x)) and gain > 0):
            return np.zeros(self.dim), 0.0
        return self.radius * x, float(gain)


ALGORITHMS = {cls.name: cls for cls in (EM, PolicyGradient, LearnedSigmaPG, NaturalPG, REPS, CMAES,
                                        MORE, DecoupledMORE, LandingGaussNewton)}


COMMON = ('dim', 'num_samples', 'max_iterations', 'tolerance', 'seed')


def hyperparameters(name: str) -> tuple[str, ...]:
    """The names of an algorithm's own hyperparameters (what its constructor takes
    besides COMMON), in the constructor's order."""
    import inspect

    if name not in ALGORITHMS:
        raise ValueError(f'unknown algorithm {name!r}; choose one of {", ".join(sorted(ALGORITHMS))}')
    signature = inspect.signature(ALGORITHMS[name].__init__).parameters
    return tuple(p for p in signature if p not in ('self', 'kw') and p not in COMMON)


def make_algorithm(name: str, **params) -> EpisodicSearch:
    """The one factory: build algorithm `name` from COMMON settings and its own
    hyperparameters. A hyperparameter it does not take is refused, naming the ones
    it does (a misspelling must not silently run with the default)."""
    accepted = hyperparameters(name)
    unknown = sorted(set(params) - set(accepted) - set(COMMON))
    if unknown:
        raise ValueError(f'{name} takes no parameter(s) {", ".join(unknown)} '
                         f'(it takes: {", ".join(accepted)})')
    return ALGORITHMS[name](**params)


def run(algorithm: EpisodicSearch, evaluator, on_iteration=None, should_stop=None) -> dict:
    """Drive an ask/tell algorithm until it stops, and return its stop() dict.

    evaluator.evaluate(thetas) -> (rewards, ball_final) is the model's BatchEvaluator
    in-process or a RosEvaluator over the simulator's service: the same seed gives
    the same run through either. on_iteration(algorithm) is called after every tell;
    should_stop() true ends the run early (between iterations).
    """
    while not algorithm.stop() and not (should_stop and should_stop()):
        thetas = algorithm.ask()
        rewards, ball_final = evaluator.evaluate(thetas)
        algorithm.tell(thetas, rewards, ball_final)
        if on_iteration is not None:
            on_iteration(algorithm)
    return algorithm.stop()
