"""The learner's one-shot front end: one run from the node's parameters, then exit.

Exit codes (msg_utils.node_main): 0 when the run ended (converged, budget used,
diverged, or stopped by a signal), 1 when it failed (the simulators), 2 for bad
parameters, which the node refuses before this starts.
"""
from __future__ import annotations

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
                 f'{record["evaluations"]} evaluations in {record["wall_time_s"]:.3f} s; final '
                 f'average return {record["final_mean_return"]}; results in {outcome.run_dir}')
        print(f'final average return: {record["final_mean_return"]}', flush=True)
        return EXIT_OK
