"""A request's contexts over ROS, the simulator a process: each row answered as the
simulator gives it once its `target` is that row's; contexts refused outside the
region, a bad region refused at start and when set; a published throw's markers show
its own target."""
import numpy as np
import pytest

from support import output_of, set_parameters

pytestmark = pytest.mark.ros
ROBOT = {'landing_noise': 0.01, 'action_noise': 1.0, 'failure_rate': 0.2}


@pytest.mark.parametrize('params', [{}, ROBOT, {'engine': 'mujoco'}], ids=['hw4', 'robot', 'mujoco'])
def test_each_row_is_answered_as_a_simulator_whose_target_is_its_context(start_node, ros_client,
                                                                         params):
    start_node('throw_sim', params)
    assert ros_client.wait_for_service(20)
    rng = np.random.default_rng(2)
    thetas, seeds = rng.normal(0, 40, (5, 10)), np.arange(5, dtype=np.uint64) + 11
    contexts = rng.uniform([1.0, 0.0], [3.0, 2.0], (5, 2))
    got = ros_client.evaluate(thetas, seeds=seeds, contexts=contexts)
    for i in range(5):
        assert set_parameters(ros_client, '/throw_sim', target=contexts[i].tolist())[0].successful
        alone = ros_client.evaluate(thetas[i:i + 1], seeds=seeds[i:i + 1])
        assert alone.rewards[0] == got.rewards[i] or (np.isinf(alone.rewards[0])
                                                      and np.isinf(got.rewards[i]))
        assert np.array_equal(alone.ball_final[0], got.ball_final[i], equal_nan=True)
        assert alone.status[0] == got.status[i]


def test_contexts_outside_the_region_are_refused_and_the_region_can_be_set(start_node, ros_client):
    from throw_contract.evaluate import request_of
    from support import answer

    start_node('throw_sim', {'context_region': [1.5, 0.5, 2.5, 1.5]})
    assert ros_client.wait_for_service(20)
    far = answer(ros_client, request_of(np.zeros((2, 10)), contexts=[[2.0, 1.0], [3.0, 1.0]]))
    assert not far.success and "vector 1's, [3.0, 1.0]" in far.message
    assert answer(ros_client, request_of(np.zeros((1, 10)), contexts=[[2.5, 1.5]])).success
    bad = set_parameters(ros_client, '/throw_sim', context_region=[3.0, 0.0, 1.0, 1.0])[0]
    assert not bad.successful and 'must be below its high' in bad.reason
    flat = set_parameters(ros_client, '/throw_sim', context_region=[1.0, 0.0, 1.0, 1.0])[0]
    assert not flat.successful and 'must be below its high' in flat.reason  # of no size
    assert set_parameters(ros_client, '/throw_sim', context_region=[0.0, 0.0, 4.0, 4.0])[0].successful
    assert answer(ros_client, request_of(np.zeros((1, 10)), contexts=[[3.0, 1.0]])).success


def test_a_bad_region_at_start_is_one_line_and_exit_2(start_node):
    proc = start_node('throw_sim', {'context_region': [1.0, 2.0, 3.0]})
    assert proc.wait(timeout=30) == 2
    assert 'context_region' in output_of(proc) and 'Traceback' not in output_of(proc)


def test_a_published_throws_markers_show_its_own_target(start_node, ros_client):
    from visualization_msgs.msg import MarkerArray

    from throw_contract.names import MARKERS
    from throw_sim.messages import throw_parts

    start_node('throw_sim')
    assert ros_client.wait_for_service(20)
    seen = []
    ros_client.node.create_subscription(MarkerArray, '/throw_sim/markers', seen.append, MARKERS.qos)
    ros_client.spinner.wait_until(lambda: ros_client.node.count_publishers('/throw_sim/markers'), 10)
    ros_client.evaluate(np.zeros((2, 10)), publish=True, contexts=[[1.25, 0.75], [2.75, 1.5]])
    ros_client.spinner.wait_until(lambda: len(seen) >= 200, 10)
    targets = {tuple(throw_parts(m)[2][:2]) for m in seen if throw_parts(m)}
    assert targets == {(1.25, 0.75), (2.75, 1.5)}
