"""Each test process's ROS domain, from the range BALL_THROW_TEST_DOMAINS names."""
import os
import subprocess
import sys

from conftest import DOMAINS, domain_range
from support import ROOT


def test_the_range_is_read_or_refused_naming_the_variable():
    assert domain_range('150-170') == range(150, 171) and domain_range('42') == range(42, 43)
    for bad in ('170-150', 'a-b', '5-300', '-3'):
        assert f'{DOMAINS}=' in domain_range(bad)


def pytest_run(*args, **env):
    return subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider', *args],
                          cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env={**os.environ, **env})


def test_a_test_run_takes_its_domain_from_the_range_and_refuses_a_bad_one(tmp_path):
    probe = ROOT / 'test' / 'test_domains.py'
    done = pytest_run(f'{probe}::test_this_processes_domain_is_in_its_range', **{DOMAINS: '201-203'})
    assert done.returncode == 0, done.stdout + done.stderr
    done = pytest_run(f'{probe}::test_the_range_is_read_or_refused_naming_the_variable',
                      **{DOMAINS: '300-310'})
    assert done.returncode == 4 and f'{DOMAINS}=' in done.stderr, done.stdout + done.stderr


def test_this_processes_domain_is_in_its_range():
    text = os.environ.get(DOMAINS, '')
    assert int(os.environ['ROS_DOMAIN_ID']) in (domain_range(text) if text else range(1, 101))
