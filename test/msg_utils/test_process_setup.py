"""msg_utils/process_setup.py: one BLAS thread, and freed memory kept for the next update."""
import os
import subprocess
import sys

from support import ROOT

# Three 600 x 600 arrays built and freed twenty times over (dmore's sample-space system
# at d = 70 is one such): the page faults counted after a first round.
CYCLES = '''
import sys
if sys.argv[1] == 'set':
    import msg_utils.process_setup as setup
    print(setup.KEEPS_FREED_MEMORY, flush=True)
import resource
import numpy as np

def cycle():
    arrays = [np.ones((600, 600)) for _ in range(3)]
    del arrays

cycle()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    cycle()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
'''


def faults(mode: str, **env) -> list[str]:
    environ = {k: v for k, v in os.environ.items() if not k.startswith('MALLOC_')}
    environ.update(env)
    environ['PYTHONPATH'] = str(ROOT) + os.pathsep + environ.get('PYTHONPATH', '')
    out = subprocess.run([sys.executable, '-c', CYCLES, mode], env=environ, capture_output=True,
                         text=True, timeout=60, check=True)
    return out.stdout.split()


def test_freed_arrays_are_not_faulted_in_again():
    plain = int(faults('plain')[0])
    kept, count = faults('set')
    assert kept == 'True'
    # 3 x 2.9 MB a round is about 2100 pages: given back and faulted in again without it
    assert plain > 20 * 1000 and int(count) < 100, (plain, count)


def test_a_users_own_malloc_setting_wins():
    kept, _count = faults('set', MALLOC_TRIM_THRESHOLD_='131072')
    assert kept == 'False'


def test_blas_threads_are_only_defaulted():
    code = 'import os, msg_utils.process_setup; print(os.environ["OPENBLAS_NUM_THREADS"])'
    env = dict(os.environ, OPENBLAS_NUM_THREADS='2', PYTHONPATH=str(ROOT))
    assert subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                          check=True).stdout.strip() == '2'
