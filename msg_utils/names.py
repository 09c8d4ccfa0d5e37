"""Topics and services named as a node names them, and resolved as the graph sees them.

Nodes use relative names (`joint_states`, `~/markers`), as turtlesim does, so a
node started in a namespace publishes in that namespace. Tools that need the
resolved name (the recorder's default topics, replay, the Foxglove layout) ask
for it here instead of spelling it out again.
"""
from __future__ import annotations

from dataclasses import dataclass

from rclpy.qos import QoSProfile


def resolve(name: str, node: str, namespace: str = '/') -> str:
    """The fully qualified name of `name` as used by node `node` in `namespace`."""
    from rclpy.expand_topic_name import expand_topic_name

    return expand_topic_name(name, node, namespace)


@dataclass(frozen=True)
class Topic:
    """One topic a node publishes: its relative name, its type and the QoS it offers."""

    name: str
    type: str
    qos: QoSProfile

    def resolved(self, node: str, namespace: str = '/') -> str:
        return resolve(self.name, node, namespace)


@dataclass(frozen=True)
class NodeNames:
    """A node's default name and the topics and services it owns."""

    node: str
    topics: tuple[Topic, ...] = ()
    services: tuple[str, ...] = ()

    def resolved_topics(self, namespace: str = '/') -> dict[str, Topic]:
        return {t.resolved(self.node, namespace): t for t in self.topics}

    def resolved_service(self, name: str, namespace: str = '/') -> str:
        return resolve(name, self.node, namespace)
