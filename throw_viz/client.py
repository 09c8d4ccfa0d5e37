"""A Foxglove WebSocket client, as the Foxglove app speaks to foxglove-sdk's server:
what the tests and `make bench` watch a live view or a `play --foxglove` with."""
from __future__ import annotations

import json
import socket
import struct
import threading
import time
from urllib.parse import urlparse


class FoxgloveViewer:
    """A viewer on url (ws://host:port), reading in a thread of its own.

    It subscribes to every advertised channel whose topic is in `topics` (None:
    all) and keeps each message as (topic, log_time_ns, payload). With
    read=False it stops reading once it has subscribed to the first advertised
    channels: a viewer that never keeps up.
    """

    SUBPROTOCOL = 'foxglove.sdk.v1'

    def __init__(self, url, topics=None, read=True):
        self.topics, self.read = topics, read
        self.channels = {}  # topic -> the advertised channel (a dict, as sent)
        self.messages = []
        self.by_id = {}
        self.closed = False
        self.connected = threading.Event()
        self.thread = threading.Thread(target=self._run, args=(url,), daemon=True)
        self.thread.start()
        if not self.connected.wait(10):
            raise ConnectionError(f'no Foxglove server at {url}')

    def _run(self, url):
        import websockets.sync.client

        sock = None
        if not self.read:  # a small receive window: what the server sends piles up on its side
            where = urlparse(url)
            sock = socket.socket()
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            sock.connect((where.hostname, where.port))
        with websockets.sync.client.connect(url, subprotocols=[self.SUBPROTOCOL], max_size=None,
                                            sock=sock, max_queue=1, close_timeout=1,
                                            # a viewer that stopped reading answers no ping
                                            ping_interval=None) as self.ws:
            self.connected.set()
            self._loop()
            while not self.closed:  # a viewer that stopped reading stays connected
                time.sleep(0.1)

    def _loop(self):
        try:
            while not self.closed:
                try:
                    frame = self.ws.recv(timeout=0.1)
                except TimeoutError:
                    continue
                if isinstance(frame, str):
                    message = json.loads(frame)
                    if message.get('op') == 'advertise':
                        for channel in message['channels']:
                            self.channels[channel['topic']] = channel
                            self.by_id[channel['id']] = channel['topic']
                            if self.topics is None or channel['topic'] in self.topics:
                                self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                                    {'id': channel['id'], 'channelId': channel['id']}]}))
                        if not self.read:
                            return  # subscribed to what was advertised: read no more
                elif frame[0] == 1:  # message data: subscription id, log time, payload
                    sub, log_time = struct.unpack_from('<IQ', frame, 1)
                    self.messages.append((self.by_id[sub], log_time, frame[13:]))
        except Exception:  # noqa: BLE001 - the server went away: what came is kept
            return

    def of(self, topic):
        """(log_time_ns, CDR payload) of each message on topic, in arrival order."""
        return [(t, payload) for name, t, payload in self.messages if name == topic]

    def wait_until(self, condition, timeout=30.0):
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                return False
            time.sleep(0.05)
        return True

    def close(self):
        self.closed = True
        self.thread.join(timeout=5)
