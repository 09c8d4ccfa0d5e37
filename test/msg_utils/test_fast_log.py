"""The learner's logger (msg_utils/fast_log.py): the same lines as rclpy's, levels kept."""
import os
import subprocess
import sys

SCRIPT = '''
import rclpy
from msg_utils.fast_log import FastLogger
rclpy.init()
node = rclpy.create_node('fast_log_test')
log = FastLogger(node.get_logger())
assert log.info('iteration   1: average return -5') is True
assert log.debug('not shown at the default level') is False
log.warning('a warning')
node.destroy_node()
rclpy.shutdown()
'''


def test_lines_reach_stderr_in_rclpys_format_at_their_levels():
    out = subprocess.run([sys.executable, '-c', SCRIPT], capture_output=True, text=True,
                         timeout=60, env=dict(os.environ))
    assert out.returncode == 0, out.stderr
    assert '[INFO]' in out.stderr and '[fast_log_test]: iteration   1: average return -5' in out.stderr
    assert '[WARN]' in out.stderr and 'a warning' in out.stderr
    assert 'not shown' not in out.stderr
