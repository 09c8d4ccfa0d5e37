"""COCO's aRT and ECDF (throw_experiments/art.py) on hand-counted traces."""
import math

import numpy as np
import pytest

from throw_experiments.art import Trace, average_runtime, ecdf, format_art


def traces():
    # R* = 0 here; regret of a batch's best = -best.
    return [Trace.of_batches([10, 10, 10], [-5.0, -0.5, -0.05]),   # reaches 1 at 20, 0.1 at 30
            Trace.of_batches([10, 10, 10, 10], [-50.0, -3.0, -2.0, -0.9]),  # 1 at 40, 0.1 never
            Trace.of_batches([25, 25], [-0.01, -0.2])]             # both at 25 (best so far)


def test_art_sums_every_trial_and_divides_by_the_successes():
    t1, t01 = (average_runtime(traces(), target, r_star=0.0) for target in (1.0, 0.1))
    assert (t1.successes, t1.trials) == (3, 3)
    assert t1.art_evaluations == (20 + 40 + 25) / 3
    assert t1.art_batches == (2 + 4 + 1) / 3
    assert t1.runtimes == (20, 40, 25)
    # the unsuccessful trial counts with all it spent (40 evaluations, 4 batches)
    assert (t01.successes, t01.runtimes) == (2, (30, None, 25))
    assert t01.art_evaluations == (30 + 40 + 25) / 2
    assert t01.art_batches == (3 + 4 + 1) / 2


def test_no_success_is_infinite_and_printed_as_a_dash():
    none = average_runtime(traces(), 1e-6, r_star=0.0)
    assert none.successes == 0 and math.isinf(none.art_evaluations)
    assert format_art(none.art_evaluations, 0, 3) == '– (0/3)'
    assert format_art(1011.4, 15, 15) == '1011 (15/15)'


def test_the_target_is_reached_at_the_boundary_and_non_finite_returns_are_no_progress():
    trace = Trace.of_batches([5, 5], [float('-inf'), -1.0])
    assert trace.best == (-math.inf, -1.0)
    assert average_runtime([trace], 1.0, r_star=0.0).runtimes == (10,)
    with pytest.raises(ValueError):
        Trace.of_batches([5, 0], [-1.0, -1.0])
    with pytest.raises(ValueError):
        average_runtime([], 1.0)


def test_ecdf_counts_trial_target_pairs():
    rts = [average_runtime(traces(), t, r_star=0.0) for t in (1.0, 0.1)]  # 6 pairs, 5 reached
    np.testing.assert_allclose(ecdf(rts, [10, 20, 25, 30, 40, 1000]),
                               np.array([0, 1, 3, 4, 5, 5]) / 6)
