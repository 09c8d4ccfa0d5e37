"""Run a learning goal on the learner's action server, and follow it.

    throw_sim &
    throw_learner --ros-args -p serve:=true &
    python examples/send_goal.py --algorithm gn --seed 3 --iterations 30

Prints one line per iteration (the goal's feedback) and the result.
"""
import argparse
import sys

import rclpy
from ball_throw_interfaces.action import Learn

from throw_learner.interface import GOAL_PARAMS
from throw_learner.learn_client import LearnClient


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--algorithm', default='em')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--iterations', type=int, default=100)
    parser.add_argument('--run-name', default='', help='the run folder (default: a new name)')
    parser.add_argument('--server', default='/throw_learner/learn')
    args = parser.parse_args(argv)
    # the goal's fields are checked as the server checks them: a value out of a field's
    # range would not even fit the message
    specs = {spec.name: spec for spec in GOAL_PARAMS}
    given = {'seed': args.seed, 'max_iterations': args.iterations, 'run_name': args.run_name}
    for name, value in given.items():
        if specs[name].check(value):
            parser.error(specs[name].check(value))
    from rclpy.validate_full_topic_name import validate_full_topic_name

    try:
        validate_full_topic_name(args.server)
    except Exception as exc:  # noqa: BLE001 - rclpy's InvalidTopicNameException and kin
        parser.error(f'--server {args.server!r} is not an action name: '
                     f'{" ".join(str(exc).split())}')
    rclpy.init()
    node = rclpy.create_node('send_goal')
    client = LearnClient(node, args.server)
    try:
        # ready() sends a probe goal (an empty algorithm, which runs nothing) until it is
        # answered, then asks for its result and cancels it: the first responses to a new
        # client can be lost, and a real goal must be sent only once.
        if not client.ready(timeout=30):
            print(f'no action server {args.server} answered', file=sys.stderr)
            return 1

        def show(feedback):
            p = feedback.feedback.progress
            print(f'iteration {p.iteration}: average return {p.mean_return:.6g}', flush=True)

        goal = Learn.Goal(algorithm=args.algorithm, seed=args.seed,
                          max_iterations=args.iterations, run_name=args.run_name)
        handle = client.send(goal, feedback_callback=show)
        answer = client.result(handle, timeout=3600) if handle is not None else None
        if answer is None:
            print('the goal was not answered', file=sys.stderr)
            return 1
        result = answer.result
        print(f'{result.status}: {result.iterations} iterations, {result.evaluations} rollouts, '
              f'final policy return {result.final_policy_return:.6g}, run folder {result.run_dir}'
              + (f' ({result.message})' if result.message else ''))
        return 0 if result.status in ('converged', 'max_iterations') else 1
    finally:
        client.close()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
