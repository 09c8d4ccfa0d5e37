"""Running a grid's trials: each trial one algorithm from θ0 = 0 with its seed, in-process
on worker processes or Ray's (throw_experiments.sweep), or one after the other
through a ROS evaluator."""
from __future__ import annotations

import functools
import time

from throw_experiments.grid_config import Grid
from throw_experiments.sweep import Backend, Trial, TrialStore, run_trials
from throw_learner.algorithms import run
from throw_learner.record import status_of
from throw_sim.engines import engine_for
from throw_sim.model import ThrowConfig


@functools.cache
def in_process_evaluator(engine: str = 'hw4', threads: int | None = None):
    """One evaluator per process and engine: building one runs the oracle's recursions
    (hw4) or loads a model (mujoco) once."""
    return engine_for(ThrowConfig(engine=engine), threads)


def run_trial(grid: Grid, key: str, trial: int, evaluator=None, threads: int | None = None) -> dict:
    """One trial; an exception is recorded, not raised, so a sweep can count crashes.
    In-process, the grid's engine rolls out on `threads` threads (None: one per core)."""
    cfg = grid.configurations[key]
    seed = grid.seed + trial
    evaluator = evaluator or in_process_evaluator(grid.engine, threads)
    start = time.perf_counter()
    algo = grid.build(cfg, seed)
    try:
        stop = run(algo, evaluator)
        error = ''
    except Exception as exc:  # noqa: BLE001 - a crash is a result of the sweep
        stop, error = {}, f'{type(exc).__name__}: {exc}'
    returns = [h.mean_return for h in algo.history]
    return {'configuration': key, 'trial': trial, 'seed': seed, 'returns': returns,
            'status': 'crashed' if error else status_of(stop),
            'error': error, 'iterations': len(returns), 'evaluations': algo.evaluations,
            'final_mean': algo.mean.tolist(), 'wall_time_s': time.perf_counter() - start}


def _grid_trial(grid: Grid, key: str, trial: int, threads: int | None) -> dict:
    return run_trial(grid, key, trial, threads=threads)


def grid_trials(grid: Grid) -> list[Trial]:
    """The grid's trials, configuration after configuration; a trial's identity the
    settings its run depends on, so that one config's trials stay its own after
    `trials` grows."""
    return [Trial(key, repr(('grid', grid.engine, grid.num_samples, grid.max_iterations, key,
                             cfg, t, grid.seed + t)), (grid, key, t))
            for key, cfg in grid.configurations.items() for t in range(grid.trials)]


def run_grid(grid: Grid, jobs: int = 1, evaluator=None, progress=True,
             backend: Backend | None = None, store: TrialStore | None = None,
             fresh: bool = False) -> list[dict]:
    """Every trial of the grid, in order: through `evaluator` one after the other if
    given (the ROS backend), else on `backend` (default: `jobs` worker processes here)."""
    backend = backend or Backend(jobs=jobs)
    trials = grid_trials(grid)
    if evaluator is not None:
        return run_trials(lambda g, k, t, _threads: run_trial(g, k, t, evaluator=evaluator),
                          trials, Backend(), f'{grid.name} (ros)', 'run', progress, store, fresh)
    return run_trials(_grid_trial, trials, backend, f'{grid.name} ({backend.name})', 'run',
                      progress, store, fresh)
