"""One learning run (throw_learner/run.py) in this process, over a fake pool of servers
that answers with the model in-process: how a run ends and what its folder holds."""
import json
import math

import numpy as np
import pytest

from throw_contract.client import EvaluationError
from throw_protocols import Done, Evaluated
from throw_learner.interface import PARAMS, with_flat_names
from throw_learner.run import LearningRun, Wiring, job_from
from throw_sim.engines import engine_for
from throw_sim.model import NUM_PARAMS, ThrowConfig
from support import declared_model


class FakeVetting:
    verdicts: dict = {}

    def __init__(self, noisy=False):
        self._noisy = noisy

    def noisy(self):
        return self._noisy

    def declared_region(self):
        return None

    def require_region(self, region) -> None:
        pass


class FakePool:
    """What a run reads off its servers: one, of `model`, always up."""

    listed = ['/fake/throw_sim/evaluate']

    def __init__(self, model: ThrowConfig):
        self.model, self.vetting = model, FakeVetting(model.noisy)

    def start(self, timeout):
        return {}

    def usable(self):
        return self.listed

    def is_up(self):
        return True

    def excluded(self, name):
        return False

    def wait_until(self, condition, timeout):
        return condition()

    def report(self):
        return {}

    def num_params(self):
        return NUM_PARAMS * self.model.basis // 5

    def fingerprint(self):
        return 'fake-model'

    def model_facts(self):
        return declared_model(self.model)




class FakeEvaluator:
    """The fan-out's evaluate() answered by the model in-process; fault(call, thetas),
    if given, may raise or return an answer of its own for that call (1, 2, ...)."""

    def __init__(self, model=None, fault=None):
        model = model or ThrowConfig()
        self.pool, self.engine, self.fault, self.calls = FakePool(model), engine_for(model), fault, 0

    def submit(self, thetas, seeds=None, targets=None):
        return Done(self.evaluate(thetas, seeds=seeds, targets=targets))

    def evaluate(self, thetas, publish=False, seeds=None, targets=None):
        self.calls += 1
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        got = self.fault(self.calls, thetas) if self.fault else None
        return got if got is not None else self.engine.evaluate(thetas, seeds, targets)


class Log:
    def __init__(self):
        self.lines = []

    def info(self, text):
        self.lines.append(text)

    warning = error = info


class Publisher:
    topic_name = '/throw_learner/progress'

    def __init__(self):
        self.sent = []

    def publish(self, msg):
        self.sent.append(msg)


def learn(tmp_path, evaluator=None, should_stop=lambda: False, **settings):
    """(Outcome, the run folder's result.json read as strict JSON or None, the log)."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    values = {p.name: p.default for p in PARAMS}
    values.update({'output_dir': str(tmp_path), 'run_name': 'run', **settings})
    values = with_flat_names(values, settings)[0]
    log = Log()
    wiring = Wiring(values, log, Publisher(), lambda: None)
    job = job_from(values, values['output_dir'])
    outcome = LearningRun(job, evaluator or FakeEvaluator(), wiring, should_stop,
                          lambda: 'stopped by a signal').go()
    path = tmp_path / 'run' / 'result.json'
    record = json.loads(path.read_text(), parse_constant=refuse) if path.exists() else None
    return outcome, record, log.lines


def refuse(constant):
    raise AssertionError(f'result.json holds {constant}: not strict JSON')


def stop_after(iterations: int):
    """should_stop() true once `iterations` batches have been asked for."""
    seen = []

    def should_stop():
        seen.append(1)
        return len(seen) > iterations
    return should_stop


def all_failed(thetas):
    rows = len(thetas)
    return Evaluated(np.full(rows, -math.inf), np.full((rows, 2), math.nan),
                     np.ones(rows, np.uint8), ['failed: dropped'] * rows)


def test_a_run_of_the_model_ends_converged_with_its_final_policy(tmp_path):
    outcome, record, _log = learn(tmp_path, algorithm='gn', max_iterations=60)
    assert outcome.status == record['status'] == 'converged'
    assert record['final_policy_return'] == pytest.approx(-1.5979644, abs=1e-6)
    assert len(record['final_policy_landing']) == 2


@pytest.mark.parametrize('ending', ['interrupted', 'failed', 'final all failed'])
def test_result_json_is_strict_json_and_says_how_the_run_ended(tmp_path, ending):
    """A stopped run, a failed one and one whose final rollouts all failed: null where
    there is no number (no NaN), no landing that never happened, and `failed` for a
    run that failed (exit 1), not `interrupted`."""
    def fault(call, thetas):
        if ending == 'failed' and call == 3:
            raise EvaluationError('/fake/throw_sim/evaluate refused the request: gone')
        if ending == 'final all failed' and len(thetas) == 1:
            return all_failed(thetas)
        return None

    stop = stop_after(2) if ending == 'interrupted' else (lambda: False)
    outcome, record, _log = learn(tmp_path, FakeEvaluator(fault=fault), stop, algorithm='em',
                                  max_iterations=4)
    expected = {'interrupted': 'interrupted', 'failed': 'failed',
                'final all failed': 'max_iterations'}[ending]
    assert outcome.status == record['status'] == expected
    assert record['final_policy_return'] is None and record['final_policy_landing'] is None
    if ending == 'failed':
        assert 'gone' in record['failure'] and 'interrupted' not in record


def test_a_diverged_run_resumes_as_the_finished_run_it_is(tmp_path):
    """A run whose distribution overflowed (pg_sigma, a huge step of log sigma) is
    resumed as a finished run, left as it was, not refused as a foreign state."""
    outcome, record, _log = learn(tmp_path, algorithm='pg_sigma', alpha_sigma=1e6,
                                  max_iterations=50)
    assert outcome.status == record['status'] == 'diverged'
    assert not np.isfinite(outcome.algo.cov).all()
    again, _record, log = learn(tmp_path, resume='run', run_name='')
    assert again.status == 'diverged' and any('left as it was' in line for line in log), log


@pytest.mark.parametrize('fault, says', [
    ('update raises', 'em.tell() failed in iteration 3: RuntimeError: out of ideas'),
    ('nine columns', 'em.ask() in iteration 3 gave an array of shape (25, 9), not rows of its '
                     '10 parameters'),
    ('NaN', 'em.ask() in iteration 3 gave rows that are not finite'),
])
def test_a_learners_own_fault_fails_its_run_naming_it_with_the_folder_written(
        tmp_path, monkeypatch, fault, says):
    """The learner's fault, not the simulator's: one line naming it, the run folder
    written (result.json, status failed), and a resume that meets the same fault says
    so the same way."""
    from throw_learner.algorithms import EM

    update, ask = EM._update, EM.ask

    def broken_update(self, *args):
        if len(self.history) == 3:  # the third iteration's, its batch evaluated
            raise RuntimeError('out of ideas')
        return update(self, *args)

    def broken_ask(self):
        thetas = ask(self)
        if len(self.history) < 2:
            return thetas
        return thetas[:, :9] if fault == 'nine columns' else thetas * np.nan

    if fault == 'update raises':
        monkeypatch.setattr(EM, '_update', broken_update)
    else:
        monkeypatch.setattr(EM, 'ask', broken_ask)
    evaluator = FakeEvaluator()
    outcome, record, _log = learn(tmp_path, evaluator, algorithm='em', max_iterations=5)
    assert outcome.status == record['status'] == 'failed' and says in outcome.message
    asked = 2 if 'ask' in says else 3  # nothing the learner broke reached a server
    assert record['iterations'] == evaluator.calls == asked and outcome.run_dir == tmp_path / 'run'
    again, record, _log = learn(tmp_path, resume='run', run_name='')
    assert again.status == record['status'] == 'failed' and says in again.message


@pytest.mark.parametrize('algorithm, sigma', [('gn', 1e150), ('pg', 1e-150)])
def test_a_built_in_learner_at_the_edge_of_its_range_diverges_with_its_figures(
        tmp_path, algorithm, sigma):
    """gn at sigma 1e150 (its fit's linear algebra on returns of 1e300) and pg at
    1e-150 (its mean thrown to returns of -1e275): diverged, said why, every file
    written."""
    outcome, record, _log = learn(tmp_path, algorithm=algorithm, sigma=sigma, max_iterations=30)
    assert outcome.status == record['status'] == 'diverged', outcome.message
    assert {'result.json', 'learning_curve.png'} <= set(outcome.kept), outcome.kept


def test_a_final_evaluation_that_loses_its_server_fails_the_run(tmp_path):
    """As any batch of the run that no server answers: failed, said why (exit 1)."""
    def fault(call, thetas):
        if len(thetas) == 1:
            raise EvaluationError('/fake/throw_sim/evaluate answered with another model')
        return None

    outcome, record, _log = learn(tmp_path, FakeEvaluator(fault=fault), algorithm='em',
                                  max_iterations=3)
    assert outcome.status == record['status'] == 'failed'
    assert "the final policy's evaluation failed: /fake/throw_sim/evaluate answered with " \
           'another model' in outcome.message and record['iterations'] == 3


@pytest.mark.parametrize('settings', [dict(algorithm='em', num_samples=100_000, reevaluate=1000),
                                      dict(algorithm='cgn', num_samples=100_000, anchors=20,
                                           region=[1.5, 0.5, 2.5, 1.5])])
def test_a_batch_too_large_to_hold_is_refused_before_the_run_starts(tmp_path, settings):
    from throw_learner.run import job_from

    values = {p.name: p.default for p in PARAMS}
    values.update(settings, output_dir=str(tmp_path))
    with pytest.raises(ValueError, match='rollouts of 10 parameters would hold') as err:
        job_from(with_flat_names(values, settings)[0], str(tmp_path))
    assert 'a run asks at most 256 MiB' in str(err.value)
    assert not any(tmp_path.iterdir())  # nothing written


def test_a_run_in_which_no_rollout_ended_well_fails_saying_so(tmp_path):
    outcome, record, _log = learn(tmp_path, FakeEvaluator(fault=lambda call, thetas:
                                                          all_failed(thetas)),
                                  algorithm='em', max_iterations=3)
    assert outcome.status == record['status'] == 'failed'
    assert "none of the run's 75 rollouts ended well" in outcome.message
    assert record['final_mean_return'] is None and record['iterations'] == 3


def test_the_closing_lines_say_the_final_policys_return_landing_and_miss(tmp_path):
    """Not the last batch's average alone, which at R^70 is -81 where the policy's
    return is -1.02; and the learning curve draws the policy beside the batches."""
    import io

    from throw_learner.figures import learning_curve_figure
    from throw_learner.oneshot import closing_lines

    _outcome, record, _log = learn(tmp_path, algorithm='gn', max_iterations=60)
    lines = closing_lines(record).splitlines()
    assert lines[0].startswith(f'final policy return: {record["final_policy_return"]}, landing (')
    assert ' mm from the target (2, 1)' in lines[0], lines
    assert lines[1].startswith(f'final average return: {record["final_mean_return"]} (the last')
    shown = learning_curve_figure(record['mean_returns'], io.BytesIO(), 'x', None,
                                  record['final_policy_return'])
    assert shown == ['−R̄ of each iteration', 'the final policy, −R = 1.598']
    noisy = {**record, 'final_policy_ci95': 0.25, 'final_policy_evaluations': 20}
    assert ' ± 0.25 (95%, 20 rollouts), landing' in closing_lines(noisy)


def test_a_run_checkpointed_with_every_constant_of_its_model_resumes_the_same(tmp_path):
    """A checkpoint written before the servers declared model_parameters holds the model's
    every constant: the facts both name are compared, and the run goes on as it was."""
    import io
    import zipfile
    from dataclasses import asdict

    whole, record, _log = learn(tmp_path / 'whole', algorithm='em', max_iterations=6,
                                tolerance=0.0)
    learn(tmp_path, None, stop_after(3), algorithm='em', max_iterations=6, tolerance=0.0)
    path = tmp_path / 'run' / 'checkpoint.npz'
    with np.load(path) as npz:
        members = {k: npz[k] for k in npz.files}
    meta = json.loads(members['meta'].tobytes())
    meta['run']['model'] = json.loads(json.dumps(asdict(ThrowConfig())))
    members['meta'] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    content = io.BytesIO()
    np.savez(content, **members)
    path.write_bytes(content.getvalue())
    assert zipfile.is_zipfile(path)
    again, resumed, _log = learn(tmp_path, resume='run', run_name='')
    assert again.status == 'max_iterations', again.message
    assert resumed['mean_returns'] == record['mean_returns']
