"""A learning run's record (result.json): its settings, every iteration, its final
policy and why it ended, as strict JSON."""
from __future__ import annotations

import math

import numpy as np

from throw_learner.algorithms import EpisodicSearch


def json_number(x):
    """JSON has no inf or NaN: those become null (the run's status says why)."""
    x = float(x)
    return x if math.isfinite(x) else None


def json_array(a):
    a = np.asarray(a, dtype=float)
    if a.ndim == 0:
        return json_number(a)
    return [json_array(v) for v in a]


def status_of(stop: dict, interrupted: str = '', failure: str = '') -> str:
    """A run's status in result.json: failed (exit 1) before interrupted before why the
    learner stopped."""
    if failure:
        return 'failed'
    if interrupted:
        return 'interrupted'
    for key in ('diverged', 'tolerance', 'max_iterations'):
        if key in stop:
            return {'tolerance': 'converged'}.get(key, key)
    return 'running'


def result_record(algo: EpisodicSearch, *, backend: str, model: dict | None,
                  wall_time: float,
                  final_policy_return: float, interrupted: str = '', failure: str = '',
                  extra=None) -> dict:
    """The record of a run that ended; `extra` cannot put a NaN or inf in it."""
    stop = algo.stop()
    record = {
        'algorithm': algo.name,
        'params': algo.params(),
        'seed': algo.seed,
        'backend': backend,
        'status': status_of(stop, interrupted, failure),
        'stop_reasons': {k: str(v) for k, v in stop.items()},
        'converged': algo.converged,
        'iterations': len(algo.history),
        'evaluations': algo.evaluations,
        'mean_returns': [json_number(h.mean_return) for h in algo.history],
        'failures': [h.failures for h in algo.history],
        'min_returns': [json_number(h.min_return) for h in algo.history],
        'max_returns': [json_number(h.max_return) for h in algo.history],
        'final_mean_return': json_number(algo.history[-1].mean_return) if algo.history else None,
        'final_mean': json_array(algo.final_policy),
        'final_cov': json_array(algo.cov),
        'final_std': json_array(algo.std),
        'final_policy_return': json_number(final_policy_return),
        'wall_time_s': wall_time,
        'model': model,  # as the servers declared it (None: they declared none)
        'libraries': algo.provenance(),
    }
    if interrupted:
        record['interrupted'] = interrupted
    if failure:
        record['failure'] = failure
    if extra:
        record.update({key: json_value(value) for key, value in extra.items()})
    return record


def json_value(value):
    """value with every float in it that JSON cannot hold (inf, NaN) made null."""
    if isinstance(value, float):
        return json_number(value)
    if isinstance(value, dict):
        return {k: json_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_value(v) for v in value]
    return value
