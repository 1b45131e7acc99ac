"""Dense correspondence between an art set's drawings, at authoring time (OpenCV).

``python -m inkface.authoring.correspondence SET...`` writes ``correspondence.npz``
beside each set's ``artset.toml`` (docs/artsets.md, "Dense correspondence"), which
``receiver.artset`` reads and ``receiver.warp.WarpTables`` turns into warp tables that
carry every stroke of a drawing onto its counterpart instead of cross-dissolving it.

This file knows how to find, for a pair of drawings i < j of a part, the forward map of
drawing i onto drawing j:

1. the seed: the Beier–Neely map of the control lines (lines of i -> lines of j),
   ``receiver.warp.beier_neely``, so the big moves the artist marked are right;
2. the stroke images: each drawing's darkness below its paper (the median luminance),
   normalised, blurred a little so thin strokes overlap before they match;
3. the residual: drawing j's stroke image pulled back through the seed, then dense
   optical flow R from i's strokes to it; the forward map is F(X) = R(X) + seed(X + R(X));
   the flow is each of ``FLOW_METHODS`` (OpenCV's DIS, Farneback and DeepFlow) and none
   (the seed alone), each found both ways (i onto j, and j onto i then inverted), and
   every candidate is blurred by ``SMOOTH_SIGMA`` (where a drawing has no ink the flow is
   arbitrary, yet it carries the other drawing's strokes there), and the pair keeps,
   among those that fold or collapse at most ``MAX_FOLDED`` of the drawing (else the
   in-betweens tear strokes apart), the one whose in-betweens at alpha = 0.25, 0.5 and
   0.75, drawn on the cells of 4. through the renderers' mesh with the "ink" blend they
   draw (``receiver.reference.blend_samples``), come out best (``in_between_figure``:
   extra ink, i.e. double lines, plus half-strength ghost; ``pair_judge``);
4. on a grid of ``STRIDE``-pixel cells (the mean of each cell), refined so that ink
   lands on ink (``inkface.authoring._corr_refine``: optical flow between the two
   drawings as the in-between carries them, each step kept only where it lowers that
   figure; ``pair_cells``); stored as float16. A split set's eyes are judged through
   two meshes side by side, as they are drawn (``judging_mesh``).

It knows nothing about rendering; the receiver never imports it (nor cv2).
"""

from __future__ import annotations

import argparse
import functools
import io
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from inkface.authoring._corr_refine import Judge, refine
from inkface.protocol import write_atomic
from inkface.receiver.artset import (
    CORRESPONDENCE,
    MANIFEST,
    ArtSet,
    Part,
    correspondence_digest,
    load_artset,
)
from inkface.receiver.reference import (
    pixel_centres,
    premultiply,
)
from inkface.receiver.warp import beier_neely, invert_flow

__all__ = [
    "FLOW_METHODS",
    "GHOST_CAP",
    "STRICT_GHOST_WEIGHT",
    "STRIDE",
    "candidate_flow",
    "extra_ink",
    "ghost_excess",
    "main",
    "in_between_figure",
    "pair_cells",
    "pair_flow",
    "pair_judge",
    "part_ghost",
    "part_flows",
    "stroke_image",
    "write_correspondence",
]

STRIDE = 4
"""Pixels per side of a stored flow cell."""
_BLUR_SIGMA = 1.5  # pixels: how far a stroke spreads before matching
SMOOTH_SIGMA = 3.0
"""Pixels: every candidate flow is blurred this much (the mesh's cells are 4-8 px)."""
MAX_FOLDED = 0.02
"""A flow folding more than this fraction of the drawing is not a candidate (``_folded``)."""
_MIN_AREA = 0.05  # Jacobian determinant under which the map counts as folded
_MESH = (32, 32)  # the renderers' mesh (WarpTables' default), for judging the candidates
FLOW_METHODS = ("dis", "farneback", "deepflow", "seed")
"""The residual flows tried per pair ("seed": none, the control lines' map alone)."""
INK = 0.10
"""Darkness (fraction of full) from which a pixel counts as ink, for ``ghost_excess``."""
HALF = (0.25, 0.75)
"""Half-strength ink: this range of full darkness."""
GHOST_CAP = 0.02
"""A part whose pairs' mean ``ghost_excess`` (``part_ghost``) is above this is found again
with the ghost weighing more (``part_flows``): issue 21 bounds it at 0.03 per part."""
STRICT_GHOST_WEIGHT = 5.0
"""How much more the ghost weighs when a part is found again (``part_flows``)."""

Floats = npt.NDArray[np.float32]


def stroke_image(image: npt.NDArray[np.uint8]) -> Floats:
    """(H, W) float32 in [0, 1]: the drawing's darkness below its paper, full ink = 1."""
    rgba = image.astype(np.float32) / 255.0
    over_white = rgba[..., :3] * rgba[..., 3:4] + (1.0 - rgba[..., 3:4])
    luminance = over_white @ np.array([0.299, 0.587, 0.114], dtype=np.float32)
    dark = np.clip(float(np.median(luminance)) - luminance, 0.0, None)
    peak = float(dark.max())
    return np.asarray(dark / peak if peak > 0 else dark, dtype=np.float32)


def _pixel_grid(width: int, height: int) -> npt.NDArray[np.float64]:
    gx, gy = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    return np.stack([gx, gy], axis=-1)


def _remap(image: Floats, positions: npt.NDArray[np.float64]) -> Floats:
    """Sample ``image`` at continuous pixel positions (H, W, 2), bilinear, edge-clamped."""
    maps = (positions - 0.5).astype(np.float32)
    return np.asarray(
        cv2.remap(
            image, maps[..., 0], maps[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
    )


def _to_u8(image: Floats) -> npt.NDArray[np.uint8]:
    blurred = cv2.GaussianBlur(image, (0, 0), _BLUR_SIGMA)
    peak = float(blurred.max())
    scaled = blurred / peak if peak > 0 else blurred
    return np.asarray(np.clip(scaled * 255.0 + 0.5, 0, 255), dtype=np.uint8)


def _residual(method: str, first: Floats, second: Floats) -> npt.NDArray[np.float32]:
    """(H, W, 2) flow R with first(X) ~ second(X + R(X)), by ``method``."""
    a, b = _to_u8(first), _to_u8(second)
    if method == "seed":
        return np.zeros((*first.shape, 2), dtype=np.float32)
    if method == "farneback":
        flow = cv2.calcOpticalFlowFarneback(a, b, None, 0.5, 4, 9, 5, 5, 1.1, 0)
    elif method == "deepflow":
        flow = cv2.optflow.createOptFlow_DeepFlow().calc(a, b, np.zeros((*a.shape, 2), np.float32))
    elif method == "dis":
        dis = cv2.DISOpticalFlow.create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
        dis.setPatchSize(8)
        dis.setPatchStride(2)
        dis.setGradientDescentIterations(64)
        dis.setVariationalRefinementIterations(10)
        dis.setVariationalRefinementAlpha(10.0)
        flow = dis.calc(a, b, np.zeros((*a.shape, 2), np.float32))
    else:
        raise ValueError(f"flow method {method!r}; known: {', '.join(FLOW_METHODS)}")
    return np.asarray(flow, dtype=np.float32)


def candidate_flow(part: Part, i: int, j: int, method: str) -> npt.NDArray[np.float32]:
    """(H, W, 2) float32 forward map of drawing i onto drawing j (per pixel centre): the
    control lines' seed refined by the residual flow ``method``."""
    width, height = part.size
    centres = _pixel_grid(width, height)
    flat = centres.reshape(-1, 2)
    lines = part.lines.astype(np.float64)
    seed = (beier_neely(flat, lines[i], lines[j]) - flat).reshape(height, width, 2)
    first = stroke_image(part.drawings[i].image)
    pulled = _remap(stroke_image(part.drawings[j].image), centres + seed)
    residual = _residual(method, first, pulled).astype(np.float64)
    seed_at = np.stack(
        [_remap(seed[..., k].astype(np.float32), centres + residual) for k in range(2)], axis=-1
    )
    return np.asarray(residual + seed_at, dtype=np.float32)


def pair_flow(
    part: Part, i: int, j: int, mesh: tuple[int, int] = _MESH, ghost_weight: float = 1.0
) -> npt.NDArray[np.float32]:
    """The ``candidate_flow`` of ``FLOW_METHODS`` with the best in-betweens for i -> j
    (``pair_judge``: extra ink and half-strength ghost through the ``mesh``)."""
    judge = pair_judge(part, i, j, mesh, ghost_weight)
    best: tuple[float, npt.NDArray[np.float32]] | None = None
    for method in FLOW_METHODS:
        for raw in (
            candidate_flow(part, i, j, method),
            _inverted(candidate_flow(part, j, i, method)),
        ):
            flow = _smoothed(raw)
            if method != "seed" and _folded(flow) > MAX_FOLDED:
                continue  # tears strokes apart between the ends
            figure = judge.score(_cells(flow, STRIDE))
            if best is None or figure < best[0]:
                best = (figure, flow)
    assert best is not None
    return best[1]


def pair_judge(
    part: Part, i: int, j: int, mesh: tuple[int, int] = _MESH, ghost_weight: float = 1.0
) -> Judge:
    """How the pair i < j's in-betweens come out through the renderers' ``mesh``
    (``_corr_refine.Judge``, scored by ``in_between_figure`` with ``ghost_weight``)."""
    first, second = (
        np.asarray(premultiply(part.drawings[k].image), dtype=np.float32) / np.float32(255)
        for k in (i, j)
    )
    figure = functools.partial(in_between_figure, ghost_weight=ghost_weight)
    return Judge(first, second, part.size, mesh, figure)


def in_between_figure(
    middle: npt.NDArray[np.floating],
    ends: Sequence[npt.NDArray[np.floating]],
    alpha: float,
    ghost_weight: float = 1.0,
) -> float:
    """How badly an in-between at ``alpha`` of two ends is drawn: its ``extra_ink`` against
    the ends' ink areas mixed by alpha, plus (at alpha = 1/2) ``ghost_weight`` times its
    ``ghost_excess`` (when above 0)."""
    figure = extra_ink(middle, ends, (1.0 - alpha, alpha))
    if alpha == 0.5:
        figure += ghost_weight * max(0.0, ghost_excess(middle, ends))
    return figure


def _smoothed(flow: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    """The flow blurred by ``SMOOTH_SIGMA``: where a drawing has no ink the optical flow is
    arbitrary, and it is what carries the other drawing's strokes there."""
    return np.asarray(cv2.GaussianBlur(flow, (0, 0), SMOOTH_SIGMA), dtype=np.float32)


def _folded(flow: npt.NDArray[np.float32], spacing: tuple[float, float] = (1.0, 1.0)) -> float:
    """Fraction of pixels (or cells, ``spacing`` (x, y) pixels apart) where the in-between
    map X -> X + alpha F(X) folds or nearly collapses (Jacobian determinant below
    ``_MIN_AREA``) at alpha = 0.5 or 1."""
    step_y, step_x = spacing[1], spacing[0]
    dfx_dy, dfx_dx = np.gradient(flow[..., 0].astype(np.float64), step_y, step_x)
    dfy_dy, dfy_dx = np.gradient(flow[..., 1].astype(np.float64), step_y, step_x)
    worst = np.zeros(flow.shape[:2], dtype=bool)
    for alpha in (0.5, 1.0):
        area = (1 + alpha * dfx_dx) * (1 + alpha * dfy_dy) - alpha**2 * dfx_dy * dfy_dx
        worst |= area < _MIN_AREA
    return float(worst.mean())


def _inverted(flow: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    """The forward map G^-1 - id of a per-pixel forward map G (j onto i), per pixel."""
    height, width = flow.shape[:2]
    centres = pixel_centres(width, height).reshape(-1, 2)
    source = invert_flow(flow, (width, height), centres, 1.0)
    return np.asarray((source - centres).reshape(height, width, 2), dtype=np.float32)


def _luminance(premultiplied: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
    """Luminance of a premultiplied RGBA image (floats in [0, 1]) over white."""
    over_white = premultiplied[..., :3] + (1.0 - premultiplied[..., 3:4])
    return np.asarray(over_white @ np.array([0.299, 0.587, 0.114], dtype=np.float32))


def _strengths(
    middle: npt.NDArray[np.floating], ends: Sequence[npt.NDArray[np.floating]]
) -> list[npt.NDArray[np.float32]] | None:
    """[middle, *ends] as darkness / full darkness (see ``ghost_excess``); None: no ink."""
    lums = [_luminance(e) for e in ends]
    paper = float(np.median(np.concatenate([lum.ravel() for lum in lums])))
    darks = [np.clip(paper - lum, 0.0, None) for lum in lums]
    full = max(float(d.max()) for d in darks)
    if full <= 0:
        return None
    middle_dark = np.clip(paper - _luminance(middle), 0.0, None)
    return [np.asarray(d / full, dtype=np.float32) for d in (middle_dark, *darks)]


def ghost_excess(
    middle: npt.NDArray[np.floating], ends: Sequence[npt.NDArray[np.floating]]
) -> float:
    """Half-strength ink of an in-between beyond its two ends' (``inkface bench morph``).

    middle and ends: premultiplied RGBA floats in [0, 1], same size. Darkness is the
    luminance (over white) below the paper's, the median luminance of the two ends;
    full darkness the largest darkness of the ends; ink is darkness >= ``INK`` of full,
    half strength ``HALF`` of full. Returns the fraction of the middle's ink at half
    strength minus the mean of the same fraction in the two ends.
    """
    strengths = _strengths(middle, ends)
    if strengths is None:
        return 0.0

    def fraction(strength: npt.NDArray[np.float32]) -> float:
        ink = strength >= INK
        half = ink & (strength >= HALF[0]) & (strength <= HALF[1])
        return float(half.sum() / max(int(ink.sum()), 1))

    first, *rest = (fraction(s) for s in strengths)
    return first - sum(rest) / len(rest)


def extra_ink(
    middle: npt.NDArray[np.floating],
    ends: Sequence[npt.NDArray[np.floating]],
    weights: Sequence[float] | None = None,
) -> float:
    """How much more ink an in-between has than its ends: the middle's ink area (darkness
    >= ``INK`` of full, as ``ghost_excess``) over the mean of the ends' ink areas (or
    their mix by ``weights``, e.g. (1 - alpha, alpha)), minus 1.

    A stroke carried onto its counterpart gives about 0; two misaligned copies of it
    (double lines, whether cross-dissolved or both at full strength) about +1; content
    of one drawing only (a pupil against a closed lid) shows here too when it is kept.
    """
    strengths = _strengths(middle, ends)
    if strengths is None:
        return 0.0
    first, *rest = (float((s >= INK).sum()) for s in strengths)
    mix = [1.0 / len(rest)] * len(rest) if weights is None else list(weights)
    mean = sum(w * area for w, area in zip(mix, rest, strict=True))
    return first / mean - 1.0 if mean > 0 else 0.0


def _cells(flow: npt.NDArray[np.float32], stride: int) -> npt.NDArray[np.float32]:
    """Mean of each stride x stride cell (a partial last cell: its own pixels)."""
    height, width = flow.shape[:2]
    rows, cols = -(-height // stride), -(-width // stride)
    return np.asarray(
        cv2.resize(flow, (cols, rows), interpolation=cv2.INTER_AREA), dtype=np.float32
    )


def part_flows(
    part: Part, stride: int = STRIDE, mesh: tuple[int, int] = _MESH
) -> npt.NDArray[np.float32]:
    """(D (D - 1) / 2, h, w, 2) float32: every pair i < j's map per cell, ``pair_flow``
    refined so that ink lands on ink (``pair_cells``). Where that leaves the part's mean
    half-strength ghost (``part_ghost``) above ``GHOST_CAP``, every pair is found again
    with the ghost weighing ``STRICT_GHOST_WEIGHT`` times as much."""
    count = len(part.drawings)
    pairs = [(i, j) for i in range(count) for j in range(i + 1, count)]
    if not pairs:
        width, height = part.size
        return np.zeros((0, -(-height // stride), -(-width // stride), 2), dtype=np.float32)
    flows = np.stack([pair_cells(part, i, j, stride, mesh) for i, j in pairs])
    if part_ghost(part, flows, mesh) > GHOST_CAP:
        strict = STRICT_GHOST_WEIGHT
        flows = np.stack([pair_cells(part, i, j, stride, mesh, strict) for i, j in pairs])
    return flows


def part_ghost(part: Part, flows: npt.NDArray[np.float32], mesh: tuple[int, int] = _MESH) -> float:
    """The mean ``ghost_excess`` over the part's pairs of their in-betweens at alpha = 1/2
    through the ``mesh`` with the "ink" blend, for ``flows`` (``part_flows``' layout)."""
    count = len(part.drawings)
    pairs = [(i, j) for i in range(count) for j in range(i + 1, count)]
    figures = []
    for (i, j), cells in zip(pairs, flows, strict=True):
        judge = pair_judge(part, i, j, mesh)
        middle = judge.middle(np.asarray(cells, dtype=np.float32), 0.5)
        figures.append(ghost_excess(middle, [judge.first, judge.second]))
    return float(np.mean(figures)) if figures else 0.0


def pair_cells(
    part: Part,
    i: int,
    j: int,
    stride: int = STRIDE,
    mesh: tuple[int, int] = _MESH,
    ghost_weight: float = 1.0,
) -> npt.NDArray[np.float32]:
    """(h, w, 2) the map of drawing i onto drawing j on ``stride``-pixel cells: the
    ``pair_flow``, then the chamfer steps of ``_corr_refine.refine`` that improve its
    in-betweens (strokes pulled onto their counterparts)."""
    cells = _cells(pair_flow(part, i, j, mesh, ghost_weight), stride)
    inks = [stroke_image(part.drawings[k].image) for k in (i, j)]
    rows, cols = cells.shape[:2]
    spacing = (part.size[0] / cols, part.size[1] / rows)

    def tears(candidate: npt.NDArray[np.float32]) -> bool:
        return _folded(candidate, spacing) > MAX_FOLDED

    judge = pair_judge(part, i, j, mesh, ghost_weight)
    return refine(cells, judge, inks[0], inks[1], tears)


def judging_mesh(split: bool) -> tuple[int, int]:
    """The renderers' mesh over a part as drawn: ``split`` (a split set's whole eyes
    drawing) two halves of the usual mesh each, side by side."""
    return (_MESH[0], 2 * _MESH[1]) if split else _MESH


def _judging_mesh(artset: ArtSet, part: Part) -> tuple[int, int]:
    return judging_mesh(part.name == "eyes" and artset.layout.split_eyes is not None)


def write_correspondence(
    artset: ArtSet,
    stride: int = STRIDE,
    known: Mapping[str, npt.NDArray[np.float32]] | None = None,
) -> Path:
    """Compute every part's flows and write ``correspondence.npz`` beside the manifest
    (a split set's ``eyes`` on its whole drawings: ``ArtSet.drawn_parts``). ``known``:
    flows already computed (``part_flows``) for parts of these names, used as they are."""
    arrays: dict[str, npt.NDArray[np.generic]] = {}
    for part in artset.drawn_parts:
        if len(part.drawings) > 1:
            flows = (known or {}).get(part.name)
            if flows is None:
                flows = part_flows(part, stride, _judging_mesh(artset, part))
            arrays[part.name] = flows.astype(np.float16)  # 0.06 px at 100
            digest = np.frombuffer(correspondence_digest(part), dtype=np.uint8)
            arrays[f"{part.name}_source"] = digest
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)  # type: ignore[arg-type]
    path = artset.root / CORRESPONDENCE
    write_atomic(path, buffer.getvalue(), "dense correspondence")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m inkface.authoring.correspondence",
        description=f"write {CORRESPONDENCE} (dense correspondence) beside each set's {MANIFEST}",
    )
    parser.add_argument("sets", nargs="+", help="installed set names or set folders")
    parser.add_argument("--stride", type=int, default=STRIDE, help="pixels per stored cell")
    args = parser.parse_args(argv)
    for name in args.sets:
        path = write_correspondence(load_artset(name), args.stride)
        print(f"{name}: {path} ({path.stat().st_size / 1024:.0f} KiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
