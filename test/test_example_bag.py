"""The example bag shipped in bags/example works right after cloning."""
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from rosbags.rosbag2 import Reader

ROOT = Path(__file__).resolve().parent.parent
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
    assert re.search(r'^\s+20\s+-[\d.e+]+\s+-[\d.e+]+\s+500\s+em', done.stdout, re.M)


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


@pytest.mark.parametrize('launch', [ROOT / 'launch' / 'demo.launch.py'])
def test_launch_file_mirrors_the_demo(launch):
    """No `launch` package on PyPI: check the file's wiring as text, against the demo."""
    text = launch.read_text()
    for exe in ('throw_sim', 'throw_record', 'throw_learner'):
        assert f"executable='{exe}'" in text
    assert "'publish_mean': True" in text and 'OnProcessExit' in text
    compile(text, str(launch), 'exec')
