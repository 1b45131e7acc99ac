"""The sender daemon: capture -> track -> decimate -> encode -> UDP.

``SenderPipeline`` is the sans-IO core (measurements in, datagrams out, time passed
in); ``SenderDaemon`` is the shell: a capture thread feeding a bounded queue (the oldest
frame is dropped, and counted, when tracking falls behind), a tracking thread, and the
network loop on the calling thread, which decimates, encodes and sends. A file source is
paced in real time, as a camera would be; a frame the tracker had no time for is
``dropped``, never "no face", and its slot in the stream is filled from its neighbours so
the stream clock keeps source time. SIGINT/SIGTERM (or ``stop()``) end it cleanly; the
end of a file source flushes and ends it. ``--audio`` (``sender._send_voice``): a voice
thread keeps the newest voice frame for the mouth, or, with no camera, is the source.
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
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from inkface.protocol import InkfaceError
from inkface.sender import wire
from inkface.sender._record import RecordFile
from inkface.sender._send_config import SenderConfig, SendError
from inkface.sender._send_pipeline import SenderPipeline
from inkface.sender._send_voice import VoiceSource, mouth_of, open_voice, voice_tracker

if TYPE_CHECKING:
    from inkface.sender.capture import CameraSettings  # (imports cv2: only when capturing)

__all__ = [
    "SendError",
    "SenderConfig",
    "SenderPipeline",
    "SenderDaemon",
    "SenderStats",
]

logger = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]

RECORD_FLUSH_S = 0.5
"""``--record`` hands its frames to the OS at least this often: what a SIGKILL can lose."""


@dataclass(slots=True)
class SenderStats:
    """A run's counts. Every source frame is either dropped or run through the tracker:
    ``source_frames == dropped + tracked + untracked`` once ``run()`` has returned."""

    source_frames: int = 0
    """Frames captured (read from the source)."""
    dropped: int = 0
    """Frames the tracker had no time for (the bounded queue dropped them, or they were
    still queued at a stop): not counted as untracked; their stream slots are filled."""
    tracked: int = 0
    """Frames the tracker ran on and found the face in."""
    untracked: int = 0
    """Frames the tracker ran on and found no face in."""
    filled: int = 0
    """Stream frames sent for dropped source frames (``fill_frame``: interpolated)."""
    frames_sent: int = 0
    datagrams: int = 0
    payload_bytes: int = 0
    started: float = field(default_factory=time.monotonic)

    @property
    def tracker_frames(self) -> int:
        """Frames the tracker ran on (``tracked + untracked``)."""
        return self.tracked + self.untracked

    @property
    def tracked_fraction(self) -> float | None:
        """Frames with a face / frames the tracker ran on (None before the first)."""
        return self.tracked / self.tracker_frames if self.tracker_frames else None

    def as_dict(self) -> dict[str, Any]:
        elapsed = max(time.monotonic() - self.started, 1e-9)
        fraction = self.tracked_fraction
        return {
            "source_frames": self.source_frames,
            "dropped": self.dropped,
            "tracked": self.tracked,
            "untracked": self.untracked,
            "tracker_frames": self.tracker_frames,
            "tracked_fraction": None if fraction is None else round(fraction, 4),
            "filled": self.filled,
            "frames_sent": self.frames_sent,
            "datagrams": self.datagrams,
            "payload_bytes": self.payload_bytes,
            "payload_bits_per_s": round(8 * self.payload_bytes / elapsed, 1),
        }


_END = object()


class SenderDaemon:
    """Runs a SenderConfig until the source ends or ``stop()``; see the module docstring."""

    def __init__(
        self,
        config: SenderConfig,
        *,
        on_frame: Callable[[int, npt.NDArray[np.uint8], float], None] | None = None,
        transport: Any = None,
        camera: CameraSettings | None = None,
        preview: bool = False,
    ) -> None:
        """``camera``: what a camera source is asked for (size, fps). ``preview``: show
        the camera and the tracked features in a window (``sender.preview``: it takes
        the newest tracked frame and never holds the tracker up; closing it stops)."""
        from inkface.sender.capture import open_source

        self.config = config
        self.stats = SenderStats()
        self._stop = threading.Event()
        self._first_done = threading.Event()
        self._on_frame = on_frame
        # --audio: the voice's feed (sender._send_voice); with no camera it is the source
        self.voice = open_voice(config.audio, config.fps, config.realtime)
        self.source = (
            VoiceSource(self.voice)
            if config.source is None and self.voice is not None
            else open_source(str(config.source), camera=camera)
        )
        self._live = self.source.live  # a camera (index, /dev/videoN, video=NAME)
        self.preview = self._open_preview() if preview else None
        self.tracker = (
            _make_tracker(config.profile)
            if config.source is not None
            else voice_tracker(self.voice)
        )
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
        # transport: anything with sendto(data, address) and close() in the socket's place
        # (a room: sender.room.RoomPublisher); config.to is then not used
        self._sock = transport if transport is not None else _udp_socket(config.to)
        self._capture_error: InkfaceError | None = None
        self._track_error: BaseException | None = None
        self._last_status = 0.0
        self._tracking_ok = False
        self._record = self._open_record()
        self._recorded = 0
        self._record_flushed = time.monotonic()

    # ----------------------------------------------------------------- control
    def stop(self) -> None:
        self._stop.set()
        self._first_done.set()  # capture may be waiting for the tracker's first frame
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
        if self.voice is not None and self.config.source is not None:
            self.voice.start()  # its own thread: the newest voice frame, for the mouth
        capture.start()
        track.start()
        try:
            self._network()
        finally:
            self.stop()
            capture.join(timeout=5)
            track.join(timeout=5)
            self._count_unqueued()
            if self.preview is not None:
                self.preview.close()
            self.source.close()
            if self.voice is not None:
                self.voice.close()
            self._sock.close()
            self._finish_record(self._capture_error is None and self._track_error is None)
        if self._capture_error is not None:
            raise self._capture_error
        if self._track_error is not None:
            raise SendError(f"tracking failed: {self._track_error}") from self._track_error
        return self.stats

    def _count_unqueued(self) -> None:
        """Frames still queued for the tracker at a stop were dropped too."""
        with self._frames_cv:
            self.stats.dropped += sum(1 for item in self._frames if item is not _END)
            self._frames.clear()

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
                late = 0.0
                if self.realtime and not self._live:
                    delay = start + index / fps - time.monotonic()
                    if delay > 0 and self._stop.wait(delay):
                        break
                    late = max(0.0, -delay)  # decoding fell behind: the frame was due then
                self.stats.source_frames += 1
                self._enqueue((index, frame, time.time() - late))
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
        try:
            self._track_frames()
        except BaseException as error:  # noqa: BLE001 - re-raised by run()
            self._track_error = error
            self._deliver(_END)

    def _track_frames(self) -> None:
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
            if measurement.tracked:
                self.stats.tracked += 1
            else:
                self.stats.untracked += 1
            if self._on_frame is not None:
                self._on_frame(index, frame, captured)
            if self.preview is not None:
                self.preview.offer(frame, measurement)  # returns at once
            self._deliver((index, measurement, captured))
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
            index, measurement, captured = item
            tracked = bool(measurement.tracked)
            self._tracking_ok = tracked
            params = np.asarray(measurement.parameters, dtype=np.float64) if tracked else None
            if params is not None and self.voice is not None and self.config.source is not None:
                heard = self.voice.latest(time.time())
                params = mouth_of(params, heard, self.config.mouth or "audio")
            self._send(self.pipeline.feed(params, tracked, captured, index=index))
            self._record_new()
            self._status()
        self._send(self.pipeline.flush(time.time()))
        self._record_new()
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
        self.stats.filled = self.pipeline.filled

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
        fraction = self.stats.tracked_fraction
        line = (
            f"\rinkface send: {self.stats.source_frames / elapsed:5.1f} fps | tracking "
            f"{'ok  ' if self._tracking_ok else 'lost'} (face in {100 * (fraction or 0):3.0f} %) | "
            f"{s['payload_bits_per_s']:7.0f} bit/s | "
            f"{self.stats.frames_sent} frames sent | {self.stats.dropped} dropped"
        )
        sys.stderr.write(line + ("\n" if final else ""))
        sys.stderr.flush()

    def _open_preview(self) -> Any:
        """The ``--preview`` window, the source's size (at most 1280 wide)."""
        from inkface.sender.preview import PreviewWindow

        width, height = self.source.size
        scale = min(1.0, 1280 / width)
        size = (max(1, round(width * scale)), max(1, round(height * scale)))
        try:
            return PreviewWindow(
                size, title=f"inkface send: {self.source.description}", on_close=self.stop
            )
        except BaseException:
            self.source.close()
            raise

    # ----------------------------------------------------------------- --record
    def _open_record(self) -> RecordFile | None:
        """The ``--record`` file, created now (so a bad path fails before the session)."""
        if self.config.record is None:
            return None
        metadata = {"source": self.source.description, "tool": "inkface send"}
        if self.voice is not None and self.config.source is not None:
            metadata["mouth"] = f"{self.config.mouth or 'audio'}: {self.voice.description}"
        try:
            return RecordFile(self.config.record, self.pipeline.fps, metadata)
        except BaseException:
            self.source.close()
            self._sock.close()
            raise

    def _record_new(self) -> None:
        """Append the frames sent since the last call; flush at least every RECORD_FLUSH_S."""
        if self._record is None:
            return
        codes, tracked = self.pipeline.codes, self.pipeline.tracked
        for i in range(self._recorded, len(codes)):
            self._record.frame(codes[i], tracked[i])
        self._recorded = len(codes)
        now = time.monotonic()
        if now - self._record_flushed >= RECORD_FLUSH_S:
            self._record.flush()
            self._record_flushed = now

    def _finish_record(self, ok: bool) -> None:
        """Close the recording; none is left when the run failed or sent nothing."""
        if self._record is None:
            return
        if ok and self._record.frames:
            self._record.close()
        else:
            self._record.discard()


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
    from inkface.sender import tracker as tracker_module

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
    from inkface.sender import profile as profile_module

    if Path(path).exists():
        return profile_module.load_profile(path)
    logger.warning(
        "profile %s does not exist: tracking without one (make it with "
        "'inkface track SOURCE -o REC.ifp --profile %s')",
        path,
        path,
    )
    return None
