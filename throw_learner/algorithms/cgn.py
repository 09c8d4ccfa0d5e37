"""The contextual form of gn (`cgn`, docs/theory.md 9b): one pair of models of the
effort and the landing, fitted to every rollout whatever its target, and the policy's W
stepped by gn's trust region on their return summed over a grid of anchor contexts."""
from __future__ import annotations

import math

import numpy as np

from throw_learner.algorithms.base import initial_sigma, pool_iterations
from throw_learner.algorithms.contextual import ContextualSearch, grid
from throw_learner.algorithms import gn_models as models
from throw_learner.algorithms.gn import LandingGaussNewton
from throw_learner.algorithms.gn_models import last_pool
from throw_learner.algorithms.quadratic import quadratic_features, quadratic_of, quadratic_size


class _PolicyStep(LandingGaussNewton):
    """cgn's one trust region, over the policy's W (its mean is W's numbers, C order):
    gn's step, its judging and its radius, with the model the sum over the anchor
    contexts of the shared models' return at each anchor's theta = W phi(c)."""

    MODEL_HAS_HESSIAN = False  # model() is the policy's value and gradient alone

    def __init__(self, owner, **kw):
        super().__init__(**kw)
        self.owner = owner

    def has_models(self) -> bool:
        return self.owner.shared_reward is not None

    def model(self):
        return self.owner.policy_model(self.mean.reshape(self.owner.W.shape))

    def noise_spread(self) -> float:
        return self.owner.noise_spread()

    def set_spread(self, spread: float) -> None:
        self.owner.spread = spread


class ContextualGN(ContextualSearch):
    """The contextual form of gn (docs/theory.md 9b). The effort E(theta) and the
    landing b(theta) do not depend on the target, and the return is
    R = -E - w |c - b|^2, so one reward model R ~ q(theta) + alpha |b|^2 + gamma b . c +
    beta . b + delta |c|^2 + kappa . c, fitted to every rollout so far, and one quadratic
    landing model, fitted to the last `pool` iterations' rollouts, serve every context.
    A batch is, at each of a grid of `anchors` per side of the region, the policy's
    theta = W phi(c) and num_samples - 1 draws around it (num_samples is per anchor); W
    takes gn's trust-region steps on the models' return summed over the anchors, judged
    by the sum of the returns at the anchors' policy thetas. One trust region over W,
    not one per anchor: anchors stepping on their own end in different basins of the
    return, and no smooth W fits their means."""

    name = 'cgn'
    SOLVERS = ('scipy.optimize',)
    FAILED_ROWS = 'keep'
    DEFAULT_SIGMA, DEFAULT_POOL = models.DEFAULT_SIGMA, models.DEFAULT_POOL
    STATE = {**ContextualSearch.STATE, '_samples': 'rows', '_contexts': 'table',
             '_returns': 'values', '_landings': 'table', '_batch_sizes': 'counts',
             'radius': 'number', 'spread': 'number', 'asked_W': 'table', '_pending': 'values'}

    def __init__(self, dim, region=(), features='quadratic', anchors=4, pool=0, sigma=0.0,
                 **kw):
        if isinstance(anchors, bool) or not isinstance(anchors, int) or anchors < 2:
            raise ValueError(f'anchors must be a whole number >= 2 per side, got {anchors!r}')
        sigma0 = initial_sigma(sigma, self.DEFAULT_SIGMA)
        super().__init__(dim, region, features, cov=sigma0 ** 2 * np.eye(dim),
                         given=dict(dim=dim, anchors=anchors, pool=pool, sigma=sigma), **kw)
        self.pool = pool_iterations(pool, self.DEFAULT_POOL)
        self.per_anchor = self.num_samples
        self.spread = sigma0
        self._samples, self._returns = np.zeros((0, dim)), np.zeros(0)
        self._landings = np.zeros((0, 2))
        self._batch_sizes = np.zeros(0, dtype=int)
        self.shared_reward = self.shared_landing = None
        self.step_of_W = None
        if self.region is None:
            self._contexts = np.zeros((0, 0))
            return
        self.contexts = grid(self.region, anchors)
        if len(self.contexts) < self.feature_count:
            raise ValueError(f'{len(self.contexts)} anchors cannot fit {self.feature_count} '
                             f'{features} features: take more anchors per side')
        self.num_samples = self.per_anchor * len(self.contexts)
        self._contexts = np.zeros((0, self.context_size))
        self.step_of_W = _PolicyStep(self, dim=self.W.size, sigma=sigma0, num_samples=2,
                                     max_iterations=10 ** 9, tolerance=0.0, noisy=self.noisy)

    def params(self) -> dict:
        return {**super().params(), 'num_samples': self.per_anchor}

    def _ask(self):
        means = self.phi(self.contexts) @ self.asked_W.T
        draws = self.rng.standard_normal((len(means), self.per_anchor - 1, self.dim)) * self.spread
        thetas = np.concatenate([means[:, None], means[:, None] + draws], axis=1)
        return thetas.reshape(-1, self.dim), np.repeat(self.contexts, self.per_anchor, axis=0)

    # The trust region's state lives in its step; a checkpoint holds it under these names.
    @property
    def asked_W(self) -> np.ndarray:
        """The W the next batch is asked at: W, or W and the step not yet judged."""
        return self.step_of_W.mean.reshape(self.W.shape)

    @asked_W.setter
    def asked_W(self, value) -> None:
        self.step_of_W.mean = np.asarray(value, dtype=float).ravel().copy()

    @property
    def radius(self) -> float:
        return self.step_of_W.radius

    @radius.setter
    def radius(self, value) -> None:
        self.step_of_W.radius = float(value)

    @property
    def _pending(self) -> np.ndarray:
        return self.step_of_W._pending

    @_pending.setter
    def _pending(self, value) -> None:
        self.step_of_W._pending = np.asarray(value, dtype=float)

    def state_problem(self, state) -> str:
        rows = len(state['_samples'])
        if not (len(state['_returns']) == len(state['_landings']) == len(state['_contexts'])
                == rows == int(np.sum(state['_batch_sizes']))
                and len(state['_batch_sizes']) == len(state['history'])):
            return 'its sample pool does not hold one return, landing and context per sample'
        if not state['radius'] > 0:
            return f'its trust radius must be positive, got {state["radius"]}'
        try:
            initial_sigma(float(state['spread']), 1.0)
        except ValueError:
            return f'its draws\' spread must square to a normal float, got {state["spread"]}'
        if np.shape(state['asked_W']) != self.W.shape or \
                np.size(state['_pending']) not in (0, self.W.size + 3):
            return (f'its asked_W must be of shape {self.W.shape}, and its pending step 0 or '
                    f'{self.W.size + 3} numbers')
        return super().state_problem(state)

    def reward_terms(self) -> int:
        return quadratic_size(self.dim) + 1 + 1 + self._landings.shape[1] + 1 + self.context_size

    def recent_samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The samples and their landings of the last `pool` iterations."""
        return last_pool(self._samples, self._landings, self._batch_sizes, self.pool)

    def _update_at(self, thetas, contexts, rewards, landings, failed):
        landings = np.asarray(landings, dtype=float)
        finite = ~failed & np.isfinite(landings).all(axis=1)
        self._samples = np.vstack([self._samples, thetas[finite]])
        self._contexts = np.vstack([self._contexts, contexts[finite]])
        self._returns = np.concatenate([self._returns, rewards[finite]])
        self._landings = np.vstack([self._landings, landings[finite]])
        self._batch_sizes = np.append(self._batch_sizes, int(finite.sum()))
        recent = len(self.recent_samples()[0])
        ready = len(self._returns) >= self.reward_terms() + models.MODEL_MARGIN and \
            recent >= models.QUADRATIC_LANDING * quadratic_size(self.dim)
        if ready:
            self.shared_reward, self.shared_landing = self.reward_fit(), self.landing_fit()
        firsts = np.arange(len(self.contexts)) * self.per_anchor
        at_mean = -math.inf if failed[firsts].any() else float(np.sum(rewards[firsts]))
        step = self.step_of_W
        if step._pending.size:
            # under noise, gn's judge: the gain the refitted models see, not the rollouts'
            at_mean = step.judge_last_step(step.models_gain() if self.noisy else at_mean)
        if ready:
            step.take_step(at_mean)
        else:
            step._pending = np.zeros(0)
        self.W = step.final_policy.reshape(self.W.shape).copy()
        self.cov = self.spread ** 2 * np.eye(self.dim)

    def landing_at(self, thetas):
        """(C, J, b0) of the shared landing model at each theta: its curvature (k, dim,
        dim), its Jacobian (N, k, dim) and its value (N, k)."""
        quads, lins, consts, centre, width = self.shared_landing
        z = (thetas - centre) / width
        jac = (2.0 * np.einsum('kij,nj->nki', quads, z) + lins[None]) / width
        at = np.einsum('ni,kij,nj->nk', z, quads, z) + z @ lins.T + consts
        return quads / width ** 2, jac, at

    def policy_model(self, W):
        """The models' return summed over the anchors for a step dW from W, and its
        gradient, both over dW's numbers (C order): theta_j = W phi_j + dW phi_j."""
        phi = self.phi(self.contexts)
        thetas = phi @ W.T
        quad, lin, centre, alpha, beta, gamma = self.shared_reward
        grad_q = 2.0 * (thetas - centre) @ quad + lin
        betas = beta + gamma * self.contexts
        curv, jac, at = self.landing_at(thetas)

        def value_and_gradient(step):
            s = phi @ step.reshape(W.shape).T
            bent = np.einsum('ni,kij->nkj', s, curv)
            landing = np.einsum('nkj,nj->nk', bent, s) + np.einsum('nki,ni->nk', jac, s) + at
            pull = 2.0 * alpha * landing + betas
            value = np.sum((s @ quad) * s) + np.sum(grad_q * s) + alpha * np.sum(landing ** 2) \
                + np.sum(betas * landing)
            gradient = 2.0 * s @ quad + grad_q + np.einsum('nki,nk->ni', 2.0 * bent + jac, pull)
            return value, (gradient.T @ phi).ravel()

        return value_and_gradient

    # Under noise, the draws' spread moves the landing by at least this many times the
    # landing model's residual (as gn's: LandingGaussNewton.noise_spread).
    def noise_spread(self) -> float:
        """gn's least spread under noise over the pool, the landing model's least slope
        the median over the anchors' policy thetas."""
        samples, outcome = self.recent_samples()
        if len(samples) < self.dim + 2:
            return 0.0
        fitted = self.landing_at(samples)[2]
        residual = float(np.sqrt(np.mean((outcome - fitted) ** 2)))
        jac = self.landing_at(self.policy(self.contexts))[1]
        least = float(np.median(np.linalg.svd(jac, compute_uv=False)[:, -1]))
        signal = models.SIGNAL_TO_NOISE
        return signal * residual / least if least > 0 else 0.0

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

    def landing_fit(self):
        """(A_k, a_k, c_k, centre, width) of b_k ~ z^T A_k z + a_k . z + c_k, z = (theta -
        centre) / width, over the last `pool` iterations' rollouts."""
        x, b = self.recent_samples()
        centre = x.mean(axis=0)
        width = max(float(np.sqrt(np.mean((x - centre) ** 2))), 1e-300)
        coef = np.linalg.lstsq(quadratic_features((x - centre) / width), b, rcond=None)[0]
        parts = [quadratic_of(col, self.dim) for col in coef.T]
        return (np.array([p[0] for p in parts]), np.array([p[1] for p in parts]),
                np.array([p[2] for p in parts]), centre, width)
