"""How far the docs' headline figures move with the CPU's floating-point kernels.

    python -m throw_experiments.spread            # every kernel below, about 3 minutes
    python -m throw_experiments.spread --one      # this process's kernels only

Learners that use BLAS (the sampling's matrix product, cma's eigendecomposition, gn's
and MORE's fits) round differently on CPUs whose OpenBLAS kernels differ, and a
learning run amplifies the last bit. This runs each figure in a fresh process per
OpenBLAS kernel (OPENBLAS_CORETYPE, of those this CPU can run) and thread count, the
way another machine would compute it, and prints each figure's range.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

# Kernels any x86-64 CPU with AVX2 runs; SkylakeX and later need AVX-512.
KERNELS = ('', 'Haswell', 'Zen', 'SandyBridge', 'Nehalem', 'Prescott')


def figures() -> dict:
    """The headline figures, in this process."""
    from throw_learner.algorithms import make_algorithm, run
    from throw_sim.model import NUM_PARAMS, BatchEvaluator

    ev = BatchEvaluator()
    out = {}
    for name in ('em', 'gn', 'more'):
        algo = make_algorithm(name, dim=NUM_PARAMS, seed=0)
        run(algo, ev)
        out[f'{name} seed 0: iterations'] = len(algo.history)
        out[f'{name} seed 0: final average return'] = algo.history[-1].mean_return
        out[f'{name} seed 0: final policy return'] = float(ev.evaluate(algo.final_policy[None])[0][0])
    from throw_experiments.benchmark import Entry
    from throw_experiments.trials import trial
    from throw_experiments.art import average_runtime

    for key, params in (('gn', {}), ('lq_cma', {'sigma': 100.0})):
        entry = Entry(key, key, key, params, 25)
        traces = [trial(entry, seed, 2500, threads=1) for seed in range(15)]
        art = average_runtime(traces, 0.01)
        out[f'{key} aRT to 0.01, seeds 0-14'] = [art.art_evaluations, art.successes]
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--one', action='store_true', help='this process only')
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(figures()))
        return 0
    runs = {}
    for kernel in KERNELS:
        for threads in ('1', '2'):
            env = {**os.environ, 'OPENBLAS_CORETYPE': kernel, 'OPENBLAS_NUM_THREADS': threads}
            done = subprocess.run([sys.executable, '-m', 'throw_experiments.spread', '--one'],
                                  env=env, capture_output=True, text=True, timeout=1800)
            if done.returncode:
                print(f'{kernel or "default"} x{threads}: failed: {done.stderr.strip()[-200:]}')
                continue
            name = f'{kernel or "default"} x{threads}'
            runs[name] = json.loads(done.stdout.splitlines()[-1])
            print(f'{name}: {runs[name]}', flush=True)
    names = next(iter(runs.values())).keys() if runs else []
    for name in names:
        values = [r[name] for r in runs.values()]
        print(f'{name}: {min(values)} to {max(values)} over {len(values)} kernels x threads')
    return 0


if __name__ == '__main__':
    sys.exit(main())
