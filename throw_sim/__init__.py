"""The throwing model (pure numpy) and the simulator node that serves it over ROS 2."""
