"""``inkface artset from-video``'s geometry: frames aligned onto the canvas, regions, lines.

This file knows the canvas layout of a photoreal set (pupils at fixed canvas points, IPD
128 px) and turns tracked features into pixels; it knows nothing about picking frames or
writing files (``inkface.authoring.from_video``).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import numpy.typing as npt

from inkface.sender.tracker import Features

__all__ = [
    "CANVAS",
    "IPD",
    "PUPILS",
    "align",
    "apply",
    "eye_lines",
    "head_cutout",
    "mouth_lines",
    "regions",
    "similarity",
]

IPD = 128.0  # canvas pixels between the pupils
CANVAS = (448, 512)  # width, height
PUPILS = (224.0, 200.0)  # canvas position of the pupil midpoint
FEATHER = 0.12  # IPD, the holes' feather

Frame = npt.NDArray[np.uint8]


def similarity(features: Features) -> npt.NDArray[np.float64]:
    """2x3 matrix: frame pixels -> canvas pixels, pupils onto the canvas pupils.

    The subject's right pupil is on the viewer's left: it goes to (PUPILS - IPD/2, y)."""
    src_a, src_b = (
        np.asarray(features.pupil_right, np.float64),
        np.asarray(features.pupil_left, np.float64),
    )
    dst_a = np.array([PUPILS[0] - IPD / 2, PUPILS[1]])
    dst_b = np.array([PUPILS[0] + IPD / 2, PUPILS[1]])
    s, d = src_b - src_a, dst_b - dst_a
    scale = math.hypot(*d) / max(math.hypot(*s), 1e-9)
    angle = math.atan2(d[1], d[0]) - math.atan2(s[1], s[0])
    c, si = scale * math.cos(angle), scale * math.sin(angle)
    rot = np.array([[c, -si], [si, c]])
    shift = dst_a - rot @ src_a
    return np.concatenate([rot, shift[:, None]], axis=1)


def apply(matrix: npt.NDArray[np.float64], point: npt.ArrayLike) -> npt.NDArray[np.float64]:
    p = np.asarray(point, np.float64)
    return matrix[:, :2] @ p + matrix[:, 2]


def align(frame: Frame, features: Features) -> Frame:
    """The frame warped into canvas pixels, RGB (pixel centres at +0.5 on both sides)."""
    matrix = similarity(features)
    # cv2 puts pixel centres at integers; our coordinates put them at +0.5
    shift = (
        np.array([[1, 0, -0.5], [0, 1, -0.5], [0, 0, 1]])
        @ np.vstack([matrix, [0, 0, 1]])
        @ np.array([[1, 0, 0.5], [0, 1, 0.5], [0, 0, 1]])
    )
    warped = cv2.warpAffine(
        frame, shift[:2], CANVAS, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT101
    )
    return np.asarray(cv2.cvtColor(warped, cv2.COLOR_BGR2RGB), dtype=np.uint8)


def regions(features: Features) -> tuple[tuple[int, int, int, int], tuple[int, int, int, int]]:
    px, py = PUPILS
    eyes = (int(px - 1.0 * IPD), int(py - 0.62 * IPD), int(2.0 * IPD), int(0.95 * IPD))
    matrix = similarity(features)
    corners = (apply(matrix, features.mouth_left) + apply(matrix, features.mouth_right)) / 2
    mx, my = float(corners[0]), float(corners[1])
    top = max(int(my - 0.38 * IPD), eyes[1] + eyes[3] + 4)
    bottom = min(int(my + 0.85 * IPD), CANVAS[1] - 4)
    half = int(0.8 * IPD)
    left = min(max(int(mx) - half, 4), CANVAS[0] - 4 - 2 * half)
    mouth = (left, top, 2 * half, max(bottom - top, 16))
    return eyes, mouth


def head_cutout(
    rgb: Frame, eyes: tuple[int, int, int, int], mouth: tuple[int, int, int, int]
) -> npt.NDArray[np.uint8]:
    """RGBA: an oval cut-out of the face holding both regions, feathered, with holes."""
    h, w = rgb.shape[:2]
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64) + 0.5
    cx, cy = PUPILS[0], PUPILS[1] + 0.5 * IPD
    rx, ry = 1.45 * IPD, 1.95 * IPD
    feather = FEATHER * IPD
    scale = 1.0
    for x, y, rw, rh in (eyes, mouth):
        for qx, qy in ((x, y), (x + rw, y), (x, y + rh), (x + rw, y + rh)):
            scale = max(
                scale, math.hypot((qx - cx) / (rx - feather), (qy - cy) / (ry - feather)) * 1.02
            )
    rx, ry = rx * scale, ry * scale
    radial = np.hypot((xs - cx) / rx, (ys - cy) / ry)
    alpha = smoothstep((1.0 - radial) * min(rx, ry) / feather)
    for x, y, rw, rh in (eyes, mouth):
        radius = min(rw, rh) * 0.35
        qx = np.abs(xs - (x + rw / 2)) - (rw / 2 - radius)
        qy = np.abs(ys - (y + rh / 2)) - (rh / 2 - radius)
        outside = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0)) + np.minimum(np.maximum(qx, qy), 0)
        alpha *= 1.0 - smoothstep((radius - outside) / feather)
    return np.dstack([rgb, np.floor(alpha * 255.0 + 0.5).astype(np.uint8)])


def smoothstep(x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    s = np.clip(x, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def eye_lines(f: Features) -> list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]]:
    """Per eye (viewer's left first): short lines through the upper lid, the lower lid, the
    brow and the pupil, along the face's horizontal axis (frame pixels)."""
    axis = np.asarray(f.pupil_left, np.float64) - np.asarray(f.pupil_right, np.float64)
    ipd = max(float(np.hypot(*axis)), 1e-6)
    axis = axis / ipd
    lines = []
    for top, bottom, brow, pupil in (
        (f.eyelid_right_top, f.eyelid_right_bottom, f.brow_right, f.pupil_right),
        (f.eyelid_left_top, f.eyelid_left_bottom, f.brow_left, f.pupil_left),
    ):
        for point, half in ((top, 0.13), (bottom, 0.13), (brow, 0.18), (pupil, 0.06)):
            p = np.asarray(point, np.float64)
            lines.append((p - axis * half * ipd, p + axis * half * ipd))
    return lines


def mouth_lines(f: Features) -> list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]]:
    """Corner (viewer's left) -> upper lip -> corner -> lower lip -> corner (frame pixels)."""
    a = np.asarray(f.mouth_right, np.float64)  # the subject's right corner: viewer's left
    b = np.asarray(f.mouth_left, np.float64)
    up = np.asarray(f.lip_upper, np.float64)
    low = np.asarray(f.lip_lower, np.float64)
    return [(a, up), (up, b), (b, low), (low, a)]
