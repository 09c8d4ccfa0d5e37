"""Recording and replay: rosbag2 MCAP bags written and read, the recorder node, and
throw_replay (info, play, render, recover)."""
from msg_utils.entry import node_entry

# The console script (setup.py): the signal flag first, then throw_bag.record_node's
# heavy imports.
main = node_entry('throw_bag.record_node', reads_graph=True)
