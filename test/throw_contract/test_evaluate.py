"""A request and an answer as Python (throw_contract/evaluate.py), checked without ROS."""
import math

import numpy as np
import pytest
from ball_throw_interfaces.srv import EvaluatePolicy

from msg_utils.arrays import to_float64_array
from throw_contract.evaluate import (BadRequest, answer_of, answer_problem, contexts_of,
                                     fingerprint_of, is_probe, outside, probe, region_problem,
                                     request_of, rows_of, split, unpack)
from throw_contract.names import server_node


def raw(thetas, num_params=0):
    return EvaluatePolicy.Request(thetas=to_float64_array(thetas), num_params=num_params)


def test_a_request_packs_and_parses_back_bit_for_bit_and_0_means_the_servers_length():
    thetas = np.random.default_rng(0).normal(0, 1e6, (3, 10))
    assert np.array_equal(rows_of(request_of(thetas), 10, 100), thetas)
    flat = np.arange(30, dtype=float)
    assert rows_of(raw(flat), 10, 100).shape == (3, 10)
    assert rows_of(raw(flat, 10), 10, 100).shape == (3, 10)


@pytest.mark.parametrize('thetas, num_params, max_batch, words', [
    ([], 0, 10, 'empty'),
    ([1.0] * 15, 0, 10, 'multiple'),
    ([1.0] * 12, 6, 10, 'num_params is 6'),
    ([1.0] * 9 + [float('nan')], 0, 10, 'non-finite'),
    ([float('inf')] + [1.0] * 9, 0, 10, 'non-finite'),
    ([1.0] * 30, 0, 2, 'max_batch'),
])
def test_a_bad_request_is_refused_naming_the_problem(thetas, num_params, max_batch, words):
    with pytest.raises(BadRequest, match=words):
        rows_of(raw(thetas, num_params), 10, max_batch)


def test_the_probe_is_the_empty_request():
    assert is_probe(probe()) and not is_probe(request_of(np.zeros((1, 3))))
    with pytest.raises(BadRequest, match='empty'):
        rows_of(probe(), 3, 10)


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
    problem = answer_problem(answer(rewards, ball), rows=2)
    assert problem.startswith(says) if says else problem == ''


def test_an_answer_packs_and_unpacks_in_row_order():
    rewards, balls = np.array([-1.0, -2.5, -np.inf]), np.arange(6.0).reshape(3, 2)
    response = answer_of(rewards, balls, fingerprint_of('x'))
    assert response.success and response.message == fingerprint_of('x')
    got = unpack(response)
    assert np.array_equal(got[0], rewards) and np.array_equal(got[1], balls)
    assert answer_problem(response, 3) == ''


def test_a_batch_is_split_in_order_to_a_servers_max_batch():
    assert split(25, 10) == [(0, 10), (10, 20), (20, 25)]
    assert split(25, None) == [(0, 25)] and split(3, 5) == [(0, 3)]


def test_a_fingerprint_is_stable_and_names_its_text():
    assert fingerprint_of('a') == fingerprint_of('a') != fingerprint_of('b')
    assert fingerprint_of('a').startswith('model ') and len(fingerprint_of('a')) == 22


def test_the_node_of_a_service_is_its_namespace():
    assert server_node('/sim_1/throw_sim/evaluate') == '/sim_1/throw_sim'
    assert server_node('/evaluate') == '/'


def test_seeds_travel_bit_for_bit_one_per_row_or_none():
    from throw_contract.evaluate import seeds_of

    seeds = np.array([0, 1, 2 ** 64 - 1], dtype=np.uint64)
    assert np.array_equal(seeds_of(request_of(np.zeros((3, 10)), seeds=seeds), 3), seeds)
    assert seeds_of(request_of(np.zeros((3, 10))), 3) is None  # absent: the server's own
    with pytest.raises(BadRequest, match='seeds has 2 entries for 3 vectors'):
        seeds_of(request_of(np.zeros((3, 10)), seeds=seeds[:2]), 3)


def test_a_rows_status_travels_with_its_reason_and_an_all_ok_answer_leaves_the_fields_empty():
    from throw_protocols import JOINT_LIMIT, OK

    ok = answer_of([-1.0, -2.0], np.zeros((2, 2)), status=[OK, OK], why=['', ''])
    assert len(ok.status) == 0 and len(ok.failures) == 0  # as a predating server answers
    stopped = answer_of([-1.0, -np.inf], np.zeros((2, 2)), status=[OK, JOINT_LIMIT],
                        why=['', 'safety stop at step 3: the elbow angle'])
    assert answer_problem(stopped, 2) == ''
    got = unpack(stopped)
    assert list(got.failed) == [False, True] and got.why[1].startswith('safety stop at step 3')
    rewards, ball = got  # what a client that predates the field reads
    assert rewards[1] == -np.inf and ball.shape == (2, 2)


@pytest.mark.parametrize('status, failures, rewards, says', [
    ([0], [''], [-1.0, -2.0], '1 status and 1 failures entries for 2 vectors'),
    ([0, 1], [''], [-1.0, -np.inf], '2 status and 1 failures entries'),
    ([0, 9], ['', 'x'], [-1.0, -np.inf], 'a status of 9'),
    ([0, 1], ['', 'x'], [-1.0, -2.0], 'a finite return for a vector whose status is not ok'),
])
def test_an_answers_status_breaking_the_contract_is_named(status, failures, rewards, says):
    import array

    response = answer_of(rewards, np.zeros((2, 2)))
    response.status = array.array('B', status)
    response.failures = failures
    assert says in answer_problem(response, 2)


REGION = (0.5, -0.5, 3.5, 2.5)


def test_contexts_travel_bit_for_bit_one_per_row_or_none():
    thetas = np.zeros((3, 10))
    contexts = np.random.default_rng(1).uniform([0.5, -0.5], [3.5, 2.5], (3, 2))
    assert np.array_equal(contexts_of(request_of(thetas, contexts=contexts), 3, 2, REGION),
                          contexts)
    assert contexts_of(request_of(thetas), 3, 2, REGION) is None
    # the region's own edges are inside it
    edges = np.array([[0.5, -0.5], [3.5, 2.5], [0.5, 2.5]])
    assert np.array_equal(contexts_of(request_of(thetas, contexts=edges), 3, 2, REGION), edges)


@pytest.mark.parametrize('contexts, size, says', [
    ([[2.0, 1.0]] * 2, 2, 'contexts has 4 entries for 3 vectors: send 2 per vector'),
    ([[2.0, 1.0], [2.0, 1.0], [9.0, 1.0]], 2, "1 contexts are outside.*vector 2's, \\[9.0, 1.0\\]"),
    ([[2.0, 1.0], [np.nan, 1.0], [2.0, 1.0]], 2, 'outside'),
    ([[2.0, 1.0]] * 3, 0, 'reads no contexts'),
])
def test_bad_contexts_are_refused_naming_the_problem(contexts, size, says):
    request = request_of(np.zeros((3, 10)), contexts=np.array(contexts))
    with pytest.raises(BadRequest, match=says):
        contexts_of(request, 3, size, REGION)


@pytest.mark.parametrize('region, size, says', [
    ((0.0, 0.0, 1.0), 2, 'has 4 entries'), ((0.0, 0.0, math.inf, 1.0), 2, 'not finite'),
    ((1.0, 0.0, 0.0, 1.0), 2, 'must be below its high'), ((), 0, 'at least 1'),
    ((1.0, 0.0, 1.0, 1.0), 2, 'must be below its high')])  # of no size: no region
def test_a_bad_region_is_named(region, size, says):
    assert says in region_problem(region, size)
    assert region_problem(REGION, 2) == ''


def test_outside_is_the_box_with_nan_outside():
    assert outside([[0.5, 2.5], [0.49, 0.0], [np.nan, 0.0], [3.5, -0.5]], REGION).tolist() == \
        [False, True, True, False]
