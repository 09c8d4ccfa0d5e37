"""The fan-out scheduler (throw_learner/fanout.py), with no transport."""
import numpy as np

from throw_learner.fanout import FanOut, alike, chunk_rows


def test_chunks_cover_the_batch_in_order():
    assert chunk_rows(25, 1) == 25 and chunk_rows(25, 2) == 7 and chunk_rows(25, 8) == 2
    fan = FanOut(25, 7)  # four chunks at most 7 rows long, alike in size, the longer first
    assert [(c.start, c.stop) for c in fan.chunks] == [(0, 7), (7, 13), (13, 19), (19, 25)]
    assert [c.rows for c in FanOut(25, 4).chunks] == [4, 4, 4, 4, 3, 3, 3]
    assert [c.rows for c in FanOut(25, 4, count=8).chunks] == [4] + [3] * 7
    assert [c.rows for c in FanOut(100, 4).chunks] == [4] * 25 and FanOut(0, 4).chunks == []


def test_alike_servers_get_one_chunk_each_and_unlike_ones_two():
    assert chunk_rows(25, 4, alike=True) == 7 and chunk_rows(25, 8, alike=True) == 4
    assert chunk_rows(100, 32, alike=True) == 4 and chunk_rows(25, 1, alike=False) == 25
    assert alike([]) and alike([None, None]) and alike([1e-3, 1.4e-3, None])
    assert alike([1e-3, 1.9e-3]) and not alike([1e-3, 2.1e-3]) and not alike([1e-3, None, 3e-3])
    assert alike([1e-3] * 16 + [1.9e-3] * 16) and not alike([1e-3] * 31 + [2.5e-3])


def test_answers_go_back_in_order_whoever_answered_first():
    rewards = -np.arange(10.0)
    fan = FanOut(10, 3)  # chunks of rows 0-2, 3-5, 6-7, 8-9
    order = []
    for server in 'abc':
        order.append(fan.next_for(server, 0.0))
        fan.sent(order[-1], server, 0.0)
    assert order == [0, 1, 2]
    for i, server in reversed(list(zip(order, 'abc'))):  # the last sent answers first
        c = fan.chunks[i]
        assert fan.answered(i, server, 0.01, rewards[c.start:c.stop], np.zeros((c.rows, 2)))
        assert not fan.done()
    assert fan.next_for('c', 0.02) == 3  # a free server takes the next unsent chunk
    fan.sent(3, 'c', 0.02)
    fan.answered(3, 'c', 0.03, rewards[8:], np.zeros((2, 2)))
    assert fan.done() and np.array_equal(fan.result()[0], rewards)


def test_an_overdue_chunk_is_sent_again_and_the_first_answer_wins():
    fan = FanOut(4, 2, seconds_per_row=[0.001], first_deadline=30.0)
    fan.sent(fan.next_for('slow', 0.0), 'slow', 0.0)
    fan.sent(fan.next_for('fast', 0.0), 'fast', 0.0)
    fan.answered(1, 'fast', 0.002, [-1.0, -2.0], np.zeros((2, 2)))
    assert fan.next_for('fast', 0.01) is None       # not overdue yet (deadline 50 ms)
    assert fan.next_for('slow', 1.0) is None        # never hedged to the same server
    assert fan.next_for('fast', 1.0) == 0           # overdue on 'slow': hedge to 'fast'
    fan.sent(0, 'fast', 1.0)
    assert fan.answered(0, 'fast', 1.001, [-3.0, -4.0], np.zeros((2, 2)))
    assert not fan.answered(0, 'slow', 2.0, [9.0, 9.0], np.zeros((2, 2)))  # late: ignored
    assert fan.result()[0].tolist() == [-3.0, -4.0, -1.0, -2.0]


def test_a_forgotten_server_frees_its_chunks():
    fan = FanOut(4, 2)
    fan.sent(0, 'dead', 0.0)
    assert fan.forget('dead') == [0] and fan.next_for('dead', 0.1) == 0
