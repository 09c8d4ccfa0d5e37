"""The learner as an action server (serve:=true) and resume from checkpoints, with
real processes: a simulator, the learner, and rclpy's ActionClient in this process."""
import json
import math
import random
import signal
import time

import pytest

from support import output_of, own
from throw_learner import checkpoint
from throw_learner.interface import PARAMS

pytestmark = pytest.mark.ros


class Client:
    """The project's LearnClient, keeping each goal's feedback; it probes the server
    before its first goal, as every client must."""

    def __init__(self, rclpy_context):
        from ball_throw_interfaces.action import Learn
        from throw_learner.learn_client import LearnClient

        self.Learn = Learn
        self.node = rclpy_context.create_node(f'action_test_{time.monotonic_ns()}')
        self.learn = LearnClient(self.node)
        self.feedback = {}
        self.probed = False

    def close(self):
        self.learn.close()
        self.node.destroy_node()

    @staticmethod
    def answered(answer):
        assert answer is not None, 'no answer from the action server'
        return answer

    def wait(self, future, timeout):
        return self.answered(self.learn.wait(future, timeout))

    def send(self, **fields):
        """The goal handle of an accepted goal (every goal is accepted)."""
        if not self.probed:
            assert self.learn.ready(30), 'the action server did not answer its probes'
            self.probed = True
        key = len(self.feedback)
        self.feedback[key] = []
        handle = self.answered(self.learn.send(
            self.Learn.Goal(**fields),
            feedback_callback=lambda m: self.feedback[key].append(m.feedback.progress)))
        assert handle.accepted
        handle.key = key
        return handle

    def result(self, handle, timeout=60):
        """(final GoalStatus, Result, the feedback progress messages)."""
        answer = self.answered(self.learn.result(handle, timeout))
        return answer.status, answer.result, self.feedback[handle.key]

    def cancel(self, handle):
        return self.answered(self.learn.cancel(handle))

    def spin_until(self, condition, timeout=30, server=None):
        """Spin until condition(); on a timeout, fail with the server's output."""
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, output_of(server) if server else 'timed out'
            self.learn.spin(0.05)


@pytest.fixture
def client(rclpy_context):
    c = Client(rclpy_context)
    yield c
    c.close()


def serve(start_node, tmp_path, **params):
    return start_node('throw_learner', {'serve': True, 'output_dir': str(tmp_path / 'out'),
                                        **params})


def in_process(name, **settings):
    """The run a learner with these parameters (the rest at their defaults) makes."""
    from msg_utils.params import defaults
    from throw_learner.algorithms import run
    from throw_learner.interface import algorithm_from, with_flat_names
    from throw_sim.model import NUM_PARAMS, BatchEvaluator

    values = with_flat_names({**defaults(PARAMS), 'algorithm': name, **settings}, settings)[0]
    algo = algorithm_from(values, NUM_PARAMS)
    run(algo, BatchEvaluator())
    return algo, float(BatchEvaluator().evaluate(algo.final_policy)[0][0])


def assert_is_the_run(result_json: dict, algo, final_return):
    assert result_json['mean_returns'] == [h.mean_return for h in algo.history]
    assert result_json['max_returns'] == [h.max_return for h in algo.history]
    assert result_json['final_mean'] == algo.final_policy.tolist()
    assert result_json['final_cov'] == algo.cov.tolist()
    assert result_json['evaluations'] == algo.evaluations
    assert result_json['final_policy_return'] == final_return


def test_a_goal_runs_to_its_end_with_one_feedback_per_iteration_as_the_one_shot_run(
        start_node, tmp_path, client):
    from action_msgs.msg import GoalStatus

    start_node('throw_sim')
    serve(start_node, tmp_path)
    settings = dict(algorithm='more', seed=4, max_iterations=12, num_samples=10, tolerance=0.0)
    status, result, feedback = client.result(client.send(run_name='served', **settings))
    assert status == GoalStatus.STATUS_SUCCEEDED, result.message
    assert (result.status, result.message) == ('max_iterations', '')
    assert [f.iteration for f in feedback] == list(range(1, 13))
    assert [f.evaluations for f in feedback] == list(range(10, 121, 10))
    assert (result.iterations, result.evaluations) == (12, 120)
    served = json.loads((tmp_path / 'out' / 'served' / 'result.json').read_text())
    assert result.run_dir == str(tmp_path / 'out' / 'served')
    assert result.mean.tolist() == served['final_mean'] == feedback[-1].mean.tolist()
    assert result.std.tolist() == served['final_std']
    assert result.final_policy_return == served['final_policy_return']
    assert [f.mean_return for f in feedback] == served['mean_returns']

    one_shot = start_node('throw_learner', {'output_dir': str(tmp_path / 'out'),
                                            'run_name': 'once', **settings})
    assert one_shot.wait(timeout=60) == 0, output_of(one_shot)
    once = json.loads((tmp_path / 'out' / 'once' / 'result.json').read_text())
    same = ('mean_returns', 'min_returns', 'max_returns', 'final_mean', 'final_cov', 'status',
            'iterations', 'evaluations', 'final_policy_return', 'params', 'seed')
    assert {k: served[k] for k in same} == {k: once[k] for k in same}
    assert_is_the_run(served, *in_process(**{'name': 'more', **settings}))


def test_cancel_a_second_goal_and_resume_through_goals(start_node, tmp_path, client):
    from action_msgs.msg import GoalStatus

    start_node('throw_sim', {'real_time_factor': 200.0})  # 5 ms a rollout
    server = serve(start_node, tmp_path)
    settings = dict(algorithm='cmaes', seed=9, max_iterations=60, num_samples=8, tolerance=0.0)
    first = client.send(run_name='long', **settings)
    client.spin_until(lambda: len(client.feedback[first.key]) >= 3, server=server)

    status, second, feedback = client.result(client.send(run_name='other'), timeout=10)
    assert status == GoalStatus.STATUS_ABORTED and second.status == 'rejected'
    assert 'is running' in second.message and 'one goal at a time' in second.message
    assert not feedback and second.run_dir == '' and not (tmp_path / 'out' / 'other').exists()

    client.cancel(first)
    status, result, feedback = client.result(first)
    assert status == GoalStatus.STATUS_CANCELED
    assert (result.status, result.message) == ('interrupted', 'cancelled by the client')
    assert 3 <= result.iterations < 60 and len(feedback) == result.iterations
    run_dir = tmp_path / 'out' / 'long'
    record = json.loads((run_dir / 'result.json').read_text())
    assert record['status'] == 'interrupted' and record['iterations'] == result.iterations
    assert checkpoint.read_meta(run_dir)['iteration'] == result.iterations

    # the server goes on serving: resume the cancelled run to its end
    status, result, feedback = client.result(client.send(resume='long'))
    assert status == GoalStatus.STATUS_SUCCEEDED, result.message
    assert result.status == 'max_iterations' and result.iterations == 60
    assert feedback[0].iteration == record['iterations'] + 1
    record = json.loads((run_dir / 'result.json').read_text())
    assert record['resumed_at'] == [len(record['mean_returns']) - len(feedback)]
    assert_is_the_run(record, *in_process(**{'name': 'cmaes', **settings}))


def test_a_goal_whose_simulator_dies_is_aborted_and_the_server_serves_the_next(
        start_node, tmp_path, client):
    from action_msgs.msg import GoalStatus

    sim = start_node('throw_sim', {'real_time_factor': 200.0})
    server = serve(start_node, tmp_path, call_timeout=1.0, reconnect_timeout=0.5)
    handle = client.send(run_name='orphan', max_iterations=500, tolerance=0.0)
    client.spin_until(lambda: len(client.feedback[handle.key]) >= 2, server=server)
    sim.end(signal.SIGKILL)
    status, result, feedback = client.result(handle, timeout=30)
    assert status == GoalStatus.STATUS_ABORTED
    assert result.status == 'failed' and 'no simulator answered' in result.message
    assert result.iterations == len(feedback) >= 2 and math.isnan(result.final_policy_return)
    assert json.loads((tmp_path / 'out' / 'orphan' / 'result.json').read_text())['status'] \
        == 'failed'

    start_node('throw_sim')
    status, result, _ = client.result(client.send(max_iterations=5, tolerance=0.0))
    assert status == GoalStatus.STATUS_SUCCEEDED and result.iterations == 5, result.message
    assert server.proc.poll() is None


def test_bad_goals_are_aborted_with_the_reason_and_write_nothing(start_node, tmp_path, client):
    from action_msgs.msg import GoalStatus

    out = tmp_path / 'out'
    (out / 'broken').mkdir(parents=True)
    (out / 'broken' / checkpoint.FILE).write_bytes(b'PK\x03\x04 not really')
    (out / 'empty').mkdir()
    (tmp_path / 'elsewhere').mkdir()
    (out / 'link').symlink_to(tmp_path / 'elsewhere')
    server = serve(start_node, tmp_path)
    cases = [
        (dict(algorithm=''), 'a probe (an empty algorithm): nothing was run'),
        (dict(algorithm='sgd'), "algorithm must be one of"),
        (dict(num_samples=1), 'num_samples must be in [2, 100000]'),
        (dict(seed=-1), 'seed must be in'),
        (dict(lam=float('nan')), 'lam must be'),
        (dict(baseline='median'), 'baseline must be one of'),
        (dict(sigma=1e-200), 'sigma must be 0 (the default) or between'),
        (dict(run_name='../../x'), 'run_name must be a plain folder name'),
        (dict(run_name='/tmp/x'), 'run_name must be a plain folder name'),
        (dict(resume='../x'), 'resume must be a plain folder name'),
        (dict(resume='missing'), "there is no run folder 'missing'"),
        (dict(resume='empty'), 'has no checkpoint'),
        (dict(resume='broken'), 'truncated or corrupt'),
        (dict(resume='link'), 'leads out of'),
    ]
    for fields, says in cases:
        status, result, feedback = client.result(client.send(**fields), timeout=10)
        assert status == GoalStatus.STATUS_ABORTED, fields
        assert result.status == 'rejected' and says in result.message, (fields, result.message)
        assert not feedback and result.run_dir == ''
    assert sorted(p.name for p in out.iterdir()) == ['broken', 'empty', 'link']
    assert not list((tmp_path / 'elsewhere').iterdir()) and not (tmp_path.parent / 'x').exists()
    assert 'probe' not in output_of(server)  # a client's probe is not worth a log line


def test_against_a_fast_simulator_a_logged_iteration_is_in_the_checkpoint(start_node, tmp_path):
    # about a millisecond an iteration: checkpoints are written at most every 10 ms, and an
    # iteration is logged only once one holds it
    start_node('throw_sim')
    settings = dict(seed=3, max_iterations=3000, num_samples=6, tolerance=0.0)
    out = str(tmp_path / 'out')
    learner = start_node('throw_learner', {'output_dir': out, 'run_name': 'r', **settings})
    kill_after = random.Random().randint(20, 300)
    deadline = time.monotonic() + 60
    while f'iteration {kill_after:3d}' not in output_of(learner):
        assert time.monotonic() < deadline and learner.proc.poll() is None, output_of(learner)
        time.sleep(0.002)
    learner.end(signal.SIGKILL)
    done = checkpoint.read_meta(tmp_path / 'out' / 'r')['iteration']
    assert kill_after <= done < 3000, f'killed after iteration {kill_after}'

    resumed = start_node('throw_learner', {'output_dir': out, 'resume': 'r'})
    assert resumed.wait(timeout=60) == 0, output_of(resumed)
    record = json.loads((tmp_path / 'out' / 'r' / 'result.json').read_text())
    assert record['resumed_at'] == [done] and record['iterations'] == 3000
    assert_is_the_run(record, *in_process('em', **settings))


def test_a_corrupt_checkpoint_is_refused_by_the_one_shot_learner(start_node, tmp_path):
    run_dir = tmp_path / 'out' / 'r'
    run_dir.mkdir(parents=True)
    algo, _ = in_process('em', max_iterations=3)
    checkpoint.save(run_dir, algo)
    data = bytearray((run_dir / checkpoint.FILE).read_bytes())
    data[len(data) // 2] ^= 0x55
    (run_dir / checkpoint.FILE).write_bytes(bytes(data))
    learner = start_node('throw_learner', {'output_dir': str(tmp_path / 'out'), 'resume': 'r'})
    assert learner.wait(timeout=30) == 2
    lines = output_of(learner).strip().splitlines()
    assert len(lines) == 1 and 'truncated or corrupt' in lines[0], lines
    assert sorted(p.name for p in run_dir.iterdir()) == [checkpoint.FILE]


def test_serve_and_resume_together_are_refused(start_node, tmp_path):
    learner = start_node('throw_learner', {'serve': True, 'resume': 'x'})
    assert learner.wait(timeout=30) == 2
    assert 'resume is a field of each goal' in output_of(learner)


def test_a_server_stopped_mid_goal_aborts_it_with_the_reason_and_exits_0(start_node, tmp_path,
                                                                         client):
    from action_msgs.msg import GoalStatus

    start_node('throw_sim', {'real_time_factor': 200.0})
    server = serve(start_node, tmp_path)
    handle = client.send(run_name='stopped', max_iterations=500, tolerance=0.0)
    client.spin_until(lambda: len(client.feedback[handle.key]) >= 2, server=server)
    result_future = handle.get_result_async()
    server.proc.send_signal(signal.SIGINT)
    answer = client.wait(result_future, 20)
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert (answer.result.status, answer.result.message) == ('interrupted',
                                                             'the server was stopped')
    assert server.wait(timeout=20) == 0, output_of(server)
    assert 'Traceback' not in output_of(server)
    record = json.loads((tmp_path / 'out' / 'stopped' / 'result.json').read_text())
    assert record['status'] == 'interrupted' and record['iterations'] == answer.result.iterations


# Last in the module: its simulator lives until the module ends, and no other test
# should share the domain with it.
from throw_learner.algorithms import ALGORITHMS  # noqa: E402  every one of them


@pytest.fixture(scope='module')
def slow_sim(tmp_path_factory):
    """One simulator for the module's tests that take their time: 10 ms a rollout."""
    import subprocess

    from throw_system.processes import NodeProcess

    with open(tmp_path_factory.mktemp('slow_sim') / 'throw_sim.log', 'w') as log, \
            NodeProcess('throw_sim', {'real_time_factor': 100.0}, stdout=log,
                        stderr=subprocess.STDOUT) as sim:
        yield sim


@pytest.mark.parametrize('name', sorted(ALGORITHMS))
def test_sigkill_at_a_random_iteration_then_resume_is_bit_identical(start_node, tmp_path, name,
                                                                    slow_sim):
    # 60 ms an iteration (cgn: 4 anchors of 6 rows); a contextual learner's region inside
    # the simulator's
    settings = dict(seed=7, max_iterations=14, num_samples=6, tolerance=0.0, **own(name))
    out = str(tmp_path / 'out')
    learner = start_node('throw_learner', {'output_dir': out, 'run_name': 'r', 'algorithm': name,
                                           **settings})
    kill_after = random.Random().randint(2, 9)
    deadline = time.monotonic() + 60
    while f'iteration {kill_after:3d}' not in output_of(learner):
        assert time.monotonic() < deadline, output_of(learner)
        time.sleep(0.01)
    learner.end(signal.SIGKILL)
    done = checkpoint.read_meta(tmp_path / 'out' / 'r')['iteration']
    assert kill_after <= done < 14, f'killed after iteration {kill_after}'
    assert not (tmp_path / 'out' / 'r' / 'result.json').exists()

    resumed = start_node('throw_learner', {'output_dir': out, 'resume': 'r'})
    assert resumed.wait(timeout=60) == 0, output_of(resumed)
    assert f'resuming {tmp_path / "out" / "r"} after iteration {done}' in output_of(resumed)
    record = json.loads((tmp_path / 'out' / 'r' / 'result.json').read_text())
    assert record['resumed_at'] == [done] and record['iterations'] == 14
    assert_is_the_run(record, *in_process(name, **settings))
