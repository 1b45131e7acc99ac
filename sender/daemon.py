"""The sender daemon: capture -> track -> decimate -> encode -> UDP.

``SenderPipeline`` is the sans-IO core (measurements in, datagrams out, time passed
in); ``SenderDaemon`` is the shell: a capture thread feeding a bounded queue (the oldest
frame is dropped, and counted, when tracking falls behind), a tracking thread, and the
network loop on the calling thread, which decimates, encodes and sends. SIGINT/SIGTERM
(or ``stop()``) end it cleanly; the end of a file source flushes and ends it.
"""

from __future__ import annotations

import logging
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from protocol import InkfaceError
from sender import _wire as wire

from ._send_config import SenderConfig, SendError

__all__ = [
    "SendError",
    "SenderConfig",
    "SenderPipeline",
    "SenderDaemon",
    "SenderStats",
    "resolve_source",
]

logger = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]


@dataclass(slots=True)
class SenderStats:
    source_frames: int = 0
    dropped: int = 0  # frames dropped because tracking fell behind
    tracked: int = 0
    frames_sent: int = 0
    datagrams: int = 0
    payload_bytes: int = 0
    started: float = field(default_factory=time.monotonic)

    def as_dict(self) -> dict[str, Any]:
        elapsed = max(time.monotonic() - self.started, 1e-9)
        return {
            "source_frames": self.source_frames,
            "dropped": self.dropped,
            "tracked": self.tracked,
            "frames_sent": self.frames_sent,
            "datagrams": self.datagrams,
            "payload_bytes": self.payload_bytes,
            "payload_bits_per_s": round(8 * self.payload_bytes / elapsed, 1),
        }


class SenderPipeline:
    """Measurements at the source rate -> datagrams at the stream rate (sans-IO).

    ``feed(params, tracked, capture_time)``: params (10,) physical (ignored when not
    tracked), capture_time in seconds on the clock the receiver compares with
    (``time.time()`` for one-host latency). Returns the datagrams to send now.
    ``vmc``: a ``sender._wire.VmcEncoder`` that makes VMC bundles instead of our stream
    (``--output vmc``), after the same decimation.
    """

    def __init__(
        self,
        source_fps: float,
        fps: int = 30,
        fmt: str = "ours",
        key: bytes | None = None,
        clock: Callable[[], float] | None = None,
        link_baud: float | None = None,
        key_interval: int | None = None,
        *,
        vmc: wire.VmcEncoder | None = None,
    ) -> None:
        self.factor = max(1, int(round(source_fps / fps)))
        self.fps = source_fps / self.factor
        self._decimator = wire.make_decimator(self.factor)
        self._vmc = vmc  # given: VMC bundles instead of our stream (fmt, key, ... unused)
        self._encoder: wire.Encoder = vmc or wire.make_encoder(
            self.fps, fmt, key, clock=clock, link_baud=link_baud, keys=key_interval
        )
        self.codes: list[npt.NDArray[np.uint8]] = []
        self.tracked: list[bool] = []

    @property
    def frames_sent(self) -> int:
        """Stream frames sent (VMC: the tracked ones, one Apply each)."""
        return len(self.codes) if self._vmc is None else self._vmc.frames_sent

    def feed(self, params: FloatArray | None, tracked: bool, capture_time: float) -> list[bytes]:
        out = self._decimator.push(params, tracked, capture_time)
        datagrams: list[bytes] = []
        for frame_params, frame_tracked, frame_time in out:
            codes, sent = self._encoder.encode(frame_params, frame_tracked, frame_time)
            self.codes.append(codes)
            self.tracked.append(frame_tracked)
            datagrams.extend(sent)
        return datagrams

    def flush(self, now: float) -> list[bytes]:
        datagrams: list[bytes] = []
        for frame_params, frame_tracked, frame_time in self._decimator.flush():
            codes, sent = self._encoder.encode(frame_params, frame_tracked, frame_time)
            self.codes.append(codes)
            self.tracked.append(frame_tracked)
            datagrams.extend(sent)
        datagrams.extend(self._encoder.flush(now))
        return datagrams


def resolve_source(spec: str) -> str:
    """``sample`` (when no such file exists) -> the built-in sample video's path."""
    if spec == "sample" and not Path(spec).exists():
        from sender.sample_video import sample_video_path

        return str(sample_video_path())
    return spec


_END = object()


class SenderDaemon:
    """Runs a SenderConfig until the source ends or ``stop()``; see the module docstring."""

    def __init__(
        self,
        config: SenderConfig,
        *,
        on_frame: Callable[[int, npt.NDArray[np.uint8], float], None] | None = None,
    ) -> None:
        from sender.capture import open_source

        self.config = config
        self.stats = SenderStats()
        self._stop = threading.Event()
        self._first_done = threading.Event()
        self._on_frame = on_frame
        spec = resolve_source(config.source)
        self._live = spec.strip().isdigit()
        self.source = open_source(spec)
        self.tracker = _make_tracker(config.profile)
        self.pipeline = SenderPipeline(
            self.source.fps,
            config.fps,
            config.format,
            config.key,
            clock=time.time,
            link_baud=config.link_baud,
            key_interval=config.key_interval,
            vmc=_vmc_encoder(config),
        )
        if self.pipeline.factor > 1 and abs(self.pipeline.fps - config.fps) > 0.05 * config.fps:
            logger.warning(
                "stream rate is %.4g fps (source %.4g fps / %d), not the --fps %d asked",
                self.pipeline.fps,
                self.source.fps,
                self.pipeline.factor,
                config.fps,
            )
        self._frames: deque[Any] = deque()
        self._frames_cv = threading.Condition()
        self._results: deque[Any] = deque()
        self._results_cv = threading.Condition()
        self._sock = _udp_socket(config.to)
        self._capture_error: InkfaceError | None = None
        self._last_status = 0.0
        self._tracking_ok = False

    # ----------------------------------------------------------------- control
    def stop(self) -> None:
        self._stop.set()
        with self._frames_cv:
            self._frames_cv.notify_all()
        with self._results_cv:
            self._results_cv.notify_all()

    @property
    def realtime(self) -> bool:
        return (not self._live) if self.config.realtime is None else self.config.realtime

    def run(self) -> SenderStats:
        capture = threading.Thread(target=self._capture, name="capture", daemon=True)
        track = threading.Thread(target=self._track, name="track", daemon=True)
        capture.start()
        track.start()
        try:
            self._network()
        finally:
            self.stop()
            capture.join(timeout=5)
            track.join(timeout=5)
            self.source.close()
            self._sock.close()
            if self._capture_error is None:
                self._write_recording()
        if self._capture_error is not None:
            raise self._capture_error
        return self.stats

    # ----------------------------------------------------------------- threads
    def _capture(self) -> None:
        fps = self.source.fps
        start = time.monotonic()
        try:
            for index, frame in enumerate(_limited(iter(self.source), self.config.max_frames)):
                if self._stop.is_set():
                    break
                if index == 1:
                    # the tracker's first frame (cascades, colour models) is slow: pace from
                    # when it is done, so a file source doesn't start out behind
                    self._first_done.wait(10.0)
                    start = time.monotonic() - 1 / fps
                if self.realtime and not self._live:
                    delay = start + index / fps - time.monotonic()
                    if delay > 0 and self._stop.wait(delay):
                        break
                self.stats.source_frames += 1
                self._enqueue((index, frame, time.time()))
        except Exception as error:  # noqa: BLE001 - a broken source ends the run
            message = f"capture stopped after {self.stats.source_frames} frames: {error}"
            self._capture_error = SendError(message)
        finally:
            self._enqueue(_END)

    def _enqueue(self, item: Any) -> None:
        with self._frames_cv:
            if item is not _END and not self.realtime:
                while len(self._frames) >= self.config.queue_frames and not self._stop.is_set():
                    self._frames_cv.wait(0.1)
            elif item is not _END and len(self._frames) >= self.config.queue_frames:
                self._frames.popleft()
                self.stats.dropped += 1
            self._frames.append(item)
            self._frames_cv.notify_all()

    def _track(self) -> None:
        while True:
            with self._frames_cv:
                while not self._frames and not self._stop.is_set():
                    self._frames_cv.wait(0.1)
                if not self._frames:
                    break
                item = self._frames.popleft()
                self._frames_cv.notify_all()
            if item is _END:
                self._deliver(_END)
                return
            index, frame, captured = item
            measurement = self.tracker.update(frame)
            self._first_done.set()
            if self._on_frame is not None:
                self._on_frame(index, frame, captured)
            self._deliver((measurement, captured))
        self._deliver(_END)

    def _deliver(self, item: Any) -> None:
        with self._results_cv:
            self._results.append(item)
            self._results_cv.notify_all()

    def _network(self) -> None:
        while True:
            with self._results_cv:
                while not self._results and not self._stop.is_set():
                    self._results_cv.wait(0.1)
                if not self._results:
                    break  # stopped
                item = self._results.popleft()
            if item is _END:
                break
            measurement, captured = item
            tracked = bool(measurement.tracked)
            self._tracking_ok = tracked
            self.stats.tracked += tracked
            params = np.asarray(measurement.parameters, dtype=np.float64) if tracked else None
            self._send(self.pipeline.feed(params, tracked, captured))
            self._status()
        self._send(self.pipeline.flush(time.time()))
        self.stats.frames_sent = self.pipeline.frames_sent
        self._status(final=True)

    def _send(self, datagrams: list[bytes]) -> None:
        for data in datagrams:
            try:
                self._sock.sendto(data, self.config.to)
            except OSError as error:  # nobody listening yet (ICMP refused): keep going
                logger.debug("send failed: %s", error)
            self.stats.datagrams += 1
            self.stats.payload_bytes += len(data)
        self.stats.frames_sent = self.pipeline.frames_sent

    def _status(self, final: bool = False) -> None:
        if not self.config.status:
            return
        now = time.monotonic()
        if not final and now - self._last_status < 0.5:
            return
        self._last_status = now
        import sys

        s = self.stats.as_dict()
        elapsed = max(now - self.stats.started, 1e-9)
        line = (
            f"\rinkface send: {self.stats.source_frames / elapsed:5.1f} fps | tracking "
            f"{'ok  ' if self._tracking_ok else 'lost'} | {s['payload_bits_per_s']:7.0f} bit/s | "
            f"{self.stats.frames_sent} frames sent | {self.stats.dropped} dropped"
        )
        sys.stderr.write(line + ("\n" if final else ""))
        sys.stderr.flush()

    def _write_recording(self) -> None:
        if self.config.record is None or not self.pipeline.codes:
            return
        from protocol import Recording, write_recording

        recording = Recording(
            fps=self.pipeline.fps,
            codes=np.stack(self.pipeline.codes).astype(np.uint8),
            tracked=np.array(self.pipeline.tracked, dtype=bool),
            metadata={"source": self.source.description, "tool": "inkface send"},
        )
        write_recording(self.config.record, recording)


def _udp_socket(address: tuple[str, int]) -> socket.socket:
    """A UDP socket of ``address``'s family (IPv4 or IPv6; numeric or a name)."""
    try:
        family = socket.getaddrinfo(address[0], address[1], 0, socket.SOCK_DGRAM)[0][0]
    except (socket.gaierror, UnicodeError) as error:
        host = f"[{address[0]}]" if ":" in address[0] else address[0]
        raise SendError(f"--to {host}:{address[1]}: cannot resolve: {error}") from None
    return socket.socket(family, socket.SOCK_DGRAM)


def _vmc_encoder(config: SenderConfig) -> wire.VmcEncoder | None:
    if config.output != "vmc":
        return None
    return wire.VmcEncoder(config.vmc_shapes, config.vmc_emotions, config.vmc_head)


def _limited(frames: Iterator[Any], limit: int | None) -> Iterator[Any]:
    for index, frame in enumerate(frames):
        if limit is not None and index >= limit:
            return
        yield frame


def _make_tracker(profile: Path | None) -> Any:
    from sender import tracker as tracker_module

    return (
        tracker_module.make_tracker(profile)
        if hasattr(tracker_module, "make_tracker")
        else tracker_module.FaceTracker(
            tracker_module.TrackerConfig(), profile=_load_profile(profile)
        )
    )


def _load_profile(path: Path | None) -> Any:
    if path is None:
        return None
    from sender import profile as profile_module

    if Path(path).exists():
        return profile_module.load_profile(path)
    logger.warning(
        "profile %s does not exist: tracking without one (make it with "
        "'inkface track SOURCE -o REC.ifp --profile %s')",
        path,
        path,
    )
    return None
