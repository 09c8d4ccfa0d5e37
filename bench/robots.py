"""`make bench`'s figures of the packaged robots (docs/robots.md): rollouts per second
through a simulator's service, beside a bare mujoco.rollout of the same model, controls
and batch on the same threads in this process (the floor: no request, no returns)."""
from __future__ import annotations

import os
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
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from msg_utils.spinner import Spinner
    from throw_contract.client import EvaluateClient

    with NodeProcess('throw_sim', {'robot': robot}, stdout=DEVNULL, stderr=DEVNULL):
        context = rclpy.Context()
        rclpy.init(context=context)
        try:
            node = rclpy.create_node('bench_robots', context=context)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            client = EvaluateClient(node, Spinner(executor), '/throw_sim/evaluate',
                                    call_timeout=60.0)
            if not client.wait_for_service(30.0):
                raise SystemExit(f'bench: the {robot} simulator did not come up')
            client.evaluate(batch)
            return len(batch) / median_time(lambda: client.evaluate(batch), repeats)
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
