"""`make bench`'s figures of one simulator serving several clients: a contextual batch
(each row at its own target) against a plain batch of the same size, and a probe
answered while another client's large MuJoCo batch is computed."""
from __future__ import annotations

import statistics
import threading
import time
from subprocess import DEVNULL

import numpy as np

from bench.common import median_time, report
from bench.robots import evaluate_client
from throw_contract.evaluate import probe
from throw_system.processes import NodeProcess


def bench_contexts(quick):
    """A batch of 400 with each row's target, against the same batch without, through
    one hw4 simulator's service (the round trip counted: what a learner waits)."""
    rng = np.random.default_rng(3)
    rows = 400
    thetas = rng.normal(0, 300, (rows, 10))
    targets = rng.uniform([0.5, -0.5], [3.5, 2.5], (rows, 2))
    repeats = 30 if quick else 100
    with NodeProcess('throw_sim', {'introspection': 'none'}, stdout=DEVNULL, stderr=DEVNULL), \
            evaluate_client('/throw_sim/evaluate', 30.0) as client:
        client.evaluate(thetas, contexts=targets)
        plain, contextual = [], []
        for _ in range(repeats):  # alternated: the machine's moods fall on both alike
            plain.append(median_time(lambda: client.evaluate(thetas), 1))
            contextual.append(median_time(lambda: client.evaluate(thetas, contexts=targets), 1))
    report(f'a contextual batch of {rows} (hw4, through the service)',
           statistics.median(contextual) * 1e3, 'ms', 'the same batch without contexts',
           statistics.median(plain) * 1e3, target=1.1 * statistics.median(plain) * 1e3,
           higher_is_better=False)


def bench_probe_under_load(quick):
    """Probes of one client while another's MuJoCo batch of 10,000 rows is computed,
    against probes of an idle simulator."""
    rows = 10_000
    big = np.random.default_rng(4).normal(0, 60, (rows, 10))
    probes = 20 if quick else 50
    with NodeProcess('throw_sim', {'engine': 'mujoco', 'introspection': 'none'},
                     stdout=DEVNULL, stderr=DEVNULL), \
            evaluate_client('/throw_sim/evaluate', 600.0, 'bench_loader') as loader, \
            evaluate_client('/throw_sim/evaluate', 30.0, 'bench_prober') as prober:
        idle = [median_time(lambda: prober.call_request(probe()), 1) for _ in range(probes)]
        done = threading.Event()
        worker = threading.Thread(target=lambda: (loader.evaluate(big), done.set()))
        worker.start()
        time.sleep(0.5)  # the batch is being computed
        busy = []
        while not done.is_set() and len(busy) < probes:
            busy.append(median_time(lambda: prober.call_request(probe()), 1))
            time.sleep(0.05)
        worker.join()
    report(f'a probe while another client\'s MuJoCo batch of {rows:,} runs ({len(busy)} probes)',
           statistics.median(busy) * 1e3, 'ms', 'a probe of an idle simulator',
           statistics.median(idle) * 1e3, target=10.0, higher_is_better=False)

