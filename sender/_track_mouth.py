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
Mouth corners are the blob's extremes along the face's horizontal; the lip mid points
are where the face's vertical through the corners' midpoint leaves the blob.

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
_PRIOR_DROP = np.ones((9, 1), np.uint8)  # the jaw drops fast: let the lower lip go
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
_CENTRE_RATE = 0.3  # per-frame rate at which the expected mouth centre follows the blob


@dataclass(slots=True)
class MouthModel:
    """What the tracker has learnt about the lips (mutable: adapted while tracking)."""

    lip: Gaussian  # Lab + pseudo-hue
    skin: Gaussian  # the skin around the lips, same features
    classifier: LinearClassifier
    centre: FloatArray  # last mouth centre, face frame (IPD units)
    blob: npt.NDArray[np.uint8] | None  # last frame's filled lip blob (patch pixels)
    top: float  # highest the upper lip may go, face frame y (IPD): the nose is above
    areas: deque[float] = field(default_factory=lambda: deque(maxlen=60))  # recent blob areas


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


def _prior(model: MouthModel) -> npt.NDArray[np.uint8]:
    """Where the lips can be in this frame: around last frame's blob (the lower lip may
    drop far)."""
    assert model.blob is not None
    grown = cv2.dilate(model.blob, _PRIOR_GROW)
    region = np.maximum(grown, cv2.dilate(grown, _PRIOR_DROP, anchor=(0, 0), iterations=2))
    top = int(round((model.top - Y_RANGE[0]) * PX))
    region[: max(top, 0)] = 0
    return region


def _segment(
    model: MouthModel, features: npt.NDArray[np.float32], region: npt.NDArray[np.uint8]
) -> npt.NDArray[np.uint8]:
    """Lip pixels: discriminant score above an Otsu threshold found inside ``region``
    (kept between the two classes' means), then opened and closed."""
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
    mask = ((score > threshold) & (region > 0)).astype(np.uint8)
    mask = cast(npt.NDArray[np.uint8], cv2.morphologyEx(mask, cv2.MORPH_OPEN, _OPEN))
    return cast(npt.NDArray[np.uint8], cv2.morphologyEx(mask, cv2.MORPH_CLOSE, _CLOSE))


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
    blob = np.isin(labels, keep).astype(np.uint8)
    # Bridge the teeth or the dark inside of an open mouth between the two lips.
    iterations = 3 if len(keep) > 1 else 1
    blob = cast(
        npt.NDArray[np.uint8], cv2.morphologyEx(blob, cv2.MORPH_CLOSE, _JOIN, iterations=iterations)
    )
    contours, _ = cv2.findContours(blob, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    filled = np.zeros_like(blob)
    cv2.drawContours(filled, [max(contours, key=cv2.contourArea)], -1, 1, thickness=cv2.FILLED)
    return filled


# -- the polygon ---------------------------------------------------------------------------


def _ray_exit(
    mask: npt.NDArray[np.uint8], start: FloatArray, directions: FloatArray, reach: float
) -> FloatArray:
    """For each direction, the farthest mask pixel along the ray from ``start`` (patch px)."""
    steps = np.arange(0.0, reach, 1.0)
    pts = start[None, None, :] + steps[None, :, None] * directions[:, None, :]
    h, w = mask.shape
    xi = np.clip(np.round(pts[..., 0]).astype(int), 0, w - 1)
    yi = np.clip(np.round(pts[..., 1]).astype(int), 0, h - 1)
    inside = mask[yi, xi] > 0
    inside &= (
        (pts[..., 0] >= 0) & (pts[..., 0] <= w - 1) & (pts[..., 1] >= 0) & (pts[..., 1] <= h - 1)
    )
    last = np.where(inside.any(axis=1), inside.shape[1] - 1 - np.argmax(inside[:, ::-1], axis=1), 0)
    return np.asarray(start[None, :] + steps[last][:, None] * directions)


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
) -> FloatArray:
    """Follow the dark line between the lips outward from a blob corner to where it
    fades: the lip colour thins out before the lips meet, the line does not."""
    h, w = light.shape
    x, y = int(round(corner[0])), int(round(corner[1]))
    best = corner
    limit = -max(2.5, _LINE_FADE * abs(reference))
    for step in range(1, int(_LINE_REACH * PX) + 1):
        xi = x + outward * step
        if not 0 <= xi < w:
            break
        depth, row = min((_valley_depth(light, xi, yy), yy) for yy in range(y - 1, y + 2))
        if depth > limit:
            break
        y = row
        best = np.array([float(xi), float(row)])
    return best


def _measure(
    filled: npt.NDArray[np.uint8], light: npt.NDArray[np.float32] | None = None
) -> _Shape | None:
    """The radial-spanning polygon and the mouth points of a filled blob (patch px);
    with ``light`` (the patch's lightness) the corners follow the line between the lips."""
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
    if light is not None:
        column = int(round(mid[0]))
        rows = np.flatnonzero(filled[:, column])
        if rows.size:
            reference = min(_valley_depth(light, column, int(r)) for r in rows)
            if reference < -2.5:
                # Start on the line: the darkest row near each blob corner.
                for side, outward in ((0, -1), (1, 1)):
                    point = right if side == 0 else left
                    cx = int(np.clip(round(point[0]), 0, light.shape[1] - 1))
                    r0 = int(np.clip(round(point[1]) - 3, 3, light.shape[0] - 4))
                    r1 = int(np.clip(round(point[1]) + 4, r0 + 1, light.shape[0] - 3))
                    depth, row = min((_valley_depth(light, cx, r), r) for r in range(r0, r1))
                    if depth < -2.5:
                        start = np.array([point[0], float(row)])
                        extended = _extend_corner(light, start, outward, reference)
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
    model = MouthModel(lip, skin, LinearClassifier.between(lip, skin), centre, None, -1.0)
    blob = _select_blob(_segment(model, features, region), patch, centre)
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
    region = _prior(model) if model.blob is not None else _reacquire_region(model, features, patch)
    mask = _segment(model, features, region)
    blob = _select_blob(mask, patch, model.centre)
    light = cast(npt.NDArray[np.float32], cv2.GaussianBlur(features[:, :, 0], (3, 3), 0))
    shape = _measure(blob, light) if blob is not None else None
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
    if adapt > 0.0 and shape.area <= max_adapt_area * usual:
        # Follow the light only on an ordinary-looking mouth: a blob that has grown onto
        # the chin must not teach the lip model that chin is lip.
        lip, skin = _fit_models(features, blob)
        if lip is not None and skin is not None:
            model.lip = model.lip.blend(lip, adapt)
            model.skin = model.skin.blend(skin, adapt)
            model.classifier = LinearClassifier.between(model.lip, model.skin)
    model.centre = (1.0 - _CENTRE_RATE) * model.centre + _CENTRE_RATE * centre
    model.blob = blob
    return result
