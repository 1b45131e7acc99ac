"""The receiver's inputs: the UDP side (socket, sender lock, session or a bridge) and
recording streams (an .ifp / .fap path, an .ifp stream on standard input).

This file knows where frames come from and who may send them; it knows nothing about
rendering or sinks (``receiver/daemon.py``). The socket itself (batches, stamps, the
kernel filter) is ``receiver/udp.py``, flood mode ``receiver/_flood.py``, the lock's
rules ``protocol.SourceLock``. The OpenSeeFace / VMC inputs come from
``protocol.OsfInput`` and ``protocol.VmcInput``.
"""

from __future__ import annotations

import logging
import math
import select
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import asdict
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import numpy.typing as npt

from inkface.protocol import (
    DATAGRAM_HEADER_BYTES,
    DATAGRAM_VERSION,
    KIND_FAP,
    NEUTRAL,
    DatagramMalformed,
    Event,
    FapBodyDecoder,
    FrameReceived,
    LockConfig,
    ReceiverCounters,
    ReceiverSession,
    SourceLock,
    StreamRestarted,
    StreamStarted,
    dequantise,
)
from inkface.receiver._flood import FloodGuard
from inkface.receiver.playout import Playout
from inkface.receiver.udp import (
    BATCH,
    Buffers,
    FilterSpec,
    bound_socket,
    enable_timestamps,
    kernel_stamp,
    receive_batch,
    set_receive_buffer,
)

if TYPE_CHECKING:
    from inkface.receiver.daemon import ReceiverConfig, ReceiverStats

__all__ = ["NetworkInput", "recording_frames", "interpolate_at"]

logger = logging.getLogger(__name__)

_SHORTEST = DATAGRAM_HEADER_BYTES + 1
_BRIDGE_FPS = 120.0  # OpenSeeFace / VMC trackers send up to this often (the lock's rate check)
STALE_S = 0.5
"""A datagram that waited longer than this in the socket (by its kernel stamp) is dropped
unparsed: it is too old to show, and reading on would only make the rest wait longer."""
Source = tuple[str, int]
Peer = tuple[str, int | None]


class _Sessions:
    """The locked sender's ReceiverSession (``current``), with counters summed over every
    session that held the lock: a takeover swaps in the newcomer's session, which
    decoded its stream while it was a candidate."""

    def __init__(self, current: ReceiverSession) -> None:
        self.current = current
        self._before: dict[str, int] = {}

    @property
    def counters(self) -> ReceiverCounters:
        total = asdict(self.current.counters)
        for name, value in self._before.items():
            total[name] += value
        return ReceiverCounters(**total)

    def replace(self, session: ReceiverSession) -> None:
        for name, value in asdict(self.current.counters).items():
            self._before[name] = self._before.get(name, 0) + value
        self.current = session


class NetworkInput:
    """The UDP side: bound socket, sender lock, session; frames into a Playout.

    ``start()`` runs the reading on a thread of its own, so that the socket is read and
    every datagram decoded as it arrives, whatever rendering costs; ``lock`` guards the
    session and the playout, which the render loop reads under it. Arrival times are
    the kernel's (SO_TIMESTAMPNS) where it gives them.

    Who drives the face is ``protocol.SourceLock``'s rule (docs/protocol.md 4.5): the
    locked source's datagrams go to the session; another's are foreign, refused on its
    address alone, unless the locked one has been silent long enough that a newcomer
    might take over: then it is decoded in a session of its own (a candidate), and takes
    over with it once its history is long enough.

    Floods: the cheapest checks come first (source address, then the first header byte,
    then the session, whose first step with a key is the tag), and datagrams are read in
    batches into preallocated buffers. A flood costs the reader at most ``input_budget``
    of each frame period in CPU time; when more datagrams come in one period than any
    sender sends (``receiver._flood``), a kernel filter lets only the locked sender
    through until the flood is over (or, with no lock yet or a flood that locked first,
    everyone but the flooding sources; only the ``peers`` where given), so the junk is
    dropped before it is queued and the real stream keeps its place in the buffer. The
    buffer keeps the kernel's default size unless ``receive_buffer_bytes`` asks for more
    (measured: more only makes the real datagrams wait behind junk); a datagram that
    waited longer than ``STALE_S`` is dropped unparsed.
    """

    def __init__(
        self,
        config: ReceiverConfig,
        playout: Playout,
        stats: ReceiverStats,
        *,
        receive_buffer_bytes: int | None = None,
    ) -> None:
        assert config.listen is not None
        self.config = config
        self.playout = playout
        self.stats = stats
        self.lock = threading.Lock()
        self.sock = bound_socket(config.listen)
        self.sock.setblocking(False)
        host, port = self.sock.getsockname()[:2]
        self._address = (str(host), int(port))
        self.receive_buffer = set_receive_buffer(self.sock, receive_buffer_bytes)
        self.kernel_timestamps = enable_timestamps(self.sock)
        self._buffers = Buffers()
        self.flood = FloodGuard(self.sock)
        self.guard = None
        if config.key is not None:
            from inkface.protocol import ReplayGuard

            self.guard = ReplayGuard(config.key)
        self.sources = SourceLock(LockConfig(relock_s=config.relock_s))
        self.session = _Sessions(self._new_session())
        self._candidates: dict[Source, ReceiverSession] = {}
        self._malformed: dict[Source, int] = {}  # candidates' junk, counted as malformed
        self._seen: dict[Source, float] = {}  # when each candidate was last heard
        self._talk: dict[Source, int] = {}  # datagrams per source in this frame period
        self._flooders: set[Source] = set()  # sources that flooded, while the flood lasts
        self.bridge: Any = None
        self.bridge_frames = 0
        if config.input_format != "ours":
            # OpenSeeFace / VMC need the landmark geometry of sender/, so they live there
            from inkface.protocol import OsfInput, VmcInput

            inputs = {"osf": OsfInput, "vmc": VmcInput}
            if config.input_format not in inputs:
                raise ValueError(f"input format {config.input_format!r}: expected ours, osf or vmc")
            self.bridge = inputs[config.input_format]()
        self._first_byte = None if self.bridge is not None else _first_byte(None)
        self._t0 = time.monotonic()
        self.last_any = -math.inf
        self.fps: float | None = None
        self.backlog_max = 0
        self.input_delay_ms_max = 0.0
        self.stale = 0
        self._decoded_at: dict[int, tuple[float, float]] = {}
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()
        self.error: BaseException | None = None

    def _new_session(self) -> ReceiverSession:
        return ReceiverSession(body_decoders={KIND_FAP: FapBodyDecoder()}, verifier=self.guard)

    @property
    def address(self) -> tuple[str, int]:
        """The bound address (the port the kernel chose for port 0)."""
        return self._address

    @property
    def locked(self) -> Source | None:
        """The source that drives the face (None before the first decoded datagram)."""
        return cast("Source | None", self.sources.locked)

    def _allowed(self, addr: Source) -> bool:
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
                    self.flood.window(now, spent >= budget)
                    self._refilter(now)
                    self._talk.clear()
                    window_start, spent = now, 0.0
                if spent >= budget:  # a flood: the rest of this period belongs to rendering
                    self._stopping.wait(window_start + period - now)
                    continue
                if not self.wait(min(0.05, window_start + period - now)):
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
            batch = receive_batch(self.sock, self._buffers, self.kernel_timestamps)
            if not batch:
                return taken
            clock = (time.monotonic(), time.time())  # one read of the clocks a batch
            with self.lock:
                for view, addr, ancillary in batch:
                    self._one(view, addr, ancillary, clock)
            taken += len(batch)
            if self.flood.read(len(batch), clock[0]):
                self._refilter(clock[0])
            if len(batch) < BATCH:
                return taken
        return taken

    def _refilter(self, now: float) -> None:
        """Install the kernel filter that flood mode wants now (or none)."""
        spec = None
        if not self.flood.flooded:
            self._flooders.clear()
        if self.flood.filtering:
            with self.lock:
                allow, deny = self._filter_sources(now)
            if self.config.key is not None and self.bridge is None:
                # every datagram must carry a tag: one without the flag is dropped there
                spec = FilterSpec(allow, _first_byte(self.config.key), _SHORTEST, deny)
            elif allow or deny:  # without a key, junk from the sender's address still counts
                spec = FilterSpec(allow, deny=deny)
        self.flood.apply(spec, now)

    def _filter_sources(self, now: float) -> tuple[tuple[Peer, ...], tuple[Peer, ...]]:
        """(allowed, denied) sources of the kernel filter in a flood.

        A locked sender that does not flood: it alone (a flood is no time for a newcomer
        to take over; the lock's rules apply again when it is over, and in the filter's
        probes). Else (no lock yet, or the locked source is a flood that came first) the
        peers, or anyone, but not the sources that sent a flood's worth of datagrams in a
        period; the locked one among them only once another source sends datagrams of
        ours (``_contenders``): a sender whose own address also spews junk keeps its
        stream."""
        locked = self.locked
        for source, count in self._talk.items():
            if count >= self.flood.config.threshold // 4 and len(self._flooders) < 8:
                self._flooders.add(source)
                self.sources.flooded(source)  # no history: a flood is not a sender
        if locked is not None and not self.sources.flooding():
            return (locked,), ()
        deny = set(self._flooders)
        if locked is not None and not self._contenders(now):
            deny.discard(locked)
        return tuple(self.config.peers), tuple(sorted(deny))

    def _contenders(self, now: float) -> bool:
        """Whether another source that was heard in the last 2 s sent well-formed
        datagrams of ours, two at least (a sender the flood keeps out): then a flood that
        holds the lock is shut out for it."""
        return any(
            now - self._seen.get(source, -math.inf) <= 2.0
            and session.counters.datagrams - session.counters.malformed >= 2
            for source, session in self._candidates.items()
        )

    def _arrival(self, ancillary: list[Any], clock: tuple[float, float]) -> tuple[float, float]:
        """(monotonic, wall) arrival time: the kernel's stamp if there is one and it is sane,
        else ``clock`` (when the datagram was read)."""
        mono, wall = clock
        stamped = kernel_stamp(ancillary)
        if stamped is not None:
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
        self, view: memoryview, addr: Any, ancillary: list[Any], clock: tuple[float, float]
    ) -> None:
        """One datagram; the cheap refusals come before its bytes are even copied."""
        self.stats.datagrams += 1
        source = (addr[0], addr[1])
        self._talk[source] = self._talk.get(source, 0) + 1
        read_at = clock[0]
        self.last_any = read_at
        locked = self.sources.locked
        if source != locked and (
            source in self._flooders  # in a flood, its sources are never parsed
            or not self._allowed(source)
            or not self.sources.screen(source, read_at)
        ):
            self.stats.foreign += 1
            return
        first = self._first_byte
        if first is not None and (len(view) < _SHORTEST or view[0] & first[0] != first[1]):
            self.stats.prefiltered += 1  # not a v1 datagram of ours: no need to parse it
            return
        mono, wall = self._arrival(ancillary, clock)
        if read_at - mono > STALE_S:
            self.stale += 1
            return
        data = bytes(view)
        if self.guard is not None:
            self.guard.now = wall
        if self.bridge is not None:
            self._bridged(data, source, mono, wall)
        elif source == locked:
            self._handle(self.session.current.receive_datagram(data, wall), source, mono)
        else:
            self._candidate(data, source, mono, wall)

    def _candidate(self, data: bytes, source: Source, mono: float, wall: float) -> None:
        """A datagram from a source that does not hold the lock, while it may change hands:
        decoded in the source's own session; it takes the face if its history allows."""
        session = self._candidates.pop(source, None) or self._new_session()
        self._candidates[source] = session  # most recently heard last
        self._seen[source] = mono
        while len(self._candidates) > 8:
            oldest = next(iter(self._candidates))
            del self._candidates[oldest]
            self._malformed.pop(oldest, None)
            self._seen.pop(oldest, None)
            self.sources.forget(oldest)
        events = session.receive_datagram(data, wall)
        frames = sum(isinstance(e, FrameReceived) for e in events)
        previous = self.sources.locked
        if frames and self.sources.valid(source, frames, session.fps or 30.0, mono):
            del self._candidates[source]
            self._seen.pop(source, None)
            if previous is not None:
                logger.info("receiver: sender %s:%d took over", *source)
                self.playout.reset()
            self.stats.prefiltered -= self._malformed.pop(source, 0)  # now in its counters
            self.session.replace(session)
            self._handle(events, source, mono)
        elif previous is not None:
            self.stats.foreign += 1
        elif events and isinstance(events[0], DatagramMalformed):  # nobody sends yet: junk
            self.stats.prefiltered += 1
            self._malformed[source] = self._malformed.get(source, 0) + 1

    def poll(self) -> None:
        """Decode what waited (reordering, early datagrams) once its time came; refresh
        the figures that only this input knows (``stats.extra``)."""
        if self.bridge is None and self.sources.locked is not None:
            events = self.session.current.poll(time.time())
            self._handle(events, self.locked, time.monotonic())  # type: ignore[arg-type]
        now = time.monotonic()
        self.stats.extra.update(
            implausible=self.session.counters.implausible,
            lock_changes=self.sources.changes,
            floods=self.flood.floods,
            kernel_filter_s=round(self.flood.seconds(now), 3),
            stale_dropped=self.stale,
        )

    def _handle(self, events: list[Event], addr: Source, mono: float) -> None:
        decoded = 0
        for event in events:
            if isinstance(event, FrameReceived):
                decoded += 1
                self._frame(event, mono)
            elif isinstance(event, StreamStarted | StreamRestarted):
                self.fps = event.fps
                if isinstance(event, StreamRestarted):
                    self.playout.reset()
        if decoded:
            self.sources.valid(addr, decoded, self.fps or 30.0, mono)

    def _bridged(self, data: bytes, addr: Source, mono: float, wall: float) -> None:
        """An OpenSeeFace / VMC datagram: its vectors play at their arrival times."""
        previous = self.sources.locked
        vectors = self.bridge.feed(data, wall)
        if not vectors or not self.sources.valid(addr, len(vectors), _BRIDGE_FPS, mono):
            if previous is not None and addr != previous:
                self.stats.foreign += 1
            return
        if previous is not None and addr != previous:
            self.playout.reset()
        for values in vectors:
            self.bridge_frames += 1
            self.playout.push(mono - self._t0, values, True, mono)
            mono += 1e-6  # several in one datagram: keep them distinct and in order

    def _frame(self, event: FrameReceived, mono: float) -> None:
        fps = self.fps or 30.0
        media = event.clock / fps
        self.playout.push(media, event.parameters(), event.tracked, mono)
        latency = max(0.0, event.latency_ms)  # below 0 only by a sender clock ahead of ours
        self.stats.latency_ms.append(latency)
        self._decoded_at[event.clock] = (mono, latency)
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


def _first_byte(key: bytes | None) -> tuple[int, int]:
    """(mask, value) of the first header byte of our datagrams: version 1, kind 0 or 1 (FAP),
    and with a key, the auth flag set (docs/protocol.md 3.1)."""
    version = DATAGRAM_VERSION << 6
    return (0xE8, version | 0x08) if key is not None else (0xE0, version)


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
    from inkface.protocol import (
        RecordedFrame,
        RecordingDecoder,
        RecordingTruncated,
        read_any_recording,
    )

    hold = NEUTRAL.copy()
    if config.path is not None and not config.stdin:
        recording = read_any_recording(config.path)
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
