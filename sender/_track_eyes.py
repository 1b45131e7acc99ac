"""Eyes and eyebrows (paper Section 2): pupils, eyelids, brows, in face-aligned patches.

* Pupils: a classifier tags pupil-coloured pixels (dark in the red channel, where every
  iris colour is dark against skin and sclera); at each tagged pixel a normalised
  correlation with the stored picture of this user's eye is evaluated; with nothing
  tagged the neighbourhood of the previous pupil is searched; if the best score is
  below a threshold the eye is closed and the previous pupil is kept. The winner is
  refined to sub-pixel precision with a dark-disc (iris) detector.
* Eyelids: along the face's vertical through the pupil, the first sample above and below
  the pupil that is brighter than a threshold halfway between the iris and the skin
  around the eye (lash line and iris are dark, lids are skin).
* Eyebrows: above each pupil, the stored 1-D cross-section of the brow (the brightness
  profile across it) is matched along the face's vertical; the best correlation wins.

All of it runs in a patch cut around the predicted pupil at ``PX`` pixels per IPD,
aligned with the face, so every size below is a constant. This file knows one eye; the
tracker owns two of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from ._track_util import FaceAxes, FloatArray, Image, Patch, cut_patch, parabolic_peak, peak_2d

PX = 64.0  # patch pixels per inter-pupil distance
X_RANGE = (-0.42, 0.42)  # patch extent around the predicted pupil, IPD units
Y_RANGE = (-0.92, 0.34)
IRIS_RADIUS = 0.09  # IPD (an iris is ~11.7 mm across, an IPD ~63 mm)
_R = IRIS_RADIUS * PX
_TEMPLATE_HALF = (int(round(1.7 * _R)), int(round(1.2 * _R)))  # (x, y) half sizes, px
_LID_REACH_UP = 0.17  # how far above the pupil the upper lid is searched, IPD
_LID_REACH_DOWN = 0.14  # how far below it the lower lid is
_BROW_RANGE = (0.1, 0.8)  # brow search, IPD above the pupil
_BROW_HALF = int(round(0.15 * PX))  # half length of the stored brow cross-section
_BROW_BAND = int(round(0.12 * PX))  # half width of the strip averaged across the brow
_GLINT = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))

F32 = npt.NDArray[np.float32]


@dataclass(slots=True)
class EyeModel:
    """What the tracker has learnt about one eye (mutable: refined while learning)."""

    template: F32  # picture of the open eye around the pupil, prepared channel
    brow_section: F32  # 1-D brightness profile across the brow, top to bottom
    brow_offset: float  # brow height above the pupil when learnt, IPD
    open_ref: float  # eyelid opening of the open eye, IPD (slowly adapted)
    samples: int = 1  # frames averaged into the template


@dataclass(frozen=True, slots=True)
class EyeResult:
    """One eye in one frame, frame pixels."""

    pupil: FloatArray
    found: bool  # the template matched (eye open); False: pupil kept from before
    score: float  # best template correlation
    lid_top: FloatArray
    lid_bottom: FloatArray
    opening: float  # lid distance, IPD
    brow: FloatArray
    brow_score: float
    brow_offset: float  # IPD above the pupil


def eye_patch(frame: Image, centre: FloatArray, axes: FaceAxes) -> Patch:
    return cut_patch(frame, centre, axes, PX, X_RANGE, Y_RANGE)


def prepare(patch: Patch) -> F32:
    """Red channel with small bright specks (glints, glasses reflections) opened away."""
    red = patch.image[:, :, 2]
    return cv2.morphologyEx(red, cv2.MORPH_OPEN, _GLINT).astype(np.float32)


def dark_disc(channel: F32) -> F32:
    """Mean of a ring around each pixel minus the mean of a disc-sized box on it: peaks on
    dark round blobs of the iris's size."""
    k1 = 2 * int(round(0.8 * _R)) + 1
    k2 = 2 * int(round(2.0 * _R)) + 1
    inner = cv2.boxFilter(channel, cv2.CV_32F, (k1, k1))
    outer = cv2.boxFilter(channel, cv2.CV_32F, (k2, k2))
    ring = (outer * (k2 * k2) - inner * (k1 * k1)) / (k2 * k2 - k1 * k1)
    return np.asarray(ring - inner, dtype=np.float32)


def _eye_rows(patch: Patch, centre_v: float) -> tuple[int, int]:
    top = int(max(centre_v - 0.3 * PX, 0))
    bottom = int(min(centre_v + 0.3 * PX, patch.image.shape[0]))
    return top, bottom


def find_iris(channel: F32, patch: Patch, near: FloatArray | None, reach: float) -> tuple[FloatArray, float] | None:
    """Dark-disc search: the iris centre (patch px) within ``reach`` IPD of ``near`` (default
    the anchor) and its contrast (ring minus disc, grey levels)."""
    response = dark_disc(channel)
    h, w = response.shape
    centre = patch.anchor if near is None else near
    ys, xs = np.mgrid[0:h, 0:w]
    margin = int(round(1.2 * _R))
    mask = ((xs - centre[0]) ** 2 + ((ys - centre[1]) * 1.4) ** 2 <= (reach * PX) ** 2)
    mask &= (xs >= margin) & (xs < w - margin) & (ys >= margin) & (ys < h - margin)
    found = peak_2d(response, mask)
    if found is None:
        return None
    x, y, value = found
    return np.array([x, y]), value


def _cut_template(channel: F32, centre: FloatArray) -> F32 | None:
    tx, ty = _TEMPLATE_HALF
    x, y = int(round(centre[0])), int(round(centre[1]))
    if x - tx < 0 or y - ty < 0 or x + tx + 1 > channel.shape[1] or y + ty + 1 > channel.shape[0]:
        return None
    return channel[y - ty : y + ty + 1, x - tx : x + tx + 1].copy()


def _column_profile(channel: F32, x: float, top: float, bottom: float, half_width: int) -> tuple[F32, int]:
    h, w = channel.shape
    x0 = int(np.clip(round(x) - half_width, 0, w - 1))
    x1 = int(np.clip(round(x) + half_width + 1, x0 + 1, w))
    r0 = int(np.clip(np.floor(top), 0, h - 1))
    r1 = int(np.clip(np.ceil(bottom) + 1, r0 + 1, h))
    return np.asarray(channel[r0:r1, x0:x1].mean(axis=1), dtype=np.float32), r0


def _brow_profile(channel: F32, pupil: FloatArray) -> tuple[F32, int]:
    top = pupil[1] - _BROW_RANGE[1] * PX - _BROW_HALF
    bottom = pupil[1] - _BROW_RANGE[0] * PX + _BROW_HALF
    return _column_profile(channel, pupil[0], top, bottom, _BROW_BAND)


def _learn_brow(channel: F32, pupil: FloatArray) -> tuple[F32, float] | None:
    profile, r0 = _brow_profile(channel, pupil)
    smooth = cv2.GaussianBlur(profile.reshape(-1, 1), (1, 0), 2.0).ravel()
    lo = int(pupil[1] - 0.62 * PX) - r0
    hi = int(pupil[1] - 0.14 * PX) - r0
    lo, hi = max(lo, _BROW_HALF), min(hi, len(smooth) - _BROW_HALF - 1)
    if hi <= lo:
        return None
    row = lo + int(np.argmin(smooth[lo:hi]))
    section = profile[row - _BROW_HALF : row + _BROW_HALF + 1].copy()
    if section.std() < 1.0:
        return None
    return section, (pupil[1] - (row + r0)) / PX


def measure_lids(channel: F32, pupil: FloatArray) -> tuple[float, float, float]:
    """(top_v, bottom_v, contrast): patch rows of the upper and lower lid on the vertical
    through ``pupil``, and the contrast the threshold was set from.

    From the darkest sample next to the pupil (iris, or the lash line of a closed eye)
    outward, the first sample brighter than a threshold halfway between that darkness
    and the brightest skin within reach on that side. The threshold is per side and per
    frame, so shadows under the brow or a made-up lid do not carry the lid away."""
    up, down = _LID_REACH_UP * PX, _LID_REACH_DOWN * PX
    profile, r0 = _column_profile(channel, pupil[0], pupil[1] - up, pupil[1] + down, 3)
    profile = cv2.GaussianBlur(profile.reshape(-1, 1), (1, 0), 1.0).ravel()
    n = len(profile)
    c = int(np.clip(round(pupil[1]) - r0, 0, n - 1))
    lo = max(c - 4, 0)
    start = lo + int(np.argmin(profile[lo : c + 5]))
    iris = float(profile[start])

    def crossing(step: int) -> tuple[float, float]:
        side = profile[: start + 1] if step < 0 else profile[start:]
        contrast = float(side.max()) - iris
        if contrast < 8.0:
            return float(start), contrast
        threshold = iris + 0.5 * contrast
        i = start
        while 0 <= i + step < n and profile[i + step] <= threshold:
            i += step
        j = i + step
        if not 0 <= j < n:
            return float(i), contrast
        a, b = float(profile[i]), float(profile[j])
        frac = (threshold - a) / (b - a) if b != a else 0.0
        return i + step * float(np.clip(frac, 0.0, 1.0)), contrast

    (top, c_top), (bottom, c_bottom) = crossing(-1), crossing(1)
    return top + r0, bottom + r0, min(c_top, c_bottom)


def learn_eye(frame: Image, centre: FloatArray, axes: FaceAxes, reach: float = 0.22) -> tuple[EyeModel, FloatArray] | None:
    """Find the iris near ``centre`` (frame px) with the dark-disc detector and learn the
    eye's template and brow cross-section there. Returns (model, pupil in frame px)."""
    patch = eye_patch(frame, centre, axes)
    channel = prepare(patch)
    found = find_iris(channel, patch, None, reach)
    if found is None:
        return None
    pupil, contrast = found
    if contrast < 6.0:
        return None
    template = _cut_template(channel, pupil)
    brow = _learn_brow(channel, pupil)
    if template is None or brow is None or template.std() < 3.0:
        return None
    top, bottom, _ = measure_lids(channel, pupil)
    opening = (bottom - top) / PX
    model = EyeModel(template=template, brow_section=brow[0], brow_offset=brow[1],
                     open_ref=float(np.clip(opening, 0.07, 0.2)))
    return model, patch.frame_points(pupil)


def track_eye(frame: Image, predicted: FloatArray, axes: FaceAxes, model: EyeModel,
              closed_below: float, search: float) -> EyeResult:
    """Track one eye in ``frame`` from its predicted pupil (frame px)."""
    patch = eye_patch(frame, predicted, axes)
    channel = prepare(patch)
    h, w = channel.shape
    tx, ty = _TEMPLATE_HALF
    score_map = cv2.matchTemplate(channel, model.template, cv2.TM_CCOEFF_NORMED)
    # Score-map cell (i, j) is the template centred on patch pixel (j + tx, i + ty).
    sh, sw = score_map.shape
    ys, xs = np.mgrid[0:sh, 0:sw]
    cx, cy = patch.anchor[0] - tx, patch.anchor[1] - ty
    in_reach = (xs - cx) ** 2 + ((ys - cy) * 1.5) ** 2 <= (search * PX) ** 2
    # Pupil-coloured pixels: dark in the red channel relative to this eye's surroundings.
    r0, r1 = _eye_rows(patch, patch.anchor[1])
    region = channel[r0:r1]
    low, mid = float(region.min()), float(np.median(region))
    tags = channel[ty : ty + sh, tx : tx + sw] <= low + 0.35 * (mid - low)
    tags = cv2.dilate(tags.astype(np.uint8), None).astype(bool) & in_reach
    best = peak_2d(score_map, tags) if tags.any() else None
    if best is None:
        best = peak_2d(score_map, in_reach)
    assert best is not None
    bx, by, score = best
    found = score >= closed_below
    if found:
        pupil = np.array([bx + tx, by + ty])
        # Sub-pixel refinement on the iris itself, within a small radius of the match.
        response = dark_disc(channel)
        yy, xx = np.mgrid[0:h, 0:w]
        near = (xx - pupil[0]) ** 2 + (yy - pupil[1]) ** 2 <= (0.5 * _R) ** 2
        refined = peak_2d(response, near)
        if refined is not None:
            pupil = 0.5 * (pupil + np.array(refined[:2]))
    else:
        pupil = patch.anchor.copy()
    top, bottom, _ = measure_lids(channel, pupil)
    opening = max(bottom - top, 0.0) / PX
    # Brow: the stored cross-section slid along the vertical above the pupil.
    profile, b0 = _brow_profile(channel, pupil)
    section = model.brow_section
    brow_offset, brow_score = model.brow_offset, 0.0
    if len(profile) > len(section):
        ncc = cv2.matchTemplate(profile.reshape(1, -1), section.reshape(1, -1), cv2.TM_CCOEFF_NORMED).ravel()
        centres = np.arange(len(ncc)) + _BROW_HALF + b0  # patch row of each candidate brow centre
        offsets = (pupil[1] - centres) / PX
        allowed = np.abs(offsets - model.brow_offset) <= 0.22
        if allowed.any():
            scored = np.where(allowed, ncc, -np.inf)
            k = int(np.argmax(scored))
            brow_score = float(ncc[k])
            row = parabolic_peak(ncc, k) + _BROW_HALF + b0
            brow_offset = (pupil[1] - row) / PX
    points = patch.frame_points(np.array([
        pupil,
        [pupil[0], top],
        [pupil[0], bottom],
        [pupil[0], pupil[1] - brow_offset * PX],
    ]))
    return EyeResult(points[0], found, score, points[1], points[2], opening, points[3], brow_score, brow_offset)


def refine_model(model: EyeModel, frame: Image, result: EyeResult, axes: FaceAxes, rate: float) -> None:
    """Average this frame's eye picture into the template (used while learning)."""
    if not result.found:
        return
    patch = eye_patch(frame, result.pupil, axes)
    channel = prepare(patch)
    template = _cut_template(channel, patch.anchor)
    if template is None:
        return
    weight = max(rate, 1.0 / (model.samples + 1))
    model.template = ((1 - weight) * model.template + weight * template).astype(np.float32)
    model.samples += 1
