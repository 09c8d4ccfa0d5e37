"""`make demo`: simulator, recorder and learner as three ROS 2 processes over DDS.

This is what launch/demo.launch.py does on a ROS 2 install, for the PyPI platform
that has no `launch`; keep the two in step. The recorder is subscribed before the
learner starts, so the bag holds the whole run. Extra arguments are learner
parameters, e.g.
    python -m throw_learner.demo -p algorithm:=pg -p alpha:=0.4
"""
from __future__ import annotations

import argparse
import signal
import sys
import time

from msg_utils.qos import SYSTEM_TOPICS
from throw_learner.processes import MissingExecutable, NodeProcess
from throw_learner.results import default_run_name


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='make demo ARGS=...', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('-p', dest='params', action='append', default=[], metavar='NAME:=VALUE',
                        help='a throw_learner parameter (repeatable)')
    parser.add_argument('--results', default='results', help='results folder (default results)')
    parser.add_argument('--bags', default='bags', help='bag folder (default bags)')
    parser.add_argument('--no-record', action='store_true', help='run without the recorder')
    parser.add_argument('--compression', default='none', choices=('none', 'zstd', 'lz4'),
                        help='MCAP chunk compression of the bag (default none, as rosbag2)')
    args = parser.parse_args(argv)
    for p in args.params:
        if ':=' not in p:
            parser.error(f'parameter {p!r} is not of the form NAME:=VALUE')
    return args


def wait_for_recorder(timeout: float = 20.0) -> bool:
    """True once the recorder subscribes to every topic of the system."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('demo_watch')
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(any(i.node_name == 'throw_record' for i in
                       node.get_subscriptions_info_by_topic(t)) for t in SYSTEM_TOPICS):
                return True
            time.sleep(0.05)
        return False
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    learner_params = dict(p.split(':=', 1) for p in args.params)
    name = learner_params.get('run_name') or default_run_name(
        learner_params.get('algorithm', 'em'), int(learner_params.get('seed', 0)))
    shared = {'output_dir': args.results, 'run_name': name, 'publish_mean': True}
    if not args.no_record:
        shared['bag'] = f'{args.bags}/{name}'
    learner_params = {**shared, **learner_params}
    children = []

    def forward(signum, _frame):
        # The nodes run in sessions of their own, so a signal reaches each exactly
        # once, from here; the learner then writes its partial results.
        for child in children:
            if child.proc.poll() is None:
                child.proc.send_signal(signum)

    signal.signal(signal.SIGINT, forward)
    signal.signal(signal.SIGTERM, forward)
    codes = {}
    try:
        sim = NodeProcess('throw_sim')
        children.append(sim)
        with sim:
            recorder = None
            if not args.no_record:
                recorder = NodeProcess('throw_record', {'bag_dir': args.bags, 'run_name': name,
                                                        'results': f'{args.results}/{name}',
                                                        'compression': args.compression})
                children.append(recorder)
                if not wait_for_recorder():
                    print('demo: the recorder did not subscribe in time', file=sys.stderr)
                    return 1
            learner = NodeProcess('throw_learner', learner_params)
            children.append(learner)
            with learner:
                codes['throw_learner'] = learner.wait()
            if recorder is not None:
                codes['throw_record'] = recorder.stop(signal.SIGINT, timeout=30)
            codes['throw_sim'] = sim.stop(signal.SIGINT)
    except MissingExecutable as exc:
        print(f'demo: {exc}', file=sys.stderr)
        return 1
    print('demo: ' + ', '.join(f'{k} exited {v}' for k, v in codes.items()))
    if not args.no_record:
        print(f'demo: results in {args.results}/{name}, bag in {args.bags}/{name} '
              f'(try: throw_replay info {args.bags}/{name})')
    return max(codes.values())


if __name__ == '__main__':
    sys.exit(main())
