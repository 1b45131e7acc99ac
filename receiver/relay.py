"""The receiver's UDP input for programs that pass frames on instead of rendering them
(the browser receiver's server): the same socket, sender lock, key and flood rules as
``inkface receive``, with every decoded frame handed to a callback.

This file knows how to tap ``NetworkInput``'s decoded frames; the rules themselves are
``receiver/_inputs.py``'s (docs/protocol.md 4.5), unchanged. It knows nothing about what
the frames are passed on to.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from inkface.protocol import Event, FrameReceived, StreamRestarted
from inkface.receiver._inputs import NetworkInput
from inkface.receiver.daemon import ReceiverConfig, ReceiverStats
from inkface.receiver.playout import Playout

__all__ = ["RelayedFrame", "UdpRelay"]

Peer = tuple[str, int | None]


@dataclass(frozen=True, slots=True)
class RelayedFrame:
    """A frame the locked sender sent: its ten codes, whether a face was tracked, its
    place on the sender's timeline (s), the sender's capture time on this host's wall
    clock (s, ``time.time()``: arrival minus the stream's latency), and whether the
    sender's stream restarted just before it (a new timeline)."""

    codes: tuple[int, ...]
    tracked: bool
    media_s: float
    captured_wall_s: float
    restart: bool


class _Tap(NetworkInput):
    """NetworkInput whose decoded frames also go to a callback (on the input thread)."""

    on_frame: Callable[[RelayedFrame], None]
    _restarted: bool = False

    def _frame(self, event: FrameReceived, mono: float) -> None:
        super()._frame(event, mono)
        fps = self.fps or 30.0
        captured = time.time() - max(0.0, event.latency_ms) / 1000.0
        restart, self._restarted = self._restarted, False
        self.on_frame(
            RelayedFrame(tuple(event.codes), event.tracked, event.clock / fps, captured, restart)
        )

    def _handle(self, events: list[Event], addr: tuple[str, int], mono: float) -> None:
        if any(isinstance(e, StreamRestarted) for e in events):
            self._restarted = True
        super()._handle(events, addr, mono)


class UdpRelay:
    """Reads ``listen`` on a thread of its own; ``on_frame`` gets each decoded frame there.

    listen: the UDP address to bind (the only one bound). key: the pre-shared key (only
    authenticated datagrams are taken). peers: the allowed senders (default: the first
    sender locks). ``poll()`` (any thread, a few times a frame) decodes what waited for
    reordering; ``close()`` stops the thread and the socket.
    """

    def __init__(
        self,
        listen: tuple[str, int],
        on_frame: Callable[[RelayedFrame], None],
        *,
        key: bytes | None = None,
        peers: tuple[Peer, ...] = (),
        fps: float = 30.0,
    ) -> None:
        config = ReceiverConfig(artset="", sink="null", listen=listen, key=key, peers=peers)
        self.stats = ReceiverStats()
        self._input = _Tap(config, Playout(), self.stats)
        self._input.on_frame = on_frame
        self._period = 1.0 / fps

    @property
    def address(self) -> tuple[str, int]:
        return self._input.address

    @property
    def fps(self) -> float | None:
        """The stream's rate once a sender's key datagram told it."""
        return self._input.fps

    @property
    def locked(self) -> tuple[str, int] | None:
        return self._input.locked

    def start(self) -> None:
        self._input.start(self._period)

    def poll(self) -> None:
        """Decode what waited for its time (reordering); raises what stopped the input."""
        if self._input.error is not None:
            raise self._input.error
        with self._input.lock:
            self._input.poll()

    def counters(self) -> dict[str, int]:
        """Datagrams, foreign (refused by the lock), decoded frames, lost, unauthenticated."""
        c = self._input.session.counters
        return {
            "datagrams": self.stats.datagrams,
            "foreign": self.stats.foreign,
            "frames_decoded": c.frames_decoded,
            "lost": c.lost,
            "unauthenticated": c.unauthenticated,
        }

    def close(self) -> None:
        self._input.close()
