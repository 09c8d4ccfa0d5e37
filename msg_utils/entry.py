"""The console entry point of every node: the signal flag first, then the heavy imports.

`throw_sim --help` (or -h) prints the node's usage and parameter table and exits 0
without starting anything.
"""
from __future__ import annotations

import importlib
import sys

from msg_utils.discovery import see_the_whole_graph
from msg_utils.signals import SignalFlag


def wants_help(args: list[str]) -> bool:
    """-h or --help among a node's own arguments (those after --ros-args are ROS's)."""
    own = args[:args.index('--ros-args')] if '--ros-args' in args else args
    return bool({'-h', '--help'} & set(own))


def node_entry(module: str, reads_graph: bool = False, **wired: str):
    """The console-script function of the node whose main(flag=...) lives in `module`,
    which also holds its PARAMS table and, as its docstring, what it does. A node that
    reads_graph (lists services or topics, or looks at who subscribes) is a super
    client behind a discovery server (msg_utils.discovery). `wired`: keyword arguments
    of its main, each 'module:attribute', imported only when the node runs (what a
    higher layer hands a node of a lower one)."""
    def main() -> int:
        flag = SignalFlag().install()
        import msg_utils.process_setup  # noqa: F401  (before the node's numpy)
        if reads_graph:
            see_the_whole_graph()
        node = importlib.import_module(module)
        if wants_help(sys.argv[1:]):
            from msg_utils.params import help_text

            print(help_text(sys.argv[0].rsplit('/', 1)[-1], node.__doc__ or '', node.PARAMS))
            return 0
        given = {}
        for name, where in wired.items():
            place, attribute = where.split(':')
            given[name] = getattr(importlib.import_module(place), attribute)
        return node.main(flag=flag, **given)

    return main
