"""Frame sources: a video file, a folder of images, a single image, or a webcam.

``open_source(spec)`` opens one (a webcam by index, ``0``, by path, ``/dev/video0``, or
on Windows by DirectShow name, ``video=NAME``) and checks that it yields a frame, so a
missing or unreadable source fails at once with a one-line ``SourceError``. A source has
``fps``, ``size`` (width, height), ``frame_count`` (None when unknown, e.g. a webcam) and
``live`` (a camera) and is an iterable of BGR uint8 frames of shape (height, width, 3).
Video files are decoded with OpenCV (whose decode order the reference landmarks in
shared/data were aligned to) and fall back to PyAV when OpenCV cannot read them.

A camera is asked for ``CameraSettings`` (size, fps: ``CAP_PROP_FRAME_WIDTH/HEIGHT/FPS``)
before its first frame; ``size`` and ``fps`` are then what it actually gave
(``capture_report`` says both). ``list_cameras()`` finds the cameras and the modes they
accept; ``camera_lines`` prints them in the ``inkface send --list-cameras`` format.

This file knows how to get frames; it knows nothing about faces.
"""

from __future__ import annotations

import logging
import os
import re
import stat
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from inkface.protocol import InkfaceError

__all__ = [
    "IMAGE_SUFFIXES",
    "CameraInfo",
    "CameraMode",
    "CameraSettings",
    "Source",
    "SourceError",
    "camera_lines",
    "capture_report",
    "list_cameras",
    "open_source",
    "parse_camera_size",
]

Frame = npt.NDArray[np.uint8]

IMAGE_SUFFIXES = frozenset(
    {".jpg", ".jpeg", ".png", ".bmp", ".ppm", ".pgm", ".pnm", ".tif", ".tiff", ".webp"}
)
DEFAULT_FPS = 30.0
_CAMERA_PATH = re.compile(r"/dev/video[0-9]+")
_DSHOW_PREFIX = "video="
PROBE_SIZES = ((320, 240), (640, 480), (1280, 720), (1920, 1080))
"""Sizes ``list_cameras`` asks each camera for (OpenCV cannot enumerate modes)."""

logger = logging.getLogger(__name__)

# OpenCV's FFmpeg reads this once, at its first use: without it a corrupt file prints
# FFmpeg's own lines ("moov atom not found") on stderr next to our one-line error.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # AV_LOG_QUIET


class SourceError(InkfaceError):
    """A frame source is missing, unreadable or inconsistent (one line, names the source)."""


@dataclass(frozen=True, slots=True)
class CameraSettings:
    """What to ask a camera for; ``None`` leaves the camera's own default."""

    size: tuple[int, int] | None = None
    """(width, height) pixels (``--camera-size WxH``). Default: the camera's."""
    fps: float | None = None
    """Frames per second (``--camera-fps N``). Default: the camera's."""

    def __post_init__(self) -> None:
        if self.size is not None and (min(self.size) < 1 or max(self.size) > 16384):
            raise SourceError(f"--camera-size {self.size[0]}x{self.size[1]}: each side 1..16384")
        if self.fps is not None and not 0 < self.fps <= 1000:
            raise SourceError(f"--camera-fps {self.fps:g}: it must be above 0 and at most 1000")


@dataclass(frozen=True, slots=True)
class CameraMode:
    """A size and frame rate a camera accepted."""

    width: int
    height: int
    fps: float

    def __str__(self) -> str:
        return f"{self.width}x{self.height}@{self.fps:g}"


@dataclass(frozen=True, slots=True)
class CameraInfo:
    """One camera ``list_cameras`` found."""

    index: int
    """What ``inkface send INDEX`` opens."""
    name: str
    """The device's name (V4L2: sysfs ``name``); ``camera N`` where none is known."""
    path: str
    """Its device path (``/dev/video0``), or ``-`` where there is none."""
    modes: tuple[CameraMode, ...]
    """The current mode first, then every other probed mode it accepted."""


def parse_camera_size(text: str) -> tuple[int, int]:
    """``WxH`` -> (W, H); SourceError naming ``--camera-size`` otherwise."""
    match = re.fullmatch(r"\s*([0-9]{1,5})\s*[xX]\s*([0-9]{1,5})\s*", text)
    if match is None:
        raise SourceError(f"--camera-size {text!r}: use WIDTHxHEIGHT, e.g. 1280x720")
    return int(match.group(1)), int(match.group(2))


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
    live: bool = False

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
        self._live = self.live = live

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

    def __init__(
        self,
        path: Path | str,
        *,
        input_format: str | None = None,
        options: dict[str, str] | None = None,
    ) -> None:
        import av

        self.live = input_format is not None  # a capture device (DirectShow)
        self.description = f"camera {path}" if self.live else f"video file {path}"
        try:
            self._container = av.open(str(path), format=input_format, options=options or {})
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
        self.frame_count = int(stream.frames) if stream.frames and not self.live else None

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


def _ask(capture: cv2.VideoCapture, settings: CameraSettings | None) -> None:
    """Ask an opened camera for ``settings`` (it may give something else)."""
    if settings is None:
        return
    if settings.size is not None:
        capture.set(cv2.CAP_PROP_FRAME_WIDTH, float(settings.size[0]))
        capture.set(cv2.CAP_PROP_FRAME_HEIGHT, float(settings.size[1]))
    if settings.fps is not None:
        capture.set(cv2.CAP_PROP_FPS, float(settings.fps))


def _open_webcam(index: int, settings: CameraSettings | None = None) -> Source:
    with _quiet_opencv():
        capture = cv2.VideoCapture(index)
        if not capture.isOpened():
            capture.release()
            raise SourceError(f"cannot open webcam {index} (no such camera, or it is busy)")
        _ask(capture, settings)
        return _OpenCVSource(capture, f"webcam {index}", live=True)


def _is_camera_path(path: Path) -> bool:
    """``/dev/videoN`` (there or not), or any character device (a V4L2 ``by-id`` link)."""
    if _CAMERA_PATH.fullmatch(str(path)):
        return True
    try:
        return stat.S_ISCHR(path.stat().st_mode)
    except OSError:
        return False


def _open_camera(path: Path, settings: CameraSettings | None = None) -> Source:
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
        _ask(capture, settings)
        return _OpenCVSource(capture, f"camera {path}", live=True)


def _open_dshow(spec: str, settings: CameraSettings | None, platform: str) -> Source:
    """``video=NAME``: a DirectShow camera by name (Windows), through FFmpeg's dshow input.

    OpenCV's DirectShow backend opens cameras by index only, so the name goes to the
    FFmpeg that PyAV carries (``ffmpeg -f dshow -i video=NAME``); elsewhere a one-line
    error says what to use instead.
    """
    name = spec[len(_DSHOW_PREFIX) :].strip()
    if not platform.startswith("win"):
        raise SourceError(
            f"camera {spec!r}: video=NAME names a DirectShow camera (Windows); here use an "
            "index (0, 1...) or a device path (/dev/video0); 'inkface send --list-cameras' "
            "lists them"
        )
    if not name:
        raise SourceError("camera 'video=': give the camera's name, e.g. video=Integrated Camera")
    options: dict[str, str] = {}
    if settings is not None and settings.size is not None:
        options["video_size"] = f"{settings.size[0]}x{settings.size[1]}"
    if settings is not None and settings.fps is not None:
        options["framerate"] = f"{settings.fps:g}"
    return _PyAVSource(f"{_DSHOW_PREFIX}{name}", input_format="dshow", options=options)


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


def open_source(
    spec: str | int | os.PathLike[str],
    *,
    fps: float | None = None,
    camera: CameraSettings | None = None,
    platform: str = sys.platform,
) -> Source:
    """Open a frame source.

    ``spec`` is a webcam index (an int, or a string of digits), a camera's device path
    (``/dev/video0``: any character device is opened as a V4L2 camera), ``video=NAME``
    (a DirectShow camera on Windows), a folder of images, an image file, or a video file.
    ``fps`` overrides the frame rate of image folders (and of files whose container has
    none); default 30. ``camera`` is what a camera is asked for (files ignore it).
    Raises ``SourceError`` with a one-line message for anything missing or unreadable.
    """
    if isinstance(spec, int) or (isinstance(spec, str) and spec.strip().isdigit()):
        return _open_webcam(int(spec), camera)
    if isinstance(spec, str) and spec.startswith(_DSHOW_PREFIX):
        return _open_dshow(spec, camera, platform)
    path = Path(spec)
    if _is_camera_path(path):
        return _open_camera(path, camera)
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


def capture_report(source: Source, settings: CameraSettings | None) -> str | None:
    """One line: what a camera was asked for and what it gave (None for a file, or when
    nothing was asked)."""
    if not source.live or settings is None or (settings.size is None and settings.fps is None):
        return None
    asked = " at ".join(
        part
        for part in (
            f"{settings.size[0]}x{settings.size[1]}" if settings.size else "",
            f"{settings.fps:g} fps" if settings.fps else "",
        )
        if part
    )
    gave = f"{source.size[0]}x{source.size[1]} at {source.fps:g} fps"
    same = (settings.size is None or settings.size == source.size) and (
        settings.fps is None or abs(settings.fps - source.fps) < 0.01 * settings.fps
    )
    return f"{source.description}: asked for {asked}, {'got' if same else 'it gives'} {gave}"


# -- finding cameras ---------------------------------------------------------------------

ModeProbe = Callable[[str | int], tuple[CameraMode, ...] | None]
"""Opens one camera (a device path, or an index) and returns the modes it accepts, the
current one first; None when it is not a capture device."""


def probe_modes(
    device: str | int, sizes: Sequence[tuple[int, int]] = PROBE_SIZES
) -> tuple[CameraMode, ...] | None:
    """What OpenCV can report about one camera: its current mode, then each of ``sizes``
    it accepts (set, then read back; a camera that rounds to another size reports that).
    None when it does not open or yields no frame (a V4L2 metadata node)."""
    with _quiet_opencv():
        if isinstance(device, int):
            capture = cv2.VideoCapture(device)
        else:
            capture = cv2.VideoCapture(device, cv2.CAP_V4L2)
        try:
            if not capture.isOpened() or not capture.grab():
                return None
            modes = [_mode(capture)]
            for width, height in sizes:
                capture.set(cv2.CAP_PROP_FRAME_WIDTH, float(width))
                capture.set(cv2.CAP_PROP_FRAME_HEIGHT, float(height))
                mode = _mode(capture)
                if mode not in modes:
                    modes.append(mode)
            return tuple(modes)
        finally:
            capture.release()


def _mode(capture: cv2.VideoCapture) -> CameraMode:
    fps = float(capture.get(cv2.CAP_PROP_FPS) or 0.0)
    return CameraMode(
        int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)),
        int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT)),
        round(fps, 3) if 0 < fps <= 1000 else 0.0,
    )


def list_cameras(
    *,
    platform: str = sys.platform,
    dev: Path = Path("/dev"),
    sysfs: Path = Path("/sys/class/video4linux"),
    probe: ModeProbe = probe_modes,
    max_index: int = 10,
) -> list[CameraInfo]:
    """The cameras here, by index. Linux: every ``/dev/videoN`` (numeric order) that opens
    as a V4L2 capture device, named from sysfs; elsewhere: the OpenCV indices 0 ..
    ``max_index - 1`` that open (OpenCV knows no names there). ``dev``, ``sysfs`` and
    ``probe`` are seams for tests."""
    cameras: list[CameraInfo] = []
    if platform.startswith("linux"):
        nodes = sorted(
            (int(m.group(1)), path)
            for path in (dev.glob("video*") if dev.is_dir() else ())
            if (m := re.fullmatch(r"video([0-9]+)", path.name))
        )
        for index, path in nodes:
            modes = probe(str(path))
            if modes is not None:
                name = _sysfs_name(sysfs, path.name, index)
                cameras.append(CameraInfo(index, name, str(path), modes))
        return cameras
    for index in range(max_index):
        modes = probe(index)
        if modes is not None:
            cameras.append(CameraInfo(index, f"camera {index}", "-", modes))
    return cameras


def _sysfs_name(sysfs: Path, node: str, index: int) -> str:
    try:
        name = (sysfs / node / "name").read_text(encoding="utf-8", errors="replace")
    except OSError:
        return f"camera {index}"
    return " ".join(name.split()) or f"camera {index}"


def camera_lines(cameras: Sequence[CameraInfo]) -> list[str]:
    """The ``--list-cameras`` lines: ``none`` alone, or one line per camera,
    ``INDEX<TAB>PATH<TAB>NAME<TAB>MODES``, MODES being ``WxH@FPS`` separated by spaces
    (FPS 0: the camera reports none), ``-`` when none was reported."""
    if not cameras:
        return ["none"]
    return [
        "\t".join(
            (
                str(c.index),
                c.path,
                c.name.replace("\t", " "),
                " ".join(str(m) for m in c.modes) or "-",
            )
        )
        for c in cameras
    ]
