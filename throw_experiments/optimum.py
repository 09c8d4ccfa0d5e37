"""An estimate of a model's best return R*, by long runs: gn from several seeds, each
polished by BFGS on central-difference gradients and then Nelder-Mead, all on the
engine's exact evaluate(). A benchmark config's r_star is such an estimate.

    python -m throw_experiments.optimum --engine mujoco --seeds 3

Prints, for each seed, the return and the landing miss after gn and after the polish,
and the best: R*, its miss, and its θ.
"""
from __future__ import annotations

import throw_experiments.single_thread_blas  # noqa: F401  (before numpy)

import argparse
import sys

import numpy as np

from throw_learner.algorithms import make_algorithm, run
from throw_sim.engines import engine_for
from throw_sim.model import ENGINES, NUM_PARAMS, ThrowConfig


def polish(engine, theta, step: float = 1e-2):
    """theta moved uphill: BFGS on central differences, then Nelder-Mead."""
    from scipy.optimize import minimize

    def cost(x):
        return -float(engine.evaluate(x[None])[0][0])

    def gradient(x):
        rows = np.vstack([x + step * np.eye(x.size), x - step * np.eye(x.size)])
        values = -engine.evaluate(rows)[0]
        return (values[:x.size] - values[x.size:]) / (2 * step)

    best = minimize(cost, theta, jac=gradient, method='BFGS', options={'gtol': 1e-9,
                                                                        'maxiter': 400})
    best = minimize(cost, best.x, method='Nelder-Mead',
                    options={'xatol': 1e-6, 'fatol': 1e-10, 'maxfev': 4000})
    return best.x


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='python -m throw_experiments.optimum', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--engine', choices=ENGINES, default='hw4')
    p.add_argument('--seeds', type=int, default=3, help='gn runs, seeds 0 ... (default 3)')
    p.add_argument('--iterations', type=int, default=100, help='each gn run (default 100)')
    args = p.parse_args(argv)
    if not 1 <= args.seeds <= 100 or not 1 <= args.iterations <= 10_000:
        p.error('--seeds must be 1 to 100 and --iterations 1 to 10000')
    cfg = ThrowConfig(engine=args.engine)
    engine = engine_for(cfg)

    def report(label, theta):
        reward, ball = engine.evaluate(theta[None])
        miss = float(np.linalg.norm(np.asarray(cfg.target) - ball[0]))
        print(f'  {label}: R = {reward[0]:.10g}, miss {miss * 1000:.3g} mm', flush=True)
        return float(reward[0]), miss

    found = []
    for seed in range(args.seeds):
        algo = make_algorithm('gn', dim=NUM_PARAMS, seed=seed, max_iterations=args.iterations, tolerance=0.0)
        run(algo, engine)
        print(f'seed {seed}:')
        report(f'gn, {args.iterations} iterations', algo.final_policy)
        theta = polish(engine, algo.final_policy)
        found.append((*report('polished', theta), theta))
    reward, miss, theta = max(found, key=lambda f: f[0])
    print(f'R* = {reward:.10g} (engine {args.engine}), miss {miss * 1000:.3g} mm, '
          f'theta = {np.array2string(theta, precision=6, separator=", ", max_line_width=200)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
