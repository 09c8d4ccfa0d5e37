"""Your own learner, as a plugin: the cross-entropy method, in a few lines.

A learner is a subclass of throw_learner.algorithms.EpisodicSearch that implements
_update(); ask(), tell(), the stopping rules, checkpoints and the run's record come
with it. pyproject.toml beside this file names it in the entry-point group
`ball_throw.algorithms`; once it is installed (`pip install ./examples`, or with
`--target DIR` and DIR on PYTHONPATH), it is used as any built-in one:

    throw_learner --ros-args -p algorithm:=cem -p cem.elite:=0.2
    # a grid or benchmark config: {algorithm: cem, params: {elite: 0.2}}
    # a Learn goal: algorithm "cem", params '{"elite": 0.2}'
"""
import numpy as np

from throw_learner.algorithms import EpisodicSearch


class CrossEntropy(EpisodicSearch):
    """Each iteration the best `elite` fraction of the samples refits the search
    distribution, a Gaussian with a diagonal covariance no narrower than `floor`."""

    name = 'cem'
    # what `throw_learner --help` and docs/nodes.md say of each hyperparameter
    DESCRIPTIONS = {'elite': 'the fraction of each batch that refits the Gaussian, in (0, 1].',
                    'sigma': 'the initial standard deviation of each parameter.',
                    'floor': 'the least standard deviation, so that the search goes on.'}

    def __init__(self, dim, elite=0.25, sigma=300.0, floor=1.0, **kw):
        if not 0 < elite <= 1 or not sigma > 0 or not floor > 0:
            raise ValueError(f'cem needs 0 < elite <= 1, sigma > 0 and floor > 0; got elite '
                             f'{elite}, sigma {sigma}, floor {floor}')
        super().__init__(np.zeros(dim), sigma ** 2 * np.eye(dim), **kw,
                         given=dict(dim=dim, elite=elite, sigma=sigma, floor=floor))
        self.elite, self.floor = elite, floor

    def _update(self, thetas, rewards, landings):
        count = max(2, round(self.elite * len(rewards)))
        best = thetas[np.argsort(-rewards, kind='stable')[:count]]
        self.mean = best.mean(axis=0)
        self.cov = np.diag(np.maximum(best.var(axis=0), self.floor ** 2))
