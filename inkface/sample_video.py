"""The built-in sample face video: a procedural, shaded face that blinks, raises its
brows, smiles, opens its mouth and rounds it to an "O" while the head moves and rolls.

This file knows how to draw that face (numpy + OpenCV) and write it through PyAV; it
knows nothing about tracking or the network. Everything is deterministic (seeded noise,
no clock), so the same version writes the same frames; the video is generated on demand
into a cache folder (``sample_video_path()``) and never committed. ``truth(t)`` gives
the ten parameters the drawing was made from, measured with the protocol's own
geometry (``protocol.parameters_from_geometry``), eyelids at the pupil column.
Rendering the full video takes from seconds to a minute: ``write_sample_video`` and
``sample_video_path`` take a ``progress(done, total)`` callback (``ProgressLine`` draws
one on a terminal) and otherwise only log, at INFO, every quarter.
"""

from __future__ import annotations

import logging
import os
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import cv2
import numpy as np
import numpy.typing as npt

from inkface.protocol import FaceGeometry, parameters_from_geometry
from inkface.protocol import cache_dir as user_cache_dir

__all__ = [
    "resolve_source",
    "SIZE",
    "FPS",
    "SECONDS",
    "Pose",
    "pose_at",
    "render_frame",
    "truth",
    "write_sample_video",
    "sample_video_path",
    "Progress",
    "ProgressLine",
]

logger = logging.getLogger(__name__)

VERSION = 2
SIZE = (640, 480)
FPS = 30
SECONDS = 9.0
IPD = 104.0  # px at scale 1
_SEED = 20000607

Image = npt.NDArray[np.uint8]
Points = npt.NDArray[np.float64]
Progress = Callable[[int, int], None]
"""``progress(done, total)``: frames rendered so far, of ``total``; (total, total) once
the file is in place."""

# Colours, BGR.
_SKIN = np.array([128, 165, 222], np.float32)
_HAIR = np.array([28, 38, 58], np.float32)
_BROW = (34, 40, 52)
_LIPS = np.array([70, 62, 190], np.float32)
_SHIRT = np.array([96, 84, 36], np.float32)


@dataclass(frozen=True, slots=True)
class Pose:
    """Everything that changes per frame (pixels at scale 1 unless said)."""

    cx: float  # pupil midpoint, image px
    cy: float
    roll: float  # rad, counter-clockwise as seen
    scale: float
    gaze: tuple[float, float]
    lid_left: float  # upper-to-lower eyelid distance at the pupil, px
    lid_right: float
    brow_left: float  # brow centreline height above the pupil, px
    brow_right: float
    frown: float  # 0..1, inner brow ends pulled down
    mouth_width: float  # corner to corner, px
    smile: float  # corner lift, px
    opening: float  # gap between the lips at the centre, px


# Expression keys: (time s, value); eased between keys with smoothstep.
_KEYS: dict[str, list[tuple[float, float]]] = {
    "brow": [
        (0, 29),
        (1.5, 29),
        (1.8, 42),
        (2.5, 42),
        (2.8, 29),
        (5.3, 29),
        (5.6, 22),
        (6.4, 22),
        (6.7, 29),
        (7.0, 29),
        (7.3, 40),
        (7.9, 40),
        (8.2, 29),
        (9, 29),
    ],
    "frown": [(0, 0), (5.3, 0), (5.6, 1), (6.4, 1), (6.7, 0), (9, 0)],
    "width": [
        (0, 85),
        (1.1, 85),
        (1.4, 104),
        (2.5, 104),
        (2.8, 85),
        (3.0, 85),
        (3.3, 80),
        (4.0, 80),
        (4.3, 90),
        (4.9, 90),
        (5.2, 58),
        (6.2, 58),
        (6.5, 85),
        (7.0, 85),
        (7.3, 100),
        (7.9, 100),
        (8.2, 85),
        (9, 85),
    ],
    "smile": [
        (0, 0),
        (1.1, 0),
        (1.4, 9),
        (2.5, 9),
        (2.8, 0),
        (7.0, 0),
        (7.3, 8),
        (7.9, 8),
        (8.2, 0),
        (9, 0),
    ],
    "open": [
        (0, 0),
        (3.0, 0),
        (3.2, 14),
        (3.4, 4),
        (3.6, 16),
        (3.8, 3),
        (4.0, 10),
        (4.3, 44),
        (4.9, 44),
        (5.2, 30),
        (6.2, 30),
        (6.5, 0),
        (7.0, 0),
        (7.3, 14),
        (7.9, 14),
        (8.2, 0),
        (9, 0),
    ],
    "lid": [
        (0, 14.0),
        (1.6, 14.0),
        (1.8, 19.0),
        (2.5, 19.0),
        (2.8, 14.0),
        (5.3, 14.0),
        (5.6, 10.0),
        (6.4, 10.0),
        (6.7, 14.0),
        (9, 14.0),
    ],
    "gaze_x": [
        (0, 0),
        (3.0, 0),
        (3.3, 3.5),
        (3.9, 3.5),
        (4.2, 0),
        (6.6, 0),
        (6.9, -3.5),
        (7.4, -3.5),
        (7.7, 0),
        (9, 0),
    ],
}
# Blinks: (start s, which eyes); a wink of the subject's left eye at 5.0 s.
_BLINKS: list[tuple[float, str]] = [
    (0.8, "LR"),
    (2.9, "LR"),
    (4.55, "LR"),
    (5.0, "L"),
    (6.9, "LR"),
    (8.4, "LR"),
]


def _eased(keys: list[tuple[float, float]], t: float) -> float:
    times = [k[0] for k in keys]
    i = int(np.searchsorted(times, t, side="right")) - 1
    if i < 0:
        return keys[0][1]
    if i >= len(keys) - 1:
        return keys[-1][1]
    (t0, v0), (t1, v1) = keys[i], keys[i + 1]
    u = (t - t0) / (t1 - t0)
    u = u * u * (3 - 2 * u)
    return v0 + (v1 - v0) * u


def _blink_open(t: float, eye: str) -> float:
    """1 = lid as the expression says, 0 = closed."""
    factor = 1.0
    for start, eyes in _BLINKS:
        if eye not in eyes:
            continue
        d = t - start
        if 0 <= d < 0.07:
            factor = min(factor, 1 - d / 0.07)
        elif 0.07 <= d < 0.12:
            factor = 0.0
        elif 0.12 <= d < 0.24:
            factor = min(factor, (d - 0.12) / 0.12)
    return factor


def pose_at(t: float) -> Pose:
    """The face's pose and expression at time t seconds."""
    lid = _eased(_KEYS["lid"], t)
    brow = _eased(_KEYS["brow"], t)
    return Pose(
        cx=320 + 26 * np.sin(2 * np.pi * t / 6.0),
        cy=205 + 10 * np.sin(2 * np.pi * t / 4.5 + 1.0),
        roll=0.12 * np.sin(2 * np.pi * t / 5.0 + 0.4),
        scale=1.0 + 0.04 * np.sin(2 * np.pi * t / 7.0),
        gaze=(_eased(_KEYS["gaze_x"], t), 0.0),
        lid_left=lid * _blink_open(t, "L"),
        lid_right=lid * _blink_open(t, "R"),
        brow_left=brow + (2.0 if 7.3 <= t <= 7.9 else 0.0),
        brow_right=brow,
        frown=_eased(_KEYS["frown"], t),
        mouth_width=_eased(_KEYS["width"], t),
        smile=_eased(_KEYS["smile"], t),
        opening=_eased(_KEYS["open"], t),
    )


# ---------------------------------------------------------------- face-local geometry
# Local frame: origin at the pupil midpoint, x to the viewer's right, y down, px at
# scale 1. The subject's left eye is at +x.
_FACE_C, _FACE_AX = (0.0, 26.0), (112.0, 146.0)
_MOUTH_Y = 100.0
_EYE_HW = 24.0


def _arc(n: int = 24) -> npt.NDArray[np.float64]:
    return np.linspace(-1.0, 1.0, n)


def _eye_outline(ex: float, opening: float) -> Points:
    s = _arc()
    x = ex + s * _EYE_HW
    bulge = (1 - s**2) ** 0.75
    upper = -0.6 * opening * bulge - 1.0 * s  # outer corner slightly lower
    lower = 0.4 * opening * bulge - 1.0 * s
    return np.concatenate([np.stack([x, upper], 1), np.stack([x[::-1], lower[::-1]], 1)])


def _brow_points(ex: float, height: float, frown: float, side: float, n: int = 5) -> Points:
    """Centreline of a brow; side = +1 for the subject's left (viewer's right)."""
    s = np.linspace(-1.0, 1.0, n)  # -1 = inner end, +1 = outer end
    x = ex + side * (2.0 + 31.0 * s)
    y = -height - 5.0 * (1 - s**2) + (3.0 + 7.0 * frown) * (s < 0) * (-s) + 2.0 * (s > 0) * s
    return np.stack([x, y], 1)


def _mouth_curves(p: Pose) -> dict[str, Points]:
    s = _arc(32)
    half = p.mouth_width / 2
    x = s * half
    base = _MOUTH_Y - p.smile * s**2
    rise = (1 - s**2) ** 0.5
    o = p.opening
    bow = 1.5 * np.exp(-((s * half / 6.0) ** 2))
    return {
        "upper_outer": np.stack([x, base - 0.3 * o * rise - 8.5 * rise + bow], 1),
        "upper_inner": np.stack([x, base - 0.3 * o * rise - 1.5 * rise], 1),
        "lower_inner": np.stack([x, base + 0.7 * o * rise + 1.0 * rise], 1),
        "lower_outer": np.stack([x, base + 0.7 * o * rise + 10.0 * rise], 1),
    }


def _to_image(p: Pose, pts: Points) -> Points:
    c, s = np.cos(p.roll), np.sin(p.roll)
    rot = np.array([[c, s], [-s, c]]) * p.scale
    moved: Points = np.asarray(pts, np.float64) @ rot.T + np.array([p.cx, p.cy])
    return moved


def _geometry(p: Pose) -> FaceGeometry:
    gx, gy = p.gaze
    pl, pr = np.array([IPD / 2 + gx, gy]), np.array([-IPD / 2 + gx, gy])

    def lids(px: float, opening: float) -> tuple[Points, Points]:
        s = (px - np.sign(px) * IPD / 2) / _EYE_HW
        bulge = (1 - s**2) ** 0.75
        return (
            _to_image(p, np.array([px, -0.6 * opening * bulge - s])),
            _to_image(p, np.array([px, 0.4 * opening * bulge - s])),
        )

    curves = _mouth_curves(p)
    mid = len(curves["upper_outer"]) // 2
    upper = (curves["upper_outer"][mid - 1] + curves["upper_outer"][mid]) / 2
    lower = (curves["lower_outer"][mid - 1] + curves["lower_outer"][mid]) / 2
    half = p.mouth_width / 2
    return FaceGeometry(
        pupil_left=_to_image(p, pl),
        pupil_right=_to_image(p, pr),
        lid_left=lids(float(pl[0]), p.lid_left),
        lid_right=lids(float(pr[0]), p.lid_right),
        brow_left=_to_image(p, _brow_points(IPD / 2, p.brow_left, p.frown, 1.0)).mean(0),
        brow_right=_to_image(p, _brow_points(-IPD / 2, p.brow_right, p.frown, -1.0)).mean(0),
        corner_left=_to_image(p, np.array([half, _MOUTH_Y - p.smile])),
        corner_right=_to_image(p, np.array([-half, _MOUTH_Y - p.smile])),
        lip_upper=_to_image(p, upper),
        lip_lower=_to_image(p, lower),
    )


def truth(t: float) -> npt.NDArray[np.float64]:
    """The ten physical parameters the frame at time t was drawn from."""
    return parameters_from_geometry(_geometry(pose_at(t)), SIZE)


# ---------------------------------------------------------------- rasterising
_Box = tuple[int, int, int, int]  # x0, y0, x1, y1 (exclusive)


def _ellipse(centre: tuple[float, float], axes: tuple[float, float], n: int = 72) -> Points:
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([centre[0] + axes[0] * np.cos(a), centre[1] + axes[1] * np.sin(a)], 1)


def _fixed(pts: Points, box: _Box) -> list[npt.NDArray[np.int32]]:
    return [np.round((pts - [box[0], box[1]]) * 16).astype(np.int32)]


class _Canvas:
    """A float32 BGR image painted polygon by polygon, each only over its bounding box."""

    def __init__(self, image: npt.NDArray[np.float32]) -> None:
        self.img = image
        self.h, self.w = image.shape[:2]

    def box(self, pts: Points, pad: int = 2) -> _Box:
        x0, y0 = np.floor(pts.min(0)).astype(int) - pad
        x1, y1 = np.ceil(pts.max(0)).astype(int) + pad
        return max(x0, 0), max(y0, 0), min(max(x1, 0), self.w), min(max(y1, 0), self.h)

    def mask(self, pts: Points, box: _Box) -> npt.NDArray[np.float32]:
        m = np.zeros((box[3] - box[1], box[2] - box[0]), np.uint8)
        if m.size:
            cv2.fillPoly(m, _fixed(pts, box), 255, cv2.LINE_AA, shift=4)
        return m.astype(np.float32) / 255.0

    def paint(self, box: _Box, mask: npt.NDArray[np.float32], colour: npt.ArrayLike) -> None:
        roi = self.img[box[1] : box[3], box[0] : box[2]]
        m = mask[..., None]
        roi *= 1 - m
        roi += m * np.asarray(colour, np.float32)

    def fill(self, pts: Points, colour: npt.ArrayLike, alpha: float = 1.0) -> None:
        box = self.box(pts)
        self.paint(box, self.mask(pts, box) * alpha, colour)

    def stroke(self, pts: Points, colour: tuple[float, ...], width: int) -> None:
        box = self.box(pts, pad=width + 2)
        roi = np.ascontiguousarray(self.img[box[1] : box[3], box[0] : box[2]])
        cv2.polylines(roi, _fixed(pts, box), False, colour, width, cv2.LINE_AA, shift=4)
        self.img[box[1] : box[3], box[0] : box[2]] = roi


def _local(p: Pose, box: _Box) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
    """Face-local coordinates of every pixel of ``box``."""
    yy, xx = np.mgrid[box[1] : box[3], box[0] : box[2]].astype(np.float32)
    dx, dy = (xx - p.cx) / p.scale, (yy - p.cy) / p.scale
    c, s = np.float32(np.cos(p.roll)), np.float32(np.sin(p.roll))
    return c * dx - s * dy, s * dx + c * dy


class _Painter:
    """Per-video state: the static background and a few noise fields."""

    def __init__(self, size: tuple[int, int]) -> None:
        w, h = size
        self.size = size
        rng = np.random.default_rng(_SEED)
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        top, bottom = np.array([160, 140, 118], np.float32), np.array([118, 104, 92], np.float32)
        bg = top + (bottom - top) * (yy / h)[..., None]
        light = np.exp(-(((xx - 0.2 * w) / (0.35 * w)) ** 2 + ((yy - 0.25 * h) / (0.5 * h)) ** 2))
        bg *= (0.85 + 0.25 * light)[..., None]
        blotch = cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 18)
        bg += (blotch / (blotch.std() + 1e-6) * 4.0)[..., None]
        bg[:, int(0.86 * w) : int(0.86 * w) + 6] *= 0.85  # a door frame edge
        self.background = bg
        self.noise = [rng.normal(0, 2.2, (h, w, 3)).astype(np.float32) for _ in range(5)]

    def frame(self, p: Pose, index: int) -> Image:
        w, h = self.size
        canvas = _Canvas(self.background.copy())
        face = _to_image(p, _ellipse(_FACE_C, _FACE_AX))
        neck = _to_image(p, np.array([[-48, 120], [48, 120], [54, 260], [-54, 260]]))
        body = np.array(
            [
                [p.cx - 250, h + 10],
                [p.cx - 200, p.cy + 250],
                [p.cx - 60, p.cy + 220],
                [p.cx + 60, p.cy + 220],
                [p.cx + 200, p.cy + 250],
                [p.cx + 250, h + 10],
            ]
        )
        self._shadow(canvas, [face, neck, body])
        ramp = np.clip((np.arange(h, dtype=np.float32) - p.cy) / h, 0, 1)
        shirt = _SHIRT * (0.8 + 0.2 * ramp)[:, None]
        box = canvas.box(body)
        canvas.paint(box, canvas.mask(body, box), shirt[box[1] : box[3], None, :])
        canvas.fill(neck, _SKIN * 0.72)
        for side in (-1, 1):
            canvas.fill(_to_image(p, _ellipse((side * 110.0, 8.0), (15.0, 28.0), 36)), _SKIN * 0.82)
        self._face(canvas, p, face)
        self._hair(canvas, p)
        self._features(canvas, p)
        noisy = canvas.img + self.noise[index % len(self.noise)]
        blurred = np.asarray(cv2.GaussianBlur(noisy, (3, 3), 0.6))
        return np.asarray(np.clip(blurred, 0, 255), dtype=np.uint8)

    def _shadow(self, canvas: _Canvas, shapes: list[Points]) -> None:
        w, h = self.size
        small = np.zeros((h // 4, w // 4), np.uint8)
        for pts in shapes:
            cv2.fillPoly(small, [np.round(pts * 4).astype(np.int32)], 255, cv2.LINE_AA, shift=4)
        blurred = cv2.GaussianBlur(small.astype(np.float32) / 255.0, (0, 0), 4)
        shift = np.array([[1, 0, 20], [0, 1, 14]], dtype=np.float32)
        shadow = cv2.warpAffine(cv2.resize(blurred, (w, h)), shift, (w, h))
        canvas.img *= (1 - 0.35 * shadow)[..., None]

    def _face(self, canvas: _Canvas, p: Pose, outline: Points) -> None:
        box = canvas.box(outline)
        u, v = _local(p, box)
        nx, ny = (u - _FACE_C[0]) / _FACE_AX[0], (v - _FACE_C[1]) / _FACE_AX[1]
        nz = np.sqrt(np.clip(1 - nx**2 - ny**2, 0, 1))
        lam = np.clip(-0.45 * nx - 0.5 * ny + 0.74 * nz, 0, 1)
        shade = 0.62 + 0.48 * lam
        cheek = np.exp(-(((np.abs(u) - 62) / 22) ** 2 + ((v - 62) / 16) ** 2))
        colour = _SKIN * shade[..., None] + np.array([-8, -14, 6], np.float32) * cheek[..., None]
        canvas.paint(box, canvas.mask(outline, box), colour)
        nose = _to_image(p, np.array([[-4, 14], [-9, 52], [-14, 62], [-4, 66], [0, 62]]))
        canvas.stroke(nose, tuple((_SKIN * 0.6).tolist()), 3)
        for side in (-1, 1):
            canvas.fill(
                _to_image(p, _ellipse((side * 9.0, 64.0), (4.5, 2.5), 16)), _SKIN * 0.35, 0.8
            )

    def _hair(self, canvas: _Canvas, p: Pose) -> None:
        a = np.linspace(np.pi * 1.04, np.pi * 1.96, 40)
        crown = np.stack([122 * np.cos(a), 22 + 160 * np.sin(a)], 1)
        x = np.linspace(121, -121, 40)
        side = 40 * np.clip((np.abs(x) - 100) / 21, 0, 1) ** 1.5
        hairline = np.stack(
            [x, -70 + 0.0026 * x**2 + side - 18 * np.exp(-(((x - 20) / 30) ** 2))], 1
        )
        hair = _to_image(p, np.concatenate([crown, hairline]))
        box = canvas.box(hair)
        u, v = _local(p, box)
        sheen = 1.0 + 0.5 * np.exp(-(((u + 40) / 40) ** 2 + ((v + 110) / 18) ** 2))
        canvas.paint(box, canvas.mask(hair, box), _HAIR * sheen[..., None])

    def _features(self, canvas: _Canvas, p: Pose) -> None:
        gx, gy = p.gaze
        for side, lid, brow in ((1, p.lid_left, p.brow_left), (-1, p.lid_right, p.brow_right)):
            ex = side * IPD / 2
            line = _to_image(p, _brow_points(ex, brow, p.frown, float(side), 12))
            canvas.stroke(line[:7], _BROW, int(9 * p.scale))
            canvas.stroke(line[5:], _BROW, int(7 * p.scale))
            crease = _to_image(p, _eye_outline(ex, 15.0 + 0.3 * lid)[2:22] + [0, -6])
            canvas.stroke(crease, tuple((_SKIN * 0.7).tolist()), 2)
            if lid > 0.8:
                outline = _to_image(p, _eye_outline(ex, lid))
                box = canvas.box(outline)
                eye = canvas.mask(outline, box)
                canvas.paint(box, eye, (225, 228, 232))
                for radius, colour, dx, dy, alpha in (
                    (11.5, (40, 70, 95), 0, 0, 1.0),
                    (5.0, (12, 12, 14), 0, 0, 1.0),
                    (1.8, (245, 245, 245), -3, -3, 0.8),
                ):
                    disc = _to_image(p, _ellipse((ex + gx + dx, gy + dy), (radius, radius), 32))
                    canvas.paint(box, eye * canvas.mask(disc, box) * alpha, colour)
            upper = _to_image(p, _eye_outline(ex, max(lid, 0.0))[:24])
            canvas.stroke(upper, (25, 25, 30), 3)
        self._mouth(canvas, p)

    def _mouth(self, canvas: _Canvas, p: Pose) -> None:
        c = _mouth_curves(p)
        canvas.fill(_to_image(p, np.concatenate([c["upper_outer"], c["lower_outer"][::-1]])), _LIPS)
        if p.opening <= 1.0:
            canvas.stroke(_to_image(p, c["upper_inner"]), (40, 30, 110), 2)
            return
        inner = _to_image(p, np.concatenate([c["upper_inner"], c["lower_inner"][::-1]]))
        box = canvas.box(inner)
        inner_mask = canvas.mask(inner, box)
        canvas.paint(box, inner_mask, (30, 22, 62))
        if p.opening > 8:
            band = min(0.28 * p.opening, 7.0)
            top = c["upper_inner"][6:-6]
            teeth = _to_image(p, np.concatenate([top, top[::-1] + [0, band]]))
            canvas.paint(box, inner_mask * canvas.mask(teeth, box), (215, 222, 228))


def render_frame(index: int, fps: float = FPS, size: tuple[int, int] = SIZE) -> Image:
    """Frame ``index`` of the sample video (BGR uint8 (H, W, 3)); slow path, for tests."""
    return _Painter(size).frame(pose_at(index / fps), index)


def write_sample_video(
    path: str | os.PathLike[str],
    seconds: float = SECONDS,
    fps: int = FPS,
    size: tuple[int, int] = SIZE,
    *,
    progress: Progress | None = None,
) -> Path:
    """Render the sample video to ``path`` (H.264 mp4, yuv420p), atomically: into a
    temporary file beside it, renamed into place when complete (an interrupted run
    leaves no ``path``). ``progress``: called after each frame (``Progress``); default:
    a log line at INFO every quarter."""
    import av

    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    report = progress or _LoggedProgress(target)
    painter = _Painter(size)
    total = int(round(seconds * fps))
    fd, tmp = tempfile.mkstemp(prefix=target.name + ".", suffix=_TMP_SUFFIX, dir=target.parent)
    os.close(fd)
    try:
        report(0, total)
        with av.open(tmp, "w", format="mp4") as container:
            stream = container.add_stream("libx264", rate=fps)
            stream.width, stream.height = size
            stream.pix_fmt = "yuv420p"
            stream.options = {"crf": "18", "preset": "fast", "threads": "1"}
            for index in range(total):
                frame = av.VideoFrame.from_ndarray(
                    painter.frame(pose_at(index / fps), index), format="bgr24"
                )
                container.mux(stream.encode(frame))
                if index + 1 < total:
                    report(index + 1, total)
            container.mux(stream.encode(None))
        _fsync(tmp)
        os.chmod(tmp, 0o644)  # mkstemp made it private; a cache is readable like any file
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    report(total, total)
    return target


_TMP_SUFFIX = ".tmp.mp4"
_STALE_S = 600.0  # a render in progress writes its temporary file every frame


def _fsync(path: str) -> None:
    with open(path, "rb") as file:
        os.fsync(file.fileno())


def _remove_stale(target: Path) -> None:
    """Temporary files left beside ``target`` by a killed render (none is in progress:
    a live one was written to within the last ten minutes)."""
    for tmp in target.parent.glob(f"{target.name}.*{_TMP_SUFFIX}"):
        try:
            if time.time() - tmp.stat().st_mtime > _STALE_S:
                tmp.unlink()
        except OSError:
            pass


class ProgressLine:
    """A ``Progress`` callback that draws on ``stream`` (default: standard error):
    one updating line ("label:  40 %") on a terminal, else a plain line at 0, 25, 50,
    75 and 100 %. For the CLI; a library caller passes its own callback or none."""

    def __init__(self, label: str, stream: TextIO | None = None) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._shown = -1

    def __call__(self, done: int, total: int) -> None:
        percent = 100 if total <= 0 else min(100, 100 * done // total)
        step = percent if self.tty else percent // 25 * 25
        if step <= self._shown:
            return
        self._shown = step
        if self.tty:
            end = "\n" if step == 100 else ""
            self.stream.write(f"\r{self.label}: {step:3d} % ({done}/{total} frames){end}")
        else:
            self.stream.write(f"{self.label}: {step} %\n")
        self.stream.flush()


class _LoggedProgress:
    """The default ``Progress``: quiet unless logging says otherwise (INFO, quarters)."""

    def __init__(self, target: Path) -> None:
        self.target = target
        self._shown = -1

    def __call__(self, done: int, total: int) -> None:
        step = 100 if total <= 0 else min(100, 100 * done // total) // 25 * 25
        if step > self._shown:
            self._shown = step
            logger.info("rendering the sample face video to %s: %d %%", self.target, step)


def sample_video_path(
    cache_dir: str | os.PathLike[str] | None = None, *, progress: Progress | None = None
) -> Path:
    """The sample video's path, rendering it first (seconds to a minute, ``progress``
    told of each frame: see ``write_sample_video``) if it isn't cached."""
    folder = Path(cache_dir) if cache_dir is not None else user_cache_dir("sample")
    path = folder / f"inkface-sample-v{VERSION}.mp4"
    if not path.is_file():
        _remove_stale(path)
        write_sample_video(path, progress=progress)
    return path


def resolve_source(spec: str, *, progress: Callable[[int, int], None] | None = None) -> str:
    """``sample`` (when no such file exists) -> the built-in sample video's path, rendered
    into the cache on first use (``progress(done, total)`` told of each frame: pass a
    ``ProgressLine`` to show it; default: quiet)."""
    if spec == "sample" and not Path(spec).exists():
        return str(sample_video_path(progress=progress))
    return spec
