"""Model-based relative entropy search (docs/theory.md 6 and 6b): a quadratic model of
the return, and the Gaussian that is best under it within KL and entropy bounds;
MORE updates mean and covariance together, dmore under separate bounds.
"""
from __future__ import annotations

import math

import numpy as np

from throw_learner.algorithms.base import (EpisodicSearch, initial_sigma, pool_iterations,
                                           require_positive, safe_cholesky)
from throw_learner.algorithms.quadratic import fit_quadratic, quadratic_gram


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
    ASK_DRAWS_ONLY = True
    SOLVERS = ('scipy.optimize',)
    DEFAULT_SIGMA = 100.0
    DEFAULT_POOL = 4
    STATE = {**EpisodicSearch.STATE, '_samples': 'row_list', '_returns': 'value_list'}

    def __init__(self, dim, epsilon=0.5, entropy_loss=0.5, pool=0, ridge=1e-6,
                 sigma=0.0, **kw):
        given = dict(dim=dim, epsilon=epsilon, entropy_loss=entropy_loss, pool=pool,
                     ridge=ridge, sigma=sigma)
        sigma = initial_sigma(sigma, self.DEFAULT_SIGMA)
        require_positive(epsilon=epsilon, entropy_loss=entropy_loss)
        if not ridge >= 0:
            raise ValueError(f'ridge must be >= 0, got {ridge}')
        super().__init__(np.zeros(dim), sigma ** 2 * np.eye(dim), given=given, **kw)
        self.epsilon, self.entropy_loss = float(epsilon), float(entropy_loss)
        self.pool = int(pool_iterations(pool, self.default_pool(dim, self.num_samples)))
        self.ridge = float(ridge)
        self._samples, self._returns = [], []
        self._prepared = None  # precompute()'s, for the batch out

    @classmethod
    def default_pool(cls, dim: int, num_samples: int) -> int:
        """The iterations pooled when `pool` is 0."""
        return cls.DEFAULT_POOL

    def state_problem(self, state):
        pairs = list(zip(state['_samples'], state['_returns']))
        if len(state['_samples']) != len(state['_returns']) or len(pairs) > self.pool or \
                any(len(x) != len(r) for x, r in pairs):
            return f'its sample pool ({len(pairs)} iterations) does not hold one return per sample'
        return super().state_problem(state)

    def precompute(self, thetas) -> None:
        """While the batch `thetas` is evaluated (algorithms.run): what the next _update
        needs of the samples but not of their returns (the pool in the current Gaussian's
        coordinates, the fit's weights and normal equations). _update takes it when
        every return of that batch is finite: the same operations on the same numbers,
        so the update is bit for bit the one it computes itself."""
        kept = self._samples[max(0, len(self._samples) - self.pool + 1):]
        with np.errstate(over='ignore', invalid='ignore'):  # as in _update (tell's _learn)
            chol, z, weights = self.coordinates(np.vstack(kept + [thetas]))
            gram = quadratic_gram(z, self.ridge, weights)
        self._prepared = ((thetas, self.mean, self.cov, self._samples, len(self._samples)),
                          chol, z, weights, gram)

    def coordinates(self, x):
        """(the covariance's Cholesky factor, the samples x in the coordinates where the
        Gaussian is N(0, I), their weights in the fit)."""
        chol = safe_cholesky(self.cov)
        z = np.linalg.solve(chol, (x - self.mean).T).T
        return chol, z, self.fit_weights(z)

    def set_state_values(self, state: dict) -> None:
        super().set_state_values(state)
        self._prepared = None

    def _update(self, thetas, rewards, landings):
        finite = np.isfinite(rewards)
        prepared, self._prepared = self._prepared, None
        if prepared is not None and not (finite.all() and all(
                a is b for a, b in zip(prepared[0], (thetas, self.mean, self.cov, self._samples)))
                and prepared[0][4] == len(self._samples)):
            prepared = None  # asked for another batch, or rows to drop
        self._samples.append(thetas[finite])
        self._returns.append(rewards[finite])
        del self._samples[:-self.pool], self._returns[:-self.pool]
        x, r = np.vstack(self._samples), np.concatenate(self._returns)
        if len(r) < 2 or not np.std(r) > 0:
            return
        if prepared is None:
            (chol, z, weights), gram = self.coordinates(x), None
        else:
            chol, z, weights, gram = prepared[1:]
        quad, lin, _ = fit_quadratic(z, (r - r.mean()) / r.std(), self.ridge, weights, gram)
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

    def dual(self, quad, lin, eigen=None):
        """(eta, omega) minimising MORE's dual for an old distribution N(0, I); eigen:
        eigh(quad), if the caller has it."""
        # In the eigenbasis of the model's quadratic term every matrix of the dual is
        # diagonal, so it costs O(d) to evaluate.
        lam, vecs = np.linalg.eigh(quad) if eigen is None else eigen
        return more_dual(lam, (vecs.T @ lin) ** 2, self.epsilon,
                         0.5 * self.dim * math.log(2 * math.pi * math.e) - self.entropy_loss)


# The bounds the dual's variables are searched within: eta - 2 max(lambda) (eta I - 2A
# positive definite) and omega (the entropy bound's multiplier, at its floor where that
# bound is slack) from e^-30 to e^30.
ETA_MARGIN, LOG_RANGE = 1e-6, 30.0


def more_dual(lam, lin2, epsilon: float, beta: float) -> tuple[float, float]:
    """(eta, omega) minimising MORE's dual (docs/theory.md 6) given the eigenvalues lam of
    the model's A and the squared components lin2 of its a in their eigenbasis; beta is
    the least entropy allowed. The dual g is convex; for a given eta its best omega is in
    closed form (dg/domega = 0 fixes eta + omega), so what is left is the root of the
    convex h(eta) = min_omega g's slope, found by Brent's method in log(eta - eta_min):
    O(d) a step, where a general-purpose solver of both spent most of MORE's update in
    its own overhead."""
    from scipy.optimize import brentq

    d = lam.size
    log2pi = math.log(2 * math.pi)
    eta_min = max(0.0, 2.0 * float(lam.max())) + ETA_MARGIN
    omega_floor, omega_top = math.exp(-LOG_RANGE), math.exp(LOG_RANGE)
    linear = bool(np.any(lin2))  # dmore's covariance dual has no linear term: its sum is 0

    def at(u):
        """eta = eta_min + e^u, its best omega, and dg/deta there."""
        eta = eta_min + math.exp(u)
        m = eta - 2.0 * lam
        log_sum = float(np.log(m).sum())
        # dg/domega = 0: d (log 2 pi + log(eta + omega)) - sum log m = 2 beta - d
        log_s = (2.0 * beta - d + log_sum) / d - log2pi
        omega = min(omega_top, max(omega_floor, math.exp(min(log_s, 700.0)) - eta))
        s = eta + omega
        logdet_new = d * (log2pi + math.log(s)) - log_sum
        fit = float((lin2 / m ** 2).sum()) if linear else 0.0
        slope = epsilon + 0.5 * (-fit - d * log2pi + logdet_new + d - s * float((1.0 / m).sum()))
        return eta, omega, slope

    low, high = -LOG_RANGE, LOG_RANGE
    if at(low)[2] >= 0:
        u = low
    elif at(high)[2] <= 0:
        u = high
    else:
        u = brentq(lambda v: at(v)[2], low, high, xtol=1e-12, rtol=4 * np.finfo(float).eps)
    eta, omega, _ = at(u)
    return eta, omega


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
    # Its weighted fit of a quadratic with (d + 1)(d + 2) / 2 terms needs about this many
    # samples a dimension (docs/theory.md 6b): its default pool grows with d past ℝ¹⁰,
    # up to GROWN_SAMPLES, where the update (its cost the pool's cube) stays within 10 ms
    # at d = 70.
    SAMPLES_PER_DIM, GROWN_SAMPLES = 7, 500

    def __init__(self, dim, epsilon_mean=1.0, epsilon_cov=0.2, entropy_loss=0.5, pool=0,
                 fit_width=1.0, ridge=1e-6, sigma=0.0, **kw):
        require_positive(epsilon_mean=epsilon_mean, epsilon_cov=epsilon_cov, fit_width=fit_width)
        super().__init__(dim=dim, epsilon=epsilon_cov, entropy_loss=entropy_loss, pool=pool,
                         ridge=ridge, sigma=sigma, **kw)
        self._given = dict(dim=dim, epsilon_mean=epsilon_mean, epsilon_cov=epsilon_cov,
                           entropy_loss=entropy_loss, pool=pool, fit_width=fit_width,
                           ridge=ridge, sigma=sigma)
        self.epsilon_mean, self.fit_width = float(epsilon_mean), float(fit_width)

    @classmethod
    def default_pool(cls, dim: int, num_samples: int) -> int:
        """DEFAULT_POOL batches, or enough for SAMPLES_PER_DIM samples a dimension (at
        most GROWN_SAMPLES): 6 at ℝ¹⁰, 9 at ℝ³⁰ and 20 at ℝ⁷⁰ and above in batches of 25."""
        wanted = min(cls.SAMPLES_PER_DIM * int(dim), cls.GROWN_SAMPLES)
        return max(cls.DEFAULT_POOL, -(-wanted // int(num_samples)))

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
        eta_s, omega = self.dual(quad, np.zeros_like(lin), (lam, vecs))
        cov_z = (vecs * ((eta_s + omega) / (eta_s - 2.0 * lam))) @ vecs.T
        return mean_z, 0.5 * (cov_z + cov_z.T)
