"""Helpers the tests share (a plain module: pytest's pythonpath puts test/ on sys.path)."""
import functools
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from throw_contract.names import EVALUATE
from throw_sim import interface as sim
from throw_sim.model import simulate

SIM_EVALUATE = sim.NAMES.resolved_service(EVALUATE)
ROOT = Path(__file__).resolve().parent.parent

# A region of targets 1 m x 1 m around the default target, and what the contextual
# learners take besides the settings every learner takes, so that tests of every
# learner run them too (linear features and 2 x 2 anchors: a batch of 6 rows works).
REGION = [1.5, 0.5, 2.5, 1.5]
CONTEXTUAL = {'creps': dict(region=REGION, features='linear', value_features='quadratic'),
              'ccmaes': dict(region=REGION, features='linear'),
              'cgn': dict(region=REGION, features='linear', anchors=2)}


def own(name: str) -> dict:
    """The settings a learner needs besides every learner's: a contextual one's region."""
    return dict(CONTEXTUAL.get(name, {}))


def demo(tmp_path, *args, **kw):
    """`make demo ARGS=...` with its results and bags under tmp_path, as a Popen."""
    return subprocess.Popen([sys.executable, '-m', 'throw_system.demo', '--results',
                             str(tmp_path / 'results'), '--bags', str(tmp_path / 'bags'), *args],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL, **kw)


def sims_in_namespaces(start_node, k, params) -> list:
    """k simulators of `params`, in the namespaces /sim_0 ... /sim_{k-1}."""
    return [start_node('throw_sim', dict(params), extra_args=['-r', f'__ns:=/sim_{i}'])
            for i in range(k)]


def learner_over(start_node, tmp_path, k, name, settings, **params):
    """A one-shot throw_learner of `settings` over the simulators of sims_in_namespaces,
    its run folder tmp_path/name."""
    return start_node('throw_learner', {
        'output_dir': str(tmp_path), 'run_name': name, 'call_timeout': 3.0, **settings,
        'evaluate_services': [f'/sim_{i}/throw_sim/evaluate' for i in range(k)], **params})


def resume_to_the_end(start_node, tmp_path, name) -> None:
    """Resume run folder tmp_path/name on /sim_0 alone, and wait for it to end well."""
    again = start_node('throw_learner', {'output_dir': str(tmp_path), 'resume': name,
                                         'evaluate_services': ['/sim_0/throw_sim/evaluate']})
    assert again.wait(timeout=120) == 0, output_of(again)


def wait_for_iteration(proc, n, timeout=120):
    """Return once a started node (start_node's) has logged iteration n; fail if it
    exits first or timeout passes."""
    deadline = time.monotonic() + timeout
    while f'iteration {n:3d}' not in output_of(proc):
        assert time.monotonic() < deadline and proc.proc.poll() is None, output_of(proc)
        time.sleep(0.05)


def finish(proc, timeout=120):
    """(exit code, stdout, stderr) of a Popen, killed if it outlives timeout."""
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, out, err


def output_of(proc) -> str:
    proc.log.flush()
    proc.log.seek(0)
    return proc.log.read()


def set_parameters(ros_client, node: str, **values) -> list:
    """The SetParameters results of node (a full name) for these values. An empty
    request, which changes nothing, is sent first until it is answered, so that the real
    one, sent once, is not lost to a response path not yet matched (msg_utils.answers)."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    from msg_utils.answers import ONCE

    client = ros_client.node.create_client(SetParameters, f'{node}/set_parameters')
    try:
        assert client.wait_for_service(timeout_sec=10)
        assert ros_client.spinner.ask(client, SetParameters.Request(), 10.0) is not None
        answer = ros_client.spinner.ask(client, SetParameters.Request(parameters=[
            Parameter(name, value=value).to_parameter_msg() for name, value in values.items()]),
            10.0, every=ONCE)
        assert answer is not None, f'{node} did not answer set_parameters'
        return answer.results
    finally:
        ros_client.node.destroy_client(client)


def assert_throw_is_the_oracles(theta, joint_states, ball_poses, recorded_elsewhere=False):
    """One throw's JointState and PoseStamped messages (any decoder's objects) hold
    exactly what the oracle simulator computes for theta on this machine; for a throw
    recorded_elsewhere (the committed example bag), to rounding: numpy's sin, cos and
    exp take other SIMD paths on other CPUs and differ there in the last bit."""
    ref = simulate(theta)
    assert len(joint_states) == len(ball_poses) == len(ref.time)
    np.testing.assert_array_equal([list(m.name) for m in joint_states],
                                  [['shoulder', 'elbow']] * len(ref.time))
    same = (functools.partial(np.testing.assert_allclose, rtol=1e-12, atol=1e-12)
            if recorded_elsewhere else np.testing.assert_array_equal)
    same([m.position for m in joint_states], ref.q)
    same([m.velocity for m in joint_states], ref.q_dot)
    same([m.effort for m in joint_states], ref.u)
    same([[p.pose.position.x, p.pose.position.y] for p in ball_poses], ref.ball)
    assert all(p.header.frame_id == 'world' for p in ball_poses)


def call_main(main, *args):
    """A command-line tool's main(argv) run in this process, as a subprocess.run-like
    result (returncode, stdout, stderr): the same one-line errors and exit codes, without
    a second of interpreter start-up per call."""
    import contextlib
    import io
    from types import SimpleNamespace

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:  # argparse's usage errors
            code = exc.code
    return SimpleNamespace(returncode=code, stdout=out.getvalue(), stderr=err.getvalue())


def em_reference(max_iterations):
    """(average returns, final mean) of EM, seed 0, no tolerance, run in-process."""
    from throw_learner.algorithms import make_algorithm, run
    from throw_sim.model import BatchEvaluator

    algo = make_algorithm('em', dim=10, seed=0, max_iterations=max_iterations, tolerance=0.0)
    run(algo, BatchEvaluator())
    return [h.mean_return for h in algo.history], algo.mean.tolist()


def random_batch(seed=0, n=25, dim=10, scale=30.0):
    """(thetas, rewards) of a made-up batch: normal parameters, negative returns."""
    rng = np.random.default_rng(seed)
    return rng.normal(0, scale, size=(n, dim)), -rng.uniform(1, 1e3, size=n)


def fixed_batch(seed=0, n=25, dim=10):
    """Another made-up batch, of wider spread and returns."""
    rng = np.random.default_rng(seed)
    return rng.normal(0, 50, size=(n, dim)), -rng.uniform(10, 1e4, size=n)


def write_config(tmp_path, data, name='grid.yaml'):
    """A config file of data (a mapping, dumped as YAML, or the text itself)."""
    import yaml

    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, allow_unicode=True) if not isinstance(data, str) else data)
    return path


# Two throws of the spec's test vectors (the third and second rows).
THETAS = np.array([[0, -200, -900, -1400, -2700, 0, -150, -750, -1050, -2050],
                   np.arange(10, 101, 10)], dtype=float)


def write_throws(directory, thetas=THETAS, start_ns=10**18, compression='none', targets=None):
    """A bag of the throws of thetas (each at its target of `targets`, by default the
    model's), written the way the recorder writes: CDR bytes of the simulator's own
    messages, each topic with its system QoS."""
    from rclpy.serialization import serialize_message

    from msg_utils import qos
    from throw_bag.topics import MARKERS, SYSTEM_TOPICS
    from throw_bag.writer import BagWriter
    from throw_sim.messages import rollout_messages
    from throw_sim.model import ThrowConfig

    cfg = ThrowConfig()
    bag = BagWriter(directory, compression=compression, custom_data={'ball_throw.run_name': 'x'})
    records = {name: bag.add_topic(name, SYSTEM_TOPICS[name].type,
                                   [qos.to_dict(SYSTEM_TOPICS[name].qos)])
               for name in ('/joint_states', '/ball_pose', MARKERS)}
    t = start_ns
    for i, theta in enumerate(thetas):
        target = cfg.target if targets is None else targets[i]
        stamps, joints, poses, markers = rollout_messages(simulate(theta), t, cfg.dt, target)
        for stamp, *messages in zip(stamps, joints, poses, markers):
            for name, msg in zip(('/joint_states', '/ball_pose', MARKERS), messages):
                bag.write(records[name], serialize_message(msg), stamp, stamp)
        t = stamps[-1] + 10**7
    return bag.close()


def replay(*args):
    """throw_replay ARGS, run in this process."""
    from throw_bag.replay import main as replay_main

    return call_main(replay_main, *args)


# A small grid of four configurations, for the experiments' tests.
TINY = {
    'name': 'tiny', 'trials': 3, 'seed': 4, 'num_samples': 25, 'max_iterations': 6,
    'configurations': {
        'em': {'label': 'EM', 'algorithm': 'em', 'params': {'lam': 7.0}, 'tolerance': 1e-3},
        'pg_none': {'algorithm': 'pg', 'params': {'alpha': 0.1, 'baseline': 'none'}},
        'more': {'algorithm': 'more', 'params': {'epsilon': 0.5}},
        'cmaes': {'algorithm': 'cmaes'},
    },
    'figures': {'f': {'title': 'tiny', 'configurations': ['em', 'pg_none', 'more']}},
}


def answer(ros_client, request, timeout=10.0):
    """The simulator's answer to an EvaluatePolicy request, sent once."""
    from msg_utils.answers import ONCE

    response = ros_client.spinner.ask(ros_client.client, request, timeout, every=ONCE)
    assert response is not None, f'{ros_client.service} did not answer within {timeout} s'
    return response


def served_model(ros_client, node='/throw_sim'):
    """(the ThrowConfig, num_params) that a simulator node's parameters say it serves."""
    from msg_utils.parameter_client import ParameterClient
    from throw_sim.interface import MODEL_PARAMS, config_from

    values = ParameterClient(ros_client.node, ros_client.spinner, node).read(
        (*MODEL_PARAMS, 'num_params'), 10.0)
    assert values is not None, f'{node} did not answer a parameter request'
    return config_from(values), values['num_params']


# A small benchmark config: one learner and both baselines, two trials.
SMALL_BENCHMARK = '''
name: small
trials: 2
seed: 3
budget: 60
configurations:
  dmore: {algorithm: dmore, num_samples: 10}
  pycma: {algorithm: pycma, params: {sigma: 100.0}}
  lq: {algorithm: lq_cma}
'''


def declared_model(cfg=None) -> dict:
    """A model as throw_sim declares it to a learner (the parameters its model_parameters
    names, as JSON carries them): a run's record's `model`."""
    import json
    from dataclasses import asdict

    from throw_sim.interface import MODEL_PARAMS
    from throw_sim.model import ThrowConfig

    facts = json.loads(json.dumps(asdict(cfg or ThrowConfig())))
    return {k: facts[k] for k in MODEL_PARAMS}
