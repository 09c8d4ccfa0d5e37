"""Which EvaluatePolicy servers a run may use, with no transport in it.

Every server a run uses must serve the run's model. Before its first request, a
server is vetted: it must answer a probe (so its answers reach us at all) and then a
read of its node's parameters: num_params and those its `model_parameters` names (the
model it serves, whatever the task), which must equal the run's reference, the first
listed server's. Nothing here knows a model's names or defaults: the servers say them.
A vetting attempt that gets no answer is given up after a few seconds and tried again
later, with a growing pause (Backoff), so a server that never answers costs the run
nothing but a few requests in flight.
During the run, each answer's model fingerprint must be the run's, and a server
that breaks the service's contract (a wrong count, a NaN) is not used again.
"""
from __future__ import annotations

import numpy as np

from throw_contract.evaluate import outside
from throw_contract.names import (CONTEXT_REGION, CONTEXT_SIZE, FINGERPRINT, MAX_BATCH,
                                  MODEL_PARAMETERS, NOISE_PARAMS, NUM_PARAMS)


def model_names(values: dict) -> tuple[str, ...]:
    """The names of the parameters that define a server's model: num_params and those
    its model_parameters names (a server that declares none: num_params alone)."""
    named = values.get(MODEL_PARAMETERS)
    named = [n for n in named if isinstance(n, str)] if isinstance(named, (list, tuple)) else []
    return (NUM_PARAMS, *dict.fromkeys(n for n in named if n != NUM_PARAMS))


def model_of(values: dict) -> dict:
    """{name: value} of a server's model, from its parameters' values."""
    return {name: values.get(name) for name in model_names(values)}


def is_noisy(values: dict) -> bool:
    """Whether a server's parameters say its returns are noisy (the contract's noise
    parameters, any above 0)."""
    return any(isinstance(values.get(k), (int, float)) and not isinstance(values.get(k), bool)
               and values.get(k) > 0 for k in NOISE_PARAMS)


class VettingAttempt:
    """One try at vetting a server, in stages: a probe, then the names its node declares,
    then their values. Each stage's request is sent again every `every` s until one is
    answered, and given up after `limit` s.

    stages are functions of the previous stage's answer (None for the first) that send
    a request and return its future (done(), result()); withdraw(future) is told of
    every future left unanswered; node names the node asked, for the messages.
    step(now) says where the attempt is.
    """

    PENDING, ANSWERED, FAILED = 'pending', 'answered', 'failed'

    def __init__(self, stages, withdraw, now: float, limit: float = 2.0, every: float = 0.5,
                 node: str = 'its node'):
        self.stages, self.withdraw = list(stages), withdraw
        self.limit, self.every, self.node = limit, every, node
        self.stage, self.previous = 0, None
        self._start(now)

    def _start(self, now: float) -> None:
        self.since = self.sent = now
        self.futures = [self._send()]

    def _send(self):
        return self.stages[self.stage](self.previous)

    def step(self, now: float) -> tuple[str, object]:
        """(PENDING, None), (ANSWERED, the last stage's answer) or (FAILED, why)."""
        answer = next((f.result() for f in self.futures if f.done()), None)
        if answer is not None:
            self.close()
            self.stage, self.previous = self.stage + 1, answer
            if self.stage == len(self.stages):
                return self.ANSWERED, answer
            self._start(now)
            return self.PENDING, None
        if now - self.since > self.limit:
            self.close()
            return self.FAILED, (f'its answers did not reach us within {self.limit:g} s'
                                 if self.stage == 0 else f'{self.node} did not answer a '
                                 f'parameter request within {self.limit:g} s')
        if now - self.sent >= self.every:
            self.futures.append(self._send())
            self.sent = now
        return self.PENDING, None

    def close(self) -> None:
        for future in self.futures:
            if not future.done():
                self.withdraw(future)
        self.futures = []


class Backoff:
    """When a server whose vetting failed is tried again: after `first` s, then twice as
    long after each further failure, up to `longest` s."""

    def __init__(self, first: float = 0.5, longest: float = 30.0):
        self.first, self.longest = first, longest
        self.failures = {}  # server -> (failures so far, time of the next try)

    def due(self, server, now: float) -> bool:
        return now >= self.failures.get(server, (0, now))[1]

    def failed(self, server, now: float) -> float:
        """Count a failure; the pause until the next try."""
        count = self.failures.get(server, (0, now))[0] + 1
        pause = min(self.longest, self.first * 2 ** (count - 1))
        self.failures[server] = (count, now + pause)
        return pause

    def succeeded(self, server) -> None:
        self.failures.pop(server, None)


class ModelVetting:
    """The run's reference model and every server's verdict: '' (usable) or why not.

    warn(text) is told of every server taken out, once, naming it and why.
    """

    def __init__(self, warn=lambda text: None):
        self.warn = warn
        self.reference: dict | None = None  # the run's model (model_of its first server)
        self.fingerprint: str | None = None  # the model fingerprint of the run's answers
        # the first fingerprint a usable server declared as a parameter (FINGERPRINT)
        self.declared_fingerprint: str | None = None
        self.verdicts: dict[str, str] = {}
        self.values: dict[str, dict] = {}
        self.region: np.ndarray | None = None  # the contexts a contextual run sends

    def require_region(self, region) -> None:
        """A contextual run's servers must take contexts of its region: those judged
        already that do not are taken out, and so is every later one that does not."""
        self.region = np.asarray(region, dtype=float).reshape(2, -1)
        for server in [s for s, why in self.verdicts.items() if not why]:
            why = self.region_problem(self.values.get(server, {}))
            if why:
                self.exclude(server, why)

    def noisy(self) -> bool:
        """Whether the run's servers say their returns are noisy (the first usable one's
        parameters: every one serves its model)."""
        first = next((s for s, why in self.verdicts.items() if not why), None)
        return is_noisy(self.values.get(first, {}))

    def declared_region(self) -> list | None:
        """The region of contexts the first usable server declares (None if none does)."""
        first = next((s for s, why in self.verdicts.items() if not why), None)
        try:
            return [float(v) for v in self.values[first][CONTEXT_REGION]] or None
        except (KeyError, TypeError, ValueError):
            return None

    def region_problem(self, values: dict) -> str:
        """Why a server whose parameters read `values` cannot take the run's contexts."""
        if self.region is None:
            return ''
        size, declared = values.get(CONTEXT_SIZE), values.get(CONTEXT_REGION)
        k = self.region.shape[1]
        if size != k:
            return (f'it takes no contexts of {k} numbers ({CONTEXT_SIZE} is {size!r}), and '
                    'the run is contextual')
        try:
            box = np.asarray(declared, dtype=float).reshape(2, k)
        except (TypeError, ValueError):
            return f'its {CONTEXT_REGION} {declared!r} is not a region of {k}-number contexts'
        if outside(self.region, box).any():  # its corners, as contexts
            return (f'its {CONTEXT_REGION} {box.ravel().tolist()} does not hold the run\'s '
                    f'region {self.region.ravel().tolist()}')
        return ''
    def usable(self, server) -> bool:
        return self.verdicts.get(server) == ''

    def excluded(self, server) -> bool:
        return bool(self.verdicts.get(server))

    def judge(self, server, values: dict) -> str:
        """The verdict on a server whose parameters read `values` ({name: value or None}).
        The first server judged sets the run's reference."""
        model = model_of(values)
        if self.reference is None:
            self.reference = model
        self.values[server] = dict(values)
        differ = [f'{k} {model.get(k)!r} (not {self.reference.get(k)!r})'
                  for k in dict.fromkeys([*self.reference, *model])
                  if model.get(k) != self.reference.get(k)]
        declared = values.get(FINGERPRINT) or None
        if not differ and declared and self.declared_fingerprint not in (None, declared):
            differ = [f'{FINGERPRINT} {declared!r} (not {self.declared_fingerprint!r}): the '
                      'same parameters, another compiled model']
        if not differ and declared and self.declared_fingerprint is None:
            self.declared_fingerprint = declared
        if differ:
            self.exclude(server, 'it serves another model: ' + ', '.join(differ))
        elif self.region_problem(values):
            self.exclude(server, self.region_problem(values))
        else:
            self.verdicts[server] = ''
        return self.verdicts[server]

    def exclude(self, server, why: str) -> None:
        if not self.excluded(server):
            self.verdicts[server] = why
            self.warn(f'not using {server}: {why}')

    def forget(self, server) -> None:
        """Vet a usable server again before its next request (it may have restarted)."""
        if self.usable(server):
            del self.verdicts[server]

    def same_model(self, server, fingerprint: str, explain=lambda: '') -> bool:
        """An answer counts only if it comes from the run's model: the first answer's
        fingerprint (throw_sim puts one in `message`) is the run's. explain() says more
        of a server that answers with another (asked only then)."""
        if self.fingerprint is None:  # the model the servers declared, else the first answer's
            self.fingerprint = self.declared_fingerprint or fingerprint
        if fingerprint == self.fingerprint:
            return True
        if self.usable(server):
            self.exclude(server, f'it answered with another model ({fingerprint or "none"}, '
                                 f'not {self.fingerprint or "none"}){explain()}')
        return False

    def parameters_changed(self, server, declared, changed) -> None:
        """A /parameter_events report of a server's node: parameter names it declared
        anew (it restarted: vet it again) and names whose values changed (its model
        changed under the run: not used again)."""
        names = model_names(self.values.get(server, {}))
        if any(name in names for name in declared):
            self.forget(server)
        changed = [name for name in changed if name in names]
        if changed and self.usable(server):
            self.exclude(server, 'its model parameters changed during the run '
                                 f'({", ".join(changed)})')

    def max_batch(self, server) -> int | None:
        """The most vectors one request to the server may carry, if it says."""
        value = self.values.get(server, {}).get(MAX_BATCH)
        return value if isinstance(value, int) and not isinstance(value, bool) and value > 0 \
            else None
