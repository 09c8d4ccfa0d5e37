"""The learner's one-shot front end: one run from the node's parameters, then exit.

Exit codes (msg_utils.node_main): 0 when the run ended (converged, budget used,
diverged, or stopped by a signal), 1 when it failed (the simulators), 2 for bad
parameters, which the node refuses before this starts.
"""
from __future__ import annotations

import math

from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor

from msg_utils.node_main import EXIT_FAILED, EXIT_OK
from throw_learner.run import Job, Wiring, run_job


class OneShot:
    """Runs `job` over the simulators of `wiring`, its evaluate calls on `node`, spun by
    this thread's own executor."""

    def __init__(self, node, job: Job, wiring: Wiring):
        self.node, self.job, self.wiring = node, job, wiring
        self.executor = SingleThreadedExecutor(context=node.context)
        self.executor.add_node(node)

    def work(self, flag) -> int:
        """Run the job and return the process exit code. flag is raised on SIGINT/SIGTERM:
        the run then ends at the next safe point and its results are still written."""
        log = self.wiring.log
        outcome = run_job(self.job, self.wiring, self.node, self.executor,
                          should_stop=flag.raised)
        if outcome.record is None:
            if outcome.status == 'interrupted':
                return EXIT_OK
            log.error(outcome.message)
            return EXIT_FAILED
        # hand the last progress messages over before exiting
        self.wiring.publisher.wait_for_all_acked(Duration(seconds=5))
        record, algo = outcome.record, outcome.algo
        if outcome.status == 'failed':
            log.error(f'{outcome.message}; kept in {outcome.run_dir}: '
                      f'{", ".join(outcome.kept) or "nothing"}')
            return EXIT_FAILED
        if algo.diverged_reason:
            log.warning(f'diverged: {algo.diverged_reason}')
        log.info(f'{record["status"]} after {record["iterations"]} iterations, '
                 f'{record["evaluations"]} evaluations in {record["wall_time_s"]:.3f} s; '
                 f'results in {outcome.run_dir}')
        print(closing_lines(record), flush=True)
        return EXIT_OK


def closing_lines(record: dict) -> str:
    """What a run came to: its final policy's return (with its 95% interval where it
    was rolled out several times), where it lands and how far from the target, then the
    last batch's average, which includes the exploration around it."""
    policy = record.get('final_policy_return')
    text = f'final policy return: {policy}'
    if record.get('final_policy_ci95') is not None:
        text += (f' ± {record["final_policy_ci95"]:.3g} (95%, '
                 f'{record["final_policy_evaluations"]} rollouts)')
    landing, target = record.get('final_policy_landing'), target_of(record)
    if landing is not None:
        text += f', landing ({landing[0]:.4f}, {landing[1]:.4f}) m'
        if target is not None:
            miss = math.dist(landing, target)
            text += f', {miss * 1000:.3g} mm from the target ({target[0]:g}, {target[1]:g})'
    return (f'{text}\nfinal average return: {record["final_mean_return"]} (the last batch\'s, '
            'its exploration included)')


def target_of(record: dict):
    """The target the final policy is thrown at: a contextual policy's region's centre,
    else the model's target (None without a throw model)."""
    region = (record.get('policy') or {}).get('region')
    if region:
        half = len(region) // 2
        return [(lo + hi) / 2 for lo, hi in zip(region[:half], region[half:])]
    model = record.get('model') or {}
    return model.get('target')
