"""The simulator's evaluate service behind the same evaluate() as the in-process model."""
from __future__ import annotations

import time

import numpy as np
from rcl_interfaces.srv import GetParameters
from rclpy.parameter import parameter_value_to_python

from ball_throw_interfaces.srv import EvaluatePolicy
from msg_utils import qos
from msg_utils.batch import from_float64_array, to_float64_array
from msg_utils.params import ParameterError
from throw_sim.interface import MODEL_PARAMS, config_from
from throw_sim.model import ThrowConfig


class EvaluationError(RuntimeError):
    """The simulator refused a request, vanished, or did not answer in time."""


class Interrupted(Exception):
    """interrupted() turned true (SIGINT/SIGTERM) while waiting."""


class RosEvaluator:
    """Calls <service> (ball_throw_interfaces/srv/EvaluatePolicy) synchronously.

    Waiting is done by spinning the caller's executor once at a time until the
    future completes: the notes measured this at ~0.3 ms a call, where
    spin_until_future_complete costs 20-100x more.
    """

    def __init__(self, node, executor, service_name: str, call_timeout: float,
                 interrupted=lambda: False):
        self.node = node
        self.interrupted = interrupted
        self.executor = executor
        self.service_name = node.resolve_service_name(service_name)
        self.call_timeout = float(call_timeout)
        self.client = node.create_client(EvaluatePolicy, service_name, qos_profile=qos.SERVICE)

    def wait_for_service(self, timeout: float) -> bool:
        return self.wait_until(self.client.service_is_ready, timeout)

    def wait_until(self, condition, timeout: float) -> bool:
        """Spin until condition() holds (True) or timeout passes (False)."""
        deadline = time.monotonic() + timeout
        while not condition():
            if self.interrupted():
                raise Interrupted()
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.05)
        return True

    def call(self, client, request, what: str):
        """Send request on client and spin until the answer comes, or raise after call_timeout."""
        future = client.call_async(request)
        deadline = time.monotonic() + self.call_timeout
        while not future.done():
            if self.interrupted():
                client.remove_pending_request(future)
                raise Interrupted()
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                client.remove_pending_request(future)
                raise EvaluationError(f'{what} got no answer within {self.call_timeout} s')
            self.executor.spin_once(timeout_sec=min(remaining, 0.5))
        return future.result()

    def evaluate(self, thetas, publish: bool = False):
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        request = EvaluatePolicy.Request(num_params=thetas.shape[1], publish=publish)
        request.thetas = to_float64_array(thetas.ravel())
        response = self.call(self.client, request, self.service_name)
        if not response.success:
            raise EvaluationError(f'{self.service_name} refused the request: {response.message}')
        rewards = from_float64_array(response.rewards)
        ball = from_float64_array(response.ball_final).reshape(-1, 2)
        if rewards.size != len(thetas):
            raise EvaluationError(f'{self.service_name} answered {rewards.size} rewards '
                                  f'for {len(thetas)} vectors')
        return rewards, ball

    def model_config(self, timeout: float = 2.0) -> ThrowConfig | None:
        """The simulator's model, read from its parameters (None if they cannot be read).

        The server node is the service's namespace: /throw_sim/evaluate -> /throw_sim.
        """
        server = self.service_name.rsplit('/', 1)[0] or '/'
        client = self.node.create_client(GetParameters, f'{server}/get_parameters')
        try:
            if not self.wait_until(client.service_is_ready, timeout):
                return None
            response = self.call(client, GetParameters.Request(names=list(MODEL_PARAMS)), server)
            return config_from(dict(zip(MODEL_PARAMS, (parameter_value_to_python(v)
                                                       for v in response.values))))
        except (EvaluationError, ParameterError):
            return None
        finally:
            self.node.destroy_client(client)
