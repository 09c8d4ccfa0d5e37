"""The simulator node: serves the throwing model's returns over ~/evaluate.

Thin by design: parameters become a ThrowConfig (throw_sim.interface) and an engine
(throw_sim.engines: the homework's exact model, or MuJoCo), requests go through
the contract's checks (throw_contract.evaluate) to a worker that computes them in turns
(throw_sim.serving),
and published rollouts are the engine's throws.
"""
from __future__ import annotations

import functools
import json
import queue
import sys
import threading
import time
from dataclasses import asdict

from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.service_introspection import ServiceIntrospectionState
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from ball_throw_interfaces.srv import EvaluatePolicy
from msg_utils import qos
from throw_contract.evaluate import (BadRequest, answer_of, contexts_of, is_probe, refusal,
                                     rows_of, seeds_of)
from msg_utils.node_main import run_node
from msg_utils.off_executor import ThreadedService
from msg_utils.params import ParameterError, declare_all, given, keep, normalized, problems
from throw_sim import interface
from throw_sim.engines import engine_for
from throw_contract.names import (BALL_POSE, EVALUATE, FINGERPRINT, JOINT_STATES,
                                  JOINT_TRAJECTORY, MARKERS, MODEL_PARAMETERS, NUM_PARAMS,
                                  SERVICE_EVENTS)
from throw_sim.interface import (CONTEXT_LENGTH, MODEL_PARAMS, MUJOCO_ONLY, PARAMS, config_from,
                                 context_region_of)
from throw_sim.messages import rollout_messages
from throw_sim.model import ThrowConfig
from throw_sim.serving import Answering, Evaluations, Job, StreamQuota

INTROSPECTION_STATES = {'none': ServiceIntrospectionState.OFF,
                        'metadata': ServiceIntrospectionState.METADATA,
                        'contents': ServiceIntrospectionState.CONTENTS}


class ThrowSimNode(Node):
    def __init__(self, **kwargs):
        super().__init__(interface.NODE, **kwargs)
        self._values = declare_all(self, PARAMS)
        computed = sorted({FINGERPRINT, NUM_PARAMS, MODEL_PARAMETERS} & set(given(self)))
        if computed:
            raise ParameterError(f'{", ".join(computed)}: computed by the node from its '
                                 'model, not given')
        try:
            self._adopt(interface.with_robot_defaults(self._values, given(self)))
            self._set_model(self.model_of(self._values, given(self)))
        except ValueError as exc:  # MujocoError included: the model file cannot be used
            raise ParameterError(str(exc)) from None
        self.add_on_set_parameters_callback(self._check_parameters)
        self.joint_pub = self.create_publisher(JointState, JOINT_STATES.name,
                                               JOINT_STATES.qos)
        self.ball_pub = self.create_publisher(PoseStamped, BALL_POSE.name,
                                              BALL_POSE.qos)
        self.marker_pub = self.create_publisher(MarkerArray, MARKERS.name,
                                                MARKERS.qos)
        self.model_pub = self.create_publisher(String, interface.MODEL.name, interface.MODEL.qos)
        self._publish_model()
        # Streaming a throw takes its model time (milliseconds at real_time_factor 0): a
        # thread of its own streams, so that other requests are answered meanwhile.
        self._streams = queue.Queue()
        self._stream_quota = StreamQuota(self._values['max_queued_streams'])
        self._stopping = threading.Event()
        self._robot_free = 0.0  # when the rollouts asked for so far end (time.monotonic)
        self._worker = threading.Thread(target=self._stream_worker, name='streams',
                                        daemon=True)
        self._worker.start()
        self._next_stamp_ns = 0
        self._said_unseeded = False
        # Rollouts are computed by a worker of their own, a slice at a time in turns
        # (throw_sim.serving), and ~/evaluate is served on a thread of its own, off the
        # executor (msg_utils.off_executor says why): the executor keeps the parameter
        # services, and no computation holds up a request's check or a probe.
        self.evaluations = Evaluations(warn=self.get_logger().warning)
        self.stand_in = self.evaluate_service = None
        if self._values['interface'] == 'robot':
            self._stand_in()
            return
        self.evaluate_service = ThreadedService(self, EvaluatePolicy, EVALUATE,
                                                self._on_evaluate, qos.SERVICE,
                                                on_error=self._on_error)
        self.service = self.evaluate_service.service
        self._set_introspection(self._values['introspection'])
        self.get_logger().info(
            f'serving {self.resolve_service_name(EVALUATE)} on engine {self.cfg.engine}: '
            f'{self.cfg.num_params} parameters per vector, target {self.cfg.target}, {self.cfg.steps} '
            f'steps of {self.cfg.dt} s')

    def _stand_in(self) -> None:
        """A robot stand-in instead of ~/evaluate (stand_in.py)."""
        from throw_sim.stand_in import StandIn

        if not self._values['real_time_factor'] > 0:
            raise ParameterError('interface robot follows trajectories at a pace: give '
                                 'real_time_factor > 0 (1: real time)')
        self.stand_in = StandIn(self, self.evaluator, self._values, self.joint_pub)
        self.get_logger().info(
            f'a robot stand-in on engine {self.cfg.engine}: joints '
            f'{", ".join(self.evaluator.joint_names)} and {self._values["gripper_joint"]}, '
            f'following {self.resolve_topic_name(JOINT_TRAJECTORY.name)} at pace '
            f'{self._values["real_time_factor"]:g}')

    def _adopt(self, values: dict) -> None:
        """Take a robot description's values for the parameters not given at start (before
        any check is in place: they are the node's defaults), so that the node's parameters
        say the model it serves."""
        from rclpy.parameter import Parameter

        changed = [Parameter(k, value=v) for k, v in values.items()
                   if k in interface.FROM_ROBOT and v != self._values[k]]
        if changed:
            self.set_parameters(changed)
        self._values = values

    @staticmethod
    def model_of(values: dict, changed) -> ThrowConfig:
        """The model of a full set of values; a MuJoCo-only parameter among `changed`
        (given at start, or set) is refused for another engine, not ignored."""
        wrong = sorted(set(changed) & set(MUJOCO_ONLY)) if values['engine'] != 'mujoco' else []
        if wrong:
            raise ParameterError(f'{", ".join(wrong)} applies only to engine mujoco (this '
                                 f'simulator runs engine {values["engine"]})')
        context_region_of(values)
        return config_from(values)

    def _set_model(self, cfg: ThrowConfig) -> None:
        # one attribute holds the engine (and its fingerprint): a request reads it once
        self.cfg, self.evaluator = cfg, engine_for(cfg)
        keep(self, FINGERPRINT, self.evaluator.fingerprint)
        keep(self, NUM_PARAMS, cfg.num_params)
        if cfg.robot:  # what the robot's description made of them: the model's facts
            keep(self, 'joints', list(cfg.joints))
            keep(self, 'hand', cfg.hand)
            keep(self, 'start', [float(v) for v in self.evaluator.built.start])
            if cfg.gains:
                keep(self, 'gains', list(cfg.gains))

    def _publish_model(self) -> None:
        engine = self.evaluator
        self.model_pub.publish(String(data=json.dumps(
            {'model': asdict(engine.cfg), 'fingerprint': engine.fingerprint})))

    def _set_introspection(self, value: str) -> None:
        self.service.configure_introspection(self.get_clock(), SERVICE_EVENTS.qos,
                                             INTROSPECTION_STATES[value])

    def _check_parameters(self, params) -> SetParametersResult:
        """Validate a change as a whole and apply it only if it is sound."""
        values = dict(self._values)
        for p in params:
            values[p.name] = p.value
        values = normalized(PARAMS, values)
        changed = {p.name for p in params}
        try:
            found = problems(PARAMS, values)
            if found:
                raise ParameterError('; '.join(found))
            cfg = self.model_of(values, changed)
            if changed & set(MODEL_PARAMS):
                self._set_model(cfg)
        except ValueError as exc:  # ParameterError, MujocoError
            return SetParametersResult(successful=False, reason=str(exc))
        self._values = values
        if changed & set(MODEL_PARAMS):
            self.get_logger().info(f'model parameters changed: {cfg}')
            self._publish_model()
        if 'introspection' in changed and self.evaluate_service is not None:
            self._set_introspection(values['introspection'])
        for fault in changed & {'drop_landings', 'stall_throws', 'refuse_ready'}:
            if self.stand_in is not None:
                self.stand_in.set_fault(fault, values[fault])
        if 'max_queued_streams' in changed:
            self._stream_quota.most = values['max_queued_streams']
        return SetParametersResult(successful=True)

    def _on_error(self, request, exc):
        """A request the service's thread could not handle: refused with the reason."""
        self.get_logger().error(f'an evaluate request failed: {exc!r}')
        return refusal(f'the simulator failed on this request: {type(exc).__name__}: {exc}')

    def _on_evaluate(self, request, reply) -> None:
        """Check a request and queue it for the worker; a refusal is answered at once.

        Its answer goes out once its rollouts are computed and, at real_time_factor
        > 0, have taken their time, and for publish=true once its throws have been
        streamed: the requester gets its answer after its throws, so what it publishes
        next (the learner's progress) follows them in every recording.
        """
        engine = self.evaluator  # once: the request is this model's throughout
        try:
            thetas = rows_of(request, engine.cfg.num_params, self._values['max_batch'])
            seeds = seeds_of(request, len(thetas))
            targets = contexts_of(request, len(thetas), CONTEXT_LENGTH,
                                  context_region_of(self._values))
            if request.publish and len(thetas) > self._values['max_publish_batch']:
                raise BadRequest(f'publish=true with {len(thetas)} vectors is over '
                                 f'max_publish_batch={self._values["max_publish_batch"]}')
            if request.publish and not self._stream_quota.take():
                raise BadRequest(f'{self._stream_quota.count} requests with publish=true are '
                                 f'already waiting to stream (max_queued_streams='
                                 f'{self._stream_quota.most}); send it again when one is answered')
        except BadRequest as exc:
            if not is_probe(request):  # refused quietly: a client's probe
                self.get_logger().warning(f'refused an evaluate request: {exc}')
            reply(refusal(str(exc)))
            return
        if seeds is None and engine.cfg.noisy and not self._said_unseeded:
            self._said_unseeded = True  # once: a client that sends none sends none again
            self.get_logger().warning('a request carries no seeds: this simulator is noisy '
                                      'and draws its own, so its answers cannot be reproduced')
        # One robot: each request's rollouts start when the previous request's ended,
        # and take steps * dt / real_time_factor of wall time each (none at 0).
        rate = self._values['real_time_factor']
        step_s = engine.cfg.dt / rate if rate > 0 else 0.0
        start = max(time.monotonic(), self._robot_free)
        self._robot_free = end = start + len(thetas) * engine.cfg.steps * step_s
        self.evaluations.submit(Job(engine, thetas, self._finished, publish=request.publish,
                                    seeds=seeds, targets=targets,
                                    answering=Answering(reply, step_s, start, end)))

    def _finished(self, job: Job) -> None:
        """A request computed (on the worker thread): its answer, with the model that
        computed it (a learner never mixes answers of two models), goes back now, after
        its throws are streamed, or at its robot's pace."""
        how = job.answering
        if job.error:
            if job.publish:
                self._stream_quota.give_back()
            how.reply(refusal(f'the simulator could not compute this request: {job.error}'))
            return
        got = job.result()
        response = answer_of(got.rewards, got.ball_final, job.engine.fingerprint, got.status,
                             got.why)
        if job.publish:
            self._streams.put((job, response))
        elif how.step_s > 0:
            self.evaluate_service.later(how.end, functools.partial(how.reply, response))
        else:
            how.reply(response)

    def _stream_worker(self) -> None:
        """Stream the published requests' throws in order, each from its start on, and
        answer each after its throws."""
        while not self._stopping.is_set():
            job = self._streams.get()
            if job is None:
                return
            job, response = job
            how, seeds, targets = job.answering, job.seeds, job.targets
            if self._stopping.wait(how.start - time.monotonic()):
                return
            for i, theta in enumerate(job.thetas):
                if self._stopping.is_set():
                    return  # a node going away answers no more
                self.publish_rollout(theta, how.step_s, job.engine,
                                     None if seeds is None else int(seeds[i]),
                                     None if targets is None else targets[i])
            self._stream_quota.give_back()
            how.reply(response)

    def destroy_node(self):
        # Stop the stream thread before the publishers go: a stream still running for a
        # requester that died (its request outlives it) would publish on destroyed handles.
        self._stopping.set()
        self._streams.put(None)
        self._worker.join(timeout=5.0)
        if self.stand_in is not None:
            self.stand_in.close()
        if self.evaluate_service is not None:
            self.evaluate_service.close()
        self.evaluations.close()
        return super().destroy_node()

    def publish_rollout(self, theta, step_s: float = 0.0, engine=None, seed=None,
                        target=None) -> None:
        """Stream one throw, one message per model step, stamped in model time; one that
        a safety stop ended, up to its stop; its markers show its own target (None: the
        model's).

        Each throw starts after the previous one ended, so stamps only increase
        even when throws are published faster than real time.
        """
        engine = engine or self.evaluator  # once: a parameter change swaps it whole
        cfg = engine.cfg
        now_ns = self.get_clock().now().nanoseconds
        start_ns = max(now_ns, self._next_stamp_ns)
        rollout = engine.rollout(theta, seed, target)
        stamps, joints, poses, markers = rollout_messages(
            rollout, start_ns, cfg.dt, cfg.target if target is None else tuple(target))
        if rollout.stopped_at is not None:
            shown = rollout.stopped_at + 1
            stamps, joints, poses, markers = (stamps[:shown], joints[:shown], poses[:shown],
                                              markers[:shown])
        start = time.monotonic()
        for k, (js, pose, marker) in enumerate(zip(joints, poses, markers)):
            if self._stopping.is_set():
                return
            self.joint_pub.publish(js)
            self.ball_pub.publish(pose)
            self.marker_pub.publish(marker)
            # paced at step_s; at 0, still hand the GIL to the executor at every step
            time.sleep(max(0.0, start + (k + 1) * step_s - time.monotonic()))
        self._next_stamp_ns = stamps[-1] + round(cfg.dt * 1e9)


def main(args=None, flag=None):
    return run_node(interface.NODE, ThrowSimNode, args=args, flag=flag)


if __name__ == '__main__':
    sys.exit(main())
