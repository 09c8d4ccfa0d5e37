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
                                  NOISE_PARAMS, NUM_PARAMS, server_node)

# The most vectors the checker sends to exceed a server's max_batch: past it, the rule
# is not checked (it would cost the server more than it tells).
MOST_ROWS = 100_000
# A large batch, as a learner sends one (a contextual learner's is 400 rows): judged
# against its rows sent in small requests (up to max_batch).
LARGE_ROWS = 400
# Rows whose answers must differ between two seeds, in expectation, before a noisy
# server's use of its seeds is judged (a failure_rate of 0.01 alone: too few).
NOISY_ROWS_NEEDED = 10
ANSWERED = 'every request answered within --timeout'


def shown(x) -> str:
    """A number as Python writes a float (numpy 2 writes np.float64(...))."""
    return repr(float(x))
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
        self.requests = 0
        self.silence = ''  # the request the server left unanswered: nothing more is sent

    # ---- talking to the server ----

    def ask(self, thetas=None, num_params=None, raw=None, contexts=None, seeds=None):
        """(answer or None, seconds) of one request: rows of thetas (its num_params as
        given, default their length) with their contexts if given, or the raw flat list."""
        from throw_contract.evaluate import request_of, request_type

        if raw is not None:
            request = request_type().Request(num_params=num_params or 0)
            request.thetas = [float(x) for x in raw]
        else:
            request = request_of(thetas, contexts=contexts,
                                 seeds=seeds_of_rows(thetas) if seeds is None else seeds)
            if num_params is not None:
                request.num_params = num_params
        return self.call(request)

    def call(self, request):
        """(answer or None, seconds) of a request; once one goes unanswered the server is
        judged not to answer (one verdict), and nothing more is sent."""
        if self.silence:
            return None, 0.0
        self.requests += 1
        start = time.perf_counter()
        answer = self.client.call_request(request)
        seconds = time.perf_counter() - start
        if answer is None:
            rows = len(request.thetas) // max(1, request.num_params or self.n or 1)
            self.silence = (f'request {self.requests} ({rows} vectors) had no answer within '
                            f'{self.client.call_timeout:g} s')
            self.verdicts.append(Verdict(ANSWERED, False, f'{self.silence}; nothing more was '
                                         'sent, and the rules after it are not judged'))
        elif answer.success:
            self.messages.append(answer.message)
        return answer, seconds

    def batch(self, rows: int) -> np.ndarray:
        return self.rng.normal(0.0, self.scale, (rows, self.n))

    def answers_of(self, thetas, contexts=None, seeds=None):
        """(rewards, ball_final) of a batch that keeps the contract, else (None, why)."""
        from throw_contract.evaluate import answer_problem, unpack

        answer, _ = self.ask(thetas, contexts=contexts, seeds=seeds)
        if answer is None:
            return None, 'no answer'
        if not answer.success:
            return None, f'refused: {answer.message!r}'
        problem = answer_problem(answer, len(thetas))
        return (unpack(answer), '') if not problem else (None, problem)

    # ---- the rules ----

    def verdict(self, rule: str, ok: bool | None, evidence: str) -> bool | None:
        if self.silence and ok is not True:  # the evidence is the silence, judged once
            ok, evidence = None, 'not judged: the server stopped answering'
        self.verdicts.append(Verdict(rule, ok, evidence))
        return ok

    def num_params(self) -> None:
        node = server_node(self.client.service)
        values = self.parameters.read((NUM_PARAMS, MAX_BATCH, FINGERPRINT, CONTEXT_SIZE,
                                       CONTEXT_REGION, *NOISE_PARAMS), 10.0)
        if values is None:
            self.n = self.inferred_length()
            return self.verdict('num_params declared', False, f'{node} answers no parameter '
                                f'request{self.inferred_note()}')
        self.declared = values
        most = self.max_batch()
        if most is not None:  # every batch within what the server takes
            self.rows = min(self.rows, most)
        n = values[NUM_PARAMS]
        if isinstance(n, int) and not isinstance(n, bool) and n > 0:
            self.n = n
            return self.verdict('num_params declared', True, f'{NUM_PARAMS} = {n} on {node}')
        self.n = self.inferred_length()
        said = 'does not declare num_params' if n is None else f'declares num_params = {n!r}, not ' \
            'an integer > 0'
        return self.verdict('num_params declared', False, f'{node} {said}{self.inferred_note()}')

    def max_batch(self) -> int | None:
        most = self.declared.get(MAX_BATCH)
        return most if isinstance(most, int) and not isinstance(most, bool) and most >= 1 \
            else None

    def inferred_length(self) -> int | None:
        """The length of the one-row request the server takes (1 ... 64), for the rules
        that need one when the server does not declare it."""
        for n in range(1, 65):
            answer, _ = self.ask(np.zeros((1, n)))
            if answer is not None and answer.success:
                return n
            if self.silence:
                return None
        return None

    def inferred_note(self) -> str:
        return f' (it takes vectors of {self.n}: the other rules use that)' if self.n else \
            ' (nor does it take a vector of 1 to 64 numbers: the other rules cannot be checked)'

    def probe(self) -> None:
        from throw_contract.evaluate import probe

        self.rosout.clear()
        answer, seconds = self.call(probe())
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
                            f'{shown(first[0][0])} then {shown(second[0][0])} (row 0)')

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
                                f'the first) answered {shown(permuted[0][i])}, not '
                                f'{shown(whole[0][perm[i]])}')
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
                            f'{[shown(r) for r in sorted(whole[0])[:2]]} … against '
                            f'{[shown(r) for r in sorted(rewards)[:2]]} …')

    def fingerprint(self) -> None:
        seen = sorted(set(self.messages))
        rule = 'the fingerprint stable across requests'
        if not self.messages:
            return self.verdict(rule, None, 'not judged: no answer to compare')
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
        if rows_ok:
            large(self)
            seeded(self)
        else:
            for rule in ('a large batch gives the answers of its rows in small requests',
                         "a noisy server's answers follow the seeds"):
                self.verdict(rule, None, 'not judged: its answers break a rule of rows')
        contexts(self, rows_ok)
        self.fingerprint()
        if not self.silence:
            self.verdicts.append(Verdict(ANSWERED, True, f'{self.requests} requests, each '
                                         f'answered within {self.client.call_timeout:g} s'))
        return self.verdicts

    def measured(self) -> list[str]:
        """The round trip and the throughput, as this client sees them."""
        if self.n is None or self.silence:
            return []
        one = self.batch(1)
        times = [self.ask(one)[1] for _ in range(30)]
        rows = min(256, self.max_batch() or 256)
        big = self.batch(rows)
        spans = [self.ask(big)[1] for _ in range(5)]
        if self.silence:
            return [f'not measured: {self.silence}']
        return [f'round trip of one vector: median {statistics.median(times) * 1e3:.3g} ms over '
                f'{len(times)} requests',
                f'throughput: {rows / statistics.median(spans):,.4g} vectors/s (a batch of '
                f'{rows}, median of {len(spans)})']


# ---- the rules of large batches, seeds and contexts: functions of a Checker `c`

def large(c) -> bool | None:
    """A batch as large as a learner's gives what its rows give in small requests."""
    rule = 'a large batch gives the answers of its rows in small requests'
    rows = min(LARGE_ROWS, c.max_batch() or LARGE_ROWS)
    if rows <= c.rows:
        return c.verdict(rule, True, f'max_batch = {rows}: no batch larger than '
                         f'{c.rows} to send')
    thetas = c.batch(rows)
    whole = c.answers_of(thetas)
    parts = [c.answers_of(thetas[a:b]) for a, b in
             ((a, min(rows, a + c.rows)) for a in range(0, rows, c.rows))]
    broken = next((why for got, why in [whole, *parts] if got is None), None)
    if broken is not None:
        return c.verdict(rule, False, f'an answer: {broken}')
    small = np.concatenate([got[0] for got, _ in parts])
    wrong = np.flatnonzero(small != whole[0][0])
    if wrong.size:
        i = int(wrong[0])
        return c.verdict(rule, False, f'row {i} of {rows}: {shown(whole[0][0][i])} in one '
                         f'request, {shown(small[i])} in requests of {c.rows}')
    return c.verdict(rule, True, f'{rows} rows as one request and as requests of '
                     f'{c.rows}: the same returns')


def seeded(c) -> bool | None:
    """A server that declares noise draws each row's from the row's seed: the same
    rows with other seeds answer otherwise (one whose noise follows theta does not)."""
    rule = "a noisy server's answers follow the seeds"
    noise = {k: c.declared.get(k) for k in NOISE_PARAMS
             if isinstance(c.declared.get(k), (int, float)) and c.declared.get(k) > 0}
    if not noise:
        return c.verdict(rule, True, f'no noise declared ({", ".join(NOISE_PARAMS)}): '
                         'seeds are ignored')
    rows = min(LARGE_ROWS, c.max_batch() or LARGE_ROWS)
    p = float(noise.get('failure_rate', 0.0))
    expected = rows if set(noise) - {'failure_rate'} else rows * 2 * p * (1 - p)
    if expected < NOISY_ROWS_NEEDED:
        return c.verdict(rule, None, f'not judged: a failure_rate of {p:g} alone makes '
                         f'{expected:.2g} of {rows} rows differ between two seeds')
    thetas = c.batch(rows)
    seeds = seeds_of_rows(thetas)
    first = c.answers_of(thetas, seeds=seeds)
    other = c.answers_of(thetas, seeds=seeds ^ np.uint64(0x9E3779B97F4A7C15))
    broken = next((why for got, why in (first, other) if got is None), None)
    if broken is not None:
        return c.verdict(rule, False, f'an answer: {broken}')
    differ = int(np.sum((first[0][0] != other[0][0])
                        | np.any(first[0][1] != other[0][1], axis=1)))
    said = ', '.join(f'{k} = {v:g}' for k, v in noise.items())
    if not differ:
        return c.verdict(rule, False, f'it declares {said}, yet {rows} rows sent with '
                         'other seeds gave the same answers: its draws do not come from '
                         'the seeds')
    return c.verdict(rule, True, f'{said}: {differ} of {rows} rows answered otherwise '
                     'with other seeds')


def contexts(c, rows_keep_the_rules: bool) -> None:
    """The optional field `contexts`, for a server that declares it reads them; each
    row's answer judged only where answers keep the rules of rows
    (`rows_keep_the_rules`)."""
    from throw_contract.evaluate import region_problem

    size, region = c.declared.get(CONTEXT_SIZE), c.declared.get(CONTEXT_REGION)
    rule = 'contexts declared as a size and a region'
    if not size:
        return c.verdict(rule, True, f'{CONTEXT_SIZE} not declared: the server reads no '
                         'contexts, none are sent')
    problem = 'not an integer' if not isinstance(size, int) or isinstance(size, bool) else \
        region_problem(region if region is not None else [], size)
    if problem:
        return c.verdict(rule, False, f'{CONTEXT_SIZE} = {size!r}, {CONTEXT_REGION} = '
                         f'{region!r}: {problem}')
    c.verdict(rule, True, f'{CONTEXT_SIZE} = {size}, {CONTEXT_REGION} = {list(region)}')
    lows, highs = np.asarray(region[:size], float), np.asarray(region[size:], float)
    inside = c.rng.uniform(lows, highs, (c.rows, size))
    one = c.batch(1)
    outside(c, one, lows, highs)
    c.refused('contexts of a wrong count refused',
              c.ask(one, contexts=np.concatenate([inside[0], inside[0]])[None])[0],
              f'{2 * size} numbers for one vector')
    rule = 'each row answered for its own context (alone as in a batch)'
    if not rows_keep_the_rules:
        c.verdict(rule, None, 'not judged: its answers break a rule of rows')
        c.verdict("a row's context changes its answer", None, 'not judged: its answers '
                  'break a rule of rows')
        return
    own_context(c, inside)
    context_matters(c, inside)


def own_context(c, inside) -> bool | None:
    """Each row's answer in a batch at the rows' contexts is its answer alone."""
    rule = 'each row answered for its own context (alone as in a batch)'
    thetas = c.batch(c.rows)
    whole = c.answers_of(thetas, inside)
    alone = [c.answers_of(thetas[i:i + 1], inside[i:i + 1]) for i in range(c.rows)]
    broken = next((why for got, why in [whole, *alone] if got is None), None)
    if broken is not None:
        return c.verdict(rule, False, f'an answer with contexts: {broken}')
    wrong = [i for i, (got, _) in enumerate(alone)
             if not (np.array_equal(got[0], whole[0][0][i:i + 1])
                     and np.array_equal(got[1], whole[0][1][i:i + 1], equal_nan=True))]
    if wrong:
        i = wrong[0]
        return c.verdict(rule, False, f'row {i} of {c.rows}, context '
                         f'{inside[i].tolist()}: {shown(whole[0][0][i])} in the batch, '
                         f'{shown(alone[i][0][0][0])} alone')
    return c.verdict(rule, True, f'{c.rows} rows at {c.rows} contexts: each row '
                     'alone gives its answer in the batch')


def outside(c, one, lows, highs) -> None:
    """A context above the region's highs and one below its lows: both refused."""
    rule = 'a context outside the region refused'
    tried = (highs + np.maximum(1.0, np.abs(highs)), lows - np.maximum(1.0, np.abs(lows)))
    for context in tried:
        answer = c.ask(one, contexts=context[None])[0]
        if answer is None or answer.success:
            return c.refused(rule, answer, f'the context {context.tolist()}')
    return c.verdict(rule, True, f'the contexts {tried[0].tolist()} (above its highs) and '
                     f'{tried[1].tolist()} (below its lows): success=false')


def context_matters(c, inside) -> bool | None:
    """One theta at each of the rows' contexts, a request each: a server that reads
    contexts answers each at its own (one that answers at a context of its own gives
    one answer for all)."""
    rule = "a row's context changes its answer"
    theta = c.batch(1)
    returns = []
    for context in inside:
        got, why = c.answers_of(theta, context[None])
        if got is None:
            return c.verdict(rule, False, f'an answer with contexts: {why}')
        returns.append(float(got[0][0]))
    distinct = len(set(returns))
    if len(inside) > 1 and distinct == 1:
        return c.verdict(rule, False, f'one θ at {len(inside)} contexts got one return, '
                         f'{shown(returns[0])}: the contexts are not read')
    return c.verdict(rule, True, f'one θ at {len(inside)} contexts: {distinct} returns')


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
