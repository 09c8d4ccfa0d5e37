"""The engines a simulator computes the throw with, behind one interface:

    engine = engine_for(cfg)
    rewards, ball_final = engine.evaluate(thetas)   # a batch, (B, 10) -> (B,), (B, 2)
    rollout = engine.rollout(theta)                 # one throw, every step (model.Rollout)
    engine.fingerprint                              # the model that computed an answer

`hw4` (the default) is the homework's model of docs/task.md, exact: its batches go
through BatchEvaluator, its throws through the step-by-step oracle. `mujoco` is the same
DMP and PD controller driving a rigid-body arm in MuJoCo (mujoco_engine.py).
"""
from __future__ import annotations

import hashlib

from throw_sim.model import BatchEvaluator, ThrowConfig, simulate


def model_fingerprint(cfg: ThrowConfig, extra: str = '') -> str:
    """What a successful evaluate answer carries in `message`: the model that computed
    it (its every constant, and what else identifies it, such as a model file's hash)."""
    return 'model ' + hashlib.sha256((repr(cfg) + extra).encode()).hexdigest()[:16]


class HomeworkEngine:
    """The homework's model: BatchEvaluator for batches, the oracle for throws."""

    name = 'hw4'

    def __init__(self, cfg: ThrowConfig):
        self.cfg = cfg
        self.batch = BatchEvaluator(cfg)
        self.fingerprint = model_fingerprint(cfg)

    def evaluate(self, thetas):
        return self.batch.evaluate(thetas)

    def rollout(self, theta):
        return simulate(theta, self.cfg)


def engine_for(cfg: ThrowConfig, threads: int | None = None):
    """The engine of cfg (MujocoError, a ValueError, for a MuJoCo model that cannot be
    used)."""
    if cfg.engine == 'mujoco':
        from throw_sim.mujoco_engine import MujocoEngine

        return MujocoEngine(cfg, threads)
    return HomeworkEngine(cfg)
