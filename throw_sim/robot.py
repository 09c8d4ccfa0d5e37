"""What makes a rollout a robot's rather than an exact model's, on either engine, with no
ROS in it: noise on the landing seen and on the torques applied, failures that θ does
not control, and joint and torque limits that stop a rollout (docs/task.md).

Everything a row draws comes from one generator, numpy's PCG64(seed) of the row's seed
(a request carries one per row), in a fixed order: a uniform number (the row fails
below failure_rate), then the torque disturbance of every control step (when
action_noise is on), then the landing's offset (when landing_noise is on). So the same
seed gives the same rollout on any server, and a row's rollout does not depend on its
batch.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from throw_protocols import FAILED, JOINT_LIMIT, OK, TORQUE_LIMIT
from throw_sim.seeding import pcg64_states

JOINT_NAMES = ('shoulder', 'elbow')


@dataclass
class Draws:
    """What the rows of a batch drew: whether each fails, its torque disturbance per
    control step (None: no action noise) and its landing offset (None: no landing
    noise)."""

    failed: np.ndarray
    disturbance: np.ndarray | None  # (rows, steps - 1, 2) N m
    landing: np.ndarray | None  # (rows, 2) m


def own_seeds(rows: int) -> np.ndarray:
    """Seeds for rows whose request carried none: from the machine's entropy."""
    return np.frombuffer(os.urandom(8 * rows), dtype=np.uint64).copy()


def draws(cfg, seeds, rows: int) -> Draws:
    """What each of `rows` rows draws from its seed (own_seeds() where there are none)."""
    failed = np.zeros(rows, dtype=bool)
    if not cfg.noisy:  # limits alone draw nothing
        return Draws(failed, None, None)
    seeds = own_seeds(rows) if seeds is None else np.asarray(seeds, dtype=np.uint64)
    pushes = 2 * (cfg.steps - 1) if cfg.action_noise > 0 else 0
    offsets = 2 if cfg.landing_noise > 0 else 0
    # a row's normals in one call: the torque disturbance's, then the landing's (a
    # Generator keeps nothing between calls, so this is what two calls draw)
    normals = np.empty((rows, pushes + offsets))
    rng = np.random.Generator(np.random.PCG64())
    for i, state in enumerate(pcg64_states(seeds)):
        rng.bit_generator.state = state  # as PCG64(seed) starts, at a seventh of its cost
        failed[i] = rng.random() < cfg.failure_rate
        if pushes + offsets:
            rng.standard_normal(out=normals[i])
    disturbance = (cfg.action_noise * normals[:, :pushes].reshape(rows, cfg.steps - 1, 2)
                   if pushes else None)
    landing = cfg.landing_noise * normals[:, pushes:] if offsets else None
    return Draws(failed, disturbance, landing)


def stops(cfg, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """(status per row, why per row) of the safety stops of rollouts whose joint angles
    q and torques u are (rows, steps, 2): the first step at which an angle is out of
    cfg.joint_limits or a torque beyond cfg.torque_limit stops the rollout there (an
    angle is checked before the torque it drives); q may be None without joint limits."""
    rows, steps = u.shape[:2]
    status, why = np.full(rows, OK, dtype=np.uint8), [''] * rows
    never = steps + 1
    joint_at = np.full(rows, never)
    torque_at = np.full(rows, never)
    with np.errstate(invalid='ignore'):
        if cfg.joint_limits:
            lo = np.asarray(cfg.joint_limits[0::2])
            hi = np.asarray(cfg.joint_limits[1::2])
            out = ~((q >= lo) & (q <= hi))  # NaN is out
            hit = out.any(axis=2)
            joint_at = np.where(hit.any(axis=1), hit.argmax(axis=1), never)
        if cfg.torque_limit > 0:
            over = ~(np.abs(u[:, :steps - 1]) <= cfg.torque_limit)
            hit = over.any(axis=2)
            torque_at = np.where(hit.any(axis=1), hit.argmax(axis=1), never)
    for i in np.flatnonzero((joint_at < never) | (torque_at < never)):
        if joint_at[i] <= torque_at[i]:
            k = int(joint_at[i])
            j = int(np.argmax(~((q[i, k] >= lo) & (q[i, k] <= hi))))
            side, bound = ('lower', lo[j]) if not q[i, k, j] >= lo[j] else ('upper', hi[j])
            status[i] = JOINT_LIMIT
            why[i] = (f'safety stop at step {k}: the {JOINT_NAMES[j]} joint reached its {side} '
                      f'limit of {bound:g} rad (at {q[i, k, j]:.4g} rad)')
        else:
            k = int(torque_at[i])
            j = int(np.argmax(~(np.abs(u[i, k]) <= cfg.torque_limit)))
            status[i] = TORQUE_LIMIT
            why[i] = (f'safety stop at step {k}: the {JOINT_NAMES[j]} torque of '
                      f'{u[i, k, j]:.4g} N m is beyond the limit of {cfg.torque_limit:g} N m')
    return status, why


FAILURE = 'the rollout failed for a reason θ does not control (failure_rate)'


def returns_of(cfg, control, ball, targets=None):
    """R = -w_u sum u^2 - w_x |target - b|^2 from the effort sum_k sum_j u_kj^2 and the
    landing b (B, 2), with NaN (from overflow) as -inf: the homework engine's formula,
    element by element; targets (B, 2) are the rows' own where given (else cfg's), the
    same operations on them, so a row's return is a simulator's of that target."""
    tx, ty = cfg.target if targets is None else np.asarray(targets, dtype=float).T
    with np.errstate(over='ignore', invalid='ignore'):
        r = (-cfg.control_weight * control - cfg.target_weight
             * ((tx - ball[:, 0]) ** 2 + (ty - ball[:, 1]) ** 2))
    return np.where(np.isnan(r), -np.inf, r)


def outcome(cfg, drawn: Draws, control, ball, q=None, u=None, rewards=None, targets=None):
    """(rewards, observed landings, status, why) of a batch of efforts (B,) and true
    landings (B, 2): the landing seen with its noise and the return of what is seen
    (`rewards`, where given, are those of the true landing, used as they are when there
    is no landing noise), and each row that failed or was stopped (q, u: its angles
    and torques, (B, steps, 2), where limits are set) answered with -inf and no landing
    (NaN); targets (B, 2): the rows' own, as returns_of() takes them."""
    rows = len(control)
    status, why = np.full(rows, OK, dtype=np.uint8), [''] * rows
    if u is not None and (cfg.joint_limits or cfg.torque_limit > 0):
        status, why = stops(cfg, q, u)
    for i in np.flatnonzero(drawn.failed):
        status[i], why[i] = FAILED, FAILURE
    seen = ball + drawn.landing if drawn.landing is not None else ball
    if rewards is None or drawn.landing is not None:
        rewards = returns_of(cfg, control, seen, targets)
    bad = status != OK
    return np.where(bad, -np.inf, rewards), np.where(bad[:, None], np.nan, seen), status, why
