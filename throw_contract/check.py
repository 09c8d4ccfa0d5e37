"""`throw_check SERVICE`: does an EvaluatePolicy server keep the contract?

    throw_check /throw_sim/evaluate
    throw_check /my_sim/evaluate --rows 16 --scale 1.0

Checks a running server against every rule of docs/contract.md, as Gymnasium's
check_env checks an environment: one line per rule, PASS or FAIL with the evidence
(or ---- where a rule cannot be judged because one it rests on failed), then the
round trip and the throughput measured. Exit 0 only if every rule passes, 1 if one
fails, 2 for bad arguments or a server that never answers.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from dataclasses import dataclass

import numpy as np

from throw_contract.names import (CONTEXT_REGION, CONTEXT_SIZE, FINGERPRINT, MAX_BATCH,
                                  NUM_PARAMS, server_node)

# The most vectors the checker sends to exceed a server's max_batch: past it, the rule
# is not checked (it would cost the server more than it tells).
MOST_ROWS = 100_000
# How long after a probe's answer a warning on /rosout still counts as the probe's.
QUIET_S = 0.5


@dataclass
class Verdict:
    rule: str
    ok: bool | None  # None: not judged (a rule it rests on failed)
    evidence: str

    def line(self) -> str:
        tag = {True: 'PASS', False: 'FAIL', None: '----'}[self.ok]
        return f'{tag}  {self.rule}: {self.evidence}'


def seeds_of_rows(thetas) -> np.ndarray:
    """Each row's seed, from its numbers alone: so that a noisy server is asked the same
    rollout wherever a row goes (again, permuted, split), and a server without noise,
    which ignores seeds, is asked as before."""
    import hashlib

    rows = np.atleast_2d(np.asarray(thetas, dtype=float))
    return np.array([int.from_bytes(hashlib.blake2b(r.tobytes(), digest_size=8).digest(), 'little')
                     for r in rows], dtype=np.uint64)


class Checker:
    """The rules, run one after the other against one server."""

    def __init__(self, client, parameters, rosout, rows: int, scale: float, seed: int):
        self.client, self.parameters, self.rosout = client, parameters, rosout
        self.rows, self.scale = rows, scale
        self.rng = np.random.default_rng(seed)
        self.n = None  # the vector length, declared or inferred
        self.declared: dict = {}
        self.messages: list[str] = []  # every successful answer's message
        self.verdicts: list[Verdict] = []

    # ---- talking to the server ----

    def ask(self, thetas=None, num_params=None, raw=None, contexts=None):
        """(answer or None, seconds) of one request: rows of thetas (its num_params as
        given, default their length) with their contexts if given, or the raw flat list."""
        from throw_contract.evaluate import request_of, request_type

        if raw is not None:
            request = request_type().Request(num_params=num_params or 0)
            request.thetas = [float(x) for x in raw]
        else:
            request = request_of(thetas, seeds=seeds_of_rows(thetas), contexts=contexts)
            if num_params is not None:
                request.num_params = num_params
        start = time.perf_counter()
        answer = self.client.call_request(request)
        seconds = time.perf_counter() - start
        if answer is not None and answer.success:
            self.messages.append(answer.message)
        return answer, seconds

    def batch(self, rows: int) -> np.ndarray:
        return self.rng.normal(0.0, self.scale, (rows, self.n))

    def answers_of(self, thetas, contexts=None):
        """(rewards, ball_final) of a batch that keeps the contract, else (None, why)."""
        from throw_contract.evaluate import answer_problem, unpack

        answer, _ = self.ask(thetas, contexts=contexts)
        if answer is None:
            return None, 'no answer'
        if not answer.success:
            return None, f'refused: {answer.message!r}'
        problem = answer_problem(answer, len(thetas))
        return (unpack(answer), '') if not problem else (None, problem)

    # ---- the rules ----

    def verdict(self, rule: str, ok: bool | None, evidence: str) -> bool | None:
        self.verdicts.append(Verdict(rule, ok, evidence))
        return ok

    def num_params(self) -> None:
        node = server_node(self.client.service)
        values = self.parameters.read((NUM_PARAMS, MAX_BATCH, FINGERPRINT, CONTEXT_SIZE,
                                       CONTEXT_REGION), 10.0)
        if values is None:
            self.n = self.inferred_length()
            return self.verdict('num_params declared', False, f'{node} answers no parameter '
                                f'request{self.inferred_note()}')
        self.declared = values
        n = values[NUM_PARAMS]
        if isinstance(n, int) and not isinstance(n, bool) and n > 0:
            self.n = n
            return self.verdict('num_params declared', True, f'{NUM_PARAMS} = {n} on {node}')
        self.n = self.inferred_length()
        said = 'does not declare num_params' if n is None else f'declares num_params = {n!r}, not ' \
            'an integer > 0'
        return self.verdict('num_params declared', False, f'{node} {said}{self.inferred_note()}')

    def inferred_length(self) -> int | None:
        """The length of the one-row request the server takes (1 ... 64), for the rules
        that need one when the server does not declare it."""
        for n in range(1, 65):
            answer, _ = self.ask(np.zeros((1, n)))
            if answer is not None and answer.success:
                return n
        return None

    def inferred_note(self) -> str:
        return f' (it takes vectors of {self.n}: the other rules use that)' if self.n else \
            ' (nor does it take a vector of 1 to 64 numbers: the other rules cannot be checked)'

    def probe(self) -> None:
        from throw_contract.evaluate import probe

        self.rosout.clear()
        start = time.perf_counter()
        answer = self.client.call_request(probe())
        seconds = time.perf_counter() - start
        if answer is None:
            return self.verdict('the empty probe refused, quietly', False, 'no answer')
        said = self.rosout.after(QUIET_S)
        if answer.success:
            return self.verdict('the empty probe refused, quietly', False,
                                f'it answered success=true in {seconds * 1e3:.2g} ms')
        if said:
            return self.verdict('the empty probe refused, quietly', False,
                                f'refused, but it logged {said[0]!r}')
        return self.verdict('the empty probe refused, quietly', True,
                            f'success=false in {seconds * 1e3:.2g} ms ({answer.message!r}), '
                            'nothing logged at WARN or above')

    def refused(self, rule: str, answer, what: str) -> None:
        if answer is None:
            return self.verdict(rule, False, f'no answer to {what}')
        if answer.success:
            return self.verdict(rule, False, f'it answered success=true to {what}')
        return self.verdict(rule, True, f'{what}: success=false ({answer.message!r})')

    def refusals(self) -> None:
        n = self.n
        for rule, call, what in (
                ('a request of the wrong length refused',
                 lambda: self.ask(raw=[0.5] * (n + 1)), f'{n + 1} numbers with num_params 0'),
                # as many numbers as n vectors of its own length: only num_params differs
                ('a request of another num_params refused',
                 lambda: self.ask(np.full((n, n + 1), 0.5)), f'{n} vectors of {n + 1}'),
                ('a request holding NaN refused',
                 lambda: self.ask(np.where(np.arange(n) == 0, np.nan, 0.5)[None]), 'a NaN'),
                ('a request holding inf refused',
                 lambda: self.ask(np.where(np.arange(n) == 0, np.inf, 0.5)[None]), 'an inf')):
            self.refused(rule, call()[0], what)
        most = self.declared.get(MAX_BATCH)
        rule = 'a request over max_batch refused'
        if not isinstance(most, int) or isinstance(most, bool) or most < 1:
            return self.verdict(rule, True, 'max_batch not declared: no limit to check')
        if most >= MOST_ROWS:
            return self.verdict(rule, True, f'max_batch = {most}: not exceeded (over '
                                f'{MOST_ROWS} vectors)')
        self.refused(rule, self.ask(self.batch(most + 1))[0], f'{most + 1} vectors, max_batch '
                     f'{most}')

    def answers(self) -> bool:
        got, why = self.answers_of(self.batch(self.rows))
        rule = 'one return (finite or -inf) and two ball_final numbers per row'
        if got is None:
            return self.verdict(rule, False, f'a batch of {self.rows}: {why}')
        kinds = 'all finite' if np.isfinite(got[0]).all() else f'{int(np.isinf(got[0]).sum())} -inf'
        return self.verdict(rule, True, f'a batch of {self.rows}: {self.rows} returns ({kinds}) '
                            f'and {2 * self.rows} ball_final')

    def same_again(self) -> bool:
        thetas = self.batch(self.rows)
        first, second = self.answers_of(thetas)[0], self.answers_of(thetas)[0]
        same = first is not None and second is not None and \
            all(np.array_equal(a, b, equal_nan=True) for a, b in zip(first, second))
        rule = 'the same θ gives the same answer'
        if same:
            return self.verdict(rule, True, f'a batch of {self.rows} sent twice: bit for bit')
        if first is None or second is None:
            return self.verdict(rule, False, 'the second answer broke the contract')
        return self.verdict(rule, False, f'a batch of {self.rows} sent twice: return '
                            f'{first[0][0]!r} then {second[0][0]!r} (row 0)')

    def order(self) -> bool | None:
        thetas = self.batch(self.rows)
        perm = self.rng.permutation(self.rows)
        whole, permuted = self.answers_of(thetas)[0], self.answers_of(thetas[perm])[0]
        rule = 'answers in row order (a permuted batch gives the permuted answers)'
        if whole is None or permuted is None:
            return self.verdict(rule, False, 'an answer broke the contract')
        wrong = np.flatnonzero(whole[0][perm] != permuted[0])
        if wrong.size:
            i = int(wrong[0])
            return self.verdict(rule, False, f'row {i} of the permuted batch (row {perm[i]} of '
                                f'the first) answered {permuted[0][i]!r}, not {whole[0][perm[i]]!r}')
        return self.verdict(rule, True, f'{self.rows} rows permuted: the same answers, permuted')

    def split(self) -> bool | None:
        from throw_contract.evaluate import split

        thetas = self.batch(self.rows)
        whole = self.answers_of(thetas)[0]
        parts = [self.answers_of(thetas[a:b])[0] for a, b in split(self.rows, (self.rows + 1) // 2)]
        rule = 'a batch split in two gives the same answers'
        if whole is None or any(p is None for p in parts):
            return self.verdict(rule, False, 'an answer broke the contract')
        rewards = np.concatenate([p[0] for p in parts])
        # as sets of returns: the order within a request is the rule above's
        if np.array_equal(np.sort(rewards), np.sort(whole[0])):
            return self.verdict(rule, True, f'{self.rows} rows as one request and as two: the '
                                'same returns')
        return self.verdict(rule, False, f'{self.rows} rows as one request and as two: returns '
                            f'{sorted(whole[0])[:2]} … against {sorted(rewards)[:2]} …')

    def contexts(self, rows_keep_the_rules: bool) -> None:
        """The optional field `contexts`, for a server that declares it reads them; each
        row's answer judged only where answers keep the rules of rows
        (`rows_keep_the_rules`)."""
        from throw_contract.evaluate import region_problem

        size, region = self.declared.get(CONTEXT_SIZE), self.declared.get(CONTEXT_REGION)
        rule = 'contexts declared as a size and a region'
        if not size:
            return self.verdict(rule, True, f'{CONTEXT_SIZE} not declared: the server reads no '
                                'contexts, none are sent')
        problem = 'not an integer' if not isinstance(size, int) or isinstance(size, bool) else \
            region_problem(region if region is not None else [], size)
        if problem:
            return self.verdict(rule, False, f'{CONTEXT_SIZE} = {size!r}, {CONTEXT_REGION} = '
                                f'{region!r}: {problem}')
        self.verdict(rule, True, f'{CONTEXT_SIZE} = {size}, {CONTEXT_REGION} = {list(region)}')
        lows, highs = np.asarray(region[:size], float), np.asarray(region[size:], float)
        inside = self.rng.uniform(lows, highs, (self.rows, size))
        beyond = highs + np.maximum(1.0, np.abs(highs))
        one = self.batch(1)
        self.refused('a context outside the region refused', self.ask(one, contexts=beyond[None])[0],
                     f'the context {beyond.tolist()}')
        self.refused('contexts of a wrong count refused',
                     self.ask(one, contexts=np.concatenate([inside[0], inside[0]])[None])[0],
                     f'{2 * size} numbers for one vector')
        rule = 'each row answered for its own context (alone as in a batch)'
        if not rows_keep_the_rules:
            return self.verdict(rule, None, 'not judged: its answers break a rule of rows')
        thetas = self.batch(self.rows)
        whole = self.answers_of(thetas, inside)
        alone = [self.answers_of(thetas[i:i + 1], inside[i:i + 1]) for i in range(self.rows)]
        broken = next((why for got, why in [whole, *alone] if got is None), None)
        if broken is not None:
            return self.verdict(rule, False, f'an answer with contexts: {broken}')
        wrong = [i for i, (got, _) in enumerate(alone)
                 if not (np.array_equal(got[0], whole[0][0][i:i + 1])
                         and np.array_equal(got[1], whole[0][1][i:i + 1], equal_nan=True))]
        if wrong:
            i = wrong[0]
            return self.verdict(rule, False, f'row {i} of {self.rows}, context '
                                f'{inside[i].tolist()}: {whole[0][0][i]!r} in the batch, '
                                f'{alone[i][0][0][0]!r} alone')
        return self.verdict(rule, True, f'{self.rows} rows at {self.rows} contexts: each row '
                            'alone gives its answer in the batch')

    def fingerprint(self) -> None:
        seen = sorted(set(self.messages))
        rule = 'the fingerprint stable across requests'
        if len(seen) > 1:
            return self.verdict(rule, False, f'{len(self.messages)} answers carried '
                                f'{len(seen)} messages: {seen[0]!r}, {seen[1]!r} …')
        shown = f'{seen[0]!r}' if seen and seen[0] else 'none (its model is watched by its ' \
            'parameters instead)'
        declared = self.declared.get(FINGERPRINT)
        if declared and seen and declared != seen[0]:
            return self.verdict(rule, False, f'the answers carry {seen[0]!r}, its node declares '
                                f'{FINGERPRINT} = {declared!r}')
        return self.verdict(rule, True, f'{len(self.messages)} answers, all {shown}')

    def run(self) -> list[Verdict]:
        self.num_params()
        self.probe()
        if self.n is None:
            self.verdict('the other rules', None, 'not checkable without the vector length')
            return self.verdicts
        self.refusals()
        rows_ok = False
        if not self.answers():
            for rule in ('the same θ gives the same answer', 'answers in row order',
                         'a batch split in two gives the same answers'):
                self.verdict(rule, None, 'not judged: its answers break the contract')
        elif not self.same_again():
            for rule in ('answers in row order', 'a batch split in two gives the same answers'):
                self.verdict(rule, None, 'not judged: the same θ does not give the same answer')
        else:
            rows_ok = bool(self.order()) & bool(self.split())
        self.contexts(rows_ok)
        self.fingerprint()
        return self.verdicts

    def measured(self) -> list[str]:
        """The round trip and the throughput, as this client sees them."""
        if self.n is None:
            return []
        one = self.batch(1)
        times = [self.ask(one)[1] for _ in range(30)]
        most = self.declared.get(MAX_BATCH)
        rows = min(256, most) if isinstance(most, int) and most > 0 else 256
        big = self.batch(rows)
        spans = [self.ask(big)[1] for _ in range(5)]
        return [f'round trip of one vector: median {statistics.median(times) * 1e3:.3g} ms over '
                f'{len(times)} requests',
                f'throughput: {rows / statistics.median(spans):,.4g} vectors/s (a batch of '
                f'{rows}, median of {len(spans)})']


class RosoutWatch:
    """What the server's node logs at WARN or above on /rosout."""

    def __init__(self, node, spinner, server: str):
        from rcl_interfaces.msg import Log

        from msg_utils import qos

        self.spinner = spinner
        self.logger = server.strip('/').replace('/', '.')
        self.heard: list[tuple[float, str]] = []
        self.subscription = node.create_subscription(Log, '/rosout', self.on_log, qos.ROSOUT)

    def on_log(self, msg) -> None:
        if msg.name == self.logger and msg.level >= 30:  # WARN
            self.heard.append((time.monotonic(), msg.msg))

    def clear(self) -> None:
        self.spinner.spin(0.2)  # what was said before this
        self.heard.clear()

    def after(self, seconds: float) -> list[str]:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.spinner.spin(0.05)
        return [text for _t, text in self.heard]


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='throw_check', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('service', help='the EvaluatePolicy service, e.g. /throw_sim/evaluate')
    parser.add_argument('--rows', type=int, default=8, help='vectors a checking batch holds '
                        '(default 8)')
    parser.add_argument('--scale', type=float, default=100.0, help='the spread of the random '
                        'vectors sent (default 100: DMP weights)')
    parser.add_argument('--seed', type=int, default=0, help='of the random vectors (default 0)')
    parser.add_argument('--timeout', type=float, default=20.0, help='seconds to wait for the '
                        'service and for each answer (default 20)')
    args = parser.parse_args(argv)
    from rclpy.validate_full_topic_name import validate_full_topic_name

    try:
        validate_full_topic_name(args.service, is_service=True)
    except Exception as exc:  # noqa: BLE001 - rclpy's InvalidServiceNameException and kin
        parser.error(f'{args.service!r} is not a service name: {" ".join(str(exc).split())}')
    if not 2 <= args.rows <= 10_000:
        parser.error(f'--rows must be 2 to 10000, got {args.rows}')
    if not (np.isfinite(args.scale) and args.scale > 0):
        parser.error(f'--scale must be a positive number, got {args.scale}')
    if not 0 <= args.seed <= 2 ** 32 - 1 or not 0 < args.timeout <= 3600:
        parser.error('--seed must be 0 to 2^32-1 and --timeout 0 to 3600 s')
    if server_node(args.service) == '/':
        parser.error(f'{args.service} is at the root namespace, where no node owns it (serve '
                     'it as ~/evaluate)')
    return args


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from msg_utils.parameter_client import ParameterClient
    from msg_utils.spinner import Spinner
    from throw_contract.client import EvaluateClient

    rclpy.init(args=[])
    node = rclpy.create_node(f'throw_check_{time.monotonic_ns() % 10 ** 9}')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = Spinner(executor)
    try:
        client = EvaluateClient(node, spinner, args.service, call_timeout=args.timeout)
        rosout = RosoutWatch(node, spinner, server_node(client.service))
        print(f'throw_check {client.service}', flush=True)
        if not client.wait_for_service(args.timeout):
            print(f'throw_check: {client.service} did not appear or answer a probe within '
                  f'{args.timeout:g} s', file=sys.stderr)
            return 2
        checker = Checker(client, ParameterClient(node, spinner, server_node(client.service)),
                          rosout, args.rows, args.scale, args.seed)
        for verdict in checker.run():
            print(verdict.line(), flush=True)
        for line in checker.measured():
            print(f'INFO  {line}', flush=True)
        failed = sum(v.ok is False for v in checker.verdicts)
        passed = sum(v.ok is True for v in checker.verdicts)
        print(f'throw_check: {passed} rules kept, {failed} broken, of {len(checker.verdicts)}',
              flush=True)
        return 1 if failed else 0
    except KeyboardInterrupt:
        return 130
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
