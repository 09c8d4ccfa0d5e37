"""`make demo`: the simulator and the learner as two ROS 2 processes talking over DDS.

This is what launch/demo.launch.py does on a ROS 2 install, for the PyPI platform
that has no `launch`. Extra arguments are learner parameters, e.g.
    python -m throw_learner.demo -p algorithm:=pg -p alpha:=0.4
"""
from __future__ import annotations

import argparse
import signal
import sys

from throw_learner.processes import MissingExecutable, NodeProcess


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='make demo ARGS=...', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('-p', dest='params', action='append', default=[], metavar='NAME:=VALUE',
                        help='a throw_learner parameter (repeatable)')
    args = parser.parse_args(argv)
    for p in args.params:
        if ':=' not in p:
            parser.error(f'parameter {p!r} is not of the form NAME:=VALUE')
    return args


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    learner_args = [a for p in args.params for a in ('-p', p)]
    children = []

    def forward(signum, _frame):
        # The nodes run in sessions of their own, so a signal reaches each exactly
        # once, from here; the learner then writes its partial results.
        for child in children:
            if child.proc.poll() is None:
                child.proc.send_signal(signum)

    signal.signal(signal.SIGINT, forward)
    signal.signal(signal.SIGTERM, forward)
    try:
        sim = NodeProcess('throw_sim')
        children.append(sim)
        with sim:
            learner = NodeProcess('throw_learner', extra_args=learner_args)
            children.append(learner)
            with learner:
                learner_code = learner.wait()
            sim_code = sim.stop(signal.SIGINT)
    except MissingExecutable as exc:
        print(f'demo: {exc}', file=sys.stderr)
        return 1
    print(f'demo: throw_learner exited {learner_code}, throw_sim exited {sim_code}')
    return learner_code or sim_code


if __name__ == '__main__':
    sys.exit(main())
