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

import msg_utils.process_setup  # noqa: F401  (before numpy)

import argparse
import os
import sys
import time
from pathlib import Path

from throw_experiments import benchmark, contextual
from throw_experiments.config_file import ConfigError, read_yaml
from throw_experiments.grid import run_grid, worker_count
from throw_experiments.grid_config import check_seeds, load_grid
from throw_experiments.grid_report import write_outputs
from throw_experiments.ros_backend import RosBackend
from throw_contract.names import EVALUATE
from throw_sim.interface import NAMES as SIM_NAMES
from throw_sim.interface import config_of_facts
from throw_sim.model import ThrowConfig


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


# A --jobs past this is a typo, not a machine.
MAX_JOBS = 1024


def workers_for(jobs: int, tasks: int) -> int:
    """The worker processes to use, with a note when that is fewer than --jobs asks."""
    workers = worker_count(jobs, tasks)
    if workers < jobs:
        print(f'throw_experiments: --jobs {jobs}: running {workers} worker process(es) for '
              f'{tasks} trial(s) on {os.cpu_count() or 1} core(s)', file=sys.stderr)
    return workers


def parser() -> argparse.ArgumentParser:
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
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        if not 1 <= args.jobs <= MAX_JOBS:
            raise ConfigError(f'--jobs must be 1 to {MAX_JOBS}, got {args.jobs}')
        raw = read_yaml(Path(args.config))
        if contextual.is_contextual(raw):
            return run_benchmark(args, contextual.load_contextual, contextual)
        if benchmark.is_benchmark(raw):
            return run_benchmark(args, benchmark.load_art, benchmark)
        return run_grid_config(args)
    except ConfigError as exc:
        print(f'throw_experiments: {exc}', file=sys.stderr)
        return 2


def run_grid_config(args) -> int:
    """main() for a grid config: every configuration's trials, in-process or over ROS,
    and the report (ConfigError before anything runs)."""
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
        results, model = grid_over_ros(args, grid)
    else:
        model = ThrowConfig(engine=grid.engine)
        jobs = workers_for(args.jobs, len(grid.configurations) * grid.trials)
        results = run_grid(grid, jobs=jobs, progress=not args.quiet)
    wall = time.perf_counter() - start
    text = write_outputs(grid, results, out, args.backend, wall, figures=not args.sweep,
                         title_extra=f' — seeds sweep over {grid.trials} seeds'
                         if args.sweep else '', model=model)
    print(text)
    print(f'wrote {out}/ in {time.perf_counter() - start:.1f} s (grid {wall:.1f} s)')
    return 0


def grid_over_ros(args, grid):
    """(results, the served model) of a grid over the simulator of args.service, which
    must run the grid's engine."""
    with RosBackend(args.service, args.service_timeout) as evaluator:
        facts = evaluator.pool.model_facts()
        model = config_of_facts(facts) if facts else ThrowConfig()
        if model.engine != grid.engine:
            raise ConfigError(
                f'{args.config} runs on engine {grid.engine}'
                f'{"" if grid.engine != "hw4" else " (the default)"}, and '
                f'{args.service} serves engine {model.engine}: start the simulator '
                f'with -p engine:={grid.engine}, or set `engine: {model.engine}` in '
                'the config')
        return run_grid(grid, evaluator=evaluator, progress=not args.quiet, backend='ros'), model


def run_benchmark(args, load, kind) -> int:
    """main() for a benchmark config (an aRT one or a contextual one: `kind`, the module
    with its run_all and write_report): in-process only, the budget its stopping rule."""
    refused = [flag for flag, given in (('--backend ros', args.backend == 'ros'),
                                        ('--sweep', args.sweep is not None),
                                        ('--max-iterations', args.max_iterations is not None))
               if given]
    if refused:
        raise ConfigError(f'{args.config} is a benchmark config (it has a budget): '
                          f'{", ".join(refused)} do not apply to it')
    config = load(args.config, trials=args.trials)
    out = writable_folder(Path(args.out) / config.name)
    start = time.perf_counter()
    jobs = workers_for(args.jobs, len(config.entries) * config.trials)
    report = kind.write_report(config, kind.run_all(config, jobs, progress=not args.quiet), out)
    print(report.read_text(), end='')
    print(f'wrote {out}/ in {time.perf_counter() - start:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
