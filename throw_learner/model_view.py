"""What the learner may be told of a model by a layer that knows the simulators' models.

The learner knows no model: a run's `model` is whatever its servers declared (the
parameters their `model_parameters` names), recorded as it came. A layer above that
knows how to compute a model (throw_system.model_view, over throw_sim) can tell a run
more of it, through this interface: why the facts are not a model it can compute for a
policy's length, its best return where known (the learning curve's line), where a
policy lands without noise (the served policy's prediction), and the throw drawn (the
run folder's throw.png). Without one, a run writes its record and learning curve.
"""
from __future__ import annotations

from typing import Protocol

import numpy as np


class ModelView(Protocol):
    """facts: a model as its servers declared it (a run's record's `model`)."""

    def problem(self, facts: dict, dim: int) -> str:
        """Why facts are not a model of dim parameters this layer can compute ('' if
        they are)."""

    def best_return(self, facts: dict) -> float | None:
        """The best return a policy can reach on the model, where it is known."""

    def landing(self, facts: dict, theta: np.ndarray, target) -> np.ndarray | None:
        """Where theta lands on the model at `target`, with no noise or failure; None
        where it cannot be computed here (a MuJoCo file on another host)."""

    def draw_throw(self, facts: dict, theta: np.ndarray, target, title: str, file) -> bool:
        """Draw theta's throw at `target` into file (PNG); False where it cannot."""

    def target(self, facts: dict):
        """The target a single-target run's policy is thrown at (None: not known)."""
