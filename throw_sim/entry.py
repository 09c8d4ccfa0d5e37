"""Console entry point of the simulator: the signal flag first, then the heavy imports."""
from msg_utils.signals import SignalFlag


def throw_sim():
    flag = SignalFlag().install()
    from throw_sim.sim_node import main

    return main(flag=flag)
