"""Console entry point of the learner: the signal flag first, then the heavy imports."""
from msg_utils.signals import SignalFlag


def throw_learner():
    flag = SignalFlag().install()
    from throw_learner.learner_node import main

    return main(flag=flag)
