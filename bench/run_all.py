"""`make bench`: every speed target next to a baseline measured in the same run.

Machines here are shared and noisy, so each figure is a median over repeats.
The simulator runs in its own process; this process is the client.
"""
from __future__ import annotations

import msg_utils.process_setup  # noqa: F401  (before numpy: the grid runs in processes)

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from throw_learner.algorithms import make_algorithm, run
from throw_contract.names import EVALUATE
from throw_sim.interface import NAMES as SIM
from throw_sim.model import NUM_PARAMS, BatchEvaluator, simulate
from bench.common import ROOT, ROWS, median_time, one_shot_run, report
from bench.fleet import bench_fanout, bench_fleet, bench_loop
from bench.learners import bench_learner_cost, bench_throw_cost
from bench.robots import bench_adapter, bench_robots
from bench.serving import bench_contexts, bench_probe_under_load
from bench.sweeps import bench_ray_sweep
from throw_system.processes import NodeProcess

def bench_evaluator(quick):
    rng = np.random.default_rng(0)
    batch = rng.normal(0, 300, size=(1000, NUM_PARAMS))
    ev = BatchEvaluator()
    fast = 1000 / median_time(lambda: ev.evaluate(batch), 50 if quick else 400)
    few = batch[:20]
    oracle = len(few) / median_time(lambda: [simulate(t) for t in few], 3 if quick else 9)
    report('fast evaluator, batch 1000', fast, 'rollouts/s', 'oracle stepper, one at a time',
           oracle, target=2e6)


def ros_client():
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from msg_utils.spinner import Spinner
    from throw_contract.client import EvaluateClient

    rclpy.init()
    node = rclpy.create_node('bench_client')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    return rclpy, node, EvaluateClient(node, Spinner(executor), SIM.resolved_service(EVALUATE),
                                       call_timeout=10.0)


def bench_service(quick) -> None:
    """Round trips, throughput and the fan-out evaluator against one simulator."""
    from ball_throw_interfaces.srv import EvaluatePolicy
    from msg_utils.arrays import to_float64_array

    rclpy, node, evaluator = ros_client()
    try:
        if not evaluator.wait_for_service(20.0):
            raise SystemExit('bench: the simulator did not come up')
        batch = np.random.default_rng(1).normal(0, 300, size=(25, NUM_PARAMS))
        for _ in range(50):
            evaluator.evaluate(batch)
        n = 300 if quick else 2000
        rtt = median_time(lambda: evaluator.evaluate(batch), n) * 1e3
        # before the spin_until_future_complete calls below: they move the node into
        # rclpy's global executor, and the evaluator's own would no longer see answers
        from throw_learner.fanout_evaluator import FanOutEvaluator

        fan_out = FanOutEvaluator.over(node, evaluator.spinner.executor, [evaluator.service], 10.0)
        fan_out.pool.start(10.0)
        if not fan_out.pool.usable():
            raise SystemExit('bench: the fan-out evaluator found no simulator')
        em_times = {'fan': [], 'one': []}
        for _ in range(2 if quick else 5):
            for key, ev in (('fan', fan_out), ('one', evaluator)):
                em_times[key].append(median_time(
                    lambda ev=ev: run(make_algorithm('em', dim=NUM_PARAMS, seed=0, tolerance=0.0), ev), 1))
        big = np.random.default_rng(5).normal(0, 300, size=(10_000, NUM_PARAMS))
        evaluator.evaluate(big)
        through_ros = 10_000 / median_time(lambda: evaluator.evaluate(big), 5 if quick else 20)
        model = BatchEvaluator()
        in_process = 10_000 / median_time(lambda: model.evaluate(big), 5 if quick else 20)

        request = EvaluatePolicy.Request(num_params=NUM_PARAMS)
        request.thetas = to_float64_array(batch.ravel())

        def convenient_call():
            future = evaluator.client.call_async(request)
            rclpy.spin_until_future_complete(node, future)

        slow = median_time(convenient_call, 20 if quick else 100) * 1e3
        report('evaluate round trip, batch 25 (spin_once loop)', rtt, 'ms',
               'rclpy.spin_until_future_complete', slow, target=1.0, higher_is_better=False)
        ev = BatchEvaluator()
        local = median_time(lambda: ev.evaluate(batch), 200) * 1e3
        ROWS.append(('  (for scale) in-process evaluate of the same batch', f'{local:.4g} ms',
                     '', '', '', ''))
        report('throughput through ROS, batch 10,000', through_ros, 'rollouts/s',
               'the same batch in-process', in_process, target=1e6)
        one = statistics.median(em_times['one'])
        report('EM run (100 iterations) through the fan-out evaluator, one simulator',
               statistics.median(em_times['fan']), 's', 'the single-service client',
               one, target=1.1 * one, higher_is_better=False)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def simulator_clients(names, call_timeout: float) -> list:
    """A client of the root simulator per name, each on a node and executor of its own
    (rclpy initialised here), once each has had a probe answered."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from msg_utils.spinner import Spinner
    from throw_contract.client import EvaluateClient

    rclpy.init()
    clients = []
    for name in names:
        node = rclpy.create_node(name)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        clients.append(EvaluateClient(node, Spinner(executor), SIM.resolved_service(EVALUATE),
                                      call_timeout))
    if not all(c.wait_for_service(20.0) for c in clients):
        raise SystemExit('bench: the simulator did not come up')
    return clients


def timed_while(background, measure, most: int) -> list[float]:
    """The times of measure(), called again and again (at most `most` times) while
    background() runs in a thread of its own."""
    import threading

    started = threading.Event()
    thread = threading.Thread(target=lambda: (started.set(), background()))
    thread.start()
    started.wait()
    time.sleep(0.05)
    times = []
    while thread.is_alive() and len(times) < most:
        t = time.perf_counter()
        measure()
        times.append(time.perf_counter() - t)
    thread.join()
    return times


def close_clients(clients) -> None:
    import rclpy

    for c in clients:
        c.node.destroy_node()
    rclpy.try_shutdown()


def bench_request_during_stream(quick):
    """A 25-vector request from one client while another client's request streams 100
    throws: the answer must not wait behind the stream. Baseline: the same request
    with the simulator idle."""
    requester, streamer = clients = simulator_clients(('bench_requester', 'bench_streamer'), 60.0)
    try:
        batch = np.random.default_rng(2).normal(0, 300, size=(25, NUM_PARAMS))
        for _ in range(50):
            requester.evaluate(batch)
        idle = median_time(lambda: requester.evaluate(batch), 200 if quick else 1000) * 1e3
        times = timed_while(lambda: streamer.evaluate(np.zeros((100, NUM_PARAMS)), publish=True),
                            lambda: requester.evaluate(batch), 100 if quick else 400)
        report(f'evaluate round trip, batch 25, while another client streams 100 throws '
               f'({len(times)} requests)', statistics.median(times) * 1e3, 'ms',
               'the same request, simulator idle', idle, target=10.0, higher_is_better=False)
    finally:
        close_clients(clients)


def bench_probe_during_long_batch(quick):
    """A probe's round trip from one client while another client's 10,000-row request
    is computed by a MuJoCo simulator: the service's thread answers it at once whatever
    the worker computes. Baseline: the same probe, simulator idle."""
    prober, batcher = clients = simulator_clients(('bench_prober', 'bench_batcher'), 600.0)

    def probe():
        if not prober.answers(10.0):
            raise SystemExit('bench: a probe was not answered')

    try:
        for _ in range(20):
            probe()
        idle = median_time(probe, 100 if quick else 400) * 1e3
        rows = 2000 if quick else 10_000
        big = np.random.default_rng(7).normal(0, 300, size=(rows, NUM_PARAMS))
        times = timed_while(lambda: batcher.evaluate(big), probe, 100 if quick else 400)
        report(f'probe round trip while another client\'s {rows:,}-row MuJoCo batch is '
               f'computed ({len(times)} probes)', statistics.median(times) * 1e3, 'ms',
               'the same probe, simulator idle', idle, target=10.0, higher_is_better=False)
    finally:
        close_clients(clients)


def bench_silent_server(quick):
    """EM (seed 0, 100 iterations) fanned out over throw_sim and a server that is up but
    never answers, against the same run over throw_sim alone; the two take turns.
    Needs a throw_sim in /sim_0."""
    silent = NodeProcess('silent', program=[sys.executable, str(ROOT / 'test' /
                                                                'misbehaving_server.py'), 'hang'],
                         stdout=open(os.devnull, 'w'), stderr=open(os.devnull, 'w'))
    times = {'silent': [], 'healthy': []}
    good = SIM.resolved_service(EVALUATE, '/sim_0')
    try:
        with tempfile.TemporaryDirectory() as out:
            for i in range(3 if quick else 5):
                for key, services in (('healthy', [good]), ('silent', [good, '/bad/evaluate'])):
                    result = one_shot_run(out, f'{key}{i}', evaluate_services=services,
                                          tolerance=0.0, call_timeout=5.0)
                    times[key].append(result['wall_time_s'])
    finally:
        silent.end()
    report('EM run (100 iterations) over throw_sim beside a server that never answers '
           '(learning loop)', statistics.median(times['silent']), 's',
           'the same run over throw_sim alone', statistics.median(times['healthy']),
           higher_is_better=False)


def bench_em_run(quick):
    """The one-shot learner's EM run against one fast simulator, against its floor: 100
    round trips of a batch of 25, timed just before each run (on a shared machine the
    speed moves within a bench), and in-process."""
    runs = 3 if quick else 7
    loop_times, trip_times, process_times = [], [], []
    batch = np.random.default_rng(1).normal(0, 300, size=(25, NUM_PARAMS))
    rclpy, node, evaluator = ros_client()
    try:
        if not evaluator.wait_for_service(20.0):
            raise SystemExit('bench: the simulator did not come up')
        for _ in range(50):
            evaluator.evaluate(batch)
        with tempfile.TemporaryDirectory() as out:
            for i in range(runs):
                t = time.perf_counter()
                for _ in range(100):
                    evaluator.evaluate(batch)
                trip_times.append(time.perf_counter() - t)
                t = time.perf_counter()
                result = one_shot_run(out, f'r{i}')
                process_times.append(time.perf_counter() - t)
                loop_times.append(result['wall_time_s'])
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    iterations = result['iterations']

    def local():
        run(make_algorithm('em', dim=NUM_PARAMS, seed=0), BatchEvaluator())

    in_process = median_time(local, 7)
    one_shot = statistics.median(loop_times)
    report(f'full EM run over ROS ({iterations} iterations, learning loop)',
           one_shot, 's', 'the same run in-process', in_process, target=0.5,
           higher_is_better=False)
    trips = statistics.median(trip_times)
    report('  the same run', one_shot, 's', '100 round trips of a batch of 25, before each run',
           trips, target=2 * trips, higher_is_better=False)
    ROWS.append(('  (for scale) learner process start to exit, incl. figures',
                 f'{statistics.median(process_times):.3g} s', '', '', '', ''))
    served_loop, served_goal = action_runs(runs)
    report('the same EM run as a goal of the action server (learning loop)', served_loop, 's',
           'the one-shot learner, same run', one_shot, higher_is_better=False)
    report('  the same, as the client sees it: goal sent to result received', served_goal, 's',
           'the learning loop in-process', in_process, higher_is_better=False)
    bench_checkpoint(one_shot / iterations)


def action_runs(runs):
    """Median (learning loop, goal to result) of EM goals, seed 0, sent one after the
    other to one throw_learner serving ~/learn."""
    import rclpy

    from ball_throw_interfaces.action import Learn
    from throw_learner.learn_client import LearnClient

    def answer(what):
        if what is None:
            raise SystemExit('bench: the action server did not answer')
        return what

    loops, goals = [], []
    with tempfile.TemporaryDirectory() as out, \
            NodeProcess('throw_learner', {'serve': True, 'output_dir': out},
                        stdout=open(os.devnull, 'w'), stderr=open(os.devnull, 'w')):
        rclpy.init()
        node = rclpy.create_node('bench_action_client')
        client = LearnClient(node)
        try:
            if not client.ready(timeout=30):
                raise SystemExit('bench: the action server did not come up')
            for i in range(runs + 1):  # the first goal pays for imports (figures): not counted
                t = time.perf_counter()
                handle = answer(client.send(Learn.Goal(seed=0, run_name=f'g{i}')))
                result = answer(client.result(handle, timeout=60)).result
                if result.status not in ('converged', 'max_iterations'):
                    raise SystemExit(f'bench: the goal ended {result.status}: {result.message}')
                if i:
                    goals.append(time.perf_counter() - t)
                    loops.append(json.loads((Path(result.run_dir) / 'result.json').read_text())
                                 ['wall_time_s'])
        finally:
            client.close()
            node.destroy_node()
            rclpy.try_shutdown()
    return statistics.median(loops), statistics.median(goals)


def bench_checkpoint(seconds_per_iteration):
    """What the checkpoint after every iteration costs an EM run over ROS."""
    from throw_learner import checkpoint

    algo = make_algorithm('em', dim=NUM_PARAMS, seed=0, max_iterations=50)
    run(algo, BatchEvaluator())
    with tempfile.TemporaryDirectory() as out:
        write = median_time(lambda: checkpoint.save(out, algo, {'model': None}), 200)
    report('checkpoint write (EM, 50 iterations in it)', write * 1e3, 'ms',
           'one EM iteration over ROS, checkpoint included', seconds_per_iteration * 1e3,
           higher_is_better=False)


def bench_live_view(quick):
    """The learner's EM run streaming the mean policy's throw every iteration (what a
    viewer watches), with throw_viz up: no viewer, a viewer reading every topic, and a
    viewer that never reads. The three take turns, so that the machine's drift
    falls on each alike."""
    import re
    import subprocess

    from throw_viz.client import FoxgloveViewer

    runs = 3 if quick else 7
    times = {'none': [], 'reading': [], 'stalled': []}
    received = 0
    with tempfile.TemporaryDirectory() as out, \
            open(Path(out) / 'viz.log', 'w+') as log, \
            NodeProcess('throw_viz', {'port': 0}, stdout=log, stderr=subprocess.STDOUT):
        deadline = time.monotonic() + 30
        while not (found := re.search(r'live view on (ws://\S+):', Path(log.name).read_text())):
            if time.monotonic() > deadline:
                raise SystemExit('bench: throw_viz did not start')
            time.sleep(0.05)
        url = found.group(1)
        for i in range(runs):
            for kind in times:
                viewer = None if kind == 'none' else FoxgloveViewer(url, read=kind == 'reading')
                result = one_shot_run(out, f'{kind}{i}', timeout=120, publish_mean=True)
                if viewer is not None:
                    received += len(viewer.messages)
                    viewer.close()
                times[kind].append(result['wall_time_s'])
    alone = statistics.median(times['none'])
    report(f'EM run streaming its mean throw, a viewer reading every topic '
           f'({received:,} messages received in all)', statistics.median(times['reading']), 's',
           'the same run, throw_viz up, no viewer', alone, higher_is_better=False)
    report('  the same, with a viewer that never reads', statistics.median(times['stalled']),
           's', 'the same run, throw_viz up, no viewer', alone, higher_is_better=False)


def bench_recorder(quick):
    """Sustained write rate of throw_record: JointStates published as fast as this
    process can, received over DDS and written; baseline: the bag writer alone."""
    import rclpy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from msg_utils import qos
    from throw_bag.reader import Bag
    from throw_bag.writer import BagWriter

    n = 20_000 if quick else 60_000
    offered = 30_000
    profile = qos.reliable(10_000)
    rates, complete = [], []
    with tempfile.TemporaryDirectory() as out:
        for trial in range(1 if quick else 3):
            with NodeProcess('throw_record', {'bag_dir': out, 'run_name': f'r{trial}',
                                              'topics': ['/bench_stream']},
                             stdout=open(os.devnull, 'w'), stderr=open(os.devnull, 'w')) as rec:
                rclpy.init()
                node = rclpy.create_node('bench_publisher')
                pub = node.create_publisher(JointState, '/bench_stream', profile)
                deadline = time.monotonic() + 20
                while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
                    time.sleep(0.05)
                time.sleep(0.5)
                msg = JointState(name=['shoulder', 'elbow'], position=[1.0, 2.0],
                                 velocity=[3.0, 4.0], effort=[5.0, 6.0])
                start = time.monotonic()
                for i in range(n):  # paced at `offered` msg/s, above the target
                    pub.publish(msg)
                    if i % 100 == 99:
                        ahead = start + (i + 1) / offered - time.monotonic()
                        if ahead > 0:
                            time.sleep(ahead)
                time.sleep(2.0)
                node.destroy_node()
                rclpy.try_shutdown()
                rec.end()
            bag = Bag(Path(out) / f'r{trial}')
            times = [t for _c, t, _p, _d in bag.messages()]
            rates.append(len(times) / ((times[-1] - times[0]) / 1e9))
            complete.append(len(times))
        data = serialize_message(JointState(name=['shoulder', 'elbow'], position=[1.0, 2.0],
                                            velocity=[3.0, 4.0], effort=[5.0, 6.0]))

        def write_only():
            w = BagWriter(Path(tempfile.mkdtemp(dir=out)) / 'w')
            topic = w.add_topic('/bench_stream', 'sensor_msgs/msg/JointState', [qos.to_dict(profile)])
            for i in range(n):
                w.write(topic, data, i, i)
            w.close()

        writer_rate = n / median_time(write_only, 3)
    report(f'recorder sustained write rate, offered {offered:,} msg/s '
           f'({min(complete)}/{n} messages recorded, worst trial)',
           statistics.median(rates), 'msg/s', 'the bag writer alone, no DDS', writer_rate,
           target=2e4)


def bench_mujoco(quick):
    """The MuJoCo engine's batches (mujoco.rollout, a thread per core) against its own
    step-by-step Python loop of mj_step on the same model for the same simulated time
    (the reference it is bit-identical to), and against a bare mujoco.rollout call of the
    same batch (the floor: no controls to make, no returns to compute)."""
    from mujoco import rollout

    from throw_sim.engines import engine_for
    from throw_sim.model import ThrowConfig

    engine = engine_for(ThrowConfig(engine='mujoco'))
    rng = np.random.default_rng(6)
    loop_rows = rng.normal(0, 300, (4 if quick else 12, NUM_PARAMS))
    loop = len(loop_rows) / median_time(lambda: [engine.step_by_step(t) for t in loop_rows],
                                        3 if quick else 5)
    for rows in (25, 400):
        batch = rng.normal(0, 300, (rows, NUM_PARAMS))
        engine.evaluate(batch)
        fast = rows / median_time(lambda b=batch: engine.evaluate(b), 3 if quick else 7)
        control, start = engine.controls(batch), np.tile(engine.initial, (rows, 1))
        bare = rows / median_time(lambda c=control, s=start: rollout.rollout(
            engine.model, engine.datas, s, c, control_spec=engine.control_spec),
            3 if quick else 7)
        report(f'MuJoCo engine, batch {rows} ({len(engine.datas)} threads)', fast, 'rollouts/s',
               'a Python loop of mj_step, one rollout at a time', loop, target=3 * loop)
        report('  the same batch as a bare mujoco.rollout call (the floor)', fast, 'rollouts/s',
               'bare mujoco.rollout', bare)


def bench_noise(quick):
    """The cost of a robot's model: the same batch of 1000 with landing and action noise
    and a failure rate (each row drawing from its seed), against it noise-free, on both
    engines (MuJoCo: 100 rows), and on the homework's engine a learner's batch of 25."""
    from throw_sim.engines import engine_for
    from throw_sim.model import ThrowConfig

    robot = dict(landing_noise=0.01, action_noise=1.0, failure_rate=0.2)
    rng = np.random.default_rng(7)
    for engine, rows, repeats in (('hw4', 1000, 20 if quick else 100),
                                  ('hw4', 25, 50 if quick else 300),
                                  ('mujoco', 100, 3 if quick else 7)):
        batch = rng.normal(0, 300, (rows, NUM_PARAMS))
        seeds = np.arange(rows, dtype=np.uint64)
        exact = engine_for(ThrowConfig(engine=engine))
        noisy = engine_for(ThrowConfig(engine=engine, **robot))
        noisy.evaluate(batch, seeds)
        exact.evaluate(batch)
        fast = rows / median_time(lambda n=noisy, b=batch, s=seeds: n.evaluate(b, s), repeats)
        clean = rows / median_time(lambda e=exact, b=batch: e.evaluate(b), repeats)
        report(f'{engine} batch {rows}, landing 1 cm, action 1 N m, 20% failures', fast,
               'rollouts/s', 'the same batch noise-free', clean)


def bench_experiments(quick):
    """The homework grid in-process on all cores, against the same grid on one worker."""
    from throw_experiments.grid import run_grid
    from throw_experiments.grid_config import load_grid

    grid = load_grid(ROOT / 'config' / 'hw4.yaml')
    jobs = os.cpu_count() or 1
    parallel = median_time(lambda: run_grid(grid, jobs=jobs, progress=False), 1 if quick else 3)
    serial = median_time(lambda: run_grid(grid, jobs=1, progress=False), 1)
    report(f'experiments grid config/hw4.yaml ({len(grid.configurations) * grid.trials} runs, '
           f'{jobs} workers)', parallel, 's', 'the same grid on 1 worker', serial, target=30.0,
           higher_is_better=False)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--quick', action='store_true', help='fewer repeats')
    args = parser.parse_args(argv)
    bench_evaluator(args.quick)
    bench_learner_cost(args.quick)
    bench_throw_cost(args.quick)
    bench_mujoco(args.quick)
    bench_robots(args.quick)
    bench_adapter(args.quick)
    bench_contexts(args.quick)
    bench_probe_under_load(args.quick)
    bench_noise(args.quick)
    bench_experiments(args.quick)
    bench_ray_sweep(args.quick)
    bench_recorder(args.quick)
    with NodeProcess('throw_sim', stdout=open(os.devnull, 'w'), stderr=open(os.devnull, 'w')):
        bench_service(args.quick)
        bench_em_run(args.quick)
        bench_live_view(args.quick)
    with NodeProcess('throw_sim', {'max_publish_batch': 100}, stdout=open(os.devnull, 'w'),
                     stderr=open(os.devnull, 'w')):
        bench_request_during_stream(args.quick)
    with NodeProcess('throw_sim', {'engine': 'mujoco'}, stdout=open(os.devnull, 'w'),
                     stderr=open(os.devnull, 'w')):
        bench_probe_during_long_batch(args.quick)
    with NodeProcess('throw_sim', extra_args=['-r', '__ns:=/sim_0'], stdout=open(os.devnull, 'w'),
                     stderr=open(os.devnull, 'w')):
        bench_silent_server(args.quick)
    bench_fanout(args.quick)
    bench_loop(args.quick)
    bench_fleet(args.quick)
    print('\n| figure | value | baseline | baseline value | ratio | target |')
    print('|---|---|---|---|---|---|')
    for row in ROWS:
        print('| ' + ' | '.join(row) + ' |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
