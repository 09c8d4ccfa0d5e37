"""The one main() of every node: init, build, work, and a clean exit whatever happens."""
from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException

from msg_utils.params import ParameterError


def run_node(prog: str, make_node, work=None, args=None, ros_signal_handlers=True) -> int:
    """Exit code of running make_node() with work(node) (default: spin until shut down).

    Bad parameters give a one-line message and 2; SIGINT/SIGTERM end in 0; the node
    is destroyed and rclpy shut down on every path. A node that must finish work
    after a signal (the recorder drains its queues) handles signals itself, with
    ros_signal_handlers=False, so the context stays usable until it is done.
    """
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=args, signal_handler_options=(
        SignalHandlerOptions.ALL if ros_signal_handlers else SignalHandlerOptions.NO))
    node = None
    try:
        node = make_node()
        if work is None:
            rclpy.spin(node)
            return 0
        return work(node)
    except ParameterError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
