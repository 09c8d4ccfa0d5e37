"""Vetting the servers of a run (throw_learner/vetting.py), with no transport."""
import pytest

from throw_learner.vetting import Backoff, ModelVetting, VettingAttempt, model_of


class Future:
    def __init__(self, answer=None):
        self.answer = answer

    def done(self):
        return self.answer is not None

    def result(self):
        return self.answer


class Server:
    """A server that drops its first `dropped` probes (Fast DDS drops a response whose
    reader it has not matched yet) and answers reads after `reads_dropped` of them."""

    def __init__(self, dropped=0, reads_dropped=0):
        self.dropped, self.reads_dropped = dropped, reads_dropped
        self.probes, self.reads, self.withdrawn = [], [], []

    def probe(self):
        self.probes.append(Future('refusal' if len(self.probes) >= self.dropped else None))
        return self.probes[-1]

    def read(self):
        self.reads.append(Future('values' if len(self.reads) >= self.reads_dropped else None))
        return self.reads[-1]


def attempt_on(server, limit=2.0):
    return VettingAttempt([lambda _none: server.probe(), lambda _probed: server.read()],
                          server.withdrawn.append, now=0.0, limit=limit, node='/sim/throw_sim')


def step_until_settled(attempt, dt=0.1, until=10.0):
    now = 0.0
    while now <= until:
        state, found = attempt.step(now)
        if state != VettingAttempt.PENDING:
            return state, found, now
        now = round(now + dt, 6)
    return state, found, now


@pytest.mark.parametrize('dropped', [0, 2])
def test_probes_and_then_reads_are_sent_again_until_answered(dropped):
    server = Server(dropped=dropped, reads_dropped=1)
    state, found, _ = step_until_settled(attempt_on(server))
    assert (state, found) == (VettingAttempt.ANSWERED, 'values')
    # one probe every 0.5 s until the answer, then the reads likewise
    assert len(server.probes) == dropped + 1 and len(server.reads) == 2
    # what was left unanswered is given up, so a late answer goes nowhere
    assert server.withdrawn == [f for f in server.probes + server.reads if not f.done()]


@pytest.mark.parametrize('server, says', [
    (Server(dropped=100), 'its answers did not reach us within 2 s'),
    (Server(reads_dropped=100), '/sim/throw_sim did not answer a parameter request within 2 s'),
])
def test_an_attempt_that_gets_no_answer_fails_after_its_limit_naming_what_was_asked(server, says):
    state, found, when = step_until_settled(attempt_on(server))
    assert state == VettingAttempt.FAILED and found == says
    assert when <= 4.3  # each stage gives up after its limit
    assert all(not f.done() for f in server.withdrawn) and len(server.withdrawn) >= 4


def test_each_stage_is_sent_the_answer_of_the_one_before():
    seen = []

    def stage(previous):
        seen.append(previous)
        return Future(len(seen))

    state, found, _ = step_until_settled(VettingAttempt([stage] * 3, print, now=0.0))
    assert (state, found) == (VettingAttempt.ANSWERED, 3) and seen == [None, 1, 2]


def test_backoff_doubles_up_to_its_longest_pause_and_a_success_resets_it():
    backoff = Backoff(first=0.5, longest=4.0)
    assert backoff.due('a', 0.0)
    assert [backoff.failed('a', 0.0) for _ in range(6)] == [0.5, 1.0, 2.0, 4.0, 4.0, 4.0]
    assert not backoff.due('a', 3.9) and backoff.due('a', 4.0) and backoff.due('b', 0.0)
    backoff.succeeded('a')
    assert backoff.due('a', 0.0) and backoff.failed('a', 0.0) == 0.5


MODEL = {'engine': 'hw4', 'basis': 5, 'target': [2.0, 1.0], 'release_step': 50, 'kp': 1400.0,
         'kd': 74.8, 'dt': 0.01, 'steps': 100, 'substeps': 10, 'model_file': '',
         'landing_noise': 0.0, 'action_noise': 0.0, 'failure_rate': 0.0, 'joint_limits': [],
         'torque_limit': 0.0}


def model(**changes):
    """A server's parameters as throw_sim declares them: its model, and which names it is."""
    values = {'num_params': 10, **MODEL, 'max_batch': 10_000,
              'model_parameters': list(MODEL)}
    return {**values, **changes}


def test_the_first_server_judged_sets_the_model_and_another_model_is_excluded_by_name():
    warned = []
    vetting = ModelVetting(warn=warned.append)
    assert vetting.judge('/a', model()) == '' and vetting.usable('/a')
    assert vetting.judge('/b', model(max_batch=5)) == ''  # not part of the model
    why = vetting.judge('/c', model(target=[1.5, 0.5]))
    assert 'target [1.5, 0.5] (not [2.0, 1.0])' in why and vetting.excluded('/c')
    assert "engine 'mujoco' (not 'hw4')" in vetting.judge('/d', model(engine='mujoco'))
    assert warned == [f'not using /c: {why}', f'not using /d: {vetting.verdicts["/d"]}']
    # the model is what the server's model_parameters names, and num_params
    assert vetting.reference == {'num_params': 10, **MODEL} == model_of(model())
    assert vetting.judge('/e', model(basis=5)) == ''
    assert 'basis 15 (not 5)' in vetting.judge('/f', model(basis=15))
    assert "kp None (not 1400.0)" in vetting.judge('/g', model(model_parameters=['engine']))
    assert (vetting.max_batch('/a'), vetting.max_batch('/b'), vetting.max_batch('/x')) == \
        (10_000, 5, None)


def test_a_server_without_the_model_parameters_is_judged_by_what_it_declares():
    vetting = ModelVetting()
    assert vetting.judge('/tiny', {'num_params': 3}) == ''
    assert vetting.reference == {'num_params': 3}
    assert 'num_params 10 (not 3)' in vetting.judge('/sim', model())


def test_answers_of_another_model_exclude_their_server_once():
    warned = []
    vetting = ModelVetting(warn=warned.append)
    vetting.judge('/a', model())
    vetting.judge('/b', model())
    assert vetting.same_model('/a', 'model 1') and vetting.same_model('/b', 'model 1')
    assert not vetting.same_model('/b', 'model 2') and not vetting.same_model('/b', 'model 2')
    assert vetting.excluded('/b') and vetting.usable('/a') and len(warned) == 1


def test_a_restart_is_vetted_again_and_a_model_change_excludes():
    vetting = ModelVetting()
    vetting.judge('/a', model())
    vetting.judge('/b', model())
    vetting.parameters_changed('/a', declared=['num_params', 'target'], changed=[])
    assert '/a' not in vetting.verdicts  # vetted again before its next request
    vetting.parameters_changed('/b', declared=[], changed=['introspection'])
    assert vetting.usable('/b')
    vetting.parameters_changed('/b', declared=[], changed=['kp'])
    assert 'model parameters changed during the run (kp)' in vetting.verdicts['/b']
    vetting.forget('/b')
    assert vetting.excluded('/b')  # an excluded server stays out


def test_two_servers_declaring_other_fingerprints_are_two_models_and_an_undeclared_one_is_not():
    vetting = ModelVetting()
    assert vetting.judge('/a', {**model(), 'model_fingerprint': ''}) == ''  # declares none
    assert vetting.judge('/b', {**model(), 'model_fingerprint': 'model 1'}) == ''
    assert vetting.declared_fingerprint == 'model 1'
    why = vetting.judge('/c', {**model(), 'model_fingerprint': 'model 2'})
    assert "model_fingerprint 'model 2' (not 'model 1')" in why and vetting.excluded('/c')
    assert vetting.judge('/d', {**model(), 'model_fingerprint': 'model 1'}) == ''


def test_the_first_answer_of_another_model_than_the_declared_one_does_not_count():
    """Two nodes of one name (one left running by hand): the parameters read are one's,
    the answers another's; those answers are not the run's model, first one included."""
    vetting = ModelVetting()
    assert vetting.judge('/a', {**model(), 'model_fingerprint': 'model 1'}) == ''
    assert not vetting.same_model('/a', 'model 2', lambda: ': said why')
    assert vetting.verdicts['/a'] == 'it answered with another model (model 2, not model 1): said why'
    undeclared = ModelVetting()
    assert undeclared.judge('/b', model()) == '' and undeclared.same_model('/b', 'model 9')


def test_a_contextual_run_uses_only_servers_that_take_its_region():
    warned = []
    vetting = ModelVetting(warn=warned.append)
    wide = {'context_size': 2, 'context_region': [0.5, -0.5, 3.5, 2.5]}
    assert vetting.judge('/a', model(**wide)) == ''
    assert vetting.judge('/b', model()) == ''  # judged before the run's region is known
    assert vetting.judge('/c', model(context_size=2, context_region=[1.8, 0.8, 2.2, 1.2])) == ''
    assert vetting.declared_region() == [0.5, -0.5, 3.5, 2.5]
    vetting.require_region([1.5, 0.5, 2.5, 1.5])
    assert vetting.usable('/a')
    assert 'takes no contexts of 2 numbers (context_size is None)' in vetting.verdicts['/b']
    assert 'its context_region [1.8, 0.8, 2.2, 1.2] does not hold the run\'s region ' \
        '[1.5, 0.5, 2.5, 1.5]' in vetting.verdicts['/c']
    # one judged later is held to it too
    assert 'takes no contexts of 2 numbers (context_size is 3)' in \
        vetting.judge('/d', model(context_size=3, context_region=[0] * 6))
    assert vetting.judge('/e', model(**wide)) == '' and len(warned) == 3
