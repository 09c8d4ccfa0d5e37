"""The learner node: runs an ask/tell algorithm against the simulator's service.

One-shot mode (the default) runs one goal from the node's parameters and exits;
with serve:=true it serves the Learn action on ~/learn and stays up between
goals. Either way a run publishes one LearningProgress per iteration on
~/progress (and, for a goal, as feedback), writes a checkpoint into its run folder
after every iteration, and writes result.json and two figures at the end, also
when it is interrupted, fails or diverges. `resume` continues a run folder from
its checkpoint.
"""
from __future__ import annotations

import json
import math
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from ball_throw_interfaces.action import Learn
from ball_throw_interfaces.msg import LearningProgress
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node

from msg_utils import qos
from msg_utils.batch import to_float64_array
from msg_utils.node_main import EXIT_FAILED, EXIT_OK, run_node
from msg_utils.params import ParameterError, declare_all
from throw_learner import checkpoint
from throw_learner import interface as names
from throw_learner.algorithms import EpisodicSearch, run
from throw_learner.checkpoint import CheckpointError
from throw_learner.interface import GOAL_PARAMS, PARAMS, algorithm_from, services_of
from throw_learner.results import default_run_name, new_run_dir, result_record, write_run
from throw_learner.ros_evaluator import EvaluationError, FanOutEvaluator, Interrupted
from throw_sim.model import NUM_PARAMS


class RecorderGone(EvaluationError):
    """The recorder this run was started with stopped subscribing to ~/progress."""


@dataclass
class Job:
    """One run to do: a new one (settings) or the continuation of a run folder."""

    algo: EpisodicSearch
    run_name: str
    settings: dict = field(default_factory=dict)
    resumed: dict | None = None  # the checkpoint's meta when continuing
    run_dir: Path | None = None  # the folder it continues (checked once, when the job is made)


@dataclass
class Outcome:
    """How a run ended: status as in result.json, or 'failed' before it began."""

    status: str
    message: str = ''
    algo: EpisodicSearch | None = None
    record: dict | None = None
    run_dir: Path | None = None


PROBED = 'a probe (an empty algorithm): nothing was run'


def job_from(values: dict, output_dir: str) -> Job:
    """The job a full set of settings asks for (ValueError/CheckpointError if bad)."""
    if values['resume']:
        run_dir = resume_folder(output_dir, values['resume'])
        algo, meta = checkpoint.load(run_dir)
        return Job(algo, values['resume'], resumed=meta, run_dir=run_dir)
    algo = algorithm_from(values, NUM_PARAMS)
    return Job(algo, values['run_name'] or default_run_name(algo.name, algo.seed), values)


def resume_folder(output_dir: str, name: str) -> Path:
    """output_dir/name, which must be a folder inside output_dir (name is a plain name,
    checked by its ParamSpec; a symbolic link out of output_dir is refused too)."""
    parent = Path(output_dir).resolve()
    path = parent / name
    if not path.is_dir():
        raise ValueError(f'resume: there is no run folder {name!r} in {output_dir}')
    if path.resolve().parent != parent:
        raise ValueError(f'resume: {path} leads out of {output_dir}')
    return path


class ThrowLearnerNode(Node):
    def __init__(self, **kwargs):
        super().__init__(names.NODE, **kwargs)
        # Read once at start: a run's settings cannot change under it.
        self.values = v = declare_all(self, PARAMS, read_only=True)
        try:
            self.evaluate_services = [self.resolve_service_name(name) for name in services_of(v)]
            if not self.evaluate_services and not v['discover_simulators']:
                raise ValueError('evaluate_services is empty: name a service, or set '
                                 'discover_simulators')
            if v['serve'] and v['resume']:
                raise ValueError('resume is a field of each goal when serve is true, not a '
                                 'parameter')
            # One-shot: the job is built now, so a bad value exits 2 before any waiting.
            self.job = None if v['serve'] else job_from(v, v['output_dir'])
        except (ValueError, CheckpointError) as exc:
            raise ParameterError(str(exc)) from None
        self.progress_pub = self.create_publisher(LearningProgress, names.PROGRESS.name,
                                                  names.PROGRESS.qos)
        self.busy = ''  # the goal being run, if any (serve mode)
        self.lock = threading.Lock()
        if v['serve']:
            self.serve_setup()
        else:
            self.spinner = SingleThreadedExecutor()
            self.spinner.add_node(self)

    # ---- one run, either mode ----

    def learn(self, job: Job, evaluator: FanOutEvaluator, should_stop, feedback=None,
              stopped_by=lambda: 'stopped by a signal') -> Outcome:
        """Wait for the simulators, run job to its end, and write its run folder.

        should_stop() ends the run between iterations (and its waits); stopped_by()
        then says why, for the record."""
        v, log = self.values, self.get_logger()
        service = ', '.join(self.evaluate_services) or 'any EvaluatePolicy service'
        log.info(f'waiting up to {v["service_timeout"]} s for {service}')
        # Every listed simulator gets service_timeout to come up, so that a run starts
        # on all of them; it goes on with those that came, and fails with none.
        listed = set(self.evaluate_services)
        evaluator.wait_until(lambda: evaluator.candidates() and (
            v['discover_simulators'] or listed <= set(evaluator.candidates())),
            v['service_timeout'])
        # A server restarted a moment ago may show as up (the dead one's lease) before
        # the new one answers: its parameters are what says it is there.
        evaluator.wait_until(evaluator.settle, v['service_timeout'])
        ready = evaluator.ready()
        if not ready and evaluator.candidates():
            return Outcome('failed', f'{service} is there but its node did not answer a '
                           f'parameter request (num_params, the model) within '
                           f'{v["service_timeout"]} s')
        if not ready:
            return Outcome('failed', f'{service} did not appear within {v["service_timeout"]} s: '
                           'is throw_sim running, in the same ROS_DOMAIN_ID?')
        missing = sorted(listed - set(ready))
        if missing and not v['discover_simulators']:
            log.warning(f'starting without {", ".join(missing)}: not there within '
                        f'{v["service_timeout"]} s')
        if v['recorder'] and not evaluator.wait_until(self.recorder_subscribed,
                                                      v['service_timeout']):
            return Outcome('failed', f'the recorder {v["recorder"]} did not subscribe to '
                           f'{self.progress_pub.topic_name} within {v["service_timeout"]} s')
        dim = evaluator.num_params()
        if dim is None:
            return Outcome('failed', f'the server of {service} declares no integer parameter '
                           'num_params, so the length of a parameter vector is unknown')
        algo = job.algo
        if dim != algo.dim and job.resumed:
            return Outcome('failed', f'the checkpoint of {job.run_name} is of a {algo.dim}-'
                           f'parameter policy; {service} takes {dim}')
        if dim != algo.dim:
            algo = algorithm_from(job.settings, dim)
        model = evaluator.model_config()
        # as the checkpoint reads it back (JSON: tuples become lists)
        model_facts = json.loads(json.dumps(asdict(model))) if model is not None else None
        if model is None:
            log.info(f'the server of {service} has no throw model: no throw figure')
        earlier = (job.resumed or {}).get('run', {})
        if job.resumed and earlier.get('model') != model_facts:
            was, now = earlier.get('model') or {}, model_facts or {}
            differ = sorted(k for k in set(was) | set(now) if was.get(k) != now.get(k))
            return Outcome('failed', f'{job.run_name} was run against another model than '
                           f'{service} serves now (it differs in '
                           f'{", ".join(differ) or "having one"})')
        try:
            run_dir = job.run_dir or new_run_dir(v['output_dir'], job.run_name)
        except (OSError, ValueError) as exc:
            return Outcome('failed', f'cannot make the run folder: {exc}')
        resumed_at = earlier.get('resumed_at', []) + ([len(algo.history)] if job.resumed else [])
        if job.resumed:
            log.info(f'resuming {run_dir} after iteration {len(algo.history)}')
        log.info(f'{algo.name} {algo.params()} seed {algo.seed}')
        start = time.perf_counter()
        before = earlier.get('wall_time_s', 0.0)

        def on_iteration(algo):
            # The checkpoint first: a learner killed from here on loses nothing done.
            checkpoint.save(run_dir, algo, {'model': model_facts, 'resumed_at': resumed_at,
                                            'wall_time_s': before + time.perf_counter() - start})
            h = algo.history[-1]
            log.info(f'iteration {h.iteration:3d}: average return {h.mean_return:.6g}, '
                     f'best {h.max_return:.6g}, evaluations {h.evaluations}')
            msg = self.progress_of(algo)
            self.progress_pub.publish(msg)
            if feedback is not None:
                feedback(msg)
            if v['recorder'] and not self.recorder_subscribed():
                raise RecorderGone(f'the recorder {v["recorder"]} no longer subscribes to '
                                   f'{self.progress_pub.topic_name}; stopping, so that the run '
                                   'is not left half recorded')
            if v['publish_mean'] and np.all(np.isfinite(algo.mean)):
                evaluator.evaluate(algo.mean, publish=True)

        failure, interrupted = '', ''
        try:
            run(algo, evaluator, on_iteration, should_stop=should_stop)
            if should_stop() and not algo.stop():
                interrupted = stopped_by()
        except EvaluationError as exc:
            failure = str(exc)
        except OSError as exc:
            failure = f'cannot write the checkpoint: {exc}'
        except Interrupted:
            interrupted = stopped_by()
        wall = before + time.perf_counter() - start
        final_return = self.final_policy_return(algo, evaluator, interrupted or failure)
        record = result_record(algo, backend='ros', model=model, wall_time=wall,
                               final_policy_return=final_return,
                               interrupted=interrupted or failure,
                               extra={'evaluate_services': self.evaluate_services,
                                      'bag': v['bag'] or None, 'resumed_at': resumed_at})
        try:
            write_run(run_dir, record, algo.mean, model)
        except OSError as exc:
            failure = failure or f'cannot write the results into {run_dir}: {exc}'
        if failure:
            return Outcome('failed', failure, algo, record, run_dir)
        return Outcome(record['status'], interrupted or algo.diverged_reason, algo, record, run_dir)

    def progress_of(self, algo) -> LearningProgress:
        h = algo.history[-1]
        msg = LearningProgress(algorithm=algo.name, trial=0, iteration=h.iteration,
                               evaluations=h.evaluations, mean_return=h.mean_return,
                               min_return=h.min_return, max_return=h.max_return,
                               converged=algo.converged)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.mean = to_float64_array(algo.mean)
        msg.std = to_float64_array(algo.std)
        return msg

    def recorder_subscribed(self) -> bool:
        """True while the node named by `recorder` subscribes to ~/progress."""
        wanted = '/' + self.values['recorder'].lstrip('/')
        return any(f'{i.node_namespace.rstrip("/")}/{i.node_name}' == wanted
                   for i in self.get_subscriptions_info_by_topic(self.progress_pub.topic_name))

    @staticmethod
    def final_policy_return(algo, evaluator, broken: str) -> float:
        if broken or not np.all(np.isfinite(algo.mean)):
            return math.nan
        try:
            return float(evaluator.evaluate(algo.mean)[0][0])
        except (EvaluationError, Interrupted):
            return math.nan

    def evaluator_on(self, node, spinner, interrupted) -> FanOutEvaluator:
        v = self.values
        return FanOutEvaluator(node, spinner, self.evaluate_services, v['call_timeout'],
                               v['reconnect_timeout'], interrupted=interrupted,
                               discover=v['discover_simulators'])

    # ---- one-shot mode ----

    def run_once(self, flag) -> int:
        """Run the job of the parameters, and return the process exit code.

        flag is raised on SIGINT/SIGTERM: the run then ends at the next safe point
        and its results are still written.
        """
        if self.values['serve']:
            return self.serve(flag)
        log = self.get_logger()
        evaluator = self.evaluator_on(self, self.spinner, flag.raised)
        try:
            outcome = self.learn(self.job, evaluator, flag.raised)
        except Interrupted:
            return EXIT_OK
        if outcome.record is None:
            log.error(outcome.message)
            return EXIT_FAILED
        # hand the last progress messages over before exiting
        self.progress_pub.wait_for_all_acked(Duration(seconds=5))
        record, algo = outcome.record, outcome.algo
        if outcome.status == 'failed':
            log.error(f'{outcome.message}; partial results in {outcome.run_dir}')
            return EXIT_FAILED
        if algo.diverged_reason:
            log.warning(f'diverged: {algo.diverged_reason}')
        log.info(f'{record["status"]} after {record["iterations"]} iterations, '
                 f'{record["evaluations"]} evaluations in {record["wall_time_s"]:.3f} s; final '
                 f'average return {record["final_mean_return"]}; results in {outcome.run_dir}')
        print(f'final average return: {record["final_mean_return"]}', flush=True)
        return EXIT_OK

    # ---- serve mode: the Learn action ----

    def serve_setup(self) -> None:
        # The execute callback blocks its thread for the whole run, so the action's
        # other callbacks (cancel, a second goal, result requests) need threads of their
        # own: a multi-threaded executor and a reentrant group. The run's evaluate calls
        # go through a node of its own on a single-threaded executor, which the run's
        # thread spins itself, as in the one-shot mode (rclpy's multi-threaded executor
        # costs each call about three times as much).
        self.executor_ = MultiThreadedExecutor(num_threads=4)
        self.executor_.add_node(self)
        self.rollout_node = Node(names.ROLLOUT_CLIENT, namespace=self.get_namespace(),
                                 context=self.context, use_global_arguments=False,
                                 start_parameter_services=False)
        self.rollout_spinner = SingleThreadedExecutor(context=self.context)
        self.rollout_spinner.add_node(self.rollout_node)
        self.action_server = ActionServer(
            self, Learn, names.LEARN, self.execute, callback_group=ReentrantCallbackGroup(),
            # Every goal is accepted and a bad or untimely one ends at once with its
            # reason in the result: a rejected goal carries no message.
            goal_callback=lambda _goal: GoalResponse.ACCEPT,
            cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            feedback_pub_qos_profile=qos.ACTION_FEEDBACK)

    def serve(self, flag) -> int:
        log = self.get_logger()
        log.info(f'serving {self.resolve_topic_name(names.LEARN)} '
                 f'({names.LEARN_TYPE}); one goal at a time')
        self.flag = flag
        while not flag.raised():
            self.executor_.spin_once(timeout_sec=0.1)
        # A running goal sees the flag and ends (interrupted); its result goes out first.
        deadline = time.monotonic() + 10.0
        while self.busy and time.monotonic() < deadline:
            self.executor_.spin_once(timeout_sec=0.05)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            self.executor_.spin_once(timeout_sec=0.05)
        self.executor_.shutdown(timeout_sec=2.0)
        self.rollout_node.destroy_node()
        return EXIT_OK

    def execute(self, goal_handle):
        goal = bytes(goal_handle.goal_id.uuid).hex()[:8]
        log = self.get_logger()
        try:
            outcome = self.run_goal(goal, goal_handle)
        except Exception as exc:  # noqa: BLE001 - a bug in one goal must not end the server
            log.error(f'goal {goal} failed: {exc!r}')
            outcome = Outcome('failed', f'the server failed: {exc!r}')
        if outcome.status == 'interrupted' and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif outcome.status in ('failed', 'rejected', 'interrupted'):
            # rclpy allows canceled() only after an accepted cancel request; a stop the
            # server decided (a signal, a failure, a refusal) is an abort.
            goal_handle.abort()
        else:
            goal_handle.succeed()
        said = f'goal {goal}: {outcome.status}' + (f': {outcome.message}' if outcome.message else '')
        if outcome.message == PROBED:
            log.debug(said)
        elif outcome.status in ('failed', 'rejected'):
            log.error(said)
        else:
            log.info(said)
        return self.result_of(outcome)

    def run_goal(self, goal: str, goal_handle) -> Outcome:
        request = goal_handle.request
        if request.algorithm == names.PROBE_ALGORITHM:
            return Outcome('rejected', PROBED)
        with self.lock:
            if self.busy:
                return Outcome('rejected', f'goal {self.busy} is running, and this server runs '
                               'one goal at a time: send this one again when it has ended')
            values = {spec.name: getattr(request, spec.name) for spec in GOAL_PARAMS}
            problems = [p for p in (spec.check(values[spec.name]) for spec in GOAL_PARAMS) if p]
            if problems:
                return Outcome('rejected', '; '.join(problems))
            try:
                job = job_from(values, self.values['output_dir'])
            except (ValueError, CheckpointError) as exc:
                return Outcome('rejected', str(exc))
            self.busy = goal
        try:
            def stop():
                return self.flag.raised() or goal_handle.is_cancel_requested

            def stopped_by():
                return 'cancelled by the client' if goal_handle.is_cancel_requested else \
                    'the server was stopped'

            evaluator = self.evaluator_on(self.rollout_node, self.rollout_spinner, stop)
            try:
                return self.learn(job, evaluator, stop, stopped_by=stopped_by,
                                  feedback=lambda msg: goal_handle.publish_feedback(
                                      Learn.Feedback(progress=msg)))
            except Interrupted:  # while waiting for the simulators: nothing was run
                return Outcome('interrupted', stopped_by())
            finally:
                evaluator.close()
        finally:
            with self.lock:
                self.busy = ''

    @staticmethod
    def result_of(outcome: Outcome) -> Learn.Result:
        result = Learn.Result(status=outcome.status, message=outcome.message,
                              final_policy_return=math.nan, final_mean_return=math.nan,
                              run_dir=str(outcome.run_dir or ''))
        if outcome.algo is not None:
            algo, record = outcome.algo, outcome.record
            result.mean = to_float64_array(algo.mean)
            result.std = to_float64_array(algo.std)
            result.iterations = len(algo.history)
            result.evaluations = algo.evaluations
            result.final_policy_return = float(record['final_policy_return']
                                               if record['final_policy_return'] is not None
                                               else math.nan)
            if algo.history:
                result.final_mean_return = float(algo.history[-1].mean_return)
        return result


def main(args=None, flag=None):
    return run_node(names.NODE, ThrowLearnerNode, ThrowLearnerNode.run_once, args=args, flag=flag)


if __name__ == '__main__':
    sys.exit(main())
