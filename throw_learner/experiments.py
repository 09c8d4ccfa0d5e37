"""`throw_experiments`: the homework's grid of algorithms x trials, its figures and tables;
or, for a benchmark config, every learner's runtimes to a target (aRT, as COCO counts them).

    throw_experiments config/hw4.yaml                 # in-process, all cores
    throw_experiments config/hw4.yaml --backend ros   # through a running throw_sim
    throw_experiments config/hw4.yaml --sweep 100     # every configuration on 100 seeds
    throw_experiments config/art.yaml                 # aRT and its ECDF, with pycma baselines

Writes results/experiments/<name>/. For a grid: one PNG and CSV per figure, summary.md
and summary.csv, the 5-panel throw of each configuration's best final policy, and
runs.json with every trial's numbers (the format is in grid_config). For a benchmark
(a config with a `budget`; format in benchmark): summary.md and summary.csv with aRT
per configuration and target, in evaluations and in iterations, ecdf.png, traces.json.
"""
from __future__ import annotations

import throw_learner.single_thread_blas  # noqa: F401  (before numpy)

import argparse  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from pathlib import Path  # noqa: E402

from throw_learner import benchmark  # noqa: E402
from throw_learner.algorithms import run  # noqa: E402
from throw_learner.grid_config import (ConfigError, Grid, check_seeds, load_grid,  # noqa: E402
                                       read_yaml)
from throw_learner.grid_report import write_outputs  # noqa: E402
from throw_learner.results import status_of  # noqa: E402
from throw_sim.interface import NAMES as SIM_NAMES, EVALUATE  # noqa: E402
from throw_sim.model import BatchEvaluator, ThrowConfig  # noqa: E402


_EVALUATOR = None


def in_process_evaluator():
    global _EVALUATOR
    if _EVALUATOR is None:
        _EVALUATOR = BatchEvaluator()
    return _EVALUATOR


def run_trial(grid: Grid, key: str, trial: int, evaluator=None) -> dict:
    """One trial; an exception is recorded, not raised, so a sweep can count crashes."""
    cfg = grid.configurations[key]
    seed = grid.seed + trial
    evaluator = evaluator or in_process_evaluator()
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
    grid, key, trial = args
    return run_trial(grid, key, trial)


def run_grid(grid: Grid, jobs: int = 1, evaluator=None, progress=True,
             backend: str = 'in-process') -> list[dict]:
    """Every trial of the grid, in order: through `evaluator` one after the other if
    given (the ROS backend), else in-process on `jobs` worker processes."""
    from tqdm import tqdm

    tasks = [(grid, key, t) for key in grid.configurations for t in range(grid.trials)]
    bar = tqdm(total=len(tasks), desc=f'{grid.name} ({backend})', unit='run',
               disable=not progress, file=sys.stderr, dynamic_ncols=True)
    results = []
    try:
        if evaluator is not None:
            for task in tasks:
                results.append(run_trial(*task, evaluator=evaluator))
                bar.update()
        elif jobs > 1:
            with ProcessPoolExecutor(max_workers=jobs) as pool:
                for result in pool.map(_run_task, tasks, chunksize=1):
                    results.append(result)
                    bar.update()
        else:
            for task in tasks:
                results.append(_run_task(task))
                bar.update()
    finally:
        bar.close()
    return results


def writable_folder(path: Path) -> Path:
    """path, created and written to once, so a bad --out fails before the grid runs."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / '.write-test'
        probe.write_text('')
        probe.unlink()
    except OSError as exc:
        raise ConfigError(f'--out: cannot write into {path} ({exc.strerror or exc})') from None
    return path


class ros_evaluator:
    """A fan-out evaluator on its own node, for the duration of a grid: over `service`
    and every other EvaluatePolicy service it finds (the grid's trials run one after
    the other, each batch over every simulator)."""

    def __init__(self, service, timeout: float = 15.0):
        self.service = service
        self.timeout = timeout

    def __enter__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from throw_learner.ros_evaluator import FanOutEvaluator

        rclpy.init()
        self.node = rclpy.create_node('throw_experiments')
        executor = SingleThreadedExecutor()
        executor.add_node(self.node)
        evaluator = FanOutEvaluator(self.node, executor, [self.service], call_timeout=30.0,
                                    discover=True)
        if not evaluator.wait_for_service(self.timeout):
            self.__exit__()
            raise ConfigError(f'{self.service} did not appear within {self.timeout:g} s: start '
                              'throw_sim (same ROS_DOMAIN_ID) or use --backend in-process')
        if evaluator.num_params() != 10:
            self.__exit__()
            raise ConfigError(f'{self.service} does not take 10 parameters per vector, as the '
                              'grid\'s algorithms do')
        return evaluator

    def __exit__(self, *exc):
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='throw_experiments', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('config', help='grid config (YAML), e.g. config/hw4.yaml')
    p.add_argument('--backend', choices=('in-process', 'ros'), default='in-process')
    p.add_argument('--service', default=SIM_NAMES.resolved_service(EVALUATE),
                   help='ros backend: the service')
    p.add_argument('--service-timeout', type=float, default=15.0, metavar='SECONDS',
                   help='ros backend: how long to wait for the service (default 15)')
    p.add_argument('--jobs', type=int, default=os.cpu_count() or 1,
                   help='in-process worker processes (default: all cores)')
    p.add_argument('--out', default='results/experiments', help='parent folder of the output')
    p.add_argument('--sweep', type=int, metavar='SEEDS',
                   help='run every configuration on this many seeds (no figures) to show '
                        'that nothing crashes')
    p.add_argument('--trials', type=int, help='override the config\'s trials')
    p.add_argument('--max-iterations', type=int, help='override the config\'s max_iterations')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    args = p.parse_args(argv)
    try:
        if args.jobs < 1:
            raise ConfigError('jobs must be >= 1')
        if benchmark.is_benchmark(read_yaml(Path(args.config))):
            return run_benchmark(args)
        grid = load_grid(args.config)
        if args.trials is not None or args.sweep is not None:
            grid.trials = args.sweep if args.sweep is not None else args.trials
        if args.max_iterations is not None:
            grid.max_iterations = args.max_iterations
        if grid.trials < 2 or grid.max_iterations < 1:
            raise ConfigError('trials must be >= 2 and max-iterations >= 1')
        if not 0 <= args.service_timeout <= 3600:
            raise ConfigError(f'--service-timeout must be 0 to 3600 seconds, got '
                              f'{args.service_timeout}')
        check_seeds(args.config, grid)
        name = grid.name + (f'_sweep{grid.trials}' if args.sweep else '') + \
            ('_ros' if args.backend == 'ros' else '')
        out = writable_folder(Path(args.out) / name)
        start = time.perf_counter()
        if args.backend == 'ros':
            with ros_evaluator(args.service, args.service_timeout) as evaluator:
                model = evaluator.model_config() or ThrowConfig()
                results = run_grid(grid, evaluator=evaluator, progress=not args.quiet,
                                   backend='ros')
        else:
            model = ThrowConfig()
            results = run_grid(grid, jobs=args.jobs, progress=not args.quiet)
        wall = time.perf_counter() - start
        text = write_outputs(grid, results, out, args.backend, wall, figures=not args.sweep,
                             title_extra=f' — seeds sweep over {grid.trials} seeds'
                             if args.sweep else '', model=model)
    except ConfigError as exc:
        print(f'throw_experiments: {exc}', file=sys.stderr)
        return 2
    print(text)
    print(f'wrote {out}/ in {time.perf_counter() - start:.1f} s (grid {wall:.1f} s)')
    return 0


def run_benchmark(args) -> int:
    """main() for a benchmark config: in-process only, the budget its stopping rule."""
    refused = [flag for flag, given in (('--backend ros', args.backend == 'ros'),
                                        ('--sweep', args.sweep is not None),
                                        ('--max-iterations', args.max_iterations is not None))
               if given]
    if refused:
        raise ConfigError(f'{args.config} is a benchmark config (it has a budget): '
                          f'{", ".join(refused)} do not apply to it')
    config = benchmark.load_art(args.config, trials=args.trials)
    out = writable_folder(Path(args.out) / config.name)
    start = time.perf_counter()
    report = benchmark.write_report(config, benchmark.run_all(config, args.jobs), out)
    print(report.read_text(), end='')
    print(f'wrote {out}/ in {time.perf_counter() - start:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
