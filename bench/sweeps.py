"""A sweep's speed on Ray: config/art.yaml's lq-CMA-ES trials (about 5 s each here) as tasks
on a local Ray cluster of 1, 2 and 4 worker processes, against them run by `--jobs 1` (one
process, no Ray), in the same run. Each time is a whole sweep, the cluster's start and
stop included, as a user's `--backend ray` run meets them; that start and stop alone is
stated beside them, for what a longer sweep pays of it."""
from __future__ import annotations

import dataclasses
import statistics
import time

from bench.common import ROOT, median_time, report


def bench_ray_sweep(quick: bool) -> None:
    try:
        import ray
    except ImportError:
        print('Ray sweep: not measured, Ray is not installed (make ray)', flush=True)
        return
    from throw_experiments import benchmark, ray_cluster
    from throw_experiments.sweep import Backend

    config = benchmark.load_art(ROOT / 'config' / 'art.yaml', trials=2 if quick else 4)
    config = dataclasses.replace(config, entries=tuple(e for e in config.entries
                                                       if e.key == 'lq_cma'))
    times: dict = {'jobs 1': [], 1: [], 2: [], 4: []}
    for _ in range(1 if quick else 3):
        for key in times:
            backend = Backend(jobs=1) if key == 'jobs 1' else Backend(jobs=key, ray=True)
            start = time.perf_counter()
            benchmark.run_all(config, backend=backend)
            times[key].append(time.perf_counter() - start)
    serial = statistics.median(times['jobs 1'])
    for workers in (1, 2, 4):
        value = statistics.median(times[workers])
        report(f'sweep of {config.trials} lq-CMA-ES trials (config/art.yaml) on a local Ray '
               f'cluster, {workers} worker process(es): {serial / value:.2f}x the speed of '
               '--jobs 1', value, 's', 'the same sweep, --jobs 1 (no Ray)', serial,
               higher_is_better=False)
    start_stop = median_time(lambda: (ray_cluster.connect(Backend(jobs=2, ray=True)),
                                      ray.shutdown()), 1 if quick else 3)
    report('  a local Ray cluster\'s start and stop alone (2 CPUs, no trial)', start_stop, 's',
           'the sweep, --jobs 1 (no Ray)', serial, higher_is_better=False)
