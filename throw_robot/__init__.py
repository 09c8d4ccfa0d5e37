"""The EvaluatePolicy contract served on a robot through its own interfaces: a
trajectory out, joint states and a ball tracker's landing in (docs/robot.md)."""
from msg_utils.entry import node_entry

# The console script (setup.py): the signal flag first, then the node's heavy imports.
main = node_entry('throw_robot.node')
