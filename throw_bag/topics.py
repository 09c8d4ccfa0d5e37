"""The topics this system publishes, resolved in the root namespace, with their types
and offered QoS: what the recorder subscribes to before their publishers exist (so a
short-lived learner loses nothing), and what replay looks for."""
from __future__ import annotations

from msg_utils import qos
from msg_utils.names import Topic
from throw_contract import names as contract
from throw_learner import interface as learner
from throw_robot import interface as robot
from throw_sim import interface as sim

ROSOUT = Topic('/rosout', 'rcl_interfaces/msg/Log', qos.ROSOUT)

SYSTEM_TOPICS: dict[str, Topic] = {
    **sim.NAMES.resolved_topics(),
    **learner.NAMES.resolved_topics(),
    **robot.NAMES.resolved_topics(),
    ROSOUT.name: ROSOUT,
}

PROGRESS = learner.PROGRESS.resolved(learner.NODE)
MARKERS = contract.MARKERS.resolved(sim.NODE)
SERVICE_EVENTS = contract.SERVICE_EVENTS.resolved(sim.NODE)
MODEL = sim.MODEL.resolved(sim.NODE)
THROW_TOPICS = tuple(t.resolved(sim.NODE) for t in contract.THROW_TOPICS)
