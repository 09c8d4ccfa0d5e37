"""How far the docs' headline figures move with the CPU's floating-point kernels.

    python -m throw_experiments.spread            # every configuration below, ~20 minutes
    python -m throw_experiments.spread --one      # this process's configuration only

A learning run amplifies the last bit of its arithmetic, and two things set that bit on
a CPU: the OpenBLAS kernel (the sampling's matrix product, cma's eigendecomposition,
gn's and MORE's fits) and the SIMD path numpy's own loops dispatch to (sin, cos and exp
in the model: AVX-512 on a CPU that has it, AVX2 on one that has not). This computes
each figure in a fresh process per configuration this CPU can run, as a CPU without its
newer instructions would (OPENBLAS_CORETYPE for the kernel, NPY_DISABLE_CPU_FEATURES
for numpy's ceiling), with 1 and 2 BLAS threads, and prints each figure's range. The
tests that recompute a documented figure (test/test_docs.py, the example bag's test)
hold it to the range that this prints, and define the figure through the functions here.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import numpy as np

# OpenBLAS kernels: '' is the one it picks for this CPU; SkylakeX needs AVX-512 (left
# out where the CPU lacks it). Zen and Cooperlake run Haswell's and SkylakeX's code.
KERNELS = ('', 'Haswell', 'SandyBridge', 'Nehalem', 'Prescott')
AVX512_KERNELS = ('SkylakeX',)
# The gn run of the demo and of bags/example: its iterations up to here agree to 1e-8
# (relative) on every configuration; from the next on, rounding has been amplified.
GN_STABLE_ITERATIONS = 6


def numpy_ceilings() -> list[str]:
    """NPY_DISABLE_CPU_FEATURES values, one per dispatch level this CPU runs down to
    AVX2 (X86_V3, the oldest CPU of the kind; its own first, '': nothing disabled),
    each disabling every level above it."""
    from numpy._core import _multiarray_umath as umath

    found = [t for t in umath.__cpu_dispatch__ if umath.__cpu_features__.get(t)]
    return [' '.join(found[level:]) for level in range(len(found), 0, -1)]


def configurations(threads=('1',)) -> list[dict[str, str]]:
    """The environments a figure is computed in: numpy's ceiling x kernel x threads."""
    from numpy._core import _multiarray_umath as umath

    kernels = KERNELS + (AVX512_KERNELS if umath.__cpu_features__.get('AVX512F') else ())
    return [{'NPY_DISABLE_CPU_FEATURES': ceiling, 'OPENBLAS_CORETYPE': kernel,
             'OPENBLAS_NUM_THREADS': count}
            for ceiling in numpy_ceilings() for kernel in kernels for count in threads]


def demo_run(name: str):
    """The demo's run of `name` (seed 0, its defaults), in-process, and the return of
    its final policy."""
    from throw_learner.algorithms import make_algorithm, run
    from throw_sim.model import NUM_PARAMS, BatchEvaluator

    ev = BatchEvaluator()
    algo = make_algorithm(name, dim=NUM_PARAMS, seed=0)
    run(algo, ev)
    return algo, float(ev.evaluate(algo.final_policy[None])[0][0])


def grid_median(key: str, seeds: int = 10) -> float:
    """The median final average return of config/hw4.yaml's configuration `key` over
    seeds 0 ... seeds - 1."""
    from throw_experiments.grid_config import load_grid
    from throw_learner.algorithms import run
    from throw_sim.model import BatchEvaluator

    grid = load_grid(config_path('hw4.yaml'))
    finals = []
    for seed in range(seeds):
        algo = grid.build(grid.configurations[key], seed)
        run(algo, BatchEvaluator())
        finals.append(algo.history[-1].mean_return)
    return float(np.median(finals))


def art_to(key: str, params: dict, target: float = 0.01, trials: int = 15):
    """A learner's (or baseline's) aRT to Δ ≤ target on the homework model, seeds
    0 ... trials - 1, batches of 25, budget 2500: config/art.yaml's settings."""
    from throw_experiments.art import average_runtime
    from throw_experiments.benchmark import Entry
    from throw_experiments.trials import trial

    entry = Entry(key, key, key, params, 25)
    return average_runtime([trial(entry, seed, 2500, threads=1) for seed in range(trials)], target)


def noisy_gn_misses() -> list[float]:
    """gn's trials at 1 cm of landing noise (config/art_noise.yaml's robot landing_1cm):
    where each one's last recommendation lands, noise-free, from the target (m)."""
    from throw_experiments.benchmark import load_art, run_all

    config = load_art(config_path('art_noise.yaml'))
    config = config.__class__(**{**config.__dict__,
                                 'entries': tuple(e for e in config.entries if e.key == 'gn'),
                                 'robots': tuple(r for r in config.robots
                                                 if r[0] == 'landing_1cm')})
    return [t.miss for t in run_all(config, jobs=1)['landing_1cm/gn']]


def config_path(name: str):
    from pathlib import Path

    return Path(__file__).resolve().parents[1] / 'config' / name


def figures() -> dict:
    """Every figure the docs state and a test recomputes, in this process."""
    out = {}
    for name in ('em', 'gn', 'more'):
        algo, policy = demo_run(name)
        out[f'{name} demo: iterations'] = len(algo.history)
        out[f'{name} demo: final average return'] = algo.history[-1].mean_return
        out[f'{name} demo: final policy return'] = policy
        if name == 'gn':
            out['gn demo: stable iterations\' average returns'] = [
                h.mean_return for h in algo.history[:GN_STABLE_ITERATIONS]]
    for key in ('more', 'em_l7'):
        out[f'grid median of {key}'] = grid_median(key)
    for key, params in (('gn', {}), ('lq_cma', {'sigma': 100.0})):
        art = art_to(key, params)
        out[f'{key} aRT to 0.01, seeds 0-14'] = art.art_evaluations
        out[f'{key} successes to 0.01, seeds 0-14'] = art.successes
    out['gn at 1 cm landing noise: trials within 1 cm'] = sum(m <= 0.01 for m in noisy_gn_misses())
    return out


def summary(name: str, values: list) -> str:
    """One figure's range over the configurations (lists: the largest relative gap of
    any entry from the first configuration's)."""
    if isinstance(values[0], list):
        first = np.asarray(values[0])
        gap = max(float(np.max(np.abs(np.asarray(v) - first) / np.abs(first))) for v in values)
        return f'{name}: entries within {gap:.3g} (relative) over {len(values)} configurations'
    return f'{name}: {min(values)} to {max(values)} over {len(values)} configurations'


def label(env: dict[str, str]) -> str:
    ceiling = env['NPY_DISABLE_CPU_FEATURES'].split()
    return (f'numpy below {ceiling[0]}' if ceiling else 'numpy native') + \
        f', {env["OPENBLAS_CORETYPE"] or "default"} x{env["OPENBLAS_NUM_THREADS"]}'


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--one', action='store_true', help='this process only')
    parser.add_argument('--threads', nargs='+', default=['1'], choices=['1', '2'],
                        help='BLAS threads to try (1: what every process of ball_throw '
                        'runs with, msg_utils.process_setup)')
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(figures()))
        return 0
    runs = {}
    for env in configurations(tuple(args.threads)):
        done = subprocess.run([sys.executable, '-m', 'throw_experiments.spread', '--one'],
                              env={**os.environ, **env}, capture_output=True, text=True,
                              timeout=1800)
        if done.returncode:
            print(f'{label(env)}: failed: {done.stderr.strip()[-200:]}')
            continue
        runs[label(env)] = json.loads(done.stdout.splitlines()[-1])
        print(f'{label(env)}: {runs[label(env)]}', flush=True)
    names = next(iter(runs.values())).keys() if runs else []
    for name in names:
        print(summary(name, [r[name] for r in runs.values()]))
    return 0 if runs else 1


if __name__ == '__main__':
    sys.exit(main())
