"""An EvaluatePolicy server that serves the default model's exact returns and
parameters, as throw_sim does, but misbehaves in one way. Run as a process:
    python test/misbehaving_server.py MODE [--ros-args -r __ns:=/bad]
MODE: hang (answers nothing, probes included), no-parameters (no parameter services),
short (one reward too few), nan or inf (the first reward), short-ball (one ball_final
entry too few), nan-ball (the first ball_final NaN, its return finite)."""
import sys

from rclpy.node import Node
from rclpy.task import Future

from ball_throw_interfaces.srv import EvaluatePolicy
from msg_utils.arrays import to_float64_array
from msg_utils.node_main import run_node
from throw_contract.evaluate import BadRequest, rows_of
from throw_sim.interface import PARAMS
from throw_sim.model import NUM_PARAMS, BatchEvaluator, ThrowConfig, model_fingerprint

MODES = ('hang', 'no-parameters', 'short', 'nan', 'inf', 'short-ball', 'nan-ball')


class Misbehaving(Node):
    def __init__(self, mode):
        super().__init__('bad', start_parameter_services=mode != 'no-parameters')
        self.mode = mode
        for spec in PARAMS:
            self.declare_parameter(spec.name, spec.default)
        self.evaluator = BatchEvaluator()
        self.create_service(EvaluatePolicy, '~/evaluate', self.on_evaluate)

    async def on_evaluate(self, request, response):
        if self.mode == 'hang':
            await Future()  # never done: no answer ever goes out
        try:
            thetas = rows_of(request, NUM_PARAMS, 10_000)
        except BadRequest as exc:
            response.success, response.message = False, str(exc)
            return response
        rewards, ball = self.evaluator.evaluate(thetas)
        ball = ball.ravel()
        if self.mode == 'short':
            rewards = rewards[:-1]
        elif self.mode in ('nan', 'inf'):
            rewards[0] = float(self.mode)
        elif self.mode == 'short-ball':
            ball = ball[:-1]
        elif self.mode == 'nan-ball':
            ball[0] = float('nan')
        response.success, response.message = True, model_fingerprint(ThrowConfig())
        response.rewards, response.ball_final = to_float64_array(rewards), to_float64_array(ball)
        return response


if __name__ == '__main__':
    mode = sys.argv[1]
    assert mode in MODES, f'MODE is one of {MODES}'
    sys.exit(run_node('bad', lambda: Misbehaving(mode), args=[sys.argv[0], *sys.argv[2:]]))
