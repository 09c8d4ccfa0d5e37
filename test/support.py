"""Helpers the tests share (a plain module: pytest's pythonpath puts test/ on sys.path)."""
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from throw_sim import interface as sim
from throw_sim.model import simulate

SIM_EVALUATE = sim.NAMES.resolved_service(sim.EVALUATE)
ROOT = Path(__file__).resolve().parent.parent


def demo(tmp_path, *args, **kw):
    """`make demo ARGS=...` with its results and bags under tmp_path, as a Popen."""
    return subprocess.Popen([sys.executable, '-m', 'throw_system.demo', '--results',
                             str(tmp_path / 'results'), '--bags', str(tmp_path / 'bags'), *args],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL, **kw)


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

    client = ros_client.node.create_client(SetParameters, f'{node}/set_parameters')
    try:
        assert client.wait_for_service(timeout_sec=10)
        assert ros_client.ask(client, SetParameters.Request(), 10.0) is not None
        return ros_client.call(client, SetParameters.Request(parameters=[
            Parameter(name, value=value).to_parameter_msg() for name, value in values.items()]),
            'set_parameters').results
    finally:
        ros_client.node.destroy_client(client)


def spin_until(evaluator, condition, timeout=10.0):
    """Spin the client's executor until condition() holds; False on timeout."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        evaluator.executor.spin_once(timeout_sec=0.05)
    return True


def assert_throw_is_the_oracles(theta, joint_states, ball_poses):
    """One throw's JointState and PoseStamped messages (any decoder's objects) hold
    exactly what the oracle simulator computes for theta."""
    ref = simulate(theta)
    assert len(joint_states) == len(ball_poses) == len(ref.time)
    np.testing.assert_array_equal([list(m.name) for m in joint_states],
                                  [['shoulder', 'elbow']] * len(ref.time))
    np.testing.assert_array_equal([m.position for m in joint_states], ref.q)
    np.testing.assert_array_equal([m.velocity for m in joint_states], ref.q_dot)
    np.testing.assert_array_equal([m.effort for m in joint_states], ref.u)
    np.testing.assert_array_equal([[p.pose.position.x, p.pose.position.y] for p in ball_poses],
                                  ref.ball)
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

    algo = make_algorithm('em', seed=0, max_iterations=max_iterations, tolerance=0.0)
    run(algo, BatchEvaluator())
    return [h.mean_return for h in algo.history], algo.mean.tolist()

