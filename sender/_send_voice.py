"""``inkface send --audio``: the voice's own thread, and how its mouth joins the face.

This file knows the timing of a voice stream and the three ``--mouth`` modes; it knows
nothing of how a voice sounds (``sender.voice``), where it comes from
(``sender.audio_source``) or the network (``sender.daemon``).

* ``VoiceFeed`` reads an ``AudioSource`` block by block, a file paced in real time (a
  block is handed over when its last sample would have been heard), and runs the causal
  ``VoiceAnalyser``. Iterated, it yields each ``MouthFrame`` with the wall time its last
  sample arrived. Started (``start()``), it does the same on its own thread and keeps only
  the newest frame (``latest(now)``): a one-value slot, never a queue the camera's
  threads could wait on. A microphone's callback fills a bounded block queue of its own
  (``MicrophoneAudio``: the oldest block goes when the analyser falls behind).
* With no camera (``VoiceSource`` and ``VoiceTracker``): the feed is the daemon's source;
  each voice frame becomes a neutral face with the voice's mouth and naturally blinking
  eyes (``sender.blinks``), at the stream rate.
* With a camera, ``mouth_of`` puts the voice into each tracked face: ``audio`` (the
  default) replaces the mouth with the voice's; ``camera`` leaves the camera's; ``mix``
  keeps the camera's width (rounding is what a camera sees best) and moves the lips
  toward the voice's by up to half the way, in proportion to how loud the voice is
  (``MouthFrame.level``: silent, the camera's lips alone; speaking at full level, the
  mean of the two). A voice frame older than ``STALE_S`` (the file ended, the device
  stalled) counts as no voice: the camera's mouth is kept.
"""

from __future__ import annotations

import logging
import threading
import time
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from inkface.protocol import MOUTH_SLICE
from inkface.sender.audio_source import AudioSource, open_audio
from inkface.sender.blinks import Blinker
from inkface.sender.capture import Source
from inkface.sender.voice import MouthFrame, VoiceAnalyser, VoiceConfig, face_parameters

__all__ = [
    "MOUTH_MODES",
    "open_voice",
    "STALE_S",
    "MouthMode",
    "VoiceFeed",
    "VoiceMeasurement",
    "VoiceSource",
    "VoiceTracker",
    "mouth_of",
    "voice_tracker",
]

logger = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]
MouthMode = Literal["audio", "camera", "mix"]
MOUTH_MODES: tuple[MouthMode, ...] = ("audio", "camera", "mix")
STALE_S = 0.25
"""A voice frame older than this is no voice (seconds)."""
_QUIET_LEVEL, _LOUD_LEVEL = 0.45, 0.75
"""``mix``: the voice's level (0..1 under its running peak) where its weight starts and
where it is full."""


class VoiceFeed:
    """Voice frames from ``spec`` (a file or an input device) at ``fps``."""

    def __init__(self, spec: str, fps: float, *, paced: bool | None = None) -> None:
        self.audio: AudioSource = open_audio(spec)
        self.description = f"voice of {self.audio.description}"
        self.fps = float(fps)
        self.live = self.audio.live
        self.paced = (not self.live) if paced is None else (paced and not self.live)
        self.seed = zlib.crc32(Path(spec).name.encode("utf-8"))  # blinks: as lipsync's
        self.error: BaseException | None = None
        self._analyser = VoiceAnalyser(self.audio.sample_rate, VoiceConfig(fps=self.fps))
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._latest: tuple[MouthFrame, float] | None = None
        self._thread: threading.Thread | None = None

    def __iter__(self) -> Iterator[tuple[MouthFrame, float]]:
        """(frame, wall time its last sample arrived), as the audio comes."""
        rate = self.audio.sample_rate
        received = 0
        start = time.monotonic()
        for block in self.audio:
            received += len(block)
            if self.paced and self._stop.wait(max(0.0, start + received / rate - time.monotonic())):
                return
            if self._stop.is_set():
                return
            now = time.time()
            for frame in self._analyser.push(block):
                behind = (received - self._analyser.frame_end(frame.index)) / rate
                yield frame, now - behind

    def start(self) -> None:
        """Analyse on a thread of its own, keeping the newest frame for ``latest``."""
        self._thread = threading.Thread(target=self._keep_newest, name="voice", daemon=True)
        self._thread.start()

    def _keep_newest(self) -> None:
        try:
            for newest in self:
                with self._lock:
                    self._latest = newest
        except Exception as error:  # noqa: BLE001 - the camera goes on without the voice
            self.error = error
            logger.warning("--audio stopped: %s (the camera's mouth is used)", error)

    def latest(self, now: float) -> MouthFrame | None:
        """The newest voice frame, or None when there is none younger than ``STALE_S``."""
        with self._lock:
            newest = self._latest
        if newest is None or now - newest[1] > STALE_S:
            return None
        return newest[0]

    def close(self) -> None:
        self._stop.set()
        self.audio.close()
        if self._thread is not None:
            self._thread.join(timeout=2.0)


def mouth_of(params: FloatArray, voice: MouthFrame | None, mode: MouthMode) -> FloatArray:
    """The tracked face ``params`` (10,) with its mouth as ``mode`` says (a new array)."""
    face = np.array(params, dtype=np.float64)
    if voice is None or mode == "camera":
        return face
    heard = np.asarray(voice.mouth, dtype=np.float64)
    if mode == "audio":
        face[MOUTH_SLICE] = heard
        return face
    weight = 0.5 * min(1.0, max(0.0, (voice.level - _QUIET_LEVEL) / (_LOUD_LEVEL - _QUIET_LEVEL)))
    lips = slice(MOUTH_SLICE.start + 1, MOUTH_SLICE.stop)
    face[lips] += weight * (heard[1:] - face[lips])
    return face


class VoiceSource(Source):
    """The daemon's source when there is no camera: voice frames (``MouthFrame``, not
    images: ``VoiceTracker`` takes them), paced by the feed itself (``live``)."""

    live = True

    def __init__(self, feed: VoiceFeed) -> None:
        self.feed = feed
        self.fps = feed.fps
        self.size = (0, 0)
        self.frame_count = None
        self.description = feed.description

    def __iter__(self) -> Iterator[Any]:
        for frame, _ in self.feed:
            yield frame

    def close(self) -> None:
        self.feed.close()


@dataclass(frozen=True, slots=True, eq=False)
class VoiceMeasurement:
    """What ``VoiceTracker`` makes of a voice frame (the daemon reads these two)."""

    parameters: FloatArray
    tracked: bool = True


class VoiceTracker:
    """Voice frames -> faces: neutral, the voice's mouth, blinking eyes (seeded)."""

    def __init__(self, seed: int = 0) -> None:
        self._blinker = Blinker(seed=seed)

    def update(self, frame: MouthFrame) -> VoiceMeasurement:
        eyelid = self._blinker.eyelid(frame.time_s)
        face = face_parameters(np.array([frame.mouth]), np.array([eyelid]))[0]
        return VoiceMeasurement(face)


def open_voice(spec: str | None, fps: float, realtime: bool | None) -> VoiceFeed | None:
    """``--audio SPEC``'s feed (a file paced unless ``realtime`` is False), or None."""
    return None if spec is None else VoiceFeed(spec, fps, paced=realtime)


def voice_tracker(feed: VoiceFeed | None) -> VoiceTracker:
    """The tracker of an audio-only run (its blinks seeded by the audio's name)."""
    return VoiceTracker(0 if feed is None else feed.seed)
