"""throw_check against real servers, each a process: throw_sim on both engines and its
packaged robots, and examples/my_simulator.py keep every rule; a server broken in one way fails
that rule and only that one."""
import subprocess
import sys

import pytest

from support import ROOT, output_of

pytestmark = pytest.mark.ros
SERVER = ROOT / 'test' / 'contract_server.py'
sys.path.insert(0, str(SERVER.parent))
from contract_server import BROKEN  # noqa: E402

TIMEOUT = 6  # s: throw_check's --timeout against the broken servers


def check(service, *args):
    from throw_system.processes import executable

    return subprocess.run([executable('throw_check'), service, *args], capture_output=True,
                          text=True, timeout=240, stdin=subprocess.DEVNULL)


def verdicts(out: str) -> dict:
    """{rule: PASS, FAIL or ----} of throw_check's output."""
    return {line[6:].split(': ', 1)[0]: line[:4] for line in out.splitlines()
            if line[:4] in ('PASS', 'FAIL', '----')}


@pytest.mark.parametrize('server', ['hw4', 'mujoco', 'noisy', 'my_simulator', 'keeps', 'reacher',
                                    'pusher'])
def test_healthy_servers_keep_every_rule(start_node, server):
    if server in ('reacher', 'pusher'):  # the packaged robots (docs/robots.md)
        start_node('throw_sim', {'robot': server})
        service, extra = '/throw_sim/evaluate', []
    elif server == 'noisy':  # every row's noise from its seed: answered alike wherever it goes
        start_node('throw_sim', {'landing_noise': 0.01, 'action_noise': 1.0, 'failure_rate': 0.3})
        service, extra = '/throw_sim/evaluate', []
    elif server in ('hw4', 'mujoco'):
        start_node('throw_sim', {'engine': server})
        service, extra = '/throw_sim/evaluate', []
    elif server == 'my_simulator':
        start_node('my_simulator', program=[sys.executable, str(ROOT / 'examples' / 'my_simulator.py')])
        service, extra = '/my_sim/evaluate', ['--scale', '1.0']
    else:
        start_node('contract', program=[sys.executable, str(SERVER), 'keeps'])
        service, extra = '/contract/evaluate', []
    done = check(service, *extra)
    assert done.returncode == 0, done.stdout + done.stderr
    seen = verdicts(done.stdout)
    # a server that reads contexts is checked by 3 rules more
    contextual = server in ('hw4', 'mujoco', 'noisy', 'keeps', 'reacher', 'pusher')
    assert set(seen.values()) == {'PASS'} and len(seen) == 16 + 4 * contextual, done.stdout
    assert 'INFO  round trip of one vector' in done.stdout and 'INFO  throughput' in done.stdout


@pytest.mark.parametrize('mode', sorted(BROKEN))
def test_a_server_broken_in_one_way_fails_that_rule_and_only_there(start_node, mode):
    """...and one that stops answering is judged once: the rules after it say they were
    not judged, nothing is measured, and the check ends within a few --timeout."""
    import time

    server = start_node('contract', program=[sys.executable, str(SERVER), mode])
    start = time.monotonic()
    # --timeout covers the server's start too: a Python node takes seconds to come up on
    # a loaded machine
    done = check('/contract/evaluate', '--timeout', str(TIMEOUT))
    assert done.returncode == 1, done.stdout + done.stderr + output_of(server)
    failed = [rule for rule, v in verdicts(done.stdout).items() if v == 'FAIL']
    assert failed == [BROKEN[mode]], done.stdout
    assert 'np.float64' not in done.stdout
    if mode in ('hangs', 'dies'):
        assert time.monotonic() - start < 4 * TIMEOUT + 10, done.stdout
        assert 'INFO' not in done.stdout and 'broke the contract' not in done.stdout, done.stdout
    if mode == 'hangs':  # no answer: no fingerprint to judge
        assert '----  the fingerprint stable across requests' in done.stdout, done.stdout


def test_a_servers_max_batch_below_the_checkers_rows_is_kept_to(start_node):
    start_node('throw_sim', {'max_batch': 4})
    done = check('/throw_sim/evaluate')
    assert done.returncode == 0, done.stdout + done.stderr


def test_bad_arguments_and_a_missing_server_are_one_line(start_node):
    for args, says in ((['bad name!'], 'is not a service name'), (['/evaluate'], 'root namespace'),
                       (['/x/evaluate', '--rows', '1'], '--rows must be 2 to 10000')):
        done = check(*args)
        assert done.returncode == 2 and says in done.stderr and 'Traceback' not in done.stderr, \
            done.stderr
    done = check('/nobody/evaluate', '--timeout', '2')
    assert done.returncode == 2 and 'did not appear or answer a probe within 2 s' in done.stderr
