"""A run folder (run_folder.py, record.py, figures.py): its record, one writer at a time, files
written by replace."""
import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from throw_learner.record import json_number
from throw_learner.run_folder import FolderTaken, LOCK_FILE, RunFolder, new_run_dir, replace_file, take_folder


def test_json_number():
    assert json_number(-np.inf) is None and json_number(np.nan) is None
    assert json_number(np.float64(-2.5)) == -2.5


def holder(path):
    """Another process that holds the run folder until it is killed."""
    code = ('import sys, time; from throw_learner.run_folder import RunFolder; '
            'f = RunFolder(sys.argv[1]); print("held", flush=True); time.sleep(600)')
    proc = subprocess.Popen([sys.executable, '-c', code, str(path)], stdout=subprocess.PIPE,
                            text=True)
    assert proc.stdout.readline().strip() == 'held'
    return proc


def test_a_folder_held_by_another_process_is_refused_naming_it_until_that_process_dies(
        tmp_path):
    proc = holder(tmp_path)
    try:
        with pytest.raises(FolderTaken) as err:
            RunFolder(tmp_path)
        assert str(tmp_path) in str(err.value) and f'pid {proc.pid}' in str(err.value)
    finally:
        proc.send_signal(signal.SIGKILL)  # a lock dies with its process, SIGKILL included
        proc.wait()
    RunFolder(tmp_path).release()


def test_a_taken_name_gets_the_next_free_variant_and_says_so(tmp_path):
    first, why = new_run_dir(tmp_path, 'dup')
    assert first.path == tmp_path / 'dup' and why == ''
    (first.path / 'result.json').write_text('{}')
    first.release()
    second, why = new_run_dir(tmp_path, 'dup')
    assert second.path == tmp_path / 'dup-2' and why == f'{tmp_path}/dup is taken, so this ' \
        f'run writes {tmp_path}/dup-2'
    # held, even though empty: a third run does not share it
    third, _ = new_run_dir(tmp_path, 'dup')
    assert third.path == tmp_path / 'dup-3'


def test_an_empty_folder_nobody_holds_is_free_so_a_demo_can_make_its_runs_folder_first(
        tmp_path):
    reserved = take_folder(tmp_path / 'demo_run')
    reserved.release()
    assert list((tmp_path / 'demo_run').iterdir()) == []  # no lock left behind
    folder, why = new_run_dir(tmp_path, 'demo_run')
    assert folder.path == tmp_path / 'demo_run' and why == ''
    (tmp_path / 'link').symlink_to(tmp_path / 'demo_run')
    assert take_folder(tmp_path / 'link') is None  # never through a link


def test_a_file_is_replaced_whole_never_written_through_a_link(tmp_path):
    outside = tmp_path / 'outside.json'
    outside.write_text('theirs')
    run = tmp_path / 'run'
    run.mkdir()
    (run / 'result.json').symlink_to(outside)
    replace_file(run / 'result.json', lambda f: f.write(b'ours'))
    assert outside.read_text() == 'theirs' and not (run / 'result.json').is_symlink()
    assert (run / 'result.json').read_text() == 'ours'
    assert oct((run / 'result.json').stat().st_mode & 0o777) == oct(0o666 & ~current_umask())

    def fails(f):
        f.write(b'half')
        raise OSError(28, 'No space left on device')

    with pytest.raises(OSError):
        replace_file(run / 'result.json', fails)
    assert (run / 'result.json').read_text() == 'ours' and sorted(os.listdir(run)) == \
        ['result.json']  # no .part left


def test_a_leftover_new_file_of_a_killed_writer_is_not_written_through(tmp_path):
    outside = tmp_path / 'outside.json'
    outside.write_text('theirs')
    run = tmp_path / 'run'
    run.mkdir()
    (run / '.result.json.part').symlink_to(outside)  # or a half-written file
    replace_file(run / 'result.json', lambda f: f.write(b'ours'))
    assert outside.read_text() == 'theirs' and (run / 'result.json').read_text() == 'ours'
    assert sorted(os.listdir(run)) == ['result.json']


def current_umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


FULL_DISK = '''
import json, resource, signal, sys
from pathlib import Path
from throw_learner.figures import run_files
from throw_learner.record import result_record
from throw_learner.run_folder import WriteError, write_files
from throw_learner.algorithms import make_algorithm, run
from throw_sim.model import BatchEvaluator
from throw_sim.interface import MODEL_PARAMS, PARAMS
from throw_system.model_view import VIEW
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (30 * 1024, 30 * 1024))
algo = make_algorithm('em', dim=10, max_iterations=3)
run(algo, BatchEvaluator())
model = {p.name: p.default for p in PARAMS if p.name in MODEL_PARAMS}  # as declared
record = result_record(algo, backend='test', model=model, wall_time=0.0,
                       final_policy_return=0.0)
try:
    write_files(Path(sys.argv[1]), run_files(record, algo.final_policy, VIEW))
except WriteError as exc:
    print(json.dumps({'error': str(exc), 'kept': exc.kept}))
'''


def test_a_full_disk_leaves_no_part_file_nor_empty_figure_and_says_what_was_kept(tmp_path):
    """A file-size limit makes every write of a file past 30 KB fail, as a full disk would:
    the throw figure (about 40 KB) cannot be written, the result and the curve can."""
    done = subprocess.run([sys.executable, '-c', FULL_DISK, str(tmp_path)], capture_output=True,
                          text=True, timeout=60)
    report = json.loads(done.stdout)
    assert report['kept'] == ['result.json', 'learning_curve.png'], report
    assert 'cannot write throw.png into' in report['error']
    assert sorted(os.listdir(tmp_path)) == ['learning_curve.png', 'result.json']
    assert json.loads((tmp_path / 'result.json').read_text())['iterations'] == 3


def test_the_holders_pid_is_in_the_lock_file(tmp_path):
    folder = RunFolder(tmp_path)
    try:
        assert (tmp_path / LOCK_FILE).read_text() == f'{os.getpid()}\n'
    finally:
        folder.release()


@pytest.mark.parametrize('kind', ['fifo', 'device', 'folder'])
def test_a_lock_file_that_is_not_a_regular_file_is_a_taken_folder_never_a_traceback(tmp_path,
                                                                                  kind):
    run = tmp_path / 'run'
    run.mkdir()
    lock = run / LOCK_FILE
    if kind == 'fifo':
        os.mkfifo(lock)
    elif kind == 'device':
        lock.symlink_to('/dev/null')  # a link is refused as the device would be
    else:
        lock.mkdir()
    with pytest.raises(FolderTaken, match='cannot lock the run folder'):
        RunFolder(run)
    folder, why = new_run_dir(tmp_path, 'run')  # a new run of that name takes the next one
    assert folder.path == tmp_path / 'run-2' and 'is taken' in why
    folder.release()


def test_a_folder_let_go_keeps_no_lock_file_and_can_be_taken_again(tmp_path):
    folder = RunFolder(tmp_path)
    folder.release()
    assert not (tmp_path / LOCK_FILE).exists()
    again = RunFolder(tmp_path)
    assert (tmp_path / LOCK_FILE).read_text() == f'{os.getpid()}\n'
    again.release()
