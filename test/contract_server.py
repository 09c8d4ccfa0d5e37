"""An EvaluatePolicy server of a 3-parameter task that keeps the contract, or breaks it
in one way, for throw_check's tests. Run as a process:
    python test/contract_server.py MODE
MODE: keeps (every rule kept), or the one rule it breaks (BROKEN below). It serves
/contract/evaluate; its return is -|theta - (1, 2, c)|^2, its landing theta[:2], where
the context c (one number in [0, 10]) is the row's, or 3."""
import hashlib
import os
import sys
import time

import numpy as np
from rclpy.node import Node

from msg_utils.node_main import run_node
from throw_contract.evaluate import (BadRequest, answer_of, contexts_of, is_probe, refusal,
                                     request_type, rows_of)

GOAL = np.array([1.0, 2.0, 3.0])
# each broken mode, and the rule of throw_check it breaks
BROKEN = {
    'no-num-params': 'num_params declared',
    'takes-probe': 'the empty probe refused, quietly',
    'noisy-probe': 'the empty probe refused, quietly',
    'takes-wrong-length': 'a request of the wrong length refused',
    'takes-other-length': 'a request of another num_params refused',
    'takes-nan': 'a request holding NaN refused',
    'takes-inf': 'a request holding inf refused',
    'over-max-batch': 'a request over max_batch refused',
    'short-answer': 'one return (finite or -inf) and two ball_final numbers per row',
    'nan-return': 'one return (finite or -inf) and two ball_final numbers per row',
    'short-ball': 'one return (finite or -inf) and two ball_final numbers per row',
    'drifts': 'the same θ gives the same answer',
    'sorted': 'answers in row order (a permuted batch gives the permuted answers)',
    'by-batch': 'a batch split in two gives the same answers',
    'fingerprints': 'the fingerprint stable across requests',
    'any-context': 'a context outside the region refused',
    'first-context': 'each row answered for its own context (alone as in a batch)',
    'bad-region': 'contexts declared as a size and a region',
    'low-context': 'a context outside the region refused',
    'own-context': 'a row\'s context changes its answer',
    'by-large-batch': 'a large batch gives the answers of its rows in small requests',
    'nan-landing': 'one return (finite or -inf) and two ball_final numbers per row',
    'theta-noise': 'a noisy server\'s answers follow the seeds',
    'hangs': 'every request answered within --timeout',
    'dies': 'every request answered within --timeout',
}
REGION = [0.0, 10.0]
MODES = ('keeps', *BROKEN)


class ContractServer(Node):
    def __init__(self, mode: str):
        super().__init__('contract')
        self.mode, self.count = mode, 0
        if mode != 'no-num-params':
            self.declare_parameter('num_params', len(GOAL))
        self.declare_parameter('max_batch', 1000 if mode == 'by-large-batch' else 50)
        if mode == 'theta-noise':
            self.declare_parameter('landing_noise', 0.1)
        self.declare_parameter('context_size', 1)
        self.declare_parameter('context_region', [10.0, 0.0] if mode == 'bad-region' else REGION)
        self.create_service(request_type(), '~/evaluate', self.evaluate)

    def rows(self, request) -> np.ndarray:
        """The request's rows as the contract reads them, but for this mode's one lapse."""
        mode, flat, n = self.mode, np.asarray(request.thetas, dtype=float), len(GOAL)
        whole = flat.size and flat.size % n == 0
        if mode == 'takes-probe' and is_probe(request):
            return np.zeros((0, n))
        if mode == 'takes-wrong-length' and flat.size % n:
            return np.resize(flat, (max(1, flat.size // n), n))
        if mode == 'takes-other-length' and request.num_params not in (0, n):
            return np.resize(flat, (1, n))
        if whole and ((mode == 'takes-nan' and np.isnan(flat).any())
                      or (mode == 'takes-inf' and np.isinf(flat).any())
                      or (mode == 'over-max-batch' and np.isfinite(flat).all()
                          and request.num_params in (0, n))):
            return flat.reshape(-1, n)
        return rows_of(request, n, 1000 if mode == 'by-large-batch' else 50)

    def evaluate(self, request, _response):
        try:
            thetas = self.rows(request)
        except BadRequest as exc:
            if self.mode == 'noisy-probe' and is_probe(request):
                self.get_logger().warning(f'refused an evaluate request: {exc}')
            return refusal(str(exc))
        accepted = {'any-context': [-np.inf, np.inf], 'low-context': [-np.inf, REGION[1]]}
        try:
            contexts = contexts_of(request, len(thetas), 1, accepted.get(self.mode, REGION))
        except BadRequest as exc:
            return refusal(str(exc))
        goal = np.tile(GOAL, (len(thetas), 1))
        if contexts is not None and self.mode != 'own-context':
            goal[:, 2] = contexts[0, 0] if self.mode == 'first-context' else contexts[:, 0]
        self.count += 1
        if self.mode == 'hangs':
            time.sleep(3600)
        if self.mode == 'dies' and self.count == 3:
            os._exit(1)
        returns = -np.sum((thetas - goal) ** 2, axis=1)
        landing = thetas[:, :2].copy()
        if self.mode == 'drifts':
            returns = returns + 1e-3 * self.count
        elif self.mode == 'sorted':
            returns = np.sort(returns)
        elif self.mode == 'by-batch':
            returns = returns + 1e-3 * len(thetas)
        elif self.mode == 'short-answer':
            returns = returns[:-1]
        elif self.mode == 'nan-return':
            returns[0] = np.nan
        elif self.mode == 'short-ball':
            landing = landing.ravel()[:-1]
        elif self.mode == 'by-large-batch' and len(thetas) > 100:
            returns = returns + 1e-3
        elif self.mode == 'nan-landing':
            landing[0] = np.nan
        elif self.mode == 'theta-noise':  # its scatter drawn from theta, not from the seeds
            for i, row in enumerate(thetas):
                draw = int.from_bytes(hashlib.blake2b(row.tobytes(), digest_size=8).digest(), 'little')
                landing[i] += 0.1 * np.random.default_rng(draw).standard_normal(2)
            returns = returns - np.sum(landing ** 2, axis=1)
        fingerprint = f'model {self.count % 2}' if self.mode == 'fingerprints' else 'model 3d'
        return answer_of(returns, landing, fingerprint)


if __name__ == '__main__':
    mode = sys.argv[1]
    assert mode in MODES, f'MODE is one of {MODES}'
    sys.exit(run_node('contract', lambda: ContractServer(mode), args=[sys.argv[0], *sys.argv[2:]]))
