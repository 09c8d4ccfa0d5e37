"""A sweep's trials: one file a trial, read back bit for bit, reused only for the same
inputs and code, and a sweep interrupted and started again runs only what is missing."""
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from throw_experiments.art import Trace
from throw_experiments.benchmark import TRACES
from throw_experiments.contextual import CURVES, Curve
from throw_experiments.sweep import AsJson, Backend, Trial, TrialStore, run_trials

ROOT = Path(__file__).resolve().parents[2]


def test_each_result_comes_back_from_its_file_bit_for_bit(tmp_path):
    trace = Trace((25, 50, 75), (-math.inf, -3.0000000000000004, 0.1 + 0.2), None)
    curve = Curve()
    curve.points = [(25, 0.30000000000000004, 1e-300), (50, 0.1, 0.2)]
    grid = {'returns': [-1.0 / 3.0, float('nan')], 'status': 'converged', 'final_mean': [1e-17]}
    for codec, result, same in ((TRACES, trace, lambda a, b: a == b),
                                (CURVES, curve, lambda a, b: a.points == b.points),
                                (AsJson, grid, lambda a, b: json.dumps(a) == json.dumps(b))):
        store = TrialStore(tmp_path / codec.__name__, codec)
        trial = Trial('g', f'inputs of {codec.__name__}', ())
        store.save(trial, result)
        back = store.load(trial)
        assert same(back, result) and type(back) is type(result)
    assert TRACES.decode(TRACES.encode(trace)).best[0] == -math.inf


def test_a_file_for_other_inputs_or_code_or_a_broken_one_is_not_used(tmp_path, capsys):
    store = TrialStore(tmp_path, AsJson)
    trial = Trial('g', 'seed 7', ())
    store.save(trial, {'x': 1})
    assert store.load(Trial('g', 'seed 8', ())) is None
    path = store.path(trial)
    data = json.loads(path.read_text())
    path.write_text(json.dumps({**data, 'code': 'another checkout'}))
    assert store.load(trial) is None
    path.write_text(json.dumps(data)[:-9])
    assert store.load(trial) is None
    assert 'unreadable' in capsys.readouterr().err
    assert not list(tmp_path.glob('*.partial'))


def test_only_the_trials_without_a_file_run_again(tmp_path):
    calls = []

    def square(x, threads):
        calls.append(x)
        return {'square': x * x, 'threads': threads}

    trials = [Trial(f'g{x % 2}', f'x={x}', (x,)) for x in range(6)]
    store = TrialStore(tmp_path, AsJson)
    first = run_trials(square, trials, Backend(), 'sweep', store=store)
    assert [r['square'] for r in first] == [0, 1, 4, 9, 16, 25] and calls == list(range(6))
    store.path(trials[4]).unlink()
    calls.clear()
    again = run_trials(square, trials, Backend(), 'sweep', store=store)
    assert again == first and calls == [4]
    calls.clear()
    assert run_trials(square, trials, Backend(), 'sweep', store=store, fresh=True) == first
    assert calls == list(range(6))


def _cube(x, threads):
    return {'cube': x ** 3, 'pid': os.getpid(), 'threads': threads}


def test_on_worker_processes_results_keep_the_trials_order(tmp_path):
    trials = [Trial('g', f'x={x}', (x,)) for x in range(8)]
    results = run_trials(_cube, trials, Backend(jobs=2), 'sweep')
    assert [r['cube'] for r in results] == [x ** 3 for x in range(8)]
    assert {r['threads'] for r in results} == {1} and os.getpid() not in {r['pid'] for r in results}


def cli(*args, **kw):
    return subprocess.Popen([sys.executable, '-m', 'throw_experiments', *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


# config/art.yaml's form (its budget, targets and report) on three cheap learners
SMALL_ART = """name: art
trials: 6
seed: 0
budget: 2500
r_star: -1.5979644
targets: [10, 1, 0.1]
configurations:
  cmaes: {label: "cmaes", algorithm: cmaes, params: {sigma: 100.0}}
  pg:    {label: "PG", algorithm: pg, params: {alpha: 0.4, baseline: mean}}
  em:    {label: "EM", algorithm: em, params: {lam: 7.0}}
"""


def test_a_sweep_interrupted_and_started_again_runs_only_the_missing_trials(tmp_path):
    """SIGINT (Ctrl-C) after some trials have ended: exit 130, the ended trials' files
    kept; the same command then reads them, runs the rest, and reports exactly what an
    uninterrupted run reports."""
    config = tmp_path / 'art.yaml'
    config.write_text(SMALL_ART)
    args = [str(config), '--jobs', '1', '--quiet']
    whole = cli(*args, '--out', str(tmp_path / 'whole'))
    assert whole.wait(timeout=600) == 0, whole.stderr.read()
    trials = tmp_path / 'cut' / 'art' / 'trials'
    cut = cli(*args, '--out', str(tmp_path / 'cut'), start_new_session=True)
    deadline = time.monotonic() + 300
    while len(list(trials.glob('*.json'))) < 3 and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(cut.pid, signal.SIGINT)
    assert cut.wait(timeout=60) == 130
    err = cut.stderr.read()
    assert 'interrupted' in err and 'Traceback' not in err
    written = len(list(trials.glob('*.json')))
    total = len(list((tmp_path / 'whole' / 'art' / 'trials').glob('*.json')))
    assert 3 <= written < total and not list(trials.glob('*.partial'))
    again = cli(*args, '--out', str(tmp_path / 'cut'))
    assert again.wait(timeout=600) == 0
    assert f'{written} of {total} trials read from' in again.stderr.read()
    for name in ('summary.md', 'summary.csv', 'traces.json', 'ecdf.png'):
        assert (tmp_path / 'cut' / 'art' / name).read_bytes() == \
            (tmp_path / 'whole' / 'art' / name).read_bytes(), name


@pytest.mark.parametrize('args, words', [
    (['--address', '127.0.0.1:6379'], 'add --backend ray'),
    (['--ray-dashboard'], 'add --backend ray'),
    (['--backend', 'ray', '--address', '127.0.0.1:6379', '--ray-dashboard'],
     'the dashboard its head was started with'),
])
def test_ray_options_without_the_ray_backend_are_refused(args, words):
    proc = cli('config/hw4.yaml', *args)
    assert proc.wait(timeout=60) == 2
    err = proc.stderr.read()
    assert words in err and 'Traceback' not in err
