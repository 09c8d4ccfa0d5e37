"""The one main() of every node: init, build, work, and a clean exit whatever happens."""
from __future__ import annotations

import signal
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from msg_utils.params import ParameterError


class StopRequest:
    """Set by SIGINT/SIGTERM; nodes look at it between units of work.

    A KeyboardInterrupt can land anywhere, even half-way through rclpy's own
    bookkeeping; a flag is looked at only where stopping is safe, and the context
    stays valid so a node can still finish its work (write results, close a bag).
    """

    def __init__(self):
        self.signum = None

    def __call__(self) -> bool:
        return self.signum is not None

    __bool__ = __call__

    def install(self):
        def handler(signum, _frame):
            self.signum = signum

        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGTERM, handler)
        return self


def spin_until_stopped(node, stop: StopRequest) -> int:
    executor = node.executor or SingleThreadedExecutor()
    if node.executor is None:
        executor.add_node(node)
    while not stop:
        executor.spin_once(timeout_sec=0.1)
    return 0


def run_node(prog: str, make_node, work=spin_until_stopped, args=None) -> int:
    """Exit code of running work(make_node(), stop) (default: spin until a signal).

    Bad parameters give a one-line message and 2; SIGINT/SIGTERM end in 0; the node
    is destroyed and rclpy shut down on every path.
    """
    from rclpy.impl.implementation_singleton import rclpy_implementation

    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except rclpy_implementation.RCLError as exc:
        # rcl refuses arguments it cannot parse, e.g. `-p name:=` with no value
        reason = str(exc).split(', at ')[0]
        print(f'{prog}: bad ROS arguments: {reason}', file=sys.stderr)
        return 2
    stop = StopRequest().install()
    node = None
    try:
        node = make_node()
        return work(node, stop)
    except ParameterError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
