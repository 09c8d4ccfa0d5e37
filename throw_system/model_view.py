"""The learner's model view (throw_learner.model_view) over the simulator's models: a
run's declared model made a ThrowConfig (throw_sim.interface.config_of_facts), its best
return where it is the homework's, where a policy lands without noise, and its throw
drawn. The console entries of the learner and the policy node hand it to them."""
from __future__ import annotations

import dataclasses
import functools
import json

import numpy as np

from throw_sim.engines import engine_for
from throw_sim.interface import config_of_facts
from throw_sim.model import best_return
from throw_sim.render import arm_chain, five_panel_figure


class SimulatorView:
    """throw_learner.model_view.ModelView for the models throw_sim serves."""

    def problem(self, facts: dict, dim: int) -> str:
        try:
            cfg = config_of_facts(facts)
        except ValueError as exc:
            return f'its model is not a throw model: {exc}'
        if cfg.num_params != dim:
            return (f'its policy\'s W has {dim} rows, but its model takes {cfg.num_params} '
                    f'parameters (basis {cfg.basis})')
        return '' if self._engine(facts) is not None else \
            'its model cannot be computed here (a model file this host lacks?)'

    def best_return(self, facts: dict) -> float | None:
        try:
            return best_return(config_of_facts(facts))
        except ValueError:
            return None

    def landing(self, facts: dict, theta, target) -> np.ndarray | None:
        engine = self._engine(facts)
        if engine is None:
            return None
        got = engine.evaluate(np.asarray(theta, dtype=float)[None],
                              targets=np.asarray(target, dtype=float)[None])
        return np.asarray(got.ball_final, dtype=float)[0]

    def draw_throw(self, facts: dict, theta, target, title: str, file) -> bool:
        engine = self._engine(facts)
        if engine is None:
            return False
        rollout = engine.rollout(np.asarray(theta, dtype=float), None, target)
        five_panel_figure(arm_chain(rollout), rollout.ball, target, file, title)
        return True

    def target(self, facts: dict):
        try:
            return config_of_facts(facts).target
        except ValueError:
            return None

    @staticmethod
    def _engine(facts: dict):
        return _exact_engine(json.dumps(facts, sort_keys=True))


@functools.lru_cache(maxsize=8)
def _exact_engine(key: str):
    """The engine of a declared model with no noise or failure (limits kept: they stop a
    rollout whatever its seed); None where it cannot be built here."""
    try:
        cfg = dataclasses.replace(config_of_facts(json.loads(key)), landing_noise=0.0,
                                  action_noise=0.0, failure_rate=0.0)
        return engine_for(cfg, threads=1)
    except ValueError:
        return None


VIEW = SimulatorView()
