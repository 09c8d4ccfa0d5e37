"""Recording and replay: rosbag2 MCAP bags written and read, the recorder node, and
throw_replay (info, play, render, recover)."""
