"""The live view (throw_viz) and `throw_replay play --foxglove`, each against a real
WebSocket client speaking the Foxglove protocol, with the nodes in their own processes."""
import json
import re
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from rclpy.serialization import deserialize_message

from msg_utils import qos
from msg_utils.schemas import message_definition
from support import ROOT, assert_throw_is_the_oracles, demo, em_reference, finish, output_of
from throw_viz.client import FoxgloveViewer

pytestmark = pytest.mark.ros

EXAMPLE = ROOT / 'bags' / 'example'
STEPS = 100  # model steps per throw


def url_of(proc, timeout=20):
    deadline = time.monotonic() + timeout
    while True:
        found = re.search(r'live view on (ws://\S+):', output_of(proc))
        if found:
            return found.group(1).replace('localhost', '127.0.0.1')
        assert time.monotonic() < deadline and proc.proc.poll() is None, output_of(proc)
        time.sleep(0.05)


def decoded(viewer, topic, type_):
    return [deserialize_message(payload, type_) for _t, payload in viewer.of(topic)]


def learn(start_node, tmp_path, name, **params):
    proc = start_node('throw_learner', {'output_dir': str(tmp_path), 'run_name': name,
                                        'publish_mean': True, 'tolerance': 0.0,
                                        'max_iterations': 3, **params})
    assert proc.wait(timeout=60) == 0, output_of(proc)
    return json.loads((tmp_path / name / 'result.json').read_text())


def test_a_viewer_sees_every_topic_and_the_oracles_throw_live(start_node, tmp_path,
                                                               rclpy_context):
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    start_node('throw_sim')
    viz = start_node('throw_viz', {'port': 0})
    viewer = FoxgloveViewer(url_of(viz))
    result = learn(start_node, tmp_path, 'live')
    run_topics = {'/joint_states', '/ball_pose', '/throw_sim/markers', '/throw_learner/progress',
                  '/rosout', '/throw_sim/evaluate/_service_event'}
    assert viewer.wait_until(lambda: len(viewer.of('/joint_states')) >= 3 * STEPS)
    types = {}
    for topic in run_topics:
        channel = viewer.channels[topic]
        assert (channel['encoding'], channel['schemaEncoding']) == ('cdr', 'ros2msg')
        assert channel['schema'] == message_definition(channel['schemaName'])
        types[topic] = channel['schemaName']
    assert types['/joint_states'] == 'sensor_msgs/msg/JointState'
    # the last streamed throw is the final mean policy's, decoded from the relayed CDR
    assert viewer.wait_until(lambda: len(viewer.of('/ball_pose')) >= 3 * STEPS)
    joints = decoded(viewer, '/joint_states', JointState)[-STEPS:]
    poses = decoded(viewer, '/ball_pose', PoseStamped)[-STEPS:]
    assert_throw_is_the_oracles(np.array(result['final_mean']), joints, poses)
    stamps = [t for t, _p in viewer.of('/joint_states')[-STEPS:]]
    assert stamps == sorted(stamps) and stamps[0] > 1e18  # the publisher's wall-clock time

    # a topic that appears later is advertised when it appears
    node = rclpy_context.create_node('late_publisher')
    pub = node.create_publisher(String, '/somewhere/late', 10)

    def advertised():
        pub.publish(String(data='hi'))
        return '/somewhere/late' in viewer.channels

    assert viewer.wait_until(advertised, timeout=20), output_of(viz)
    viewer.close()
    node.destroy_node()


def overflow(viz, rclpy_context, viewer, timeout=30.0):
    """Publish large joint states until throw_viz reports that `viewer` does not keep up.

    On loopback the server's send buffer autotunes to megabytes, so whether one run's
    throws alone fill it, and then the SDK's outbox, depends on the connection's
    history; enough bytes make the outbox of a viewer that never reads overflow."""
    from sensor_msgs.msg import JointState

    node = rclpy_context.create_node('flood')
    pub = node.create_publisher(JointState, '/joint_states', qos.ROLLOUT_STREAM)
    big = JointState(position=[0.0] * 10_000)  # 80 kB
    host, port = viewer.ws.local_address[:2]
    report = f'viewer {host}:{port} does not keep up'
    deadline = time.monotonic() + timeout
    try:
        while report not in output_of(viz) and time.monotonic() < deadline:
            for _ in range(50):
                pub.publish(big)
            time.sleep(0.2)
    finally:
        node.destroy_node()
    return report in output_of(viz)


def test_a_viewer_that_never_reads_neither_stops_the_run_nor_other_viewers(start_node,
                                                                          tmp_path,
                                                                          rclpy_context):
    from sensor_msgs.msg import JointState

    start_node('throw_sim')
    viz = start_node('throw_viz', {'port': 0, 'report_period': 0.2})
    url = url_of(viz)
    stalled = FoxgloveViewer(url, read=False)
    assert stalled.wait_until(lambda: '/joint_states' in stalled.channels, 10)
    reader = FoxgloveViewer(url, topics={'/joint_states', '/ball_pose'})
    left = FoxgloveViewer(url)
    left.close()  # a viewer that goes away at once
    result = learn(start_node, tmp_path, 'watched', max_iterations=25)
    assert result['iterations'] == 25  # and bit for bit the run without viewers:
    assert result['mean_returns'] == em_reference(25)[0]
    assert reader.wait_until(lambda: len(reader.of('/joint_states')) >= 25 * STEPS), \
        (len(reader.of('/joint_states')), output_of(viz))
    from geometry_msgs.msg import PoseStamped
    assert_throw_is_the_oracles(np.array(result['final_mean']),
                                decoded(reader, '/joint_states', JointState)[-STEPS:],
                                decoded(reader, '/ball_pose', PoseStamped)[-STEPS:])
    reader.close()
    assert overflow(viz, rclpy_context, stalled), output_of(viz)
    assert len(stalled.messages) == 0
    assert viz.proc.poll() is None and 'Traceback' not in output_of(viz)
    stalled.close()
    assert viz.end() == 0


def test_replay_play_foxglove_serves_the_example_bag_as_recorded():
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState

    from throw_bag.reader import Bag

    bag = Bag(EXAMPLE)
    proc = subprocess.Popen([sys.executable, '-m', 'throw_bag.replay', 'play', str(EXAMPLE),
                             '--foxglove', '--port', '0', '--rate', '5',
                             '--wait-for-subscribers', '20'],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = json.loads(proc.stdout.readline())['serving'].replace('localhost', '127.0.0.1')
        viewer = FoxgloveViewer(url, topics={'/joint_states', '/ball_pose'})
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert json.loads(out.splitlines()[0])['playing'] == str(EXAMPLE)
    for topic in bag.topics():
        assert viewer.channels[topic]['schemaName'] == bag.topics()[topic]
    for topic in ('/joint_states', '/ball_pose'):
        recorded = [bytes(data) for _c, _t, _p, data in bag.messages([topic])]
        assert [payload for _t, payload in viewer.of(topic)] == recorded
    progress = [m for _t, m in bag.decoded('/throw_learner/progress')]
    assert_throw_is_the_oracles(np.array(progress[-1].mean),
                                decoded(viewer, '/joint_states', JointState)[-STEPS:],
                                decoded(viewer, '/ball_pose', PoseStamped)[-STEPS:],
                                recorded_elsewhere=True)
    viewer.close()


@pytest.fixture
def taken_port():
    sock = socket.socket()
    sock.bind(('127.0.0.1', 0))
    sock.listen()
    yield sock.getsockname()[1]
    sock.close()


def test_a_port_in_use_or_a_bad_host_is_one_line_and_exit_2(start_node, taken_port):
    for params, says in [({'port': taken_port}, f'cannot serve Foxglove on 127.0.0.1:{taken_port}'),
                         ({'host': 'no-such-host.invalid', 'port': 0}, 'cannot serve Foxglove'),
                         ({'port': 70000}, 'Parameter port out of range')]:
        viz = start_node('throw_viz', params)
        assert viz.wait(timeout=20) == 2
        lines = output_of(viz).strip().splitlines()
        assert len(lines) == 1 and says in lines[0], lines


def test_replay_foxglove_on_a_port_in_use_is_one_line(taken_port):
    done = subprocess.run([sys.executable, '-m', 'throw_bag.replay', 'play', str(EXAMPLE),
                           '--foxglove', '--port', str(taken_port)],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 1 and 'Traceback' not in done.stderr
    assert done.stderr.count('\n') == 1 and 'cannot serve Foxglove' in done.stderr, done.stderr


def free_port():
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def test_demo_live_waits_for_a_viewer_which_sees_every_iteration_on_the_layouts_topics(
        tmp_path):
    from ball_throw_interfaces.msg import LearningProgress

    port = free_port()
    proc = demo(tmp_path, '--live', '--wait-for-viewer', '--live-port', str(port), '-p',
                'max_iterations:=5', '-p', 'tolerance:=0.0')
    try:
        for line in proc.stdout:
            if line.startswith('demo: live view on'):
                assert f'ws://localhost:{port}' in line and 'foxglove_layout.json' in line
            if line.startswith('demo: waiting for a viewer'):
                break
        time.sleep(3.0)  # nobody is watching yet: nothing runs
        assert proc.poll() is None and not (tmp_path / 'bags').exists()
        viewer = FoxgloveViewer(f'ws://127.0.0.1:{port}')
        code, out, err = finish(proc, timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert code == 0, err
    layout = json.loads((ROOT / 'config' / 'foxglove_layout.json').read_text())['configById']
    shown = set(layout['3D!throw']['topics']) | {
        path['value'].split('.')[0] for panel in ('Plot!progress', 'Plot!joints')
        for path in layout[panel]['paths']}
    assert shown <= set(viewer.channels), (shown, set(viewer.channels))
    iterations = [m.iteration for m in decoded(viewer, '/throw_learner/progress',
                                                LearningProgress)]
    assert iterations == [1, 2, 3, 4, 5]
    assert len(viewer.of('/joint_states')) == 5 * STEPS
    viewer.close()


def test_demo_live_on_a_port_in_use_fails_before_any_bag(tmp_path, taken_port):
    code, out, err = finish(demo(tmp_path, '--live', '--live-port', str(taken_port)), timeout=60)
    assert code == 1 and 'throw_viz exited (exit 2)' in err and '--live-port' in err, err
    assert 'Traceback' not in err and not (tmp_path / 'bags').exists()


def test_demo_waiting_for_a_viewer_stopped_by_ctrl_c_exits_0_having_run_nothing(tmp_path):
    import signal

    proc = demo(tmp_path, '--live', '--wait-for-viewer', '--live-port', str(free_port()),
                '-p', 'run_name:=w')
    try:
        for line in proc.stdout:
            if line.startswith('demo: waiting for a viewer'):
                break
        proc.send_signal(signal.SIGINT)
        code, out, err = finish(proc, timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert code == 0, out + err
    assert 'interrupted while waiting for a viewer: nothing was run (status interrupted)' in err
    assert 'Traceback' not in out + err
    assert not (tmp_path / 'bags' / 'w').exists() and not (tmp_path / 'results' / 'w').exists()
