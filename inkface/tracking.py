"""Track a video to parameters: the one loop every command and bench that does uses.

``track_video(source)`` opens the source (``inkface.sender.capture.open_source``: a video
file, an image folder or image, a webcam index), runs ``inkface.sender.tracker.FaceTracker``
over its frames in decode order and returns a ``TrackedVideo``: per frame its index, its
time in the source, the tracker's ``Measurement`` and how long ``update`` took.
``open_tracking`` is the same loop as an iterator, for a caller that acts on each frame as
it comes (``inkface track --overlay`` draws it). ``tracker_fingerprint()`` names the
tracker's code, for caches of tracked results.

This file knows the order of the work: decode, resize, track, record. It knows nothing
about what the results are for.
"""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import itertools
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import cv2
import numpy as np
import numpy.typing as npt

from inkface import __version__
from inkface.protocol import PARAM_COUNT
from inkface.sender.capture import Source, open_source
from inkface.sender.profile import Profile, calibrate
from inkface.sender.tracker import FaceTracker, Measurement, TrackerConfig

__all__ = [
    "Progress",
    "TrackedFrame",
    "TrackedVideo",
    "calibrate_neutral",
    "neutral_profile",
    "Tracking",
    "open_tracking",
    "track_video",
    "tracker_fingerprint",
]

Frame = npt.NDArray[np.uint8]


@dataclass(frozen=True, slots=True, eq=False)
class TrackedFrame:
    """One frame's result."""

    index: int
    """0-based, in decode order (the frame numbers of ``inkface track --measurements``)."""
    time_s: float
    """Where the frame lies in the source: ``index / fps``, seconds."""
    measurement: Measurement
    """What the tracker measured (``tracked``, ``parameters``, ``features``...)."""
    update_ms: float
    """How long ``FaceTracker.update`` took on this frame, ms (decode and resize excluded)."""
    image: Frame | None = None
    """The frame the tracker saw (BGR uint8, (H, W, 3)): always on the frames an iteration
    or a progress callback gets; in a ``TrackedVideo`` only with ``keep_images``."""


Progress = Callable[[TrackedFrame], None]
"""Called once per frame, after it was tracked, with its image."""


@dataclass(frozen=True, slots=True, eq=False)
class TrackedVideo:
    """A tracked source: what it was and every frame's result, in decode order."""

    description: str
    """The source in words ("video file clip.mp4"), for messages."""
    fps: float
    """The source's nominal frame rate."""
    size: tuple[int, int]
    """(width, height) of the frames the tracker saw (after ``resize``)."""
    frames: tuple[TrackedFrame, ...]

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def measurements(self) -> list[Measurement]:
        return [frame.measurement for frame in self.frames]

    @property
    def tracked(self) -> npt.NDArray[np.bool_]:
        """(N,) whether a face was tracked in each frame."""
        return np.array([frame.measurement.tracked for frame in self.frames], dtype=bool)

    def parameters(self) -> npt.NDArray[np.float64]:
        """(N, 10) the parameters (normalised when tracked with a profile); NaN untracked."""
        rows = [frame.measurement.parameters for frame in self.frames]
        return np.array(rows, dtype=np.float64).reshape(-1, PARAM_COUNT)

    def raw_parameters(self) -> npt.NDArray[np.float64]:
        """(N, 10) the parameters as measured, never normalised; NaN untracked."""
        rows = [frame.measurement.raw_parameters for frame in self.frames]
        return np.array(rows, dtype=np.float64).reshape(-1, PARAM_COUNT)

    @property
    def update_ms(self) -> list[float]:
        """Each frame's ``FaceTracker.update`` time, ms."""
        return [frame.update_ms for frame in self.frames]


class Tracking:
    """An opened source and its tracker. Iterate once for the ``TrackedFrame``s (each one
    is recorded before it is handed out); ``result()`` is what was tracked so far, also
    after a break or an interrupt. Close it (or use ``with``) to release the source."""

    def __init__(
        self,
        source: Source,
        tracker: FaceTracker,
        *,
        max_frames: int | None = None,
        resize: tuple[int, int] | None = None,
        keep_images: bool = False,
        progress: Progress | None = None,
    ) -> None:
        self._source = source
        self._tracker = tracker
        self._max_frames = max_frames or None
        self._resize = resize
        self._keep_images = keep_images
        self._progress = progress
        self._frames: list[TrackedFrame] = []

    @property
    def description(self) -> str:
        return self._source.description

    @property
    def fps(self) -> float:
        return self._source.fps

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of the frames the tracker sees."""
        return self._resize or self._source.size

    def __iter__(self) -> Iterator[TrackedFrame]:
        frames = itertools.islice(self._source, self._max_frames)
        for index, decoded in enumerate(frames):
            image = self._resized(decoded)
            start = time.perf_counter()
            measurement = self._tracker.update(image)
            update_ms = (time.perf_counter() - start) * 1000.0
            result = TrackedFrame(index, index / self.fps, measurement, update_ms, image)
            self._frames.append(result if self._keep_images else _without_image(result))
            if self._progress is not None:
                self._progress(result)
            yield result

    def _resized(self, frame: Frame) -> Frame:
        if self._resize is None:
            return frame
        return cast(Frame, cv2.resize(frame, self._resize, interpolation=cv2.INTER_AREA))

    def result(self) -> TrackedVideo:
        return TrackedVideo(self.description, self.fps, self.size, tuple(self._frames))

    def close(self) -> None:
        """Release the source; idempotent."""
        self._source.close()

    def __enter__(self) -> Tracking:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _without_image(frame: TrackedFrame) -> TrackedFrame:
    return dataclasses.replace(frame, image=None)


def open_tracking(
    source: str | int | os.PathLike[str],
    *,
    config: TrackerConfig | None = None,
    profile: Profile | None = None,
    fps: float | None = None,
    max_frames: int | None = None,
    resize: tuple[int, int] | None = None,
    keep_images: bool = False,
    progress: Progress | None = None,
) -> Tracking:
    """Open ``source`` and a fresh tracker for it; see ``track_video`` for the options.

    A missing or unreadable source fails here, before any frame is tracked
    (``SourceError``, one line naming it).
    """
    opened = open_source(source, fps=fps)
    tracker = FaceTracker(config, profile=profile)
    return Tracking(
        opened,
        tracker,
        max_frames=max_frames,
        resize=resize,
        keep_images=keep_images,
        progress=progress,
    )


def track_video(
    source: str | int | os.PathLike[str],
    *,
    config: TrackerConfig | None = None,
    profile: Profile | None = None,
    fps: float | None = None,
    max_frames: int | None = None,
    resize: tuple[int, int] | None = None,
    keep_images: bool = False,
    progress: Progress | None = None,
) -> TrackedVideo:
    """Track every frame of ``source`` (a path, or a webcam index) with one tracker.

    config: the tracker's settings (default ``TrackerConfig()``).
    profile: a calibration profile; the measurements' ``parameters`` are then normalised.
    fps: the frame rate of an image folder (default 30; ``open_source``).
    max_frames: stop after this many frames (None or 0: all; a webcam never ends).
    resize: (width, height) every frame is scaled to before tracking (``INTER_AREA``).
    keep_images: keep each frame's image in the result (W x H x 3 bytes a frame).
    progress: called with each frame's result (and its image) as it is tracked.
    """
    with open_tracking(
        source,
        config=config,
        profile=profile,
        fps=fps,
        max_frames=max_frames,
        resize=resize,
        keep_images=keep_images,
        progress=progress,
    ) as tracking:
        for _ in tracking:
            pass
        return tracking.result()


def neutral_profile(video: TrackedVideo, seconds: float) -> Profile:
    """A profile calibrated from the first ``seconds`` of a tracked source, where the user
    held a neutral face (``inkface track|send --calibrate S``); ProfileError with too few
    tracked frames there."""
    frames = max(1, int(round(seconds * video.fps)))
    raw, tracked = video.raw_parameters()[:frames], video.tracked[:frames]
    return calibrate(raw, tracked, source=f"{video.description}, first {seconds:g} s")


def calibrate_neutral(
    source: str | int | os.PathLike[str],
    seconds: float,
    *,
    fps: float | None = None,
    resize: tuple[int, int] | None = None,
) -> Profile:
    """Track the first ``seconds`` of ``source`` (the user holding a neutral face) and
    calibrate a profile from them (``neutral_profile``)."""
    opened = open_source(source, fps=fps)
    frames = max(1, int(round(seconds * opened.fps)))
    with Tracking(opened, FaceTracker(), max_frames=frames, resize=resize) as tracking:
        for _ in tracking:
            pass
        return neutral_profile(tracking.result(), seconds)


def tracker_fingerprint() -> str:
    """16 hex digits that change with inkface's version and with the tracker's code
    (``sender/tracker.py`` and the ``_track_*`` modules beside it): the key of a cache of
    tracked results."""
    digest = hashlib.sha256(__version__.encode("utf-8"))
    folder = Path(inspect.getfile(FaceTracker)).parent
    for path in sorted([folder / "tracker.py", *folder.glob("_track_*.py")]):
        digest.update(path.name.encode("utf-8") + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]
