"""The one main() of every node: init, build, work, and a clean exit whatever happens."""
from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException

from msg_utils.params import ParameterError


def run_node(prog: str, make_node, work=None, args=None) -> int:
    """Exit code of running make_node() with work(node) (default: spin until shut down).

    Bad parameters give a one-line message and 2; SIGINT/SIGTERM end in 0; the node
    is destroyed and rclpy shut down on every path.
    """
    rclpy.init(args=args)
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
