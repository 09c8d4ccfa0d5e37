"""Gauss-Newton on the ball's landing point (docs/theory.md 6c): a gray-box learner
that models the landing point and the return's form, not only the return. This is its
step (the trust region and the searches for the models' best step within it); its
models, and every tuning constant with its reason, are gn_models.py's."""
from __future__ import annotations

import math

import numpy as np

from throw_learner.algorithms import gn_models as models
from throw_learner.algorithms.base import EpisodicSearch, initial_sigma, pool_iterations
from throw_learner.algorithms.gn_models import ModelReturn, Samples, effort_blocks, last_pool
from throw_learner.algorithms.quadratic import ball_maximum, block_size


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
    ASK_DRAWS_ONLY = True
    SOLVERS = ('scipy.optimize',)
    # its first sample is the mean, which judges the last step: failed samples stay in
    # the batch, with the return -inf and no landing, and its models leave them out
    FAILED_ROWS = 'keep'
    # the tuning constants, each with its reason (gn_models.py), as the class's: a test
    # or a subclass may set one on it
    DEFAULT_SIGMA, DEFAULT_POOL = models.DEFAULT_SIGMA, models.DEFAULT_POOL
    SHRINK, GROW = models.SHRINK, models.GROW
    SPREAD_OF_STEP, MIN_SPREAD = models.SPREAD_OF_STEP, models.MIN_SPREAD
    MIN_RADIUS = models.MIN_RADIUS
    POOR_RATIO, GOOD_RATIO = models.POOR_RATIO, models.GOOD_RATIO
    SIGNAL_TO_NOISE = models.SIGNAL_TO_NOISE
    FULL_EFFORT_TERMS, AUTO_BLOCKS = models.FULL_EFFORT_TERMS, models.AUTO_BLOCKS
    LARGE_MODEL = models.LARGE_MODEL
    SEARCH_ITERATIONS = models.SEARCH_ITERATIONS
    # model() is a ModelReturn, with a Hessian for Newton's method (cgn's has none)
    MODEL_HAS_HESSIAN = True
    STATE = {**EpisodicSearch.STATE, 'radius': 'number', '_samples': 'rows', '_returns': 'values',
             '_landings': 'table', '_batch_sizes': 'counts', '_pending': 'floats'}

    def __init__(self, dim, pool=0, sigma=0.0, blocks=0, **kw):
        given = dict(dim=dim, pool=pool, sigma=sigma, blocks=blocks)
        self.sigma0 = initial_sigma(sigma, self.DEFAULT_SIGMA)
        pool = pool_iterations(pool, self.DEFAULT_POOL)
        self.blocks = effort_blocks(dim, blocks, self.FULL_EFFORT_TERMS, self.AUTO_BLOCKS)
        super().__init__(np.zeros(dim), self.sigma0 ** 2 * np.eye(dim), given=given, **kw)
        self.pool = pool
        self.radius = self.sigma0 * math.sqrt(dim)
        self._samples, self._returns = np.zeros((0, dim)), np.zeros(0)
        self._landings = np.zeros((0, 0))
        self._batch_sizes = np.zeros(0, dtype=int)
        # (return at the mean, predicted gain, step length, the mean before it) of the
        # step taken last, until the next batch's first row has judged it
        self._pending = np.zeros(0)
        self._fit = None  # the reward model's least squares so far (gn_models.RewardFit)

    @property
    def final_policy(self) -> np.ndarray:
        """The last mean the runs judged: the step taken after the last batch is the
        model's proposal, never evaluated, and can be far worse where the model is off."""
        return self._pending[3:].copy() if self._pending.size else self.mean

    # The reward model's terms: the effort's quadratic in theta, |b|^2 and b.
    def reward_terms(self) -> int:
        return block_size(self.dim, self.blocks) + 1 + self._landings.shape[1]

    def state_problem(self, state):
        rows = len(state['_samples'])
        if not (len(state['_returns']) == len(state['_landings']) == rows
                == int(np.sum(state['_batch_sizes']))
                and len(state['_batch_sizes']) == len(state['history'])):
            return 'its sample pool does not hold one return and landing per sample, batch by batch'
        if not state['radius'] > 0:
            return f'its trust radius must be positive, got {state["radius"]}'
        if state['_pending'].size not in (0, self.dim + 3):
            return (f'its pending step must be empty or (its return at the mean, the gain, '
                    f'the length, the mean before it): {self.dim + 3} numbers, got '
                    f'{state["_pending"].size}')
        return super().state_problem(state)

    def ask(self):
        thetas = super().ask()
        thetas[0] = self.mean
        return thetas

    def tell(self, thetas, rewards, landings=None, failed=None, rollouts=None) -> None:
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
        super().tell(thetas, rewards, landings, failed, rollouts)

    def _update(self, thetas, rewards, landings):
        finite = np.isfinite(rewards) & np.isfinite(landings).all(axis=1)
        self._samples = np.vstack([self._samples, thetas[finite]])
        self._returns = np.concatenate([self._returns, rewards[finite]])
        self._landings = np.vstack([self._landings, landings[finite]])
        self._batch_sizes = np.append(self._batch_sizes, int(finite.sum()))
        at_mean = float(rewards[0]) if finite[0] else -math.inf
        if self._pending.size:
            at_mean = self.judge_last_step(self.models_gain() if self.noisy else at_mean)
        if not self.has_models():
            self._pending = np.zeros(0)  # too few samples for a model: draw again here
            return
        self.take_step(at_mean)

    def take_step(self, at_mean: float) -> None:
        """The models' best step within the radius, kept pending until the next batch's
        mean judges it (at_mean: the return at the mean it leaves); the draws' spread
        follows its length."""
        step, gain = self.best_step(self.model())
        length = float(np.linalg.norm(step))
        self._pending = np.concatenate([[at_mean, gain, length], self.mean])
        self.mean = self.mean + step
        spread = max(self.MIN_SPREAD, min(self.sigma0, self.SPREAD_OF_STEP * length))
        if self.noisy:
            spread = min(self.sigma0, max(spread, self.noise_spread()))
        self.set_spread(spread)

    def set_spread(self, spread: float) -> None:
        """The next draws' spread around the mean."""
        self.cov = spread ** 2 * np.eye(self.dim)

    def noise_spread(self) -> float:
        """The least spread of the draws under noise: the landing model's residual over
        the pool (noise and model error), divided by how far a unit step moves the
        landing in its least-moving direction, times SIGNAL_TO_NOISE."""
        samples, outcome = self.recent_samples()
        if len(samples) < self.dim + 2:
            return 0.0
        curv, jac, at = self.landing_model()
        near = samples - self.mean
        fitted = np.einsum('ni,kij,nj->nk', near, curv, near) + near @ jac.T + at
        residual = float(np.sqrt(np.mean((outcome - fitted) ** 2)))
        least = float(np.linalg.svd(jac, compute_uv=False)[-1])
        return self.SIGNAL_TO_NOISE * residual / least if least > 0 else 0.0

    def recent_samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The samples and their landings of the last `pool` iterations."""
        return last_pool(self._samples, self._landings, self._batch_sizes, self.pool)

    def has_models(self) -> bool:
        """Whether there are samples enough for the reward model."""
        return len(self._returns) >= self.reward_terms() + models.MODEL_MARGIN

    def models_gain(self) -> float:
        """Under noise, what the last step gained as the models refitted with the batch
        around it say (the return at the new mean against the old one, both models' of
        many samples, not the one noisy rollout of the mean), as a return at the mean
        that judge_last_step() compares with the one before it."""
        if not self.has_models():
            return -math.inf
        model = self.model()
        back = self._pending[3:] - self.mean
        before = float(self._pending[0])
        if not math.isfinite(before):  # the old mean's rollout failed: the model's return there
            before = float(model(back)[0])
        return float(before + model(np.zeros(self.dim))[0] - model(back)[0])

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

    def samples(self) -> Samples:
        return Samples(self._samples, self._returns, self._landings, self._batch_sizes)

    def reward_model(self):
        """(A, a, alpha, beta) of R ~ s^T A s + a^T s + alpha |b|^2 + beta^T b + const, with
        s the step from the mean, by least squares over every sample so far."""
        self._fit = models.reward_fit(self.samples(), self._fit, self.blocks,
                                      self.reward_terms())
        return models.reward_model(self._fit, self.dim, self.blocks, self.mean)

    def set_state_values(self, state: dict) -> None:
        super().set_state_values(state)
        self._fit = None

    def landing_model(self):
        """(C, J, b0) of the landing model over the last `pool` iterations' samples."""
        return models.landing_model(self.samples(), self.pool, self.mean)

    def model(self):
        """The model return of a step s from the mean, its gradient and its Hessian: the
        reward model with the landing model in place of b."""
        return ModelReturn(*self.reward_model(), *self.landing_model())

    def best_step(self, model):
        """(step, predicted gain): the model's best step of length <= radius; no step if
        the model promises no gain. SLSQP on the step in units of the radius, from the
        mean. The model has many maxima in the ball, nearly level, and SLSQP's path from
        the mean picks the one the samples bear out best (Newton's method from the mean
        alone finds maxima as high by the model, at an aRT 13 % higher: theory.md 6c),
        so on a model with a Hessian (gn's own) SLSQP runs SEARCH_ITERATIONS iterations
        and Newton's method in the ball (newton_in_ball) converges from there, at two
        thirds of SLSQP's cost to the end; a model without one (cgn's) is SLSQP's to
        the end. With a linear landing model m is a quadratic, whose one maximum in the
        ball Newton's method reaches from the mean at once; a large model (above R^10,
        whose runs keep SLSQP's path bit for bit) goes there without SLSQP."""
        exact = self.MODEL_HAS_HESSIAN
        base = model(np.zeros(self.dim))[0]
        if exact and self.reward_terms() > self.LARGE_MODEL and not np.any(model.curv):
            step = newton_in_ball(model, self.radius, np.zeros(self.dim))
        else:
            step = slsqp_step(model, base, self.radius, self.dim,
                              self.SEARCH_ITERATIONS if exact else models.SEARCH_TO_THE_END)
            if exact:
                step = newton_in_ball(model, self.radius, step)
        gain = float(model(step)[0] - base)
        if not (np.all(np.isfinite(step)) and gain > 0):
            return np.zeros(self.dim), 0.0
        return step, gain


def slsqp_step(model, base: float, radius: float, dim: int, iterations: int):
    """SLSQP's best step of the model within |s| <= radius after `iterations`, on the
    step in units of the radius, from the mean (base: the model's return there)."""
    from scipy.optimize import minimize

    def loss(x):
        value, gradient = model(radius * x)
        return base - value, -radius * gradient

    best = minimize(loss, np.zeros(dim), jac=True, method='SLSQP',
                    constraints=[{'type': 'ineq', 'fun': lambda x: 1.0 - x @ x,
                                  'jac': lambda x: -2.0 * x}],
                    options={'ftol': 1e-14, 'maxiter': iterations})
    return radius * best.x / max(1.0, float(np.linalg.norm(best.x)))


def newton_in_ball(model, radius: float, step, iterations: int = 60):
    """A local maximum of the model m within |s| <= radius, from s = step, by Newton's
    method with the ball kept exact: each iteration maximises m's second-order expansion
    about s over the whole ball (ball_maximum). Where that fails to raise m (far from a
    maximum, where the landing model bends) it takes Gauss-Newton's expansion instead,
    the landing linearised, and halves its move until m rises."""
    value, gradient, parts = model.expanded(step)
    for _ in range(iterations):
        # below this a gain is lost in the rounding of m itself
        floor = 1e-12 * max(1.0, abs(value))
        full, gauss_newton_part = model.hessians(parts)
        for gauss_newton in (False, True):
            hessian = gauss_newton_part if gauss_newton else full
            move = ball_maximum(hessian, gradient - hessian @ step, radius) - step
            while float(gradient @ move + 0.5 * move @ hessian @ move) > floor:
                trial = step + move
                trial_value, trial_gradient, trial_parts = model.expanded(trial)
                if trial_value > value or not gauss_newton:
                    break
                move = 0.5 * move
            else:
                continue
            if trial_value > value:
                break
        else:
            return step
        step, value, gradient, parts = trial, trial_value, trial_gradient, trial_parts
    return step
