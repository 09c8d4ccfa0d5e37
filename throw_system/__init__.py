"""The whole system at once: starting the nodes as processes, `make demo`, and the
console entries that wire the learner's nodes to what knows the simulator's models."""
from msg_utils.entry import node_entry

# The console scripts (setup.py) of the learner and the policy node: the signal flag
# first, then the node's heavy imports, and the model view handed to its main.
learner_main = node_entry('throw_learner.learner_node', reads_graph=True,
                          view='throw_system.model_view:VIEW')
policy_main = node_entry('throw_learner.policy_node', view='throw_system.model_view:VIEW')
