"""Contextual policy search (docs/theory.md, 9): one upper-level policy
theta ~ N(W phi(c), Sigma) for every context c (for the throw, the target) in a box
region, learned from rollouts at many contexts, then asked for any.

The learners are ask/tell objects like the others, with contexts beside the
parameter vectors:

    thetas, contexts = learner.ask()          # (N, dim), (N, k)
    learner.tell(thetas, contexts, rewards, landings, failed)
    learner.policy(targets)                   # the policy's mean theta of each context

`creps` is contextual REPS with a context-dependent baseline (Kupcsik et al.): contexts
drawn from the region by the run's generator, weights from the dual of a KL bound,
W and Sigma by weighted least squares. `cgn` is the contextual form of `gn`: its models
of the effort and of the landing do not depend on the target, so one pair of models,
fitted to every rollout whatever its context, serves a grid of anchor contexts, each of
which takes gn's trust-region steps; the policy is the least-squares fit of the
anchors' means over the features. run_contextual() drives either against any
evaluator whose evaluate() takes each row's target.
"""
from __future__ import annotations

import itertools
import math

import numpy as np

from throw_learner.algorithms.base import (MAX_SEED, IterationRecord, initial_sigma,
                                           require_positive, safe_cholesky)
from throw_learner.algorithms.gn import LandingGaussNewton
from throw_learner.algorithms.quadratic import quadratic_features, quadratic_of, quadratic_size

# The features phi(c) of a policy, by the highest degree of their monomials.
FEATURES = {'linear': 1, 'quadratic': 2, 'cubic': 3}


def check_region(region) -> np.ndarray:
    """A box region [lows..., highs...] as an array (2, k), or ValueError."""
    from throw_contract.evaluate import region_problem

    flat = np.asarray(region, dtype=float).ravel()
    problem = region_problem(flat, flat.size // 2) if flat.size % 2 == 0 else \
        f'a region has an even count of numbers (the lows, then the highs), not {flat.size}'
    if problem:
        raise ValueError(problem)
    if not (flat[:flat.size // 2] < flat[flat.size // 2:]).all():
        raise ValueError(f'each low of a region must be below its high: {flat.tolist()}')
    return flat.reshape(2, -1)


def context_features(contexts, region, kind: str) -> np.ndarray:
    """phi(c) of each context (N, k): every monomial of degree <= FEATURES[kind] of the
    context scaled to [-1, 1] over the region, the constant first."""
    if kind not in FEATURES:
        raise ValueError(f'features must be one of {", ".join(FEATURES)}, got {kind!r}')
    box = np.asarray(region, dtype=float).reshape(2, -1)
    z = (2.0 * np.atleast_2d(np.asarray(contexts, dtype=float)) - (box[0] + box[1])) \
        / (box[1] - box[0])
    columns = [np.ones(len(z))]
    for degree in range(1, FEATURES[kind] + 1):
        for combo in itertools.combinations_with_replacement(range(z.shape[1]), degree):
            columns.append(np.prod(z[:, list(combo)], axis=1))
    return np.column_stack(columns)


def grid(region, per_side: int) -> np.ndarray:
    """per_side^k contexts on a regular grid over the box, its edges included."""
    box = np.asarray(region, dtype=float).reshape(2, -1)
    axes = [np.linspace(lo, hi, per_side) for lo, hi in box.T]
    return np.array(list(itertools.product(*axes)))


class ContextualSearch:
    """What contextual learners share: the region, the features, the policy's mean
    W phi(c), the generator, the iteration log and the stopping rules."""

    name = 'contextual'

    def __init__(self, dim, region, features='quadratic', num_samples=25, max_iterations=100,
                 tolerance=0.0, seed=0):
        if isinstance(dim, bool) or not isinstance(dim, int) or dim < 1:
            raise ValueError(f'dim must be a whole number >= 1, got {dim!r}')
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) \
                or not 0 <= seed <= MAX_SEED:
            raise ValueError(f'seed must be an integer in [0, {MAX_SEED}], got {seed!r}')
        if num_samples < 2 or max_iterations < 1 or not tolerance >= 0:
            raise ValueError(f'num_samples must be >= 2, max_iterations >= 1 and tolerance '
                             f'>= 0, got {num_samples}, {max_iterations}, {tolerance}')
        self.region = check_region(region)
        context_features(self.region[:1], self.region, features)  # the name checked
        self.features = features
        self.dim, self.num_samples = dim, int(num_samples)
        self.max_iterations, self.tolerance, self.seed = int(max_iterations), float(tolerance), int(seed)
        self.rng = np.random.default_rng(seed)
        self.W = np.zeros((dim, self.feature_count))
        self.history: list[IterationRecord] = []
        self.evaluations = 0

    @property
    def context_size(self) -> int:
        return self.region.shape[1]

    @property
    def feature_count(self) -> int:
        return context_features(self.region[:1], self.region, self.features).shape[1]

    def phi(self, contexts) -> np.ndarray:
        return context_features(contexts, self.region, self.features)

    def policy(self, contexts) -> np.ndarray:
        """The policy's mean theta of each context (N, k) -> (N, dim)."""
        return self.phi(contexts) @ self.W.T

    def draw_contexts(self, count: int) -> np.ndarray:
        """Contexts drawn uniformly from the region by the run's generator."""
        low, high = self.region
        return low + (high - low) * self.rng.random((count, self.context_size))

    def ask(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def tell(self, thetas, contexts, rewards, landings=None, failed=None) -> None:
        thetas, contexts = np.asarray(thetas, dtype=float), np.asarray(contexts, dtype=float)
        rewards = np.asarray(rewards, dtype=float)
        if thetas.shape != (rewards.size, self.dim) or contexts.shape != (rewards.size,
                                                                           self.context_size):
            raise ValueError(f'tell() needs thetas ({rewards.size}, {self.dim}) and contexts '
                             f'({rewards.size}, {self.context_size}), got {thetas.shape} and '
                             f'{contexts.shape}')
        failed = np.zeros(rewards.size, bool) if failed is None else np.asarray(failed, bool)
        failed = failed | ~np.isfinite(rewards)
        self.evaluations += rewards.size
        good = rewards[~failed]
        self.history.append(IterationRecord(
            len(self.history) + 1, self.evaluations,
            float(np.mean(good)) if good.size else math.nan,
            float(np.min(good)) if good.size else math.nan,
            float(np.max(good)) if good.size else math.nan, int(failed.sum())))
        if good.size >= 2:
            with np.errstate(over='ignore', invalid='ignore'):
                self._update(thetas, contexts, rewards, landings, failed)

    def _update(self, thetas, contexts, rewards, landings, failed) -> None:
        raise NotImplementedError

    def stop(self) -> dict:
        out = {}
        if len(self.history) >= self.max_iterations:
            out['max_iterations'] = self.max_iterations
        if not np.isfinite(self.W).all():
            out['diverged'] = 'the policy overflowed to inf/nan'
        return out

    def result(self) -> dict:
        """The learned policy, as a run's result holds it."""
        return {'algorithm': self.name, 'W': self.W.tolist(), 'cov': self.cov.tolist(),
                'features': self.features, 'region': self.region.ravel().tolist()}


def creps_dual(params, rewards, psi, epsilon):
    """(g, gradient) of contextual REPS's dual at params = (eta, v): g = eta epsilon +
    v . mean(psi) + eta log mean exp((R_i - v . psi_i) / eta), psi the baseline features."""
    eta, v = params[0], params[1:]
    advantage = rewards - psi @ v
    top = advantage.max()
    z = (advantage - top) / eta
    weights = np.exp(z)
    total = weights.mean()
    p = weights / weights.sum()
    value = eta * epsilon + psi.mean(axis=0) @ v + top + eta * math.log(total)
    d_eta = epsilon + math.log(total) - p @ z
    d_v = psi.mean(axis=0) - p @ psi
    return value, np.concatenate([[d_eta], d_v])


class ContextualREPS(ContextualSearch):
    """Contextual REPS (docs/theory.md 9a): contexts drawn from the region, each sample
    weighted by exp((R_i - V(c_i)) / eta), where the baseline V(c) = v . psi(c) (psi: the
    quadratic features of c) and eta minimise the dual of the bound KL <= epsilon; then
    W and Sigma by weighted maximum likelihood, a ridge on W."""

    name = 'creps'
    DEFAULT_SIGMA = 1000.0
    RIDGE = 1e-8

    def __init__(self, dim, region, features='quadratic', epsilon=0.5, sigma=0.0,
                 baseline='quadratic', **kw):
        super().__init__(dim, region, features, **kw)
        require_positive(epsilon=epsilon)
        context_features(self.region[:1], self.region, baseline)
        self.epsilon, self.baseline = float(epsilon), baseline
        self.cov = initial_sigma(sigma, self.DEFAULT_SIGMA) ** 2 * np.eye(dim)
        self.eta = math.nan

    def ask(self):
        contexts = self.draw_contexts(self.num_samples)
        noise = self.rng.standard_normal((self.num_samples, self.dim)) @ safe_cholesky(self.cov).T
        return self.policy(contexts) + noise, contexts

    def weights(self, rewards, contexts) -> np.ndarray:
        """Each sample's weight (summing to 1), eta and v from the dual (L-BFGS-B)."""
        from scipy.optimize import minimize

        psi = context_features(contexts, self.region, self.baseline)
        scale = max(float(np.std(rewards)), 1e-300)
        r = (rewards - rewards.max()) / scale  # the dual in units of the returns' spread
        start = np.concatenate([[1.0], np.zeros(psi.shape[1])])
        found = minimize(creps_dual, start, args=(r, psi, self.epsilon), jac=True,
                         method='L-BFGS-B', bounds=[(1e-6, None)] + [(None, None)] * psi.shape[1])
        eta, v = found.x[0], found.x[1:]
        self.eta = float(eta * scale)
        log_w = (r - psi @ v) / eta
        w = np.exp(log_w - log_w.max())
        return w / w.sum()

    def _update(self, thetas, contexts, rewards, landings, failed):
        keep = ~failed
        thetas, contexts, rewards = thetas[keep], contexts[keep], rewards[keep]
        w = self.weights(rewards, contexts)
        phi = self.phi(contexts)
        gram = (phi * w[:, None]).T @ phi + self.RIDGE * np.eye(phi.shape[1])
        self.W = np.linalg.solve(gram, (phi * w[:, None]).T @ thetas).T
        residual = thetas - phi @ self.W.T
        cov = (residual * w[:, None]).T @ residual
        cov = 0.5 * (cov + cov.T)
        self.cov = cov + 1e-10 * max(np.trace(cov) / self.dim, 1e-12) * np.eye(self.dim)


class _Anchor(LandingGaussNewton):
    """One anchor context of cgn: gn's trust region and its judging of steps, its
    models the shared ones (ContextualGN.models) seen from its context."""

    def __init__(self, owner, context, **kw):
        super().__init__(**kw)
        self.owner, self.context = owner, context

    def reward_model(self):
        quad, lin, centre, alpha, beta, gamma = self.owner.shared_reward
        return quad, 2.0 * quad @ (self.mean - centre) + lin, alpha, beta + gamma * self.context

    def landing_model(self):
        quads, lins, consts, centre, width = self.owner.shared_landing
        z = (self.mean - centre) / width
        curv = quads / width ** 2
        jac = (2.0 * np.einsum('kij,j->ki', quads, z) + lins) / width
        at = np.einsum('i,kij,j->k', z, quads, z) + lins @ z + consts
        return curv, jac, at


class ContextualGN(ContextualSearch):
    """The contextual form of gn (docs/theory.md 9b). The effort E(theta) and the
    landing b(theta) do not depend on the target, and the return is
    R = -E - w |c - b|^2, so one reward model R ~ q(theta) + alpha |b|^2 + gamma b . c +
    beta . b + delta |c|^2 + kappa . c, fitted to every rollout so far, and one quadratic
    landing model, fitted to the last `pool` iterations' rollouts, serve every context.
    A grid of `anchors` per side of the region holds one gn trust region each (its mean
    and `per_anchor` - 1 draws a batch); the policy W is the least-squares fit of the
    anchors' judged means over the features."""

    name = 'cgn'
    DEFAULT_SIGMA = LandingGaussNewton.DEFAULT_SIGMA
    DEFAULT_POOL = LandingGaussNewton.DEFAULT_POOL

    def __init__(self, dim, region, features='quadratic', anchors=4, per_anchor=3, pool=0,
                 sigma=0.0, **kw):
        if 'num_samples' in kw:
            raise ValueError('cgn takes no num_samples: its batch is anchors^k x per_anchor rows')
        super().__init__(dim, region, features, num_samples=2, **kw)
        if isinstance(anchors, bool) or not isinstance(anchors, int) or anchors < 2:
            raise ValueError(f'anchors must be a whole number >= 2 per side, got {anchors!r}')
        if isinstance(per_anchor, bool) or not isinstance(per_anchor, int) or per_anchor < 2:
            raise ValueError(f'per_anchor must be a whole number >= 2, got {per_anchor!r}')
        self.contexts = grid(self.region, anchors)
        if len(self.contexts) < self.feature_count:
            raise ValueError(f'{len(self.contexts)} anchors cannot fit {self.feature_count} '
                             f'{features} features: take more anchors per side')
        self.per_anchor = per_anchor
        self.num_samples = per_anchor * len(self.contexts)
        self.pool = pool or self.DEFAULT_POOL
        sigma = initial_sigma(sigma, self.DEFAULT_SIGMA)
        seeds = np.random.SeedSequence(self.seed).spawn(len(self.contexts))
        self.anchors = [_Anchor(self, c, dim=dim, sigma=sigma, num_samples=per_anchor,
                                max_iterations=10 ** 9, tolerance=0.0,
                                seed=int(s.generate_state(1)[0] % MAX_SEED))
                        for c, s in zip(self.contexts, seeds)]
        self.cov = sigma ** 2 * np.eye(dim)
        self._samples = np.zeros((0, dim))
        self._contexts = np.zeros((0, self.context_size))
        self._returns, self._landings = np.zeros(0), np.zeros((0, 2))
        self._batch_sizes = np.zeros(0, dtype=int)
        self.shared_reward = self.shared_landing = None

    def ask(self):
        parts = [a.ask() for a in self.anchors]
        return np.vstack(parts), np.repeat(self.contexts, self.per_anchor, axis=0)

    def reward_terms(self) -> int:
        return quadratic_size(self.dim) + 1 + 1 + self._landings.shape[1] + 1 + self.context_size

    def _update(self, thetas, contexts, rewards, landings, failed):
        landings = np.asarray(landings, dtype=float)
        finite = ~failed & np.isfinite(landings).all(axis=1)
        self._samples = np.vstack([self._samples, thetas[finite]])
        self._contexts = np.vstack([self._contexts, contexts[finite]])
        self._returns = np.concatenate([self._returns, rewards[finite]])
        self._landings = np.vstack([self._landings, landings[finite]])
        self._batch_sizes = np.append(self._batch_sizes, int(finite.sum()))
        recent = int(self._batch_sizes[-self.pool:].sum())
        ready = len(self._returns) >= self.reward_terms() + 5 and \
            recent >= 1.2 * quadratic_size(self.dim)
        if ready:
            self.shared_reward, self.shared_landing = self.reward_fit(), self.landing_fit(recent)
        for j, anchor in enumerate(self.anchors):
            rows = slice(j * self.per_anchor, (j + 1) * self.per_anchor)
            self.step(anchor, thetas[rows], rewards[rows], failed[rows], ready)
        self.W = np.linalg.lstsq(self.phi(self.contexts),
                                 np.array([a.final_policy for a in self.anchors]), rcond=None)[0].T

    def step(self, anchor, thetas, rewards, failed, ready) -> None:
        """gn's step of one anchor: judge the last one by the mean's rollout, then the
        shared models' best step within its radius."""
        at_mean = float(rewards[0]) if not failed[0] else -math.inf
        if anchor._pending.size:
            at_mean = anchor.judge_last_step(at_mean)
        if not ready:
            anchor._pending = np.zeros(0)
            return
        anchor.take_step(at_mean)

    def reward_fit(self):
        """(A, a, centre, alpha, beta, gamma) of R ~ z^T A z + a^T z + alpha |b|^2 + beta . b
        + gamma b . c + delta |c|^2 + kappa . c + const over every rollout, in theta's own
        units (z = theta - centre)."""
        x, r, b, c = self._samples, self._returns, self._landings, self._contexts
        centre, scale = x.mean(axis=0), max(float(x.std()), 1e-300)
        terms = np.hstack([quadratic_features((x - centre) / scale), np.sum(b * b, axis=1)[:, None],
                           b, np.sum(b * c, axis=1)[:, None], np.sum(c * c, axis=1)[:, None], c])
        coef = np.linalg.lstsq(terms, r, rcond=None)[0]
        k, n = quadratic_size(self.dim), b.shape[1]
        quad, lin, _ = quadratic_of(coef[:k] / np.r_[np.full(k - self.dim - 1, scale ** 2),
                                                       np.full(self.dim, scale), 1.0], self.dim)
        return quad, lin, centre, coef[k], coef[k + 1:k + 1 + n], coef[k + 1 + n]

    def landing_fit(self, recent: int):
        """(A_k, a_k, c_k, centre, width) of b_k ~ z^T A_k z + a_k . z + c_k, z = (theta -
        centre) / width, over the last `pool` iterations' rollouts."""
        x, b = self._samples[-recent:], self._landings[-recent:]
        centre = x.mean(axis=0)
        width = max(float(np.sqrt(np.mean((x - centre) ** 2))), 1e-300)
        coef = np.linalg.lstsq(quadratic_features((x - centre) / width), b, rcond=None)[0]
        parts = [quadratic_of(col, self.dim) for col in coef.T]
        return (np.array([p[0] for p in parts]), np.array([p[1] for p in parts]),
                np.array([p[2] for p in parts]), centre, width)


CONTEXTUAL = {cls.name: cls for cls in (ContextualREPS, ContextualGN)}


def make_contextual(name: str, **params) -> ContextualSearch:
    if name not in CONTEXTUAL:
        raise ValueError(f'unknown contextual algorithm {name!r}; choose one of '
                         f'{", ".join(CONTEXTUAL)}')
    return CONTEXTUAL[name](**params)


def run_contextual(learner: ContextualSearch, evaluator, on_iteration=None) -> dict:
    """Drive a contextual learner until it stops: each batch evaluated at its rows'
    targets (evaluator.evaluate(thetas, targets=contexts)), with each row's seed from
    the run's seed and its place (row_seeds) where the evaluator takes seeds."""
    from throw_learner.algorithms import row_seeds, takes_seeds

    seeded = takes_seeds(evaluator.evaluate)
    while not learner.stop():
        thetas, contexts = learner.ask()
        seeds = {'seeds': row_seeds(learner.seed, learner.evaluations, len(thetas))} \
            if seeded else {}
        got = evaluator.evaluate(thetas, targets=contexts, **seeds)
        learner.tell(thetas, contexts, got[0], got[1],
                     getattr(got, 'failed', np.zeros(len(thetas), bool)))
        if on_iteration is not None:
            on_iteration(learner)
    return learner.stop()


def held_out_errors(learner: ContextualSearch, evaluator, targets) -> np.ndarray:
    """The landing error |b(theta(c)) - c| of the policy's mean at each target, evaluated
    by `evaluator` (noise-free, not counted as a run's rollouts)."""
    targets = np.atleast_2d(np.asarray(targets, dtype=float))
    got = evaluator.evaluate(learner.policy(targets), targets=targets)
    return np.linalg.norm(np.asarray(got[1]) - targets, axis=1)
