"""Running a sweep's trials: each trial a function of its task alone, run in this process,
on worker processes of this machine, or as a task on a Ray cluster (ray_cluster), with
one file a trial so that a sweep started again skips the trials it has.

A trial's file is named by a hash of what the trial is a function of: its task's inputs
(`Trial.identity`) and the code computing it (`code_fingerprint`). A file whose inputs or
code differ from the trial's is not used, and one that cannot be read is run again with
a line saying so, so a changed config or checkout never reuses a stale result.
"""
from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import json
import os
import sys
from collections import Counter
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Protocol

# Worker processes per core at the most: the trials are CPU-bound, so more only cost
# memory (a worker is a Python with numpy, scipy and cma loaded).
WORKERS_PER_CORE = 4
# The packages whose code a trial runs; with the numeric libraries' versions, what a
# trial's file must have been computed by to be reused.
PACKAGES = ('msg_utils', 'throw_protocols', 'throw_contract', 'throw_sim', 'throw_learner',
            'throw_experiments')
LIBRARIES = ('numpy', 'scipy', 'cma', 'mujoco')
# One progress bar for each configuration up to this many, the whole sweep's bar alone past it.
MAX_BARS = 12


class SweepError(Exception):
    """A sweep that cannot go on; the trials written so far are kept."""


@dataclass(frozen=True)
class Trial:
    group: str     # the configuration it counts under in the progress bars
    identity: str  # its inputs, spelled out: what its result is a function of
    args: tuple    # what the sweep's function takes, with the rollout threads after it


class Codec(Protocol):
    """How a result is written to its trial's file (JSON) and read back, bit for bit."""

    def encode(self, result) -> Any: ...

    def decode(self, data) -> Any: ...


class AsJson:
    """A result that is JSON already (a grid trial's dict)."""

    @staticmethod
    def encode(result):
        return result

    @staticmethod
    def decode(data):
        return data


@dataclass(frozen=True)
class Backend:
    """Where a sweep's trials run: `jobs` worker processes of this machine, or Ray's
    (a cluster at `address`, or one started for the sweep on `jobs` CPUs when None)."""
    jobs: int = 1
    ray: bool = False
    address: str | None = None
    dashboard: bool = False

    @property
    def name(self) -> str:
        return 'ray' if self.ray else 'in-process'


def worker_count(jobs: int, tasks: int) -> int:
    """The worker processes for `tasks` trials asked to run on `jobs`: never more than
    the trials, nor than WORKERS_PER_CORE per core."""
    return max(1, min(jobs, tasks, WORKERS_PER_CORE * (os.cpu_count() or 1)))


def rollout_threads(backend: Backend, tasks: int) -> int | None:
    """The threads each trial rolls out on: one where trials run side by side (they share
    the cores), one per core (None) for a single worker of this machine."""
    return 1 if backend.ray or worker_count(backend.jobs, tasks) > 1 else None


@functools.cache
def code_fingerprint() -> str:
    """A hash of this install's files of PACKAGES (sources, and the models they ship)
    and LIBRARIES' versions."""
    digest = hashlib.sha256()
    for package in PACKAGES:
        root = Path(sys.modules[package].__file__ if package in sys.modules
                    else __import__(package).__file__).parent
        for path in sorted(p for p in root.rglob('*') if p.is_file()
                           and '__pycache__' not in p.parts and p.suffix != '.pyc'):
            digest.update(f'{package}/{path.relative_to(root)}\0'.encode())
            digest.update(path.read_bytes())
    for library in LIBRARIES:
        try:
            digest.update(f'{library}={importlib.metadata.version(library)}\0'.encode())
        except importlib.metadata.PackageNotFoundError:
            digest.update(f'{library}=none\0'.encode())
    return digest.hexdigest()[:16]


@functools.cache
def model_of_arm(arm: str) -> str:
    """The fingerprint of the model a robot description builds ('' for none), for the
    identity of a trial on it: a model file changed under the same description is then
    not read from an old trial's file."""
    if not arm:
        return ''
    from throw_sim.engines import engine_for
    from throw_sim.interface import robot_config

    return engine_for(robot_config(arm), 1).fingerprint


class TrialStore:
    """One JSON file a trial in `folder`: written as each trial ends, read before any runs."""

    def __init__(self, folder: Path, codec: Codec):
        self.folder, self.codec, self.code = Path(folder), codec, code_fingerprint()

    def path(self, trial: Trial) -> Path:
        name = hashlib.sha256(f'{self.code}\0{trial.identity}'.encode()).hexdigest()[:24]
        return self.folder / f'{name}.json'

    def load(self, trial: Trial):
        """The trial's result from its file, or None (no file, or one for other inputs)."""
        path = self.path(trial)
        if not path.exists():
            return None
        try:
            data = json.loads(path.read_text())
            if data.get('identity') != trial.identity or data.get('code') != self.code:
                return None
            return self.codec.decode(data['result'])
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            print(f'throw_experiments: {path}: unreadable ({type(exc).__name__}: {exc}); '
                  'running that trial again', file=sys.stderr)
            return None

    def save(self, trial: Trial, result) -> None:
        """Written whole or not at all: a sweep killed mid-write leaves no half file."""
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.path(trial)
        partial = path.with_suffix('.partial')
        partial.write_text(json.dumps({'identity': trial.identity, 'code': self.code,
                                       'result': self.codec.encode(result)}))
        os.replace(partial, path)


class Progress:
    """The sweep's bar (trials done of all) and, below it, one bar a configuration."""

    def __init__(self, trials: list[Trial], desc: str, unit: str, enabled: bool):
        from tqdm import tqdm

        groups = Counter(t.group for t in trials)
        kw = dict(disable=not enabled, file=sys.stderr, dynamic_ncols=True)
        self.total = tqdm(total=len(trials), desc=desc, unit=unit, position=0, **kw)
        self.bars = {} if len(groups) > MAX_BARS else {
            group: tqdm(total=n, desc=f'  {group}', unit=unit, position=i + 1, leave=False, **kw)
            for i, (group, n) in enumerate(groups.items())}

    def done(self, trial: Trial) -> None:
        if trial.group in self.bars:
            self.bars[trial.group].update()
        self.total.update()

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()
        self.total.close()


def run_trials(fn: Callable, trials: list[Trial], backend: Backend, desc: str,
               unit: str = 'trial', progress: bool = False, store: TrialStore | None = None,
               fresh: bool = False) -> list:
    """[fn(*trial.args, threads) for trial in trials], in order: those with a file in
    `store` read from it (unless `fresh`), the others run on `backend` and each written
    to `store` as it ends."""
    results: list = [None] * len(trials)
    todo = []
    for i, trial in enumerate(trials):
        results[i] = None if fresh or store is None else store.load(trial)
        if results[i] is None:
            todo.append(i)
    if store is not None and len(todo) < len(trials):
        print(f'throw_experiments: {len(trials) - len(todo)} of {len(trials)} trials read '
              f'from {store.folder}/ (--fresh runs them again)', file=sys.stderr)
    bar = Progress(trials, desc, unit, progress)
    waiting = set(todo)
    for i, trial in enumerate(trials):
        if i not in waiting:
            bar.done(trial)
    threads = rollout_threads(backend, len(todo))

    def finished(i, result):
        results[i] = result
        if store is not None:
            store.save(trials[i], result)
        bar.done(trials[i])

    try:
        if todo and backend.ray:
            from throw_experiments import ray_cluster

            ray_cluster.run(fn, [(i, trials[i].args) for i in todo], backend, threads, finished)
        elif todo:
            run_here(fn, [(i, trials[i].args) for i in todo],
                     worker_count(backend.jobs, len(todo)), threads, finished)
    finally:
        bar.close()
    return results


def run_here(fn, work: list[tuple[int, tuple]], workers: int, threads, finished) -> None:
    """Each (index, args) of work as fn(*args, threads), on `workers` processes of this
    machine (fn then a module's function) or in this one; finished(index, result) as
    each ends."""
    if workers <= 1:
        for i, args in work:
            finished(i, fn(*args, threads))
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        running = {pool.submit(fn, *args, threads): i for i, args in work}
        while running:
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                finished(running.pop(future), future.result())
