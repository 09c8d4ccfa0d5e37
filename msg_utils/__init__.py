"""ROS plumbing that knows nothing of throwing: numpy <-> message fields, message
definitions, topic names, QoS profiles, parameter tables and the one node main()."""
