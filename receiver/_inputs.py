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
import struct
import sys
import threading
import time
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


_BATCH = 16  # datagrams decoded per hold of the lock
_SO_TIMESTAMPNS = 35  # Linux <asm-generic/socket.h>; the cmsg type is the same number
_TIMESPEC = struct.Struct("@qq")


def _enable_timestamps(sock: socket.socket) -> bool:
    """Ask the kernel to stamp each datagram with its arrival time (Linux); False if not."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
    except OSError:
        return False
    return True


class NetworkInput:
    """The UDP side: bound socket, sender lock-on, session; frames into a Playout.

    ``start()`` runs the reading on a thread of its own, so that the socket is read and
    every datagram decoded as it arrives, whatever rendering costs; ``lock`` guards the
    session and the playout, which the render loop reads under it. Arrival times are
    the kernel's (SO_TIMESTAMPNS) where it gives them, so a datagram that waited in the
    socket while the interpreter was busy still plays at the time it came. A flood
    costs the reader at most ``input_budget`` of each frame period in CPU time; the rest
    waits in the socket buffer. The buffer keeps the kernel's default size (about 200 KB,
    hundreds of our datagrams, seconds of any real stream): a larger one would hold
    seconds of a flood, and every real datagram would wait behind it.
    """

    def __init__(self, config: ReceiverConfig, playout: Playout, stats: ReceiverStats) -> None:
        assert config.listen is not None
        self.config = config
        self.playout = playout
        self.stats = stats
        self.lock = threading.Lock()
        self.sock = _bound_socket(config.listen)
        self.sock.setblocking(False)
        host, port = self.sock.getsockname()[:2]
        self._address = (str(host), int(port))
        self.receive_buffer = int(self.sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF))
        self.kernel_timestamps = _enable_timestamps(self.sock)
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
        self.backlog_max = 0
        self.input_delay_ms_max = 0.0
        self._decoded_at: dict[int, tuple[float, float]] = {}
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()
        self.error: BaseException | None = None

    @property
    def address(self) -> tuple[str, int]:
        """The bound address (the port the kernel chose for port 0)."""
        return self._address

    def _allowed(self, addr: tuple[str, int]) -> bool:
        if not self.config.peers:
            return True
        return any(
            addr[0] == host and (port is None or port == addr[1])
            for host, port in self.config.peers
        )

    # ------------------------------------------------------------ the reading thread
    def start(self, period: float) -> None:
        """Read on a thread of its own from now on (``period``: the flood budget's unit)."""
        if self._thread is not None:
            return
        self._thread = threading.Thread(
            target=self._read_loop, args=(period,), name="inkface-receive-input", daemon=True
        )
        self._thread.start()

    def _read_loop(self, period: float) -> None:
        # The budget is CPU time of this thread (what it takes from rendering), not wall
        # time: waiting for the interpreter lock while a frame renders costs rendering
        # nothing and must not use the budget up.
        budget = self.config.input_budget * period
        window_start, spent = time.monotonic(), 0.0
        try:
            while not self._stopping.is_set():
                now = time.monotonic()
                if now - window_start >= period:
                    window_start, spent = now, 0.0
                if spent >= budget:  # a flood: the rest of this period belongs to rendering
                    self._stopping.wait(window_start + period - now)
                    continue
                if not self.wait(0.05):
                    continue
                t0, c0 = time.perf_counter(), time.thread_time()
                taken = self.drain(budget - spent)
                cpu = time.thread_time() - c0
                spent += cpu
                self.backlog_max = max(self.backlog_max, taken)
                self.stats.input_ms.append((time.perf_counter() - t0) * 1000.0)
                self.stats.input_cpu_ms.append(cpu * 1000.0)
        except BaseException as error:  # noqa: BLE001 - handed to the render loop
            self.error = error
            logger.error("receiver input stopped: %s", error)

    def wait(self, timeout: float) -> bool:
        try:
            readable, _, _ = select.select([self.sock], [], [], max(0.0, timeout))
        except (OSError, ValueError):  # closed under us: the daemon is stopping
            return False
        return bool(readable)

    def drain(self, cpu_budget: float) -> int:
        """Take datagrams until none is waiting or this thread spent ``cpu_budget`` s."""
        taken = 0
        deadline = time.thread_time() + cpu_budget
        while time.thread_time() < deadline:
            batch = self._receive_batch()
            if not batch:
                return taken
            clock = (time.monotonic(), time.time())  # one read of the clocks a batch
            with self.lock:
                for data, addr, ancillary in batch:
                    self._one(data, addr, ancillary, clock)
            taken += len(batch)
            if len(batch) < _BATCH:
                return taken
        return taken

    def _receive_batch(self) -> list[tuple[bytes, tuple[str, int], list[Any]]]:
        """Up to _BATCH waiting datagrams, each with its ancillary data (kernel stamps)."""
        batch: list[tuple[bytes, tuple[str, int], list[Any]]] = []
        stamped = self.kernel_timestamps
        for _ in range(_BATCH):
            try:
                if stamped:
                    data, ancillary, _, addr = self.sock.recvmsg(2048, 64)
                else:
                    data, addr = self.sock.recvfrom(2048)
                    ancillary = []
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ICMP errors queued on the socket; not ours to stop on
                break
            batch.append((data, addr, ancillary))
        return batch

    def _arrival(self, ancillary: list[Any], clock: tuple[float, float]) -> tuple[float, float]:
        """(monotonic, wall) arrival time: the kernel's stamp if there is one and it is sane,
        else ``clock`` (when the datagram was read)."""
        mono, wall = clock
        for level, kind, data in ancillary:
            if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS and len(data) >= 16:
                seconds, nanos = _TIMESPEC.unpack_from(data)
                stamped = seconds + nanos * 1e-9
                waited = wall - stamped
                if 0.0 <= waited < 2.0:  # a stepped wall clock: keep the read time
                    self.input_delay_ms_max = max(self.input_delay_ms_max, waited * 1000.0)
                    return mono - waited, stamped
        return mono, wall

    def stop(self) -> None:
        self._stopping.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def _one(
        self, data: bytes, addr: Any, ancillary: list[Any], clock: tuple[float, float]
    ) -> None:
        """One datagram; the cheap refusals come before its arrival time is worked out."""
        self.stats.datagrams += 1
        addr = (addr[0], addr[1])
        read_at = clock[0]
        self.last_any = read_at
        if not self._allowed(addr) or (
            self.locked is not None
            and addr != self.locked
            and read_at - self.last_heard <= self.config.relock_s
        ):
            self.stats.foreign += 1
            return
        if self.bridge is None and (len(data) < _SHORTEST or data[0] >> 6 != VERSION):
            self.stats.prefiltered += 1  # not a v1 datagram: no need to parse it
            return
        mono, wall = self._arrival(ancillary, clock)
        if self.bridge is not None:
            self._bridged(data, addr, mono, wall)
            return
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

    def _bridged(self, data: bytes, addr: tuple[str, int], mono: float, wall: float) -> None:
        """An OpenSeeFace / VMC datagram: its vectors play at their arrival times."""
        vectors = self.bridge.feed(data, wall)
        for values in vectors:
            self.bridge_frames += 1
            self.playout.push(mono - self._t0, values, True, mono)
            mono += 1e-6  # several in one datagram: keep them distinct and in order
        if vectors:
            self.locked, self.last_heard = addr, mono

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
            shown_ms = latency + (done - decoded) * 1000.0
            self.stats.display_latency_ms.append(shown_ms)
            self.stats.display_samples.append((done, shown_ms))

    def close(self) -> None:
        self.stop()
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
