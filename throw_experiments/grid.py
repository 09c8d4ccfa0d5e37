"""Running a grid's trials: each trial one algorithm from θ0 = 0 with its seed, in-process
on worker processes or one after the other through a ROS evaluator."""
from __future__ import annotations

import functools
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

from throw_experiments.grid_config import Grid
from throw_learner.algorithms import run
from throw_learner.record import status_of
from throw_sim.engines import engine_for
from throw_sim.model import ThrowConfig


# Worker processes per core at the most: the trials are CPU-bound, so more only cost
# memory (a worker is a Python with numpy, scipy and cma loaded).
WORKERS_PER_CORE = 4


def worker_count(jobs: int, tasks: int) -> int:
    """The worker processes for `tasks` trials asked to run on `jobs`: never more than
    the trials, nor than WORKERS_PER_CORE per core."""
    return max(1, min(jobs, tasks, WORKERS_PER_CORE * (os.cpu_count() or 1)))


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


def _run_task(args):
    grid, key, trial, threads = args
    return run_trial(grid, key, trial, threads=threads)


def run_grid(grid: Grid, jobs: int = 1, evaluator=None, progress=True,
             backend: str = 'in-process') -> list[dict]:
    """Every trial of the grid, in order: through `evaluator` one after the other if
    given (the ROS backend), else in-process on `jobs` worker processes."""
    workers = worker_count(jobs, len(grid.configurations) * grid.trials)
    # in parallel, each worker rolls out on one thread: the trials share the cores
    threads = 1 if workers > 1 else None
    tasks = [(grid, key, t, threads) for key in grid.configurations for t in range(grid.trials)]
    if evaluator is not None:
        return progress_map(lambda task: run_trial(*task[:3], evaluator=evaluator), tasks, 1,
                            f'{grid.name} ({backend})', 'run', progress)
    return progress_map(_run_task, tasks, workers, f'{grid.name} ({backend})', 'run', progress)


def progress_map(fn, tasks: list, workers: int, desc: str, unit: str, progress: bool) -> list:
    """[fn(task) for task in tasks], in order, on `workers` processes (fn then a module's
    function) or in this one, with a progress bar on stderr."""
    from tqdm import tqdm

    bar = tqdm(total=len(tasks), desc=desc, unit=unit, disable=not progress, file=sys.stderr,
               dynamic_ncols=True)
    results = []
    try:
        if workers > 1:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                for result in pool.map(fn, tasks, chunksize=1):
                    results.append(result)
                    bar.update()
        else:
            for task in tasks:
                results.append(fn(task))
                bar.update()
    finally:
        bar.close()
    return results
