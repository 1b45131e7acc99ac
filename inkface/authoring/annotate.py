"""``inkface artset annotate DIR|FILE.ora|FILE.psd``: propose control lines, write a set.

This file knows how to turn a folder of drawings (or a layered file, read by
``inkface.authoring.layered``) into a complete art set: the regions, the training
points, the control lines, ``artset.toml``, the dense correspondence
(``inkface.authoring.correspondence``) and a check sheet (``inkface.authoring.preview``).
It knows nothing about the art-set format's rules (``receiver.artset`` loads what it
writes) nor about rendering. The conventions are in docs/annotate.md.

The control lines, per part (docs/annotate.md, "How the lines are proposed"):

1. the reference drawing is the one named ``neutral`` (else the first); every drawing
   is turned into its ink (``correspondence.stroke_image``) and a distance field of it;
2. the flow from the reference to every other drawing: OpenCV's DIS and DeepFlow on
   the ink's distance fields (smooth basins, so a stroke that moved far still pulls)
   and on the blurred ink; per drawing the candidate whose carried ink lands closest
   to the drawing's own ink, both ways (chamfer distance), is kept (``best_flow``);
3. candidate line sets: segments along the reference's skeleton carried through the
   flows, kept where they land on ink and stay longer than ``MIN_LENGTH`` in every
   drawing (``carried_lines``); segments along the outlines of the reference's
   features, matched in each drawing through the flow, at the same fractions of arc
   length along the upper and lower chains (``outline_lines``: what carries an open eye
   onto a closed one); and both together;
4. every candidate's in-betweens by the lines alone are scored (``morph_ghost``, the
   figure of ``inkface bench morph``, cheap); the best ``DENSE_CANDIDATES`` by it are
   judged by the real figure (``dense_judge``: their dense correspondence, then the
   in-betweens as the renderers draw them, per eye when the eyes are split) and the one
   with the least ghost kept (a tie: the least extra ink); its dense correspondence is
   what is written. ``--quick`` keeps the best by the lines alone.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import re
import shutil
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import cast

import cv2
import numpy as np
import numpy.typing as npt

from inkface.authoring import preview
from inkface.authoring.correspondence import (
    extra_ink,
    ghost_excess,
    part_flows,
    stroke_image,
    write_correspondence,
)
from inkface.authoring.layered import read_layered
from inkface.protocol import InkfaceError, check_output, write_atomic
from inkface.receiver.artset import (
    MANIFEST,
    MAX_LINES,
    ArtSet,
    Drawing,
    Part,
    Region,
    load_artset,
    split_eyes,
)
from inkface.receiver.images import read_png, write_png
from inkface.receiver.mapping import Blend, PartMapping
from inkface.receiver.reference import pixel_centres, premultiply, render_part, sample_bilinear
from inkface.receiver.warp import WarpTables, beier_neely

logger = logging.getLogger(__name__)

Floats = npt.NDArray[np.float32]
Flow = npt.NDArray[np.float32]  # (H, W, 2) per pixel centre: X -> X + flow(X)
Lines = npt.NDArray[np.float64]  # (D, L, 2, 2): every drawing's lines, pixels

INK_LEVEL = 0.3
"""Stroke-image darkness (fraction of full) from which a pixel counts as ink."""
MAX_PROPOSED = 24
"""Control lines proposed per part at most (before the ones that do not carry are dropped)."""
MIN_LENGTH = 3.0
"""Pixels: a carried line shorter than this in any drawing is dropped."""
ON_INK = 4.0
"""Pixels: a carried end farther than this (plus the stroke's half width) from ink is off it."""
_FIELD_REACH = 8.0  # px: how far a stroke's distance basin reaches (exp falloff)


# -- ink and flow ------------------------------------------------------------------------


def ink_mask(image: npt.NDArray[np.uint8]) -> npt.NDArray[np.bool_]:
    """(H, W) bool: the drawing's ink (darkness at least ``INK_LEVEL`` of full)."""
    return np.asarray(stroke_image(image) >= INK_LEVEL)


def distance_to_ink(mask: npt.NDArray[np.bool_]) -> Floats:
    """(H, W) float32 pixels from every pixel to the nearest ink pixel (large: no ink)."""
    if not mask.any():
        return np.full(mask.shape, float(max(mask.shape)), dtype=np.float32)
    free = np.where(mask, 0, 255).astype(np.uint8)
    return np.asarray(cv2.distanceTransform(free, cv2.DIST_L2, 5), dtype=np.float32)


def _basins(distance: Floats) -> npt.NDArray[np.uint8]:
    return np.asarray(np.clip(255.0 * np.exp(-distance / _FIELD_REACH) + 0.5, 0, 255), np.uint8)


def _blurred(image: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    ink = cv2.GaussianBlur(stroke_image(image), (0, 0), 2.0)
    peak = float(ink.max())
    return np.asarray(np.clip(ink / max(peak, 1e-6) * 255.0 + 0.5, 0, 255), np.uint8)


def _dis(first: npt.NDArray[np.uint8], second: npt.NDArray[np.uint8]) -> Flow:
    dis = cv2.DISOpticalFlow.create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
    dis.setPatchSize(12)
    dis.setPatchStride(3)
    dis.setGradientDescentIterations(64)
    dis.setVariationalRefinementIterations(10)
    dis.setVariationalRefinementAlpha(20.0)
    zero = np.zeros((*first.shape, 2), np.float32)
    return np.asarray(dis.calc(first, second, zero), dtype=np.float32)


def _deepflow(first: npt.NDArray[np.uint8], second: npt.NDArray[np.uint8]) -> Flow:
    zero = np.zeros((*first.shape, 2), np.float32)
    flow = cv2.optflow.createOptFlow_DeepFlow().calc(first, second, zero)
    return np.asarray(flow, dtype=np.float32)


def candidate_flows(
    reference: npt.NDArray[np.uint8], other: npt.NDArray[np.uint8]
) -> dict[str, Flow]:
    """Flows of the reference drawing onto ``other`` (X -> X + flow(X)), by name."""
    fields = [
        ("basins", _basins(distance_to_ink(ink_mask(reference))), _basins_of(other)),
        ("blur", _blurred(reference), _blurred(other)),
    ]
    flows: dict[str, Flow] = {"none": np.zeros((*reference.shape[:2], 2), np.float32)}
    for label, first, second in fields:
        flows[f"dis-{label}"] = _dis(first, second)
        flows[f"deepflow-{label}"] = _deepflow(first, second)
    return flows


def _basins_of(image: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    return _basins(distance_to_ink(ink_mask(image)))


def sample_flow(flow: Flow, points: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """The flow at continuous pixel positions (N, 2), bilinear, edge-clamped."""
    height, width = flow.shape[:2]
    x = np.clip(points[:, 0] - 0.5, 0.0, width - 1.0)
    y = np.clip(points[:, 1] - 0.5, 0.0, height - 1.0)
    x0 = np.minimum(np.floor(x).astype(int), max(width - 2, 0))
    y0 = np.minimum(np.floor(y).astype(int), max(height - 2, 0))
    x1, y1 = np.minimum(x0 + 1, width - 1), np.minimum(y0 + 1, height - 1)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    top = flow[y0, x0] * (1 - fx) + flow[y0, x1] * fx
    bottom = flow[y1, x0] * (1 - fx) + flow[y1, x1] * fx
    return np.asarray(top * (1 - fy) + bottom * fy, dtype=np.float64)


def _chamfer(points: npt.NDArray[np.float64], distance: Floats) -> float:
    """Mean distance to ink at ``points`` (continuous pixels), each capped at 30 px."""
    if not len(points):
        return 0.0
    height, width = distance.shape
    cols = np.clip(points[:, 0].astype(int), 0, width - 1)
    rows = np.clip(points[:, 1].astype(int), 0, height - 1)
    return float(np.minimum(distance[rows, cols], 30.0).mean())


def best_flow(reference: npt.NDArray[np.uint8], other: npt.NDArray[np.uint8]) -> tuple[str, Flow]:
    """The candidate flow whose carried reference ink lands closest to ``other``'s ink
    (both ways: reference ink carried forward, and how much of ``other``'s ink is reached)."""
    ref_mask, other_mask = ink_mask(reference), ink_mask(other)
    rows, cols = np.nonzero(ref_mask)
    points = np.stack([cols + 0.5, rows + 0.5], axis=-1).astype(np.float64)
    step = max(1, len(points) // 4000)
    points = points[::step]
    other_distance = distance_to_ink(other_mask)
    best: tuple[float, str, Flow] | None = None
    for name, flow in candidate_flows(reference, other).items():
        carried = points + sample_flow(flow, points)
        forward = _chamfer(carried, other_distance)
        backward = _coverage_gap(carried, other_mask)
        score = forward + backward
        if best is None or score < best[0]:
            best = (score, name, flow)
    assert best is not None
    return best[1], best[2]


def _coverage_gap(carried: npt.NDArray[np.float64], target: npt.NDArray[np.bool_]) -> float:
    """Mean distance from ``target``'s ink to the nearest carried point (capped at 30 px)."""
    height, width = target.shape
    hit = np.zeros((height, width), dtype=bool)
    cols = np.clip(carried[:, 0].astype(int), 0, width - 1)
    rows = np.clip(carried[:, 1].astype(int), 0, height - 1)
    hit[rows, cols] = True
    rows_t, cols_t = np.nonzero(target)
    if not len(rows_t):
        return 0.0
    step = max(1, len(rows_t) // 4000)
    distance = distance_to_ink(hit)
    return float(np.minimum(distance[rows_t[::step], cols_t[::step]], 30.0).mean())


# -- the reference's strokes ---------------------------------------------------------------

_NEIGHBOURS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


def skeleton(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
    """(H, W) bool: the ink thinned to one-pixel-wide centre lines (Zhang-Suen)."""
    thin = cv2.ximgproc.thinning(
        np.where(mask, 255, 0).astype(np.uint8), thinningType=cv2.ximgproc.THINNING_ZHANGSUEN
    )
    return np.asarray(thin > 0)


def trace(skel: npt.NDArray[np.bool_]) -> list[npt.NDArray[np.float64]]:
    """The skeleton as polylines (each (N, 2) pixel centres, x, y) between its ends and
    junctions; closed loops once around."""
    on = {(int(r), int(c)) for r, c in zip(*np.nonzero(skel), strict=True)}

    def neighbours(pixel: tuple[int, int]) -> list[tuple[int, int]]:
        r, c = pixel
        return [(r + dr, c + dc) for dr, dc in _NEIGHBOURS if (r + dr, c + dc) in on]

    degree = {p: len(neighbours(p)) for p in on}
    nodes = {p for p, d in degree.items() if d != 2}
    used: set[frozenset[tuple[int, int]]] = set()
    paths: list[list[tuple[int, int]]] = []

    def walk(start: tuple[int, int], nxt: tuple[int, int]) -> list[tuple[int, int]]:
        path = [start, nxt]
        used.add(frozenset((start, nxt)))
        while path[-1] not in nodes:
            here = path[-1]
            step = next(
                (n for n in neighbours(here) if frozenset((here, n)) not in used and n != path[-2]),
                None,
            )
            if step is None or step == start and len(path) > 2 and start not in nodes:
                break
            used.add(frozenset((here, step)))
            path.append(step)
            if step == start:
                break
        return path

    for node in sorted(nodes):
        for n in neighbours(node):
            if frozenset((node, n)) not in used:
                paths.append(walk(node, n))
    for pixel in sorted(on):  # loops without ends or junctions
        for n in neighbours(pixel):
            if frozenset((pixel, n)) not in used:
                paths.append(walk(pixel, n))
    return [np.array([(c + 0.5, r + 0.5) for r, c in p], dtype=np.float64) for p in paths]


def _length(polyline: npt.NDArray[np.float64]) -> float:
    return float(np.hypot(*np.diff(polyline, axis=0).T).sum()) if len(polyline) > 1 else 0.0


def _smooth(polyline: npt.NDArray[np.float64], passes: int = 2) -> npt.NDArray[np.float64]:
    out = polyline.copy()
    for _ in range(passes):
        if len(out) < 3:
            break
        out[1:-1] = 0.25 * out[:-2] + 0.5 * out[1:-1] + 0.25 * out[2:]
    return out


def _point_at(polyline: npt.NDArray[np.float64], distance: float) -> npt.NDArray[np.float64]:
    steps = np.hypot(*np.diff(polyline, axis=0).T)
    along = np.concatenate([[0.0], np.cumsum(steps)])
    x = np.interp(distance, along, polyline[:, 0])
    y = np.interp(distance, along, polyline[:, 1])
    return np.array([x, y])


def stroke_segments(
    mask: npt.NDArray[np.bool_], budget: int = MAX_PROPOSED
) -> npt.NDArray[np.float64]:
    """(L, 2, 2) segments along the ink's centre lines: the longest traced strokes cut
    into pieces of about one length, at most ``budget`` of them."""
    polylines = [_smooth(p) for p in trace(skeleton(mask))]
    lengths = np.array([_length(p) for p in polylines])
    if not len(polylines) or lengths.max() <= 0:
        return np.zeros((0, 2, 2))
    piece = _piece_length(lengths, budget)
    segments: list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]] = []
    for index in np.argsort(-lengths):
        length = float(lengths[index])
        if length < 0.6 * piece:
            break
        count = max(1, int(round(length / piece)))
        ends = [_point_at(polylines[index], length * k / count) for k in range(count + 1)]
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


# -- proposing a part's lines -------------------------------------------------------------


@dataclass(frozen=True)
class Proposal:
    """A part's proposed control lines and how they were found."""

    lines: Lines  # (D, L, 2, 2)
    flows: tuple[str, ...]  # per drawing: the flow candidate kept ("reference" for it)
    proposed: int  # segments placed on the reference before the ones that did not carry
    method: str = "strokes"  # the candidate kept ("strokes", "outlines-1", ...; per side: "+")
    ghosts: dict[str, float] | None = None  # per candidate line set: ``morph_ghost``
    judged: dict[str, list[Figures]] | None = None  # per candidate judged: ``Judge``'s
    dense: npt.NDArray[np.float32] | None = None  # the kept lines' ``part_flows``, if known


Figures = tuple[float, float]
"""(ghost_ink, extra_ink) of a candidate's in-betweens after the dense step, one side."""
Judge = Callable[[Lines], tuple[list[Figures], npt.NDArray[np.float32]]]
"""A candidate's lines -> per side its ``Figures`` and the part's flows (``part_flows``)."""
DENSE_CANDIDATES = 3
"""Candidates (best by ``morph_ghost`` first) judged by the dense step (``dense_judge``)."""
GHOST_TIE = 0.001
"""Ghost figures this close are a tie: the lower ``extra_ink`` (double lines) wins."""


def propose_lines(
    images: list[npt.NDArray[np.uint8]],
    reference: int,
    budget: int = MAX_PROPOSED,
    cut: int | None = None,
    judge: Judge | None = None,
    top: int = DENSE_CANDIDATES,
    progress: Callable[[str], None] | None = None,
) -> Proposal:
    """Control lines for one part's drawings (same size), among ``carried_lines`` (the
    reference's strokes carried by the flows), ``outline_lines`` (its features' outlines
    matched; features merged over 1 or ``_MERGE`` px) and both together (half the lines
    each). Without ``judge``, the candidate with the least ``morph_ghost`` (the lines
    alone) is kept; with it, the ``top`` best by that are judged (the dense step, slow:
    ``dense_judge``) and the one with the least ghost after it kept (a tie,
    ``GHOST_TIE``: the least extra ink). With ``cut`` (an x between two features apart,
    the eyes), each side keeps its own best candidate's lines."""
    picked = [
        None if k == reference else best_flow(images[reference], image)
        for k, image in enumerate(images)
    ]
    flows = [None if p is None else p[1] for p in picked]
    names = tuple("reference" if p is None else p[0] for p in picked)
    strokes, proposed = carried_lines(images, reference, flows, budget)
    half = budget // 2
    candidates = {"strokes": strokes}
    for merge in (1, _MERGE):  # thin features apart, or a lid with its lashes
        candidates[f"outlines-{merge}"] = outline_lines(images, reference, flows, budget, merge)
        both = outline_lines(images, reference, flows, budget - half, merge)
        candidates[f"both-{merge}"] = np.concatenate(
            [carried_lines(images, reference, flows, half)[0], both], axis=1
        )
    # the manifest's precision (2 decimals), so what is judged is what is written
    candidates = {name: np.round(_without_short(lines), 2) for name, lines in candidates.items()}
    width = images[0].shape[1]
    spans = [(0, width)] if cut is None else [(0, cut), (cut, width)]
    ghosts = {
        name: morph_ghost(images, lines, spans)
        for name, lines in candidates.items()
        if lines.shape[1]
    }
    if not ghosts:
        return Proposal(strokes, names, proposed, "strokes", {})
    figures = {name: float(np.mean(values)) for name, values in ghosts.items()}
    if judge is None:
        chosen = [min(ghosts, key=lambda name: ghosts[name][side]) for side in range(len(spans))]
        lines = _sides(candidates, chosen, spans, reference, budget)
        return Proposal(lines, names, proposed, "+".join(chosen), figures)
    judged, dense = _judged(ghosts, candidates, judge, top, progress)
    chosen = [_least_ghost({n: f[side] for n, f in judged.items()}) for side in range(len(spans))]
    lines = _sides(candidates, chosen, spans, reference, budget)
    # the flows judged are the kept lines' only when those are one candidate's, whole
    same = len(set(chosen)) == 1 and np.array_equal(lines, candidates[chosen[0]])
    kept = dense[chosen[0]] if same else None
    return Proposal(lines, names, proposed, "+".join(chosen), figures, judged, kept)


def _sides(
    candidates: dict[str, Lines],
    chosen: list[str],
    spans: list[tuple[int, int]],
    reference: int,
    budget: int,
) -> Lines:
    """The lines of ``chosen[side]`` whose middle (in the reference) is in that side's
    span; one span: that candidate's lines, at most ``budget``."""
    if len(spans) == 1:
        return candidates[chosen[0]][:, :budget]
    kept = []
    for method, (x0, x1) in zip(chosen, spans, strict=True):
        lines = candidates[method]
        middle_x = lines[reference].mean(axis=1)[:, 0]
        kept.append(lines[:, (middle_x >= x0) & (middle_x < x1)])
    return np.concatenate(kept, axis=1)[:, :MAX_LINES]


def _judged(
    ghosts: dict[str, list[float]],
    candidates: dict[str, Lines],
    judge: Judge,
    top: int,
    progress: Callable[[str], None] | None,
) -> tuple[dict[str, list[Figures]], dict[str, npt.NDArray[np.float32]]]:
    """``judge``'s figures and flows for the ``top`` candidates by ``morph_ghost`` (every
    side's best first: ranked by their best rank on any side, then by the mean)."""
    sides = len(next(iter(ghosts.values())))
    ranks = {name: 0 for name in ghosts}
    for side in range(sides):
        for rank, name in enumerate(sorted(ghosts, key=lambda n: ghosts[n][side])):
            ranks[name] = rank if side == 0 else min(ranks[name], rank)
    order = sorted(ghosts, key=lambda n: (ranks[n], float(np.mean(ghosts[n]))))
    shortlist = order[: max(top, 1)]
    judged: dict[str, list[Figures]] = {}
    dense: dict[str, npt.NDArray[np.float32]] = {}
    for count, name in enumerate(shortlist, 1):
        if progress is not None:
            progress(f"candidate {count}/{len(shortlist)} ({name}): dense correspondence")
        judged[name], dense[name] = judge(candidates[name])
        if progress is not None:
            shown = ", ".join(f"ghost {g:+.4f} extra {e:+.3f}" for g, e in judged[name])
            progress(f"candidate {count}/{len(shortlist)} ({name}): {shown}")
    return judged, dense


def _least_ghost(figures: dict[str, Figures]) -> str:
    """The candidate with the least ghost; among those within ``GHOST_TIE`` of it, the
    one with the least extra ink."""
    best = min(ghost for ghost, _ in figures.values())
    near = [name for name, (ghost, _) in figures.items() if ghost <= best + GHOST_TIE]
    return min(near, key=lambda name: (figures[name][1], figures[name][0]))


def _without_short(lines: Lines) -> Lines:
    """``lines`` less those shorter than 1 px in some drawing (the format refuses a line
    of zero length, and the warp of a very short one is unstable)."""
    lengths = np.hypot(*(lines[:, :, 1] - lines[:, :, 0]).transpose(2, 0, 1))
    return lines[:, (lengths >= 1.0).all(axis=0)]


def morph_ghost(
    images: list[npt.NDArray[np.uint8]],
    lines: Lines,
    spans: list[tuple[int, int]] | None = None,
) -> list[float]:
    """Per column span (x0, x1) of the drawings (default: all of them), the mean
    ``ghost_excess`` over every pair of drawings of their in-between at alpha = 0.5 by the
    control lines alone (exact Beier-Neely): what the lines leave for the dense
    correspondence to fix (``inkface bench morph``'s ghost_ink, path exact)."""
    height, width = images[0].shape[:2]
    spans = spans or [(0, width)]
    centres = pixel_centres(width, height).reshape(-1, 2)
    textures = [premultiply(image) for image in images]
    figures: list[list[float]] = [[] for _ in spans]
    for i in range(len(images)):
        for j in range(i + 1, len(images)):
            middle_lines = 0.5 * (lines[i] + lines[j])
            halves = [
                sample_bilinear(
                    textures[k],
                    beier_neely(centres, middle_lines, lines[k]).reshape(height, width, 2),
                )
                for k in (i, j)
            ]
            middle = 0.5 * halves[0] + 0.5 * halves[1]
            ends = [textures[k].astype(np.float32) / 255 for k in (i, j)]
            for figure, (x0, x1) in zip(figures, spans, strict=True):
                figure.append(ghost_excess(middle[:, x0:x1], [e[:, x0:x1] for e in ends]))
    return [float(np.mean(f)) if f else 0.0 for f in figures]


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


# -- judging a candidate by the dense step -----------------------------------------------------


def as_part(
    name: str,
    region: Box,
    images: list[npt.NDArray[np.uint8]],
    lines: Lines,
    training: list[tuple[float, ...]],
    names: list[str] | None = None,
) -> Part:
    """A ``receiver.artset.Part`` of region-sized drawings with ``lines`` (D, L, 2, 2)."""
    drawings = tuple(
        Drawing(
            names[k] if names else str(k),
            image,
            np.ascontiguousarray(lines[k], dtype=np.float32),
            np.asarray(training[k], dtype=np.float64),
        )
        for k, image in enumerate(images)
    )
    points = np.stack([d.training for d in drawings])
    mapping = PartMapping(points, tuple(d.name for d in drawings), log_warnings=False)
    return Part(name, Region(*region), drawings, mapping)


def rendered_figures(part: Part) -> Figures:
    """(ghost_ink, extra_ink) of ``part`` as ``inkface bench morph`` reports them on its
    ``default`` path (what the renderers draw, its dense correspondence if it has one):
    the mean over every pair's in-between at alpha = 0.5, the "ink" blend."""
    tables = WarpTables.build(part, cache=False)
    count = len(part.drawings)
    pairs = []
    for i in range(count):
        for j in range(i + 1, count):
            blend = Blend(np.array([i, j, j]), np.array([0.5, 0.5, 0.0]), outside=False)
            middle = render_part(part, blend, "tables", tables, rule="ink")
            ends = [premultiply(part.drawings[k].image).astype(np.float32) / 255 for k in (i, j)]
            pairs.append((ghost_excess(middle, ends), extra_ink(middle, ends)))
    if not pairs:
        return 0.0, 0.0
    return float(np.mean([g for g, _ in pairs])), float(np.mean([e for _, e in pairs]))


def dense_judge(
    name: str,
    region: Box,
    images: list[npt.NDArray[np.uint8]],
    training: list[tuple[float, ...]],
    cut: int | None = None,
) -> Judge:
    """The ``Judge`` of one part: a candidate's dense correspondence (``part_flows``, as
    ``write_correspondence`` computes it) and its ``rendered_figures``, per side: the
    whole part, or with ``cut`` the split eyes' halves (screen left first, as the spans
    of ``propose_lines``: eye_right, eye_left)."""

    def judge(lines: Lines) -> tuple[list[Figures], npt.NDArray[np.float32]]:
        part = as_part(name, region, images, lines, training)
        flows = part_flows(part)
        part = replace(part, flows=flows)
        if cut is None:
            return [rendered_figures(part)], flows
        eye_left, eye_right = split_eyes(part, cut)
        return [rendered_figures(eye_right), rendered_figures(eye_left)], flows

    return judge


# -- lines along the outlines of matched features ---------------------------------------------

_MERGE = 3  # px: ink closer than this joins one feature (a lid and its lashes)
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
        return _length(self.upper) + _length(self.lower)


def features(
    mask: npt.NDArray[np.bool_], merge: int = _MERGE, smallest: float = MIN_FEATURE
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
    return _smooth(upper, 3), _smooth(lower, 3)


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
    length = _length(chain)
    return [_point_at(chain, length * k / count) for k in range(count + 1)]


def outline_lines(
    images: list[npt.NDArray[np.uint8]],
    reference: int,
    flows: list[Flow | None],
    budget: int = MAX_PROPOSED,
    merge: int = _MERGE,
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
            count = int(round(budget * _length(ref_chain) / total))
            if count < 1 or _length(ref_chain) / count < 2 * MIN_LENGTH:
                continue
            for k in range(len(images)):
                target = found[k][cast(int, matches[k][i])]
                ends = _fractions(getattr(target, chain), count)
                lines[k] += list(zip(ends[:-1], ends[1:], strict=True))
    out = np.array([[[p, q] for p, q in drawing] for drawing in lines], dtype=np.float64)
    return out.reshape(len(images), -1, 2, 2)


def _or_zero(flow: Flow | None, image: npt.NDArray[np.uint8]) -> Flow:
    return flow if flow is not None else np.zeros((*image.shape[:2], 2), np.float32)


# -- the drawings ----------------------------------------------------------------------------

PARTS = ("eyes", "mouths")
REGION_KEY = {"eyes": "eyes", "mouths": "mouth"}
NAMED_TRAINING: dict[str, dict[str, tuple[float, ...]]] = {
    # the bundled sets' drawings (artsets/draw/faces.py: EYES, MOUTHS), by name:
    # eyes: eyelid left, right, brow left, right (IPD); mouths: width, upper, lower (IPD)
    "eyes": {
        "neutral": (0.11, 0.11, 0.28, 0.28),
        "closed": (0.015, 0.015, 0.26, 0.26),
        "wide": (0.17, 0.17, 0.40, 0.40),
        "angry": (0.06, 0.06, 0.20, 0.20),
    },
    "mouths": {
        "neutral": (0.82, 0.10, 0.15),
        "smile": (1.04, 0.02, 0.24),
        "open": (0.80, 0.14, 0.45),
        "wide": (0.94, 0.19, 0.70),
        "o": (0.52, 0.20, 0.42),
        "frown": (0.80, 0.18, 0.06),
    },
}
REGION_PAD = 20
"""Pixels of margin around a part's ink when its region is found from stroke-only layers."""
SHEET_FILL = 0.9
"""A layer whose visible pixels fill this much of their box is a sheet: its box is the region."""


class AnnotateError(InkfaceError):
    """The drawings can't be annotated (a one-line message naming the file)."""


@dataclass(frozen=True, eq=False)
class Picture:
    """One drawing as found: its name, its RGBA pixels and, when it already is a file in
    the output folder, that file's name (else annotate writes one)."""

    name: str
    image: npt.NDArray[np.uint8]
    file: str | None = None


@dataclass(frozen=True, eq=False)
class Drawings:
    """Everything annotate starts from: heads (canvas-sized) and each part's drawings
    (all canvas-sized layers, or all the same cropped size)."""

    source: str
    heads: tuple[Picture, ...]
    parts: dict[str, tuple[Picture, ...]]

    @property
    def canvas(self) -> tuple[int, int]:
        height, width = self.heads[0].image.shape[:2]
        return width, height


def read_folder(folder: Path) -> Drawings:
    """The drawings of ``folder`` (docs/annotate.md): ``head*.png``; ``eyes_NAME.png`` or
    ``eyes/NAME.png``; ``mouth_NAME.png`` or ``mouths/NAME.png``."""
    if not folder.is_dir():
        raise AnnotateError(f"{folder}: not a folder, nor an .ora or .psd file")
    heads = [_picture(folder, p, p.stem) for p in sorted(folder.glob("head*.png"))]
    parts: dict[str, tuple[Picture, ...]] = {}
    for part, prefix, sub in (("eyes", "eyes_", "eyes"), ("mouths", "mouth_", "mouths")):
        files = sorted(folder.glob(f"{prefix}*.png")) or sorted(folder.glob(f"{sub}/*.png"))
        parts[part] = tuple(
            _picture(folder, p, p.stem[len(prefix) :] if p.parent == folder else p.stem)
            for p in files
        )
    return check_drawings(Drawings(str(folder), tuple(heads), parts))


def _picture(folder: Path, path: Path, name: str) -> Picture:
    return Picture(name, read_png(path), path.relative_to(folder).as_posix())


def check_drawings(drawings: Drawings) -> Drawings:
    """``drawings`` unless a part is missing or sizes do not match (AnnotateError)."""
    where = drawings.source
    if not drawings.heads:
        raise AnnotateError(f"{where}: no head drawing (head*.png, or a layer named head)")
    for part, prefix in (("eyes", "eyes_NAME"), ("mouths", "mouth_NAME")):
        if not drawings.parts.get(part):
            raise AnnotateError(f"{where}: no {part} drawings ({prefix}.png, or {part}/ layers)")
    canvas = drawings.canvas
    for head in drawings.heads:
        size = head.image.shape[1], head.image.shape[0]
        if size != canvas:
            raise AnnotateError(
                f"{where}: head {head.name!r} is {size[0]}x{size[1]}, the first head is "
                f"{canvas[0]}x{canvas[1]}: every head must be canvas-sized"
            )
    for part, pictures in drawings.parts.items():
        names = [p.name for p in pictures]
        if len(set(names)) != len(names):
            raise AnnotateError(f"{where}: {part} drawing names repeat: {', '.join(names)}")
        first = pictures[0].image.shape[:2]
        for picture in pictures:
            shape = picture.image.shape[:2]
            if shape != first:
                raise AnnotateError(
                    f"{where}: {part} drawing {picture.name!r} is {shape[1]}x{shape[0]}, "
                    f"{pictures[0].name!r} is {first[1]}x{first[0]}: a part's drawings "
                    "must all be one size"
                )
            if shape[0] > canvas[1] or shape[1] > canvas[0]:
                raise AnnotateError(
                    f"{where}: {part} drawing {picture.name!r} is {shape[1]}x{shape[0]}, "
                    f"larger than the {canvas[0]}x{canvas[1]} canvas"
                )
        if not any(ink_mask(p.image).any() for p in pictures):
            raise AnnotateError(f"{where}: the {part} drawings have no ink (all blank)")
    return drawings


# -- regions, reference drawing, training ------------------------------------------------------

Box = tuple[int, int, int, int]  # x, y, w, h


def _box(mask: npt.NDArray[np.bool_]) -> Box | None:
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if not rows.size:
        return None
    return int(cols[0]), int(rows[0]), int(cols[-1] - cols[0] + 1), int(rows[-1] - rows[0] + 1)


def find_region(pictures: tuple[Picture, ...], canvas: tuple[int, int], part: str) -> Box:
    """The part's region on the canvas: for canvas-sized layers, the box of their visible
    pixels when those fill it (a sheet), else the box of their ink padded by
    ``REGION_PAD``; for cropped drawings, their size, centred where the part goes
    (``_default_centre``)."""
    width, height = canvas
    shape = pictures[0].image.shape[:2]
    if shape != (height, width):
        w, h = shape[1], shape[0]
        cx, cy = _default_centre(part, canvas)
        x = int(round(min(max(cx - w / 2, 0), width - w)))
        y = int(round(min(max(cy - h / 2, 0), height - h)))
        return x, y, w, h
    visible = np.zeros((height, width), dtype=bool)
    ink = np.zeros((height, width), dtype=bool)
    for picture in pictures:
        visible |= picture.image[..., 3] > 0
        ink |= ink_mask(picture.image)
    box = _box(visible)
    if box is not None and box[2] * box[3] < width * height:
        x, y, w, h = box
        if float(visible[y : y + h, x : x + w].mean()) >= SHEET_FILL:
            return box
    inked = _box(ink)
    assert inked is not None  # check_drawings: some ink
    x, y, w, h = inked
    x0, y0 = max(x - REGION_PAD, 0), max(y - REGION_PAD, 0)
    x1, y1 = min(x + w + REGION_PAD, width), min(y + h + REGION_PAD, height)
    return x0, y0, x1 - x0, y1 - y0


def _default_centre(part: str, canvas: tuple[int, int]) -> tuple[float, float]:
    """Where a cropped part goes: the bundled sets' proportions (centred across; eyes at
    43 %, mouth at 68 % of the canvas height down)."""
    width, height = canvas
    return (width / 2, height * (0.43 if part == "eyes" else 0.68))


def reference_index(pictures: tuple[Picture, ...]) -> int:
    """The drawing the lines are placed on: the one named neutral, else the first."""
    names = [p.name.lower() for p in pictures]
    return names.index("neutral") if "neutral" in names else 0


def part_images(pictures: tuple[Picture, ...], region: Box) -> list[npt.NDArray[np.uint8]]:
    """Each drawing's pixels over the region (canvas-sized layers are cropped)."""
    x, y, w, h = region
    out = []
    for picture in pictures:
        image = picture.image
        if image.shape[:2] != (h, w):
            image = np.ascontiguousarray(image[y : y + h, x : x + w])
        out.append(image)
    return out


@dataclass(frozen=True)
class EyeMeasure:
    """One eye of an eyes drawing, region pixels: centre, opening height, brow height."""

    centre: tuple[float, float]
    opening: float
    brow: float | None  # y of the brow's centre line, or None without a brow


def split_column(mask: npt.NDArray[np.bool_]) -> int | None:
    """The x (region pixels) of the widest ink-free band between the two eyes, when it is a
    clear gap (at least 6 % of the width, in the middle half); else None."""
    width = mask.shape[1]
    empty = np.asarray(~mask.any(axis=0), dtype=bool)
    best: tuple[int, int] | None = None
    start = None
    for x in range(width + 1):
        if x < width and empty[x]:
            start = x if start is None else start
            continue
        if start is not None:
            if best is None or x - start > best[1] - best[0]:
                best = (start, x)
            start = None
    if best is None:
        return None
    a, b = best
    middle = (a + b) // 2
    if b - a >= 0.06 * width and 0.25 * width <= middle <= 0.75 * width:
        return middle
    return None


def measure_eyes(mask: npt.NDArray[np.bool_]) -> list[EyeMeasure]:
    """The two eyes (viewer's left first) of an eyes drawing's ink."""
    width = mask.shape[1]
    cut = split_column(mask) or width // 2
    return [_measure_eye(mask[:, a:b], a) for a, b in ((0, cut), (cut, width))]


def _row_groups(rows: npt.NDArray[np.bool_], gap: int = 3) -> list[tuple[int, int]]:
    groups: list[tuple[int, int]] = []
    for r in np.flatnonzero(rows):
        if groups and r - groups[-1][1] <= gap:
            groups[-1] = (groups[-1][0], int(r))
        else:
            groups.append((int(r), int(r)))
    return groups


def _measure_eye(half: npt.NDArray[np.bool_], offset: int) -> EyeMeasure:
    cols = np.flatnonzero(half.any(axis=0))
    if not cols.size:
        return EyeMeasure((offset + half.shape[1] / 2, half.shape[0] / 2), 0.0, None)
    middle = float(np.median(np.nonzero(half)[1]))
    band = half[
        :, max(int(middle - 0.15 * half.shape[1]), 0) : int(middle + 0.15 * half.shape[1]) + 1
    ]
    groups = _row_groups(np.asarray(band.any(axis=1), dtype=bool))
    eye = groups[-1]
    brow = groups[-2] if len(groups) > 1 else None
    rows_in = half[eye[0] : eye[1] + 1]
    xs = np.nonzero(rows_in)[1]
    centre = (offset + float((xs.min() + xs.max() + 1) / 2), (eye[0] + eye[1] + 1) / 2)
    return EyeMeasure(
        centre, float(eye[1] - eye[0] + 1), None if brow is None else (brow[0] + brow[1] + 1) / 2
    )


@dataclass(frozen=True)
class MouthMeasure:
    """A mouth drawing's ink, region pixels: width, top and bottom."""

    width: float
    top: float
    bottom: float


def measure_mouth(mask: npt.NDArray[np.bool_]) -> MouthMeasure:
    box = _box(mask)
    if box is None:
        return MouthMeasure(0.0, 0.0, 0.0)
    x, y, w, h = box
    return MouthMeasure(float(w), float(y), float(y + h))


def training_points(
    part: str, pictures: tuple[Picture, ...], images: list[npt.NDArray[np.uint8]], ipd: float
) -> tuple[list[tuple[float, ...]], list[str]]:
    """Each drawing's training point and where it came from ("named" or "measured").

    Named: the bundled sets' values for their drawing names (``NAMED_TRAINING``).
    Measured: relative to the reference drawing (its named values, else the neutral ones),
    eyes: the lid opening scaled by the eye's ink height, the brow moved by its ink's
    rise (IPD); mouths: the width scaled by the ink's width, upper and lower moved by the
    ink's top and bottom (IPD).
    """
    table = NAMED_TRAINING[part]
    reference = reference_index(pictures)
    ref_name = pictures[reference].name.lower()
    base = table.get(ref_name, table["neutral"])
    masks = [ink_mask(image) for image in images]
    out: list[tuple[float, ...]] = []
    how: list[str] = []
    for picture, mask in zip(pictures, masks, strict=True):
        named = table.get(picture.name.lower())
        if named is not None:
            out.append(named)
            how.append("named")
            continue
        if part == "eyes":
            out.append(
                _measured_eyes(base, measure_eyes(masks[reference]), measure_eyes(mask), ipd)
            )
        else:
            out.append(
                _measured_mouth(base, measure_mouth(masks[reference]), measure_mouth(mask), ipd)
            )
        how.append("measured")
    return out, how


def _measured_eyes(
    base: tuple[float, ...], ref: list[EyeMeasure], eyes: list[EyeMeasure], ipd: float
) -> tuple[float, ...]:
    lids, brows = [], []
    # viewer's left eye is the subject's right: training is (lid L, lid R, brow L, brow R)
    # of the subject, i.e. the viewer's right eye first
    for k, side in enumerate((1, 0)):
        r, e = ref[side], eyes[side]
        lid = base[k] * e.opening / r.opening if r.opening > 0 else base[k]
        lids.append(round(max(lid, 0.0), 3))
        rise = (r.brow - e.brow) / ipd if r.brow is not None and e.brow is not None else 0.0
        brows.append(round(max(base[2 + k] + rise, 0.0), 3))
    return (*lids, *brows)


def _measured_mouth(
    base: tuple[float, ...], ref: MouthMeasure, mouth: MouthMeasure, ipd: float
) -> tuple[float, ...]:
    width = base[0] * mouth.width / ref.width if ref.width > 0 else base[0]
    upper = base[1] + (ref.top - mouth.top) / ipd
    lower = base[2] + (mouth.bottom - ref.bottom) / ipd
    return (round(width, 3), round(max(upper, 0.0), 3), round(max(lower, 0.0), 3))


# -- the plan: everything the manifest says ---------------------------------------------------


@dataclass(frozen=True)
class PartPlan:
    """One part as annotate proposes it."""

    name: str  # "eyes" | "mouths"
    region: Box
    pictures: tuple[Picture, ...]
    images: tuple[npt.NDArray[np.uint8], ...]  # region-sized
    training: tuple[tuple[float, ...], ...]
    training_from: tuple[str, ...]  # "named" | "measured", per drawing
    proposal: Proposal
    reference: int


@dataclass(frozen=True)
class Plan:
    """The whole proposed set."""

    name: str
    canvas: tuple[int, int]
    pupil_midpoint: tuple[float, float]
    neutral_pupil: tuple[float, float]
    split_eyes: int | None  # x in eyes-region pixels
    heads: tuple[Picture, ...]
    parts: tuple[PartPlan, ...]


def plan_set(
    drawings: Drawings,
    name: str,
    *,
    pupil_midpoint: tuple[float, float] | None = None,
    neutral_pupil: tuple[float, float] = (0.5, 0.45),
    split: str | int = "auto",
    budget: int = MAX_PROPOSED,
    top: int = DENSE_CANDIDATES,
    progress: Callable[[str], None] | None = None,
) -> Plan:
    """Regions, training points and control lines for ``drawings`` (no files written).
    ``top``: line candidates judged by the dense step per part (``dense_judge``; 0: the
    quick choice by the lines alone); ``split``: "auto", "yes", "no" or the x to split
    the eyes at (``_split_of``); a split's sides choose their lines apart."""
    canvas = drawings.canvas
    regions = {part: find_region(drawings.parts[part], canvas, part) for part in PARTS}
    images = {part: part_images(drawings.parts[part], regions[part]) for part in PARTS}
    eye_ref = reference_index(drawings.parts["eyes"])
    eyes_mask = ink_mask(images["eyes"][eye_ref])
    left, right = measure_eyes(eyes_mask)
    ipd = math.dist(left.centre, right.centre) or 0.24 * canvas[0]
    ex, ey = regions["eyes"][:2]
    measured_mid = (
        ex + (left.centre[0] + right.centre[0]) / 2,
        ey + (left.centre[1] + right.centre[1]) / 2,
    )
    split_at = _split_of(images["eyes"], split)
    parts = []
    for part in PARTS:
        pictures = drawings.parts[part]
        training, how = training_points(part, pictures, images[part], ipd)
        reference = reference_index(pictures)
        cut = split_at if part == "eyes" else None
        judge = dense_judge(part, regions[part], images[part], training, cut) if top > 0 else None

        def told(message: str, part: str = part) -> None:
            if progress is not None:
                progress(f"{name} {part}: {message}")

        proposal = propose_lines(images[part], reference, budget, cut, judge, top, told)
        parts.append(
            PartPlan(
                part,
                regions[part],
                pictures,
                tuple(images[part]),
                tuple(training),
                tuple(how),
                proposal,
                reference,
            )
        )
    return Plan(
        name=name,
        canvas=canvas,
        pupil_midpoint=pupil_midpoint or (round(measured_mid[0], 1), round(measured_mid[1], 1)),
        neutral_pupil=neutral_pupil,
        split_eyes=split_at,
        heads=drawings.heads,
        parts=tuple(parts),
    )


def _split_of(images: list[npt.NDArray[np.uint8]], split: str | int) -> int | None:
    """``split_eyes``'s x: "auto" when every eyes drawing has a clear gap between the
    eyes (``split_column``), "yes" the middle (or the gap), "no" None; an int: that x."""
    if isinstance(split, int):
        return split
    if split == "no":
        return None
    columns = [split_column(ink_mask(image)) for image in images]
    union = np.zeros(images[0].shape[:2], dtype=bool)
    for image in images:
        union |= ink_mask(image)
    common = split_column(union)
    if split == "yes":
        return common if common is not None else images[0].shape[1] // 2
    return common if all(c is not None for c in columns) else None


def _number(value: float, digits: int = 2) -> str:
    text = f"{value:.{digits}f}"
    return "0." + "0" * digits if text == "-0." + "0" * digits else text


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def manifest_text(plan: Plan, files: dict[tuple[str, str], str], source: str) -> str:
    """``artset.toml`` for ``plan``; ``files`` maps (part or "heads", name) to its image."""
    mx, my = plan.pupil_midpoint
    nx, ny = plan.neutral_pupil
    region = {p.name: p.region for p in plan.parts}
    lines = [
        f"# Proposed by `inkface artset annotate` from {source}: check the control lines",
        "# (the check sheet), adjust them here, then recompute the dense correspondence:",
        "# python -m inkface.authoring.correspondence THIS_FOLDER",
        "format = 1",
        "",
        "[meta]",
        f"name = {_quote(plan.name)}",
        'style = "annotated drawings"',
        'author = "(the artist; annotated by inkface artset annotate)"',
        'licence = "(the artist\'s)"',
        f"canvas = [{plan.canvas[0]}, {plan.canvas[1]}]",
        "",
        "[layout]",
        f"pupil_midpoint = [{_number(mx, 1)}, {_number(my, 1)}]",
        f"neutral_pupil = [{_number(nx, 3)}, {_number(ny, 3)}]",
        f"eyes = [{', '.join(str(v) for v in region['eyes'])}]",
        f"mouth = [{', '.join(str(v) for v in region['mouths'])}]",
    ]
    if plan.split_eyes is not None:
        lines.append(f"split_eyes = {plan.split_eyes}")
    for head in plan.heads:
        lines += [
            "",
            "[[heads]]",
            f"name = {_quote(head.name)}",
            f"image = {_quote(files['heads', head.name])}",
        ]
    for part in plan.parts:
        for k, picture in enumerate(part.pictures):
            lines += ["", f"[[{part.name}]]", f"name = {_quote(picture.name)}"]
            lines.append(f"image = {_quote(files[part.name, picture.name])}")
            if picture.image.shape[:2] != part.images[k].shape[:2]:  # a canvas-sized layer
                lines.append(f"crop = [{', '.join(str(v) for v in part.region)}]")
            how = part.training_from[k]
            lines.append(
                f"training = [{', '.join(_number(v, 3) for v in part.training[k])}]  # {how}"
            )
            rows = [
                f"  [[{_number(p[0])}, {_number(p[1])}], [{_number(q[0])}, {_number(q[1])}]],"
                f"  # {n}"
                for n, (p, q) in enumerate(part.proposal.lines[k])
            ]
            lines += ["lines = [", *rows, "]"]
    return "\n".join(lines) + "\n"


# -- heads that cover the parts ----------------------------------------------------------------

FEATHER = 14.0
"""Pixels of the head mask's alpha ramp inside each region's edge (as the bundled sets)."""


def covers(head: npt.NDArray[np.uint8], region: Box) -> bool:
    """Whether the head is mostly opaque over the middle of ``region`` (the part would
    not show through it)."""
    x, y, w, h = region
    middle = head[y + h // 4 : y + h - h // 4, x + w // 4 : x + w - w // 4, 3]
    return bool(middle.size) and float((middle > 128).mean()) > 0.5


def hole_mask(canvas: tuple[int, int], regions: list[Box]) -> npt.NDArray[np.uint8]:
    """(H, W, 4) grey mask: 0 well inside each region, rising to 255 at its edge over
    ``FEATHER`` px (a rounded rectangle and a smooth step, like the bundled sets' holes)."""
    width, height = canvas
    keep = np.ones((height, width), np.float64)
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float64) + 0.5
    for rx, ry, rw, rh in regions:
        cx, cy = rx + rw / 2, ry + rh / 2
        radius = min(rw, rh) * 0.35
        qx = np.abs(xs - cx) - (rw / 2 - radius)
        qy = np.abs(ys - cy) - (rh / 2 - radius)
        outside = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0)) + np.minimum(np.maximum(qx, qy), 0)
        step = np.clip((radius - outside) / FEATHER, 0.0, 1.0)
        keep *= 1.0 - step * step * (3 - 2 * step)
    grey = np.floor(keep * 255 + 0.5).astype(np.uint8)
    return np.dstack([grey, grey, grey, np.full_like(grey, 255)])


def skin_colour(head: npt.NDArray[np.uint8], region: Box) -> tuple[int, int, int]:
    """The head's median colour over ``region`` (where it is opaque): what a transparent
    part drawing is put on (``fill``)."""
    x, y, w, h = region
    patch = head[y : y + h, x : x + w]
    opaque = patch[..., 3] > 128
    pixels = patch[opaque][:, :3] if opaque.any() else np.array([[255, 255, 255]])
    r, g, b = (int(v) for v in np.median(pixels, axis=0))
    return r, g, b


def transparent(images: tuple[npt.NDArray[np.uint8], ...]) -> bool:
    """Whether a part's drawings are see-through (strokes on a transparent layer)."""
    return any(float((image[..., 3] < 250).mean()) > 0.05 for image in images)


# -- writing the set ---------------------------------------------------------------------------

SHEET = "annotate.png"
"""The check sheet's file name in the output folder (unless --sheet says otherwise)."""
_PARTIAL = ".annotate-partial.toml"  # the manifest while the correspondence is computed
_MASK = "annotate_head_mask.png"


def _file_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "_", text).strip("_") or "drawing"


def write_set(
    plan: Plan,
    output: Path,
    source: str,
    *,
    dense: bool = True,
    sheet: Path | None = None,
    grid: tuple[int, int] = (6, 4),
) -> dict[str, object]:
    """Write ``plan`` as an art set into ``output``: the images it lacks, the head mask
    and part fills when the parts are see-through layers, ``correspondence.npz``, the
    check sheet, and ``artset.toml`` last (renamed into place once all the rest is there).
    Returns what the report prints."""
    output.mkdir(parents=True, exist_ok=True)
    files: dict[tuple[str, str], str] = {}
    for head in plan.heads:
        files["heads", head.name] = head.file or _written(
            output, f"head_{_file_name(head.name)}.png", head.image
        )
    cropped_parts = []
    for part in plan.parts:
        prefix = "eyes" if part.name == "eyes" else "mouth"
        pictures = []
        for k, picture in enumerate(part.pictures):
            if picture.file is None:  # from a layered file: written cropped to the region
                image = part.images[k]
                file = _written(output, f"{prefix}_{_file_name(picture.name)}.png", image)
                picture = Picture(picture.name, image, file)
            files[part.name, picture.name] = picture.file or ""
            pictures.append(picture)
        cropped_parts.append(replace_pictures(part, tuple(pictures)))
    plan = Plan(**{**plan.__dict__, "parts": tuple(cropped_parts)})
    extra = _see_through_fixes(plan, output, files)
    text = manifest_text(plan, files, source)
    text = _with_extras(text, extra)
    partial = output / _PARTIAL
    write_atomic(partial, text.encode("utf-8"), "manifest", durable=False)
    try:
        artset = load_artset(partial)
        if dense:
            _write_dense(plan, artset)
            artset = load_artset(partial)
        sheet_path = sheet or output / SHEET
        write_png(sheet_path, check_sheet(plan, artset, grid), what="check sheet")
        os.replace(partial, output / MANIFEST)
    finally:
        partial.unlink(missing_ok=True)
    return {
        "artset": str(output),
        "sheet": str(sheet_path),
        "dense": dense,
        "canvas": list(plan.canvas),
        "pupil_midpoint": list(plan.pupil_midpoint),
        "split_eyes": plan.split_eyes,
        "parts": {
            part.name: {
                "region": list(part.region),
                "reference": part.pictures[part.reference].name,
                "drawings": [p.name for p in part.pictures],
                "training_from": list(part.training_from),
                "lines": int(part.proposal.lines.shape[1]),
                "proposed": part.proposal.proposed,
                "flows": list(part.proposal.flows),
                "method": part.proposal.method,
                "candidates": part.proposal.ghosts,
                "judged": part.proposal.judged,
            }
            for part in plan.parts
        },
        "warnings": [str(w) for w in artset.warnings],
    }


def _write_dense(plan: Plan, artset: ArtSet) -> None:
    """``correspondence.npz`` for ``artset`` (as ``write_correspondence``), taking a part's
    flows from its proposal when the dense step already judged exactly its lines."""
    known = {p.name: p.proposal.dense for p in plan.parts if p.proposal.dense is not None}
    drawn = artset.drawn_parts
    usable = {p.name: known[p.name] for p in drawn if p.name in known and _same_as_plan(p, plan)}
    write_correspondence(artset, known=usable)


def _same_as_plan(part: Part, plan: Plan) -> bool:
    """Whether the loaded ``part`` has exactly the pixels and lines its plan judged."""
    planned = next((p for p in plan.parts if p.name == part.name), None)
    if planned is None or len(planned.images) != len(part.drawings):
        return False
    lines = np.asarray(planned.proposal.lines, dtype=np.float32)
    return bool(np.array_equal(lines, part.lines)) and all(
        np.array_equal(image, drawing.image)
        for image, drawing in zip(planned.images, part.drawings, strict=True)
    )


def replace_pictures(part: PartPlan, pictures: tuple[Picture, ...]) -> PartPlan:
    return PartPlan(**{**part.__dict__, "pictures": pictures})


def _written(folder: Path, name: str, image: npt.NDArray[np.uint8]) -> str:
    write_png(folder / name, image, what="drawing", compress_level=9)
    return name


def _see_through_fixes(
    plan: Plan, output: Path, files: dict[tuple[str, str], str]
) -> dict[str, list[str]]:
    """Manifest lines to add per entry ("heads"/part name): a head mask with holes when a
    head covers a part's region, a ``fill`` of the head's skin for see-through drawings."""
    extra: dict[str, list[str]] = {}
    regions = [part.region for part in plan.parts]
    if any(covers(head.image, region) for head in plan.heads for region in regions):
        _written(output, _MASK, hole_mask(plan.canvas, regions))
        extra["heads"] = [f'mask = "{_MASK}"']
    for part in plan.parts:
        if transparent(part.images):
            r, g, b = skin_colour(plan.heads[0].image, part.region)
            extra[part.name] = [f"fill = [{r}, {g}, {b}]"]
    return extra


def _with_extras(text: str, extra: dict[str, list[str]]) -> str:
    """``text`` with each entry's extra lines after its ``image = ...`` line."""
    out: list[str] = []
    table = None
    for line in text.splitlines():
        if line.startswith("[["):
            table = line.strip("[]")
        out.append(line)
        if line.startswith("image = ") and table in extra:
            out += extra[table]
    return "\n".join(out) + "\n"


def check_sheet(plan: Plan, artset: ArtSet, grid: tuple[int, int]) -> npt.NDArray[np.uint8]:
    """(H, W, 3) RGB: every drawing (twice its size) with its lines drawn and numbered, and
    each part's in-between grid (``preview.inbetween_grid``)."""
    blocks = [
        preview.text_block(f"{plan.name}: proposed control lines (annotate)", 3),
        preview.text_block(
            "one colour and number per line: the same number must sit on the same feature "
            "in every drawing of a part",
            2,
        ),
    ]
    for part in artset.drawn_parts:
        blocks.append(
            preview.text_block(
                f"{part.name}: {len(part.drawings)} drawings, {part.lines.shape[1]} lines", 2
            )
        )
        tiles = [preview.labelled(_numbered_tile(d.image, d.lines), d.name) for d in part.drawings]
        blocks.append(preview.row(tiles))
    for part in artset.parts:
        blocks.append(preview.text_block(f"{part.name}: in-betweens across the PCA plane", 2))
        blocks.append(preview.inbetween_grid(part, grid))
    return preview.to_uint8(preview.stack(blocks))


def _numbered_tile(
    image: npt.NDArray[np.uint8], lines: npt.NDArray[np.float32], scale: int = 2
) -> npt.NDArray[np.float32]:
    tile = preview.over_colour(
        image.astype(np.float32) / 255.0, (1.0, 1.0, 1.0), premultiplied=False
    )
    tile = preview.resize(tile, tile.shape[0] * scale)
    scaled = np.asarray(lines, np.float64) * scale
    preview.draw_lines(tile, scaled)
    for n, (p, q) in enumerate(scaled):
        label = preview.text_block(str(n), 1, colour=preview.line_colour(n, len(scaled)))
        x, y = int((p[0] + q[0]) / 2) + 2, int((p[1] + q[1]) / 2) + 2
        h, w = label.shape[:2]
        if x >= 0 and x + w <= tile.shape[1] and y >= 0 and y + h <= tile.shape[0]:
            tile[y : y + h, x : x + w] = label
    return tile


# -- the command ---------------------------------------------------------------------------------


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "source",
        type=Path,
        metavar="DIR|FILE.ora|FILE.psd",
        help="a folder of drawings (head*.png, eyes_NAME.png, mouth_NAME.png) or a layered "
        "file; see docs/annotate.md",
    )
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        metavar="DIR",
        help="where the set goes (default: the folder itself; for a layered file, a folder "
        "beside it named after it)",
    )
    parser.add_argument("--force", action="store_true", help="replace an existing artset.toml")
    parser.add_argument("--name", help="the set's name (default: the output folder's name)")
    parser.add_argument(
        "--pupil-midpoint",
        metavar="X,Y",
        help="canvas pixels between the pupils (default: measured from the neutral eyes)",
    )
    parser.add_argument(
        "--neutral-pupil",
        metavar="X,Y",
        default="0.5,0.45",
        help="where the neutral face's pupil midpoint is in the camera frame (default 0.5,0.45)",
    )
    parser.add_argument(
        "--split-eyes",
        choices=("auto", "yes", "no"),
        default="auto",
        help="[layout] split_eyes: auto = when the eyes drawings have a clear gap between the eyes",
    )
    parser.add_argument(
        "--lines",
        type=int,
        default=MAX_PROPOSED,
        metavar="N",
        help=f"control lines proposed per part at most (default {MAX_PROPOSED})",
    )
    parser.add_argument(
        "--sheet", type=Path, metavar="PNG", help=f"check sheet (default OUT/{SHEET})"
    )
    parser.add_argument(
        "--no-dense",
        action="store_true",
        help="skip the dense correspondence (a quick look; the line candidate is chosen as "
        "with --quick)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="choose each part's line candidate by its in-betweens by the lines alone, not "
        "after the dense correspondence (much faster, often a little more ghosting)",
    )
    parser.add_argument(
        "--candidates",
        type=int,
        default=DENSE_CANDIDATES,
        metavar="N",
        help="line candidates per part judged after the dense correspondence, the best N by "
        f"the lines alone (default {DENSE_CANDIDATES}; each costs about one dense "
        "correspondence of the part)",
    )
    parser.add_argument("--json", action="store_true", help="print the report as one JSON object")


def run(args: argparse.Namespace) -> int:
    report = annotate(
        args.source,
        args.output,
        force=args.force,
        name=args.name,
        pupil_midpoint=_pair(args.pupil_midpoint, "--pupil-midpoint"),
        neutral_pupil=_pair(args.neutral_pupil, "--neutral-pupil") or (0.5, 0.45),
        split=args.split_eyes,
        budget=args.lines,
        dense=not args.no_dense,
        sheet=args.sheet,
        top=0 if args.quick or args.no_dense else args.candidates,
        progress=_to_stderr,
    )
    if args.json:
        print(json.dumps(report))
        return 0
    parts = cast(dict[str, dict[str, object]], report["parts"])
    summary = ", ".join(
        f"{name}: {info['lines']} lines, {len(cast(list[str], info['drawings']))} drawings"
        for name, info in parts.items()
    )
    print(f"{report['artset']}: art set written ({summary})")
    print(
        f"check sheet: {report['sheet']}; "
        f"check and adjust the lines in {report['artset']}/{MANIFEST}"
    )
    return 0


def _to_stderr(message: str) -> None:
    print(f"annotate: {message}", file=sys.stderr, flush=True)


def _pair(text: str | None, option: str) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise AnnotateError(f"{option} {text!r} is not X,Y (two numbers)") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise AnnotateError(f"{option} {text!r}: both numbers must be finite")
    return x, y


def annotate(
    source: Path,
    output: Path | None = None,
    *,
    force: bool = False,
    name: str | None = None,
    pupil_midpoint: tuple[float, float] | None = None,
    neutral_pupil: tuple[float, float] = (0.5, 0.45),
    split: str | int = "auto",
    budget: int = MAX_PROPOSED,
    dense: bool = True,
    sheet: Path | None = None,
    top: int = DENSE_CANDIDATES,
    progress: Callable[[str], None] | None = None,
) -> dict[str, object]:
    """Read the drawings at ``source``, propose the set and write it (``write_set``).
    ``top``: line candidates judged by the dense step per part (0, or not ``dense``: the
    quick choice); ``progress``: told what is being done (the dense step takes minutes)."""
    if not 1 <= budget <= MAX_LINES:
        raise AnnotateError(f"--lines is {budget}, it must be 1..{MAX_LINES}")
    if not 0 <= top <= 16:
        raise AnnotateError(f"--candidates is {top}, it must be 0..16")
    layered = source.suffix.lower() in (".ora", ".psd") and not source.is_dir()
    target = output or (source.with_suffix("") if layered else source)
    if (target / MANIFEST).exists() and not force:
        raise AnnotateError(f"{target / MANIFEST} exists: give --force to replace it")
    if target.exists() and not target.is_dir():
        raise AnnotateError(f"cannot write art set {target}: it is a file, not a folder")
    if not target.parent.is_dir():
        raise AnnotateError(f"cannot write art set {target}: folder {target.parent} does not exist")
    if sheet is not None:
        check_output(sheet, "check sheet")
    if layered:
        drawings = from_layered(source)
    else:
        drawings = read_folder(source)
        if output is not None and output.resolve() != source.resolve():
            drawings = _without_files(drawings)
    plan = plan_set(
        drawings,
        name or target.resolve().name,
        pupil_midpoint=pupil_midpoint,
        neutral_pupil=neutral_pupil,
        split=split,
        budget=budget,
        top=top if dense else 0,  # no dense step at all: the quick choice
        progress=progress,
    )
    report = write_set(plan, target, source.name, dense=dense, sheet=sheet)
    if layered:
        report["source"] = "layered"
    return report


def _without_files(drawings: Drawings) -> Drawings:
    """The drawings as pictures to write (the set goes to another folder than theirs)."""

    def strip(pictures: tuple[Picture, ...]) -> tuple[Picture, ...]:
        return tuple(Picture(p.name, p.image) for p in pictures)

    return Drawings(
        drawings.source,
        strip(drawings.heads),
        {part: strip(pictures) for part, pictures in drawings.parts.items()},
    )


def from_layered(path: Path) -> Drawings:
    """The drawings of a layered file (``layered.read_layered``)."""
    if not path.is_file():
        raise AnnotateError(f"{path}: no such file")
    found = read_layered(path)
    if found.ignored:
        logger.info("%s: ignored layers: %s", path, ", ".join(found.ignored))

    def pictures(items: list[tuple[str, npt.NDArray[np.uint8]]]) -> tuple[Picture, ...]:
        return tuple(Picture(name, image) for name, image in items)

    return check_drawings(
        Drawings(
            str(path),
            pictures(found.heads),
            {"eyes": pictures(found.eyes), "mouths": pictures(found.mouths)},
        )
    )


# -- the comparison with hand-placed lines (``python -m inkface.authoring.annotate``) ---------


def export_drawings(artset: ArtSet, folder: Path, full_canvas: bool = True) -> None:
    """Write ``artset``'s drawings as an annotate input folder, without its lines:
    ``head_NAME.png``, ``eyes_NAME.png``, ``mouth_NAME.png``; part drawings as
    canvas-sized layers (``full_canvas``) or cropped to their regions."""
    folder.mkdir(parents=True, exist_ok=True)
    width, height = artset.meta.canvas
    for head in artset.heads:
        stem = head.name if head.name.startswith("head") else f"head_{head.name}"
        write_png(folder / f"{_file_name(stem)}.png", head.image, compress_level=1)
    layout = artset.layout
    for part, prefix, region in (
        (artset.eyes, "eyes", layout.eyes),
        (artset.mouths, "mouth", layout.mouth),
    ):
        for drawing in part.drawings:
            image = drawing.image
            if full_canvas:
                image = np.zeros((height, width, 4), np.uint8)
                image[region.y : region.y + region.height, region.x : region.x + region.width] = (
                    drawing.image
                )
            write_png(folder / f"{prefix}_{_file_name(drawing.name)}.png", image, compress_level=1)


def compare_with_hand(
    name: str,
    work: Path,
    budget: int = MAX_PROPOSED,
    reuse: bool = False,
    top: int = DENSE_CANDIDATES,
    progress: Callable[[str], None] | None = None,
) -> dict[str, object]:
    """``ghost_ink`` of a bundled set with its hand-placed lines against the same drawings
    annotated from scratch (exported without lines, as canvas-sized layers), both with
    their dense correspondence computed now by the same code (``inkface bench morph``'s
    ``ghost_figures``, per rendered part; lower is better). The annotated set is given
    the hand set's ``split_eyes``, so both render the same parts. ``reuse``: keep the
    sets an earlier call left in ``work`` (their correspondence included). The annotated
    eyes' sides choose their lines apart at the hand set's split (``top``: candidates
    judged by the dense step, ``annotate``'s)."""
    from inkface.bench.morph import ghost_figures  # the benchmark, only for this report

    hand_dir, drawings_dir = work / f"{name}-hand", work / f"{name}-annotated"
    done = ".compared"  # written once a set's correspondence is computed by this code
    source = load_artset(name)
    if not (reuse and (hand_dir / done).is_file()):
        shutil.copytree(source.root, hand_dir, dirs_exist_ok=True)
        write_correspondence(load_artset(hand_dir))
        (hand_dir / done).write_text("")
    hand_set = load_artset(hand_dir)
    report: dict[str, object] = {}
    if not (reuse and (drawings_dir / done).is_file()):
        export_drawings(source, drawings_dir)
        split = hand_set.layout.split_eyes
        report = annotate(
            drawings_dir,
            force=True,
            split="no" if split is None else split,
            budget=budget,
            top=top,
            progress=progress,
        )
        (drawings_dir / done).write_text("")
    _split_like(drawings_dir / MANIFEST, hand_set.layout.split_eyes)
    hand = ghost_figures(hand_set)
    auto = ghost_figures(load_artset(drawings_dir))
    paths: dict[str, dict[str, dict[str, float]]] = {}
    for path in hand:
        paths[path] = {}
        for part in hand[path]:
            paths[path][part] = {
                "hand": hand[path][part],
                "annotate": auto[path][part],
                "difference": auto[path][part] - hand[path][part],
            }
    worst = max(entry["difference"] for entry in paths["default"].values())
    return {
        "artset": name,
        "ghost_ink": paths,
        "worst_difference_default": worst,
        "within_0.01": worst <= 0.01,
        "annotate": report.get("parts"),
    }


def _split_like(manifest: Path, split: int | None) -> None:
    """Give an annotated manifest ``split_eyes = split`` (or none), in its [layout]."""
    lines = [
        line for line in manifest.read_text().splitlines() if not line.startswith("split_eyes")
    ]
    if split is not None:
        at = next(i for i, line in enumerate(lines) if line.startswith("mouth = ["))
        lines.insert(at + 1, f"split_eyes = {split}")
    write_atomic(manifest, ("\n".join(lines) + "\n").encode("utf-8"), "manifest", durable=False)


def main(argv: list[str] | None = None) -> int:
    """``python -m inkface.authoring.annotate SET...``: ``compare_with_hand`` per set, one
    JSON object per line."""
    parser = argparse.ArgumentParser(
        prog="python -m inkface.authoring.annotate",
        description="ghost_ink of bundled sets: hand-placed lines vs inkface artset annotate",
    )
    parser.add_argument("sets", nargs="+", help="installed set names (ink, blue, wavy, monster)")
    parser.add_argument("--work", type=Path, help="keep the sets made here (default: a temp dir)")
    parser.add_argument("--lines", type=int, default=MAX_PROPOSED, help="annotate's --lines")
    parser.add_argument("--reuse", action="store_true", help="keep the sets made in --work")
    parser.add_argument(
        "--candidates", type=int, default=DENSE_CANDIDATES, help="annotate's --candidates"
    )
    parser.add_argument("--quick", action="store_true", help="annotate's --quick")
    args = parser.parse_args(argv)
    top = 0 if args.quick else args.candidates
    with tempfile.TemporaryDirectory(prefix="inkface-annotate-") as temp:
        work = args.work or Path(temp)
        work.mkdir(parents=True, exist_ok=True)
        for name in args.sets:
            result = compare_with_hand(name, work, args.lines, args.reuse, top, _to_stderr)
            print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
