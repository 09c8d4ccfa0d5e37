"""ROS 2 messages to the Foxglove app, through foxglove-sdk's own WebSocket server.

Each topic becomes a channel with the topic's `ros2msg` schema (the text the bags
carry) and `cdr` encoding; messages go out as the CDR bytes they came as. The
SDK queues each viewer's messages in its own outbox and drops the oldest when a
viewer does not keep up, so a relaying node never waits for a viewer. The SDK
says when it drops (its log, once per episode, with no count); the relay counts
those reports per viewer, and counts the messages it relayed while each viewer
was subscribed.
"""
from __future__ import annotations

import logging
import threading

from msg_utils.schemas import message_definition

# What the SDK's logger says when it starts dropping for a viewer.
_DROP_LOGGER = 'foxglove.websocket.connected_client.send_lossy'


class RelayError(RuntimeError):
    """The server could not start (a port in use, a host that is not this machine's)."""


class _DropReports(logging.Handler):
    def __init__(self):
        super().__init__(level=logging.INFO)
        self.by_viewer = {}
        self.counting = threading.Lock()  # not `lock`: Handler holds that one around emit()

    def emit(self, record):
        text = record.getMessage()
        if 'full' in text:
            viewer = text.split('client ', 1)[-1].split(' ', 1)[0]
            with self.counting:
                self.by_viewer[viewer] = self.by_viewer.get(viewer, 0) + 1


def _route_sdk_logs() -> None:
    """Let the SDK log at INFO (its drop reports are INFO) without printing its INFO
    chatter: warnings and errors reach stderr as Python prints them with no set-up."""
    import foxglove

    root = logging.getLogger()
    if not root.handlers:
        handler = logging.StreamHandler()
        handler.setLevel(logging.WARNING)
        handler.setFormatter(logging.Formatter('%(message)s'))
        root.addHandler(handler)
    logging.getLogger('foxglove').setLevel(logging.INFO)
    foxglove.set_log_level('INFO')  # only the first call counts, and it must come first


class FoxgloveRelay:
    """A Foxglove WebSocket server on host:port (port 0: a free one)."""

    def __init__(self, host: str = '127.0.0.1', port: int = 8765, name: str = 'ball_throw',
                 backlog: int = 1024):
        import foxglove
        from foxglove.websocket import ServerListener

        relay = self

        class Listener(ServerListener):
            def on_subscribe(self, client, channel):
                with relay.lock:
                    relay.viewers.setdefault(client.id, set()).add(channel.topic)

            def on_unsubscribe(self, client, channel):
                with relay.lock:
                    relay.viewers.get(client.id, set()).discard(channel.topic)

        self.lock = threading.Lock()
        self.viewers = {}  # client id -> topics it subscribes to
        self.channels = {}
        self.sent = 0
        self.drops = _DropReports()
        _route_sdk_logs()
        logging.getLogger(_DROP_LOGGER).addHandler(self.drops)
        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(name=name, host=host, port=port,
                                                context=self.context, message_backlog_size=backlog,
                                                server_listener=Listener())
        except Exception as exc:  # the SDK raises its own RuntimeError kinds for a bad bind
            logging.getLogger(_DROP_LOGGER).removeHandler(self.drops)
            raise RelayError(f'cannot serve Foxglove on {host}:{port}: {exc}') from None
        self.host = host

    @property
    def port(self) -> int:
        return self.server.port

    @property
    def url(self) -> str:
        host = 'localhost' if self.host in ('127.0.0.1', '0.0.0.0', '::') else self.host
        return f'ws://{host}:{self.port}'

    def advertise(self, topic: str, type_name: str, definition: bytes | None = None,
                  encoding: str = 'ros2msg'):
        """The channel of topic (made and advertised to every viewer on first use), with
        the given schema, or the installed definition of type_name (UnknownType if
        there is none)."""
        from foxglove import Channel, Schema

        channel = self.channels.get(topic)
        if channel is None:
            schema = Schema(name=type_name, encoding=encoding,
                            data=definition or message_definition(type_name).encode())
            channel = self.channels[topic] = Channel(topic, schema=schema, message_encoding='cdr',
                                                     context=self.context)
        return channel

    def send(self, channel, data: bytes, log_time_ns: int) -> None:
        channel.log(bytes(data), log_time=int(log_time_ns))
        self.sent += 1

    def watched(self) -> bool:
        """True once some viewer subscribes to some channel."""
        return self.watchers() > 0

    def watchers(self) -> int:
        """How many viewers subscribe to some channel now."""
        with self.lock:
            return sum(1 for topics in self.viewers.values() if topics)

    def dropped_reports(self) -> dict:
        """{viewer address: times the SDK reported its outbox full and dropped for it}."""
        with self.drops.counting:
            return dict(self.drops.by_viewer)

    def stop(self) -> None:
        logging.getLogger(_DROP_LOGGER).removeHandler(self.drops)
        self.server.stop()

