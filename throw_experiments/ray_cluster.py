"""A sweep's trials as Ray tasks: on the cluster at an address (this process then runs on
one of its nodes, as Ray's drivers do), or on one started for the sweep and stopped after.

Each trial is one task that Ray runs again on another node when the node running it is
lost (`RETRIES`); a trial's result is a function of its inputs only, so where it ran does
not change it. Every worker checks that it runs this process's code (sweep.code_fingerprint)
before it runs a trial. Ray's dashboard and usage reporting are off unless asked.
"""
from __future__ import annotations

import logging
import os
import socket
import time

from msg_utils.process_setup import THREAD_VARIABLES
from throw_experiments.sweep import Backend, SweepError, code_fingerprint

# A node lost mid-trial: the trial runs again elsewhere, this many times at the most.
RETRIES = 4
# How long an address may take to accept a connection, and Ray to answer through it.
CONNECT_TIMEOUT_S = 5.0
REQUEST_TIMEOUT_S = 30
# A cluster without a CPU this long, with trials waiting, ends the sweep (its written
# trials kept) instead of waiting for nodes that may never come.
NO_CPU_TIMEOUT_S = 120.0
POLL_S = 2.0
INSTALL_HINT = 'the Ray backend needs Ray: run `make ray` (the pinned Ray, in .venv)'


def import_ray():
    try:
        import ray
    except ImportError:
        raise SweepError(INSTALL_HINT) from None
    return ray


def reachable(address: str) -> None:
    """A clear error, within CONNECT_TIMEOUT_S, for an address nothing listens at (Ray
    itself retries for minutes)."""
    host, _, port = address.rpartition(':')
    if not host or not port.isdigit():
        raise SweepError(f'--address {address!r}: expected HOST:PORT, the head node\'s GCS '
                         'address that `ray start --head` prints')
    try:
        socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise SweepError(f'--address {address}: no Ray head answers there '
                         f'({exc.strerror or exc})') from None


def connect(backend: Backend):
    """ray, initialised for the sweep."""
    ray = import_ray()
    os.environ.setdefault('RAY_USAGE_STATS_ENABLED', '0')
    os.environ.setdefault('RAY_gcs_server_request_timeout_seconds', str(REQUEST_TIMEOUT_S))
    options = dict(logging_level=logging.WARNING, log_to_driver=False,
                   runtime_env={'env_vars': {v: os.environ[v] for v in THREAD_VARIABLES}})
    try:
        if backend.address:
            reachable(backend.address)
            ray.init(address=backend.address, **options)
        else:
            ray.init(num_cpus=backend.jobs, include_dashboard=backend.dashboard, **options)
    except (ConnectionError, RuntimeError, ValueError, SystemExit) as exc:
        what = f'join the cluster at {backend.address}' if backend.address else \
            'start a local cluster'
        raise SweepError(f'Ray: cannot {what}: {first_line(exc)}') from None
    return ray


def first_line(exc: BaseException, last: bool = False) -> str:
    lines = str(exc).strip().splitlines()
    return (lines[-1 if last else 0] if lines else '') or type(exc).__name__


def _trial(code: str, fn, args, threads):
    """One trial on a Ray worker, after checking that the worker runs the driver's code."""
    here = code_fingerprint()
    if here != code:
        raise SweepError(f'node {socket.gethostname()} runs other code ({here}, the sweep\'s '
                         f'is {code}): start every node from the same checkout after '
                         '`source env.sh`')
    return fn(*args, threads)


def run(fn, work: list[tuple[int, tuple]], backend: Backend, threads, finished) -> None:
    """Each (index, args) of work as the task fn(*args, threads); finished(index, result)
    as each ends, in the order they end."""
    ray = connect(backend)
    try:
        remote = ray.remote(num_cpus=1, max_retries=RETRIES, retry_exceptions=False)(_trial)
        code = code_fingerprint()
        pending = {remote.remote(code, fn, args, threads): i for i, args in work}
        without_cpus = None
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1, timeout=POLL_S)
            for ref in done:
                finished(pending.pop(ref), result_of(ray, ref))
            if done or ray.cluster_resources().get('CPU', 0) > 0:
                without_cpus = None
                continue
            without_cpus = without_cpus or time.monotonic()
            if time.monotonic() - without_cpus > NO_CPU_TIMEOUT_S:
                raise SweepError(f'the Ray cluster has had no CPU for {NO_CPU_TIMEOUT_S:.0f} s '
                                 f'with {len(pending)} trial(s) waiting: start its nodes '
                                 'again, then the sweep (the trials written are kept)')
    finally:
        ray.shutdown()


def result_of(ray, ref):
    """A task's result, or the SweepError its failure means (the cause's own words)."""
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as exc:
        cause = exc.cause if isinstance(getattr(exc, 'cause', None), Exception) else exc
        if isinstance(cause, SweepError):
            raise SweepError(str(cause)) from None
        raise SweepError(f'a trial failed on the Ray cluster: {type(cause).__name__}: '
                         f'{first_line(cause, last=True)}') from None
    except ray.exceptions.RayError as exc:
        raise SweepError(f'Ray lost a trial after {RETRIES} retries: {type(exc).__name__}: '
                         f'{first_line(exc)}') from None
