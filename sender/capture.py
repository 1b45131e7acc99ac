"""Frame sources: a video file, a folder of images, a single image, or a webcam.

``open_source(spec)`` opens one (a webcam by index, ``0``, or by path, ``/dev/video0``)
and checks that it yields a frame, so a missing or unreadable source fails at once with a
one-line ``SourceError``. A source has ``fps``,
``size`` (width, height) and ``frame_count`` (None when unknown, e.g. a webcam) and is an
iterable of BGR uint8 frames of shape (height, width, 3). Video files are decoded with
OpenCV (whose decode order the reference landmarks in shared/data were aligned to) and
fall back to PyAV when OpenCV cannot read them.

This file knows how to get frames; it knows nothing about faces.
"""

from __future__ import annotations

import logging
import os
import re
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from inkface.protocol import InkfaceError

__all__ = ["IMAGE_SUFFIXES", "Source", "SourceError", "open_source"]

Frame = npt.NDArray[np.uint8]

IMAGE_SUFFIXES = frozenset(
    {".jpg", ".jpeg", ".png", ".bmp", ".ppm", ".pgm", ".pnm", ".tif", ".tiff", ".webp"}
)
DEFAULT_FPS = 30.0
_CAMERA_PATH = re.compile(r"/dev/video[0-9]+")

logger = logging.getLogger(__name__)

# OpenCV's FFmpeg reads this once, at its first use: without it a corrupt file prints
# FFmpeg's own lines ("moov atom not found") on stderr next to our one-line error.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # AV_LOG_QUIET


class SourceError(InkfaceError):
    """A frame source is missing, unreadable or inconsistent (one line, names the source)."""


@contextmanager
def _quiet_opencv() -> Iterator[None]:
    """OpenCV's own warnings off while probing a source ("can't be used to capture")."""
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    try:
        yield
    finally:
        cv2.utils.logging.setLogLevel(level)


def _warn_if_short(description: str, read: int, expected: int | None) -> None:
    """A warning when a file ended well before the frame count its container announced."""
    if expected is not None and read < expected - max(2, expected // 100):
        logger.warning(
            "%s ended after %d of about %d frames (truncated or unreadable); using the frames read",
            description,
            read,
            expected,
        )


def _as_bgr(image: npt.NDArray[Any]) -> Frame:
    if image.dtype != np.uint8:
        image = cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    elif image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    return np.ascontiguousarray(image)


class Source:
    """An opened frame source. Iterate it once for its frames; close it when done.

    ``fps`` is the nominal frame rate (the container's, or 30 when there is none);
    ``size`` is (width, height) of every frame; ``description`` names the source in
    messages; ``frame_count`` is the number of frames when known in advance.
    """

    fps: float
    size: tuple[int, int]
    description: str
    frame_count: int | None

    def __iter__(self) -> Iterator[Frame]:
        raise NotImplementedError

    def close(self) -> None:
        """Release the device or file; idempotent."""

    def __enter__(self) -> Source:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _OpenCVSource(Source):
    """A video file or a webcam read through cv2.VideoCapture."""

    def __init__(self, capture: cv2.VideoCapture, description: str, live: bool) -> None:
        self._capture = capture
        self.description = description
        ok, first = capture.read()
        if not ok or first is None:
            capture.release()
            raise SourceError(f"cannot read a frame from {description}")
        self._first: Frame | None = _as_bgr(first)
        height, width = self._first.shape[:2]
        self.size = (int(width), int(height))
        fps = float(capture.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = fps if 1.0 <= fps <= 1000.0 else DEFAULT_FPS
        count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        self.frame_count = None if live or count <= 0 else count
        self._live = live

    def __iter__(self) -> Iterator[Frame]:
        if self._first is not None:
            first, self._first = self._first, None
            yield first
        read = 1
        while self._capture.isOpened():
            ok, frame = self._capture.read()
            if not ok or frame is None:
                break
            read += 1
            yield _as_bgr(frame)
        if not self._live:
            _warn_if_short(self.description, read, self.frame_count)

    def close(self) -> None:
        self._capture.release()


class _PyAVSource(Source):
    """A video file decoded with PyAV (used when OpenCV cannot read it)."""

    def __init__(self, path: Path) -> None:
        import av

        self.description = f"video file {path}"
        try:
            self._container = av.open(str(path))
        except (av.error.FFmpegError, OSError) as error:
            reason = error.strerror or str(error)
            raise SourceError(f"cannot read video {path}: {reason}") from None
        if not self._container.streams.video:
            self._container.close()
            raise SourceError(f"cannot read video {path}: it holds no video stream")
        stream = self._container.streams.video[0]
        self._stream = stream
        self._frames = self._decode()
        try:
            self._first: Frame | None = next(self._frames)
        except StopIteration:
            self._container.close()
            raise SourceError(f"cannot read video {path}: no decodable frame") from None
        height, width = self._first.shape[:2]
        self.size = (int(width), int(height))
        rate = stream.average_rate or stream.base_rate
        self.fps = float(rate) if rate else DEFAULT_FPS
        self.frame_count = int(stream.frames) if stream.frames else None

    def _decode(self) -> Iterator[Frame]:
        import av

        read = 0
        try:
            for frame in self._container.decode(self._stream):
                read += 1
                yield np.ascontiguousarray(frame.to_ndarray(format="bgr24"))
        except av.error.FFmpegError as error:
            logger.warning(
                "%s: decoding stopped after %d frames (%s); using the frames read",
                self.description,
                read,
                error.strerror or error,
            )
            return
        _warn_if_short(self.description, read, self.frame_count)

    def __iter__(self) -> Iterator[Frame]:
        if self._first is not None:
            first, self._first = self._first, None
            yield first
        yield from self._frames

    def close(self) -> None:
        self._container.close()


class _ImageListSource(Source):
    """A folder of images (natural sort order) or a single image file."""

    def __init__(self, paths: list[Path], description: str, fps: float) -> None:
        self.description = description
        self._paths = paths
        first = self._read(paths[0])
        height, width = first.shape[:2]
        self.size = (int(width), int(height))
        self.fps = fps
        self.frame_count = len(paths)

    @staticmethod
    def _read(path: Path) -> Frame:
        data = np.fromfile(str(path), dtype=np.uint8)
        image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
        if image is None:
            raise SourceError(f"cannot decode image {path}")
        return _as_bgr(image)

    def __iter__(self) -> Iterator[Frame]:
        for path in self._paths:
            frame = self._read(path)
            if (frame.shape[1], frame.shape[0]) != self.size:
                raise SourceError(
                    f"image {path} is {frame.shape[1]}x{frame.shape[0]}, "
                    f"but the first image of {self.description} is {self.size[0]}x{self.size[1]}"
                )
            yield frame


def _natural_key(path: Path) -> list[object]:
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", path.name)]


def _open_webcam(index: int) -> Source:
    with _quiet_opencv():
        capture = cv2.VideoCapture(index)
        if not capture.isOpened():
            capture.release()
            raise SourceError(f"cannot open webcam {index} (no such camera, or it is busy)")
        return _OpenCVSource(capture, f"webcam {index}", live=True)


def _is_camera_path(path: Path) -> bool:
    """``/dev/videoN`` (there or not), or any character device (a V4L2 ``by-id`` link)."""
    if _CAMERA_PATH.fullmatch(str(path)):
        return True
    try:
        return stat.S_ISCHR(path.stat().st_mode)
    except OSError:
        return False


def _open_camera(path: Path) -> Source:
    """A V4L2 device by its path (``/dev/video0``), as the webcam index opens it."""
    if not path.exists():
        raise SourceError(f"cannot open camera {path}: no such device")
    with _quiet_opencv():
        capture = cv2.VideoCapture(str(path), cv2.CAP_V4L2)
        if not capture.isOpened():
            capture.release()
            raise SourceError(
                f"cannot open camera {path} (not a video capture device, or it is busy)"
            )
        return _OpenCVSource(capture, f"camera {path}", live=True)


def _open_video(path: Path) -> Source:
    """OpenCV first (the reference landmarks follow its decode order), else PyAV."""
    with _quiet_opencv():
        capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
        if capture.isOpened():
            try:
                return _OpenCVSource(capture, f"video file {path}", live=False)
            except SourceError:
                pass
        else:
            capture.release()
    return _PyAVSource(path)


def open_source(spec: str | int | os.PathLike[str], *, fps: float | None = None) -> Source:
    """Open a frame source.

    ``spec`` is a webcam index (an int, or a string of digits), a camera's device path
    (``/dev/video0``: any character device is opened as a V4L2 camera), a folder of
    images, an image file, or a video file. ``fps`` overrides the frame rate of image
    folders (and of files whose container has none); default 30. Raises ``SourceError``
    with a one-line message for anything missing or unreadable.
    """
    if isinstance(spec, int) or (isinstance(spec, str) and spec.strip().isdigit()):
        return _open_webcam(int(spec))
    path = Path(spec)
    if _is_camera_path(path):
        return _open_camera(path)
    if not path.exists():
        raise SourceError(f"source not found: {path}")
    if path.is_dir():
        images = sorted(
            (p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()),
            key=_natural_key,
        )
        if not images:
            raise SourceError(f"no images ({', '.join(sorted(IMAGE_SUFFIXES))}) in folder {path}")
        return _ImageListSource(images, f"image folder {path}", fps or DEFAULT_FPS)
    if path.suffix.lower() in IMAGE_SUFFIXES:
        return _ImageListSource([path], f"image {path}", fps or DEFAULT_FPS)
    if not os.access(path, os.R_OK):
        raise SourceError(f"cannot read {path}: permission denied")
    if path.stat().st_size == 0:
        raise SourceError(f"cannot read video {path}: the file is empty")
    source = _open_video(path)
    if fps and isinstance(source, _OpenCVSource | _PyAVSource) and source.fps == DEFAULT_FPS:
        source.fps = fps
    return source
