"""Face and eye detection for (re)initialisation: OpenCV's Haar cascades.

Only used when the tracker has no face (and for an occasional check that it still has
one); frame-to-frame tracking never runs a detector. This file knows cascades and boxes;
it knows nothing about pupils or lips.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np

from inkface.sender._track_util import FaceAxes, FloatArray, Image

# Where the pupils sit in a box from haarcascade_frontalface_default (measured on
# frontal faces: mean of x/w, y/h).
PUPIL_RIGHT_IN_BOX = (0.315, 0.40)
PUPIL_LEFT_IN_BOX = (0.685, 0.39)
IPD_IN_BOX = 0.37  # the inter-pupil distance, fraction of the box's width
BOX_CENTRE_BELOW_PUPILS = 0.28  # the box's centre below the pupils' midpoint, IPD


@dataclass(frozen=True, slots=True)
class FaceBox:
    x: float
    y: float
    w: float
    h: float

    def point(self, fx: float, fy: float) -> FloatArray:
        return np.array([self.x + fx * self.w, self.y + fy * self.h])

    @property
    def centre(self) -> FloatArray:
        return self.point(0.5, 0.5)


def box_around(axes: FaceAxes) -> FaceBox:
    """The face box the detector would give for a face with these pupils."""
    width = axes.scale / IPD_IN_BOX
    centre = axes.point(0.0, BOX_CENTRE_BELOW_PUPILS)
    return FaceBox(centre[0] - width / 2, centre[1] - width / 2, width, width)


_RECHECK_FACE_PX = 64.0  # the re-check scales the expected face box to this width
_RECHECK_SIZES = (0.7, 1.45)  # face sizes it looks for, fractions of the expected box
_RECHECK_STEP = 1.15  # scale step between them
_RECHECK_NEIGHBOURS = 3  # raw detections a face needs (detectMultiScale's minNeighbors)
_GROUP_EPS = 0.2  # how alike grouped detections are (OpenCV's own GROUP_EPS)
_HAAR_WINDOW = 24  # haarcascade_frontalface_default's window, pixels


@dataclass(frozen=True, slots=True)
class RecheckRegion:
    """Where one re-check looks: ``box`` and the part of the frame 1.8x its size around
    it, scaled by ``scale`` (so that the expected face is ``_RECHECK_FACE_PX`` wide)."""

    box: FaceBox
    x0: int
    y0: int
    x1: int
    y1: int
    scale: float

    @classmethod
    def around(cls, box: FaceBox, width: int, height: int) -> RecheckRegion:
        return cls(
            box,
            int(max(box.x - 0.4 * box.w, 0)),
            int(max(box.y - 0.4 * box.h, 0)),
            int(min(box.x + 1.4 * box.w, width)),
            int(min(box.y + 1.4 * box.h, height)),
            min(1.0, _RECHECK_FACE_PX / box.w),
        )

    @property
    def usable(self) -> bool:
        return self.x1 - self.x0 >= 24 and self.y1 - self.y0 >= 24

    def windows(self) -> list[int]:
        """The detector's window sizes (scaled pixels) that the re-check scans: every
        level of detectMultiScale's pyramid between the smallest and largest face."""
        size = int(_RECHECK_SIZES[0] * self.box.w * self.scale)
        largest = int(_RECHECK_SIZES[1] * self.box.w * self.scale)
        levels: list[int] = []
        factor = 1.0
        while True:
            window = round(_HAAR_WINDOW * factor)
            if window > largest:
                return levels
            if window >= size:
                levels.append(window)
            factor *= _RECHECK_STEP


def split_windows(region: RecheckRegion, parts: int) -> list[tuple[int, int]]:
    """The re-check's window sizes as up to ``parts`` (smallest, largest) ranges of
    about as many pyramid levels each, smallest first, to be scanned on successive
    frames: each level falls in exactly one range, so the union of the pieces is what
    one detectMultiScale over all sizes finds. (A level costs about the same at every
    size: most of the time goes to the windows on the face, which pass many stages.)"""
    levels = region.windows()
    count = min(max(parts, 1), len(levels))
    ranges: list[tuple[int, int]] = []
    for i in range(count):
        piece = levels[i * len(levels) // count : (i + 1) * len(levels) // count]
        ranges.append((piece[0], piece[-1]))
    return ranges


def to_box(box: FaceBox, found: FaceBox) -> tuple[float, float, float, float]:
    """A detection relative to ``box`` (units of its width), to follow a moving face."""
    return ((found.x - box.x) / box.w, (found.y - box.y) / box.w, found.w / box.w, found.h / box.w)


def from_box(box: FaceBox, relative: tuple[float, float, float, float]) -> FaceBox:
    x, y, w, h = relative
    return FaceBox(box.x + x * box.w, box.y + y * box.w, w * box.w, h * box.w)


def group_faces(candidates: list[FaceBox]) -> list[FaceBox]:
    """Raw detections grouped as detectMultiScale groups them (groupRectangles with
    ``_RECHECK_NEIGHBOURS`` and OpenCV's eps)."""
    if not candidates:
        return []
    rects = [[round(b.x), round(b.y), max(round(b.w), 1), max(round(b.h), 1)] for b in candidates]
    grouped, _ = cv2.groupRectangles(rects, _RECHECK_NEIGHBOURS, _GROUP_EPS)
    return [FaceBox(*(float(v) for v in r)) for r in grouped]


def recheck_image(image: Image, region: RecheckRegion) -> Image:
    """The grey, scaled, equalised picture of ``region`` that a re-check scans (of a grey
    or BGR frame; only the region is made grey)."""
    part = image[region.y0 : region.y1, region.x0 : region.x1]
    if part.ndim == 3:
        part = cast(Image, cv2.cvtColor(part, cv2.COLOR_BGR2GRAY))
    if region.scale < 1:
        part = cast(
            Image,
            cv2.resize(part, None, fx=region.scale, fy=region.scale, interpolation=cv2.INTER_AREA),
        )
    return cast(Image, cv2.equalizeHist(part))


class Detector:
    """Haar face and eye cascades (each tracker owns one: cascades are not shared between
    threads). ``detect_width`` and ``min_face`` as in ``TrackerConfig``; a pair of eyes
    counts only as far apart as ``ipd_in_box`` (smallest, largest) fractions of the face
    box's width."""

    def __init__(self, detect_width: int, min_face: int, ipd_in_box: tuple[float, float]) -> None:
        root: str = cv2.data.haarcascades  # type: ignore[attr-defined]
        self._face = cv2.CascadeClassifier(root + "haarcascade_frontalface_default.xml")
        self._face_alt = cv2.CascadeClassifier(root + "haarcascade_frontalface_alt2.xml")
        self._eyes = cv2.CascadeClassifier(root + "haarcascade_eye_tree_eyeglasses.xml")
        if self._face.empty() or self._eyes.empty() or self._face_alt.empty():
            raise RuntimeError(f"OpenCV Haar cascades missing under {root}")
        self._detect_width = detect_width
        self._min_face = min_face
        self._ipd_in_box = ipd_in_box

    def faces(self, grey: Image, near: FloatArray | None = None) -> list[FaceBox]:
        """Faces in a grey frame, largest first (or nearest to ``near`` first)."""
        height, width = grey.shape[:2]
        scale = min(1.0, self._detect_width / max(width, height))
        small = (
            cv2.resize(grey, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
            if scale < 1
            else grey
        )
        small = cv2.equalizeHist(small)
        min_size = max(20, int(self._min_face * scale))
        boxes = self._face.detectMultiScale(small, 1.12, 4, minSize=(min_size, min_size))
        if len(boxes) == 0:
            boxes = self._face_alt.detectMultiScale(small, 1.12, 3, minSize=(min_size, min_size))
        found = [FaceBox(*(np.asarray(b, dtype=np.float64) / scale)) for b in boxes]
        if near is not None:
            found.sort(key=lambda b: float(np.hypot(*(b.centre - near))) / b.w)
        else:
            found.sort(key=lambda b: -b.w)
        return found

    def scan(self, small: Image, region: RecheckRegion, windows: tuple[int, int]) -> list[FaceBox]:
        """Raw (ungrouped) detections in a ``recheck_image`` of ``region`` for the window
        sizes ``windows[0]..windows[1]``, in frame pixels. A re-check spread over frames
        scans its pieces (``split_windows``) one a frame; ``group_faces`` their union.

        Small and few scales: a whole re-check costs about one frame's tracking (a
        96 px face and 0.6-1.6x sizes took 20-30 ms, a stall every 30 frames); a piece,
        its share of the sizes."""
        x0, y0, scale = region.x0, region.y0, region.scale
        low, high = windows
        boxes = self._face.detectMultiScale(
            small, _RECHECK_STEP, 0, minSize=(low, low), maxSize=(high, high)
        )
        return [
            FaceBox(x0 + b[0] / scale, y0 + b[1] / scale, b[2] / scale, b[3] / scale) for b in boxes
        ]

    def eyes(self, grey: Image, box: FaceBox) -> tuple[FloatArray, FloatArray] | None:
        """Centres of the (subject's right, subject's left) eyes in the face's upper half,
        or None unless exactly one plausible eye is found on each side."""
        x0, y0 = int(max(box.x, 0)), int(max(box.y + 0.15 * box.h, 0))
        x1, y1 = (
            int(min(box.x + box.w, grey.shape[1])),
            int(min(box.y + 0.6 * box.h, grey.shape[0])),
        )
        if x1 - x0 < 20 or y1 - y0 < 10:
            return None
        region = grey[y0:y1, x0:x1]
        scale = min(1.0, 120.0 / box.w)
        small = (
            cv2.resize(region, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
            if scale < 1
            else region
        )
        size = max(8, int(0.12 * box.w * scale))
        found = self._eyes.detectMultiScale(
            small, 1.1, 3, minSize=(size, size), maxSize=(3 * size, 3 * size)
        )
        centres = [
            np.array([x0 + (b[0] + b[2] / 2) / scale, y0 + (b[1] + b[3] / 2) / scale])
            for b in found
        ]
        mid = box.x + box.w / 2
        right = [c for c in centres if c[0] < mid]
        left = [c for c in centres if c[0] >= mid]
        if len(right) != 1 or len(left) != 1:
            return None
        distance = float(np.hypot(*(left[0] - right[0])))
        low, high = self._ipd_in_box
        if not low * box.w <= distance <= high * box.w:
            return None
        return right[0], left[0]
