"""Requests sent again until one is answered (msg_utils/answers.py), on a fake clock."""
import pytest

from msg_utils.answers import ONCE, first_answer


class Clock:
    """Spinning advances a fake clock; request k is answered `delays[k]` s after it
    was sent (None: never)."""

    def __init__(self, monkeypatch, delays):
        self.now, self.delays, self.sent, self.withdrawn = 0.0, list(delays), [], []
        monkeypatch.setattr('msg_utils.answers.time.monotonic', lambda: self.now)

    def send(self):
        delay = self.delays[len(self.sent)] if len(self.sent) < len(self.delays) else None
        future = Future(None if delay is None else self.now + delay, self)
        self.sent.append(future)
        return future

    def spin(self, seconds):
        assert seconds >= 0
        self.now = round(self.now + max(seconds, 0.01), 6)


class Future:
    def __init__(self, due, clock):
        self.due, self.clock = due, clock

    def done(self):
        return self.due is not None and self.clock.now >= self.due

    def result(self):
        return f'answer to request {self.clock.sent.index(self)}'


@pytest.mark.parametrize('delays, answer, sent', [
    ([0.1], 'answer to request 0', 1),
    ([None, None, 0.2], 'answer to request 2', 3),
    ([5.0, 0.1], 'answer to request 1', 2),  # a later request may be answered first
])
def test_the_first_answer_of_requests_sent_every_half_second_wins(monkeypatch, delays, answer,
                                                                   sent):
    clock = Clock(monkeypatch, delays)
    got = first_answer(clock.send, clock.spin, timeout=3.0, every=0.5, withdraw=clock.withdrawn.append)
    assert got == answer and len(clock.sent) == sent
    # the others are given up, so that an answer arriving later goes nowhere
    assert clock.withdrawn == [f for f in clock.sent if f.result() != answer]


def test_no_answer_is_none_after_the_timeout_with_everything_withdrawn(monkeypatch):
    clock = Clock(monkeypatch, [None] * 100)
    assert first_answer(clock.send, clock.spin, timeout=2.0, withdraw=clock.withdrawn.append) is None
    assert clock.now == pytest.approx(2.0, abs=0.02) and len(clock.sent) == 4
    assert clock.withdrawn == clock.sent


def test_once_never_sends_again(monkeypatch):
    clock = Clock(monkeypatch, [None, 0.0])
    assert first_answer(clock.send, clock.spin, timeout=2.0, every=ONCE) is None
    assert len(clock.sent) == 1


def test_poll_may_give_up_between_spins(monkeypatch):
    clock = Clock(monkeypatch, [None] * 10)

    class Stop(Exception):
        pass

    def poll():
        if clock.now > 0.3:
            raise Stop

    with pytest.raises(Stop):
        first_answer(clock.send, clock.spin, 5.0, withdraw=clock.withdrawn.append, poll=poll)
    assert clock.withdrawn == clock.sent  # given up on the way out too
