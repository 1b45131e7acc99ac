"""Drawing the tracked features on the video (like the paper's Figure 4), and writing it.

``draw_measurement(frame, m)`` returns a copy of the frame with the pupils (crosses,
green when matched, orange when the eye is closed), eyelids (cyan ticks across the face
axis), brows (magenta bars), the lip polygon (red), mouth corners and lip mid points
(yellow). ``OverlayWriter`` writes frames as an H.264 MP4 through PyAV, atomically: the
file appears under its name only when ``close()`` succeeds.

This file knows drawing and encoding; it knows nothing about tracking.
"""

from __future__ import annotations

import os
from fractions import Fraction

import cv2
import numpy as np
import numpy.typing as npt

from inkface.protocol import (
    FileError,
    InkfaceError,
    PartialOutput,
    check_output,
    remove_stale_partials,
)
from inkface.sender.tracker import Measurement

__all__ = ["OverlayWriter", "draw_measurement"]

Frame = npt.NDArray[np.uint8]

_GREEN, _ORANGE, _CYAN, _MAGENTA, _RED, _YELLOW = (
    (60, 220, 60),
    (0, 140, 255),
    (255, 220, 0),
    (220, 60, 220),
    (40, 40, 230),
    (0, 230, 255),
)


def _pt(p: npt.ArrayLike, shift: int = 4) -> tuple[int, int]:
    q = np.asarray(p, dtype=np.float64) * (1 << shift)
    return int(round(q[0])), int(round(q[1]))


def draw_measurement(frame: Frame, m: Measurement, label: str = "") -> Frame:
    """A copy of ``frame`` with ``m``'s features drawn on it."""
    out = frame.copy()
    h, w = out.shape[:2]
    unit = max(1, int(round(min(h, w) / 240)))
    if m.tracked and m.features is not None:
        f = m.features
        across = f.pupil_left - f.pupil_right
        ipd = max(float(np.hypot(*across)), 1.0)
        across = across / ipd
        tick = across * ipd * 0.08
        if m.mouth_polygon is not None and len(m.mouth_polygon):
            pts = np.round(m.mouth_polygon * 16).astype(np.int32).reshape(-1, 1, 2)
            cv2.polylines(out, [pts], True, _RED, unit, cv2.LINE_AA, shift=4)
        eyes = (
            (f.pupil_left, f.eyelid_left_top, f.eyelid_left_bottom, f.brow_left, m.eyes_closed[0]),
            (
                f.pupil_right,
                f.eyelid_right_top,
                f.eyelid_right_bottom,
                f.brow_right,
                m.eyes_closed[1],
            ),
        )
        for pupil, top, bottom, brow, closed in eyes:
            colour = _ORANGE if closed else _GREEN
            arm = ipd * 0.06
            cv2.line(
                out,
                _pt(pupil - [arm, 0]),
                _pt(pupil + [arm, 0]),
                colour,
                unit,
                cv2.LINE_AA,
                shift=4,
            )
            cv2.line(
                out,
                _pt(pupil - [0, arm]),
                _pt(pupil + [0, arm]),
                colour,
                unit,
                cv2.LINE_AA,
                shift=4,
            )
            for lid in (top, bottom):
                cv2.line(out, _pt(lid - tick), _pt(lid + tick), _CYAN, unit, cv2.LINE_AA, shift=4)
            cv2.line(
                out,
                _pt(brow - 1.6 * tick),
                _pt(brow + 1.6 * tick),
                _MAGENTA,
                unit + 1,
                cv2.LINE_AA,
                shift=4,
            )
        for p in (f.mouth_left, f.mouth_right, f.lip_upper, f.lip_lower):
            cv2.circle(out, _pt(p), 16 * (unit + 1), _YELLOW, -1, cv2.LINE_AA, shift=4)
    text = f"{label} {m.state}".strip()
    cv2.putText(
        out,
        text,
        (4, 4 + 10 * unit),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.35 * unit,
        _GREEN if m.tracked else _RED,
        max(1, unit // 2),
        cv2.LINE_AA,
    )
    return out


class OverlayWriter:
    """H.264 MP4 through PyAV, written to a partial file (``protocol.PartialOutput``) and
    renamed on ``close()``."""

    def __init__(self, path: str | os.PathLike[str], fps: float, size: tuple[int, int]) -> None:
        import av

        self.path = check_output(path, "overlay video")
        remove_stale_partials(self.path)  # what a killed run left
        try:
            self._partial = PartialOutput(self.path)  # locked while written
        except OSError as error:
            reason = error.strerror or error
            raise FileError(f"cannot write overlay video {self.path}: {reason}") from None
        self._temp = self._partial.path
        width, height = size
        self._size = (width - width % 2, height - height % 2)  # yuv420p wants even sizes
        rate = Fraction(fps).limit_denominator(1001) if fps > 0 else Fraction(30)
        try:
            self._container = av.open(str(self._temp), mode="w", format="mp4")
        except Exception as error:  # noqa: BLE001 - any FFmpeg failure is a one-line error
            self._partial.remove()
            raise InkfaceError(f"cannot write overlay video {self.path}: {error}") from None
        for codec in ("libx264", "h264"):
            try:
                self._stream = self._container.add_stream(codec, rate=rate)
                break
            except Exception:  # noqa: BLE001 - try the next H.264 encoder
                continue
        else:
            self._container.close()
            self._partial.remove()
            raise InkfaceError(
                f"cannot write overlay video {self.path}: this FFmpeg has no H.264 encoder"
            )
        self._stream.width, self._stream.height = self._size
        self._stream.pix_fmt = "yuv420p"
        self._stream.options = {"crf": "23", "preset": "veryfast"}
        self._closed = False

    def write(self, frame: Frame) -> None:
        import av

        width, height = self._size
        image = np.ascontiguousarray(frame[:height, :width])
        video_frame = av.VideoFrame.from_ndarray(image, format="bgr24")
        try:
            for packet in self._stream.encode(video_frame):
                self._container.mux(packet)
        except (OSError, av.error.FFmpegError) as error:
            reason = getattr(error, "strerror", None) or error
            raise FileError(f"cannot write overlay video {self.path}: {reason}") from None

    def close(self) -> None:
        """Flush, close and move the file into place (idempotent)."""
        import av

        if self._closed:
            return
        self._closed = True
        try:
            for packet in self._stream.encode():
                self._container.mux(packet)
            self._container.close()
            os.chmod(self._temp, 0o644)  # mkstemp makes it private
            os.replace(self._temp, self.path)
            self._partial.release()
        except (OSError, av.error.FFmpegError) as error:  # never name the temp file
            self._partial.remove()
            reason = error.strerror or error
            raise FileError(f"cannot write overlay video {self.path}: {reason}") from None
        except BaseException:
            self._partial.remove()
            raise

    def abort(self) -> None:
        """Drop the partial file."""
        if not self._closed:
            self._closed = True
            try:
                self._container.close()
            finally:
                self._partial.remove()

    def __enter__(self) -> OverlayWriter:
        return self

    def __exit__(self, exc_type: object, *rest: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
