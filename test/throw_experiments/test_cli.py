"""The throw_experiments command (throw_experiments/cli.py): outputs, determinism, the seeds
sweep, bad input."""
import csv
import json
import os
import subprocess
import sys

from throw_experiments.grid import run_grid
from throw_experiments.grid_config import load_grid
from support import ROOT, SMALL_BENCHMARK, TINY, write_config


def experiments(*args, timeout=300):
    return subprocess.run([sys.executable, '-m', 'throw_experiments', *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


def test_bad_config_files_exit_2_with_one_line(tmp_path):
    for path, words in ((tmp_path / 'missing.yaml', 'cannot read'),
                        (write_config(tmp_path, 'name: [unclosed', 'broken.yaml'), 'not valid YAML'),
                        (write_config(tmp_path, '- a list', 'list.yaml'), 'mapping at the top')):
        done = experiments(str(path), '--quiet')
        assert done.returncode == 2
        assert done.stderr.count('\n') == 1 and words in done.stderr, done.stderr


def test_a_grid_writes_figures_tables_and_throws(tmp_path):
    done = experiments(str(write_config(tmp_path, TINY)), '--out', str(tmp_path / 'out'), '--jobs', '2')
    assert done.returncode == 0, done.stderr
    out = tmp_path / 'out' / 'tiny'
    for name in ('f.png', 'f.csv', 'summary.md', 'summary.csv', 'runs.json', 'throw_em.png',
                 'throw_more.png'):
        assert (out / name).stat().st_size > 0, name
    rows = {r['configuration']: r for r in csv.DictReader(open(out / 'summary.csv'))}
    assert set(rows) == set(TINY['configurations'])
    assert int(rows['more']['trials']) == 3 and float(rows['more']['evaluations']) == 150
    runs = json.loads((out / 'runs.json').read_text())
    assert len(runs) == 12 and not any(r['status'] == 'crashed' for r in runs)
    assert {r['engine'] for r in runs} == {'hw4'}
    assert 'engine hw4, backend in-process' in (out / 'summary.md').read_text()
    with open(out / 'f.csv') as f:
        header = next(csv.reader(f))
    assert header[:5] == ['iteration', 'em_mean', 'em_ci95_low', 'em_ci95_high', 'em_trials']
    assert 'nan' not in (out / 'f.csv').read_text().lower()
    assert '## Checks' in (out / 'summary.md').read_text()


def test_grid_results_do_not_depend_on_the_number_of_workers(tmp_path):
    grid = load_grid(write_config(tmp_path, TINY))
    one = run_grid(grid, jobs=1, progress=False)
    two = run_grid(grid, jobs=2, progress=False)
    strip = [[(r['configuration'], r['seed'], r['returns'], r['final_mean']) for r in rs]
             for rs in (one, two)]
    assert strip[0] == strip[1]


def test_seed_sweep_runs_every_configuration_without_crashing(tmp_path):
    done = experiments(str(ROOT / 'config' / 'hw4.yaml'), '--sweep', '4', '--max-iterations', '8',
                       '--out', str(tmp_path), '--quiet')
    assert done.returncode == 0, done.stderr
    runs = json.loads((tmp_path / 'hw4_sweep4' / 'runs.json').read_text())
    assert len(runs) == 4 * 12
    assert [r for r in runs if r['status'] == 'crashed'] == []
    assert 'PASS: crashed runs: 0' in done.stdout


def test_ros_backend_without_a_simulator_fails_clearly(tmp_path):
    done = experiments(str(write_config(tmp_path, TINY)), '--backend', 'ros', '--service',
                       '/nobody/evaluate', '--service-timeout', '1', '--quiet',
                       '--out', str(tmp_path))
    assert done.returncode == 2
    assert '/nobody/evaluate did not appear' in done.stderr and 'Traceback' not in done.stderr


def test_a_file_that_is_not_utf8_and_an_unwritable_out_exit_2_at_once(tmp_path):
    latin = tmp_path / 'latin.yaml'
    latin.write_bytes('name: caf\xe9\n'.encode('latin-1'))
    done = experiments(str(latin), '--quiet')
    assert done.returncode == 2 and 'not UTF-8' in done.stderr and done.stderr.count('\n') == 1
    a_file = tmp_path / 'file'
    a_file.write_text('')
    done = experiments(str(write_config(tmp_path, TINY)), '--quiet', '--out', str(a_file))
    assert done.returncode == 2 and '--out: cannot write into' in done.stderr, done.stderr
    assert 'Traceback' not in done.stderr and not (tmp_path / 'file' / 'tiny').exists()


def test_grid_only_options_are_refused_for_a_benchmark_and_trials_apply(tmp_path, capsys):
    from throw_experiments.cli import main

    config = str(write_config(tmp_path, SMALL_BENCHMARK))
    for extra in (['--backend', 'ros'], ['--sweep', '3'], ['--max-iterations', '5']):
        assert main([config, '--out', str(tmp_path / 'out'), *extra]) == 2
        err = capsys.readouterr().err
        assert 'is a benchmark config' in err and extra[0] in err and err.count('\n') == 1
    assert not (tmp_path / 'out').exists()
    assert main([config, '--out', str(tmp_path / 'out'), '--jobs', '1', '--trials', '1']) == 0
    assert '(seeds 3–3)' in (tmp_path / 'out' / 'small' / 'summary.md').read_text()


def test_jobs_are_capped_by_the_trials_and_an_absurd_number_is_refused(tmp_path, capsys):
    from throw_experiments.cli import main
    from throw_experiments.sweep import WORKERS_PER_CORE, worker_count

    assert worker_count(100, 2) == 2 and worker_count(1, 50) == 1
    assert worker_count(10 ** 6, 10 ** 6) == WORKERS_PER_CORE * (os.cpu_count() or 1)
    data = {**TINY, 'trials': 2, 'max_iterations': 2}
    assert main([str(write_config(tmp_path, data)), '--out', str(tmp_path / 'o'), '--jobs', '100',
                 '--quiet']) == 0
    assert f'--jobs 100: running {worker_count(100, 8)} worker process(es) for 8 trial(s)' in \
        capsys.readouterr().err
    assert main([str(write_config(tmp_path, data)), '--jobs', '10000']) == 2
    assert '--jobs must be 1 to 1024, got 10000' in capsys.readouterr().err


def test_a_local_ray_cluster_gets_the_cpus_worker_processes_would_and_a_cluster_its_own(capsys):
    from argparse import Namespace

    from throw_experiments.cli import backend_of
    from throw_experiments.sweep import worker_count

    asked = Namespace(backend='ray', jobs=500, address=None, ray_dashboard=False)
    assert backend_of(asked, 8).jobs == worker_count(500, 8) < 500
    assert '--jobs 500: running' in capsys.readouterr().err
    there = Namespace(backend='ray', jobs=500, address='198.18.0.1:6379', ray_dashboard=False)
    assert backend_of(there, 8).jobs == 500 and capsys.readouterr().err == ''


def test_a_benchmark_shows_its_progress_as_a_grid_does(tmp_path):
    done = experiments(str(write_config(tmp_path, SMALL_BENCHMARK)), '--out', str(tmp_path),
                       '--jobs', '1')
    assert done.returncode == 0, done.stderr
    assert 'small (aRT)' in done.stderr and '6/6' in done.stderr, done.stderr
