"""The server pool and the fan-out evaluator over fake EvaluatePolicy servers in this
process: vetting, the order of answers, a server that breaks the contract, one of another
model and a refusal, without starting a simulator."""
import numpy as np
import pytest

from throw_contract.client import EvaluationError
from throw_contract.evaluate import answer_of, refusal, rows_of
from throw_contract.names import EVALUATE, MODEL_PARAMETERS, NUM_PARAMS
from throw_learner.fanout_evaluator import FanOutEvaluator

SIZE = 3


def task(thetas):
    """The fake servers' task: returns and landings any row can be checked against."""
    return -np.sum(thetas ** 2, axis=1), thetas[:, :2] * 2.0


class FakeServer:
    """A node's ~/evaluate of the 3-parameter task; `answer` says how it answers."""

    def __init__(self, node, gain: float = 1.0, answer: str = 'well'):
        from ball_throw_interfaces.srv import EvaluatePolicy

        self.node, self.answer, self.rows = node, answer, 0
        node.declare_parameter(NUM_PARAMS, SIZE)
        node.declare_parameter('gain', gain)
        node.declare_parameter(MODEL_PARAMETERS, ['gain'])
        node.create_service(EvaluatePolicy, EVALUATE, self.evaluate)
        self.name = f'{node.get_fully_qualified_name()}/evaluate'

    def evaluate(self, request, _response):
        try:
            thetas = rows_of(request, SIZE, 1000)
        except ValueError as exc:  # a probe, or a bad request
            return refusal(str(exc))
        if self.answer == 'refuse':
            return refusal('not now')
        self.rows += len(thetas)
        rewards, landing = task(thetas)
        if self.answer == 'short':
            rewards = rewards[:-1]
        return answer_of(rewards, landing, fingerprint='')


@pytest.fixture
def servers(make_nodes):
    """servers(*answers, gains=...) -> (evaluator, fakes): a fan-out evaluator over fake
    servers, every node spun by the evaluator's executor."""
    made = []

    def make(*answers, gains=None, call_timeout=5.0):
        gains = gains or [1.0] * len(answers)
        *nodes, executor = make_nodes('pool_client', *[f'fake_{i}' for i in range(len(answers))])
        fakes = [FakeServer(n, g, a) for n, g, a in zip(nodes[1:], gains, answers)]
        evaluator = FanOutEvaluator.over(nodes[0], executor, [f.name for f in fakes],
                                         call_timeout=call_timeout, reconnect_timeout=2.0)
        made.append(evaluator)
        return evaluator, fakes

    yield make
    for evaluator in made:
        evaluator.close()


def started(evaluator) -> dict:
    return evaluator.pool.start(timeout=10.0)


def test_two_alike_servers_share_a_batch_and_answer_it_in_order(servers):
    evaluator, fakes = servers('well', 'well')
    assert started(evaluator) == {fakes[0].name: '', fakes[1].name: ''}
    assert evaluator.pool.num_params() == SIZE
    assert evaluator.pool.model_facts() == {'gain': 1.0}
    thetas = np.random.default_rng(0).normal(size=(40, SIZE))
    got = evaluator.evaluate(thetas)
    rewards, landing = task(thetas)
    assert np.array_equal(got.rewards, rewards) and np.array_equal(got.ball_final, landing)
    assert sum(f.rows for f in fakes) == 40 and all(f.rows > 0 for f in fakes)
    report = evaluator.pool.report()
    assert {n: r['rows'] for n, r in report.items()} == {f.name: f.rows for f in fakes}


def test_a_server_of_another_model_is_not_used_and_the_run_says_why(servers):
    evaluator, fakes = servers('well', 'well', gains=[1.0, 2.0])
    why = started(evaluator)
    assert why[fakes[0].name] == ''
    assert why[fakes[1].name] == "it serves another model: gain 2.0 (not 1.0)"
    thetas = np.ones((10, SIZE))
    assert np.array_equal(evaluator.evaluate(thetas).rewards, task(thetas)[0])
    assert fakes[1].rows == 0


def test_an_answer_that_breaks_the_contract_drops_its_server_and_its_rows_go_elsewhere(servers):
    evaluator, fakes = servers('short', 'well')
    started(evaluator)
    thetas = np.random.default_rng(1).normal(size=(30, SIZE))
    got = evaluator.evaluate(thetas)
    assert np.array_equal(got.rewards, task(thetas)[0])
    dropped = evaluator.pool.report()[fakes[0].name]
    assert dropped['rows'] == 0 and dropped['dropped'].startswith('it answered ')
    assert 'rewards for' in dropped['dropped'] and fakes[1].rows == 30


def test_a_refusal_is_vetted_again_once_then_fails_the_batch_naming_the_server(servers):
    evaluator, fakes = servers('refuse')
    started(evaluator)
    with pytest.raises(EvaluationError, match=f'{fakes[0].name} refused the request: not now'):
        evaluator.evaluate(np.ones((4, SIZE)))


def test_a_batch_with_no_usable_server_left_fails_naming_why_each_was_dropped(servers):
    evaluator, fakes = servers('short')
    started(evaluator)
    with pytest.raises(EvaluationError, match='no usable simulator is left: '
                                              f'{fakes[0].name}: it answered 3 rewards for 4'):
        evaluator.evaluate(np.ones((4, SIZE)))


def test_a_request_sent_after_a_long_vetting_is_given_its_whole_call_timeout(servers, monkeypatch):
    """A vetting can wait longer than call_timeout (the twin check listens for a killed
    node's model until its lease ends); the request sent after it is not given up at once."""
    import time

    from throw_learner import server_pool

    evaluator, fakes = servers('well', call_timeout=1.0)
    started(evaluator)
    monkeypatch.setattr(server_pool, 'twin_models', lambda pool, name: time.sleep(1.5))
    evaluator.pool.vetting.forget(fakes[0].name)  # as after a request given up
    thetas = np.ones((4, SIZE))
    assert np.array_equal(evaluator.evaluate(thetas).rewards, task(thetas)[0])
