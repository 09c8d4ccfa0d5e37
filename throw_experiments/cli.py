"""`throw_experiments`: the homework's grid of algorithms x trials, its figures and tables;
or, for a benchmark config, every learner's runtimes to a target (aRT, as COCO counts them).

    throw_experiments config/hw4.yaml                 # in-process, all cores
    throw_experiments config/hw4.yaml --backend ros   # through a running throw_sim
    throw_experiments config/hw4.yaml --sweep 100     # every configuration on 100 seeds
    throw_experiments config/art_noise.yaml --backend ray --address HEAD:6379  # on a Ray cluster
    throw_experiments config/art.yaml                 # aRT and its ECDF, with pycma baselines

Writes results/experiments/<name>/. For a grid: one PNG and CSV per figure, summary.md
and summary.csv, the 5-panel throw of each configuration's best final policy, and
runs.json with every trial's numbers (the format is in grid_config). For a benchmark
(a config with a `budget`; format in benchmark): summary.md and summary.csv with aRT
per configuration and target, in evaluations and in iterations, ecdf.png, traces.json.
Each trial's result is also kept in trials/, one file a trial, as it ends: the same
command started again after an interruption runs only the trials not written yet.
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
from throw_experiments.grid import run_grid
from throw_experiments.grid_config import check_seeds, load_grid
from throw_experiments.grid_report import write_outputs
from throw_experiments.ros_backend import RosBackend
from throw_experiments.sweep import AsJson, Backend, SweepError, TrialStore, worker_count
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
    p.add_argument('--backend', choices=('in-process', 'ros', 'ray'), default='in-process',
                   help='where the trials run: worker processes here (default), through a '
                        'running throw_sim, or as tasks on a Ray cluster (make ray)')
    p.add_argument('--address', metavar='HOST:PORT',
                   help='ray backend: the cluster\'s head (its GCS address); this command '
                        'then runs on one of its nodes. Default: a local cluster on --jobs CPUs')
    p.add_argument('--ray-dashboard', action='store_true',
                   help='ray backend: start the local cluster with Ray\'s dashboard')
    p.add_argument('--service', default=SIM_NAMES.resolved_service(EVALUATE),
                   help='ros backend: the service')
    p.add_argument('--service-timeout', type=float, default=15.0, metavar='SECONDS',
                   help='ros backend: how long to wait for the service (default 15)')
    p.add_argument('--jobs', type=int, default=os.cpu_count() or 1,
                   help='in-process worker processes, or a local Ray cluster\'s CPUs '
                        '(default: all cores)')
    p.add_argument('--fresh', action='store_true',
                   help='run every trial, even those with a file in the output\'s trials/')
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
        if args.backend != 'ray' and (args.address or args.ray_dashboard):
            raise ConfigError('--address and --ray-dashboard are the ray backend\'s: add '
                              '--backend ray')
        if args.address and args.ray_dashboard:
            raise ConfigError('--ray-dashboard starts a local cluster\'s dashboard; a '
                              'cluster at --address has the dashboard its head was started with')
        raw = read_yaml(Path(args.config))
        if contextual.is_contextual(raw):
            return run_benchmark(args, contextual.load_contextual, contextual)
        if benchmark.is_benchmark(raw):
            return run_benchmark(args, benchmark.load_art, benchmark)
        return run_grid_config(args)
    except ConfigError as exc:
        print(f'throw_experiments: {exc}', file=sys.stderr)
        return 2
    except SweepError as exc:
        print(f'throw_experiments: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('throw_experiments: interrupted; the trials that ended are in the output\'s '
              'trials/, and the same command goes on from them', file=sys.stderr)
        return 130


def backend_of(args, tasks: int) -> Backend:
    """The in-process or Ray backend args ask for, with a note when this machine runs
    fewer worker processes than --jobs asks."""
    if args.backend == 'ray':
        # a cluster at an address has the CPUs its nodes declare; one started here, this
        # machine's, as its worker processes would be
        jobs = args.jobs if args.address else workers_for(args.jobs, tasks)
        return Backend(jobs=jobs, ray=True, address=args.address, dashboard=args.ray_dashboard)
    return Backend(jobs=workers_for(args.jobs, tasks))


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
    store = TrialStore(out / 'trials', AsJson)
    if args.backend == 'ros':
        results, model = grid_over_ros(args, grid, store)
    else:
        model = ThrowConfig(engine=grid.engine)
        backend = backend_of(args, len(grid.configurations) * grid.trials)
        results = run_grid(grid, backend=backend, progress=not args.quiet, store=store,
                           fresh=args.fresh)
    wall = time.perf_counter() - start
    text = write_outputs(grid, results, out, args.backend, wall, figures=not args.sweep,
                         title_extra=f' — seeds sweep over {grid.trials} seeds'
                         if args.sweep else '', model=model)
    print(text)
    print(f'wrote {out}/ in {time.perf_counter() - start:.1f} s (grid {wall:.1f} s)')
    return 0


def grid_over_ros(args, grid, store):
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
        return run_grid(grid, evaluator=evaluator, progress=not args.quiet, store=store,
                        fresh=args.fresh), model


def run_benchmark(args, load, kind) -> int:
    """main() for a benchmark config (an aRT one or a contextual one: `kind`, the module
    with its run_all and write_report): in-process or on Ray, the budget its stopping rule."""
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
    backend = backend_of(args, len(config.entries) * config.trials)
    results = kind.run_all(config, progress=not args.quiet, backend=backend,
                           store_in=out / 'trials', fresh=args.fresh)
    report = kind.write_report(config, results, out)
    print(report.read_text(), end='')
    print(f'wrote {out}/ in {time.perf_counter() - start:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
