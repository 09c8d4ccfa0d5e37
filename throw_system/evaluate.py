"""`throw_eval`: the return and landing of policies, on a simulator or noise-free.

    throw_eval 10,20,30,40,50,60,70,80,90,100        # one θ, on /throw_sim/evaluate
    throw_eval --run results/gn_seed0_…              # a run folder's final policy
    throw_eval --file thetas.txt --rollouts 20       # each θ of a file (a line each), 20 rollouts
    throw_eval --run results/noisy_… --noise-free    # where it lands without the noise

One line per θ: its return (the mean, with a 95% interval, over --rollouts seeded
rollouts), where it lands and how far from the target; --json prints a JSON object per
line instead. On a noisy simulator each rollout draws from its own seed (0 … N-1 of
--seed's stream), so the same command gives the same answer. --noise-free computes the
throw in this process on the model (the run's, or the simulator's as its parameters say)
without noise or failures. Exit codes: 0 when every θ was evaluated, 1 when the
simulator did not answer or refused, 2 for bad arguments, files or run folders.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

# A file of θs or a result.json is read up to this size: enough for any run's record.
MAX_FILE_BYTES = 64 * 2 ** 20
# The seed stream of throw_eval's rollouts (throw_learner.algorithms.row_seeds), apart
# from a run's own.
EVAL_STREAM = 5


class InputError(ValueError):
    """A θ, file or run folder that cannot be used; its text is the whole story."""


def thetas_of_text(text: str, where: str) -> list[np.ndarray]:
    rows = []
    for number, line in enumerate(text.splitlines(), 1):
        line = line.split('#', 1)[0].replace(',', ' ').split()
        if not line:
            continue
        try:
            row = np.array([float(v) for v in line])
        except ValueError:
            raise InputError(f'{where}, line {number}: a θ is numbers (commas or spaces '
                             f'between), not {" ".join(line)[:60]!r}') from None
        if not np.isfinite(row).all():
            raise InputError(f'{where}, line {number}: a θ must be finite numbers')
        rows.append(row)
    return rows


def read_text(path: Path, what: str) -> str:
    from throw_learner.run_folder import read_small_file

    try:
        return read_small_file(path, what, MAX_FILE_BYTES)
    except ValueError as exc:
        raise InputError(str(exc)) from None


def run_policy(folder: str):
    """(final policy, the run's model or None) of a run folder's result.json."""
    from throw_sim.interface import config_of_facts

    from throw_learner.run_folder import RESULT_FILE, read_record

    path = Path(folder) / RESULT_FILE
    try:
        record = read_record(path)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    policy = record.get('final_mean')
    if not isinstance(policy, list) or not policy or \
            not all(isinstance(v, (int, float)) and math.isfinite(v) for v in policy):
        raise InputError(f'{path} holds no final policy (final_mean: finite numbers)')
    model = record.get('model')
    try:
        return np.array(policy, dtype=float), config_of_facts(model) if model else None
    except ValueError as exc:
        raise InputError(f'{path}: its model is not a throw model: {exc}') from None


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='throw_eval', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('thetas', nargs='*', metavar='THETA', help='a θ: numbers joined by commas')
    parser.add_argument('--file', help='a text file of θs, one a line')
    parser.add_argument('--run', help='a run folder: its final policy (and its model)')
    parser.add_argument('--service', default='/throw_sim/evaluate',
                        help='the EvaluatePolicy service (default /throw_sim/evaluate)')
    parser.add_argument('--rollouts', type=int, default=1, help='seeded rollouts a θ (default 1)')
    parser.add_argument('--seed', type=int, default=0, help='of the rollouts\' seeds (default 0)')
    parser.add_argument('--noise-free', action='store_true',
                        help='in this process, on the model without noise or failures')
    parser.add_argument('--json', action='store_true', help='a JSON object a line')
    parser.add_argument('--timeout', type=float, default=30.0,
                        help='seconds to wait for the simulator (default 30)')
    args = parser.parse_args(argv)
    if not 1 <= args.rollouts <= 10_000:
        parser.error(f'--rollouts must be 1 to 10000, got {args.rollouts}')
    if not 0 <= args.seed <= 2 ** 31 - 1 or not 0 < args.timeout <= 3600:
        parser.error('--seed must be 0 to 2^31-1 and --timeout 0 to 3600 s')
    if args.noise_free and args.rollouts > 1:
        parser.error('--noise-free throws each θ once: its rollouts are all alike')
    return parser, args


def gather(parser, args) -> tuple[list[np.ndarray], object]:
    """(θs, the run's model or None), or exit 2 naming what is wrong."""
    try:
        thetas = thetas_of_text('\n'.join(args.thetas), 'a θ argument')
        model = None
        if args.file:
            thetas += thetas_of_text(read_text(Path(args.file), 'file of θs'), args.file)
        if args.run:
            policy, model = run_policy(args.run)
            thetas.append(policy)
    except InputError as exc:
        parser.exit(2, f'throw_eval: {exc}\n')
    if not thetas:
        parser.error('give a θ, --file or --run')
    if len({len(t) for t in thetas}) != 1:
        parser.exit(2, f'throw_eval: the θs have {sorted({len(t) for t in thetas})} numbers: '
                       'one length for all\n')
    return thetas, model


def line_of(index: int, rewards, landing, failures: int, target, as_json: bool) -> str:
    """One θ's line: the mean return (± its 95% interval), landing and miss."""
    good = rewards[np.isfinite(rewards)]
    mean = float(np.mean(good)) if good.size else -math.inf
    half = None
    if good.size > 1:
        from scipy.stats import t

        half = float(t.ppf(0.975, good.size - 1) * np.std(good, ddof=1) / math.sqrt(good.size))
    miss = math.dist(landing, target) if landing is not None and target is not None else None
    if as_json:
        return json.dumps({'theta': index, 'return': mean if math.isfinite(mean) else None,
                           'ci95': half, 'rollouts': len(rewards), 'failures': failures,
                           'landing': None if landing is None else [float(v) for v in landing],
                           'miss': miss}, allow_nan=False)
    text = f'θ {index}: return {mean:.7g}'
    if half is not None:
        text += f' ± {half:.3g} (95%, {len(rewards)} rollouts)'
    if failures:
        text += f', {failures} of {len(rewards)} failed'
    if landing is not None:
        text += f', landing ({landing[0]:.4f}, {landing[1]:.4f}) m'
    if miss is not None:
        text += f', {miss * 1000:.3g} mm from the target ({target[0]:g}, {target[1]:g})'
    return text


def main(argv=None) -> int:
    parser, args = parse_args(sys.argv[1:] if argv is None else argv)
    thetas, model = gather(parser, args)
    if args.noise_free and model is not None:
        return noise_free(thetas, model, args)
    return on_simulator(thetas, model, args)


def noise_free(thetas, model, args) -> int:
    from throw_sim.engines import engine_for

    exact = replace(model, landing_noise=0.0, action_noise=0.0, failure_rate=0.0)
    try:
        engine = engine_for(exact, threads=1)
    except ValueError as exc:
        print(f'throw_eval: the model cannot be built here: {exc}', file=sys.stderr)
        return 2
    if len(thetas[0]) != exact.num_params:
        print(f'throw_eval: the model takes {exact.num_params} parameters, the θs have '
              f'{len(thetas[0])}', file=sys.stderr)
        return 2
    got = engine.evaluate(np.array(thetas))
    for i in range(len(thetas)):
        landing = None if got.failed[i] else got[1][i]
        print(line_of(i, got[0][i:i + 1], landing, int(got.failed[i]), exact.target, args.json),
              flush=True)
    return 0


def on_simulator(thetas, model, args) -> int:
    """Each θ on the simulator of args.service (or, --noise-free, on the model its
    parameters say, in this process)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from msg_utils.parameter_client import ParameterClient
    from msg_utils.params import ParameterError
    from msg_utils.spinner import Spinner
    from throw_contract.client import EvaluateClient, EvaluationError
    from throw_contract.names import server_node
    from throw_sim.interface import MODEL_PARAMS, config_from

    rclpy.init(args=[])
    node = rclpy.create_node('throw_eval')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = Spinner(executor)
    try:
        client = EvaluateClient(node, spinner, args.service, call_timeout=args.timeout)
        if not client.wait_for_service(args.timeout):
            print(f'throw_eval: {client.service} did not appear or answer within '
                  f'{args.timeout:g} s', file=sys.stderr)
            return 1
        values = ParameterClient(node, spinner, server_node(client.service)).read(
            MODEL_PARAMS, min(args.timeout, 5.0)) or {}
        try:
            served = config_from(values) if values.get('target') is not None else None
        except ParameterError:
            served = None
        if served is not None and len(thetas[0]) != served.num_params:
            print(f'throw_eval: {client.service} takes {served.num_params} parameters, the θs '
                  f'have {len(thetas[0])}', file=sys.stderr)
            return 2
        if args.noise_free:
            if served is None:
                print(f'throw_eval: {server_node(client.service)} does not say a throw model: '
                      'nothing to compute noise-free', file=sys.stderr)
                return 1
            return noise_free(thetas, served, args)
        target = (served or model).target if (served or model) is not None else None
        return rollouts(client, thetas, target, args, EvaluationError)
    except KeyboardInterrupt:
        return 0
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def rollouts(client, thetas, target, args, failure) -> int:
    """args.rollouts seeded rollouts of each θ on `client`'s server, a line each."""
    from throw_learner.algorithms import row_seeds

    n = args.rollouts
    for i, theta in enumerate(thetas):
        try:
            got = client.evaluate(np.repeat(theta[None], n, axis=0),
                                  seeds=row_seeds(args.seed, i * n, n, EVAL_STREAM))
        except failure as exc:
            print(f'throw_eval: θ {i}: {exc}', file=sys.stderr)
            return 1
        ok = ~got.failed & np.isfinite(got[1]).all(axis=1)
        landing = got[1][ok].mean(axis=0) if ok.any() else None
        print(line_of(i, got[0], landing, int(got.failed.sum()), target, args.json), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
