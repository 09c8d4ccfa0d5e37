"""CMA-ES from the `cma` package behind the project's ask/tell (the usual baseline),
and the seeding every use of cma in the project shares."""
from __future__ import annotations

import numpy as np

from throw_learner.algorithms.base import EpisodicSearch, initial_sigma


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
    SOLVERS = ('cma',)
    # cma is told its whole population: a failed sample ranks below every other one
    FAILED_ROWS = 'keep'
    DEFAULT_SIGMA = 100.0
    # The cma object carries its own generator (randn) and its whole adaptation; a
    # checkpoint keeps it pickled, and lets only cma's classes through when read.
    STATE = {**EpisodicSearch.STATE, 'es': 'object'}
    PICKLED_FROM = ('cma',)

    def __init__(self, dim, sigma=0.0, **kw):
        given = dict(dim=dim, sigma=sigma)
        sigma = initial_sigma(sigma, self.DEFAULT_SIGMA)
        super().__init__(np.zeros(dim), sigma ** 2 * np.eye(dim), given=given, **kw)
        self.sigma0 = sigma
        self.es = self._strategy(np.zeros(dim))
        self._asked = None

    def state_problem(self, state: dict) -> str:
        import cma

        if not isinstance(state['es'], cma.CMAEvolutionStrategy):
            return f'es must be cma\'s CMAEvolutionStrategy, got {type(state["es"]).__name__}'
        return super().state_problem(state)

    def _strategy(self, x0):
        import cma

        return cma.CMAEvolutionStrategy(x0, self.sigma0, {
            **cma_seeding(self.seed), 'popsize': self.num_samples,
            'maxiter': 10 ** 9, 'tolfun': 0, 'tolx': 0, 'tolfunhist': 0, 'tolflatfitness': 10 ** 9,
            'tolstagnation': 10 ** 9, 'tolconditioncov': 1e300})

    def start_at(self, theta0) -> None:
        super().start_at(theta0)
        self.es = self._strategy(self.mean.copy())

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
