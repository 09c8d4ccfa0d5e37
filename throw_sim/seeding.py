"""The PCG64 states that numpy gives `np.random.PCG64(seed)` for many seeds at once.

A noisy batch draws from one generator a row, each seeded by the row's own seed. Built
one at a time, numpy's SeedSequence and PCG64 cost about 7 µs a row, more than the
row's draws; here SeedSequence's hash runs for every row at once on uint32 arrays, and
PCG64's seeding on Python integers, so one generator takes each row's state in turn
(`bit_generator.state = ...`) and draws exactly what a fresh `PCG64(seed)` would. The
algorithm is numpy's (its bit_generator.pyx and pcg64.h): a test compares the states
with numpy's own for seeds of one and two 32-bit words.
"""
from __future__ import annotations

import numpy as np

# SeedSequence's constants (a pool of 4 uint32 words)
_POOL = 4
_INIT_A, _MULT_A = np.uint32(0x43B0D7E5), np.uint32(0x931E8875)
_INIT_B, _MULT_B = np.uint32(0x8B51F9DD), np.uint32(0x58F38DED)
_MIX_L, _MIX_R = np.uint32(0xCA01F9DD), np.uint32(0x4973F715)
_SHIFT = np.uint32(16)
# PCG64's 128-bit LCG multiplier
_PCG_MULT = (2549297995355413924 << 64) + 4865540595714422341
_MASK128 = (1 << 128) - 1


class _Hash:
    """SeedSequence's running hash constant, the same for every row (it depends only
    on how many words were hashed), applied to a column of words, one a row."""

    def __init__(self, init: np.uint32, mult: np.uint32):
        self.const, self.mult = init, mult

    def __call__(self, words: np.ndarray) -> np.ndarray:
        value = words ^ self.const
        self.const = np.uint32(int(self.const) * int(self.mult) & 0xFFFFFFFF)
        value = value * self.const
        return value ^ (value >> _SHIFT)


def _mix(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    result = _MIX_L * x - _MIX_R * y
    return result ^ (result >> _SHIFT)


def _pool(words: np.ndarray) -> np.ndarray:
    """SeedSequence's entropy pool (rows, 4) of seeds given as (rows, n) uint32 words,
    n <= 4, the low word first."""
    mix = _Hash(_INIT_A, _MULT_A)
    zeros = np.zeros(len(words), dtype=np.uint32)
    pool = [mix(words[:, i] if i < words.shape[1] else zeros) for i in range(_POOL)]
    for src in range(_POOL):
        for dst in range(_POOL):
            if src != dst:
                pool[dst] = _mix(pool[dst], mix(pool[src]))
    return np.stack(pool, axis=1)


def _state_words(pool: np.ndarray) -> np.ndarray:
    """SeedSequence.generate_state(4, uint64) of each pool, as (rows, 4) uint64."""
    out = _Hash(_INIT_B, _MULT_B)
    words = np.stack([out(pool[:, i % _POOL]) for i in range(8)], axis=1)
    return words[:, 0::2].astype(np.uint64) | (words[:, 1::2].astype(np.uint64) << np.uint64(32))


def pcg64_states(seeds) -> list[dict]:
    """`np.random.PCG64(int(seed)).state` for each of `seeds` (non-negative, < 2**64)."""
    seeds = np.asarray(seeds, dtype=np.uint64).reshape(-1)
    low = (seeds & np.uint64(0xFFFFFFFF)).astype(np.uint32)
    high = (seeds >> np.uint64(32)).astype(np.uint32)
    words = np.empty((len(seeds), 4), dtype=np.uint64)
    # a seed below 2**32 is one word to SeedSequence, a larger one two
    one = high == 0
    for rows, columns in ((one, low[:, None]), (~one, np.stack([low, high], axis=1))):
        if rows.any():
            words[rows] = _state_words(_pool(columns[rows]))
    states = []
    for w0, w1, w2, w3 in words.tolist():
        start, sequence = (w0 << 64) | w1, (w2 << 64) | w3
        inc = ((sequence << 1) | 1) & _MASK128
        # from state 0: one step (to inc), the start added, one more step
        state = ((inc + start) * _PCG_MULT + inc) & _MASK128
        states.append({'bit_generator': 'PCG64', 'state': {'state': state, 'inc': inc},
                       'has_uint32': 0, 'uinteger': 0})
    return states
