"""The receiver's inputs: the UDP side (socket, sender lock-on, session or a bridge) and
recording streams (an .ifp / .fap path, an .ifp stream on standard input).

This file knows where frames come from and who may send them; it knows nothing about
rendering or sinks (``receiver/daemon.py``). The OpenSeeFace / VMC inputs come from
``sender.bridges`` (they need the landmark geometry of sender/).
"""

from __future__ import annotations

import logging
import math
import select
import socket
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from protocol import (
    KIND_FAP,
    NEUTRAL,
    Event,
    FrameReceived,
    RawDatagram,
    ReceiverSession,
    StreamRestarted,
    StreamStarted,
    dequantise,
    join_datagram,
    quantise,
)
from protocol._datagram import HEADER_BYTES, VERSION
from receiver.playout import Playout

if TYPE_CHECKING:
    from receiver.daemon import ReceiverConfig, ReceiverStats

__all__ = ["NetworkInput", "fap_body_decoder", "recording_frames", "interpolate_at"]

logger = logging.getLogger(__name__)

_SHORTEST = HEADER_BYTES + 1


def fap_body_decoder() -> Callable[[RawDatagram], list[tuple[tuple[int, ...], bool]]]:
    """A ReceiverSession body decoder for FAP datagrams (payload kind 1)."""
    from protocol._fap_packet import decode_fap_datagram, parameters_from_fap_frame

    last: list[tuple[int, ...]] = [tuple(int(c) for c in quantise(NEUTRAL))]

    def decode(raw: RawDatagram) -> list[tuple[tuple[int, ...], bool]]:
        datagram = decode_fap_datagram(join_datagram(raw))
        out = []
        for frame in datagram.frames:
            if frame is None:
                out.append((last[0], False))
                continue
            codes = tuple(int(c) for c in quantise(parameters_from_fap_frame(frame)))
            last[0] = codes
            out.append((codes, True))
        return out

    return decode


def _bound_socket(listen: tuple[str, int]) -> socket.socket:
    """A UDP socket bound to ``listen``, of its address family (IPv4 or IPv6)."""
    family, _, _, _, sockaddr = socket.getaddrinfo(
        listen[0], listen[1], socket.AF_UNSPEC, socket.SOCK_DGRAM
    )[0]
    sock = socket.socket(family, socket.SOCK_DGRAM)
    try:
        sock.bind(sockaddr)
    except OSError:
        sock.close()
        raise
    return sock


class NetworkInput:
    """The UDP side: bound socket, sender lock-on, session; frames into a Playout."""

    def __init__(self, config: ReceiverConfig, playout: Playout, stats: ReceiverStats) -> None:
        assert config.listen is not None
        self.config = config
        self.playout = playout
        self.stats = stats
        self.sock = _bound_socket(config.listen)
        self.sock.setblocking(False)
        self.guard = None
        verifier = None
        if config.key is not None:
            from protocol._auth import ReplayGuard

            self.guard = ReplayGuard(config.key)
            verifier = self.guard
        self.session = ReceiverSession(
            body_decoders={KIND_FAP: fap_body_decoder()}, verifier=verifier
        )
        self.bridge: Any = None
        self.bridge_frames = 0
        if config.input_format != "ours":
            # OpenSeeFace / VMC need the landmark geometry of sender/, so they live there
            from sender.bridges import OsfInput, VmcInput

            inputs = {"osf": OsfInput, "vmc": VmcInput}
            if config.input_format not in inputs:
                raise ValueError(f"input format {config.input_format!r}: expected ours, osf or vmc")
            self.bridge = inputs[config.input_format]()
        self._t0 = time.monotonic()
        self.locked: tuple[str, int] | None = None
        self.last_heard = -math.inf
        self.last_any = -math.inf
        self.fps: float | None = None
        self._decoded_at: dict[int, tuple[float, float]] = {}
        self._pending_display: deque[tuple[int, float, float]] = deque(maxlen=512)

    @property
    def address(self) -> tuple[str, int]:
        host, port = self.sock.getsockname()[:2]
        return str(host), int(port)

    def _allowed(self, addr: tuple[str, int]) -> bool:
        if not self.config.peers:
            return True
        return any(
            addr[0] == host and (port is None or port == addr[1])
            for host, port in self.config.peers
        )

    def wait(self, timeout: float) -> bool:
        readable, _, _ = select.select([self.sock], [], [], max(0.0, timeout))
        return bool(readable)

    def drain(self, deadline: float) -> int:
        """Take datagrams until none is waiting or ``deadline`` (monotonic) passes."""
        taken = 0
        while time.monotonic() < deadline:
            for _ in range(16):
                try:
                    data, addr = self.sock.recvfrom(2048)
                except (BlockingIOError, InterruptedError):
                    return taken
                taken += 1
                self._one(data, addr[:2])
        return taken

    def _one(self, data: bytes, addr: tuple[str, int]) -> None:
        self.stats.datagrams += 1
        mono = time.monotonic()
        self.last_any = mono
        if not self._allowed(addr) or (
            self.locked is not None
            and addr != self.locked
            and mono - self.last_heard <= self.config.relock_s
        ):
            self.stats.foreign += 1
            return
        if self.bridge is not None:
            self._bridged(data, addr, mono)
            return
        if len(data) < _SHORTEST or data[0] >> 6 != VERSION:
            self.stats.prefiltered += 1  # not a v1 datagram: no need to parse it
            return
        wall = time.time()
        if self.guard is not None:
            self.guard.now = wall
        self._handle(self.session.receive_datagram(data, wall), addr, mono)

    def poll(self) -> None:
        """Decode what waited for a missing datagram once its reordering window passed."""
        if self.bridge is None and self.locked is not None:
            self._handle(self.session.poll(time.time()), self.locked, time.monotonic())

    def _handle(self, events: list[Event], addr: tuple[str, int], mono: float) -> None:
        decoded = False
        for event in events:
            if isinstance(event, FrameReceived):
                decoded = True
                self._frame(event, mono)
            elif isinstance(event, StreamStarted | StreamRestarted):
                decoded = True
                self.fps = event.fps
                if isinstance(event, StreamRestarted):
                    self.playout.reset()
        if decoded:
            if self.locked != addr:
                if self.locked is not None:
                    logger.info("receiver: sender %s:%d took over", *addr)
                self.locked = addr
            self.last_heard = mono

    def _bridged(self, data: bytes, addr: tuple[str, int], mono: float) -> None:
        """An OpenSeeFace / VMC datagram: its vectors play at their arrival times."""
        vectors = self.bridge.feed(data, time.time())
        for values in vectors:
            self.bridge_frames += 1
            self.playout.push(mono - self._t0, values, True, mono)
            mono += 1e-6  # several in one datagram: keep them distinct and in order
        if vectors:
            self.locked, self.last_heard = addr, time.monotonic()

    def _frame(self, event: FrameReceived, mono: float) -> None:
        fps = self.fps or 30.0
        media = event.clock / fps
        self.playout.push(media, event.parameters(), event.tracked, mono)
        self.stats.latency_ms.append(event.latency_ms)
        self._decoded_at[event.clock] = (mono, event.latency_ms)
        if len(self._decoded_at) > 512:
            for clock in sorted(self._decoded_at)[:256]:
                del self._decoded_at[clock]

    def shown(self, media_time: float, done: float) -> None:
        """A frame showing ``media_time`` finished rendering at ``done`` (monotonic)."""
        if not math.isfinite(media_time):
            return
        fps = self.fps or 30.0
        clock = int(math.floor(media_time * fps + 1e-6))
        entry = self._decoded_at.pop(clock, None)
        if entry is not None:
            decoded, latency = entry
            self.stats.display_latency_ms.append(latency + (done - decoded) * 1000.0)

    def close(self) -> None:
        self.sock.close()


def interpolate_at(
    buffered: list[tuple[float, npt.NDArray[np.float64], bool]], t: float
) -> npt.NDArray[np.float64]:
    t0, p0, _ = buffered[0]
    if len(buffered) < 2 or t <= t0:
        return p0
    t1, p1, _ = buffered[1]
    if t1 <= t0:
        return p1
    u = min(max((t - t0) / (t1 - t0), 0.0), 1.0)
    return p0 + (p1 - p0) * u


def recording_frames(
    config: ReceiverConfig, counts: dict[str, int]
) -> Iterator[tuple[float, Any, bool]]:
    """(time s, params (10,), tracked) of a recording file or an .ifp stream on stdin."""
    from protocol import RecordedFrame, RecordingDecoder, RecordingTruncated

    hold = NEUTRAL.copy()
    if config.path is not None and not config.stdin:
        recording = _read_any(config.path)
        if getattr(recording, "truncated", False):
            logger.warning(
                "recording %s ended early: playing its %d whole frames", config.path, len(recording)
            )
        times = recording.frame_times()
        for t, params, tracked in zip(
            times, recording.parameters(), recording.tracked, strict=True
        ):
            counts["frames"] = counts.get("frames", 0) + 1
            yield float(t), params, bool(tracked)
        return
    decoder = RecordingDecoder()
    stream = sys.stdin.buffer
    while True:
        chunk = stream.read1(65536) if hasattr(stream, "read1") else stream.read(65536)
        items = decoder.feed(chunk) if chunk else decoder.close()
        for item in items:
            if isinstance(item, RecordedFrame):
                counts["frames"] = counts.get("frames", 0) + 1
                params = dequantise(np.array(item.codes, dtype=np.uint8))
                hold = params if item.tracked else hold
                yield item.time, params, item.tracked
            elif isinstance(item, RecordingTruncated):
                logger.warning(
                    "recording on standard input ended early after %d frames", item.frames
                )
        if not chunk or decoder.finished:
            return


def _read_any(path: Path) -> Any:
    if Path(path).suffix.lower() == ".fap":
        from protocol import read_fap_recording

        return read_fap_recording(path)
    from protocol import read_recording

    return read_recording(path)
