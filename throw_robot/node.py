"""throw_robot: the EvaluatePolicy contract served by throwing each row on one robot,
through its own interfaces (docs/robot.md): a trajectory_msgs/JointTrajectory out on
joint_trajectory, sensor_msgs/JointState in on joint_states, a geometry_msgs/PointStamped
landing in on ball_landing, and std_msgs/Bool on ready between throws.

Thin by design: the throw's arithmetic is throws.py's, what the robot says is link.py's;
a request is checked as the contract says and its rows thrown one at a time by a thread
of its own, so that probes and parameter reads are answered meanwhile.
"""
from __future__ import annotations

import queue
import sys
import threading

import numpy as np
from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from trajectory_msgs.msg import JointTrajectory

from ball_throw_interfaces.srv import EvaluatePolicy
from msg_utils import qos
from msg_utils.node_main import run_node
from msg_utils.off_executor import ThreadedService
from msg_utils.params import ParameterError, declare_all, given, keep, normalized, problems
from msg_utils.trajectories import trajectory_msg
from throw_contract.evaluate import (BadRequest, answer_of, contexts_of, is_probe, refusal,
                                     rows_of, seeds_of)
from throw_contract.names import (BALL_LANDING, EVALUATE, FINGERPRINT, JOINT_STATES,
                                  JOINT_TRAJECTORY, MODEL_PARAMETERS, NUM_PARAMS, READY)
from throw_protocols import FAILED, JOINT_LIMIT, OK
from throw_robot import interface, throws
from throw_robot.link import RobotLink

PARAMS = interface.PARAMS
# A row the robot was not ready for: the request's rows after it are not thrown (answered
# failed at once), so that a robot gone costs one ready_timeout a request, not one a row.
NOT_READY = 'the robot did not say it is ready'


class ThrowRobotNode(Node):
    def __init__(self, **kwargs):
        super().__init__(interface.NODE, **kwargs)
        self._values = declare_all(self, interface.PARAMS)
        computed = sorted({FINGERPRINT, NUM_PARAMS, MODEL_PARAMETERS} & given(self))
        if computed:
            raise ParameterError(f'{", ".join(computed)}: computed by the node, not given')
        self.task = interface.task_of(self._values)
        self.fingerprint = interface.fingerprint(self._values)
        keep(self, NUM_PARAMS, self.task.num_params)
        keep(self, FINGERPRINT, self.fingerprint)
        self.add_on_set_parameters_callback(self._check_parameters)
        self.link = RobotLink(self.task.joints, self.get_clock())
        self.trajectory_pub = self.create_publisher(JointTrajectory, JOINT_TRAJECTORY.name,
                                                    JOINT_TRAJECTORY.qos)
        self.create_subscription(JointState, JOINT_STATES.name, self.link.on_joint_state,
                                 JOINT_STATES.qos)
        self.create_subscription(PointStamped, BALL_LANDING.name, self.link.on_landing,
                                 BALL_LANDING.qos)
        self.create_subscription(Bool, READY.name, self.link.on_ready, READY.qos)
        self._stopping = threading.Event()
        self._jobs = queue.Queue()
        self._back_sent = 0  # when the last trajectory back to the start went out, ns
        self._thrower = threading.Thread(target=self._throw_jobs, name='throws', daemon=True)
        self._thrower.start()
        self.evaluate_service = ThreadedService(self, EvaluatePolicy, EVALUATE,
                                                self._on_evaluate, qos.SERVICE,
                                                on_error=self._on_error)
        self.get_logger().info(
            f'serving {self.resolve_service_name(EVALUATE)} on the robot: '
            f'{self.task.num_params} parameters per vector ({", ".join(self.task.joints)}), '
            f'trajectories on {self.resolve_topic_name(JOINT_TRAJECTORY.name)}, target '
            f'{self.task.cfg.target}, pace {self._values["pace"]:g}')

    def _check_parameters(self, params) -> SetParametersResult:
        values = normalized(interface.PARAMS, {**self._values, **{p.name: p.value for p in params}})
        found = problems(interface.PARAMS, values)
        if found:
            return SetParametersResult(successful=False, reason='; '.join(found))
        self._values = values
        return SetParametersResult(successful=True)

    def _on_error(self, request, exc):
        self.get_logger().error(f'an evaluate request failed: {exc!r}')
        return refusal(f'throw_robot failed on this request: {type(exc).__name__}: {exc}')

    def _on_evaluate(self, request, reply) -> None:
        """Check a request as the contract says; queue its rows for the robot."""
        try:
            thetas = rows_of(request, self.task.num_params, self._values['max_batch'])
            seeds_of(request, len(thetas))  # a robot draws nothing: checked, not used
            contexts_of(request, len(thetas), 0, [])
            if request.publish:
                raise BadRequest('publish=true: a robot\'s throws are its joint states and '
                                 'landings, streamed with every row already')
        except BadRequest as exc:
            if not is_probe(request):
                self.get_logger().warning(f'refused an evaluate request: {exc}')
            reply(refusal(str(exc)))
            return
        self._jobs.put((thetas, reply))

    def _throw_jobs(self) -> None:
        while not self._stopping.is_set():
            job = self._jobs.get()
            if job is None:
                return
            thetas, reply = job
            rows, not_ready = [], None
            for theta in thetas:
                if self._stopping.is_set():
                    return  # going away: no answer, as a simulator killed gives none
                if not_ready is not None:  # not the robot's to throw now
                    rows.append(self.failed(f'not thrown: {not_ready}', quiet=True))
                    continue
                rows.append(self.throw_row(theta))
                if rows[-1][3].startswith(NOT_READY):
                    not_ready = rows[-1][3]
            rewards, landings, status, why = (list(c) for c in zip(*rows))
            reply(answer_of(np.array(rewards), np.array(landings), self.fingerprint,
                            np.array(status, dtype=np.uint8), why))

    # ---- one row ----

    def throw_row(self, theta) -> tuple[float, tuple, int, str]:
        """(return, landing, status, why) of one throw of θ on the robot; the robot is
        sent back to the start after it, whatever happened."""
        v, link = self._values, self.link
        wait_until = link.now() + round(v['ready_timeout'] * 1e9)
        if not link.wait(lambda: link.ready_since(self._back_sent), wait_until,
                         self._stopping.is_set):
            self.send_back()
            return self.failed(f'{NOT_READY} within {v["ready_timeout"]:g} s (ready: at the '
                               'start, still, the ball in the hand)')
        try:
            return self._throw(theta)
        finally:
            link.end()
            self.send_back()

    def _throw(self, theta) -> tuple[float, tuple, int, str]:
        v, link, task = self._values, self.link, self.task
        pace = v['pace']
        start = link.now() + round(v['start_delay'] * 1e9)
        window = task.window(start, pace)
        link.begin(window, start)
        times, positions, velocities = throws.throw_points(task, theta)
        if not (np.isfinite(positions).all() and np.isfinite(velocities).all()):
            return self.failed('the DMP of this θ overflows: no trajectory to send')
        self.trajectory_pub.publish(trajectory_msg(task.names, times, positions, velocities,
                                                   start))
        done = link.wait(lambda: link.last_stamp is not None and link.last_stamp >= window[1],
                         window[1] + round(v['joint_state_timeout'] * 1e9), self._stopping.is_set)
        stamps, measured, efforts = link.throw_states()
        problem = throws.coverage_problem(stamps, window, task.step_seconds(pace) * 1e9)
        if problem or not done:
            return self.failed(problem or 'the joint states stopped before the throw\'s end')
        problem = throws.limit_problem(task, measured, v['position_limits'])
        if problem:
            return self.failed(problem, JOINT_LIMIT)
        problem = throws.numbers_problem(measured, efforts, None)
        if problem:
            return self.failed(problem)
        if efforts is None:
            return self.failed('the joint states carry no efforts (effort[]) of the joints: '
                               'the return\'s effort term cannot be measured')
        if not link.wait(lambda: bool(link.landings), window[1] + round(
                v['landing_timeout'] * 1e9), self._stopping.is_set):
            return self.failed(f'no landing on {self.resolve_topic_name(BALL_LANDING.name)} '
                               f'within {v["landing_timeout"]:g} s of the throw\'s end')
        _stamp, frame, x, y = link.landings[0]
        if frame != v['landing_frame']:
            return self.failed(f'the landing came in frame {frame!r}, not {v["landing_frame"]!r} '
                               '(landing_frame)')
        problem = throws.numbers_problem(measured, None, (x, y))
        if problem:
            return self.failed(problem)
        effort = throws.effort_of(efforts, task.cfg.steps)
        return throws.return_of(task.cfg, effort, (x, y)), (x, y), OK, ''

    def failed(self, why: str, status: int = FAILED, quiet=False) -> tuple[float, tuple, int, str]:
        if not quiet:
            self.get_logger().warning(f'a throw failed: {why}')
        return -np.inf, (np.nan, np.nan), status, why

    def send_back(self) -> None:
        """A trajectory from the last angles heard back to the start."""
        here = self.link.here if self.link.here is not None else self.task.start
        times, positions, velocities = throws.back_points(self.task, here,
                                                          self._values['return_time'])
        self._back_sent = self.link.now()
        self.trajectory_pub.publish(trajectory_msg(self.task.names, times, positions,
                                                   velocities))

    def destroy_node(self):
        self._stopping.set()
        self._jobs.put(None)
        self._thrower.join(timeout=5.0)
        self.evaluate_service.close()
        return super().destroy_node()


def main(args=None, flag=None):
    return run_node(interface.NODE, ThrowRobotNode, args=args, flag=flag)


if __name__ == '__main__':
    sys.exit(main())
