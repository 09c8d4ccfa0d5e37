"""The live view: the system's topics relayed to the Foxglove app over WebSocket."""
from msg_utils.entry import node_entry

# The console script (setup.py): the signal flag first, then throw_viz.viz_node's
# heavy imports.
main = node_entry('throw_viz.viz_node', reads_graph=True)
