"""Experiments over the learners: the homework grid, its statistics and reports, and the
aRT benchmark with COCO's runtime measures. Runs algorithms in-process or through ROS;
the learner node imports nothing of it."""
