"""Policy search: the ask/tell algorithms (no ROS), the learner node with its two
front ends, its clients and its run folders, and the node that serves a learned
contextual policy."""
from msg_utils.entry import node_entry

# The console script (setup.py): the signal flag first, then throw_learner.learner_node's
# heavy imports.
main = node_entry('throw_learner.learner_node', reads_graph=True)
policy_main = node_entry('throw_learner.policy_node')
