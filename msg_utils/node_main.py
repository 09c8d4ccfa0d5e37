"""The one main() of every node: init, build, work, and a clean exit whatever happens.

Exit codes: 0 when the node's work ended (or a signal ended it), 1 when the work
failed (the node says why), 2 for bad parameters or arguments.
"""
from __future__ import annotations

import os
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from msg_utils.discovery import SERVER_VARIABLE, server_list_problem
from msg_utils.params import ParameterError
from msg_utils.signals import SignalFlag

EXIT_OK, EXIT_FAILED, EXIT_BAD_PARAMETERS = 0, 1, 2


def spin_until_signalled(node, flag: SignalFlag, executor=None):
    """Spin node until flag is raised; returns the executor, which the caller may go
    on spinning (a node holds its executor only through a weak reference).

    A signal wakes the executor (flag.wake_on_signal), so it waits up to a second at a
    time: every timed wait costs rclpy's executor ~0.6 ms of CPU, and a fleet of idle
    simulators polling ten times a second spent a tenth of a core on it."""
    if executor is None:
        executor = SingleThreadedExecutor()
        executor.add_node(node)
    flag.wake_on_signal(node.create_guard_condition(lambda: None).trigger)
    while not flag.raised():
        executor.spin_once(timeout_sec=1.0)
    return executor


def spin(node, flag: SignalFlag) -> int:
    spin_until_signalled(node, flag)
    return EXIT_OK


def run_node(prog: str, make_node, work=spin, args=None, flag: SignalFlag | None = None) -> int:
    """Exit code of running work(make_node(), flag) (default: spin until a signal).

    Bad parameters give a one-line message and 2; SIGINT/SIGTERM end in 0; the node
    is destroyed and rclpy shut down on every path. `flag` is the one the console
    entry point installed before importing the node (see msg_utils.signals).
    """
    from rclpy.impl.implementation_singleton import rclpy_implementation

    flag = flag or SignalFlag().install()
    servers = os.environ.get(SERVER_VARIABLE)
    if servers and server_list_problem(servers):  # empty: no server, as Fast DDS reads it
        print(f'{prog}: {SERVER_VARIABLE}={servers}: {server_list_problem(servers)}',
              file=sys.stderr)
        return EXIT_BAD_PARAMETERS
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except rclpy_implementation.RCLError as exc:
        # rcl refuses arguments it cannot parse, e.g. `-p name:=` with no value
        reason = str(exc).split(', at ')[0]
        print(f'{prog}: bad ROS arguments: {reason}', file=sys.stderr)
        return EXIT_BAD_PARAMETERS
    node = None
    try:
        node = make_node()
        return work(node, flag)
    except ParameterError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return EXIT_BAD_PARAMETERS
    except (KeyboardInterrupt, ExternalShutdownException):
        return EXIT_OK
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
