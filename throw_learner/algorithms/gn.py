"""Gauss-Newton on the ball's landing point (docs/theory.md 6c): a gray-box learner
that models the landing point and the return's form, not only the return."""
from __future__ import annotations

import math

import numpy as np

from throw_learner.algorithms.base import EpisodicSearch, initial_sigma, pool_iterations
from throw_learner.algorithms.quadratic import (ball_maximum, block_features, block_quadratic_of,
                                                 block_size, fold_rows, least_squares,
                                                 quadratic_features, quadratic_of, quadratic_size,
                                                 solve_factor)


def reward_rows(algo, fit, start, end):
    """[quadratic terms of z, |b|^2, b, R] of algo's samples start..end, z in fit's frame."""
    z = (algo._samples[start:end] - fit['centre']) / fit['scale']
    b = algo._landings[start:end]
    return np.hstack([block_features(z, algo.blocks), np.einsum('ij,ij->i', b, b)[:, None], b,
                      algo._returns[start:end, None]])


def last_pool(samples, landings, batch_sizes, pool: int) -> tuple[np.ndarray, np.ndarray]:
    """The rows of samples and landings of the last `pool` batches (of batch_sizes)."""
    recent = int(batch_sizes[-pool:].sum())
    return samples[len(samples) - recent:], landings[len(landings) - recent:]


def fit_coefficients(fit: dict, large: bool):
    """The least-squares coefficients of gn's reward fit (solved once a fold)."""
    if fit['coef'] is None:
        factor = fit['factor']
        fit['coef'] = solve_factor(factor, factor.shape[1] - 1, triangular=large)[:, 0]
    return fit['coef']


def explains(fit: dict, batch, roundings: float) -> bool:
    """Whether the fit predicts the batch's returns to within `roundings` roundings of
    the largest return folded. Rows with no residual leave a least squares where it is,
    so such a batch need not be folded: the effort is exactly quadratic, and on this
    model the fit is exact once it has its terms' samples, until noise or a model it
    does not span (MuJoCo's arm)."""
    residual = batch[:, :-1] @ fit_coefficients(fit, True) - batch[:, -1]
    return float(np.abs(residual).max(initial=0.0)) \
        <= roundings * np.finfo(float).eps * fit['largest']


def effort_blocks(dim: int, blocks, full_terms: int, auto: int) -> int:
    """The blocks of theta whose efforts add (gn's `blocks`; 0: one while a quadratic of
    all of theta has at most full_terms terms, else `auto` where they divide theta)."""
    if isinstance(blocks, bool) or not isinstance(blocks, int) or blocks < 0 \
            or (blocks and dim % blocks):
        raise ValueError(f'blocks must be a whole number that divides the {dim} parameters '
                         f'(0: the default), got {blocks!r}')
    if blocks:
        return blocks
    return 1 if quadratic_size(dim) <= full_terms or dim % auto else auto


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
    DEFAULT_SIGMA = 100.0
    DEFAULT_POOL = 4
    SHRINK, GROW = 0.5, 3.0
    SPREAD_OF_STEP = 0.1  # the next draws' spread, as a fraction of the step
    MIN_SPREAD = 1e-3
    MIN_RADIUS = 1e-9
    # a ratio of actual to predicted gain below this shrinks the radius; above GOOD_RATIO
    # (with the step out at the radius) grows it
    POOR_RATIO, GOOD_RATIO = 0.25, 0.75
    STATE = {**EpisodicSearch.STATE, 'radius': 'number', '_samples': 'rows', '_returns': 'values',
             '_landings': 'table', '_batch_sizes': 'counts', '_pending': 'pending'}

    # The reward model's effort is one quadratic of all of theta while it has at most
    # this many terms (theta in R^10: the homework's runs bit for bit), a sum of one per
    # joint (AUTO_BLOCKS) above
    FULL_EFFORT_TERMS = 66
    AUTO_BLOCKS = 2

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
        self._fit = None  # the reward model's least squares so far (_reward_fit)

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
        if len(self._returns) < self.reward_terms() + 5:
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

    # Under noise, the draws' spread moves the landing by at least this many times the
    # landing model's residual, so that its slopes stand out of the noise.
    SIGNAL_TO_NOISE = 5.0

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
        return len(self._returns) >= self.reward_terms() + 5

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

    def reward_model(self):
        """(A, a, alpha, beta) of R ~ s^T A s + a^T s + alpha |b|^2 + beta^T b + const, with
        s the step from the mean, by least squares over every sample so far."""
        scale, centre, coef = self._reward_fit()
        k = block_size(self.dim, self.blocks)
        quad, lin, _ = block_quadratic_of(coef[:k] / np.r_[np.full(k - self.dim - 1, scale ** 2),
                                                             np.full(self.dim, scale), 1.0],
                                          self.dim, self.blocks)
        return quad, 2.0 * quad @ (self.mean - centre) + lin, coef[k], coef[k + 1:]

    # A model of more terms than R^10's full one (whose runs stay bit for bit) is folded
    # by a QR update and solved by back substitution, and a batch it already explains
    # is not folded (theory.md 6c)
    LARGE_MODEL = quadratic_size(10) + 3
    # explained: no row's residual above this many roundings of the largest return folded
    EXPLAINED = 1e4

    def _reward_fit(self):
        """(scale, centre, coefficients) of the reward model's least squares, kept as
        the R factor of the QR of [terms | returns], one batch folded in at a time (a
        (p + N) x p QR, not a QR of every sample each iteration). Its frame (centre,
        scale) is fixed by the batches up to the first with samples enough for a model:
        a quadratic in any frame spans the same functions, so the fit is the same; the
        folds follow the batches, not the calls, so a run restored from its state
        refits it bit for bit."""
        sizes, rows = self._batch_sizes, len(self._samples)
        if int(np.sum(sizes)) != rows:  # samples set by hand: one batch
            sizes = np.array([rows])
        first = min(int(np.searchsorted(np.cumsum(sizes), self.reward_terms() + 5)) + 1,
                    len(sizes))
        large = self.reward_terms() > self.LARGE_MODEL
        fit = self._fit
        if fit is None or fit['first'] != first or fit['rows'] > rows:
            head = int(sizes[:first].sum())
            x = self._samples[:head]
            fit = {'first': first, 'batches': first, 'rows': head, 'centre': x.mean(axis=0),
                   'scale': max(float(x.std()), 1e-300), 'coef': None,
                   'largest': float(np.abs(self._returns[:head]).max(initial=0.0))}
            fit['factor'] = np.linalg.qr(reward_rows(self, fit, 0, head), mode='r')
        while fit['batches'] < len(sizes):
            end = fit['rows'] + int(sizes[fit['batches']])
            batch = reward_rows(self, fit, fit['rows'], end)
            if not large:
                fit['factor'], fit['coef'] = np.linalg.qr(np.vstack([fit['factor'], batch]),
                                                          mode='r'), None
            elif not explains(fit, batch, self.EXPLAINED):
                fit['factor'], fit['coef'] = fold_rows(fit['factor'], batch), None
                fit['largest'] = max(fit['largest'], float(np.abs(batch[:, -1]).max(initial=0.0)))
            fit['batches'], fit['rows'] = fit['batches'] + 1, end
        self._fit = fit
        return fit['scale'], fit['centre'], fit_coefficients(fit, large)

    def set_state_values(self, state: dict) -> None:
        super().set_state_values(state)
        self._fit = None

    def landing_model(self):
        """(C, J, b0) of b ~ (s^T C_i s)_i + J s + b0, s the step from the mean, by least
        squares over the last `pool` iterations' samples: a quadratic once they are 1.2
        times its terms, linear before."""
        recent = int(self._batch_sizes[-self.pool:].sum())
        near, outcome = self._samples[-recent:] - self.mean, self._landings[-recent:]
        width = max(float(np.sqrt(np.mean(near ** 2))), 1e-300)
        w = near / width
        if recent >= 1.2 * quadratic_size(self.dim):
            coef = least_squares(quadratic_features(w), outcome)
            parts = [quadratic_of(c, self.dim) for c in coef.T]
            return (np.array([p[0] for p in parts]) / width ** 2,
                    np.array([p[1] for p in parts]) / width, np.array([p[2] for p in parts]))
        coef = least_squares(np.hstack([w, np.ones((recent, 1))]), outcome)
        return np.zeros((outcome.shape[1], self.dim, self.dim)), coef[:-1].T / width, coef[-1]

    def model(self):
        """The model return of a step s from the mean, its gradient and its Hessian: the
        reward model with the landing model in place of b."""
        return ModelReturn(*self.reward_model(), *self.landing_model())

    # SLSQP's iterations before Newton's method takes over (a model with a Hessian)
    SEARCH_ITERATIONS = 15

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
        exact = hasattr(model, 'hessian')
        base = model(np.zeros(self.dim))[0]
        if exact and self.reward_terms() > self.LARGE_MODEL and not np.any(model.curv):
            step = newton_in_ball(model, self.radius, np.zeros(self.dim))
        else:
            step = slsqp_step(model, base, self.radius, self.dim,
                              self.SEARCH_ITERATIONS if exact else 200)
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


class ModelReturn:
    """gn's model return m(s) = s^T A s + a^T s + alpha |b(s)|^2 + beta^T b(s) of a step s,
    with the quadratic landing b(s) = (s^T C_k s)_k + J s + b0: a quartic in s."""

    def __init__(self, quad, grad_q, alpha, beta, curv, jac, at):
        self.quad, self.grad_q, self.alpha, self.beta = quad, grad_q, alpha, beta
        self.curv, self.jac, self.at = curv, jac, at

    def landing(self, step):
        """b(s) and its Jacobian."""
        bent = self.curv @ step  # (k, d): C_k s
        return bent @ step + self.jac @ step + self.at, 2.0 * bent + self.jac

    def __call__(self, step):
        """m(s) and its gradient."""
        landing, d_landing = self.landing(step)
        value = step @ self.quad @ step + self.grad_q @ step + self.alpha * landing @ landing \
            + self.beta @ landing
        weights = 2.0 * self.alpha * landing + self.beta
        return value, 2.0 * self.quad @ step + self.grad_q + d_landing.T @ weights

    def hessian(self, step, gauss_newton=False):
        """m's Hessian at s; gauss_newton: without the landing's own curvature."""
        landing, d_landing = self.landing(step)
        hessian = self.quad + self.alpha * d_landing.T @ d_landing
        if not gauss_newton:
            hessian = hessian + np.tensordot(2.0 * self.alpha * landing + self.beta, self.curv,
                                             axes=1)
        return 2.0 * hessian


def newton_in_ball(model, radius: float, step, iterations: int = 60):
    """A local maximum of the model m within |s| <= radius, from s = step, by Newton's
    method with the ball kept exact: each iteration maximises m's second-order expansion
    about s over the whole ball (ball_maximum). Where that fails to raise m (far from a
    maximum, where the landing model bends) it takes Gauss-Newton's expansion instead,
    the landing linearised, and halves its move until m rises."""
    value, gradient = model(step)
    for _ in range(iterations):
        # below this a gain is lost in the rounding of m itself
        floor = 1e-12 * max(1.0, abs(value))
        for gauss_newton in (False, True):
            hessian = model.hessian(step, gauss_newton)
            move = ball_maximum(hessian, gradient - hessian @ step, radius) - step
            while float(gradient @ move + 0.5 * move @ hessian @ move) > floor:
                trial_value, trial_gradient = model(step + move)
                if trial_value > value or not gauss_newton:
                    break
                move = 0.5 * move
            else:
                continue
            if trial_value > value:
                break
        else:
            return step
        step, value, gradient = step + move, trial_value, trial_gradient
    return step
