"""Console entry point of the live view: the signal flag first, then the heavy imports."""
from msg_utils.signals import SignalFlag


def throw_viz():
    flag = SignalFlag().install()
    from throw_viz.viz_node import main

    return main(flag=flag)
