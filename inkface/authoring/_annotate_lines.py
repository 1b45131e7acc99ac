"""Candidate control-line sets for ``inkface artset annotate`` (docs/annotate.md, "How
the lines are proposed", step 3): each is (D, L, 2, 2), every drawing's lines in pixels,
line k on the same feature in every drawing.

- ``carried_lines``: segments along the reference's strokes carried through the flows;
- ``outline_lines``: segments along the outlines of the reference's features, matched in
  each drawing, at the same fractions of arc length along the upper and lower chains;
- ``envelope_lines``: the top and bottom edges of each drawing's ink (per side of a
  split), corners shared, at the same fractions of its width;
- ``candidate_sets``: all of them by name, and mixes of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np
import numpy.typing as npt

from inkface.authoring._annotate_ink import (
    Floats,
    Flow,
    Lines,
    distance_to_ink,
    ink_mask,
    point_at,
    polyline_length,
    sample_flow,
    skeleton,
    smoothed,
    trace,
)

MAX_PROPOSED = 24
"""Control lines proposed per part at most (before the ones that do not carry are dropped)."""
MIN_LENGTH = 3.0
"""Pixels: a carried line shorter than this in any drawing is dropped."""
ON_INK = 4.0
"""Pixels: a carried end farther than this (plus the stroke's half width) from ink is off it."""


def stroke_segments(
    mask: npt.NDArray[np.bool_], budget: int = MAX_PROPOSED
) -> npt.NDArray[np.float64]:
    """(L, 2, 2) segments along the ink's centre lines: the longest traced strokes cut
    into pieces of about one length, at most ``budget`` of them."""
    polylines = [smoothed(p) for p in trace(skeleton(mask))]
    lengths = np.array([polyline_length(p) for p in polylines])
    if not len(polylines) or lengths.max() <= 0:
        return np.zeros((0, 2, 2))
    piece = _piece_length(lengths, budget)
    segments: list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]] = []
    for index in np.argsort(-lengths):
        length = float(lengths[index])
        if length < 0.6 * piece:
            break
        count = max(1, int(round(length / piece)))
        ends = [point_at(polylines[index], length * k / count) for k in range(count + 1)]
        segments += list(zip(ends[:-1], ends[1:], strict=True))
        if len(segments) >= budget:
            break
    return np.array([[p, q] for p, q in segments[:budget]], dtype=np.float64).reshape(-1, 2, 2)


def _piece_length(lengths: npt.NDArray[np.float64], budget: int) -> float:
    """The segment length that cuts the strokes worth keeping into about ``budget`` pieces."""
    piece = max(float(lengths.max()) / 3.0, 8.0)
    for _ in range(30):
        worth = lengths[lengths >= 0.6 * piece]
        count = int(np.maximum(np.round(worth / piece), 1).sum())
        if count <= budget:
            return piece
        piece *= 1.15
    return piece


def carried_lines(
    images: list[npt.NDArray[np.uint8]],
    reference: int,
    flows: list[Flow | None],
    budget: int = MAX_PROPOSED,
) -> tuple[Lines, int]:
    """(D, L, 2, 2) segments along the reference's strokes (``stroke_segments``) carried
    to every other drawing through its flow, those that land on ink and stay long enough
    in every drawing; and how many were placed before that test."""
    ref_mask = ink_mask(images[reference])
    segments = stroke_segments(ref_mask, budget)
    carried: list[npt.NDArray[np.float64]] = []
    keep = np.ones(len(segments), dtype=bool)
    half_width = _half_stroke(ref_mask)
    for index, image in enumerate(images):
        flow = flows[index]
        if index == reference or flow is None:
            carried.append(segments)
            continue
        ends = segments.reshape(-1, 2)
        moved = (ends + sample_flow(flow, ends)).reshape(-1, 2, 2)
        distance = distance_to_ink(ink_mask(image))
        mids = moved.mean(axis=1)
        for k, (segment, mid) in enumerate(zip(moved, mids, strict=True)):
            probes = np.vstack([segment, mid[None]])
            off = max(_distance_at(distance, p) for p in probes)
            if off > ON_INK + half_width or math.dist(segment[0], segment[1]) < MIN_LENGTH:
                keep[k] = False
        carried.append(moved)
    if keep.sum() < min(4, len(segments)):  # too few carry: keep all that stay long
        lengths = np.array([[math.dist(*s) for s in c] for c in carried])
        keep = np.asarray((lengths >= MIN_LENGTH).all(axis=0), dtype=bool)
    return np.stack([c[keep] for c in carried]), len(segments)


def _half_stroke(mask: npt.NDArray[np.bool_]) -> float:
    """Half the typical stroke width (px): the median distance-to-edge on the skeleton."""
    if not mask.any():
        return 0.0
    inside = cv2.distanceTransform(np.where(mask, 255, 0).astype(np.uint8), cv2.DIST_L2, 5)
    centre = skeleton(mask)
    return float(np.median(inside[centre])) if centre.any() else 1.0


def _distance_at(distance: Floats, point: npt.NDArray[np.float64]) -> float:
    height, width = distance.shape
    col = min(max(int(point[0]), 0), width - 1)
    row = min(max(int(point[1]), 0), height - 1)
    return float(distance[row, col])


# -- lines along the outlines of matched features ---------------------------------------------

MERGE = 3  # px: ink closer than this joins one feature (a lid and its lashes)
MIN_FEATURE = 0.03
"""A feature (connected ink) smaller than this fraction of the drawing's ink gets no lines."""


@dataclass(frozen=True)
class Feature:
    """One connected piece of ink: its label mask and its outline split at its leftmost
    and rightmost points into an upper and a lower chain (each left -> right, (N, 2))."""

    mask: npt.NDArray[np.bool_]
    upper: npt.NDArray[np.float64]
    lower: npt.NDArray[np.float64]

    @property
    def length(self) -> float:
        return polyline_length(self.upper) + polyline_length(self.lower)


def features(
    mask: npt.NDArray[np.bool_], merge: int = MERGE, smallest: float = MIN_FEATURE
) -> list[Feature]:
    """The ink's features, largest first (merged over ``merge`` px gaps)."""
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * merge + 1, 2 * merge + 1))
    grown = cv2.dilate(mask.astype(np.uint8), kernel)
    count, labels = cv2.connectedComponents(grown, connectivity=8)
    total = max(int(mask.sum()), 1)
    found = []
    for label in range(1, count):
        piece = (labels == label) & mask
        if piece.sum() < smallest * total:
            continue
        outline = _outline(labels == label)
        if outline is None:
            continue
        found.append(Feature(piece, *outline))
    return sorted(found, key=lambda f: -int(f.mask.sum()))


def _outline(
    mask: npt.NDArray[np.bool_],
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]] | None:
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    contour = max(contours, key=len)[:, 0, :].astype(np.float64) + 0.5
    if len(contour) < 4:
        return None
    left = int(np.argmin(contour[:, 0] - 1e-3 * contour[:, 1]))
    contour = np.roll(contour, -left, axis=0)
    right = int(np.argmax(contour[:, 0] + 1e-3 * contour[:, 1]))
    one = contour[: right + 1]
    other = np.vstack([contour[right:], contour[:1]])[::-1]
    upper, lower = (one, other) if one[:, 1].mean() <= other[:, 1].mean() else (other, one)
    return smoothed(upper, 3), smoothed(lower, 3)


def _match(reference: list[Feature], target: list[Feature], flow: Flow) -> list[int | None]:
    """For each reference feature, the target feature most of its ink lands in through
    ``flow`` (None when none is reached)."""
    if not target:
        return [None] * len(reference)
    height, width = target[0].mask.shape[:2]
    labels: npt.NDArray[np.int32] = np.zeros((height, width), dtype=np.int32)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (9, 9))
    for index, feature in reversed(list(enumerate(target))):
        grown = cv2.dilate(feature.mask.astype(np.uint8), kernel) > 0
        labels[grown] = index + 1
    out: list[int | None] = []
    for feature in reference:
        rows, cols = np.nonzero(feature.mask)
        points = np.stack([cols + 0.5, rows + 0.5], axis=-1).astype(np.float64)
        moved = points + sample_flow(flow, points)
        c = np.clip(moved[:, 0].astype(int), 0, width - 1)
        r = np.clip(moved[:, 1].astype(int), 0, height - 1)
        hits = np.bincount(labels[r, c], minlength=len(target) + 1)[1:]
        out.append(int(np.argmax(hits)) if hits.max() > 0.2 * len(points) else None)
    return out


def _fractions(chain: npt.NDArray[np.float64], count: int) -> list[npt.NDArray[np.float64]]:
    length = polyline_length(chain)
    return [point_at(chain, length * k / count) for k in range(count + 1)]


def outline_lines(
    images: list[npt.NDArray[np.uint8]],
    reference: int,
    flows: list[Flow | None],
    budget: int = MAX_PROPOSED,
    merge: int = MERGE,
) -> Lines:
    """(D, L, 2, 2) lines along the outlines of the reference's features, carried to the
    same fractions of arc length along the matched feature's outline in every drawing
    (upper chain to upper chain, lower to lower); a feature unmatched in any drawing gets
    none."""
    masks = [ink_mask(image) for image in images]
    found = [features(mask, merge) for mask in masks]
    ref = found[reference]
    matches = [
        list(range(len(ref)))
        if k == reference
        else _match(ref, found[k], _or_zero(flows[k], images[k]))
        for k in range(len(images))
    ]
    usable = [i for i in range(len(ref)) if all(m[i] is not None for m in matches)]
    total = sum(ref[i].length for i in usable) or 1.0
    lines: list[list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]]] = [
        [] for _ in images
    ]
    for i in usable:
        for chain in ("upper", "lower"):
            ref_chain = getattr(ref[i], chain)
            count = int(round(budget * polyline_length(ref_chain) / total))
            if count < 1 or polyline_length(ref_chain) / count < 2 * MIN_LENGTH:
                continue
            for k in range(len(images)):
                target = found[k][cast(int, matches[k][i])]
                ends = _fractions(getattr(target, chain), count)
                lines[k] += list(zip(ends[:-1], ends[1:], strict=True))
    out = np.array([[[p, q] for p, q in drawing] for drawing in lines], dtype=np.float64)
    return out.reshape(len(images), -1, 2, 2)


def _or_zero(flow: Flow | None, image: npt.NDArray[np.uint8]) -> Flow:
    return flow if flow is not None else np.zeros((*image.shape[:2], 2), np.float32)


def without_short(lines: Lines) -> Lines:
    """``lines`` less those shorter than 1 px in some drawing (the format refuses a line
    of zero length, and the warp of a very short one is unstable)."""
    lengths = np.hypot(*(lines[:, :, 1] - lines[:, :, 0]).transpose(2, 0, 1))
    return lines[:, (lengths >= 1.0).all(axis=0)]


# -- lines along the ink's top and bottom edges ---------------------------------------------

TINY_FEATURE = 0.005
"""A speck of ink smaller than this fraction of the drawing's ink is left out of its edges."""
EDGE_COUNTS = (3, 6)
"""Lines per edge (and side) of the ``edges`` candidates: thirds, as the bundled sets'
mouths are placed, and sixths."""
EDGE_REACH = 0.08
"""Fraction of the ink's width: an edge point is the highest (lowest) ink this near."""


def envelope_lines(
    images: list[npt.NDArray[np.uint8]],
    count: int = 3,
    spans: list[tuple[int, int]] | None = None,
) -> Lines:
    """(D, L, 2, 2) lines along the top and the bottom edge of each drawing's ink, per
    column span (the eyes of a split, else the whole width), from its leftmost to its
    rightmost ink, the two corners shared, ``count`` lines per edge with their ends at
    the same fractions of the ink's width in every drawing: what carries a closed
    mouth's lips onto an open mouth's, whatever lies between them."""
    width = images[0].shape[1]
    spans = spans or [(0, width)]
    lines = []
    for image in images:
        ink = _without_specks(ink_mask(image))
        lines.append(np.concatenate([_edge_chains(ink, span, count) for span in spans]))
    return np.stack(lines)


def _without_specks(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
    kept = np.zeros_like(mask)
    for feature in features(mask, 1, TINY_FEATURE):
        kept |= feature.mask
    return kept if kept.any() else mask


def _edge_chains(
    mask: npt.NDArray[np.bool_], span: tuple[int, int], count: int
) -> npt.NDArray[np.float64]:
    """(2 count, 2, 2): the top edge's segments, then the bottom edge's, over ``span``."""
    inside = np.zeros_like(mask)
    inside[:, span[0] : span[1]] = mask[:, span[0] : span[1]]
    columns = np.flatnonzero(inside.any(axis=0))
    if not columns.size:
        return np.zeros((0, 2, 2))
    x0, x1 = int(columns[0]), int(columns[-1]) + 1
    top, bottom = _edges(inside[:, x0:x1])
    width = x1 - x0
    ends = max(1, round(0.03 * width))
    left = 0.5 * float(np.median(top[:ends]) + np.median(bottom[:ends]))
    right = 0.5 * float(np.median(top[-ends:]) + np.median(bottom[-ends:]))
    reach = max(1, int(EDGE_REACH * width))
    segments = []
    for edge, pick, inward in ((top, np.min, 0.5), (bottom, np.max, -0.5)):
        points = [np.array([x0, left])]
        for k in range(1, count):
            at = min(int(width * k / count), width - 1)
            y = float(pick(edge[max(at - reach, 0) : at + reach + 1])) + inward
            points.append(np.array([x0 + width * k / count, y]))
        points.append(np.array([x1, right]))
        segments += [(p, q) for p, q in zip(points[:-1], points[1:], strict=True)]
    return np.array(segments, dtype=np.float64).reshape(-1, 2, 2)


def _edges(mask: npt.NDArray[np.bool_]) -> tuple[npt.NDArray[np.float64], ...]:
    """Per column, the y of the ink's top and bottom edge (columns without ink:
    interpolated from their neighbours)."""
    height = mask.shape[0]
    inked = mask.any(axis=0)
    top = np.argmax(mask, axis=0).astype(np.float64)
    bottom = height - np.argmax(mask[::-1], axis=0).astype(np.float64)
    xs = np.arange(mask.shape[1])
    for edge in (top, bottom):
        edge[~inked] = np.interp(xs[~inked], xs[inked], edge[inked])
    return top, bottom


# -- the candidates ----------------------------------------------------------------------


def candidate_sets(
    images: list[npt.NDArray[np.uint8]],
    reference: int,
    flows: list[Flow | None],
    budget: int = MAX_PROPOSED,
    spans: list[tuple[int, int]] | None = None,
    edges: bool = True,
) -> tuple[dict[str, Lines], int]:
    """Every candidate line set by name (rounded to the manifest's 2 decimals, so what
    is judged is what is written; lines shorter than 1 px left out), and how many
    stroke segments were placed on the reference: ``strokes`` (``carried_lines``),
    ``outlines-1`` / ``-3`` (``outline_lines``, features merged over 1 or ``MERGE`` px),
    ``both-1`` / ``-3`` (half the lines each), and with ``edges`` (a part drawn as one
    feature, the mouth: not eyes, whose ink's edges are the brows and the lower lids)
    ``edges-3`` / ``-6`` (``envelope_lines``, 3 or 6 lines per edge and side, within
    the budget)."""
    strokes, proposed = carried_lines(images, reference, flows, budget)
    half = budget // 2
    candidates = {"strokes": strokes}
    for merge in (1, MERGE):  # thin features apart, or a lid with its lashes
        candidates[f"outlines-{merge}"] = outline_lines(images, reference, flows, budget, merge)
        both = outline_lines(images, reference, flows, budget - half, merge)
        candidates[f"both-{merge}"] = np.concatenate(
            [carried_lines(images, reference, flows, half)[0], both], axis=1
        )
    sides = len(spans or [()])
    for count in EDGE_COUNTS if edges else ():
        per_edge = max(1, min(count, budget // (2 * sides)))
        candidates[f"edges-{count}"] = envelope_lines(images, per_edge, spans)
    rounded = {name: np.round(without_short(lines), 2) for name, lines in candidates.items()}
    return rounded, proposed
