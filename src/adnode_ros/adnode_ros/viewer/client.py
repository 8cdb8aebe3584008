"""A Foxglove WebSocket protocol client (what the Foxglove app does when it connects): it
reads the advertised channels, subscribes to the topics asked for and keeps every message it
receives. ``adnode bench graph --view`` keeps one connected while it measures; the live view's
test decodes what it received.

The protocol (foxglove.sdk.v1, formerly foxglove.websocket.v1): JSON text frames ``serverInfo``
and ``advertise`` / ``unadvertise`` (channels: id, topic, encoding, schemaName, schema); the
client answers ``subscribe`` with its own subscription ids; each message comes as a binary frame
``0x01 | subscription id (u32 LE) | log time (u64 LE, ns) | payload``.
"""

from __future__ import annotations

import json
import socket
import struct
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA = 0x01
HEADER = struct.Struct("<BIQ")


@dataclass(frozen=True)
class Received:
    """One message: its topic, log time (ns) and payload (CDR or JSON bytes)."""

    topic: str
    log_time_ns: int
    payload: bytes


class FoxgloveClient:
    """Connects to ``ws://host:port`` and, on a thread of its own, subscribes to ``topics``
    (None: every advertised one) as they are advertised, keeping what arrives.

    Attributes:
        channels: topic → the advertised channel (a dict: id, encoding, schemaName, …).
        received: every message, in arrival order.
    """

    def __init__(self, host: str, port: int, topics: Iterable[str] | None = None,
                 connect_timeout_s: float = 30.0) -> None:
        self.topics = None if topics is None else set(topics)
        self.channels: dict[str, dict] = {}
        self.received: list[Received] = []
        self._subscribed: dict[int, str] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._ws = None
        self._thread = threading.Thread(target=self._run, args=(f"ws://{host}:{port}",
                                                                connect_timeout_s),
                                        name="foxglove-client", daemon=True)
        self._thread.start()
        self._ready.wait()
        if self._error is not None:
            raise self._error

    def _run(self, url: str, timeout_s: float) -> None:
        try:
            ws = _connect(url, timeout_s)
        except BaseException as exc:   # handed to the constructor
            self._error = exc
            self._ready.set()
            return
        with ws:
            self._ws = ws
            self._ready.set()
            try:
                while not self._stop.is_set():
                    try:
                        frame = ws.recv(timeout=0.2)
                    except TimeoutError:
                        continue
                    if isinstance(frame, str):
                        self._on_text(json.loads(frame))
                    elif frame and frame[0] == MESSAGE_DATA:
                        _, sub, log_time = HEADER.unpack_from(frame)
                        with self._lock:
                            self.received.append(Received(self._subscribed.get(sub, "?"),
                                                          log_time, bytes(frame[HEADER.size:])))
            except ConnectionClosed:
                return

    def _on_text(self, msg: dict) -> None:
        if msg.get("op") != "advertise":
            return
        wanted = []
        with self._lock:
            for channel in msg["channels"]:
                self.channels[channel["topic"]] = channel
                if self.topics is None or channel["topic"] in self.topics:
                    sub = len(self._subscribed) + 1
                    self._subscribed[sub] = channel["topic"]
                    wanted.append({"id": sub, "channelId": channel["id"]})
        if wanted:
            self._ws.send(json.dumps({"op": "subscribe", "subscriptions": wanted}))

    def subscribed(self) -> set[str]:
        """The topics subscribed to so far."""
        with self._lock:
            return set(self._subscribed.values())

    def messages(self, topic: str) -> list[Received]:
        """What arrived on ``topic`` so far."""
        with self._lock:
            return [r for r in self.received if r.topic == topic]

    def counts(self) -> dict[str, int]:
        """Messages received per topic."""
        with self._lock:
            out: dict[str, int] = {}
            for r in self.received:
                out[r.topic] = out.get(r.topic, 0) + 1
            return out

    def close(self) -> None:
        """Stop reading and close the connection."""
        self._stop.set()
        self._thread.join(timeout=5.0)


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port free on ``host`` now (for a view to serve on)."""
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def _connect(url: str, timeout_s: float) -> ClientConnection:
    """The WebSocket connection, retried until the server listens or ``timeout_s`` passes."""
    end = time.monotonic() + timeout_s
    while True:
        try:
            return connect(url, subprotocols=SUBPROTOCOLS, open_timeout=5.0, max_size=None)
        except (OSError, TimeoutError):
            if time.monotonic() > end:
                raise
            time.sleep(0.2)
