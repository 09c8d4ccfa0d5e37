"""The simulator's worker (throw_sim/serving.py): requests computed a slice at a time in
turns, answers as an idle engine's, a failing request failing alone."""
import threading

import numpy as np

from throw_sim.engines import engine_for
from throw_sim.model import ThrowConfig
from throw_sim.serving import Evaluations, Job, StreamQuota


class SlicedEngine:
    """The homework engine, computing `chunk` rows a call, logging each call's rows."""

    def __init__(self, chunk, fail_on=None):
        self.inner = engine_for(ThrowConfig())
        self.chunk, self.fail_on, self.calls = chunk, fail_on, []

    def evaluate(self, thetas, seeds=None, targets=None):
        self.calls.append(len(thetas))
        if self.fail_on is not None and len(self.calls) == self.fail_on:
            raise MemoryError('Unable to allocate 3.73 GiB')
        return self.inner.evaluate(thetas, seeds, targets)


def finished_jobs(evaluations, jobs, timeout=10.0):
    done = threading.Event()
    order = []

    def finish(job):
        order.append(job)
        if len(order) == len(jobs):
            done.set()

    for job in jobs:
        job.finish = finish
        evaluations.submit(job)
    assert done.wait(timeout)
    return order


def test_requests_take_turns_a_slice_at_a_time_and_answer_as_one_call_would():
    rng = np.random.default_rng(0)
    long, short = rng.normal(0, 300, (1000, 10)), rng.normal(0, 300, (30, 10))
    engine = SlicedEngine(chunk=100)
    evaluations = Evaluations()
    try:
        jobs = [Job(engine, long, None), Job(engine, short, None)]
        order = finished_jobs(evaluations, jobs)
    finally:
        evaluations.close()
    assert order[0].thetas is short  # done after one slice of the long one, not all ten
    assert engine.calls[:2] == [100, 30]
    for job in jobs:
        ideal = engine.inner.evaluate(job.thetas)
        assert np.array_equal(job.result()[0], ideal[0])
        assert np.array_equal(job.result()[1], ideal[1])


def test_a_request_that_cannot_be_computed_fails_alone_with_the_reason():
    warned = []
    engine = SlicedEngine(chunk=10, fail_on=3)  # the second slice of the first
    evaluations = Evaluations(warn=warned.append)
    try:
        bad, good = Job(engine, np.zeros((30, 10)), None), Job(engine, np.ones((5, 10)), None)
        finished_jobs(evaluations, [bad, good])
        later = Job(engine, np.ones((3, 10)), None)
        finished_jobs(evaluations, [later])
    finally:
        evaluations.close()
    assert bad.error == 'MemoryError: Unable to allocate 3.73 GiB'
    assert not good.error and not later.error
    assert np.array_equal(later.result()[0], engine.inner.evaluate(np.ones((3, 10)))[0])
    assert len(warned) == 1 and 'a request of 30 vectors' in warned[0]


def test_the_stream_quota_refuses_beyond_its_bound_until_one_is_given_back():
    quota = StreamQuota(2)
    assert [quota.take() for _ in range(3)] == [True, True, False]
    quota.give_back()
    assert quota.take() and not quota.take()
