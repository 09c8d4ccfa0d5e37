"""A learned contextual policy as a run folder keeps it, with no ROS in it: read from the
run's result.json (its `policy`: W, Sigma, the features and the region; its `model`),
checked, and asked for a target: the policy's mean theta = W phi(target) there, and
where the run's model throws it, noise-free, if a model view can say (policy_node.py
serves both).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from throw_learner.algorithms import CONTEXTUAL_NAMES
from throw_learner.algorithms.contextual import (check_features, check_region,
                                                 context_features, policy_mean)
from throw_contract.evaluate import outside
from throw_learner.run_folder import RESULT_FILE, folder_in, read_record
from throw_learner.model_view import ModelView


class PolicyError(ValueError):
    """A run folder that holds no usable policy, or a target it cannot be asked for."""


@dataclass
class LearnedPolicy:
    W: np.ndarray  # (dim, F)
    cov: np.ndarray  # (dim, dim)
    features: str
    region: np.ndarray  # (2, k): the lows, then the highs
    algorithm: str
    model: dict | None  # the model it was learned on, as its servers declared it
    fingerprint: str | None = None  # that model's, as its simulators declared it
    view: ModelView | None = None  # what a layer that knows the models tells of it

    @property
    def context_size(self) -> int:
        return self.region.shape[1]

    def target_problem(self, target) -> str:
        """Why the policy cannot be asked for `target` ('' if it can)."""
        target = np.asarray(target, dtype=float).ravel()
        if target.size != self.context_size:
            return (f'a target has {self.context_size} numbers (the policy\'s contexts), '
                    f'got {target.size}')
        if not np.isfinite(target).all():
            return f'a target must be finite, got {target.tolist()}'
        if outside(target, self.region).any():
            return (f'the target {target.tolist()} is outside the region the policy was '
                    f'learned over, {self.region.ravel().tolist()}')
        return ''

    def theta(self, target) -> np.ndarray:
        """The policy's mean parameter vector for `target` (PolicyError if it cannot)."""
        problem = self.target_problem(target)
        if problem:
            raise PolicyError(problem)
        phi = context_features(np.asarray(target, dtype=float)[None], self.region, self.features)
        return policy_mean(self.W, phi)[0]

    def model_difference(self, served: dict | None, fingerprint: str | None) -> str:
        """How a simulator's model (as its parameters declare it, and its fingerprint)
        differs from the one the policy was learned on ('' if it does not, or if either
        side does not say)."""
        if self.model is not None and served is not None:
            differ = ', '.join(f'{k} {served[k]!r} (not {v!r})' for k, v in self.model.items()
                               if k in served and served[k] != v)
            if differ:
                return differ
        if self.fingerprint and fingerprint and fingerprint != self.fingerprint:
            return f'fingerprint {fingerprint} (not {self.fingerprint}): the same parameters, ' \
                   'another compiled model'
        return ''

    def predicted_landing(self, theta, target) -> np.ndarray | None:
        """Where the run's model throws theta at `target`, without noise or failures
        (limits kept: they stop a rollout whatever its seed); None where the run had no
        model, or its model cannot be computed here (a MuJoCo file on another host)."""
        if self.model is None or self.view is None:
            return None
        return self.view.landing(self.model, np.asarray(theta, dtype=float), target)


def load_policy(output_dir: str, run: str, view: ModelView | None = None) -> LearnedPolicy:
    """The policy of run folder output_dir/run (PolicyError naming the first problem);
    view: what can be told of its model (its prediction of where a policy lands)."""
    try:
        path = folder_in(output_dir, run, 'run') / RESULT_FILE
    except ValueError as exc:
        raise PolicyError(str(exc)) from None
    try:
        record = read_record(path)
    except ValueError as exc:
        raise PolicyError(str(exc)) from None
    return policy_of(record, str(path), view)


def policy_of(record: dict, where: str, view: ModelView | None = None) -> LearnedPolicy:
    """The policy a result record holds, each part checked."""
    policy = record.get('policy')
    algorithm = record.get('algorithm')
    if policy is None:
        raise PolicyError(f'{where} holds no contextual policy: {algorithm!r} ' + (
            'wrote none' if algorithm in CONTEXTUAL_NAMES else 'learns one target (a '
            f'contextual learner is {", ".join(sorted(CONTEXTUAL_NAMES))})'))
    if not isinstance(policy, dict):
        raise PolicyError(f'{where}: its policy must be a mapping (W, cov, features, region), '
                          f'got {type(policy).__name__}')
    try:
        region = check_region(policy.get('region'))
        features = policy.get('features')
        check_features(features)
        w = np.asarray(policy.get('W'), dtype=float)
        cov = np.asarray(policy.get('cov'), dtype=float)
    except (TypeError, ValueError) as exc:
        raise PolicyError(f'{where}: its policy is not sound: {exc}') from None
    count = context_features(region[:1], region, features).shape[1]
    if w.ndim != 2 or w.shape[1] != count or not np.isfinite(w).all():
        raise PolicyError(f'{where}: its policy\'s W must be finite, of {count} columns for '
                          f'{features} features, got shape {w.shape}')
    if cov.shape != (w.shape[0], w.shape[0]) or not np.isfinite(cov).all():
        raise PolicyError(f'{where}: its policy\'s cov must be a finite {w.shape[0]} x '
                          f'{w.shape[0]} matrix, got shape {cov.shape}')
    model = record.get('model')
    if model is not None and not isinstance(model, dict):
        raise PolicyError(f'{where}: its model must be a mapping of the model\'s parameters, '
                          f'got {type(model).__name__}')
    problem = view.problem(model, w.shape[0]) if model and view is not None else ''
    if problem:
        raise PolicyError(f'{where}: {problem}')
    fingerprint = record.get('model_fingerprint')
    return LearnedPolicy(w, cov, features, region, str(policy.get('algorithm', '')), model,
                         fingerprint if isinstance(fingerprint, str) and fingerprint else None,
                         view)

