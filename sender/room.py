"""The sender's side of a room: one participant's datagrams and presence into NATS.

This file knows the NATS client (nats-py, the ``rooms`` extra) and runs it on an
asyncio loop of its own thread, so the thread that hands it datagrams never waits on
the network; it knows nothing about tracking, sessions or bytes of a datagram: they go
out unchanged as the payload of ``inkface.room.<room>.<participant>`` (the subjects and
presence format are ``protocol``'s). Connection options (servers, ``--creds``) are
passed in from above.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from inkface.protocol import (
    ROOM_CONNECT_OPTIONS,
    ROOM_HEARTBEAT_S,
    InkfaceError,
    Presence,
    datagram_subject,
    encode_presence,
    presence_subject,
)

__all__ = ["PublisherStats", "RoomPublisher", "RoomPublishError", "nats_connect_options"]

logger = logging.getLogger(__name__)

CONNECT_TIMEOUT_S = 5.0


class RoomPublishError(InkfaceError):
    """The room's server could not be reached at start (names the servers)."""


@dataclass(slots=True)
class PublisherStats:
    published: int = 0
    """Datagrams handed to the connection."""
    dropped: int = 0
    """Datagrams dropped: the queue was full (the oldest goes) or the connection was down
    (reconnecting: a stale expression is worth nothing, the refresh slots repair)."""
    presence: int = 0
    reconnects: int = 0
    disconnects: int = 0


def nats_connect_options(options: Mapping[str, Any]) -> dict[str, Any]:
    """nats-py ``connect`` keywords for a live stream (``protocol.ROOM_CONNECT_OPTIONS``),
    a larger pending buffer for the publisher, and ``options`` (credentials) on top."""
    return {**ROOM_CONNECT_OPTIONS, "pending_size": 256 * 1024, **dict(options)}


class RoomPublisher:
    """Hands one participant's datagrams to NATS; socket-like (``sendto``, ``close``).

    ``publish``/``sendto`` never block: the datagram joins a bounded queue (the oldest is
    dropped when full) and the loop thread sends it. Presence (join, a heartbeat every
    ``ROOM_HEARTBEAT_S``, leave at ``close``) is tagged with ``key`` when given.
    """

    def __init__(
        self,
        servers: Sequence[str],
        room: str,
        name: str,
        *,
        artset: str | None = None,
        fps: float | None = None,
        key: bytes | None = None,
        options: Mapping[str, Any] | None = None,
        queue_limit: int = 64,
    ) -> None:
        self.servers = list(servers)
        self.subject = datagram_subject(room, name)
        self.presence_subject = presence_subject(room, name)
        self.name, self.artset, self.fps, self.key = name, artset, fps, key
        self.stats = PublisherStats()
        self._options = nats_connect_options(options or {})
        self._queue: deque[bytes] = deque(maxlen=queue_limit)
        self._lock = threading.Lock()
        self._loop = asyncio.new_event_loop()
        self._wake: asyncio.Event | None = None
        self._nc: Any = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._closing = False
        self._thread = threading.Thread(target=self._run, name="inkface-room-pub", daemon=True)

    # ---------------------------------------------------------------- the caller's side
    def start(self, timeout_s: float = CONNECT_TIMEOUT_S) -> RoomPublisher:
        """Connect (RoomPublishError when no server answers within ``timeout_s``)."""
        self._thread.start()
        if not self._ready.wait(timeout_s) or self._error is not None:
            reason = self._error or f"no answer in {timeout_s:g} s"
            self.close()
            raise RoomPublishError(f"cannot reach NATS at {','.join(self.servers)}: {reason}")
        return self

    def publish(self, data: bytes) -> None:
        """Queue one datagram (never blocks)."""
        with self._lock:
            if len(self._queue) == self._queue.maxlen:
                self.stats.dropped += 1
            self._queue.append(bytes(data))
        wake = self._wake
        if wake is not None and not self._loop.is_closed():
            with contextlib.suppress(RuntimeError):  # the loop just closed
                self._loop.call_soon_threadsafe(wake.set)

    def sendto(self, data: bytes, address: object = None) -> int:
        """``socket.sendto`` for the sender daemon: the address is the room's, not given."""
        self.publish(data)
        return len(data)

    def close(self, timeout_s: float = 2.0) -> None:
        """Send what is queued and the leave, then disconnect (idempotent)."""
        if self._closing:
            return
        self._closing = True
        if self._thread.is_alive() and not self._loop.is_closed():
            future = asyncio.run_coroutine_threadsafe(self._shutdown(), self._loop)
            with contextlib.suppress(Exception):
                future.result(timeout_s)
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout_s)
        if not self._thread.is_alive() and not self._loop.is_closed():
            self._loop.close()

    def __enter__(self) -> RoomPublisher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---------------------------------------------------------------- the loop thread
    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        self._loop.create_task(self._main())
        try:
            self._loop.run_forever()
        finally:
            with contextlib.suppress(Exception):
                self._loop.run_until_complete(self._loop.shutdown_asyncgens())

    async def _main(self) -> None:
        import nats

        self._wake = asyncio.Event()
        try:
            self._nc = await nats.connect(
                servers=self.servers,
                disconnected_cb=self._disconnected,
                reconnected_cb=self._reconnected,
                error_cb=self._on_error,
                **self._options,
            )
        except Exception as error:  # noqa: BLE001 - reported by start()
            self._error = error
            self._ready.set()
            return
        self._ready.set()
        await self._announce("join")
        beat = asyncio.ensure_future(self._heartbeat())
        try:
            await self._pump()
        finally:
            beat.cancel()

    async def _pump(self) -> None:
        assert self._wake is not None
        while not self._closing:
            await self._wake.wait()
            self._wake.clear()
            await self._send_queued()

    async def _send_queued(self) -> None:
        nc = self._nc
        while True:
            with self._lock:
                if not self._queue:
                    return
                data = self._queue.popleft()
            if nc is None or not nc.is_connected:
                self.stats.dropped += 1
                continue
            try:
                await nc.publish(self.subject, data)
                self.stats.published += 1
            except Exception as error:  # noqa: BLE001 - a connection lost mid-publish
                self.stats.dropped += 1
                logger.debug("room publish failed: %s", error)

    async def _heartbeat(self) -> None:
        while True:
            await asyncio.sleep(ROOM_HEARTBEAT_S)
            await self._announce("heartbeat")

    async def _announce(self, kind: str) -> None:
        nc = self._nc
        if nc is None or not nc.is_connected:
            return
        presence = Presence(kind, self.name, self.artset, self.fps)  # type: ignore[arg-type]
        with contextlib.suppress(Exception):
            await nc.publish(self.presence_subject, encode_presence(presence, self.key))
            self.stats.presence += 1

    async def _shutdown(self) -> None:
        if self._wake is not None:
            self._wake.set()
        await self._send_queued()
        nc = self._nc
        if nc is None:
            return
        await self._announce("leave")
        with contextlib.suppress(Exception):
            await asyncio.wait_for(nc.flush(), 1.0)
        with contextlib.suppress(Exception):
            await nc.close()

    async def _disconnected(self) -> None:
        self.stats.disconnects += 1

    async def _reconnected(self) -> None:
        self.stats.reconnects += 1
        logger.info("room: reconnected to %s", getattr(self._nc, "connected_url", None))
        await self._announce("join")

    async def _on_error(self, error: Exception) -> None:
        logger.debug("room connection: %s", error)
