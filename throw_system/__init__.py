"""The whole system at once: starting the nodes as processes, and `make demo`."""
