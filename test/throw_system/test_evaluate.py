"""throw_eval (throw_system/evaluate.py): a θ, a file of them or a run folder's policy on a
simulator (one process) or noise-free in this process; bad input is one line and exit 2."""
import json
import math
import subprocess
from dataclasses import asdict

import numpy as np
import pytest

from throw_sim.model import BatchEvaluator, ThrowConfig

THETA = [10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0]


def throw_eval(*args, timeout=60):
    from throw_system.processes import executable

    return subprocess.run([executable('throw_eval'), *args], capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


def run_folder(tmp_path, **model):
    (tmp_path / 'run').mkdir()
    (tmp_path / 'run' / 'result.json').write_text(json.dumps(
        {'final_mean': THETA, 'model': asdict(ThrowConfig(**model))}))
    return str(tmp_path / 'run')


@pytest.mark.ros
def test_a_theta_on_the_simulator_is_the_models_return_and_landing(start_node):
    start_node('throw_sim')
    done = throw_eval(','.join(map(str, THETA)), '--json')
    assert done.returncode == 0, done.stdout + done.stderr
    line = json.loads(done.stdout.splitlines()[0])
    rewards, ball = BatchEvaluator().evaluate(np.array([THETA]))
    assert line['return'] == rewards[0] and line['landing'] == ball[0].tolist()
    assert line['miss'] == pytest.approx(math.dist(ball[0], (2.0, 1.0)))


@pytest.mark.ros
def test_a_noisy_simulators_rollouts_are_seeded_and_the_run_lands_noise_free(start_node,
                                                                            tmp_path):
    start_node('throw_sim', {'landing_noise': 0.01, 'failure_rate': 0.2})
    folder = run_folder(tmp_path)
    first, again = (throw_eval('--run', folder, '--rollouts', '20') for _ in range(2))
    assert first.returncode == 0 and first.stdout == again.stdout, first.stdout + first.stderr
    assert ' ± ' in first.stdout and '(95%, 20 rollouts)' in first.stdout
    exact = throw_eval(','.join(map(str, THETA)), '--noise-free', '--json')
    assert exact.returncode == 0, exact.stderr
    assert json.loads(exact.stdout)['return'] == BatchEvaluator().evaluate(np.array([THETA]))[0][0]


def test_a_run_folders_policy_noise_free_needs_no_simulator(tmp_path):
    from throw_system.evaluate import main

    folder = run_folder(tmp_path, landing_noise=0.05)
    assert main(['--run', folder, '--noise-free']) == 0


@pytest.mark.parametrize('args, says', [
    (['1,x'], 'a θ is numbers'), (['1,nan'], 'must be finite'), (['--rollouts', '0', '1'], '1 to 10000'),
    (['--run', '/nonexistent/run'], 'has no result.json'), ([], 'give a θ, --file or --run'),
    (['1,2', '1,2,3'], 'one length for all'), (['--noise-free', '--rollouts', '3', '1'], 'alike'),
])
def test_bad_input_is_one_line_and_exit_2(args, says):
    done = throw_eval(*args)
    assert done.returncode == 2 and says in done.stderr and 'Traceback' not in done.stderr, \
        done.stderr


@pytest.mark.ros
def test_a_theta_of_another_length_is_exit_2_and_no_simulator_exit_1(start_node):
    done = throw_eval('1,2', '--timeout', '2')
    assert done.returncode == 1 and 'did not appear' in done.stderr, done.stderr
    start_node('throw_sim')
    done = throw_eval('1,2')
    assert done.returncode == 2 and 'takes 10 parameters, the θs have 2' in done.stderr
