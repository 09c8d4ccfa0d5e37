"""What every figure of `make bench` shares: the table, the timing, a one-shot run."""
from __future__ import annotations

import json
import statistics
import time
from pathlib import Path
from subprocess import DEVNULL

from throw_system.processes import NodeProcess

ROWS = []
ROOT = Path(__file__).resolve().parent.parent


def report(figure, value, unit, baseline, baseline_value, target=None, higher_is_better=True):
    ratio = value / baseline_value if baseline_value else float('nan')
    ok = ''
    if target is not None:
        ok = 'meets target' if (value >= target if higher_is_better else value <= target) \
            else 'MISSES target'
        ok += f' ({">=" if higher_is_better else "<="} {target:g} {unit})'
    ROWS.append((figure, f'{value:,.4g} {unit}', baseline, f'{baseline_value:,.4g} {unit}',
                 f'{ratio:,.3g}x', ok))
    print(f'{figure}: {value:,.4g} {unit} | {baseline}: {baseline_value:,.4g} {unit} | '
          f'ratio {ratio:,.3g} | {ok}', flush=True)


def median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def one_shot_run(out, name, timeout=60, env=None, program=None, **params) -> dict:
    """result.json of a one-shot learner process (seed 0) run to its end in out/name;
    env and program as for NodeProcess (another host's)."""
    with NodeProcess('throw_learner', {'output_dir': out, 'run_name': name, 'seed': 0, **params},
                     env=env, program=program, stdout=DEVNULL, stderr=DEVNULL) as p:
        if p.wait(timeout) != 0:
            raise SystemExit('bench: the learner failed')
    return json.loads((Path(out) / name / 'result.json').read_text())
