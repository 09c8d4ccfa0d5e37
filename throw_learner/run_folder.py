"""A learning run's folder, written by one learner at a time: the lock, files written
whole, names that stay in their folder.

A learner holds its run folder with an exclusive lock on a file in it (flock, which
the kernel releases when the process ends, SIGKILL included), so a second learner
(a resume of the same folder, a second server) is refused at once. Every file is
written beside its final name and renamed over it: a reader never sees half a file,
and a link planted at a file's name is replaced, never written through.
"""
from __future__ import annotations

import contextlib
import fcntl
import os
import stat
import time
from pathlib import Path

from msg_utils.params import plain_name_problem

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


def write_files(run_dir: Path, files) -> list[str]:
    """Write each (name, write(file)) of `files` into run_dir, in order, each replacing
    its name whole; the names written. WriteError says which file could not be written
    and which were."""
    written = []
    for name, write in files:
        try:
            replace_file(run_dir / name, write)
        except OSError as exc:
            raise WriteError(f'cannot write {name} into {run_dir}: {exc.strerror or exc}',
                             written) from None
        written.append(name)
    return written


def folder_in(output_dir: str, name: str, what: str) -> Path:
    """output_dir/name, which must be a run folder inside output_dir (name is a plain
    name, checked by its ParamSpec; a symbolic link out of output_dir is refused too);
    ValueError naming `what` (the parameter that named it) if not."""
    parent = Path(output_dir).resolve()
    path = parent / name
    if not path.is_dir():
        raise ValueError(f'{what}: there is no run folder {name!r} in {output_dir}')
    if path.resolve().parent != parent:
        raise ValueError(f'{what}: {path} leads out of {output_dir}')
    return path


# A result.json is a few hundred kilobytes at most (one row per iteration).
MAX_RESULT_BYTES = 64 * 2 ** 20


def read_small_file(path: Path, what: str, limit: int = MAX_RESULT_BYTES) -> str:
    """The text of a regular file of at most `limit` bytes (ValueError naming what is
    wrong): read up to the limit and no further, so a device or a huge file is refused."""
    path = Path(path)
    if path.is_symlink() or not path.is_file():
        raise ValueError(f'{path}: no such {what} (not a regular file)')
    try:
        with open(path, 'rb') as f:
            data = f.read(limit + 1)
        if len(data) > limit:
            raise ValueError(f'{path} is over {limit >> 20} MiB: not a {what}')
        return data.decode()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f'{path} cannot be read as a {what}: {exc}') from None


def read_record(path: Path) -> dict:
    """A run's result.json as a mapping (ValueError naming the problem)."""
    import json

    path = Path(path)
    if path.is_symlink() or not path.is_file():
        raise ValueError(f'{path.parent} has no {RESULT_FILE}: a run that has not ended')
    try:
        record = json.loads(read_small_file(path, 'result file'))
    except json.JSONDecodeError as exc:
        raise ValueError(f'{path} cannot be read as JSON: {exc}') from None
    if not isinstance(record, dict):
        raise ValueError(f'{path} is not a result record (a JSON mapping)')
    return record
