"""The receiver's side of a room: every participant's stream from NATS, drawn in a grid.

This file knows the NATS client (nats-py, the ``rooms`` extra), run on an asyncio loop
of its own thread, one ReceiverSession and Playout per participant, the grid's layout
and the render loop; the subjects, presence and roster rules are ``protocol``'s, the GL
is ``receiver.gl.GridRenderer``'s. The input never waits on rendering: messages are
decoded on the loop thread as they come (under ``RoomInput.lock``, held briefly by the
render loop), the render loop draws the newest expression of each participant at its
own pace and skips ticks it is late for.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from inkface.protocol import (
    KIND_FAP,
    ROOM_CONNECT_OPTIONS,
    ROOM_EXPIRE_S,
    FapBodyDecoder,
    FrameReceived,
    InkfaceError,
    ParticipantLeft,
    ProtocolError,
    ReceiverSession,
    ReplayGuard,
    RoomRoster,
    StreamRestarted,
    StreamStarted,
    decode_presence,
    parse_subject,
    room_subscriptions,
)
from inkface.receiver.playout import Expression, Playout, PlayoutConfig
from inkface.receiver.reference import FollowHead

__all__ = ["RoomDaemon", "RoomInput", "RoomReceiveError", "RoomReceiverConfig", "grid_cells"]

logger = logging.getLogger(__name__)

LABEL_SCALE = 2
LABEL_H = 9 * LABEL_SCALE + 4


class RoomReceiveError(InkfaceError):
    """The room's server could not be reached at start (names the servers)."""


@dataclass(frozen=True, slots=True)
class RoomReceiverConfig:
    """Everything ``inkface receive --room`` can be told."""

    room: str
    """The room's name."""
    servers: tuple[str, ...]
    """NATS server URLs (any node of a cluster; the others are learnt from it)."""
    sink: str
    """Sink spec (``window``, ``null``, ``-``, ``out.mp4``, ``folder/``)."""
    artset: str = "ink"
    """Art set for participants who announce none, or one this receiver does not have."""
    override: bool = False
    """Draw everyone in ``artset``, whatever they announce (``--artset`` given)."""
    size: tuple[int, int] = (1280, 720)
    """Output width, height. Default 1280x720."""
    fps: float = 30.0
    """Render rate. Default 30."""
    frames: int | None = None
    """Stop after rendering this many frames."""
    duration_s: float | None = None
    """Stop after this many seconds."""
    idle_exit_s: float | None = None
    """Stop this long after the room became empty, once someone was in it."""
    stats_json: Path | None = None
    """Write the stats here, atomically, every second and at exit."""
    key: bytes | None = None
    """Room key: only authenticated datagrams (and tagged presence) are taken."""
    options: Mapping[str, Any] = field(default_factory=dict)
    """nats-py connect options (credentials), passed through."""
    max_faces: int = 16
    """The most participants drawn (more are refused and counted)."""
    expire_s: float = ROOM_EXPIRE_S
    """Silence after which a participant is removed (its face eased to neutral before)."""
    mesh: tuple[int, int] = (32, 32)
    """The densest warp mesh (cells per side) a part is drawn with; a smaller cell gets a
    coarser one (``receiver.gl.GRID_MESH_LEVELS``)."""
    background: Any = (255, 255, 255)
    """The grid's background: an RGB colour (0..255) or an (h, w, 3|4) uint8 image,
    stretched to the output (``--background``)."""
    follow_head: FollowHead = "on"
    """How each head follows its pupils in its cell ("on", "off", "clamp")."""


def grid_cells(
    count: int, size: tuple[int, int], label_h: int = LABEL_H, aspect: float = 1.0
) -> list[tuple[int, int, int, int]]:
    """(x, y, w, h) face cells of ``count`` faces in ``size`` (each with ``label_h``
    pixels below it for the name): the column count that shows faces of ``aspect``
    (width / height) largest; an incomplete last row is centred."""
    width, height = size
    if count <= 0:
        return []
    best, best_cols = -1.0, 1
    for cols in range(1, count + 1):
        rows = math.ceil(count / cols)
        cell_w, face_h = width / cols, height / rows - label_h
        face = min(cell_w / aspect, face_h)
        if face > best + 1e-9:
            best, best_cols = face, cols
    cols = best_cols
    rows = math.ceil(count / cols)
    cell_w, cell_h = width // cols, height // rows
    cells = []
    for index in range(count):
        row, col = divmod(index, cols)
        in_row = min(cols, count - row * cols)
        offset = (width - in_row * cell_w) // 2
        cells.append((offset + col * cell_w, row * cell_h, cell_w, max(1, cell_h - label_h)))
    return cells


@dataclass(slots=True)
class _Participant:
    session: ReceiverSession
    playout: Playout
    fps: float = 30.0
    datagrams: int = 0
    latency_ms: deque[float] = field(default_factory=lambda: deque(maxlen=2000))
    state: str = "neutral"
    first_decoded: float | None = None
    """Monotonic time of the first frame decoded (a benchmark's window)."""
    last_decoded: float | None = None


class RoomInput:
    """The NATS side: subscriptions to a room's datagrams and presence, and per
    participant a session and playout. ``lock`` guards them; ``expressions(now)`` is
    what the render loop asks for."""

    def __init__(self, config: RoomReceiverConfig) -> None:
        self.config = config
        self.lock = threading.Lock()
        self.roster = RoomRoster(config.expire_s, max_members=max(64, config.max_faces))
        self.participants: dict[str, _Participant] = {}
        self._guards: dict[str, ReplayGuard | None] = {}
        self._announced: dict[str, str | None] = {}  # art set of each, kept after a leave
        self.left: dict[str, dict[str, Any]] = {}
        """Final figures of participants who left (by name)."""
        self._left_spans: dict[str, tuple[float, float]] = {}
        self.counts = {"datagrams": 0, "presence": 0, "refused": 0, "bad_presence": 0}
        self.joins = 0
        self.leaves = 0
        self.last_heard = -math.inf
        self.reconnects = 0
        self._t0 = time.monotonic()
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._stopping: asyncio.Event | None = None
        self._nc: Any = None
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="inkface-room-sub", daemon=True)

    # ------------------------------------------------------------------ control
    def start(self, timeout_s: float = 5.0) -> None:
        self._thread.start()
        if not self._ready.wait(timeout_s) or self.error is not None:
            reason = self.error or f"no answer in {timeout_s:g} s"
            self.stop()
            servers = ",".join(self.config.servers)
            raise RoomReceiveError(f"cannot reach NATS at {servers}: {reason}")

    def stop(self) -> None:
        if self._thread.is_alive() and not self._loop.is_closed():
            with contextlib.suppress(RuntimeError):
                self._loop.call_soon_threadsafe(self._stop_soon)
            self._thread.join(3.0)

    def _stop_soon(self) -> None:
        if self._stopping is not None:
            self._stopping.set()
        else:
            self._loop.stop()

    # ------------------------------------------------------------------ the loop thread
    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._loop.run_until_complete(self._main())
        finally:
            self._ready.set()
            self._loop.close()

    async def _main(self) -> None:
        import nats

        self._stopping = asyncio.Event()
        try:
            self._nc = await nats.connect(
                servers=list(self.config.servers),
                reconnected_cb=self._reconnected,
                error_cb=self._on_error,
                **{**ROOM_CONNECT_OPTIONS, **self.config.options},
            )
            datagrams, presence = room_subscriptions(self.config.room)
            await self._nc.subscribe(datagrams, cb=self._on_datagram)
            await self._nc.subscribe(presence, cb=self._on_presence)
            await self._nc.flush(2.0)
        except Exception as error:  # noqa: BLE001 - reported by start()
            self.error = error
            self._ready.set()
            return
        self._ready.set()
        await self._stopping.wait()
        with contextlib.suppress(Exception):
            await self._nc.close()

    async def _reconnected(self) -> None:
        self.reconnects += 1

    async def _on_error(self, error: Exception) -> None:
        logger.debug("room connection: %s", error)

    async def _on_datagram(self, msg: Any) -> None:
        self.datagram(msg.subject, msg.data, time.monotonic(), time.time())

    async def _on_presence(self, msg: Any) -> None:
        self.presence(msg.subject, msg.data, time.monotonic())

    # ------------------------------------------------------------------ messages
    def datagram(self, subject: str, data: bytes, mono: float, wall: float) -> None:
        """One datagram on a participant's subject (called on the loop thread; tests call
        it directly)."""
        with self.lock:
            self.counts["datagrams"] += 1
            self.last_heard = mono
            try:
                name = parse_subject(subject).participant
            except ProtocolError:
                self.counts["refused"] += 1
                return
            member = self.participants.get(name) or self._admit(name, mono)
            if member is None:
                return
            member.datagrams += 1
            self.roster.heard(name, mono)
            verifier = self._guards.get(name)
            if verifier is not None:
                verifier.now = wall
            self._handle(name, member, member.session.receive_datagram(data, wall), mono)

    def _admit(self, name: str, mono: float) -> _Participant | None:
        if len(self.participants) >= self.config.max_faces or not self.roster.heard(name, mono):
            self.counts["refused"] += 1
            return None
        guard = ReplayGuard(self.config.key) if self.config.key is not None else None
        self._guards[name] = guard
        session = ReceiverSession(body_decoders={KIND_FAP: FapBodyDecoder()}, verifier=guard)
        member = _Participant(session, Playout(PlayoutConfig()))
        self.participants[name] = member
        return member

    def _handle(self, name: str, member: _Participant, events: list[Any], mono: float) -> None:
        for event in events:
            if isinstance(event, StreamStarted | StreamRestarted):
                if abs(event.fps - member.fps) > 1e-6:
                    member.fps = event.fps
                    member.playout.config = _retimed(member.playout.config, event.fps)
                if isinstance(event, StreamRestarted):
                    member.playout.reset()
            elif isinstance(event, FrameReceived):
                media = event.clock / member.fps
                member.playout.push(media, event.parameters(), event.tracked, mono)
                member.latency_ms.append(max(0.0, event.latency_ms))
                if member.first_decoded is None:
                    member.first_decoded = mono
                member.last_decoded = mono
                if self.roster.frame_decoded(name, mono):
                    self.joins += 1

    def presence(self, subject: str, data: bytes, mono: float) -> None:
        """One presence message (loop thread)."""
        with self.lock:
            self.counts["presence"] += 1
            try:
                where = parse_subject(subject)
                presence = decode_presence(data, self.config.key)
            except ProtocolError as error:
                self.counts["bad_presence"] += 1
                logger.debug("room: presence refused: %s", error)
                return
            if presence.name != where.participant:
                self.counts["bad_presence"] += 1  # a name not its own subject's
                return
            self.last_heard = mono
            if presence.kind != "leave":
                self._announced[presence.name] = presence.artset
            for event in self.roster.presence(presence, mono):
                if isinstance(event, ParticipantLeft):
                    self._forget(event.name)

    def _forget(self, name: str) -> None:
        member = self.participants.pop(name, None)
        self._guards.pop(name, None)
        if member is not None:
            self.leaves += 1
            self.left[name] = _figures(member, self._announced.get(name))
            if member.first_decoded is not None and member.last_decoded is not None:
                self._left_spans[name] = (member.first_decoded, member.last_decoded)

    # ------------------------------------------------------------------ the render side
    def expressions(self, now: float) -> list[tuple[str, str | None, Expression]]:
        """(name, announced art set, expression at ``now``) of every participant shown,
        after removing those silent for ``expire_s``."""
        with self.lock:
            for event in self.roster.expire(now):
                if isinstance(event, ParticipantLeft):
                    self._forget(event.name)
            for name in list(self.participants):
                if self.roster.silent_s(name, now) is None:  # refused by the roster
                    self.participants.pop(name, None)
            out = []
            wall = time.time()
            for name in self.roster.shown:
                member = self.participants.get(name)
                if member is None:
                    continue
                self._handle(name, member, member.session.poll(wall), now)
                expression = member.playout.expression_at(now)
                member.state = expression.state
                out.append((name, self.roster.artset(name), expression))
            return out

    def decode_spans(self) -> dict[str, tuple[float, float]]:
        """Per participant (shown now, or gone): monotonic times of its first and last
        decoded frame."""
        with self.lock:
            live = {
                name: (m.first_decoded, m.last_decoded)
                for name, m in self.participants.items()
                if m.first_decoded is not None and m.last_decoded is not None
            }
            return {**self._left_spans, **live}

    def figures(self) -> dict[str, dict[str, Any]]:
        """Per participant: frames_decoded, lost, latency_ms_p50/p95, ... (stats JSON)."""
        with self.lock:
            live = {n: _figures(m, self.roster.artset(n)) for n, m in self.participants.items()}
            return {**self.left, **live}


def _retimed(config: PlayoutConfig, fps: float) -> PlayoutConfig:
    fields = {f: getattr(config, f) for f in config.__dataclass_fields__}
    fields.update(frame_interval_s=1 / fps, min_delay_s=max(config.min_delay_s, 1 / fps))
    return PlayoutConfig(**fields)


def _pct(values: Sequence[float], q: float) -> float | None:
    return round(float(np.percentile(np.asarray(values), q)), 3) if len(values) else None


def _figures(member: _Participant, artset: str | None) -> dict[str, Any]:
    c = member.session.counters
    return {
        "frames_decoded": c.frames_decoded,
        "lost": c.lost,
        "latency_ms_p50": _pct(member.latency_ms, 50),
        "latency_ms_p95": _pct(member.latency_ms, 95),
        "datagrams": member.datagrams,
        "malformed": c.malformed,
        "unauthenticated": c.unauthenticated,
        "late": c.late,
        "duplicates": c.duplicates,
        "fps": member.fps,
        "state": member.state,
        "artset": artset,
    }


# -- the render loop --------------------------------------------------------------------


class _ArtSets:
    """Art sets by name for the grid: parsed on a thread of their own (never on the
    render loop), uploaded by the render loop when ready. Only installed names are
    loaded (a name comes from the network); a name that fails is never tried again."""

    def __init__(self, default: str) -> None:
        self.default = default
        self._ready: dict[str, Any] = {}
        self._asked: set[str] = set()
        self._lock = threading.Lock()

    def load_now(self, name: str) -> Any:
        from inkface.receiver.artset import load_artset

        artset = load_artset(name)
        with self._lock:
            self._asked.add(name)
            self._ready[name] = artset
        return artset

    def ask(self, name: str | None) -> None:
        if name is None or name in self._asked:
            return
        self._asked.add(name)
        threading.Thread(target=self._load, args=(name,), daemon=True).start()

    def _load(self, name: str) -> None:
        from inkface.receiver.artset import installed_artsets, load_artset

        if name not in installed_artsets():
            logger.warning(
                "room: art set %r is not installed here: drawn in %s", name, self.default
            )
            return
        try:
            artset = load_artset(name)
        except InkfaceError as error:
            logger.warning(
                "room: art set %r does not load (%s): drawn in %s", name, error, self.default
            )
            return
        with self._lock:
            self._ready[name] = artset

    def upload_ready(self, grid: Any) -> None:
        with self._lock:
            ready = [(n, a) for n, a in self._ready.items() if not grid.has_artset(n)]
        for name, artset in ready:
            grid.add_artset(name, artset)


class RoomDaemon:
    """Renders a room: ``RoomInput`` + ``GridRenderer`` + a sink, at ``config.fps``."""

    def __init__(self, config: RoomReceiverConfig, *, sink: Any = None) -> None:
        self.config = config
        self.input = RoomInput(config)
        self._sink = sink
        self._stop = threading.Event()
        self.rendered = 0
        self.skipped_ticks = 0
        self.render_ms: deque[float] = deque(maxlen=100_000)
        """Milliseconds each frame took (render + sink), in step with ``render_times``."""
        self.render_times: deque[float] = deque(maxlen=100_000)
        """Monotonic times frames were rendered (a benchmark's rate over its window)."""
        self.faces_max = 0
        self._started = time.monotonic()
        self._labels: dict[tuple[str, int], npt.NDArray[np.uint8]] = {}
        self._last_stats = 0.0

    def stop(self) -> None:
        self._stop.set()

    def run(self) -> dict[str, Any]:
        from inkface.receiver import gl

        artsets = _ArtSets(self.config.artset)
        artsets.load_now(self.config.artset)  # a bad --artset fails before anything starts
        ctx = gl.create_context()
        c = self.config
        grid = gl.GridRenderer(
            ctx,
            c.size,
            max_faces=c.max_faces,
            grid=c.mesh,
            background=c.background,
            follow_head=c.follow_head,
        )
        sink, clocked = self._open_sink()
        ok = False
        try:
            artsets.upload_ready(grid)
            self.input.start()
            self._loop(grid, artsets, sink)
            ok = True
        finally:
            self.input.stop()
            with contextlib.suppress(Exception):
                self._close_sink(sink, clocked, ok)
            grid.release()
            ctx.release()
            self._write_stats(final=True)
        return self.snapshot()

    def _open_sink(self) -> tuple[Any, bool]:
        if self._sink is not None:
            return self._sink, False
        from inkface.receiver.clocked_sink import ClockedSink, is_clockable
        from inkface.receiver.sinks import VideoSink, open_sink

        spec = self.config.sink
        video = Path(spec).suffix.lower() in VideoSink.CODECS and not spec.endswith("/")
        size, fps = self.config.size, self.config.fps
        sink = open_sink(spec, size, fps, live=True) if video else open_sink(spec, size, fps)
        return (ClockedSink(sink), True) if is_clockable(sink) else (sink, False)

    def _close_sink(self, sink: Any, clocked: bool, ok: bool) -> None:
        if self._sink is not None:
            return
        if ok:
            sink.close()
        else:
            getattr(sink, "abort", sink.close)()

    def _loop(self, grid: Any, artsets: _ArtSets, sink: Any) -> None:
        from inkface.receiver.sinks import SinkClosed

        period = 1.0 / self.config.fps
        self._started = tick = time.monotonic()
        out = np.empty((self.config.size[1], self.config.size[0], 3), dtype=np.uint8)
        while not self._done():
            now = time.monotonic()
            if now < tick:
                self._stop.wait(min(tick - now, 0.05))
                continue
            artsets.upload_ready(grid)
            start = time.perf_counter()
            frame = grid.render(self._faces(now, artsets, grid), self.rendered, out)
            try:
                sink.write(frame)
            except SinkClosed:
                break
            self.render_ms.append((time.perf_counter() - start) * 1000.0)
            self.rendered += 1
            self.render_times.append(time.monotonic())
            tick += period
            late = time.monotonic() - tick
            if late > 0.5 * period:  # far behind: skip ticks, never queue them
                skipped = int(late // period) + 1
                self.skipped_ticks += skipped
                tick += skipped * period
            self._write_stats()

    def _faces(self, now: float, artsets: _ArtSets, grid: Any) -> list[Any]:
        from inkface.receiver.gl import GridFace

        shown = self.input.expressions(now)[: self.config.max_faces]
        self.faces_max = max(self.faces_max, len(shown))
        cells = grid_cells(len(shown), self.config.size)
        faces = []
        for (name, announced, expression), cell in zip(shown, cells, strict=True):
            wanted = self.config.artset if self.config.override or announced is None else announced
            artsets.ask(wanted)
            name_set = wanted if grid.has_artset(wanted) else self.config.artset
            faces.append(GridFace(name_set, expression.params, cell, self._label(name, cell[2])))
        return faces

    def _label(self, name: str, width: int) -> npt.NDArray[np.uint8]:
        from inkface.receiver._label import label_mask

        key = (name, width)
        if key not in self._labels:
            scale = LABEL_SCALE if width >= 160 else 1
            self._labels[key] = label_mask(name, scale, max_width=width)
        return self._labels[key]

    def _done(self) -> bool:
        c = self.config
        now = time.monotonic()
        if self._stop.is_set() or (c.frames is not None and self.rendered >= c.frames):
            return True
        if c.duration_s is not None and now - self._started >= c.duration_s:
            return True
        empty = not self.input.participants and self.input.joins > 0
        idle = c.idle_exit_s
        return idle is not None and empty and now - self.input.last_heard > idle

    def snapshot(self) -> dict[str, Any]:
        elapsed = max(time.monotonic() - self._started, 1e-9)
        figures = self.input.figures()
        latencies = [
            f["latency_ms_p95"] for f in figures.values() if f["latency_ms_p95"] is not None
        ]
        return {
            "room": self.config.room,
            "datagrams": self.input.counts["datagrams"],
            "frames_decoded": sum(f["frames_decoded"] for f in figures.values()),
            "lost": sum(f["lost"] for f in figures.values()),
            "rendered": self.rendered,
            "render_fps": round(self.rendered / elapsed, 2),
            "render_ms_p50": _pct(self.render_ms, 50),
            "render_ms_p95": _pct(self.render_ms, 95),
            "latency_ms_p95": max(latencies) if latencies else None,
            "skipped_ticks": self.skipped_ticks,
            "faces": len(self.input.participants),
            "faces_max": self.faces_max,
            "joins": self.input.joins,
            "leaves": self.input.leaves,
            "refused": self.input.counts["refused"],
            "bad_presence": self.input.counts["bad_presence"],
            "reconnects": self.input.reconnects,
            "elapsed_s": round(elapsed, 3),
            "participants": figures,
        }

    def _write_stats(self, final: bool = False) -> None:
        path = self.config.stats_json
        now = time.monotonic()
        if path is None or (not final and now - self._last_stats < 1.0):
            return
        self._last_stats = now
        from inkface.receiver.daemon import write_json_atomic

        write_json_atomic(path, self.snapshot(), durable=final)
