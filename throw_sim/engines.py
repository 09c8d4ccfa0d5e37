"""The engines a simulator computes the throw with, each a throw_protocols.Engine:

    engine = engine_for(cfg)
    got = engine.evaluate(thetas, seeds, targets)   # Evaluated: (B,) returns, (B, 2) landings
    rollout = engine.rollout(theta, seed, target)   # one throw, every step (model.Rollout)
    engine.fingerprint                              # the model that computed an answer
    engine.chunk                                    # rows a batch is computed in at most

Engines are safe to share between threads (the simulator's service and stream
threads use one engine at once).

`hw4` (the default) is the homework's model of docs/task.md, exact: its batches go
through BatchEvaluator, its throws through the step-by-step oracle. `mujoco` is the same
DMP and PD controller driving a rigid-body arm in MuJoCo (mujoco_engine.py): the
homework's arm, or any arm of a robot description (cfg.robot: any_arm.py).
"""
from __future__ import annotations

import numpy as np

from throw_protocols import EvaluatesAtOnce, Evaluated
from throw_sim.following import HomeworkArm, follow_homework
from throw_sim.model import BatchEvaluator, ThrowConfig, model_fingerprint, simulate


class HomeworkEngine(HomeworkArm, EvaluatesAtOnce):
    """The homework's model: BatchEvaluator for batches, the oracle for throws (an
    Engine, and an Evaluator in this process)."""

    name = 'hw4'
    # Rows a batch is computed in at most: its temporaries stay near 100 MB.
    chunk = 65536

    def __init__(self, cfg: ThrowConfig):
        self.cfg = cfg
        self.batch = BatchEvaluator(cfg)
        self.fingerprint = model_fingerprint(cfg)

    def evaluate(self, thetas, seeds=None, targets=None) -> Evaluated:
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        if len(thetas) <= self.chunk:
            return self.batch.evaluate(thetas, seeds, targets)
        return Evaluated.joined(
            self.batch.evaluate(thetas[i:i + self.chunk],
                                None if seeds is None else seeds[i:i + self.chunk],
                                None if targets is None else targets[i:i + self.chunk])
            for i in range(0, len(thetas), self.chunk))

    def rollout(self, theta, seed: int | None = None, target=None):
        return simulate(theta, self.cfg, seed, target)

    def follow(self, qd, qd_dot, release_step):
        return follow_homework(self.cfg, qd, qd_dot, release_step)


def engine_for(cfg: ThrowConfig, threads: int | None = None):
    """The engine of cfg (MujocoError, a ValueError, for a MuJoCo model that cannot be
    used)."""
    if cfg.robot:
        from throw_sim.any_arm import AnyArmEngine, robot_of_config

        return AnyArmEngine(cfg, robot_of_config(cfg), threads)
    if cfg.engine == 'mujoco':
        from throw_sim.mujoco_engine import MujocoEngine

        return MujocoEngine(cfg, threads)
    return HomeworkEngine(cfg)
