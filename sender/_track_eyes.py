"""Eyes and eyebrows (paper Section 2): pupils, eyelids, brows, in face-aligned patches.

* Pupils: a classifier tags pupil-coloured pixels (dark in the red channel, where every
  iris colour is dark against skin and sclera); at each tagged pixel a normalised
  correlation with the stored picture of this user's eye is evaluated; with nothing
  tagged the neighbourhood of the previous pupil is searched; if the best score is
  below a threshold the eye is closed and the previous pupil is kept. The winner is
  refined to sub-pixel precision with an iris detector (a dark disc of the iris's
  learnt size with brighter sclera beside it). A matched eye whose pupil is not nearly
  as dark as the open one's is closed too: a lash line fits the picture, it is not black.
* Eyelids: along the face's vertical through the pupil, the first sample above and below
  the pupil that is brighter than a threshold between the pupil's darkness and the lid
  skin (lash line and iris are dark, lids are skin).
* Eyebrows: above each pupil, the stored 1-D cross-section of the brow (the brightness
  profile across it) is matched along the face's vertical; the best correlation wins.
* Head motion (``FaceMotion``): before the eyes are searched, last frame's pupils move
  as the upper face moved (its brow and nose bands matched within an IPD), so a fast head
  turn does not leave the pupil searches behind on the hair or the other eye.

All of it runs in a patch cut around the predicted pupil at ``PX`` pixels per IPD,
aligned with the face, so sizes are constants (the iris radius too: ``IRIS_RADIUS``). This
file knows one eye; the tracker owns two of them.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import cast

import cv2
import numpy as np
import numpy.typing as npt

from inkface.sender._track_util import (
    FaceAxes,
    FloatArray,
    Image,
    Patch,
    cut_patch,
    parabolic_peak,
    peak_2d,
)

PX = 64.0  # patch pixels per inter-pupil distance
X_RANGE = (-0.42, 0.42)  # patch extent around the predicted pupil, IPD units
Y_RANGE = (-0.92, 0.34)
# Iris radius, IPD (an iris is ~11.7 mm across, an IPD ~63 mm: 0.093). Picking among
# several sizes by the detector's response favoured the whole dark eye area over the
# iris on the test clips, so one anatomical size is used.
IRIS_RADIUS = 0.09
_LID_REACH_UP = 0.17  # how far above the pupil the upper lid is searched, IPD
_LID_REACH_DOWN = 0.14  # how far below it the lower lid is
_BROW_RANGE = (0.1, 0.8)  # brow search, IPD above the pupil
_BROW_HALF = int(round(0.15 * PX))  # half length of the stored brow cross-section
_BROW_BAND = int(round(0.12 * PX))  # half width of the strip averaged across the brow
_GLINT = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
_LID_MIN_CONTRAST = 8.0  # lid skin this little brighter than the pupil (grey levels): no lid
_TAG_LEVEL = 0.35  # pupil-coloured: this far from the darkest toward the median red level
# A new eye's open references: lid distance (IPD) clipped to a range, the pupil's
# darkness and the iris response (grey levels) at least these; a template flatter than
# _MIN_TEMPLATE_STD grey levels is no eye.
_OPEN_REF_RANGE = (0.07, 0.13)
_MIN_DARK_REF = 16.0
_MIN_IRIS_REF = 10.0
_MIN_TEMPLATE_STD = 3.0

F32 = npt.NDArray[np.float32]


@dataclass(slots=True)
class EyeModel:
    """What the tracker has learnt about one eye (mutable: refined while tracking)."""

    template: F32  # picture of the open eye around the pupil, prepared channel
    radius: float  # iris radius, patch px
    brow_section: F32  # 1-D brightness profile across the brow, top to bottom
    brow_offset: float  # brow height above the pupil when learnt, IPD
    open_ref: float  # eyelid opening of the open eye, IPD (adapted)
    dark_ref: float  # how much darker than the lids the open pupil is, grey levels (adapted)
    iris_ref: float  # iris detector response on the open eye (adapted)
    score_ref: float = 0.9  # template correlation of the open eye (adapted)
    samples: int = 1  # frames averaged into the template
    # (score, iris response, opening) of recent frames with the pupil seen: their medians
    # are this eye's usual look, against which a blink is judged.
    history: deque[tuple[float, float, float]] = field(
        default_factory=lambda: deque(maxlen=HISTORY)
    )

    def openness(self, result: EyeResult) -> float:
        """How open the eye looks now compared with usual (about 1 when open, well under
        for a blink): template score, iris response and lid distance, each relative to
        its recent median (the score counts twice: it is the most reliable cue)."""
        if len(self.history) >= HISTORY_MIN:
            score, iris, opening = _column_medians(self.history)
        else:
            score, iris, opening = self.score_ref, self.iris_ref, self.open_ref
        return float(
            (
                SCORE_WEIGHT * result.score / max(score, 0.05)
                + result.iris / max(iris, 1.0)
                + result.opening / max(opening, 0.01)
            )
            / (SCORE_WEIGHT + 2.0)
        )


def _column_medians(rows: deque[tuple[float, float, float]]) -> tuple[float, ...]:
    """``np.median(rows, axis=0)`` of a few rows, bit for bit (the middle value, or the
    mean of the two middle ones), without numpy's overhead on a 20 x 3 array."""
    columns = [sorted(column) for column in zip(*rows, strict=True)]
    if any(value != value for column in columns for value in column):  # NaN: numpy's way
        return tuple(float(v) for v in np.median(np.asarray(rows), axis=0))
    half = len(rows) // 2
    if len(rows) % 2:
        return tuple(column[half] for column in columns)
    return tuple((column[half - 1] + column[half]) / 2 for column in columns)


@dataclass(frozen=True, slots=True)
class EyeResult:
    """One eye in one frame, frame pixels."""

    pupil: FloatArray
    found: bool  # the pupil was seen (eye open); False: pupil kept from before
    score: float  # best template correlation
    darkness: float  # pupil darkness below the lids now, relative to ``dark_ref`` (1 = as open)
    iris: float  # iris detector response at the pupil
    lid_top: FloatArray
    lid_bottom: FloatArray
    opening: float  # lid distance, IPD
    brow: FloatArray
    brow_score: float
    texture: float = 0.0  # horizontal gradient energy across the eye (``eye_texture``)


def eye_patch(frame: Image, centre: FloatArray, axes: FaceAxes) -> Patch:
    return cut_patch(frame, centre, axes, PX, X_RANGE, Y_RANGE)


def prepare(patch: Patch) -> F32:
    """Red channel with small bright specks (glints, glasses reflections) opened away."""
    red = patch.image[:, :, 2]
    return cv2.morphologyEx(red, cv2.MORPH_OPEN, _GLINT).astype(np.float32)


def _odd(value: float) -> int:
    return 2 * int(round(value)) + 1


def dark_disc(channel: F32, radius: float) -> F32:
    """Mean of a ring around each pixel minus the mean of a disc-sized box on it: peaks on
    dark round blobs of the iris's size."""
    k1, k2 = _odd(0.8 * radius), _odd(2.0 * radius)
    inner = cv2.boxFilter(channel, cv2.CV_32F, (k1, k1))
    outer = cv2.boxFilter(channel, cv2.CV_32F, (k2, k2))
    ring = (outer * (k2 * k2) - inner * (k1 * k1)) / (k2 * k2 - k1 * k1)
    return np.asarray(ring - inner, dtype=np.float32)


def iris_score(channel: F32, radius: float) -> F32:
    """Dark-disc response plus how much brighter than the disc both its sides are (the
    sclera left and right of an iris; a lash line or a brow is dark on its sides too)."""
    k = _odd(0.8 * radius)
    disc = cv2.boxFilter(channel, cv2.CV_32F, (k, k))
    side = cast(F32, cv2.boxFilter(channel, cv2.CV_32F, (max(3, k // 2) | 1, k)))
    shift = int(round(1.5 * radius))
    left = _roll_columns(side, shift)
    right = _roll_columns(side, -shift)
    return np.asarray(dark_disc(channel, radius) + np.minimum(left, right) - disc, dtype=np.float32)


def _roll_columns(image: F32, shift: int) -> F32:
    """``np.roll(image, shift, axis=1)`` by two slice copies (a quarter of its cost)."""
    shift %= image.shape[1]
    if shift == 0:
        return image.copy()
    rolled = np.empty_like(image)
    rolled[:, shift:] = image[:, :-shift]
    rolled[:, :shift] = image[:, -shift:]
    return rolled


def _median(values: F32) -> float:
    """``float(np.median(values))`` (the middle value, or the mean of the two middle
    ones), from a partition: a sixth of its cost on an eye's rows."""
    flat = values.ravel()
    half = flat.size // 2
    if flat.size % 2:
        return float(np.partition(flat, half)[half])
    part = np.partition(flat, (half - 1, half))
    return float(part[half - 1] + part[half]) / 2


def _iris_at(channel: F32, point: FloatArray, radius: float) -> float:
    """``iris_score`` at a patch point (the best within one pixel)."""
    x, y = int(round(point[0])), int(round(point[1]))
    margin = int(round(2.0 * radius)) + 2
    h, w = channel.shape
    x0, y0, x1, y1 = (
        max(x - margin, 0),
        max(y - margin, 0),
        min(x + margin + 1, w),
        min(y + margin + 1, h),
    )
    if x1 - x0 < 3 or y1 - y0 < 3:
        return 0.0
    local = iris_score(np.ascontiguousarray(channel[y0:y1, x0:x1]), radius)
    cx, cy = x - x0, y - y0
    return float(local[max(cy - 1, 0) : cy + 2, max(cx - 1, 0) : cx + 2].max())


def find_iris(
    channel: F32, patch: Patch, radius: float, reach: float
) -> tuple[FloatArray, float] | None:
    """Iris search: the iris centre (patch px) within ``reach`` IPD of the patch's anchor
    and its ``iris_score`` response (grey levels)."""
    response = iris_score(channel, radius)
    h, w = response.shape
    centre = patch.anchor
    ys, xs = _grid(h, w)
    margin = int(round(1.2 * radius))
    mask = (xs - centre[0]) ** 2 + ((ys - centre[1]) * 1.4) ** 2 <= (reach * PX) ** 2
    mask &= (xs >= margin) & (xs < w - margin) & (ys >= margin) & (ys < h - margin)
    found = peak_2d(response, mask)
    if found is None:
        return None
    x, y, value = found
    return np.array([x, y]), value


TEMPLATE_SPAN = (1.7, 1.2)
SCORE_WEIGHT = 2.0  # weight of the template score among the openness cues
HISTORY = 20  # frames of an eye's recent look that "usual" is the median of
HISTORY_MIN = 10  # fewer frames than this: "usual" is the learnt open references
HISTORY_OPENNESS = 0.65  # frames that look less open than this do not enter the history


def _template_half(radius: float) -> tuple[int, int]:
    return int(round(TEMPLATE_SPAN[0] * radius)), int(round(TEMPLATE_SPAN[1] * radius))


def _cut_template(channel: F32, centre: FloatArray, radius: float) -> F32 | None:
    tx, ty = _template_half(radius)
    x, y = int(round(centre[0])), int(round(centre[1]))
    if x - tx < 0 or y - ty < 0 or x + tx + 1 > channel.shape[1] or y + ty + 1 > channel.shape[0]:
        return None
    return channel[y - ty : y + ty + 1, x - tx : x + tx + 1].copy()


def _column_profile(
    channel: F32, x: float, top: float, bottom: float, half_width: int
) -> tuple[F32, int]:
    h, w = channel.shape
    x0 = min(max(round(x) - half_width, 0), w - 1)
    x1 = min(max(round(x) + half_width + 1, x0 + 1), w)
    r0 = min(max(math.floor(top), 0), h - 1)
    r1 = min(max(math.ceil(bottom) + 1, r0 + 1), h)
    return np.asarray(channel[r0:r1, x0:x1].mean(axis=1), dtype=np.float32), r0


def _brow_profile(channel: F32, pupil: FloatArray) -> tuple[F32, int]:
    top = pupil[1] - _BROW_RANGE[1] * PX - _BROW_HALF
    bottom = pupil[1] - _BROW_RANGE[0] * PX + _BROW_HALF
    return _column_profile(channel, pupil[0], top, bottom, _BROW_BAND)


def _learn_brow(channel: F32, pupil: FloatArray) -> tuple[F32, float] | None:
    """The brow's cross-section: the darkest band 0.14-0.62 IPD above the pupil."""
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


def measure_lids(
    channel: F32, pupil: FloatArray, dark_ref: float | None = None
) -> tuple[float, float, float]:
    """(top_v, bottom_v, depth): patch rows of the upper and lower lid on the vertical
    through ``pupil``, and how much darker than the lids the darkest sample at the pupil
    is (grey levels; small for a closed eye, whose lash line is not as dark as a pupil).

    From that darkest sample outward, the first sample brighter than the threshold: per
    side, halfway between the darkest sample and the brightest lid skin within reach, and
    no higher than halfway between the skin and the open eye's pupil (``dark_ref``), so a
    closed eye's lash line does not count as an opening. Per side and per frame, so
    shadows under the brow or a made-up lid do not carry the lid away."""
    up, down = _LID_REACH_UP * PX, _LID_REACH_DOWN * PX
    profile, r0 = _column_profile(channel, pupil[0], pupil[1] - up, pupil[1] + down, 3)
    profile = cast(F32, cv2.GaussianBlur(profile.reshape(-1, 1), (1, 0), 1.0).ravel())
    n = len(profile)
    c = min(max(round(pupil[1]) - r0, 0), n - 1)
    lo = max(c - 4, 0)
    start = lo + int(np.argmin(profile[lo : c + 5]))
    iris = float(profile[start])
    skin_up, skin_down = float(profile[: start + 1].max()), float(profile[start:].max())
    depth = 0.5 * (skin_up + skin_down) - iris

    def crossing(step: int, skin: float) -> float:
        contrast = skin - iris
        if contrast < _LID_MIN_CONTRAST:
            return float(start)
        threshold = iris + 0.5 * contrast
        if dark_ref is not None:
            threshold = min(threshold, skin - 0.5 * dark_ref)
        if iris > threshold:
            return float(start)
        i = start
        while 0 <= i + step < n and profile[i + step] <= threshold:
            i += step
        j = i + step
        if not 0 <= j < n:
            return float(i)
        a, b = float(profile[i]), float(profile[j])
        frac = (threshold - a) / (b - a) if b != a else 0.0
        return i + step * float(np.clip(frac, 0.0, 1.0))

    return crossing(-1, skin_up) + r0, crossing(1, skin_down) + r0, depth


_TEXTURE_HALF = (int(round(0.2 * PX)), int(round(0.12 * PX)))  # eye window, patch px


def eye_texture(channel: F32, pupil: FloatArray) -> float:
    """Mean absolute horizontal brightness step in a window across the eye at ``pupil``
    (patch px), grey levels: an open eye has the iris's and the sclera's vertical edges,
    a shut one mostly the horizontal lash line (whose steps are vertical)."""
    hw, hh = _TEXTURE_HALF
    x, y = int(round(pupil[0])), int(round(pupil[1]))
    window = channel[max(y - hh, 0) : y + hh + 1, max(x - hw, 0) : x + hw + 1]
    if window.shape[0] < 1 or window.shape[1] < 2:
        return 0.0
    return float(np.abs(np.diff(window, axis=1)).mean())


def learn_eye(
    frame: Image, centre: FloatArray, axes: FaceAxes, *, search: float, min_contrast: float
) -> tuple[EyeModel, FloatArray] | None:
    """Find the iris within ``search`` IPD of ``centre`` (frame px), with an
    ``iris_score`` response of at least ``min_contrast`` grey levels, and learn the eye's
    template and brow cross-section there. Returns (model, pupil in frame px)."""
    patch = eye_patch(frame, centre, axes)
    channel = prepare(patch)
    radius = IRIS_RADIUS * PX
    found = find_iris(channel, patch, radius, search)
    if found is None:
        return None
    pupil, contrast = found
    if contrast < min_contrast:
        return None
    template = _cut_template(channel, pupil, radius)
    brow = _learn_brow(channel, pupil)
    if template is None or brow is None or template.std() < _MIN_TEMPLATE_STD:
        return None
    top, bottom, depth = measure_lids(channel, pupil)
    opening = (bottom - top) / PX
    model = EyeModel(
        template=template,
        radius=radius,
        brow_section=brow[0],
        brow_offset=brow[1],
        open_ref=float(np.clip(opening, *_OPEN_REF_RANGE)),
        dark_ref=max(depth, _MIN_DARK_REF),
        iris_ref=max(contrast, _MIN_IRIS_REF),
    )
    return model, patch.frame_points(pupil)


def _grid(h: int, w: int) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """Row and column indices of an h x w array, (h, 1) and (1, w) to broadcast: the
    numbers of ``np.mgrid[0:h, 0:w]`` without its cost (tens of microseconds)."""
    return np.arange(h)[:, None], np.arange(w)[None, :]


def _match(channel: F32, patch: Patch, model: EyeModel, search: float) -> tuple[FloatArray, float]:
    """Template correlation at the pupil-coloured (tagged) pixels near the prediction, or
    anywhere near it when nothing is tagged: (best pupil, patch px; its score)."""
    tx, ty = _template_half(model.radius)
    score_map = cast(F32, cv2.matchTemplate(channel, model.template, cv2.TM_CCOEFF_NORMED))
    # Score-map cell (i, j) is the template centred on patch pixel (j + tx, i + ty).
    sh, sw = score_map.shape
    ys, xs = _grid(sh, sw)
    cx, cy = patch.anchor[0] - tx, patch.anchor[1] - ty
    in_reach = (xs - cx) ** 2 + ((ys - cy) * 1.5) ** 2 <= (search * PX) ** 2
    # Pupil-coloured pixels: dark in the red channel relative to this eye's surroundings.
    rows = channel[int(max(patch.anchor[1] - 0.3 * PX, 0)) : int(patch.anchor[1] + 0.3 * PX)]
    low, mid = float(rows.min()), _median(rows)
    tags = channel[ty : ty + sh, tx : tx + sw] <= low + _TAG_LEVEL * (mid - low)
    tags = cv2.dilate(tags.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & in_reach
    best = peak_2d(score_map, tags) if tags.any() else None
    if best is None:
        best = peak_2d(score_map, in_reach)
    assert best is not None
    return np.array([best[0] + tx, best[1] + ty]), best[2]


def track_eye(
    frame: Image,
    predicted: FloatArray,
    axes: FaceAxes,
    model: EyeModel,
    *,
    closed_below: float,
    search: float,
    closed_darkness: float,
    fallback_search: float,
    fallback_min_iris: float,
    brow_search: float,
) -> EyeResult:
    """Track one eye in ``frame`` from its predicted pupil (frame px). The thresholds are
    the ``TrackerConfig`` fields ``closed_below``, ``eye_search``, ``closed_darkness``,
    ``iris_fallback_search``, ``iris_fallback_min`` and ``brow_search``."""
    patch = eye_patch(frame, predicted, axes)
    channel = prepare(patch)
    h, w = channel.shape
    pupil, score = _match(channel, patch, model, search)
    matched = score >= closed_below
    if not matched:
        # The stored picture does not fit (eyes opened wide, looking far up, a new
        # light): fall back on the iris detector near the prediction.
        iris = find_iris(channel, patch, model.radius, fallback_search)
        if iris is not None and iris[1] >= fallback_min_iris * model.iris_ref:
            matched, pupil = True, iris[0]
    if matched:
        # Sub-pixel refinement on the iris itself, within a small radius of the match.
        yy, xx = _grid(h, w)
        near = (xx - pupil[0]) ** 2 + (yy - pupil[1]) ** 2 <= (0.5 * model.radius) ** 2
        refined = peak_2d(dark_disc(channel, model.radius), near)
        if refined is not None:
            pupil = 0.5 * (pupil + np.array(refined[:2]))
    else:
        pupil = patch.anchor.copy()
    iris_now = _iris_at(channel, pupil, model.radius)
    top, bottom, depth = measure_lids(channel, pupil, model.dark_ref)
    darkness = depth / max(model.dark_ref, 1.0)
    found = matched and darkness >= closed_darkness
    if matched and not found:
        # A closed eye: the template still likes the lash line, but no pupil is there.
        # Keep the previous pupil (the paper's rule) and measure the lids there.
        pupil = patch.anchor.copy()
        top, bottom, depth = measure_lids(channel, pupil, model.dark_ref)
    opening = max(bottom - top, 0.0) / PX
    # Brow: the stored cross-section slid along the vertical above the pupil.
    profile, b0 = _brow_profile(channel, pupil)
    section = model.brow_section
    brow_offset, brow_score = model.brow_offset, 0.0
    if len(profile) > len(section):
        ncc = cast(
            F32,
            cv2.matchTemplate(
                profile.reshape(1, -1), section.reshape(1, -1), cv2.TM_CCOEFF_NORMED
            ).ravel(),
        )
        centres = np.arange(len(ncc)) + _BROW_HALF + b0  # patch row of each candidate brow centre
        offsets = (pupil[1] - centres) / PX
        allowed = np.abs(offsets - model.brow_offset) <= brow_search
        if allowed.any():
            k = int(np.argmax(np.where(allowed, ncc, -np.inf)))
            brow_score = float(ncc[k])
            row = parabolic_peak(ncc, k) + _BROW_HALF + b0
            brow_offset = (pupil[1] - row) / PX
    points = patch.frame_points(
        np.array(
            [
                pupil,
                [pupil[0], top],
                [pupil[0], bottom],
                [pupil[0], pupil[1] - brow_offset * PX],
            ]
        )
    )
    return EyeResult(
        points[0],
        found,
        score,
        darkness,
        iris_now,
        points[1],
        points[2],
        opening,
        points[3],
        brow_score,
        eye_texture(channel, pupil),
    )


def reacquire_eye(
    frame: Image,
    expected: FloatArray,
    axes: FaceAxes,
    model: EyeModel,
    *,
    search: float,
    min_iris: float,
) -> FloatArray | None:
    """Look for a lost pupil with the iris detector within ``search`` IPD of where it
    should be (frame px); the pupil (frame px) if an iris at least ``min_iris`` times as
    clear as this eye's open iris is there."""
    patch = eye_patch(frame, expected, axes)
    channel = prepare(patch)
    found = find_iris(channel, patch, model.radius, search)
    if found is None or found[1] < min_iris * model.iris_ref:
        return None
    return patch.frame_points(found[0])


def adapt_model(
    model: EyeModel,
    result: EyeResult,
    rate: float,
    *,
    min_darkness: float,
    min_opening: float,
    min_score: float,
) -> None:
    """Follow slow changes of the open eye (lighting, camera distance) at ``rate``: the
    open lid distance, the pupil's darkness and the usual match scores, from frames where
    the eye is clearly open (darkness, lid distance and match score above these fractions
    of the open references)."""
    if (
        result.found
        and result.darkness > min_darkness
        and result.opening > min_opening * model.open_ref
        and result.score > min_score * model.score_ref
    ):
        model.open_ref += rate * (result.opening - model.open_ref)
        model.dark_ref += rate * (result.darkness * model.dark_ref - model.dark_ref)
        model.score_ref += rate * (result.score - model.score_ref)
        model.iris_ref += rate * (result.iris - model.iris_ref)
    if looks_open(model, result):
        # A glance aside changes the eye's look for a while and becomes usual; a blink
        # is too short, and a long closure too unlike the open eye, to do that.
        model.history.append((result.score, result.iris, result.opening))


def looks_open(model: EyeModel, result: EyeResult) -> bool:
    """The pupil was seen and the eye looks about as open as usual (``EyeModel.openness``
    at least ``HISTORY_OPENNESS``): a frame of the eye's open look."""
    return result.found and model.openness(result) >= HISTORY_OPENNESS


def refine_model(model: EyeModel, frame: Image, result: EyeResult, axes: FaceAxes) -> None:
    """Average this frame's eye picture into the template (used while learning): the
    template becomes the plain mean of the pictures so far."""
    if not result.found:
        return
    patch = eye_patch(frame, result.pupil, axes)
    channel = prepare(patch)
    template = _cut_template(channel, patch.anchor, model.radius)
    if template is None or template.shape != model.template.shape:
        return
    weight = 1.0 / (model.samples + 1)
    model.template = ((1 - weight) * model.template + weight * template).astype(np.float32)
    model.samples += 1


# -- how the face moved since the last frame -------------------------------------------------

MOTION_PX = 12.0  # pixels per IPD of the upper-face pictures compared between frames
MOTION_X = (-1.0, 1.0)  # the upper face, IPD from the pupils' midpoint: ...
MOTION_Y = (-0.7, 0.6)
MOTION_BAND = 0.5  # ... its top (brows, forehead) and bottom (nose, cheekbones) bands, IPD
MOTION_REACH = 1.0  # farthest the face is looked for from where it was, IPD


@dataclass(slots=True)
class FaceMotion:
    """How far the face moved since the last frame: last frame's picture of the upper
    face is looked for (normalised correlation) within ``MOTION_REACH`` IPD in this
    frame. Only its top band (brows, forehead, glasses' top rim) and bottom band (nose,
    cheekbones) are compared, not the eyes between them, whose look changes in a blink
    while the face stays. A fast head turn or a laugh's shake moves the eyes farther in
    one frame than a pupil is searched (``eye_search``); moving the search with the face
    keeps it on its eye. A smaller shift than ``min_shift`` IPD is left to the pupil
    search, so a still face is tracked as without it."""

    min_score: float = 0.5  # a worse best match (mean of both bands): no motion is predicted
    min_shift: float = 0.1  # IPD
    _last: tuple[F32, F32] | None = None  # (top band, bottom band)
    _last_centre: FloatArray | None = None  # frame px where ``_last`` was cut

    def follow(
        self, frame: Image, pupil_right: FloatArray, pupil_left: FloatArray, axes: FaceAxes
    ) -> FloatArray:
        """The shift (frame px) of the face since the last call, zero when unknown or
        small; this frame's picture, at the pupils moved by it, is kept for the next call.
        ``axes``: the face's orientation and size (its origin is not used)."""
        centre = (pupil_right + pupil_left) / 2.0
        shift = np.zeros(2)
        if self._last is not None and self._last_centre is not None:
            moved = self._moved(frame, centre, axes, self._last)
            if moved is not None:
                offset = (
                    centre
                    - self._last_centre
                    + axes.scale * (moved[0] * axes.across + moved[1] * axes.down)
                )
                if float(np.hypot(*offset)) >= self.min_shift * axes.scale:
                    shift = offset
        self._last_centre = centre + shift
        picture = _grey_patch(frame, self._last_centre, axes, MOTION_X, MOTION_Y)
        band = int(round(MOTION_BAND * MOTION_PX))
        self._last = (picture[:band], picture[-band:])
        return np.asarray(shift, dtype=np.float64)

    def _moved(
        self, frame: Image, centre: FloatArray, axes: FaceAxes, bands: tuple[F32, F32]
    ) -> FloatArray | None:
        """Where last frame's picture is in this frame, IPD in the face's frame from
        ``centre``; None without a clear match."""
        reach = MOTION_REACH
        wide = _grey_patch(
            frame,
            centre,
            axes,
            (MOTION_X[0] - reach, MOTION_X[1] + reach),
            (MOTION_Y[0] - reach, MOTION_Y[1] + reach),
        )
        top, bottom = bands
        below = int(round((MOTION_Y[1] - MOTION_Y[0]) * MOTION_PX)) + 1 - len(bottom)
        rows = wide.shape[0] - below - len(bottom) + 1  # template placements, vertically
        scores_top = cv2.matchTemplate(wide, top, cv2.TM_CCOEFF_NORMED)
        scores_bottom = cv2.matchTemplate(wide, bottom, cv2.TM_CCOEFF_NORMED)
        scores = cast(F32, 0.5 * (scores_top[:rows] + scores_bottom[below : below + rows]))
        found = peak_2d(scores)
        if found is None or found[2] < self.min_score:
            return None
        return np.asarray(np.array([found[0], found[1]]) / MOTION_PX - reach, dtype=np.float64)


def _grey_patch(
    frame: Image,
    centre: FloatArray,
    axes: FaceAxes,
    x_range: tuple[float, float],
    y_range: tuple[float, float],
) -> F32:
    """The face-frame rectangle around ``centre`` in grey, ``MOTION_PX`` pixels per IPD."""
    patch = cut_patch(frame, centre, axes, MOTION_PX, x_range, y_range)
    return cv2.cvtColor(patch.image, cv2.COLOR_BGR2GRAY).astype(np.float32)
