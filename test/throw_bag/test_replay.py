"""throw_replay (throw_bag/replay.py) on bags written in-process and on the shipped example."""
import json
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader

from throw_bag.reader import Bag
from throw_bag.replay import play_schedule, throws_of
from throw_bag.topics import MARKERS
from throw_sim.messages import starts_a_throw
from throw_sim.model import simulate
from support import ROOT, THETAS, replay, write_throws


def test_throws_are_found_by_their_first_marker_and_play_at_model_time(tmp_path):
    bag = Bag(write_throws(tmp_path / 'b'))
    throws = throws_of(bag, [])
    assert len(throws) == 2 and [len(t.ball) for t in throws] == [100, 100]
    assert throws[0].dt == pytest.approx(0.01)
    np.testing.assert_array_equal(throws[1].arrays()[1], simulate(THETAS[1]).ball)
    starts = [starts_a_throw(m) for _t, m in bag.decoded(MARKERS)]
    assert starts.count(True) == 2 and starts[0] and starts[100]
    schedule = play_schedule(bag)
    keys = [k for k, _c, _d in schedule]
    assert keys == sorted(keys) and len(schedule) == 600
    assert (keys[-1] - keys[0]) / 1e9 == pytest.approx(2.0 - 0.01 + 0.0, abs=0.02)


@pytest.mark.parametrize('args, words', [
    (['render', '--stride', '-1'], '--stride must be a whole number >= 1'),
    (['render', '--stride', '0'], '--stride must be a whole number >= 1'),
    (['play', '--rate', 'inf'], '--rate must be a positive finite number'),
    (['play', '--rate', 'nan'], '--rate must be a positive finite number'),
    (['play', '--rate', '0'], '--rate must be a positive finite number'),
])
def test_bad_replay_options_are_one_line(tmp_path, args, words):
    path = write_throws(tmp_path / 'b')
    done = replay(args[0], str(path), *args[1:])
    assert done.returncode == 1 and done.stderr.count('\n') == 1, done.stderr
    assert words in done.stderr and 'Infinity' not in done.stdout


def test_render_from_a_written_bag(tmp_path):
    path = write_throws(tmp_path / 'b')
    done = replay('render', str(path), '--all', '--stride', '50', '--out', str(tmp_path / 'r'))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / 'r' / 'throw_all.gif').read_bytes()[:6] == b'GIF89a'


def test_render_draws_throws_at_several_targets_in_one_picture(tmp_path):
    from throw_bag.replay import last_at_each_target

    targets = [(2.0, 1.0), (1.6, 0.7), (2.0, 1.0), (2.3, 1.2)]
    path = write_throws(tmp_path / 'b', [THETAS[0], THETAS[1], THETAS[1], THETAS[0]],
                        targets=targets)
    at = last_at_each_target(throws_of(Bag(path), []))
    assert [t.target for t in at] == [(2.0, 1.0), (1.6, 0.7), (2.3, 1.2)]
    np.testing.assert_array_equal(at[0].arrays()[1], simulate(THETAS[1]).ball)  # the last
    done = replay('render', str(path), '--out', str(tmp_path / 'r'))
    assert done.returncode == 0 and 'throws_at_targets.png' in done.stdout, done.stderr
    assert (tmp_path / 'r' / 'throws_at_targets.png').stat().st_size > 1000
    one = write_throws(tmp_path / 'one')  # every throw at the model's target: no such picture
    assert 'throws_at_targets' not in replay('render', str(one), '--out',
                                             str(tmp_path / 'r1')).stdout


EXAMPLE = ROOT / 'bags' / 'example'


def test_example_bag_is_small_and_complete():
    assert sum(p.stat().st_size for p in EXAMPLE.iterdir()) <= 1024 * 1024
    meta = yaml.safe_load((EXAMPLE / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    expected = {t['topic_metadata']['name']: t['message_count']
                for t in meta['topics_with_message_count']}
    for path in (EXAMPLE, EXAMPLE / 'example_0.mcap'):
        with Reader(path) as reader:
            seen = {}
            for conn, _t, _raw in reader.messages():
                seen[conn.topic] = seen.get(conn.topic, 0) + 1
        assert seen == expected
    iterations = expected['/throw_learner/progress']
    assert expected['/throw_sim/markers'] == 100 * iterations > 0


def test_replay_info_on_the_example():
    done = subprocess.run([sys.executable, '-m', 'throw_bag.replay', 'info', str(EXAMPLE)],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    # the README's caption says how many iterations the bag's gn run took
    said = int(re.search(r'`gn` lands the ball on the target in (\d+) iterations',
                         (ROOT / 'README.md').read_text())[1])
    assert re.search(rf'^\s+{said}\s+-1.5979\d+\s+-1.5979\d+\s+{25 * said}\s+gn\s+converged',
                     done.stdout, re.M), done.stdout


# How closely a run of gn on one CPU repeats on another (python -m throw_experiments.spread,
# 36 configurations of numpy's SIMD level, OpenBLAS kernel and threads, 2026-12-24): the
# average returns of its first GN_STABLE_ITERATIONS iterations within 1e-8 (relative),
# the bag's answers within 1e-12 of the model's (numpy's sin and cos); later iterations
# amplify the last bit (10^-3 to 1 from the seventh on, and 22-42 iterations in all).
STABLE_RTOL = 1e-6
ANSWER_RTOL = 1e-9


def example_bag_differences(algorithm='gn') -> list[str]:
    """How bags/example differs from what gn (seed 0, batches of 25, make example-bag's
    settings) gives in-process today, beyond the spread across CPUs: its first
    iterations, its answers, its convergence and where its final mean lands."""
    from throw_bag.replay import recorded_answers
    from throw_contract.evaluate import unpack
    from throw_experiments.spread import GN_STABLE_ITERATIONS
    from throw_learner.algorithms import make_algorithm, run
    from throw_sim.model import OPTIMUM, BatchEvaluator

    bag, ev = Bag(EXAMPLE), BatchEvaluator()
    recorded = [msg for _t, msg in bag.decoded('/throw_learner/progress')]
    algo = make_algorithm(algorithm, dim=10, seed=0, num_samples=25, max_iterations=60)
    run(algo, ev)
    found = []
    for m, h in zip(recorded[:GN_STABLE_ITERATIONS], algo.history):
        for field in ('mean_return', 'min_return', 'max_return'):
            was, now = getattr(m, field), getattr(h, field)
            if not abs(was - now) <= STABLE_RTOL * abs(was):
                found.append(f'iteration {m.iteration}: {field} {was!r} recorded, {now!r} today')
    for request, response in recorded_answers(bag):
        thetas, got = np.asarray(request.thetas).reshape(-1, 10), unpack(response)
        if not np.allclose(ev.evaluate(thetas)[0], got[0], rtol=ANSWER_RTOL, atol=0):
            found.append(f'the answer to a batch of {len(thetas)} is not the model\'s today')
    if not (recorded[-1].converged and algo.converged):
        found.append(f'converged: {recorded[-1].converged} recorded, {algo.converged} today')
    for who, mean in (('recorded', np.asarray(recorded[-1].mean)), ('today', algo.mean)):
        policy = float(ev.evaluate(mean[None])[0][0])
        if not abs(policy - OPTIMUM) <= 1e-6 * abs(OPTIMUM):
            found.append(f'the final mean {who} returns {policy!r}, not the optimum {OPTIMUM}')
    return found


def test_the_example_bag_is_a_run_of_todays_gn():
    """Its progress is what gn gives in-process today, to the spread across CPUs: a
    change to gn's numbers needs the bag recorded again (make example-bag, make docs)."""
    assert example_bag_differences() == []


@pytest.mark.parametrize('constant, factor', [('SPREAD_OF_STEP', 1.001), ('GROW', 0.99),
                                              ('DEFAULT_POOL', 0.75)])
def test_a_changed_gn_is_not_the_example_bags(monkeypatch, constant, factor):
    """The comparison fails for a gn whose numbers changed for real, however little
    (a constant of its step, radius or models)."""
    from throw_learner.algorithms.gn import LandingGaussNewton

    value = getattr(LandingGaussNewton, constant)
    monkeypatch.setattr(LandingGaussNewton, constant, type(value)(value * factor))
    assert example_bag_differences() != []


def test_foxglove_layout_shows_topics_the_bag_has():
    layout = json.loads((ROOT / 'config' / 'foxglove_layout.json').read_text())
    with Reader(EXAMPLE) as reader:
        topics = {c.topic for c in reader.connections}
    panels = layout['configById']
    assert set(panels['3D!throw']['topics']) <= topics
    for panel in ('Plot!progress', 'Plot!joints'):
        for path in panels[panel]['paths']:
            assert path['value'].split('.')[0] in topics
    leaves = json.dumps(layout['layout'])
    assert all(name in leaves for name in panels)


def test_a_gif_ends_on_the_landing_whatever_its_stride(tmp_path):
    from PIL import Image

    path = write_throws(tmp_path / 'b', thetas=THETAS[:1])
    for stride in (2, 3, 7, 100):
        out = tmp_path / f'r{stride}'
        assert replay('render', str(path), '--stride', str(stride), '--out', str(out)).returncode == 0
        with Image.open(next(out.glob('throw_*.gif'))) as gif:
            # frames at steps 0, stride, 2 stride ... and at step 99, the landing
            assert gif.n_frames == len(set(range(0, 100, stride)) | {99})


def test_the_rendered_learning_curve_has_a_legend_and_the_best_return_of_the_bags_model(
        tmp_path):
    import io

    from throw_bag.replay import recorded_optimum
    from throw_learner.figures import learning_curve_figure
    from throw_sim.model import OPTIMUM

    assert recorded_optimum(Bag(EXAMPLE)) == OPTIMUM
    assert recorded_optimum(Bag(write_throws(tmp_path / 'b'))) is None  # no answers in it
    shown = learning_curve_figure([-1e5, -1e3, -10.0], io.BytesIO(), 'x', OPTIMUM)
    assert shown == ['−R̄ of each iteration', 'the best reachable, −R* = 1.598']
    assert learning_curve_figure([-1e5, -10.0], io.BytesIO()) == ['−R̄ of each iteration']


def write_answers(directory, model_texts, batches):
    """A bag of a simulator's ~/model messages (each text as given) and the service
    events of one request and its answer for each (thetas, contexts or None) of
    `batches`, answered by the default model in-process."""
    import json as json_
    from dataclasses import asdict

    from rclpy.serialization import serialize_message
    from service_msgs.msg import ServiceEventInfo
    from std_msgs.msg import String

    from ball_throw_interfaces.srv import EvaluatePolicy
    from msg_utils import qos
    from throw_bag.topics import MODEL, SERVICE_EVENTS, SYSTEM_TOPICS
    from throw_bag.writer import BagWriter
    from throw_contract.evaluate import answer_of, request_of
    from throw_sim.engines import engine_for
    from throw_sim.model import ThrowConfig

    cfg = ThrowConfig()
    engine = engine_for(cfg)
    texts = [json_.dumps({'model': asdict(cfg), 'fingerprint': engine.fingerprint})
             if t is None else t for t in model_texts]
    bag = BagWriter(directory, custom_data={'ball_throw.run_name': 'x'})
    model = bag.add_topic(MODEL, SYSTEM_TOPICS[MODEL].type, [qos.to_dict(SYSTEM_TOPICS[MODEL].qos)])
    events = bag.add_topic(SERVICE_EVENTS, SYSTEM_TOPICS[SERVICE_EVENTS].type,
                           [qos.to_dict(SYSTEM_TOPICS[SERVICE_EVENTS].qos)])
    t = 10 ** 18
    for text in texts:
        bag.write(model, serialize_message(String(data=text)), t, t)
        t += 1000
    for i, (thetas, contexts) in enumerate(batches):
        got = engine.evaluate(thetas, targets=contexts)
        request = request_of(thetas, contexts=contexts)
        answer = answer_of(got[0], got[1], engine.fingerprint, got.status, got.why)
        for kind, field, msg in ((ServiceEventInfo.REQUEST_RECEIVED, 'request', request),
                                 (ServiceEventInfo.RESPONSE_SENT, 'response', answer)):
            event = EvaluatePolicy.Event()
            event.info.event_type, event.info.sequence_number = kind, i + 1
            event.info.client_gid = [7] * 16
            setattr(event, field, [msg])
            bag.write(events, serialize_message(event), t, t)
            t += 1000
    return bag.close()


def test_resimulate_replays_a_contextual_bag_at_its_recorded_targets(tmp_path):
    rng = np.random.default_rng(3)
    batches = [(rng.normal(0, 100, (4, 10)), rng.uniform([1.5, 0.5], [2.5, 1.5], (4, 2))),
               (rng.normal(0, 100, (3, 10)), None)]
    done = replay('resimulate', str(write_answers(tmp_path / 'b', [None], batches)))
    assert done.returncode == 0, done.stdout + done.stderr
    assert '2 answers' in done.stdout and '0 not the same' in done.stdout, done.stdout


@pytest.mark.parametrize('edit, says', [
    (lambda m: 'not json', 'is not JSON'),
    (lambda m: json.dumps({'model': m['model']}), 'has no fingerprint'),
    (lambda m: json.dumps({**m, 'model': {**m['model'], 'basis': 'five'}}), 'basis must be'),
    (lambda m: json.dumps({**m, 'model': {**m['model'], 'engine': 'gazebo'}}), 'engine must be'),
    (lambda m: json.dumps({**m, 'model': {**m['model'], 'dt': -0.01}}), 'dt must be in'),
    (lambda m: json.dumps({**m, 'model': {**m['model'], 'steps': 5 * 10 ** 6}}), 'steps must be in'),
    (lambda m: json.dumps({**m, 'model': {**m['model'], 'engine': 'mujoco',
                                          'model_file': '/dev/zero'}}), 'not a regular file'),
])
def test_resimulate_refuses_a_tampered_model_message_in_one_line(tmp_path, edit, says):
    from dataclasses import asdict

    from throw_sim.engines import engine_for
    from throw_sim.model import ThrowConfig

    honest = {'model': asdict(ThrowConfig()), 'fingerprint': engine_for(ThrowConfig()).fingerprint}
    text = edit(json.loads(json.dumps(honest)))
    path = write_answers(tmp_path / 'b', [text], [(np.ones((2, 10)), None)])
    done = replay('resimulate', str(path))
    assert done.returncode == 1 and done.stderr.count('\n') == 1, done.stdout + done.stderr
    assert says in done.stderr and 'Traceback' not in done.stderr, done.stderr
