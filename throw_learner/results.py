"""A learning run's folder: result.json, the learning curve and the 5-panel throw."""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from msg_utils.params import plain_name_problem
from throw_learner.algorithms import EpisodicSearch
from throw_sim.model import ThrowConfig, simulate
from throw_sim.render import five_panel_figure, pyplot

RESULT_FILE = 'result.json'
CURVE_FILE = 'learning_curve.png'
THROW_FILE = 'throw.png'


def json_number(x):
    """JSON has no inf or NaN: those become null (the run's status says why)."""
    x = float(x)
    return x if math.isfinite(x) else None


def json_array(a):
    a = np.asarray(a, dtype=float)
    if a.ndim == 0:
        return json_number(a)
    return [json_array(v) for v in a]


def new_run_dir(output_dir, run_name: str) -> Path:
    """A new folder output_dir/run_name, with a numeric suffix if that name is taken.

    The name is one plain path component, so nothing lands outside output_dir;
    mkdir is the test of "taken", so two runs racing for a name both get a folder.
    """
    problem = plain_name_problem(run_name)
    if problem:
        raise ValueError(f'run name {problem}')
    parent = Path(output_dir)
    parent.mkdir(parents=True, exist_ok=True)
    for n in range(1, 10_000):
        path = parent / (run_name if n == 1 else f'{run_name}-{n}')
        try:
            path.mkdir()
            return path
        except FileExistsError:
            continue
    raise FileExistsError(f'{parent / run_name}: every numbered variant is taken')


def default_run_name(algorithm: str, seed: int) -> str:
    """<algorithm>_seed<seed>_<date-time>-<tag>: the tag keeps two runs started in the
    same second apart."""
    return f'{algorithm}_seed{seed}_{time.strftime("%Y%m%d-%H%M%S")}-{os.urandom(2).hex()}'


def status_of(stop: dict, interrupted: str = '') -> str:
    if interrupted:
        return 'interrupted'
    for key in ('diverged', 'tolerance', 'max_iterations'):
        if key in stop:
            return {'tolerance': 'converged'}.get(key, key)
    return 'running'


def result_record(algo: EpisodicSearch, *, backend: str, model: ThrowConfig | None,
                  wall_time: float,
                  final_policy_return: float, interrupted: str = '', extra=None) -> dict:
    stop = algo.stop()
    record = {
        'algorithm': algo.name,
        'params': algo.params(),
        'seed': algo.seed,
        'backend': backend,
        'status': status_of(stop, interrupted),
        'stop_reasons': {k: str(v) for k, v in stop.items()},
        'converged': algo.converged,
        'iterations': len(algo.history),
        'evaluations': algo.evaluations,
        'mean_returns': [json_number(h.mean_return) for h in algo.history],
        'min_returns': [json_number(h.min_return) for h in algo.history],
        'max_returns': [json_number(h.max_return) for h in algo.history],
        'final_mean_return': json_number(algo.history[-1].mean_return) if algo.history else None,
        'final_mean': json_array(algo.mean),
        'final_cov': json_array(algo.cov),
        'final_std': json_array(algo.std),
        'final_policy_return': json_number(final_policy_return),
        'wall_time_s': wall_time,
        'model': asdict(model) if model is not None else None,
        'libraries': algo.provenance(),
    }
    if interrupted:
        record['interrupted'] = interrupted
    if extra:
        record.update(extra)
    return record


def learning_curve_figure(mean_returns, path, title: str = '') -> None:
    """-R̄ per iteration on a log axis; non-finite points (overflow) are left out."""
    r = np.asarray([np.nan if v is None else v for v in mean_returns], dtype=float)
    it = np.arange(1, r.size + 1)
    ok = np.isfinite(r) & (r < 0)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.plot(it[ok], -r[ok], '-o', ms=3)
    ax.set_yscale('log')
    ax.set_xlabel('iteration')
    ax.set_ylabel('-(average return)')
    ax.grid(alpha=0.3, which='both')
    if not ok.all():
        ax.text(0.02, 0.02, f'{int((~ok).sum())} iteration(s) not finite (overflow), not drawn',
                transform=ax.transAxes, fontsize=8, color='tab:red')
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_run(run_dir: Path, record: dict, mean_policy, model: ThrowConfig | None) -> Path:
    """Write the files of a run into run_dir and return the result.json path: the throw
    figure only where the server has a throw model."""
    label = f'{record["algorithm"]} (seed {record["seed"]}), {record["status"]}'
    learning_curve_figure(record['mean_returns'], run_dir / CURVE_FILE, label)
    theta = np.asarray(mean_policy, dtype=float)
    if model is not None and np.all(np.isfinite(theta)):
        rollout = simulate(theta, model)
        five_panel_figure(rollout.elbow, rollout.hand, rollout.ball, model.target,
                          run_dir / THROW_FILE,
                          f'final mean policy: R = {rollout.reward:.4g}  ({label})')
    path = run_dir / RESULT_FILE
    path.write_text(json.dumps(record, indent=2) + '\n')
    return path
