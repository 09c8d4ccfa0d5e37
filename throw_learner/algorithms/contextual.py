"""Contextual policy search (docs/theory.md, 9): one upper-level policy
theta ~ N(W phi(c), Sigma) for every context c (for the throw, the target) in a box
region, learned from rollouts at many contexts, then asked for any.

The learners are ask/tell objects like the others (algorithms.run drives them), with
the contexts of each batch beside its parameter vectors:

    thetas = learner.ask()                    # (N, dim); learner.asked_contexts (N, k)
    learner.tell(thetas, rewards, landings, failed)   # at the contexts asked
    learner.policy(targets)                   # the policy's mean theta of each context

`creps` is contextual REPS with a context-dependent baseline (Kupcsik et al.) and
`ccmaes` contextual CMA-ES (Abdolmaleki et al.): contexts drawn from the region by the
run's generator, W and Sigma from the samples' weights. `cgn` (cgn.py) is the contextual
form of `gn`: its models of the effort and of the landing do not depend on the target, so one
pair of models, fitted to every rollout whatever its context, serves a grid of anchor
contexts, and W itself takes gn's trust-region steps on the models' return summed over
the anchors.
"""
from __future__ import annotations

import itertools
import math

import numpy as np

from throw_learner.algorithms.base import (EpisodicSearch, initial_sigma,
                                           require_positive, safe_cholesky)

# The features phi(c) of a policy, by the highest degree of their monomials.
FEATURES = {'linear': 1, 'quadratic': 2, 'cubic': 3, 'quartic': 4}


def check_region(region) -> np.ndarray:
    """A box region [lows..., highs...] as an array (2, k), or ValueError."""
    from throw_contract.evaluate import region_problem

    flat = np.asarray(region, dtype=float).ravel()
    problem = region_problem(flat, flat.size // 2) if flat.size % 2 == 0 else \
        f'a region has an even count of numbers (the lows, then the highs), not {flat.size}'
    if problem:
        raise ValueError(problem)
    return flat.reshape(2, -1)


def check_features(kind, what: str = 'features') -> None:
    """ValueError naming `what` unless kind is one of FEATURES."""
    if kind not in FEATURES:
        raise ValueError(f'{what} must be one of {", ".join(FEATURES)}, got {kind!r}')


def context_features(contexts, region, kind: str) -> np.ndarray:
    """phi(c) of each context (N, k): every monomial of degree <= FEATURES[kind] of the
    context scaled to [-1, 1] over the region, the constant first."""
    check_features(kind)
    box = np.asarray(region, dtype=float).reshape(2, -1)
    z = (2.0 * np.atleast_2d(np.asarray(contexts, dtype=float)) - (box[0] + box[1])) \
        / (box[1] - box[0])
    columns = [np.ones(len(z))]
    for degree in range(1, FEATURES[kind] + 1):
        for combo in itertools.combinations_with_replacement(range(z.shape[1]), degree):
            columns.append(np.prod(z[:, list(combo)], axis=1))
    return np.column_stack(columns)


def policy_mean(W, phi) -> np.ndarray:
    """W phi of each row of phi, W laid out in C order first: the product's rounding
    depends on its operands' layout, and a policy read back from JSON is in C order."""
    return phi @ np.ascontiguousarray(W, dtype=float).T


def grid(region, per_side: int) -> np.ndarray:
    """per_side^k contexts on a regular grid over the box, its edges included."""
    box = np.asarray(region, dtype=float).reshape(2, -1)
    axes = [np.linspace(lo, hi, per_side) for lo, hi in box.T]
    return np.array(list(itertools.product(*axes)))


class ContextualSearch(EpisodicSearch):
    """What contextual learners share: the region, the features, the policy's mean
    W phi(c), the contexts of the batch asked last, and the iteration log and stopping
    rules of every learner. ask() returns the parameter vectors, as every learner's
    does, and keeps their contexts in asked_contexts, which the run evaluates them at
    and tell() takes unless given others. An empty region is the servers' own: the
    learner is built again with theirs before it asks (run.py)."""

    name = 'contextual'
    STATE = {**EpisodicSearch.STATE, 'W': 'table'}
    # gn's first rows judge the last step; the others' failed rows are left out
    FAILED_ROWS = 'drop'

    def __init__(self, dim, region=(), features='quadratic', *, cov, given, **kw):
        super().__init__(np.zeros(dim), cov, given={'region': [float(v) for v in region],
                                                    'features': features, **given}, **kw)
        check_features(features)
        self.features = features
        self.region = check_region(region) if len(region) else None
        self.W = np.zeros((dim, self.feature_count if self.region is not None else 0))
        self.asked_contexts = None

    @property
    def context_size(self) -> int:
        return self.region.shape[1]

    @property
    def feature_count(self) -> int:
        return context_features(self.region[:1], self.region, self.features).shape[1]

    @property
    def centre(self) -> np.ndarray:
        """The region's centre: the context of the policy's `mean`, which a run streams
        and reports as its final policy."""
        return self.region.mean(axis=0)

    def phi(self, contexts) -> np.ndarray:
        return context_features(contexts, self.region, self.features)

    def policy(self, contexts) -> np.ndarray:
        """The policy's mean theta of each context (N, k) -> (N, dim)."""
        return policy_mean(self.W, self.phi(contexts))

    def draw_contexts(self, count: int) -> np.ndarray:
        """Contexts drawn uniformly from the region by the run's generator."""
        low, high = self.region
        return low + (high - low) * self.rng.random((count, self.context_size))

    def ask(self) -> np.ndarray:
        if self.region is None:
            raise ValueError(f'{self.name} has no region of contexts: give one, or run it on '
                             'simulators that declare context_region')
        thetas, self.asked_contexts = self._ask()
        return thetas

    def _ask(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def tell(self, thetas, rewards, landings=None, failed=None, rollouts=None,
             contexts=None) -> None:
        """contexts (N, k): each row's, by default those of the batch asked last."""
        contexts = self.asked_contexts if contexts is None else contexts
        contexts = np.asarray(contexts, dtype=float)
        if contexts.shape != (np.size(rewards), self.context_size):
            raise ValueError(f'tell() needs one context of {self.context_size} numbers per '
                             f'return, got an array of shape {contexts.shape} for '
                             f'{np.size(rewards)} returns')
        self._told = contexts
        super().tell(thetas, rewards, landings,
                     np.zeros(np.size(rewards), bool) if failed is None else failed, rollouts)

    def _learn(self, thetas, rewards, landings, failed) -> None:
        failed = np.asarray(failed, bool) | ~np.isfinite(rewards)
        if self.FAILED_ROWS == 'drop' and (~failed).sum() < 2:
            return
        with np.errstate(over='ignore', invalid='ignore'):
            self._update_at(thetas, self._told, rewards, landings, failed)
            self.mean = self.policy(self.centre[None])[0]

    def _update_at(self, thetas, contexts, rewards, landings, failed) -> None:
        """Move the policy from a batch: each row's context, and which rows failed."""
        raise NotImplementedError

    def state_problem(self, state) -> str:
        if self.region is None:
            return 'its region of contexts is empty: a run of it has one'
        if np.shape(state['W']) != self.W.shape:
            return f'its W must be of shape {self.W.shape}, got {np.shape(state["W"])}'
        return super().state_problem(state)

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
    value_features of c) and eta minimise the dual of the bound KL <= epsilon; then W
    and Sigma by weighted maximum likelihood, a ridge on W."""

    name = 'creps'
    SOLVERS = ('scipy.optimize',)
    DEFAULT_SIGMA = 1000.0
    RIDGE = 1e-8
    STATE = {**ContextualSearch.STATE, 'eta': 'number'}

    def __init__(self, dim, region=(), features='quadratic', epsilon=0.5, sigma=0.0,
                 value_features='quartic', **kw):
        require_positive(epsilon=epsilon)
        check_features(value_features, 'value_features')
        super().__init__(dim, region, features,
                         cov=initial_sigma(sigma, self.DEFAULT_SIGMA) ** 2 * np.eye(dim),
                         given=dict(dim=dim, epsilon=epsilon, sigma=sigma,
                                    value_features=value_features), **kw)
        self.epsilon, self.value_features = float(epsilon), value_features
        self.eta = math.nan

    def _ask(self):
        contexts = self.draw_contexts(self.num_samples)
        noise = self.rng.standard_normal((self.num_samples, self.dim)) @ safe_cholesky(self.cov).T
        return self.policy(contexts) + noise, contexts

    def weights(self, rewards, contexts) -> np.ndarray:
        """Each sample's weight (summing to 1), eta and v from the dual (L-BFGS-B)."""
        from scipy.optimize import minimize

        psi = context_features(contexts, self.region, self.value_features)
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

    def _update_at(self, thetas, contexts, rewards, landings, failed):
        keep = ~failed
        thetas, contexts, rewards = thetas[keep], contexts[keep], rewards[keep]
        w = self.weights(rewards, contexts)
        phi = self.phi(contexts)
        self.W = weighted_fit(phi, thetas, w, self.RIDGE)
        residual = thetas - phi @ self.W.T
        cov = (residual * w[:, None]).T @ residual
        cov = 0.5 * (cov + cov.T)
        self.cov = cov + 1e-10 * max(np.trace(cov) / self.dim, 1e-12) * np.eye(self.dim)


def weighted_fit(phi, thetas, weights, ridge) -> np.ndarray:
    """W (dim, F) of theta ~ W phi by least squares, each row's error counted `weights`
    times, a ridge on W."""
    gram = (phi * weights[:, None]).T @ phi + ridge * np.eye(phi.shape[1])
    return np.linalg.solve(gram, (phi * weights[:, None]).T @ thetas).T


def value_baseline(psi, rewards, ridge) -> np.ndarray:
    """The returns less their least-squares fit v . psi(c) over the contexts' features:
    each sample's advantage over what its context alone predicts."""
    v = np.linalg.solve(psi.T @ psi + ridge * np.eye(psi.shape[1]), psi.T @ rewards)
    return rewards - psi @ v


class ContextualCMAES(ContextualSearch):
    """Contextual CMA-ES (docs/theory.md 9c, after Abdolmaleki et al.): theta = W phi(c)
    + sigma B D z at contexts drawn from the region; the samples ranked by their
    advantage over a least-squares baseline of the return on the contexts'
    value_features; W the weighted least-squares fit of the better half; the
    evolution paths, rank-one and rank-mu updates of CMA-ES driven by the shift of the
    mean at the batch's average features and by each sample's deviation from its own
    context's old mean, with the learning rates of a search in dim + k dimensions."""

    name = 'ccmaes'
    DEFAULT_SIGMA = 100.0
    RIDGE = 1e-8
    STATE = {**ContextualSearch.STATE, 'step_size': 'number', 'shape': 'matrix',
             'path_sigma': 'values', 'path_c': 'values'}

    def __init__(self, dim, region=(), features='quadratic', sigma=0.0,
                 value_features='quartic', **kw):
        check_features(value_features, 'value_features')
        sigma0 = initial_sigma(sigma, self.DEFAULT_SIGMA)
        super().__init__(dim, region, features, cov=sigma0 ** 2 * np.eye(dim),
                         given=dict(dim=dim, sigma=sigma, value_features=value_features), **kw)
        self.value_features = value_features
        self.step_size, self.shape = sigma0, np.eye(dim)
        self.path_c = np.zeros(dim)
        self.path_sigma = np.zeros(dim * self.W.shape[1])
        mu = self.num_samples // 2
        if self.region is not None and mu < self.feature_count:
            raise ValueError(f'ccmaes fits W to the better half of a batch: num_samples must '
                             f'be at least {2 * self.feature_count} for {self.feature_count} '
                             f'{features} features, got {self.num_samples}')
        w = math.log(mu + 0.5) - np.log(np.arange(1, mu + 1))
        self.ranked = w / w.sum()
        self.mu_eff = 1.0 / float(np.sum(self.ranked ** 2))
        d = dim + (self.context_size if self.region is not None else 0)
        m = self.mu_eff
        self.c_sigma = (m + 2.0) / (d + m + 5.0)
        self.d_sigma = 1.0 + 2.0 * max(0.0, math.sqrt((m - 1.0) / (d + 1.0)) - 1.0) + self.c_sigma
        self.c_c = (4.0 + m / d) / (d + 4.0 + 2.0 * m / d)
        self.c_1 = 2.0 / ((d + 1.3) ** 2 + m)
        self.c_mu = min(1.0 - self.c_1, 2.0 * (m - 2.0 + 1.0 / m) / ((d + 2.0) ** 2 + m))

    def state_problem(self, state) -> str:
        if np.shape(state['path_sigma']) != self.path_sigma.shape or \
                np.shape(state['path_c']) != (self.dim,):
            return (f'its evolution paths must be of {self.path_sigma.size} and {self.dim} '
                    'numbers')
        try:
            initial_sigma(float(state['step_size']), 1.0)
        except ValueError:
            return f'its step size must square to a normal float, got {state["step_size"]}'
        return super().state_problem(state)

    def _ask(self):
        contexts = self.draw_contexts(self.num_samples)
        z = self.rng.standard_normal((self.num_samples, self.dim))
        return self.policy(contexts) + self.step_size * z @ safe_cholesky(self.shape).T, contexts

    def _update_at(self, thetas, contexts, rewards, landings, failed):
        keep = ~failed
        thetas, contexts, rewards = thetas[keep], contexts[keep], rewards[keep]
        mu = min(len(self.ranked), len(rewards))
        advantage = value_baseline(context_features(contexts, self.region, self.value_features),
                                   rewards, self.RIDGE)
        best = np.argsort(-advantage, kind='stable')[:mu]
        w = self.ranked[:mu] / self.ranked[:mu].sum()
        phi = self.phi(contexts[best])
        old = self.W
        self.W = weighted_fit(phi, thetas[best], w, self.RIDGE)
        # In units of the step size, the samples' deviations y_i from their contexts' old
        # means, and the fit's move of W, y^T H with H = diag(w) Phi G^-1: under random
        # selection its columns are N(0, C (H^T H)), whitened below, so the step size
        # follows the whole policy's move (dim x F numbers); the rank-one path follows
        # the move of the mean at the batch's average features, sum_i h_i y_i
        deviations = (thetas[best] - phi @ old.T) / self.step_size
        gram = (phi * w[:, None]).T @ phi + self.RIDGE * np.eye(phi.shape[1])
        spread = np.linalg.solve(gram, (phi * (w ** 2)[:, None]).T @ phi) @ np.linalg.inv(gram)
        move = (self.W - old) / self.step_size
        h = w * (phi @ np.linalg.solve(gram, self.phi(contexts).mean(axis=0)))
        shift = h @ deviations
        cs, cc, c1, cmu = self.c_sigma, self.c_c, self.c_1, self.c_mu
        whitened = inverse_root(self.shape) @ move @ inverse_root(spread)
        self.path_sigma = (1 - cs) * self.path_sigma + math.sqrt(cs * (2 - cs)) * whitened.ravel()
        generation = max(1, len(self.history))
        n = self.path_sigma.size
        chi = math.sqrt(n) * (1.0 - 1.0 / (4.0 * n) + 1.0 / (21.0 * n ** 2))
        norm = float(np.linalg.norm(self.path_sigma))
        held = norm / math.sqrt(1 - (1 - cs) ** (2 * generation)) < (1.4 + 2.0 / (n + 1)) * chi
        self.path_c = (1 - cc) * self.path_c + \
            held * math.sqrt(cc * (2 - cc) / float(h @ h)) * shift
        rank_mu = (deviations * w[:, None]).T @ deviations
        self.shape = (1 - c1 - cmu) * self.shape + cmu * rank_mu + c1 * (
            np.outer(self.path_c, self.path_c) + (not held) * cc * (2 - cc) * self.shape)
        self.shape = 0.5 * (self.shape + self.shape.T)
        self.step_size *= math.exp(min(1.0, cs / self.d_sigma * (norm / chi - 1)))
        self.cov = self.step_size ** 2 * self.shape


def inverse_root(matrix) -> np.ndarray:
    """M^(-1/2) of a symmetric positive semi-definite M (its null space left at 0)."""
    values, vectors = np.linalg.eigh(0.5 * (matrix + matrix.T))
    keep = values > values.max() * 1e-14
    return (vectors[:, keep] / np.sqrt(values[keep])) @ vectors[:, keep].T




def held_out_errors(learner: ContextualSearch, evaluator, targets) -> np.ndarray:
    """The landing error |b(theta(c)) - c| of the policy's mean at each target, evaluated
    by `evaluator` (noise-free, not counted as a run's rollouts)."""
    targets = np.atleast_2d(np.asarray(targets, dtype=float))
    got = evaluator.evaluate(learner.policy(targets), targets=targets)
    return np.linalg.norm(np.asarray(got[1]) - targets, axis=1)
