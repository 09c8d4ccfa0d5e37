"""`make bench`'s figures of the packaged robots (docs/robots.md): rollouts per second
through a simulator's service, beside a bare mujoco.rollout of the same model, controls
and batch on the same threads in this process (the floor: no request, no returns)."""
from __future__ import annotations

import os
from contextlib import contextmanager
from subprocess import DEVNULL

import numpy as np

from bench.common import median_time, report
from throw_system.processes import NodeProcess

ROBOTS = ('reacher', 'pusher')


def engine_of(robot: str):
    from throw_sim.engines import engine_for
    from throw_sim.interface import robot_config

    return engine_for(robot_config(robot), threads=os.cpu_count())


def served_rate(robot: str, batch: np.ndarray, repeats: int) -> float:
    """Rollouts per second of `batch` as one request to a throw_sim of `robot`."""
    with NodeProcess('throw_sim', {'robot': robot}, stdout=DEVNULL, stderr=DEVNULL), \
            evaluate_client('/throw_sim/evaluate', 60.0) as client:
        client.evaluate(batch)
        return len(batch) / median_time(lambda: client.evaluate(batch), repeats)


@contextmanager
def evaluate_client(service: str, call_timeout: float, node_name: str = 'bench_client'):
    """An EvaluateClient of `service` in a ROS context of its own, once it answers."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from msg_utils.spinner import Spinner
    from throw_contract.client import EvaluateClient

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node(node_name, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        client = EvaluateClient(node, Spinner(executor), service, call_timeout=call_timeout)
        if not client.wait_for_service(30.0):
            raise SystemExit(f'bench: {service} did not come up')
        yield client
    finally:
        rclpy.try_shutdown(context=context)


def bench_robots(quick):
    from mujoco import rollout

    rng = np.random.default_rng(12)
    repeats = 3 if quick else 7
    for robot in ROBOTS:
        engine = engine_of(robot)
        rows = 256
        batch = rng.normal(0, 200, (rows, engine.cfg.num_params))
        control, start = engine.controls(batch), np.tile(engine.initial, (rows, 1))
        warm = np.zeros((rows, engine.model.nv))

        def bare(c=control, s=start, w=warm, e=engine):
            rollout.rollout(e.model, e.datas, s, c, control_spec=e.control_spec,
                            initial_warmstart=w)
        bare()
        floor = rows / median_time(bare, repeats)
        served = served_rate(robot, batch, repeats)
        report(f'{robot} ({engine.joints} joints) through the service, batch {rows}', served,
               'rollouts/s', f'bare mujoco.rollout, same model and batch, {len(engine.datas)} '
               'threads', floor, target=0.8 * floor)


def adapter_row_time(pace: float, rows: int, repeats: int, timing: dict) -> float:
    """Median seconds of a batch of `rows` throws through throw_robot over a stand-in at
    `pace`, the adapter told `timing`."""
    from throw_sim.model import BEST_POLICY

    batch = np.tile(BEST_POLICY, (rows, 1))
    with NodeProcess('throw_sim', {'interface': 'robot', 'real_time_factor': pace},
                     stdout=DEVNULL, stderr=DEVNULL), \
            NodeProcess('throw_robot', {'pace': pace, **timing}, stdout=DEVNULL, stderr=DEVNULL), \
            evaluate_client('/throw_robot/evaluate', 600.0) as client:
        client.evaluate(batch[:1])
        return median_time(lambda: client.evaluate(batch), repeats)


def bench_adapter(quick):
    """throw_robot's own time a row (what it adds to the robot's: a batch's time less its
    rows' start delays, throws and ways back), against the throw's own duration."""
    from throw_sim.model import ThrowConfig

    cfg, timing, rows = ThrowConfig(), {'start_delay': 0.05, 'return_time': 0.5}, 3
    for pace in (1.0, 5.0, 20.0):
        batch = adapter_row_time(pace, rows, 2 if quick else 3, timing)
        throw = (cfg.steps - 1) * cfg.dt / pace
        # each row waits for the way back of the one before (the first, of the batch before)
        robot = rows * (timing['start_delay'] + throw + timing['return_time'] / pace)
        own = (batch - robot) / rows
        report(f'throw_robot\'s own time a row, pace {pace:g}', own * 1e3, 'ms',
               'the throw\'s duration', throw * 1e3, target=0.1 * throw * 1e3,
               higher_is_better=False)
