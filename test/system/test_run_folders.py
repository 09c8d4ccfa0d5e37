"""Run folders under real learners: one writer at a time, a finished run never lost, names
that fit a file system, and files never written through a link."""
import json
import time

import pytest
import yaml

from support import demo, finish, output_of

pytestmark = pytest.mark.ros


def wait_for(condition, timeout=60.0):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, 'timed out'
        time.sleep(0.05)


def one_shot(start_node, tmp_path, **params):
    return start_node('throw_learner', {'output_dir': str(tmp_path), 'tolerance': 0.0, **params})


def test_a_folder_being_written_is_refused_to_a_second_learner_and_a_goal_at_once(
        start_node, tmp_path, rclpy_context):
    from ball_throw_interfaces.action import Learn

    from throw_learner.learn_client import LearnClient

    start_node('throw_sim', {'real_time_factor': 25.0})  # 1 s an iteration of 25 rollouts
    first = one_shot(start_node, tmp_path, run_name='x', max_iterations=60)
    wait_for(lambda: (tmp_path / 'x' / 'checkpoint.npz').exists())
    second = one_shot(start_node, tmp_path, resume='x')
    assert second.wait(timeout=20) == 2
    says = output_of(second)
    assert f'{tmp_path}/x is being written by another learner (pid {first.pid})' in says, says
    server = start_node('throw_learner', {'output_dir': str(tmp_path), 'serve': True})
    node = rclpy_context.create_node('run_folder_client')
    client = LearnClient(node)
    try:
        assert client.ready(30), output_of(server)
        handle = client.send(Learn.Goal(resume='x'))
        result = client.result(handle, timeout=30).result
        assert result.status == 'rejected' and 'is being written by another learner' in \
            result.message
    finally:
        client.close()
        node.destroy_node()
    assert first.end(timeout=30) == 0  # interrupted: it writes its run folder and lets go
    done = json.loads((tmp_path / 'x' / 'result.json').read_text())
    assert done['status'] == 'interrupted' and done['iterations'] >= 1
    from throw_learner.checkpoint import read_meta

    again = one_shot(start_node, tmp_path, resume='x')  # now nobody else holds it
    wait_for(lambda: read_meta(tmp_path / 'x')['iteration'] > done['iterations'])
    assert again.end(timeout=30) == 0, output_of(again)
    assert sorted(p.name for p in (tmp_path / 'x').iterdir() if p.name.endswith('.part')) == []


def test_resuming_a_finished_run_leaves_its_folder_byte_for_byte_and_no_lock(start_node,
                                                                             tmp_path):
    start_node('throw_sim')
    first = one_shot(start_node, tmp_path, run_name='f', max_iterations=3, bag='bags/f')
    assert first.wait(timeout=60) == 0, output_of(first)
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in (tmp_path / 'f').iterdir()}
    assert sorted(before) == ['checkpoint.npz', 'learning_curve.png', 'result.json', 'throw.png']
    again = one_shot(start_node, tmp_path, resume='f')
    assert again.wait(timeout=60) == 0, output_of(again)
    assert 'holds a finished run (max_iterations after 3 iterations): left as it was' in \
        output_of(again)
    after = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in (tmp_path / 'f').iterdir()}
    assert after == before
    assert json.loads(after['result.json'][0])['bags'] == ['bags/f']


def test_a_resume_replaces_links_in_its_folder_and_writes_nothing_outside(start_node, tmp_path):
    start_node('throw_sim')
    out = tmp_path / 'out'
    first = one_shot(start_node, out, run_name='s', max_iterations=2)
    assert first.wait(timeout=60) == 0, output_of(first)
    planted = {}
    for name in ('result.json', 'learning_curve.png', 'throw.png'):
        target = tmp_path / f'theirs-{name}'
        target.write_text('not yours')
        (out / 's' / name).unlink()
        (out / 's' / name).symlink_to(target)
        planted[name] = target
    again = one_shot(start_node, out, resume='s', max_iterations=4)
    assert again.wait(timeout=60) == 0, output_of(again)
    for name, target in planted.items():
        assert target.read_text() == 'not yours' and not (out / 's' / name).is_symlink(), name
    assert json.loads((out / 's' / 'result.json').read_text())['iterations'] == 2


@pytest.mark.parametrize('node', ['throw_learner', 'throw_record'])
def test_a_run_name_too_long_for_a_file_name_is_refused_at_once(start_node, tmp_path, node):
    out = tmp_path / 'out'
    proc = start_node(node, {'run_name': 'x' * 256, 'output_dir' if node == 'throw_learner'
                             else 'bag_dir': str(out)})
    assert proc.wait(timeout=20) == 2
    assert 'must be at most 200 bytes long' in output_of(proc) and not out.exists()


def test_the_demo_with_a_taken_run_name_reports_checks_and_links_the_folder_it_wrote(tmp_path):
    code, out, err = finish(demo(tmp_path, '-p', 'run_name:=dup', '-p', 'max_iterations:=2'))
    assert code == 0, out + err
    code, out, err = finish(demo(tmp_path, '-p', 'run_name:=dup', '-p', 'max_iterations:=2'))
    assert code == 0, out + err
    assert 'this run is dup-2' in out and f'results in {tmp_path}/results/dup-2' in out, out
    result = json.loads((tmp_path / 'results' / 'dup-2' / 'result.json').read_text())
    assert result['bag'] == f'{tmp_path}/bags/dup-2'
    meta = yaml.safe_load((tmp_path / 'bags' / 'dup-2' / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['custom_data']['ball_throw.results'] == \
        f'{tmp_path}/results/dup-2'
    code, _out, err = finish(demo(tmp_path, '-p', f'run_name:={"y" * 256}'))
    assert code == 2 and 'must be at most 200 bytes long' in err
    assert sorted(p.name for p in (tmp_path / 'results').iterdir()) == ['dup', 'dup-2']
