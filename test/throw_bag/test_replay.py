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
    np.testing.assert_array_equal(throws[1].arrays()[2], simulate(THETAS[1]).ball)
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
    np.testing.assert_array_equal(at[0].arrays()[2], simulate(THETAS[1]).ball)  # the last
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


def test_the_example_bag_is_a_run_of_todays_gn():
    """Its progress is what gn (seed 0, batches of 25, make example-bag's settings) gives
    in-process today, iteration by iteration: a change to gn's numbers needs the bag
    recorded again (make example-bag, then make docs)."""
    from throw_bag.reader import Bag
    from throw_learner.algorithms import make_algorithm, run
    from throw_sim.model import BatchEvaluator

    recorded = [msg for _t, msg in Bag(EXAMPLE).decoded('/throw_learner/progress')]
    algo = make_algorithm('gn', dim=10, seed=0, num_samples=25, max_iterations=60)
    run(algo, BatchEvaluator())
    assert [m.iteration for m in recorded] == [h.iteration for h in algo.history]
    assert [m.mean_return for m in recorded] == [h.mean_return for h in algo.history]
    np.testing.assert_array_equal(recorded[-1].mean, algo.mean)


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
