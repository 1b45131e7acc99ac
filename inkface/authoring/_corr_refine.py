"""Refining a pair's dense correspondence so that ink lands on ink (issue 21).

This file knows how to take a forward map F of drawing i onto drawing j, stored on flow
cells as ``receiver.warp`` reads it, and pull each stroke of the in-between onto its
counterpart: optical flow between the two drawings as the in-between carries them,
judged by the in-betweens the renderers draw through their mesh with the "ink" blend.

One step, for the current map:

1. both drawings' ink (``stroke_image``), carried to the in-between at alpha = 1/2
   through the renderers' mesh (drawing i at S(Y), the X with X + F(X) / 2 = Y; drawing
   j at T(Y) = S(Y) + F(S(Y)));
2. the correction r at the mid-point, drawing i's ink at Y meeting drawing j's at
   Y + r(Y): DIS optical flow between the two (blurred), each vector clamped to
   ``reach`` pixels, so a stroke with no counterpart near (a pupil against a closed lid,
   a mouth's dark inside) is not dragged onto a far stroke, then blurred by ``spread``;
3. the new map X -> T(Y + r(Y)) - X, Y = X + F(X) / 2: both ends move toward each other,
   each by half, so the two strokes meet where the in-between draws them;
4. kept only while it lowers ``Judge.score`` (the in-betweens' extra ink and ghost at
   ``ALPHAS``) and folds at most the allowed fraction of the drawing (``refine``).

Steps run coarse to fine (``STEPS``), each from the best map so far. A chamfer step
(centre lines pulled onto the nearest counterpart's) was tried in place of the flow: it
lowered the figures about a third as much.

It knows nothing of files, control lines or the optical flows the map started from.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from inkface.receiver.reference import blend_samples, pixel_centres, sample_crisp
from inkface.receiver.warp import flow_at, invert_flow, mesh_field, mesh_grid

__all__ = ["ALPHAS", "STEPS", "Judge", "refine"]

Floats = npt.NDArray[np.float32]
Field = npt.NDArray[np.float64]

ALPHAS = (0.25, 0.5, 0.75)
"""The in-betweens a map is judged by (``Judge``)."""
STEPS: tuple[tuple[float, float], ...] = (
    (6.0, 2.0),
    (5.0, 1.5),
    (4.0, 1.5),
    (3.0, 1.0),
    (3.0, 1.0),
)
"""(reach, spread) pixels of each step, coarse to fine: the optical flow between the two
drawings' ink at the in-between is clamped to reach and blurred by spread."""


@dataclass(frozen=True)
class Judge:
    """How one pair's in-betweens come out through the renderers' mesh, per map.

    first, second: the two drawings, premultiplied RGBA floats in [0, 1]; size (W, H);
    mesh: (rows, columns) of the renderers' mesh over the drawing; figure(middle, ends,
    alpha): how bad the in-between at ``alpha`` is (lower is better).
    """

    first: Floats
    second: Floats
    size: tuple[int, int]
    mesh: tuple[int, int]
    figure: Callable[[Floats, Sequence[Floats], float], float]

    def middle(self, cells: Floats, alpha: float) -> Floats:
        """The in-between at ``alpha`` of the map ``cells`` through the mesh, ink blend."""
        at_source, at_target = _read_at(cells, self.size, self.mesh, alpha)
        drawn = [sample_crisp(self.first, at_source), sample_crisp(self.second, at_target)]
        return blend_samples(drawn, [1.0 - alpha, alpha])

    def score(self, cells: Floats) -> float:
        """The mean ``figure`` of the in-betweens at ``ALPHAS``: lower is better."""
        ends = [self.first, self.second]
        figures = [self.figure(self.middle(cells, alpha), ends, alpha) for alpha in ALPHAS]
        return float(np.mean(figures))


def _mid_images(
    cells: Floats, size: tuple[int, int], mesh: tuple[int, int], first: Floats, second: Floats
) -> tuple[Floats, Floats, Field]:
    """Both drawings' ink at the in-between alpha = 1/2 (read through the mesh, as drawn),
    and T (H, W, 2): where drawing j is read for each in-between pixel."""
    at_source, at_target = _read_at(cells, size, mesh, 0.5)
    return _remap(first, at_source), _remap(second, at_target), at_target


def _read_at(
    cells: Floats, size: tuple[int, int], mesh: tuple[int, int], alpha: float
) -> tuple[Field, Field]:
    """Where the in-between at ``alpha`` of the map ``cells`` reads its two drawings, per
    pixel (H, W, 2) each, through the renderers' mesh."""
    vertices = mesh_grid(size, mesh).astype(np.float64)
    flat = vertices.reshape(-1, 2)
    source = invert_flow(cells, size, flat, alpha)
    target = source + flow_at(cells, size, source)
    width, height = size
    centres = pixel_centres(width, height)
    at_source = centres + mesh_field((source - flat).reshape(vertices.shape), size)
    at_target = centres + mesh_field((target - flat).reshape(vertices.shape), size)
    return at_source, at_target


def _remap(image: npt.NDArray[np.floating], positions: Field) -> Floats:
    maps = (positions - 0.5).astype(np.float32)
    return np.asarray(
        cv2.remap(
            image.astype(np.float32),
            maps[..., 0],
            maps[..., 1],
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        ),
        dtype=np.float32,
    )


def _correction(a: Floats, b: Floats, reach: float, spread: float) -> Field:
    """The mid-point correction r (H, W, 2), a's ink at Y meeting b's at Y + r(Y): DIS
    optical flow between the blurred inks, each vector at most ``reach`` pixels (a stroke
    with no counterpart near is not dragged onto a far one), blurred by ``spread``."""
    first, second = (_to_u8(image) for image in (a, b))
    dis = cv2.DISOpticalFlow.create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
    dis.setPatchSize(8)
    dis.setPatchStride(2)
    dis.setVariationalRefinementIterations(10)
    flow = dis.calc(first, second, np.zeros((*a.shape, 2), np.float32)).astype(np.float64)
    length = np.linalg.norm(flow, axis=-1, keepdims=True)
    flow *= np.minimum(1.0, reach / np.maximum(length, 1e-9))
    return np.asarray(cv2.GaussianBlur(flow, (0, 0), spread), dtype=np.float64)


def _to_u8(image: Floats) -> npt.NDArray[np.uint8]:
    blurred = cv2.GaussianBlur(image, (0, 0), 1.5)
    peak = float(blurred.max())
    scaled = blurred / peak if peak > 0 else blurred
    return np.asarray(np.clip(scaled * 255.0 + 0.5, 0, 255), dtype=np.uint8)


def _step(
    cells: Floats,
    size: tuple[int, int],
    mesh: tuple[int, int],
    first: Floats,
    second: Floats,
    reach: float,
    spread: float,
) -> Floats:
    """One step (module docstring): the new map on the same cells."""
    a, b, target = _mid_images(cells, size, mesh, first, second)
    correction = _correction(a, b, reach, spread)
    width, height = size
    centres = pixel_centres(width, height)
    flat = centres.reshape(-1, 2)
    middle = (flat + 0.5 * flow_at(cells, size, flat)).reshape(height, width, 2)
    shifted = middle + _remap(correction.astype(np.float32), middle)
    met = np.dstack([_remap(target[..., k].astype(np.float32), shifted) for k in range(2)])
    flow = (met - centres).astype(np.float32)
    rows, cols = cells.shape[:2]
    return np.asarray(cv2.resize(flow, (cols, rows), interpolation=cv2.INTER_AREA), np.float32)


def refine(
    cells: Floats,
    judge: Judge,
    first_ink: Floats,
    second_ink: Floats,
    folded: Callable[[Floats], bool],
    steps: Sequence[tuple[float, float]] = STEPS,
) -> Floats:
    """The map ``cells`` after those of the ``steps`` that lower ``judge.score`` (each from
    the best map so far; ``folded(cells)``: whether a map tears the in-betweens)."""
    best, best_score = cells, judge.score(cells)
    for reach, spread in steps:
        candidate = _step(best, judge.size, judge.mesh, first_ink, second_ink, reach, spread)
        if folded(candidate):
            continue
        score = judge.score(candidate)
        if score < best_score:
            best, best_score = candidate, score
    return best
