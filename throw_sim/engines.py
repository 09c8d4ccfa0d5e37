"""The engines a simulator computes the throw with, behind one interface:

    engine = engine_for(cfg)
    rewards, ball_final = engine.evaluate(thetas)   # a batch, (B, 10) -> (B,), (B, 2)
    rollout = engine.rollout(theta)                 # one throw, every step (model.Rollout)
    engine.fingerprint                              # the model that computed an answer
    engine.chunk                                    # rows a batch is computed in at most

Engines are safe to share between threads (the simulator's service and stream
threads use one engine at once).

`hw4` (the default) is the homework's model of docs/task.md, exact: its batches go
through BatchEvaluator, its throws through the step-by-step oracle. `mujoco` is the same
DMP and PD controller driving a rigid-body arm in MuJoCo (mujoco_engine.py).
"""
from __future__ import annotations

import numpy as np

from throw_sim.model import BatchEvaluator, ThrowConfig, model_fingerprint, simulate


class HomeworkEngine:
    """The homework's model: BatchEvaluator for batches, the oracle for throws."""

    name = 'hw4'
    # Rows a batch is computed in at most: its temporaries stay near 100 MB.
    chunk = 65536

    def __init__(self, cfg: ThrowConfig):
        self.cfg = cfg
        self.batch = BatchEvaluator(cfg)
        self.fingerprint = model_fingerprint(cfg)

    def evaluate(self, thetas):
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        if len(thetas) <= self.chunk:
            return self.batch.evaluate(thetas)
        parts = [self.batch.evaluate(thetas[i:i + self.chunk])
                 for i in range(0, len(thetas), self.chunk)]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

    def rollout(self, theta):
        return simulate(theta, self.cfg)


def engine_for(cfg: ThrowConfig, threads: int | None = None):
    """The engine of cfg (MujocoError, a ValueError, for a MuJoCo model that cannot be
    used)."""
    if cfg.engine == 'mujoco':
        from throw_sim.mujoco_engine import MujocoEngine

        return MujocoEngine(cfg, threads)
    return HomeworkEngine(cfg)
