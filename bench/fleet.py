"""`make bench`'s figures of many simulators: the fan-out's throughput, the learning
loop against its floor over K simulators, and a fleet of 8 hosts behind a discovery
server."""
from __future__ import annotations

import math
import statistics
import tempfile
from contextlib import contextmanager
from subprocess import DEVNULL

import numpy as np

from bench.common import ROWS, median_time, one_shot_run, report
from throw_contract.names import EVALUATE
from throw_sim.interface import NAMES as SIM
from throw_sim.model import NUM_PARAMS
from throw_system.processes import NodeProcess


# Iterations of a timed run: the learner's default max_iterations, so that what a run
# pays once (its first requests, the first checkpoint) weighs on an iteration as in use.
ITERATIONS = 100


def paced_simulators(tag: str, k: int) -> list:
    """k throw_sim processes of 4 ms a rollout (real_time_factor 250), quiet, in
    namespaces /<tag>_<i>."""
    return [NodeProcess('throw_sim', {'real_time_factor': 250.0},
                        extra_args=['-r', f'__ns:=/{tag}_{i}'], stdout=DEVNULL, stderr=DEVNULL)
            for i in range(k)]


@contextmanager
def bench_node(name: str):
    """(node, executor) of this process, with rclpy up until the block ends."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    rclpy.init()
    node = rclpy.create_node(name)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


@contextmanager
def paced_evaluator(node, executor, tag: str, k: int):
    """A learner's FanOutEvaluator over k paced simulators (paced_simulators), all of
    them usable; the simulators are ended when the block ends."""
    from throw_learner.fanout_evaluator import FanOutEvaluator

    sims = paced_simulators(tag, k)
    try:
        evaluator = FanOutEvaluator.over(node, executor, [SIM.resolved_service(
            EVALUATE, f'/{tag}_{i}') for i in range(k)], call_timeout=30.0)
        evaluator.pool.start(30.0)
        if len(evaluator.pool.usable()) != k:
            raise SystemExit('bench: the simulators did not come up')
        yield evaluator
        evaluator.close()
    finally:
        for sim in sims:
            sim.end()


def bench_fanout(quick):
    """Throughput of one learner's evaluator over K simulators whose rollouts take 4 ms
    each (real_time_factor 250), and the scaling efficiency thr(K) / (K thr(1))."""
    rows, repeats = 400, 2 if quick else 3
    batch = np.random.default_rng(4).normal(0, 300, size=(rows, NUM_PARAMS))
    throughput = {}
    with bench_node('bench_fanout') as (node, executor):
        for k in (1, 2, 4, 8):
            with paced_evaluator(node, executor, f'bench_{k}', k) as evaluator:
                evaluator.evaluate(batch[:8 * k])
                throughput[k] = rows / median_time(lambda ev=evaluator: ev.evaluate(batch),
                                                   repeats)
    for k in (2, 4, 8):
        report(f'fan-out over {k} simulators, 4 ms a rollout, batch {rows}', throughput[k],
               'rollouts/s', '1 simulator', throughput[1])
    efficiency = throughput[8] / (8 * throughput[1])
    ROWS.append(('  scaling efficiency thr(8) / (8 thr(1))', f'{efficiency:.3g}', '', '', '',
                 'meets target (>= 0.8)' if efficiency >= 0.8 else 'MISSES target (>= 0.8)'))
    print(f'scaling efficiency at K = 8: {efficiency:.3g}', flush=True)


def loop_seconds(services, rows, iterations, repeats, warmup=0, timeout=120, **run) -> float:
    """Median seconds per iteration of the learning loop of one-shot learners (EM unless
    `run` names another algorithm; seed 0, batches of `rows`) over `services`, after
    `warmup` runs not counted; `run`: more of one_shot_run's arguments."""
    times = []
    with tempfile.TemporaryDirectory() as out:
        for i in range(warmup + repeats):
            result = one_shot_run(out, f'r{i}', timeout=timeout, evaluate_services=services,
                                  num_samples=rows, max_iterations=iterations, tolerance=0.0,
                                  **run)
            if i >= warmup:
                times.append(result['wall_time_s'] / result['iterations'])
    return statistics.median(times)


def bench_loop(quick):
    """The learning loop's time per iteration against its floor, ceil(N/K) rollouts of
    4 ms each (simulators at real_time_factor 250): EM over K simulators, and gn and dmore
    (whose own update is part of every iteration) over 8."""
    repeats = 3 if quick else 5
    for rows, fleet in ((25, (1, 2, 4, 8)), (100, (32,))):
        for k in fleet:
            loop_figure('em', rows, k, 10 if k == 1 else ITERATIONS, repeats,
                        {4: 0.85, 8: 0.8, 32: 0.6}.get(k))
    for algorithm in ('gn', 'dmore'):
        loop_figure(algorithm, 25, 8, ITERATIONS, repeats, 0.9)


def loop_figure(algorithm, rows, k, iterations, repeats, need) -> None:
    """One learner's loop over k paced simulators against the ideal ceil(N/K) x 4 ms, its
    target that ideal over `need` (None: none)."""
    rollout = 1.0 / 250  # the model's 1 s throw at real_time_factor 250
    sims = paced_simulators(f'loop_{algorithm}_{k}', k)
    try:
        services = [SIM.resolved_service(EVALUATE, f'/loop_{algorithm}_{k}_{i}') for i in range(k)]
        seconds = loop_seconds(services, rows, iterations, repeats, algorithm=algorithm)
    finally:
        for sim in sims:
            sim.end()
    ideal = math.ceil(rows / k) * rollout
    report(f'{"EM" if algorithm == "em" else algorithm} iteration, N = {rows} over {k} '
           f'simulator{"s" if k > 1 else ""}, 4 ms a rollout (learning loop)', seconds * 1e3, 'ms',
           'the ideal ceil(N/K) x 4 ms', ideal * 1e3,
           target=ideal * 1e3 / need if need else None, higher_is_better=False)


def bench_fleet(quick):
    """EM, N = 100, over 32 simulators of 4 ms a rollout on 8 hosts (network namespaces
    on one bridge, UDP only) behind a discovery server, the learner and the server on a
    ninth host, against the ideal ceil(N/K) x 4 ms. Needs root."""
    from msg_utils.discovery import SERVER_VARIABLE, DiscoveryServer
    from throw_system.netns import Hosts, can_make_hosts, host_env
    from throw_system.processes import executable

    why = can_make_hosts()
    if why:
        ROWS.append(('EM iteration, N = 100 over 32 simulators on 8 hosts', 'not measured', why,
                     '', '', ''))
        return
    hosts_n, per_host, rows, rollout = 8, 4, 100, 1.0 / 250
    with Hosts(hosts_n + 1) as hosts:
        server = DiscoveryServer(hosts.address(0), port=11811, prefix=hosts.command(0, []))
        env = host_env(**{SERVER_VARIABLE: server.address})
        sims = []
        try:
            sims, services = hosts.simulators(1, per_host, lambda name, params, **kw: NodeProcess(
                name, params, env=env, stdout=DEVNULL, stderr=DEVNULL, **kw),
                {'real_time_factor': 250.0})
            # the first run while the simulators start: not counted
            seconds = loop_seconds(services, rows, ITERATIONS, 3 if quick else 5, warmup=1,
                                   timeout=240, env=env, service_timeout=90.0,
                                   program=hosts.command(0, [executable('throw_learner')]))
        finally:
            for sim in sims:
                sim.end()
            server.end()
    ideal = math.ceil(rows / (hosts_n * per_host)) * rollout
    report('EM iteration, N = 100 over 32 simulators on 8 hosts behind a discovery server, 4 ms '
           'a rollout (learning loop)', seconds * 1e3, 'ms',
           'the ideal ceil(N/K) x 4 ms', ideal * 1e3, target=ideal * 1e3 / 0.6,
           higher_is_better=False)


def loop_parts(algorithms=('em', 'dmore', 'gn'), k: int = 8, rows: int = 25,
               iterations: int = ITERATIONS) -> None:
    """Where an iteration of the loop goes (not part of make bench): each learner's ask,
    evaluate and tell timed apart (medians and means over `iterations`, seed 0), in
    this process, over k paced simulators, through the evaluator a run uses."""
    import time

    from throw_learner.algorithms import make_algorithm

    with bench_node('loop_parts') as (node, executor), \
            paced_evaluator(node, executor, 'loop_parts', k) as evaluator:
        for _ in range(10):  # the first requests of each server, not counted
            evaluator.evaluate(np.zeros((rows, NUM_PARAMS)))
        for name in algorithms:
            algo = make_algorithm(name, dim=NUM_PARAMS, seed=0, num_samples=rows,
                                  max_iterations=iterations, tolerance=0.0)
            parts = {'ask': [], 'evaluate': [], 'tell': []}
            for _ in range(iterations):
                start = time.perf_counter()
                thetas = algo.ask()
                asked = time.perf_counter()
                got = evaluator.evaluate(thetas)
                answered = time.perf_counter()
                algo.tell(thetas, got[0], got[1])
                for part, seconds in zip(parts, (asked - start, answered - asked,
                                                 time.perf_counter() - answered)):
                    parts[part].append(seconds)
            print(f'{name}: ' + ', '.join(
                f'{part} {statistics.median(s) * 1e3:.2f} ms (mean {statistics.mean(s) * 1e3:.2f})'
                for part, s in parts.items()), flush=True)
