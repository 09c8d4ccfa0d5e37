"""The throwing model (pure numpy) and the simulator node that serves it over ROS 2."""
from msg_utils.entry import node_entry

# The console script (setup.py): the signal flag first, then throw_sim.sim_node's
# heavy imports.
main = node_entry('throw_sim.sim_node')
