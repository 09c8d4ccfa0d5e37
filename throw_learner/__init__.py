"""Policy-search algorithms, the learner node and the experiments."""
