"""Ink, flows and stroke geometry for ``inkface artset annotate`` (``annotate``).

A drawing's ink (``ink_mask``) and its distance field; the flows from the reference
drawing onto another (``best_flow``: OpenCV's DIS and DeepFlow on the ink's distance
basins and on the blurred ink, the one whose carried ink lands closest kept); the ink's
skeleton traced into polylines, and small helpers on polylines.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from inkface.authoring.correspondence import stroke_image

Floats = npt.NDArray[np.float32]
Flow = npt.NDArray[np.float32]  # (H, W, 2) per pixel centre: X -> X + flow(X)
Lines = npt.NDArray[np.float64]  # (D, L, 2, 2): every drawing's lines, pixels

INK_LEVEL = 0.3
"""Stroke-image darkness (fraction of full) from which a pixel counts as ink."""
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


def polyline_length(polyline: npt.NDArray[np.float64]) -> float:
    return float(np.hypot(*np.diff(polyline, axis=0).T).sum()) if len(polyline) > 1 else 0.0


def smoothed(polyline: npt.NDArray[np.float64], passes: int = 2) -> npt.NDArray[np.float64]:
    out = polyline.copy()
    for _ in range(passes):
        if len(out) < 3:
            break
        out[1:-1] = 0.25 * out[:-2] + 0.5 * out[1:-1] + 0.25 * out[2:]
    return out


def point_at(polyline: npt.NDArray[np.float64], distance: float) -> npt.NDArray[np.float64]:
    steps = np.hypot(*np.diff(polyline, axis=0).T)
    along = np.concatenate([[0.0], np.cumsum(steps)])
    x = np.interp(distance, along, polyline[:, 0])
    y = np.interp(distance, along, polyline[:, 1])
    return np.array([x, y])
