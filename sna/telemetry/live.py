"""Live streaming of a run over the Foxglove WebSocket protocol (``sna run --live``).

:class:`LiveStream` is one more sink of :class:`sna.telemetry.mcap_log.RunLogger`: every message
the logger writes to the MCAP log is also published, with the same bytes, topic and schema, on a
Foxglove WebSocket server (the ``foxglove-sdk`` package's server, in a context of its own, so
nothing else in the process logs to it). Foxglove connects to ``ws://HOST:PORT``.

- Pacing: the stream holds the loop back to ``speed`` times real time (``speed=None``: as fast
  as the loop runs). Only wall time is spent: the simulation and the log are the same at any
  speed, with or without viewers.
- Viewers never stall the run: the server buffers a bounded number of messages per client and
  drops the oldest for a slow one; a disconnect only ends that client's subscriptions.
- Late viewers: topics written once or on change (obstacles, paths, the aircraft model,
  detections, the event history, the danger map, the hits so far) are re-sent when a client
  subscribes to them, from the loop's thread at its next message.
- The server binds to loopback (127.0.0.1) unless told otherwise.
- Every topic of :data:`sna.telemetry.topics.TOPICS` is advertised from the start (a topic
  that a run never writes, such as moving obstacles in a static world, stays silent).
- Protocol: foxglove-sdk speaks the Foxglove WebSocket protocol under its current name,
  subprotocol ``foxglove.sdk.v1`` (the current Foxglove app); clients that only offer the old
  name ``foxglove.websocket.v1`` (the open-source Studio 1.48) are refused at the handshake.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import foxglove
from foxglove.websocket import ServerListener
from mcap_protobuf.schema import build_file_descriptor_set

from sna.errors import LiveStreamError
from sna.telemetry.topics import TOPICS

__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "LATCHED_KEYS", "LiveStream", "parse_address"]

logger = logging.getLogger(__name__)

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
LATCHED_KEYS = frozenset(
    ("obstacles", "moving", "paths", "aircraft", "detections", "history", "grid", "hits")
)
"""Topic keys whose latest message a newly subscribed client gets at once."""
_MIN_SLEEP_S = 0.002  # pacing sleeps only when the loop is this far ahead of the clock


def parse_address(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` → (host, port); host defaults to loopback. Raises ValueError."""
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host = DEFAULT_HOST
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"expected [HOST:]PORT, got {text!r}") from None
    if not 0 <= port <= 65535:
        raise ValueError(f"port must be 0..65535, got {port}")
    return (host or DEFAULT_HOST), port


class _Subscriptions(ServerListener):
    """Collects the channels clients subscribe to (called on the server's threads)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.pending: set[int] = set()
        self.subscribers = 0

    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self.lock:
            self.pending.add(int(channel.id))
            self.subscribers += 1

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        with self.lock:
            self.subscribers -= 1


class LiveStream:
    """A Foxglove WebSocket server that streams a run while it flies.

    ``speed``: simulated seconds per wall second (1.0 real time); ``None`` streams as fast as
    the loop runs. ``port=0`` picks a free port (see :attr:`port`).
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        *,
        speed: float | None = 1.0,
        name: str = "sna",
        message_backlog_size: int = 1024,
    ) -> None:
        if speed is not None and not speed > 0:
            raise ValueError(f"speed must be > 0 or None, got {speed}")
        self.speed = speed
        self._context = foxglove.Context()
        self._listener = _Subscriptions()
        self._channels: dict[str, foxglove.Channel] = {}
        self._by_id: dict[int, str] = {}
        # Every topic is advertised before the server starts: with foxglove-sdk 0.30.3 a client
        # that subscribes to a channel advertised while Python holds the GIL (the loop always
        # does) is often told "Unknown channel ID"; channels that exist when it connects work.
        for key, topic in TOPICS.items():
            descriptor = topic.message_type.DESCRIPTOR
            schema = build_file_descriptor_set(topic.message_type).SerializeToString()
            self.add_channel(key, topic.name, descriptor.full_name, schema)
        try:
            self._server = foxglove.start_server(
                name=name,
                host=host,
                port=port,
                context=self._context,
                server_listener=self._listener,
                message_backlog_size=message_backlog_size,
            )
        except Exception as error:  # the SDK raises its own RuntimeError kinds
            raise LiveStreamError(f"--live {host}:{port}: cannot serve ({error})") from error
        self.host = host
        self.port = int(self._server.port)
        self._latest: dict[str, bytes] = {}
        self._t0_ns: int | None = None
        self._wall0_s = 0.0
        self.published = 0
        logger.info("live stream on ws://%s:%d", host, self.port)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def add_channel(self, key: str, topic: str, schema_name: str, schema_data: bytes) -> None:
        """Advertise ``topic`` with its protobuf schema (a FileDescriptorSet); a no-op for a
        topic of :data:`TOPICS` (advertised from the start)."""
        if key in self._channels:
            return
        channel = foxglove.Channel(
            topic,
            schema=foxglove.Schema(name=schema_name, encoding="protobuf", data=schema_data),
            message_encoding="protobuf",
            context=self._context,
        )
        self._channels[key] = channel
        self._by_id[int(channel.id())] = key

    def publish(self, key: str, data: bytes, t_ns: int) -> None:
        """Send one message at simulated time ``t_ns`` (after pacing to the wall clock)."""
        self._pace(t_ns)
        if key in LATCHED_KEYS:
            self._latest[key] = data
        if self._listener.pending:
            self._resend(t_ns)
        self._channels[key].log(data, log_time=t_ns)
        self.published += 1

    def _resend(self, t_ns: int) -> None:
        with self._listener.lock:
            pending, self._listener.pending = self._listener.pending, set()
        for channel_id in sorted(pending):
            key = self._by_id.get(channel_id)
            if key is not None and key in self._latest:
                self._channels[key].log(self._latest[key], log_time=t_ns)

    def _pace(self, t_ns: int) -> None:
        if self.speed is None:
            return
        if self._t0_ns is None:
            self._t0_ns, self._wall0_s = t_ns, time.monotonic()
            return
        ahead_s = self._wall0_s + (t_ns - self._t0_ns) / 1e9 / self.speed - time.monotonic()
        if ahead_s > _MIN_SLEEP_S:
            time.sleep(ahead_s)

    def close(self) -> None:
        """Stop the server (idempotent)."""
        if self._server is not None:
            self._server.stop()
            self._server = None  # type: ignore[assignment]

    def __enter__(self) -> LiveStream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
