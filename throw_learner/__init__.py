"""Policy search: the ask/tell algorithms (no ROS), the learner node with its two
front ends, its clients and its run folders, and the node that serves a learned
contextual policy. It knows no model: what a run learns of one, it learns from its
servers (and, through a model view, from the layer that wires its executables)."""
