"""A learning run's folder: result.json, the learning curve and the 5-panel throw, written
by one learner at a time.

A learner holds its run folder with an exclusive lock on a file in it (flock, which
the kernel releases when the process ends, SIGKILL included), so a second learner
(a resume of the same folder, a second server) is refused at once. Every file is
written beside its final name and renamed over it: a reader never sees half a file,
and a link planted at a file's name is replaced, never written through.
"""
from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import stat
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from msg_utils.params import plain_name_problem
from throw_learner.algorithms import EpisodicSearch
from throw_sim.engines import engine_for
from throw_sim.model import OPTIMUM, ThrowConfig
from throw_sim.render import five_panel_figure, pyplot

RESULT_FILE = 'result.json'
CURVE_FILE = 'learning_curve.png'
THROW_FILE = 'throw.png'
LOCK_FILE = '.writer.lock'


class FolderTaken(ValueError):
    """Another learner holds the run folder."""


class WriteError(OSError):
    """Some files of a run folder could not be written; `kept` names those that were."""

    def __init__(self, text: str, kept: list[str]):
        super().__init__(text)
        self.kept = kept


class RunFolder:
    """A run folder that this process alone writes, for as long as it holds it.

    The lock file is there only while a learner holds the folder: release() removes
    it before letting go. A learner that opened it just before is told by the inode
    check that it locked a file no longer there, and tries again."""

    def __init__(self, path: Path):
        self.path = Path(path)
        lock = self.path / LOCK_FILE
        for _ in range(10):
            fd = self._open(lock)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 32, 0).decode(errors='replace').strip() or 'unknown'
                os.close(fd)
                raise FolderTaken(f'{self.path} is being written by another learner (pid '
                                  f'{holder}); one learner writes a run folder at a time') from None
            try:
                same = os.fstat(fd).st_ino == os.lstat(lock).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # removed by the learner that let go meanwhile
        else:
            raise FolderTaken(f'cannot lock the run folder {self.path}: its lock file keeps '
                              'changing')
        os.ftruncate(fd, 0)
        os.pwrite(fd, f'{os.getpid()}\n'.encode(), 0)
        self.fd = fd

    def _open(self, lock: Path) -> int:
        """The lock file, made if need be: a regular file (without blocking: a FIFO
        planted at its name would block the open, and a device is no file to lock)."""
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK
                         | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise FolderTaken(f'cannot lock the run folder {self.path}: {exc.strerror}') from None
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise FolderTaken(f'cannot lock the run folder {self.path}: its {LOCK_FILE} is not '
                              'a regular file')
        return fd

    def release(self) -> None:
        if self.fd is not None:
            with contextlib.suppress(OSError):
                os.unlink(self.path / LOCK_FILE)
            os.close(self.fd)  # and with it the lock
            self.fd = None

    def is_empty(self) -> bool:
        return all(p.name == LOCK_FILE for p in self.path.iterdir())


def replace_file(path: Path, write) -> None:
    """write(file) into a new file beside path, then rename it over path; on failure the
    new file is removed and path is as it was.

    The new file has one name (.<name>.part), which is safe since one writer holds a
    run folder (RunFolder): a leftover of a killed writer is removed first. Made with
    O_EXCL, it is never an existing file or link; this costs a checkpoint half of what
    tempfile.mkstemp and a chmod did (0.16 against 0.31 ms here)."""
    part = path.parent / f'.{path.name}.part'
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC
    try:
        fd = os.open(part, flags, 0o666)  # the umask applies, as for open()
    except FileExistsError:
        os.unlink(part)
        fd = os.open(part, flags, 0o666)
    try:
        with os.fdopen(fd, 'wb') as f:
            write(f)
        os.replace(part, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(part)
        raise


def json_number(x):
    """JSON has no inf or NaN: those become null (the run's status says why)."""
    x = float(x)
    return x if math.isfinite(x) else None


def json_array(a):
    a = np.asarray(a, dtype=float)
    if a.ndim == 0:
        return json_number(a)
    return [json_array(v) for v in a]


def take_folder(path: Path) -> RunFolder | None:
    """path as a new run folder, held; None if it is taken. A folder is taken when it
    holds anything, or another learner holds it; an empty one nobody holds is not (the
    demo makes its run's folder before the learner starts)."""
    try:
        path.mkdir()
    except FileExistsError:
        if path.is_symlink() or not path.is_dir():
            return None
    try:
        folder = RunFolder(path)
    except FolderTaken:
        return None
    if not folder.is_empty():
        folder.release()
        return None
    return folder


def discard_if_empty(path: Path) -> None:
    """Remove a run folder that holds nothing and that nobody holds (a reserved folder
    whose run never started)."""
    folder = take_folder(path) if path.is_dir() else None
    if folder is not None:
        with contextlib.suppress(OSError):
            (path / LOCK_FILE).unlink()
            path.rmdir()
        folder.release()


def new_run_dir(output_dir, run_name: str) -> tuple[RunFolder, str]:
    """(a new run folder output_dir/run_name, held; '' or why it has another name).

    The name is one plain path component, so nothing lands outside output_dir. A name
    that is taken gets a numeric suffix. mkdir and the lock are the tests of "taken",
    so two runs racing for a name never share a folder.
    """
    problem = plain_name_problem(run_name)
    if problem:
        raise ValueError(f'run name {problem}')
    parent = Path(output_dir)
    parent.mkdir(parents=True, exist_ok=True)
    for n in range(1, 10_000):
        path = parent / numbered(run_name, n)
        folder = take_folder(path)
        if folder is not None:
            return folder, '' if n == 1 else f'{parent / run_name} is taken, so this run writes {path}'
    raise FileExistsError(f'{parent / run_name}: every numbered variant is taken')


def numbered(run_name: str, n: int) -> str:
    """The n-th name a run of run_name may take: run_name, then run_name-2, -3, ..."""
    return run_name if n == 1 else f'{run_name}-{n}'


def default_run_name(algorithm: str, seed: int) -> str:
    """<algorithm>_seed<seed>_<date-time>-<tag>: the tag keeps two runs started in the
    same second apart."""
    return f'{algorithm}_seed{seed}_{time.strftime("%Y%m%d-%H%M%S")}-{os.urandom(2).hex()}'


def status_of(stop: dict, interrupted: str = '') -> str:
    if interrupted:
        return 'interrupted'
    for key in ('diverged', 'tolerance', 'max_iterations'):
        if key in stop:
            return {'tolerance': 'converged'}.get(key, key)
    return 'running'


def result_record(algo: EpisodicSearch, *, backend: str, model: ThrowConfig | None,
                  wall_time: float,
                  final_policy_return: float, interrupted: str = '', extra=None) -> dict:
    stop = algo.stop()
    record = {
        'algorithm': algo.name,
        'params': algo.params(),
        'seed': algo.seed,
        'backend': backend,
        'status': status_of(stop, interrupted),
        'stop_reasons': {k: str(v) for k, v in stop.items()},
        'converged': algo.converged,
        'iterations': len(algo.history),
        'evaluations': algo.evaluations,
        'mean_returns': [json_number(h.mean_return) for h in algo.history],
        'min_returns': [json_number(h.min_return) for h in algo.history],
        'max_returns': [json_number(h.max_return) for h in algo.history],
        'final_mean_return': json_number(algo.history[-1].mean_return) if algo.history else None,
        'final_mean': json_array(algo.final_policy),
        'final_cov': json_array(algo.cov),
        'final_std': json_array(algo.std),
        'final_policy_return': json_number(final_policy_return),
        'wall_time_s': wall_time,
        'model': asdict(model) if model is not None else None,
        'libraries': algo.provenance(),
    }
    if interrupted:
        record['interrupted'] = interrupted
    if extra:
        record.update(extra)
    return record


def learning_curve_figure(mean_returns, path, title: str = '',
                          optimum: float | None = None) -> list[str]:
    """-R̄ per iteration on a log axis, with the model's best return where it is known;
    non-finite points (overflow) are left out. Returns the legend's entries."""
    from matplotlib.ticker import MaxNLocator

    r = np.asarray([np.nan if v is None else v for v in mean_returns], dtype=float)
    it = np.arange(1, r.size + 1)
    ok = np.isfinite(r) & (r < 0)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.plot(it[ok], -r[ok], '-o', ms=3, label='−R̄ of each iteration')
    if optimum is not None and optimum < 0:
        ax.axhline(-optimum, color='tab:green', ls='--', lw=1,
                   label=f'the best reachable, −R* = {-optimum:.4g}')
    legend = ax.legend(fontsize=8)
    ax.set_yscale('log')
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel('iteration')
    ax.set_ylabel('−R̄ (average return, negated)')
    ax.grid(alpha=0.3, which='both')
    if not ok.all():
        ax.text(0.02, 0.02, f'{int((~ok).sum())} iteration(s) not finite (overflow), not drawn',
                transform=ax.transAxes, fontsize=8, color='tab:red')
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    try:
        fig.savefig(path, dpi=90, format='png')
    finally:
        plt.close(fig)
    return [t.get_text() for t in legend.get_texts()]


def optimum_of(model: ThrowConfig | None) -> float | None:
    """The best reachable return of a model, where it is known (the default model's)."""
    return OPTIMUM if model == ThrowConfig() else None


def engine_or_none(model: ThrowConfig | None):
    """The engine that draws a run's throw here: None without a throw model, or where
    its model file is not on this machine (a simulator on another host)."""
    if model is None:
        return None
    try:
        return engine_for(model, threads=1)
    except ValueError:
        return None


def write_run(run_dir: Path, record: dict, mean_policy, model: ThrowConfig | None) -> list[str]:
    """Write the files of a run into run_dir, result.json first, and return their names:
    the throw figure only where the server has a throw model this machine can run.
    WriteError says which
    file could not be written and which were."""
    label = f'{record["algorithm"]} (seed {record["seed"]}), {record["status"]}'
    theta = np.asarray(mean_policy, dtype=float)
    files = [(RESULT_FILE, lambda f: f.write((json.dumps(record, indent=2) + '\n').encode())),
             (CURVE_FILE, lambda f: learning_curve_figure(record['mean_returns'], f, label,
                                                         optimum_of(model)))]
    engine = engine_or_none(model)
    if engine is not None and np.all(np.isfinite(theta)):
        def throw(f):
            rollout = engine.rollout(theta)
            five_panel_figure(rollout.elbow, rollout.hand, rollout.ball, model.target, f,
                              f'final policy: R = {rollout.reward:.4g}  ({label})')
        files.append((THROW_FILE, throw))
    written = []
    for name, write in files:
        try:
            replace_file(run_dir / name, write)
        except OSError as exc:
            raise WriteError(f'cannot write {name} into {run_dir}: {exc.strerror or exc}',
                             written) from None
        written.append(name)
    return written
