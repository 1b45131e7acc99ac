"""The mouth (paper Section 2): lip-colour classifier, morphology, the largest 4-connected
blob, and a many-sided polygon by radial spanning from the blob's centre.

The lip classifier is Fisher's linear discriminant between this face's own lip and skin
colours (Gaussians over CIE Lab + pseudo-hue, learnt at initialisation), with a
threshold found by Otsu's method inside the region where the lips can be (around last
frame's blob), so it follows lighting changes and needs no fixed colour threshold. At
initialisation the lips are found from the mouth's most reliable cue, the dark line
between the lips (or the dark inside of an open mouth): the lip colour is sampled just
above and below it, the skin colour beside the mouth and on the chin.

The blob's holes (teeth, the inside of an open mouth) are filled, and a separated lower
lip of a wide-open mouth is joined to the upper one, before the polygon is spanned.
Mouth corners are the blob's extremes along the face's horizontal, placed to the
sub-pixel where the lip score crosses the threshold, or followed along the line between
the lips to where it fades; the lip mid points are where the face's vertical through the
corners' midpoint leaves the blob.

Two guards keep the blob on the lips for any skin and lip colour (issue 16): a pixel whose
chroma alone (a*, b*, pseudo-hue) says skin is not lip, however dark it is (shading: the
fold beside a corner, the shadow under the lower lip, which the lightness term of the
discriminant would take for lip on a face whose lips are darker than its skin); and the
search always covers the usual mouth's width around the expected centre, so a mouth whose
colour faded over a part of it for a frame is whole again the next.

The lower lip follows the jaw (a laugh drops it 0.3 IPD in a frame: the search reaches
that far below last frame's blob) but not onto the chin, whose stubble, fold shadow or
redness can look like lip (the chin guard, ``_guard_chin``): only a lower lip under the
open mouth's inside (teeth, tongue, the dark inside; not skin) may drop beyond the
ordinary search, and a closed mouth's blob ends a lower lip's thickness below the line
between the lips, except where what lies below is as dark as only a mouth's inside is.

Everything runs in a face-aligned patch at ``PX`` pixels per IPD below the pupils. This
file knows the mouth and the skin; it knows nothing about eyes.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import cast

import cv2
import numpy as np
import numpy.typing as npt

from inkface.sender._track_colour import (
    Gaussian,
    LinearClassifier,
    lip_features,
    otsu_threshold,
    to_ycrcb,
)
from inkface.sender._track_util import (
    FaceAxes,
    FloatArray,
    Image,
    Patch,
    cut_patch,
)

PX = 48.0  # patch pixels per IPD
X_RANGE = (-0.95, 0.95)  # face frame, IPD units from the pupil midpoint
Y_RANGE = (0.6, 2.15)
RAYS = 48
_OPEN = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
_CLOSE = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
_JOIN = cv2.getStructuringElement(cv2.MORPH_RECT, (3, 11))
_RING = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))
_PRIOR_GROW = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (11, 11))
# Lets the lower lip drop with the jaw (a laugh opens the mouth 0.3 IPD in a frame): the
# search also reaches this far below last frame's blob (anchored at the bottom row, so the
# dilation reaches down), twice. What is found there only is kept when the chin guard
# (``_guard_chin``) passes.
_PRIOR_DROP = np.ones((9, 1), np.uint8)
# Skin beside the mouth and on the chin, face frame (x0, x1, y0, y1).
_PERIORAL = ((-0.85, -0.6, 0.9, 1.4), (0.6, 0.85, 0.9, 1.4), (-0.25, 0.25, 1.5, 1.7))
# Where the line between the lips of a resting mouth is looked for at initialisation.
_JUNCTION_ZONE = (-0.2, 0.2, 0.85, 1.5)
# Skin on the cheeks, for "is the face still there" (face frame, IPD).
_CHEEKS = ((-0.62, -0.3, 0.35, 0.75), (0.3, 0.62, 0.35, 0.75))
_MIN_BLOB = 0.004  # IPD^2
# Lip and skin colours closer than this (pooled standard deviations) are no model at all;
# a grey picture still has the lips' darkness (about 0.8 on a grey photograph).
_MIN_SEPARATION = 0.5
_TOP_MARGIN = 0.1  # how far above its resting place the upper lip may rise, IPD
_LIP_GAP = 0.08  # a blob top this far below its hull's, IPD: the upper lip is missing there
_LINE_FADE = 0.5  # the line between the lips ends where it is this much shallower than mid-mouth
_LINE_REACH = 0.1  # how far beyond the lip colour a corner may be followed, IPD
# A lip blob is a mouth only this wide (corner x distance), high and large, IPD (IPD^2).
_BLOB_WIDTH = (0.2, 1.3)
_BLOB_MAX_HEIGHT = 1.0
_BLOB_MAX_AREA = 0.6
_USUAL_AREA_AFTER = 10  # frames of blob areas before their median is the usual area
# Chroma (a*, b*, pseudo-hue) separates lips from skin by at least this many pooled
# standard deviations before it may veto lip pixels (a grey picture has no chroma at all).
_MIN_CHROMA_SEPARATION = 1.5
_VETO_FRACTION = 0.25  # of the way from the skin's chroma to the lips': less is skin
_USUAL_MARGIN = 0.1  # IPD beyond the usual half width that the search always covers
_USUAL_HALF_HEIGHT = 0.12  # IPD above and below the expected centre, ditto
_CENTRE_RATE = 0.3  # per-frame rate at which the expected mouth centre follows the blob
# The chin guard: a lower lip below the ordinary search must lie under the open mouth's
# inside (teeth, tongue, the dark inside: not skin), and be no thicker than a lip.
_LOWER_LIP_MAX = 0.3  # IPD, a lower lip's greatest thickness (full lips, turned out when open)
_GUARD_HALF_SPAN = 0.1  # IPD either side of the mouth's middle where the guard looks
_GUARD_STEP = 3  # patch columns between the columns it looks at
_SKIN_DISTANCE2 = 16.0  # squared Mahalanobis distance (4 features) within which a pixel is skin
_INSIDE_DARKNESS = 4.0  # skin lightness standard deviations darker: the mouth's inside
_DARKER_THAN_LIPS = 2.5  # lip lightness standard deviations darker: the mouth's inside
_LINE_SMOOTHING = 0.2  # IPD of columns over which the line between the lips is smoothed
_INSIDE_REACH = 0.3  # IPD above the lower lip where an open mouth's dark inside is looked for
_MIN_OPENING = 0.05  # IPD: the least opening of a mouth whose lower lip dropped that far


@dataclass(slots=True)
class MouthModel:
    """What the tracker has learnt about the lips (mutable: adapted while tracking)."""

    lip: Gaussian  # Lab + pseudo-hue
    skin: Gaussian  # the skin around the lips, same features
    classifier: LinearClassifier
    centre: FloatArray  # last mouth centre, face frame (IPD units)
    blob: npt.NDArray[np.uint8] | None  # last frame's filled lip blob (patch pixels)
    top: float  # highest the upper lip may go, face frame y (IPD): the nose is above
    veto: ChromaVeto | None = None  # shading guard, refreshed with ``classifier``
    areas: deque[float] = field(default_factory=lambda: deque(maxlen=60))  # recent blob areas
    widths: deque[float] = field(default_factory=lambda: deque(maxlen=60))  # corner distances, IPD


@dataclass(frozen=True, slots=True)
class MouthResult:
    """The mouth in one frame, frame pixels."""

    corner_left: FloatArray  # subject's left (viewer's right)
    corner_right: FloatArray
    lip_upper: FloatArray
    lip_lower: FloatArray
    polygon: FloatArray  # (RAYS, 2)
    centre: FloatArray  # polygon centre, face frame (IPD)
    area: float  # blob area, IPD^2
    width: float  # corner distance, IPD


def mouth_patch(frame: Image, axes: FaceAxes) -> Patch:
    return cut_patch(frame, axes.origin, axes, PX, X_RANGE, Y_RANGE)


def _zone(patch: Patch, x0: float, x1: float, y0: float, y1: float) -> tuple[slice, slice]:
    """Patch rows/columns of a face-frame rectangle (IPD from the pupil midpoint)."""
    c0 = int(round(patch.anchor[0] + x0 * PX))
    c1 = int(round(patch.anchor[0] + x1 * PX))
    r0 = int(round(patch.anchor[1] + y0 * PX))
    r1 = int(round(patch.anchor[1] + y1 * PX))
    h, w = patch.image.shape[:2]
    return slice(max(r0, 0), min(max(r1, 0), h)), slice(max(c0, 0), min(max(c1, 0), w))


def _chroma(model: Gaussian) -> Gaussian:
    """The marginal over a*, b* and the pseudo-hue: the channels that shading leaves alone."""
    return Gaussian(model.mean[1:], model.cov[1:, 1:])


@dataclass(frozen=True, slots=True)
class ChromaVeto:
    """Lip and skin told apart by chroma alone (a*, b*, pseudo-hue; the lightness weight is
    0): a pixel scoring below ``cut`` is skin whatever its lightness."""

    classifier: LinearClassifier
    cut: float

    @staticmethod
    def between(lip: Gaussian, skin: Gaussian) -> ChromaVeto | None:
        """None where chroma does not separate lips from skin (a grey picture)."""
        lip_chroma, skin_chroma = _chroma(lip), _chroma(skin)
        c = LinearClassifier.between(lip_chroma, skin_chroma)
        if c.separation < _MIN_CHROMA_SEPARATION:
            return None
        low = skin_chroma.project(c.w)[0] + c.bias
        high = lip_chroma.project(c.w)[0] + c.bias
        return ChromaVeto(
            LinearClassifier(np.r_[0.0, c.w], c.bias, c.separation),
            low + _VETO_FRACTION * (high - low),
        )

    def skin(self, features: npt.NDArray[np.float32]) -> npt.NDArray[np.bool_]:
        """(h, w, 4) feature image -> (h, w) bool."""
        vetoed: npt.NDArray[np.bool_] = self.classifier.score(features) < self.cut
        return vetoed


# -- skin: is the face still there? ------------------------------------------------------


def learn_skin(frame: Image, axes: FaceAxes) -> Gaussian | None:
    """Skin colour (YCrCb) of both cheeks, between the eyes and the mouth corners."""
    patch = cut_patch(frame, axes.origin, axes, 24.0, (-0.7, 0.7), (0.3, 0.8))
    ycc = to_ycrcb(patch.image)
    samples = []
    for x0, x1, y0, y1 in _CHEEKS:
        rows = slice(int((y0 - 0.3) * 24), int((y1 - 0.3) * 24))
        cols = slice(int((x0 + 0.7) * 24), int((x1 + 0.7) * 24))
        samples.append(ycc[rows, cols].reshape(-1, 3))
    return Gaussian.fit(np.concatenate(samples))


def skin_fraction(frame: Image, axes: FaceAxes, skin: Gaussian, sigma: float) -> float:
    """Fraction of skin-coloured pixels (chroma within ``sigma`` standard deviations) on
    the cheeks and nose."""
    patch = cut_patch(frame, axes.origin, axes, 16.0, (-0.55, 0.55), (0.25, 0.8))
    d2 = skin.chroma_distance2(to_ycrcb(patch.image))
    return float((d2 <= sigma * sigma).mean())


# -- the blob ----------------------------------------------------------------------------


def _prior(model: MouthModel) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.uint8]]:
    """Where the lips can be in this frame: around last frame's blob, and that region with
    the lower lip's drop below it."""
    assert model.blob is not None
    grown = cast(npt.NDArray[np.uint8], cv2.dilate(model.blob, _PRIOR_GROW))
    bottom_anchor = (0, _PRIOR_DROP.shape[0] - 1)
    dropped = cv2.dilate(grown, _PRIOR_DROP, anchor=bottom_anchor, iterations=2)
    region: npt.NDArray[np.uint8] = np.maximum(grown, dropped)
    top = int(round((model.top - Y_RANGE[0]) * PX))
    grown[: max(top, 0)] = 0
    region[: max(top, 0)] = 0
    return grown, region


def _usual_mouth(model: MouthModel, shape: tuple[int, ...]) -> npt.NDArray[np.uint8] | None:
    """An ellipse of the usual mouth's width around the expected centre, below the nose
    (patch pixels; None until the usual width is known), which the search always covers.

    A mouth does not shrink to a part of itself from one frame to the next, but its colour
    can fade over a part of it for a frame (motion blur, a highlight): with the search
    grown only from last frame's blob, a partial blob stays partial (d12: a third of the
    mouth for 7 frames)."""
    if len(model.widths) < _USUAL_AREA_AFTER:
        return None
    half = 0.5 * float(np.median(model.widths)) + _USUAL_MARGIN
    centre = (int(round(patch_x(model.centre[0]))), int(round(patch_y(model.centre[1]))))
    axes = (int(round(half * PX)), int(round(_USUAL_HALF_HEIGHT * PX)))
    usual = np.zeros(shape, np.uint8)
    cv2.ellipse(usual, centre, axes, 0.0, 0.0, 360.0, 1, thickness=cv2.FILLED)
    return usual


def _with_usual(
    model: MouthModel, region: npt.NDArray[np.uint8], usual: npt.NDArray[np.uint8] | None
) -> npt.NDArray[np.uint8]:
    """``region`` plus ``usual`` (``_usual_mouth``), nothing above the highest lip."""
    if usual is None:
        return region
    widened = np.maximum(region, usual)
    top = int(round((model.top - Y_RANGE[0]) * PX))
    widened[: max(top, 0)] = 0
    return widened


def patch_x(x: float) -> float:
    """Patch column of face-frame x (IPD)."""
    return (x - X_RANGE[0]) * PX


def patch_y(y: float) -> float:
    """Patch row of face-frame y (IPD)."""
    return (y - Y_RANGE[0]) * PX


@dataclass(frozen=True, slots=True)
class _Lips:
    """One frame's lip segmentation (patch pixels)."""

    mask: npt.NDArray[np.uint8]  # lip pixels, opened and closed
    excess: npt.NDArray[np.float32]  # discriminant score minus the threshold


def _segment(
    model: MouthModel,
    features: npt.NDArray[np.float32],
    region: npt.NDArray[np.uint8],
    allowed: npt.NDArray[np.uint8] | None = None,
) -> _Lips:
    """Lip pixels: discriminant score above an Otsu threshold found inside ``region``
    (kept between the two classes' means), inside ``allowed`` (default ``region``) and
    not vetoed by their chroma; then opened and closed."""
    score = cast(
        npt.NDArray[np.float32], cv2.GaussianBlur(model.classifier.score(features), (3, 3), 0)
    )
    inside = score[region > 0]
    mean_lip, _ = model.lip.project(model.classifier.w)
    mean_skin, _ = model.skin.project(model.classifier.w)
    low = mean_skin + model.classifier.bias
    high = mean_lip + model.classifier.bias
    threshold = otsu_threshold(inside) if inside.size > 30 else 0.0
    threshold = float(np.clip(threshold, low + 0.25 * (high - low), low + 0.75 * (high - low)))
    keep = (score > threshold) & ((region if allowed is None else allowed) > 0)
    if model.veto is not None:  # shading: chroma alone says skin
        keep &= ~model.veto.skin(features)
    lips = keep.astype(np.uint8)
    mask = cast(npt.NDArray[np.uint8], cv2.morphologyEx(lips, cv2.MORPH_OPEN, _OPEN))
    mask = cast(npt.NDArray[np.uint8], cv2.morphologyEx(mask, cv2.MORPH_CLOSE, _CLOSE))
    return _Lips(mask, score - np.float32(threshold))


def _select_blob(
    mask: npt.NDArray[np.uint8], patch: Patch, expected: FloatArray
) -> npt.NDArray[np.uint8] | None:
    """The largest 4-connected blob near where the mouth is expected, plus a second lip
    below or above it (a wide-open mouth splits into two), holes filled."""
    count, labels, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=4)
    if count <= 1:
        return None
    local = (centroids[1:] - patch.anchor) / PX  # face frame, IPD
    area = stats[1:, cv2.CC_STAT_AREA].astype(np.float64) / (PX * PX)
    distance = np.hypot((local[:, 0] - expected[0]) / 0.45, (local[:, 1] - expected[1]) / 0.4)
    plausible = (distance < 1.0) & (area > _MIN_BLOB)
    if not plausible.any():
        return None
    weight = np.where(plausible, area / (1.0 + distance * distance), -1.0)
    main = int(np.argmax(weight))
    keep = [main + 1]
    x0, w = stats[main + 1, cv2.CC_STAT_LEFT], stats[main + 1, cv2.CC_STAT_WIDTH]
    for k in range(len(area)):
        if k == main or not plausible[k] or area[k] < 0.15 * area[main]:
            continue
        if x0 <= centroids[k + 1, 0] <= x0 + w and abs(local[k, 1] - local[main, 1]) < 0.7:
            keep.append(k + 1)
    chosen = np.zeros(count, np.uint8)
    chosen[keep] = 1
    blob = chosen[cast(npt.NDArray[np.int32], labels)]
    # Bridge the teeth or the dark inside of an open mouth between the two lips.
    iterations = 3 if len(keep) > 1 else 1
    blob = cast(
        npt.NDArray[np.uint8], cv2.morphologyEx(blob, cv2.MORPH_CLOSE, _JOIN, iterations=iterations)
    )
    return _largest_filled(blob)


def _largest_filled(mask: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8] | None:
    """The mask's largest outer contour, filled (holes closed); None if it is empty."""
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    filled = np.zeros_like(mask)
    cv2.drawContours(filled, [max(contours, key=cv2.contourArea)], -1, 1, thickness=cv2.FILLED)
    return filled


# -- the polygon ---------------------------------------------------------------------------


def _ray_exit(
    mask: npt.NDArray[np.uint8], start: FloatArray, directions: FloatArray, reach: float
) -> FloatArray:
    """For each direction, the farthest mask pixel along the ray from ``start`` (patch px)."""
    steps, along_x, along_y = _ray_steps(directions, reach)
    h, w = mask.shape
    x = start[0] + along_x
    y = start[1] + along_y
    inside = (x >= 0) & (x <= w - 1) & (y >= 0) & (y <= h - 1)
    columns = np.rint(x[inside]).astype(np.intp)
    rows = np.rint(y[inside]).astype(np.intp)
    inside[inside] = mask.ravel()[rows * w + columns] > 0
    last = np.where(inside.any(axis=1), inside.shape[1] - 1 - np.argmax(inside[:, ::-1], axis=1), 0)
    return np.asarray(start[None, :] + steps[last][:, None] * directions)


_RAY_STEPS: dict[tuple[bytes, float], tuple[FloatArray, FloatArray, FloatArray]] = {}


def _ray_steps(directions: FloatArray, reach: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The unit steps along rays in ``directions`` up to ``reach`` and their (x, y)
    offsets, (rays, steps) each: the same for every frame, so made once."""
    key = (directions.tobytes(), reach)
    if key not in _RAY_STEPS:
        steps = np.arange(0.0, reach, 1.0)
        offsets = steps[None, :, None] * directions[:, None, :]
        _RAY_STEPS[key] = (
            steps,
            np.ascontiguousarray(offsets[..., 0]),
            np.ascontiguousarray(offsets[..., 1]),
        )
    return _RAY_STEPS[key]


_ANGLES = np.linspace(0.0, 2.0 * np.pi, RAYS, endpoint=False)
_DIRECTIONS = np.stack([np.cos(_ANGLES), np.sin(_ANGLES)], axis=1)
_VERTICAL = np.array([[0.0, -1.0], [0.0, 1.0]])


@dataclass(frozen=True, slots=True)
class _Shape:
    left: FloatArray
    right: FloatArray
    upper: FloatArray
    lower: FloatArray
    polygon: FloatArray
    centre: FloatArray
    area: float


def _valley_depth(light: npt.NDArray[np.float32], x: int, y: int, half: int = 3) -> float:
    """How much darker pixel (x, y) is than the pixels ``half`` rows above and below."""
    h = light.shape[0]
    if not half <= y < h - half:
        return 0.0
    return float(light[y, x] - 0.5 * (light[y - half, x] + light[y + half, x]))


def _extend_corner(
    light: npt.NDArray[np.float32], corner: FloatArray, outward: int, reference: float
) -> FloatArray | None:
    """Follow the dark line between the lips outward from a blob corner to where it
    fades: the lip colour thins out before the lips meet, the line does not. The end is
    placed between the last column deep enough and the first too shallow, where the
    depth crosses the limit; None when the line does not go beyond ``corner``."""
    h, w = light.shape
    x, y = int(round(corner[0])), int(round(corner[1]))
    best: FloatArray | None = None
    limit = -max(2.5, _LINE_FADE * abs(reference))
    last = limit
    for step in range(1, int(_LINE_REACH * PX) + 1):
        xi = x + outward * step
        if not 0 <= xi < w:
            break
        depth, row = min((_valley_depth(light, xi, yy), yy) for yy in range(y - 1, y + 2))
        if depth > limit:
            if best is not None:
                best = best + np.array([outward * _crossing(limit - last, limit - depth), 0.0])
            break
        y, last = row, depth
        best = np.array([float(xi), float(row)])
    return best


def _crossing(inside: float, outside: float) -> float:
    """Where, between a pixel ``inside`` a boundary by this margin (> 0) and its
    neighbour ``outside`` it (margin <= 0), the margin crosses zero: 0 to 1 px."""
    return float(np.clip(inside / max(inside - outside, 1e-6), 0.0, 1.0))


def _refine_end(excess: npt.NDArray[np.float32], corner: FloatArray, outward: int) -> FloatArray:
    """A blob corner moved outward to where the lip score crosses the threshold between
    its pixel and the next one out (the blob's last pixel centre is half a pixel inside
    the boundary on average: 0.01 IPD)."""
    h, w = excess.shape
    x, y = int(round(corner[0])), int(round(corner[1]))
    if not (0 <= y < h and 0 <= x < w and 0 <= x + outward < w):
        return corner
    inside, outside = float(excess[y, x]), float(excess[y, x + outward])
    if inside <= 0.0 or outside > 0.0:
        return corner
    return np.array([x + outward * _crossing(inside, outside), corner[1]])


def _measure(
    filled: npt.NDArray[np.uint8],
    light: npt.NDArray[np.float32] | None = None,
    excess: npt.NDArray[np.float32] | None = None,
) -> _Shape | None:
    """The radial-spanning polygon and the mouth points of a filled blob (patch px);
    with ``light`` (the patch's lightness) the corners follow the line between the lips,
    with ``excess`` (lip score minus threshold) a corner that does not is placed to the
    sub-pixel where the score crosses the threshold."""
    moments = cv2.moments(filled, binaryImage=True)
    if moments["m00"] < 4:
        return None
    centre = np.array([moments["m10"] / moments["m00"], moments["m01"] / moments["m00"]])
    reach = min(float(np.hypot(*filled.shape)), 1.3 * PX)
    polygon = _ray_exit(filled, centre, _DIRECTIONS, reach)
    # Corners: the extremes along the face's horizontal (the polygon's leftmost and
    # rightmost points, taken on the blob's own outline so a sharp corner between two
    # rays is not cut off).
    ys, xs = np.nonzero(filled)
    order = np.argsort(xs, kind="stable")
    n = max(1, len(xs) // 150)
    right = np.array([xs[order[:n]].mean(), ys[order[:n]].mean()])  # image left = subject's right
    left = np.array([xs[order[-n:]].mean(), ys[order[-n:]].mean()])
    mid = (left + right) / 2.0
    if excess is not None:
        right = _refine_end(excess, right, -1)
        left = _refine_end(excess, left, 1)
    if light is not None:
        column = int(round(mid[0]))
        rows = np.flatnonzero(filled[:, column])
        if rows.size:
            reference = min(_valley_depth(light, column, int(r)) for r in rows)
            if reference < -2.5:
                # Start on the line: the darkest row near each blob corner.
                for side, outward in ((0, -1), (1, 1)):
                    point = right if side == 0 else left
                    cx = min(max(round(point[0]), 0), light.shape[1] - 1)
                    r0 = min(max(round(point[1]) - 3, 3), light.shape[0] - 4)
                    r1 = min(max(round(point[1]) + 4, r0 + 1), light.shape[0] - 3)
                    depth, row = min((_valley_depth(light, cx, r), r) for r in range(r0, r1))
                    if depth < -2.5:
                        start = np.array([point[0], float(row)])
                        extended = _extend_corner(light, start, outward, reference)
                        if extended is None:
                            extended = start
                        if side == 0:
                            right = extended
                        else:
                            left = extended
    start = mid
    if filled[int(round(mid[1])), int(round(mid[0]))] == 0:
        start = np.array([mid[0], centre[1]])  # a lopsided mouth: span from the centre's row
    upper, lower = _lip_mid_points(filled, start, reach)
    return _Shape(left, right, upper, lower, polygon, centre, moments["m00"] / (PX * PX))


def _lip_mid_points(
    filled: npt.NDArray[np.uint8], start: FloatArray, reach: float
) -> tuple[FloatArray, FloatArray]:
    """Where the face's vertical through ``start`` leaves the blob, up and down.

    An open mouth's thin upper lip is often missing from the blob over the teeth (white,
    not lip-coloured, and open to the top, so no hole to fill): the blob is a "U" and its
    top at the centre is the teeth's lower edge, which read as a closed upper lip (0.02
    IPD instead of 0.18 on the sample's open mouth). When the blob's convex hull reaches
    more than ``_LIP_GAP`` higher there, the hull's top is the upper lip (the line
    between the lip's two sides). Against the reference landmarks this raised the upper
    lip's correlation from 0.34 to 0.95 on the sample, 0.62 to 0.91 on d18, 0.66 to 0.85
    on d0 and 0.78 to 0.81 on d19, with the same median bias."""
    upper, lower = _ray_exit(filled, start, _VERTICAL, reach)
    points = cv2.findNonZero(filled)
    if points is None:
        return upper, lower
    hull = np.zeros_like(filled)
    cv2.fillConvexPoly(hull, cv2.convexHull(points), 1)
    hull_upper, _ = _ray_exit(hull, start, _VERTICAL, reach)
    if upper[1] - hull_upper[1] > _LIP_GAP * PX:
        upper = hull_upper
    return upper, lower


def _ring(blob: npt.NDArray[np.uint8]) -> npt.NDArray[np.bool_]:
    """Skin around the lips: a band about 0.06 to 0.2 IPD outside the blob."""
    outer = cv2.dilate(blob, _RING, iterations=3)
    inner = cv2.dilate(blob, _RING, iterations=1)
    ring: npt.NDArray[np.bool_] = (outer > 0) & (inner == 0)
    return ring


def _fit_models(
    features: npt.NDArray[np.float32], blob: npt.NDArray[np.uint8]
) -> tuple[Gaussian | None, Gaussian | None]:
    """Lip model from the blob's eroded inside, skin from a ring around it."""
    inner = cv2.erode(blob, _OPEN, iterations=1)
    return Gaussian.fit(features[inner > 0]), Gaussian.fit(features[_ring(blob)])


# -- learning and tracking -------------------------------------------------------------------


def _junction_row(features: npt.NDArray[np.float32], patch: Patch, skin: Gaussian) -> int | None:
    """Patch row of the dark line between the lips (or the dark inside of an open mouth).

    Candidates are the narrow brightness valleys across the middle of the mouth area (the
    nostrils and a moustache make valleys too); the one with the reddest pixels just
    above and below it, relative to the skin, wins."""
    rows, cols = _zone(patch, *_JUNCTION_ZONE)
    if rows.stop - rows.start < 12 or cols.stop - cols.start < 4:
        return None
    middle = features[rows, cols]
    profile = cv2.GaussianBlur(
        middle[:, :, 0].mean(axis=1).astype(np.float32).reshape(-1, 1), (1, 0), 1.0
    ).ravel()
    sd = np.sqrt(np.diag(skin.cov))
    redness = (
        (middle[:, :, 1] - skin.mean[1]) / sd[1] + (middle[:, :, 3] - skin.mean[3]) / sd[3]
    ).mean(axis=1)
    k = 4
    valley = profile[k:-k] - 0.5 * (profile[: -2 * k] + profile[2 * k :])
    deepest = float(valley.min())
    if deepest >= 0.0:
        return None
    minima = [
        i
        for i in range(1, len(valley) - 1)
        if valley[i] <= valley[i - 1] and valley[i] <= valley[i + 1] and valley[i] <= 0.4 * deepest
    ]
    band = max(2, int(0.06 * PX))

    def red_around(i: int) -> float:
        j = i + k
        above = redness[max(j - band, 0) : max(j - 1, 1)]
        below = redness[j + 2 : j + 2 + band]
        return float(np.concatenate([above, below]).mean()) if above.size + below.size else -np.inf

    best = max(minima, key=red_around) if minima else int(np.argmin(valley))
    return int(rows.start + k + best)


def learn_mouth(frame: Image, axes: FaceAxes) -> MouthModel | None:
    """Learn lip and skin colours from the mouth of a face whose pupils are known."""
    patch = mouth_patch(frame, axes)
    features = lip_features(patch.image)
    skin = Gaussian.fit(
        np.concatenate([features[_zone(patch, *z)].reshape(-1, 4) for z in _PERIORAL])
    )
    if skin is None:
        return None
    row = _junction_row(features, patch, skin)
    if row is None:
        return None
    cols = _zone(patch, -0.22, 0.22, 0.0, 1.0)[1]
    seeds = np.zeros(features.shape[:2], np.uint8)
    seeds[int(row - 0.055 * PX) : int(row - 0.015 * PX), cols] = 1
    seeds[int(row + 0.025 * PX) : int(row + 0.1 * PX), cols] = 1
    lip = Gaussian.fit(features[seeds > 0])
    if lip is None:
        return None
    centre = np.array([0.0, (row - patch.anchor[1]) / PX])
    region = np.zeros(features.shape[:2], np.uint8)
    region[
        max(int(row - 0.16 * PX), 0) : int(row + 0.2 * PX), _zone(patch, -0.5, 0.5, 0.0, 1.0)[1]
    ] = 1
    classifier = LinearClassifier.between(lip, skin)
    veto = ChromaVeto.between(lip, skin)
    model = MouthModel(lip, skin, classifier, centre, None, -1.0, veto)
    blob = _select_blob(_segment(model, features, region).mask, patch, centre)
    shape = _measure(blob) if blob is not None else None
    if shape is None or model.classifier.separation < _MIN_SEPARATION:
        return None
    model.top = (shape.upper[1] - patch.anchor[1]) / PX - _TOP_MARGIN
    model.centre = (shape.centre - patch.anchor) / PX
    model.blob = blob
    return model


def _reacquire_region(
    model: MouthModel, features: npt.NDArray[np.float32], patch: Patch
) -> npt.NDArray[np.uint8]:
    """Where to look for lost lips: a band around the line between the lips."""
    region = np.zeros(features.shape[:2], np.uint8)
    row = _junction_row(features, patch, model.skin)
    if row is not None:
        region[
            max(int(row - 0.16 * PX), 0) : int(row + 0.25 * PX),
            _zone(patch, -0.55, 0.55, 0.0, 1.0)[1],
        ] = 1
        model.centre = np.array([0.0, (row - patch.anchor[1]) / PX])
    top = int(round((model.top - Y_RANGE[0]) * PX))
    region[: max(top, 0)] = 0
    return region


def _guard_chin(
    model: MouthModel,
    features: npt.NDArray[np.float32],
    lips: _Lips,
    blob: npt.NDArray[np.uint8],
    near: npt.NDArray[np.uint8] | None,
    patch: Patch,
) -> npt.NDArray[np.uint8] | None:
    """Keep the blob off the chin: below the lower lip are lip-like colours (a beard's
    stubble, the shadow of the fold under the lip, a reddish chin) that a lip blob takes
    in as it grows down.

    Where the blob reaches below the ordinary search (``near``) without being a lower lip
    that dropped with the jaw (``_open_mouth``), the blob found inside ``near`` only
    replaces it; the blob of a closed mouth ends, in each column, a lower lip's thickness
    below the line between the lips."""
    opened = _open_mouth(model, features, lips.mask, blob)
    if not opened and near is not None and np.count_nonzero(blob > near) > 2:
        inside = _select_blob(lips.mask & near, patch, model.centre)
        if inside is None:
            return None
        blob, opened = inside, _open_mouth(model, features, lips.mask, inside)
    return blob if opened else _cut_below_line(blob, features[:, :, 0], model.skin)


def _cut_below_line(
    blob: npt.NDArray[np.uint8], light: npt.NDArray[np.float32], skin: Gaussian
) -> npt.NDArray[np.uint8]:
    """A closed mouth's blob, each column cut ``_LOWER_LIP_MAX`` below the line between
    the lips there (the column's deepest brightness valley inside the blob): the lower
    lip is no thicker than that. A column's part below is kept where it is far darker
    than the skin (``_INSIDE_DARKNESS`` skin standard deviations, on average): the
    mouth's inside (a lip-coloured tongue), shadowed as no skin is; the chin's shading
    and stubble darken the skin less. The largest remaining part, filled."""
    x, y, w, h = cv2.boundingRect(blob)
    thickness = int(round(_LOWER_LIP_MAX * PX))
    if h <= thickness + 1:
        return blob
    half = 3
    rows = slice(max(y - half, 0), min(y + h + half, blob.shape[0]))
    box = light[rows, x : x + w]
    inside = blob[rows, x : x + w] > 0
    valley = np.full(box.shape, np.inf, np.float32)
    valley[half:-half] = box[half:-half] - 0.5 * (box[: -2 * half] + box[2 * half :])
    valley[~inside] = np.inf
    line = _smooth_line(np.argmin(valley, axis=0), np.asarray(inside.any(axis=0)))
    below = inside & (np.arange(box.shape[0])[:, None] > line[None, :] + thickness)
    count = below.sum(axis=0)
    if not count.any():
        return blob
    mean = (box * below).sum(axis=0) / np.maximum(count, 1)
    dark = skin.mean[0] - _INSIDE_DARKNESS * float(np.sqrt(skin.cov[0, 0]))
    chin = (count > 0) & (mean > dark)
    if not chin.any():
        return blob
    cut = blob.copy()
    cut[rows, x : x + w][below & chin[None, :]] = 0
    filled = _largest_filled(cut)
    return blob if filled is None else filled


def _smooth_line(rows: npt.NDArray[np.intp], valid: npt.NDArray[np.bool_]) -> FloatArray:
    """The line between the lips, one row per column: the running median of the valid
    columns' rows over ``_LINE_SMOOTHING`` IPD (a column's deepest valley can be a fold
    on the chin; the line is smooth), the nearest valid column's for the others."""
    columns = np.flatnonzero(valid)
    size = 2 * max(1, int(round(0.5 * _LINE_SMOOTHING * PX))) + 1
    valid_rows = np.ascontiguousarray(rows[columns].astype(np.uint8).reshape(1, -1))
    smooth = cv2.medianBlur(valid_rows, size).ravel().astype(np.float64)
    line: FloatArray = np.interp(np.arange(rows.size), columns, smooth)
    return line


def _open_mouth(
    model: MouthModel,
    features: npt.NDArray[np.float32],
    mask: npt.NDArray[np.uint8],
    blob: npt.NDArray[np.uint8],
) -> bool:
    """Whether the blob's bottom is a lower lip under an open mouth, in most columns
    across the mouth's middle: above the lower lip (no thicker than a lip) lies the
    mouth's inside (teeth, tongue, the dark inside: not skin, at least ``_MIN_OPENING``
    high). The jaw opens the mouth when it drops, so only such a lower lip may drop far.
    A blob grown onto the chin is solid lip colour there (a closed mouth), or has skin
    above its bottom part (the skin between the lower lip and a reddish chin)."""
    x, _, w, _ = cv2.boundingRect(blob)
    middle = x + w // 2
    half = int(round(_GUARD_HALF_SPAN * PX))
    band = slice(max(middle - half, 0), min(middle + half + 1, blob.shape[1]), _GUARD_STEP)
    inside, band_features = blob[:, band] > 0, features[:, band]
    inverse: FloatArray = np.linalg.inv(model.skin.cov).astype(np.float64)
    # The inside is darker than the lips around it, whatever the lip classifier makes of
    # it (a lip-coloured tongue, the dark inside that the lightness term takes for lip).
    darker = model.lip.mean[0] - _DARKER_THAN_LIPS * float(np.sqrt(model.lip.cov[0, 0]))
    dark = band_features[:, :, 0] < darker
    lip = (mask[:, band] > 0) & ~dark
    votes = [
        _opens_above_lip(
            inside[:, k], lip[:, k], dark[:, k], band_features[:, k], model.skin.mean, inverse
        )
        for k in range(inside.shape[1])
        if inside[:, k].any()
    ]
    return bool(votes) and 2 * sum(votes) > len(votes)


def _opens_above_lip(
    inside: npt.NDArray[np.bool_],
    lip: npt.NDArray[np.bool_],
    dark: npt.NDArray[np.bool_],
    features: npt.NDArray[np.float32],
    skin_mean: FloatArray,
    skin_inverse: FloatArray,
) -> bool:
    """One patch column (blob, lip mask, darker than the lips, features): from the blob's
    bottom up, a lip run no thicker than a lip, then a run of non-lip pixels at least
    ``_MIN_OPENING`` high (it may reach the blob's top: the thin upper lip over the teeth
    is often missing from the blob), mostly not skin-coloured or with the mouth's dark
    inside within ``_INSIDE_REACH`` above the lower lip (a pale tongue looks like skin)."""
    rows = np.flatnonzero(inside)
    row = int(rows[-1])
    while row >= rows[0] and inside[row] and lip[row]:
        row -= 1
    lip_bottom = int(rows[-1]) - row
    if lip_bottom == 0 or lip_bottom > _LOWER_LIP_MAX * PX:
        return False
    gap_bottom = row
    while row >= rows[0] and inside[row] and not lip[row]:
        row -= 1
    if gap_bottom - row < _MIN_OPENING * PX:
        return False
    offset = features[row + 1 : gap_bottom + 1].astype(np.float64) - skin_mean
    distance2 = np.einsum("ij,jk,ik->i", offset, skin_inverse, offset)
    if np.mean(distance2 < _SKIN_DISTANCE2) < 0.5:
        return True
    reach = slice(max(gap_bottom - int(round(_INSIDE_REACH * PX)), 0), gap_bottom + 1)
    return int(np.count_nonzero(dark[reach] & inside[reach])) >= 2


def _plausible(shape: _Shape, blob: npt.NDArray[np.uint8]) -> bool:
    """A lip blob that fills half the patch or runs off its edge is not a mouth."""
    width = abs(shape.left[0] - shape.right[0]) / PX
    height = abs(shape.lower[1] - shape.upper[1]) / PX
    touches = bool(blob[0].any() or blob[-1].any() or blob[:, 0].any() or blob[:, -1].any())
    return (
        not touches
        and _BLOB_WIDTH[0] <= width <= _BLOB_WIDTH[1]
        and height <= _BLOB_MAX_HEIGHT
        and shape.area <= _BLOB_MAX_AREA
    )


def track_mouth(
    frame: Image, axes: FaceAxes, model: MouthModel, adapt: float, *, max_adapt_area: float
) -> MouthResult | None:
    """Find the mouth of the face with these axes; adapts the colour models by ``adapt``
    (0: not in this frame) unless the blob's area is over ``max_adapt_area`` times its
    recent median.
    None when no plausible mouth is found (the next frame then searches afresh around
    the line between the lips)."""
    patch = mouth_patch(frame, axes)
    features = lip_features(patch.image)
    near: npt.NDArray[np.uint8] | None = None
    if model.blob is not None:
        near, region = _prior(model)
    else:
        region = _reacquire_region(model, features, patch)
    usual_mouth = _usual_mouth(model, region.shape)
    lips = _segment(model, features, region, _with_usual(model, region, usual_mouth))
    blob = _select_blob(lips.mask, patch, model.centre)
    if blob is not None:
        near_allowed = _with_usual(model, near, usual_mouth) if near is not None else None
        blob = _guard_chin(model, features, lips, blob, near_allowed, patch)
    light = cast(npt.NDArray[np.float32], cv2.GaussianBlur(features[:, :, 0], (3, 3), 0))
    shape = _measure(blob, light, lips.excess) if blob is not None else None
    if blob is None or shape is None or not _plausible(shape, blob):
        model.blob = None
        return None
    points = patch.frame_points(np.array([shape.left, shape.right, shape.upper, shape.lower]))
    width = float(np.hypot(*(shape.left - shape.right))) / PX
    centre = (shape.centre - patch.anchor) / PX
    result = MouthResult(
        points[0],
        points[1],
        points[2],
        points[3],
        patch.frame_points(shape.polygon),
        centre,
        shape.area,
        width,
    )
    usual = float(np.median(model.areas)) if len(model.areas) >= _USUAL_AREA_AFTER else shape.area
    model.areas.append(shape.area)
    model.widths.append(width)
    if adapt > 0.0 and shape.area <= max_adapt_area * usual:
        # Follow the light only on an ordinary-looking mouth: a blob that has grown onto
        # the chin must not teach the lip model that chin is lip.
        lip, skin = _fit_models(features, blob)
        if lip is not None and skin is not None:
            model.lip = model.lip.blend(lip, adapt)
            model.skin = model.skin.blend(skin, adapt)
            model.classifier = LinearClassifier.between(model.lip, model.skin)
            model.veto = ChromaVeto.between(model.lip, model.skin)
    model.centre = (1.0 - _CENTRE_RATE) * model.centre + _CENTRE_RATE * centre
    model.blob = blob
    return result
