"""An estimate of a model's best return R*, by long runs: gn from several seeds, each
polished by Newton steps on central-difference gradients and Hessians, then
Nelder-Mead, all on the engine's exact evaluate(). A benchmark config's r_star is such
an estimate. With more basis functions a joint (--basis), the homework's best policy carried over to them (the
weights whose forcing is nearest its forcing at every step's phase) is polished too: gn
builds its models from as many rollouts as a quadratic of theta has terms, which at
70 parameters is more than its runs here take.

    python -m throw_experiments.optimum --engine mujoco --seeds 3
    python -m throw_experiments.optimum --basis 35 --seeds 1

Prints, for each seed, the return and the landing miss after gn and after the polish,
and the best: R*, its miss, and its θ.
"""
from __future__ import annotations

import msg_utils.process_setup  # noqa: F401  (before numpy)

import argparse
import sys

import numpy as np

from throw_learner.algorithms import make_algorithm, run
from throw_sim.engines import engine_for
from throw_sim.model import (BEST_POLICY, ENGINES, MAX_BASIS, NUM_BASIS, NUM_JOINTS, ThrowConfig,
                             dmp_basis, dmp_phase)


def carried_over(theta, cfg_from: ThrowConfig, cfg_to: ThrowConfig) -> np.ndarray:
    """The weights of cfg_to's basis whose forcing term is nearest (least squares over
    every step's phase) that of theta on cfg_from's, joint by joint."""
    x = dmp_phase(cfg_from)

    def normalised(cfg):
        centres, widths = dmp_basis(cfg)
        psi = np.exp(-widths * (x[:, None] - centres) ** 2)
        return x[:, None] * psi / psi.sum(axis=1, keepdims=True)

    forcing = normalised(cfg_from) @ np.asarray(theta, dtype=float).reshape(NUM_JOINTS, -1).T
    weights = np.linalg.lstsq(normalised(cfg_to), forcing, rcond=None)[0]
    return weights.T.ravel()


def polish(engine, theta, step: float = 1e-2):
    """theta moved uphill: Newton in a trust region (scipy's trust-exact) on the return's
    central-difference gradient and Hessian (1 + 2d + d(d-1)/2 rows, one batch), then
    Nelder-Mead. At 30 and 70 parameters the Hessian's condition is 10^7 to 10^9 (the
    neighbouring basis functions overlap), where BFGS from the carried-over weights
    stopped far short of what Newton reaches."""
    from scipy.optimize import minimize

    n = theta.size
    upper = np.triu_indices(n, 1)
    shifts = step * np.eye(n)
    last = {}

    def value_gradient_hessian(x):
        if last.get('x') is None or not np.array_equal(last['x'], x):
            rows = np.vstack([x[None], x + shifts, x - shifts,
                              x + shifts[upper[0]] + shifts[upper[1]]])
            v = -engine.evaluate(rows)[0]
            at, up, down, both = v[0], v[1:n + 1], v[n + 1:2 * n + 1], v[2 * n + 1:]
            hessian = np.diag((up - 2 * at + down) / step ** 2)
            hessian[upper] = (both - up[upper[0]] - up[upper[1]] + at) / step ** 2
            hessian = np.triu(hessian) + np.triu(hessian, 1).T
            last.update(x=x.copy(), found=(at, (up - down) / (2 * step), hessian))
        return last['found']

    best = minimize(lambda x: value_gradient_hessian(x)[0], theta,
                    jac=lambda x: value_gradient_hessian(x)[1],
                    hess=lambda x: value_gradient_hessian(x)[2], method='trust-exact',
                    options={'gtol': 1e-10, 'maxiter': 500})
    best = minimize(lambda x: -float(engine.evaluate(x[None])[0][0]), best.x,
                    method='Nelder-Mead',
                    options={'xatol': 1e-6, 'fatol': 1e-10, 'maxfev': 4000})
    return best.x


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='python -m throw_experiments.optimum', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--engine', choices=ENGINES, default='hw4')
    p.add_argument('--seeds', type=int, default=3, help='gn runs, seeds 0 ... (default 3)')
    p.add_argument('--iterations', type=int, default=100, help='each gn run (default 100)')
    p.add_argument('--basis', type=int, default=NUM_BASIS,
                   help=f'basis functions a joint (default {NUM_BASIS}, the homework\'s)')
    args = p.parse_args(argv)
    if not 0 <= args.seeds <= 100 or not 1 <= args.iterations <= 10_000:
        p.error('--seeds must be 0 to 100 and --iterations 1 to 10000')
    if not 2 <= args.basis <= MAX_BASIS:
        p.error(f'--basis must be 2 to {MAX_BASIS}')
    if args.seeds == 0 and args.basis == NUM_BASIS:
        p.error('--seeds 0 leaves nothing to polish at the homework\'s basis count')
    cfg = ThrowConfig(engine=args.engine, basis=args.basis)
    engine = engine_for(cfg)

    def report(label, theta):
        reward, ball = engine.evaluate(theta[None])
        miss = float(np.linalg.norm(np.asarray(cfg.target) - ball[0]))
        print(f'  {label}: R = {reward[0]:.10g}, miss {miss * 1000:.3g} mm', flush=True)
        return float(reward[0]), miss

    found = []
    for seed in range(args.seeds):
        algo = make_algorithm('gn', dim=cfg.num_params, seed=seed, max_iterations=args.iterations,
                              tolerance=0.0)
        run(algo, engine)
        print(f'seed {seed}:')
        report(f'gn, {args.iterations} iterations', algo.final_policy)
        theta = polish(engine, algo.final_policy)
        found.append((*report('polished', theta), theta))
    if args.basis != NUM_BASIS:
        start = carried_over(BEST_POLICY, ThrowConfig(engine=args.engine), cfg)
        print('the homework\'s best policy, carried over:')
        report('carried over', start)
        theta = polish(engine, start)
        found.append((*report('polished', theta), theta))
    reward, miss, theta = max(found, key=lambda f: f[0])
    print(f'R* = {reward:.10g} (engine {args.engine}, basis {args.basis}), miss {miss * 1000:.3g} mm, '
          f'theta = {np.array2string(theta, precision=6, separator=", ", max_line_width=200)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
