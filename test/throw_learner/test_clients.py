"""The per-service clients (throw_learner/clients.py): what an answer must hold."""
import math

import pytest
from ball_throw_interfaces.srv import EvaluatePolicy

from msg_utils.batch import to_float64_array
from throw_learner.clients import contract_problem, server_node


def answer(rewards, ball):
    return EvaluatePolicy.Response(success=True, rewards=to_float64_array(rewards),
                                   ball_final=to_float64_array(ball))


@pytest.mark.parametrize('rewards, ball, says', [
    ([-1.0, -math.inf], [0.0] * 4, ''),  # -inf is an overflowed return, legal
    ([-1.0], [0.0] * 4, 'it answered 1 rewards for 2 vectors'),
    ([-1.0, math.nan], [0.0] * 4, 'it answered a reward of nan'),
    ([math.inf, -1.0], [0.0] * 4, 'it answered a reward of inf'),
    ([-1.0, -2.0], [0.0] * 3, 'it answered 3 ball_final entries for 2 vectors'),
])
def test_an_answer_keeps_the_contract_or_says_how_it_breaks_it(rewards, ball, says):
    problem = contract_problem(answer(rewards, ball), rows=2)
    assert problem.startswith(says) if says else problem == ''


def test_the_node_of_a_service_is_its_namespace():
    assert server_node('/sim_1/throw_sim/evaluate') == '/sim_1/throw_sim'
    assert server_node('/evaluate') == '/'
