"""The receiver daemon: UDP (or a recording stream) -> session -> playout -> render -> sink.

``ReceiverDaemon`` renders on the calling thread (its GL context's) while the input
thread reads the socket (a flood costs that thread at most ``input_budget`` of each
frame period in CPU time); at each tick it asks the playout core for the expression of
now, renders it and hands the frame to the sink. A recording
stream (``--stdin`` or a path) is rendered on its own media clock instead: every output
frame at ``k / fps``, as fast as the frames come, so a piped recording renders whole.

Who may drive the face: only datagrams to the bound address; from the first sender
whose datagram decoded (others are ``foreign``), or only from ``peers`` when given; a
new sender takes over only after the locked one has kept silent (``relock_s`` at most)
and the newcomer has a valid history of its own (``protocol._lock``, docs/protocol.md
4.5). With a key, every datagram must carry a valid tag (``protocol.ReplayGuard``), and copies
are refused.

The live path has three paces that never wait on each other: the input thread
(``NetworkInput.start``), this render loop (ticks of the governor's period,
``receiver.pacing``), and file sinks behind ``receiver.clocked_sink.ClockedSink``.
"""

from __future__ import annotations

import itertools
import json
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import numpy.typing as npt

from inkface.protocol import NEUTRAL, InkfaceError
from inkface.receiver._inputs import (
    NetworkInput,
    interpolate_at,
    recording_frames,
)
from inkface.receiver.clocked_sink import ClockedSink, is_clockable
from inkface.receiver.pacing import GovernorConfig, RenderGovernor
from inkface.receiver.playout import Playout, PlayoutConfig

__all__ = [
    "ReceiverConfig",
    "ReceiverDaemon",
    "ReceiverStats",
    "NetworkInput",
    "make_renderer",
    "write_json_atomic",
]

if TYPE_CHECKING:  # the reference module loads scipy: only when a renderer is made
    from inkface.receiver.reference import FollowHead

logger = logging.getLogger(__name__)

Peer = tuple[str, int | None]
Background = tuple[int, ...] | npt.NDArray[np.uint8]


@dataclass(frozen=True, slots=True)
class ReceiverConfig:
    """Everything ``inkface receive`` can be told."""

    artset: str
    """Art set name or folder."""
    sink: str
    """Sink spec (``window``, ``null``, ``-``, ``out.mp4``, ``folder/``)."""
    listen: tuple[str, int] | None = None
    """UDP address to bind (the only one bound). Exactly one of listen/stdin/path."""
    stdin: bool = False
    """Read an ``.ifp`` stream from standard input (``inkface play --stdout``)."""
    path: Path | None = None
    """Read a recording file (``.ifp``, or ``.fap``)."""
    frames: int | None = None
    """Stop after rendering this many frames. Default: until the input ends / a signal."""
    duration_s: float | None = None
    """Stop after this many seconds (network input). Default: no limit."""
    stats_json: Path | None = None
    """Write the stats here, atomically, every second and at exit."""
    fps: float = 30.0
    """Render rate (frames per second). Default 30."""
    size: tuple[int, int] = (640, 480)
    """Output width, height. Default 640x480."""
    peers: tuple[Peer, ...] = ()
    """Allow-list of senders (host, port or None for any port). Default: first sender."""
    key: bytes | None = None
    """Pre-shared key: only authenticated datagrams are taken. Default none."""
    training: Path | None = None
    """Training profile with per-part training points replacing the art set's."""
    relock_s: float = 3.0
    """The longest silence an established sender keeps the face through; a newcomer also
    needs a valid history of its own (docs/protocol.md 4.5)."""
    input_budget: float = 0.25
    """Largest fraction of a frame period spent on datagrams before rendering."""
    playout: PlayoutConfig | None = None
    """Jitter buffer policy; default: PlayoutConfig at the stream's fps."""
    idle_exit_s: float | None = None
    """Network input: stop after this long without any datagram once one came."""
    degrade: bool = True
    """Network input: when frames cost more than the CPU allows, render fewer (30 -> 15
    -> 10 fps), then smaller (scaled up), and step back up when it can
    (``receiver.pacing``). Default on."""
    follow_head: str = "clamp"
    """How the cartoon follows the head's position: "clamp" (moves, but never more than a
    quarter of the head leaves the frame), "on" (follows freely), "off" (stays centred)."""
    expressive: bool = False
    """Jitter and redden the face at strongly raised brows (``receiver.expressive``)."""
    status: bool = False
    """Show a one-line live status on standard error, rewritten every second."""
    input_format: str = "ours"
    """What arrives over UDP: our datagrams ("ours"), OpenSeeFace packets ("osf") or VMC
    (OSC) blendshapes ("vmc"); the last two through ``protocol.OsfInput`` and
    ``protocol.VmcInput``."""
    background: Background = (255, 255, 255, 255)
    """What the face is drawn over: an RGB(A) colour 0..255 (straight alpha) or an
    (h, w, 3|4) uint8 image stretched to the output. Default opaque white. One that can
    be see-through (``(0, 0, 0, 0)``: ``--background transparent``) makes the sink keep
    the frames' alpha (``receiver.sinks.see_through``): .webm, .mov, a PNG folder, ``-``
    with ``pixel_format`` "rgba"."""
    pixel_format: str = "rgb"
    """Raw frames on standard output (sink ``-``): "rgb" (rgb24) or "rgba"."""


@dataclass(slots=True)
class ReceiverStats:
    datagrams: int = 0
    foreign: int = 0
    rendered: int = 0
    dropped_ticks: int = 0
    render_ms: deque[float] = field(default_factory=lambda: deque(maxlen=10_000))
    latency_ms: deque[float] = field(default_factory=lambda: deque(maxlen=10_000))
    display_latency_ms: deque[float] = field(default_factory=lambda: deque(maxlen=10_000))
    display_samples: deque[tuple[float, float]] = field(
        default_factory=lambda: deque(maxlen=100_000)
    )
    """(monotonic time shown, display latency ms) of each shown frame, for trends."""
    input_ms: deque[float] = field(default_factory=lambda: deque(maxlen=10_000))
    input_cpu_ms: deque[float] = field(default_factory=lambda: deque(maxlen=10_000))
    rendered_at: deque[float] = field(default_factory=lambda: deque(maxlen=100_000))
    """Monotonic times the recent frames finished rendering (the recent render rate)."""
    prefiltered: int = 0
    started: float = field(default_factory=time.monotonic)
    extra: dict[str, Any] = field(default_factory=dict)


def _recent_rate(times: deque[float], now: float, span: float = 3.0) -> float:
    """Events per second over the last ``span`` seconds (0 when none)."""
    recent = list(itertools.takewhile(lambda t: now - t <= span, reversed(times)))
    if len(recent) < 2:
        return 0.0
    return round((len(recent) - 1) / max(recent[0] - recent[-1], 1e-9), 2)


def _pct(values: deque[float] | list[float], q: float) -> float | None:
    return round(float(np.percentile(np.fromiter(values, float), q)), 3) if values else None


class ReceiverDaemon:
    """Runs a ReceiverConfig; ``run()`` returns the final stats dict."""

    def __init__(
        self,
        config: ReceiverConfig,
        *,
        renderer: Any = None,
        sink: Any = None,
        on_render: Callable[[npt.NDArray[np.uint8], Any], None] | None = None,
    ) -> None:
        self.config = config
        self.stats = ReceiverStats()
        self._stop = threading.Event()
        self._on_render = on_render
        self._renderer = renderer
        self._sink = sink
        self.playout = Playout(config.playout or PlayoutConfig(frame_interval_s=1 / 30))
        self.network = NetworkInput(config, self.playout, self.stats) if config.listen else None
        self.governor = RenderGovernor(
            GovernorConfig(fps=config.fps, degrade=config.degrade, allow_scale=_scalable(renderer))
        )
        self._live_sink: ClockedSink | None = None
        self._end_at: float | None = None
        self._stream_counts: dict[str, int] = {}
        self._last_stats_write = 0.0
        self._stats_failed = False

    def stop(self, at: float | None = None) -> None:
        """End the run; ``at`` (monotonic): where a live video file ends (default: now)."""
        self._end_at = at if at is not None else time.monotonic()
        if self._live_sink is not None:
            self._live_sink.end_at(self._end_at)
        self._stop.set()

    @property
    def address(self) -> tuple[str, int] | None:
        return self.network.address if self.network is not None else None

    # ----------------------------------------------------------------- run
    def run(self) -> dict[str, Any]:
        renderer = self._renderer or make_renderer(
            self.config.artset,
            self.config.size,
            self.config.training,
            self.config.background,
            cast("FollowHead", self.config.follow_head),
            expressive=self.config.expressive,
        )
        sink = self._sink
        if sink is None:
            sink = _open_sink(self.config, live=self.network is not None)
        if self.network is not None and is_clockable(sink):
            sink = self._live_sink = ClockedSink(sink)  # the file keeps real time
        ok = False
        try:
            renderer.render(NEUTRAL, 0)  # warm up (shaders, caches) before the clock starts
            self.stats.started = time.monotonic()
            if self.network is not None:
                self._run_network(renderer, sink)
            else:
                self._run_stream(renderer, sink)
            ok = True
        finally:
            try:
                self._finish_sink(sink, ok)
            finally:
                if self._renderer is None:
                    renderer.release()
                if self.network is not None:
                    self.network.close()
                self._write_stats(final=True)
        return self.snapshot()

    def _finish_sink(self, sink: Any, ok: bool) -> None:
        """Close the sink (abort it after a failure); a sink the caller gave stays open."""
        if self._live_sink is not None:
            if ok:
                self._live_sink.close(self._end_at)
            else:
                self._live_sink.abort()
        elif self._sink is None:
            if ok:
                sink.close()
            else:
                getattr(sink, "abort", sink.close)()

    def _render(
        self, renderer: Any, sink: Any, params: npt.NDArray[np.float64], expression: Any
    ) -> float:
        """Render ``params`` into the sink; the frame's cost (render + sink + callback, s)."""
        start = time.perf_counter()
        frame = renderer.render(params, self.stats.rendered)
        self.stats.render_ms.append((time.perf_counter() - start) * 1000.0)
        if self._live_sink is None or self._stream_started():
            sink.write(frame)  # a live file starts with the stream, not before it
        self._status_window = getattr(sink, "show_status", None)  # the window's overlay
        self.stats.rendered += 1
        self.stats.rendered_at.append(time.monotonic())
        if self._on_render is not None:
            self._on_render(frame, expression)
        return time.perf_counter() - start

    def _stream_started(self) -> bool:
        return self.network is not None and self.network.locked is not None

    def _done(self) -> bool:
        frames = self.config.frames
        return self._stop.is_set() or (frames is not None and self.stats.rendered >= frames)

    def _run_network(self, renderer: Any, sink: Any) -> None:
        """Render ticks at the governor's rate; the input thread fills the playout."""
        from inkface.receiver.sinks import SinkClosed

        net = self.network
        assert net is not None
        live = _LiveRender(renderer, self.config.size, self.governor)
        start = time.monotonic()
        next_tick = start
        net.start(1.0 / self.config.fps)
        try:
            while not self._done() and not self._expired(start):
                if net.error is not None:
                    raise net.error
                now = time.monotonic()
                if now < next_tick:
                    self._stop.wait(min(next_tick - now, 0.05))
                    continue
                with net.lock:
                    if net.fps and abs(self.playout.config.frame_interval_s - 1 / net.fps) > 1e-9:
                        self._retime(net.fps)
                    net.poll()
                    expression = self.playout.expression_at(now)
                try:
                    cost = self._render(live, sink, expression.params, expression)
                except SinkClosed:
                    break
                done = time.monotonic()
                with net.lock:
                    net.shown(expression.media_time, done)
                self.governor.observe(cost, done)
                next_tick = self._next_tick(next_tick, done)
                self._write_stats()
        finally:
            net.stop()
            live.release()

    def _expired(self, start: float) -> bool:
        net = self.network
        assert net is not None
        now = time.monotonic()
        if self.config.duration_s is not None and now - start >= self.config.duration_s:
            return True
        idle = self.config.idle_exit_s
        return idle is not None and math.isfinite(net.last_any) and now - net.last_any > idle

    def _next_tick(self, tick: float, now: float) -> float:
        """The next tick at the governor's period; ticks already past are skipped."""
        period = self.governor.level.period
        tick += period
        if now - tick > 0.5 * period:  # far behind: skip ticks rather than catch up
            skipped = int((now - tick) // period) + 1
            self.stats.dropped_ticks += skipped
            tick += skipped * period
        return tick

    def _retime(self, fps: float) -> None:
        """The stream's fps became known: playout at that frame interval."""
        old = self.playout.config
        self.playout.config = PlayoutConfig(
            **{
                **{f: getattr(old, f) for f in old.__dataclass_fields__},
                "frame_interval_s": 1 / fps,
                "min_delay_s": max(old.min_delay_s, 1 / fps),
            }
        )

    def _run_stream(self, renderer: Any, sink: Any) -> None:
        from inkface.receiver.sinks import SinkClosed

        frames = recording_frames(self.config, self._stream_counts)
        period = 1.0 / self.config.fps
        buffered: list[tuple[float, npt.NDArray[np.float64], bool]] = []
        tick = 0
        ended = False
        while not self._done():
            target = tick * period
            while not ended and (len(buffered) < 2 or buffered[-1][0] < target):
                item = next(frames, None)
                if item is None:
                    ended = True
                    break
                buffered.append(item)
            if not buffered or (ended and target > buffered[-1][0] + period / 2):
                break
            while len(buffered) >= 2 and buffered[1][0] <= target:
                buffered.pop(0)
            params = interpolate_at(buffered, target)
            try:
                self._render(renderer, sink, params, None)
            except SinkClosed:
                break
            tick += 1
            self._write_stats()

    # ----------------------------------------------------------------- stats
    def snapshot(self) -> dict[str, Any]:
        s = self.stats
        out: dict[str, Any] = {"datagrams": s.datagrams}
        if self.network is not None:
            c = self.network.session.counters
            bridged = self.network.bridge
            out.update(
                frames_decoded=c.frames_decoded + self.network.bridge_frames,
                frames_approximate=c.approximate,
                malformed=c.malformed + s.prefiltered + (bridged.malformed if bridged else 0),
                foreign=s.foreign,
                lost=c.lost,
                duplicates=c.duplicates + self.playout.counters.duplicates,
                late=c.late + self.playout.counters.late,
                unauthenticated=c.unauthenticated,
                restarts=c.restarts,
            )
        else:
            out.update(
                frames_decoded=self._stream_counts.get("frames", 0),
                frames_approximate=0,
                malformed=0,
                foreign=0,
                lost=0,
                duplicates=0,
                late=0,
            )
        elapsed = max(time.monotonic() - s.started, 1e-9)
        out.update(
            rendered=s.rendered,
            dropped_ticks=s.dropped_ticks,
            render_fps=round(s.rendered / elapsed, 2),
            render_fps_recent=_recent_rate(s.rendered_at, time.monotonic()),
            render_ms_p50=_pct(s.render_ms, 50),
            render_ms_p95=_pct(s.render_ms, 95),
            latency_ms_p50=_pct(s.latency_ms, 50),
            latency_ms_p95=_pct(s.latency_ms, 95),
            display_latency_ms_p50=_pct(s.display_latency_ms, 50),
            display_latency_ms_p95=_pct(s.display_latency_ms, 95),
            display_latency_ms_max=(
                round(max(s.display_latency_ms), 3) if s.display_latency_ms else None
            ),
            input_ms_max=round(max(s.input_ms), 3) if s.input_ms else None,
            input_cpu_ms_max=round(max(s.input_cpu_ms), 3) if s.input_cpu_ms else None,
            playout_delay_ms=round(self.playout.delay_s * 1000, 1),
            playout_jumps=self.playout.counters.jumps,
            elapsed_s=round(elapsed, 3),
            degraded=self.governor.degraded,
            degrade_changes=self.governor.changes,
            repeated_frames=self._live_sink.repeated if self._live_sink is not None else 0,
        )
        if self._live_sink is not None:
            out["video_frames"] = self._live_sink.frames_written
        if self.network is not None:
            out.update(
                listen=_show(self.network.address),
                input_backlog_max=self.network.backlog_max,
                input_delay_ms_max=round(self.network.input_delay_ms_max, 3),
                receive_buffer_bytes=self.network.receive_buffer,
            )
        if self.network is not None and self.network.locked is not None:
            out["peer"] = _show(self.network.locked)
        out.update(s.extra)
        return out

    def _write_stats(self, final: bool = False) -> None:
        path = self.config.stats_json
        window = getattr(self, "_status_window", None)  # WindowSink.show_status
        if path is None and not self.config.status and window is None:
            return
        now = time.monotonic()
        if not final and now - self._last_stats_write < 1.0:
            return
        self._last_stats_write = now
        snapshot = self.snapshot()
        if window is not None:
            window(status_line(snapshot))
        if self.config.status:
            _show_status(snapshot, final)
        if path is None:
            return
        try:
            write_json_atomic(path, snapshot, durable=final)
        except InkfaceError as error:  # the session matters more than its stats file
            if not self._stats_failed:
                logger.warning("%s; the session goes on", error)
            self._stats_failed = True
        else:
            self._stats_failed = False


def status_line(stats: dict[str, Any]) -> str:
    """One line for a terminal: what a user watching a live receiver wants to see."""

    def ms(key: str) -> str:
        value = stats.get(key)
        return "-" if value is None else f"{value:.0f}"

    degraded = ",".join(stats.get("degraded") or []) or "no"
    return (
        f"frames {stats.get('frames_decoded', 0)} lost {stats.get('lost', 0)} | "
        f"render {stats.get('render_fps_recent', stats.get('render_fps', 0)):.1f} fps "
        f"{ms('render_ms_p50')} ms | latency {ms('display_latency_ms_p50')}/"
        f"{ms('display_latency_ms_p95')} ms | degraded {degraded} | "
        f"repeated {stats.get('repeated_frames', 0)} | backlog {stats.get('input_backlog_max', 0)}"
    )


def _show_status(stats: dict[str, Any], final: bool) -> None:
    import sys

    line = status_line(stats)
    if sys.stderr.isatty():  # one line, rewritten in place
        sys.stderr.write(f"\r\x1b[K{line}" + ("\n" if final else ""))
    else:
        sys.stderr.write(f"inkface receive: {line}\n")
    sys.stderr.flush()


def write_json_atomic(path: Path, data: dict[str, Any], *, durable: bool = False) -> None:
    """The stats as JSON, atomically (``protocol.write_atomic``)."""
    from inkface.protocol import write_atomic

    text = json.dumps(data, indent=1, sort_keys=True) + "\n"
    write_atomic(path, text.encode(), "stats file", durable=durable)


class _ReferenceRenderer:
    """The numpy reference renderer behind the Renderer surface (when GL is unavailable)."""

    def __init__(
        self,
        artset: Any,
        size: tuple[int, int],
        background: Background = (255, 255, 255, 255),
        follow_head: FollowHead = "on",
        expressive: bool = False,
    ) -> None:
        self.artset, self.size, self.follow_head = artset, size, follow_head
        self.expressive = expressive
        if isinstance(background, np.ndarray):
            logger.warning("the reference renderer draws no background image: white instead")
            background = (255, 255, 255, 255)
        colour = [int(v) for v in background]
        alpha = colour[3] if len(colour) == 4 else 255
        self.background = (colour[0], colour[1], colour[2], alpha)

    def render(self, params: npt.NDArray[np.float64], frame_index: int) -> npt.NDArray[np.uint8]:
        from inkface.receiver.reference import render_reference

        return render_reference(
            self.artset,
            params,
            self.size,
            head_index=frame_index,
            background=self.background,
            follow_head=self.follow_head,
            expressive=self.expressive,
        )

    def release(self) -> None:
        pass


def make_renderer(
    artset_name: str,
    size: tuple[int, int],
    training: Path | None = None,
    background: Background = (255, 255, 255, 255),
    follow_head: FollowHead = "on",
    *,
    expressive: bool = False,
) -> Any:
    """The GL renderer (``receiver.gl``) for an art set, with a user's training profile
    applied (``receiver.training``), drawing over ``background`` (``ReceiverConfig``);
    the numpy reference renderer when GL can't load."""
    from inkface.receiver.artset import load_artset

    artset = load_artset(artset_name)
    if training is not None:
        from inkface.receiver.training import apply_training, load_training

        artset = apply_training(artset, load_training(training))
    try:
        from inkface.receiver import gl
    except ImportError as error:
        logger.warning("GL renderer unavailable (%s): using the numpy reference renderer", error)
        return _ReferenceRenderer(artset, size, background, follow_head, expressive)
    ctx = gl.create_context()
    try:
        renderer = gl.Renderer(
            ctx,
            artset,
            size=size,
            background=_gl_background(background),
            follow_head=follow_head,
            expressive=expressive,
        )
        return _OwnedRenderer(renderer, ctx, background)
    except BaseException:
        ctx.release()
        raise


def _open_sink(config: ReceiverConfig, live: bool) -> Any:
    """The configured sink; a live receiver's video file keeps frames in display order
    (``VideoSink(live=True)``: its repeats are held frames)."""
    from inkface.receiver.sinks import VideoSink, open_sink, see_through

    spec = config.sink
    video = Path(spec).suffix.lower() in VideoSink.CODECS and not spec.endswith("/")
    extra: dict[str, Any] = {"live": True} if live and video else {}
    if spec == "-":
        extra["pixel_format"] = config.pixel_format
    alpha = see_through(config.background)
    return open_sink(spec, config.size, config.fps, alpha=alpha, **extra)


def _gl_background(background: Background) -> Any:
    """``background`` as ``receiver.gl.Renderer`` types it (a 3- or 4-tuple, an image)."""
    return background if isinstance(background, np.ndarray) else tuple(background)


def _scalable(renderer: Any) -> bool:
    """Whether the renderer can make a smaller copy of itself (the last degradation step)."""
    return renderer is None or callable(getattr(renderer, "scaled", None))


class _LiveRender:
    """The live loop's renderer at the governor's level: the full-size renderer, or a
    smaller one (made on first use, kept) whose frames are scaled up to the output."""

    def __init__(self, renderer: Any, size: tuple[int, int], governor: RenderGovernor) -> None:
        self.renderer, self.size, self.governor = renderer, size, governor
        self._smaller: dict[float, Any] = {}
        self._resize: Any = None

    def render(self, params: npt.NDArray[np.float64], index: int) -> npt.NDArray[np.uint8]:
        scale = self.governor.level.scale
        if scale >= 1.0:
            frame: npt.NDArray[np.uint8] = self.renderer.render(params, index)
            return frame
        if scale not in self._smaller:
            import cv2  # only once a smaller level is first used

            self._resize = cv2.resize
            self._smaller[scale] = self.renderer.scaled(scale)
        small = self._smaller[scale].render(params, index)
        return np.asarray(self._resize(small, self.size))  # bilinear

    def release(self) -> None:
        for renderer in self._smaller.values():
            renderer.release()
        self._smaller.clear()


class _OwnedRenderer:
    """A GL Renderer together with the context made for it; ``release`` frees both."""

    def __init__(
        self, renderer: Any, ctx: Any, background: Background = (255, 255, 255, 255)
    ) -> None:
        self._renderer, self._ctx = renderer, ctx
        self.size = renderer.size
        self.background = background

    def render(self, params: npt.NDArray[np.float64], frame_index: int) -> npt.NDArray[np.uint8]:
        frame: npt.NDArray[np.uint8] = self._renderer.render(params, frame_index)
        return frame

    def scaled(self, scale: float) -> Any:
        """A renderer on the same context drawing ``scale`` of the size and the canvas
        (even sides); the caller releases it."""
        from inkface.receiver import gl

        width, height = self.size
        size = (max(2, round(width * scale / 2) * 2), max(2, round(height * scale / 2) * 2))
        inner = self._renderer
        return gl.Renderer(
            self._ctx,
            inner.artset,
            size,
            _gl_background(self.background),
            training=None,
            canvas_scale=scale,
            cache=True,
            follow_head=inner.follow_head,
            expressive=inner.expressive,
        )

    def release(self) -> None:
        if self._ctx is not None:
            self._renderer.release()
            self._ctx.release()
            self._ctx = None


def _show(address: tuple[str, int]) -> str:
    """``host:port``, or ``[v6]:port`` (as the commands print addresses)."""
    host, port = address
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
