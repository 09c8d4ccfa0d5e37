"""What every algorithm shares: the ask/tell base with its Gaussian search
distribution, iteration log and stopping rules, and the checks of the settings
every algorithm takes.

``ask()`` returns the parameter vectors to try, ``tell(thetas, rewards, landings)``
updates the search distribution from their returns (the landing points are used
only by the learners that model them), and ``stop()`` returns a dict of the
termination criteria that hold (empty while the run should go on). None of them
knows how the returns were computed, so the same object runs in-process, in an
experiment grid, or behind the ROS learner node.
"""
from __future__ import annotations

import importlib
import math
import sys
from dataclasses import dataclass

import numpy as np

# Seeds go to numpy's generators and to cma, whose own seeding takes 32 bits (cma
# gets seed + 1); the ROS parameter is an int64, so the range is set here.
MAX_SEED = 2 ** 31 - 1
# What every learner's constructor takes besides its own hyperparameters.
COMMON = ('dim', 'num_samples', 'max_iterations', 'tolerance', 'seed', 'noisy', 'reevaluate')
# The longest parameter vector a learner takes: its covariance is dim x dim, and the
# quadratic models of more, dmore and gn have (dim + 1)(dim + 2)/2 terms.
MAX_DIM = 1000


@dataclass
class IterationRecord:
    iteration: int
    evaluations: int
    mean_return: float  # of the samples that did not fail (NaN if every one did)
    min_return: float
    max_return: float
    failures: int = 0  # samples the rollout of which failed or was stopped
    spread: float = 0.0  # the standard error of mean_return


# The columns of the iteration log in a checkpoint (one before failures were counted
# has the first five).
HISTORY_COLUMNS = 7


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


def or_default(name: str, value, default: float) -> float:
    """A positive hyperparameter that several algorithms take with different defaults:
    0 in every constructor, where it stands for the algorithm's own DEFAULT_<NAME>."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
        raise ValueError(f'{name} must be a positive number (0: the default, {default:g}), '
                         f'got {value!r}')
    return float(value or default)


class EpisodicSearch:
    """What every algorithm shares: a Gaussian search distribution, the iteration
    log, and the stopping rules (iteration budget, |R̄_k - R̄_{k-1}| < tolerance,
    divergence)."""

    name = 'base'

    # What a run changes as it goes, besides the generator and the history, and the
    # kind of each: a checkpoint holds these and checks each kind when it reads them
    # back (throw_learner/checkpoint.py), so that a resumed run is the run that never
    # stopped.
    STATE = {'mean': 'vector', 'cov': 'matrix', 'evaluations': 'count', 'diverged_reason': 'text'}

    # A run whose average return falls this many times below its first
    # iteration's is reported as diverged (PG without a baseline gets there in
    # about five iterations, on its way to overflowing float64).
    DIVERGENCE_FACTOR = 1e6

    # What tell() does with the samples whose rollouts failed (docs/theory.md, "Failed
    # rollouts"): 'drop' them before _update (which is skipped when fewer than two are
    # left), or 'keep' them for _update, each with the return -inf and no landing.
    FAILED_ROWS = 'drop'

    # The modules its update imports on first use (scipy.optimize takes a third of a
    # second): a run loads them before its clock starts (load_solvers), so that its
    # first iteration is not the slowest.
    SOLVERS: tuple = ()

    # Whether ask() changes nothing of the state but the generator's: a run then copies
    # the state for its checkpoint once the next batch is out, with the generator as it
    # was at the tell (throw_learner/run.py), not between the tell and the ask, where
    # the simulators wait. A learner whose ask() keeps what it asked (cmaes, the
    # contextual ones) leaves it False; a test holds every True one to it.
    ASK_DRAWS_ONLY = False

    # What --help and docs/nodes.md say of a plugin's own hyperparameters, by name.
    DESCRIPTIONS: dict = {}

    # The packages whose objects its state may keep pickled (STATE kind 'object'): a
    # checkpoint lets only their classes through when it is read (cmaes: cma's).
    PICKLED_FROM: tuple = ()

    # The contexts (targets) of the rows the last ask() gave, for a learner of one policy
    # over many targets (contextual.py); None: every row at the server's own.
    asked_contexts = None

    def __init__(self, mean, cov, num_samples=25, max_iterations=100, tolerance=1e-3, seed=0,
                 noisy=False, reevaluate=1, *, given: dict):
        """`given` holds the subclass's own constructor arguments as passed, so that
        params() can hand them back (one spelling: the constructor's). noisy: the returns
        are noisy (the stop rule then asks for confidence, and learners that can use it
        are robust to it); reevaluate: rollouts per sample, their returns averaged."""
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
        if not isinstance(noisy, bool):
            raise ValueError(f'noisy must be true or false, got {noisy!r}')
        if isinstance(reevaluate, bool) or not isinstance(reevaluate, (int, np.integer)) \
                or not 1 <= reevaluate <= 1000:
            raise ValueError(f'reevaluate must be a whole number of rollouts 1 to 1000, got '
                             f'{reevaluate!r}')
        self.noisy, self.reevaluate = noisy, int(reevaluate)
        self.num_samples = int(num_samples)
        self.max_iterations = int(max_iterations)
        self.tolerance = float(tolerance)
        self.seed = int(seed)
        self.rng = np.random.default_rng(seed)
        self.history: list[IterationRecord] = []
        self.evaluations = 0
        self.diverged_reason = ''
        self._given = dict(given)


    @classmethod
    def default_of(cls, name: str):
        """What 0 stands for in this algorithm's hyperparameter `name` (its DEFAULT_<NAME>
        constant, the one home of that default), or None where 0 is a value like any other."""
        return getattr(cls, f'DEFAULT_{name.upper()}', None)

    @property
    def dim(self) -> int:
        return self.mean.size

    def start_at(self, theta0) -> None:
        """Search from theta0 instead of 0 (before the first ask: a policy learned
        elsewhere, to be carried over)."""
        if self.history:
            raise ValueError('start_at() is for a run that has not begun')
        theta0 = np.asarray(theta0, dtype=float)
        if theta0.shape != self.mean.shape or not np.isfinite(theta0).all():
            raise ValueError(f'the start must be {self.dim} finite numbers, got {theta0.shape}')
        self.mean = theta0.copy()

    @property
    def final_policy(self) -> np.ndarray:
        """The policy a run reports as its result: one the run has judged by its returns.
        The search distribution's mean, for a learner that moves it only on evidence."""
        return self.mean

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

    def tell(self, thetas, rewards, landings=None, failed=None, rollouts=None) -> None:
        """landings, each rollout's final ball position, are used only by the learners
        that model them (gn); failed (N,) says which samples' rollouts failed or were
        stopped (their returns are not returns: FAILED_ROWS says what is done with
        them); rollouts: how many the batch cost (N by default; N times reevaluate)."""
        thetas = np.asarray(thetas, dtype=float)
        rewards = np.asarray(rewards, dtype=float)
        if thetas.shape != (rewards.size, self.dim):
            raise ValueError(f'tell() needs thetas of shape ({rewards.size}, {self.dim}), '
                             f'got {thetas.shape}')
        failed = np.zeros(rewards.size, dtype=bool) if failed is None else np.asarray(failed, bool)
        self.evaluations += rewards.size if rollouts is None else int(rollouts)
        good = rewards[~failed]
        with np.errstate(over='ignore', invalid='ignore'):
            mean_return = float(np.mean(good)) if good.size else math.nan
            spread = float(np.std(good) / math.sqrt(good.size)) if good.size > 1 else math.inf
        self.history.append(IterationRecord(
            iteration=len(self.history) + 1, evaluations=self.evaluations,
            mean_return=mean_return, min_return=float(np.min(good)) if good.size else math.nan,
            max_return=float(np.max(good)) if good.size else math.nan,
            failures=int(failed.sum()), spread=spread))
        if not good.size:
            return  # nothing to learn from: reported (the iteration's failures), not a crash
        try:
            self._learn(thetas, rewards, landings, failed)
        except (np.linalg.LinAlgError, FloatingPointError, OverflowError) as exc:
            # the batch's numbers are past what its linear algebra computes (returns of
            # 1e300 at sigma 1e150): the run has diverged, as when they overflow
            self.diverged_reason = (f'its update broke down on returns of {mean_return:.3g} '
                                    f'({type(exc).__name__}: {exc})')
            return
        first = next(h.mean_return for h in self.history if h.failures < self.num_samples)
        if not math.isfinite(mean_return):
            self.diverged_reason = f'the average return is {mean_return} (overflow)'
        elif first < 0 and mean_return < self.DIVERGENCE_FACTOR * first:
            self.diverged_reason = (f'the average return fell to {mean_return:.3g}, over '
                                    f'{self.DIVERGENCE_FACTOR:.0e} times below the first '
                                    f"iteration's {first:.3g}")
        elif not (np.all(np.isfinite(self.mean)) and np.all(np.isfinite(self.cov))):
            self.diverged_reason = 'the search distribution overflowed to inf/nan'

    def _learn(self, thetas, rewards, landings, failed) -> None:
        """_update() on the batch, its failed samples dropped or kept (FAILED_ROWS)."""
        if failed.any() and self.FAILED_ROWS == 'drop':
            if (~failed).sum() < 2:
                return
            thetas, rewards = thetas[~failed], rewards[~failed]
            landings = None if landings is None else np.asarray(landings)[~failed]
        elif failed.any():
            rewards = np.where(failed, -np.inf, rewards)
            if landings is not None:
                landings = np.where(failed[:, None], np.nan, np.asarray(landings, dtype=float))
        with np.errstate(over='ignore', invalid='ignore'):
            self._update(thetas, rewards, landings)

    def precompute(self, thetas: np.ndarray) -> None:
        """While the batch of thetas is out: the part of the next update that needs no
        returns (none here; MORE's fit)."""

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
            last, before = self.history[-1], self.history[-2]
            change = abs(last.mean_return - before.mean_return)
            if self.noisy:  # the change must be below tolerance with 95% confidence
                change += 2.0 * math.hypot(last.spread, before.spread)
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
                'max_iterations': self.max_iterations, 'tolerance': self.tolerance,
                'noisy': self.noisy, 'reevaluate': self.reevaluate}

    def provenance(self) -> dict:
        """Versions of outside libraries the run depends on, for result files."""
        return {}

    def state(self) -> dict:
        """Everything the rest of the run depends on, beyond the constructor's arguments:
        the STATE attributes, the generator's state and the iteration log."""
        out = self.state_values()
        out['rng'] = self.rng.bit_generator.state
        out['history'] = np.array([[h.iteration, h.evaluations, h.mean_return, h.min_return,
                                    h.max_return, h.failures, h.spread]
                                   for h in self.history]).reshape(-1, HISTORY_COLUMNS)
        return out

    def state_values(self) -> dict:
        """The STATE entries as they are now."""
        return {name: getattr(self, name) for name in self.STATE}

    def set_state_values(self, state: dict) -> None:
        for name in self.STATE:
            setattr(self, name, state[name])

    def state_problem(self, state: dict) -> str:
        """What is inconsistent in a state() read back, each STATE entry already of its
        kind (algorithms/state.py checks that first): what the entries say of each other
        ('' if nothing). A learner adds its own invariants, then asks this one's."""
        history = np.asarray(state['history'])
        done = int(history[-1, 1]) if len(history) else 0
        if state['evaluations'] != done:
            return f'evaluations is {state["evaluations"]}, its history says {done}'
        return ''

    def restore(self, state: dict) -> None:
        """Go on from state(), taken from an algorithm built with the same arguments."""
        missing = sorted(set(self.STATE) - set(state))
        if missing:
            raise ValueError(f'the state of {self.name} lacks {", ".join(missing)}')
        self.set_state_values(state)
        self.rng.bit_generator.state = state['rng']
        self.history = [IterationRecord(int(row[0]), int(row[1]), *map(float, row[2:5]),
                                        int(row[5]) if len(row) > 5 else 0,
                                        float(row[6]) if len(row) > 6 else 0.0)
                        for row in np.asarray(state['history'], dtype=float)]


def load_solvers(algorithm: EpisodicSearch) -> None:
    """Import the modules an algorithm's update imports on first use (its SOLVERS)."""
    for module in algorithm.SOLVERS:
        importlib.import_module(module)


def safe_cholesky(cov):
    """Cholesky factor of cov, or of its nearest PD matrix (clipped eigenvalues) if it
    is numerically semi-definite."""
    try:
        return np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        vals, vecs = np.linalg.eigh(0.5 * (cov + cov.T))
        floor = max(vals.max(), 1e-300) * 1e-12
        return vecs * np.sqrt(np.maximum(vals, floor))
