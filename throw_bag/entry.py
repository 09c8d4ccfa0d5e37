"""Console entry point of the recorder: the signal flag first, then the heavy imports."""
from msg_utils.signals import SignalFlag


def throw_record():
    flag = SignalFlag().install()
    from throw_bag.record_node import main

    return main(flag=flag)
