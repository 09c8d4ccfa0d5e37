"""The interfaces the rooms meet at, declared as Gymnasium declares its Env: what an
evaluation of a batch of policies answers (Evaluated), what a simulator computes it with
(Engine), and what a learner's loop sends its batches to (Evaluator). Pure numpy: the
contract's packing, the simulator's engines, the learners and the fan-out import it; it
imports none of them.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

# What each row of an answer came to (docs/contract.md, answer `status`).
OK, FAILED, JOINT_LIMIT, TORQUE_LIMIT = 0, 1, 2, 3
STATUS_NAMES = {OK: 'ok', FAILED: 'failed', JOINT_LIMIT: 'joint limit', TORQUE_LIMIT: 'torque limit'}


@dataclass(frozen=True, eq=False)
class Evaluated:
    """What a batch's rows came to: each row's return (B,) and landing (B, k), its status
    (OK, or why its return is not one: then -inf, with a NaN landing), the reason of
    each that did not end well ('' for those that did), and the fingerprint of the model
    that answered ('' where not known). It unpacks as (rewards, ball_final), and
    got[0], got[1] are those: what every evaluator's answer has been."""

    rewards: np.ndarray
    ball_final: np.ndarray
    status: np.ndarray | None = None
    why: tuple[str, ...] | None = ()
    fingerprint: str = ''

    def __post_init__(self):
        rewards = np.asarray(self.rewards, dtype=float)
        status = np.zeros(rewards.size, dtype=np.uint8) if self.status is None or \
            len(self.status) == 0 else np.asarray(self.status, dtype=np.uint8)
        why = ('',) * rewards.size if self.why is None or len(self.why) == 0 else tuple(self.why)
        object.__setattr__(self, 'rewards', rewards)
        object.__setattr__(self, 'ball_final', np.asarray(self.ball_final, dtype=float))
        object.__setattr__(self, 'status', status)
        object.__setattr__(self, 'why', why)

    def __iter__(self):
        return iter((self.rewards, self.ball_final))

    def __getitem__(self, index):
        return (self.rewards, self.ball_final)[index]

    @property
    def failed(self) -> np.ndarray:
        return self.status != OK

    def rows(self, start: int, stop: int) -> Evaluated:
        return Evaluated(self.rewards[start:stop], self.ball_final[start:stop],
                         self.status[start:stop], self.why[start:stop], self.fingerprint)

    @staticmethod
    def joined(parts) -> Evaluated:
        """The answers of consecutive parts of a batch, as one."""
        parts = list(parts)
        return Evaluated(np.concatenate([p.rewards for p in parts]),
                         np.concatenate([p.ball_final for p in parts]),
                         np.concatenate([p.status for p in parts]),
                         tuple(w for p in parts for w in p.why),
                         parts[0].fingerprint if parts else '')


class Engine(Protocol):
    """The simulator side: what computes throws (throw_sim.engines: the homework's model
    and MuJoCo's). One may be shared between threads."""

    # the model that computed an answer: what an answer's message carries
    fingerprint: str
    # the most rows one evaluate() computes at once: a server slices larger batches
    chunk: int

    def evaluate(self, thetas: np.ndarray, seeds: np.ndarray | None = None,
                 targets: np.ndarray | None = None) -> Evaluated:
        """Every row of thetas (B, num_params), each drawing what a noisy model draws
        from its seed (B,), at its own target (B, k) where given."""

    def rollout(self, theta: np.ndarray, seed: int | None = None, target=None):
        """One throw of theta, every step of it (throw_sim.model.Rollout)."""

    # What a robot stand-in drives (throw_sim.stand_in): the joints theta drives and their
    # start, the floor's height the ball lands at, and the arm following desired angles
    # and velocities (steps, joints) from rest at the start, the ball held until
    # release_step (None: never let go): a throw at every step and where the ball came
    # down (throw_sim.following.Followed).
    joint_names: tuple[str, ...]
    start: tuple | np.ndarray
    floor: float

    def follow(self, qd: np.ndarray, qd_dot: np.ndarray, release_step: int | None): ...


class Pending(Protocol):
    """A batch sent out: result() waits for its answer."""

    def result(self) -> Evaluated: ...


class Evaluator(Protocol):
    """The learner side: what a learning loop (throw_learner.algorithms.run) sends each
    batch to. submit() sends the rows (with their seeds, and their targets for a
    contextual learner) and returns at once; the loop does what needs no returns while
    the batch is out, then waits on result()."""

    def submit(self, thetas: np.ndarray, seeds: np.ndarray | None = None,
               targets: np.ndarray | None = None) -> Pending: ...


@dataclass(frozen=True)
class Done:
    """A batch whose answer is already there."""

    answer: Evaluated

    def result(self) -> Evaluated:
        return self.answer


class EvaluatesAtOnce:
    """An Evaluator for one whose evaluate() computes in this process: its submit()
    evaluates at once."""

    def evaluate(self, thetas, seeds=None, targets=None) -> Evaluated:
        raise NotImplementedError

    def submit(self, thetas, seeds=None, targets=None) -> Done:
        return Done(self.evaluate(thetas, seeds, targets))
