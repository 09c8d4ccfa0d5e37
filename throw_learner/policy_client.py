"""`throw_at`: ask a served contextual policy (throw_policy) for targets, and throw each
on the simulator.

    throw_at 2.13,0.87 1.62,0.71 [--service /throw_policy/throw_at]

Prints, for each target, where the ball landed and how far from the target, beside
where the policy's model said it would land. Exit codes: 0 when every throw was
answered, 1 when one failed or the service did not answer, 2 for bad arguments.
"""
from __future__ import annotations

import argparse
import math
import sys

# What one throw may take: a simulator's rollout is milliseconds, a real robot's seconds.
THROW_TIMEOUT = 60.0


def target_of(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(',')]
    except ValueError:
        raise argparse.ArgumentTypeError(f'a target is numbers joined by commas (x,y), not '
                                         f'{text!r}') from None
    if not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f'a target is finite numbers, not {text!r}')
    return values


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='throw_at',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('targets', nargs='+', type=target_of, metavar='X,Y')
    parser.add_argument('--service', default='/throw_policy/throw_at',
                        help='the ThrowAt service (default /throw_policy/throw_at)')
    parser.add_argument('--wait', type=float, default=30.0, metavar='S',
                        help='seconds to wait for the service to answer (default 30)')
    args = parser.parse_args(argv)
    from rclpy.validate_full_topic_name import validate_full_topic_name

    try:
        validate_full_topic_name(args.service)
    except Exception as exc:  # noqa: BLE001 - rclpy's InvalidServiceNameException and kin
        parser.error(f'--service {args.service!r} is not a service name: '
                     f'{" ".join(str(exc).split())}')
    if not args.wait > 0:
        parser.error(f'--wait must be positive, got {args.wait}')
    return args


def describe(target, response) -> str:
    shown = ', '.join(f'{v:.3f}' for v in target)
    if not response.success:
        return f'target ({shown}): not thrown: {response.message}'
    landing, predicted = list(response.landing), list(response.predicted_landing)
    error = math.dist(landing, target)
    said = f'target ({shown}): landed ({", ".join(f"{v:.4f}" for v in landing)}), ' \
        f'{1000 * error:.1f} mm from it'
    if predicted:
        said += f'; predicted ({", ".join(f"{v:.4f}" for v in predicted)})'
    return said


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from ball_throw_interfaces.srv import ThrowAt
    from msg_utils import qos
    from msg_utils.answers import ONCE, first_answer

    rclpy.init()
    node = rclpy.create_node('throw_at')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    client = node.create_client(ThrowAt, args.service, qos_profile=qos.SERVICE)

    def ask(request, timeout, every=0.5):
        return first_answer(lambda: client.call_async(request),
                            lambda s: executor.spin_once(timeout_sec=s), timeout, every,
                            withdraw=client.remove_pending_request)
    try:
        # an empty target is refused at once: safe to send again until one is answered,
        # after which the throws, each sent once, are answered
        if ask(ThrowAt.Request(), args.wait) is None:
            print(f'throw_at: {args.service} did not answer within {args.wait:g} s',
                  file=sys.stderr)
            return 1
        failed = False
        for target in args.targets:
            got = ask(ThrowAt.Request(target=target, throw_on_simulator=True), THROW_TIMEOUT,
                      ONCE)
            if got is None:
                print(f'throw_at: no answer for {target} within {THROW_TIMEOUT:g} s',
                      file=sys.stderr)
                return 1
            failed |= not got.success
            print(describe(target, got), flush=True)
        return 1 if failed else 0
    except KeyboardInterrupt:
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
