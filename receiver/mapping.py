"""Expression mapping: a part's parameter vector -> three drawings and their weights.

This file knows the paper's scattered-data interpolation (Section 3.1): standardise the
training points, PCA to 2-D by SVD, Delaunay triangulation, barycentric weights, and the
nearest hull point for queries outside; it knows nothing about images or rendering.

Degenerate training sets never crash; they fall back, with a warning (``warnings``,
also logged once at construction):

- one distinct training point ("nearest"): that drawing, weight 1, always;
- two distinct points, or every projected point on one line ("linear"): piecewise-linear
  1-D interpolation along the line through the points (a 2-way blend of the two
  neighbours), clamped to the end drawings beyond the ends;
- duplicate training points (equal after projection): the first drawing of each group
  stands for the group; the others never get weight;
- Delaunay failing for any other reason: "linear" as above.

Queries are precomputed to numpy arithmetic over the few triangles (no per-query qhull
call); ``blend`` costs a few tens of microseconds.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["Blend", "PartMapping"]

logger = logging.getLogger(__name__)

_INSIDE_EPS = 1e-9  # barycentric slack, so shared edges have no gaps
_SAME_EPS = 1e-9  # relative distance under which two projected points are the same
_REACH = 1e6  # standard deviations: farther queries are clamped (same nearest hull point)


@dataclass(frozen=True, eq=False)
class Blend:
    """The drawings one query blends, and how much of each.

    indices: (3,) int64 drawing indices into the part; they may repeat when fewer than
        three drawings take part (the repeats have weight 0).
    weights: (3,) float64, each >= 0, summing to 1 (to 1e-12).
    outside: True when the query fell outside the convex hull of the training points
        (it was mapped to the nearest hull point: a blend of at most two drawings).
    """

    indices: npt.NDArray[np.int64]
    weights: npt.NDArray[np.float64]
    outside: bool

    def dense(self, count: int) -> npt.NDArray[np.float64]:
        """(count,) weight of every drawing of the part (zeros for those not blended)."""
        out = np.zeros(count, dtype=np.float64)
        np.add.at(out, self.indices, self.weights)
        return out

    def others(self, position: int) -> list[tuple[int, float]]:
        """[(j, w_j)] of the other two entries, for ``WarpTables.texcoord_offsets``."""
        i = int(self.indices[position])
        return [
            (int(j), float(w))
            for p, (j, w) in enumerate(zip(self.indices, self.weights, strict=True))
            if p != position and int(j) != i
        ]


class PartMapping:
    """Scattered-data interpolation over one part's training points.

    training_points: (D, k) float64, physical units (row d is drawing d's training point).
    names: optional drawing names for the warnings; log_warnings=False keeps the
    construction quiet (the art-set loader reports the warnings itself).
    Attributes kept with the mapping: ``mean`` and ``scale`` (k,) (standardisation;
    a constant column has scale 1), ``axes`` (2, k) (the two dominant principal axes of
    the standardised points), ``points`` (D, 2) (the projected training points),
    ``triangles`` (T, 3) drawing indices (empty unless ``mode == "delaunay"``),
    ``mode`` ("delaunay" | "linear" | "nearest"), ``warnings`` (tuple of str).
    """

    def __init__(
        self,
        training_points: npt.ArrayLike,
        names: tuple[str, ...] | None = None,
        *,
        log_warnings: bool = True,
    ) -> None:
        train = np.array(training_points, dtype=np.float64, ndmin=2)
        if train.ndim != 2 or train.shape[0] < 1 or train.shape[1] < 1:
            raise ValueError(f"training points have shape {train.shape}, expected (D >= 1, k >= 1)")
        if not np.isfinite(train).all():
            raise ValueError("training points must be finite")
        self.training = train
        self.names = names or tuple(f"#{d}" for d in range(train.shape[0]))
        self.count = train.shape[0]
        self.mean = train.mean(axis=0)
        std = train.std(axis=0)
        self.scale = np.where(std > 1e-12, std, 1.0)
        self._reach = _REACH * self.scale  # queries are clamped to mean +- this (no overflow)
        standard = (train - self.mean) / self.scale
        _, _, vt = np.linalg.svd(standard, full_matrices=False)
        axes = np.zeros((2, train.shape[1]))
        axes[: min(2, vt.shape[0])] = vt[:2]
        self.axes = axes
        self.points = standard @ axes.T
        self.warnings: tuple[str, ...] = ()
        self.triangles = np.zeros((0, 3), dtype=np.int64)
        self._setup()
        messages: tuple[str, ...] = self.warnings if log_warnings else ()
        for message in messages:
            logger.warning("%s", message)

    # -- construction -------------------------------------------------------------

    def _setup(self) -> None:
        warnings: list[str] = []
        self._unique = self._distinct(warnings)
        if len(self._unique) == 1:
            self.mode = "nearest"
            if self.count < 3:
                warnings.append(self._few_message("uses that drawing alone"))
        elif len(self._unique) == 2 or self._collinear():
            self.mode = "linear"
            why = (
                self._few_message("interpolates between them along a line")
                if self.count < 3
                else "training points are collinear after projection; interpolating along a line"
            )
            warnings.append(why)
            self._setup_linear()
        else:
            self.mode = "delaunay"
            try:
                self._setup_delaunay()
            except Exception as error:  # noqa: BLE001 - qhull failures are a fallback, not a crash
                warnings.append(
                    f"Delaunay triangulation failed ({error}); interpolating along a line"
                )
                self.mode = "linear"
                self._setup_linear()
        self.warnings = tuple(warnings)

    def _few_message(self, what: str) -> str:
        distinct = len(self._unique)
        return (
            f"{self.count} drawing(s), {distinct} distinct training point(s) "
            f"(a part needs >= 3); the mapping {what}"
        )

    def _distinct(self, warnings: list[str]) -> npt.NDArray[np.int64]:
        spread = float(np.ptp(self.points, axis=0).max()) if self.count > 1 else 0.0
        tolerance = _SAME_EPS * max(spread, 1.0)
        keep: list[int] = []
        for d in range(self.count):
            same = [e for e in keep if np.linalg.norm(self.points[d] - self.points[e]) <= tolerance]
            if same:
                warnings.append(
                    f"drawing {self.names[d]!r} has the same (projected) training point as "
                    f"{self.names[same[0]]!r}; it will never be blended"
                )
            else:
                keep.append(d)
        return np.array(keep, dtype=np.int64)

    def _collinear(self) -> bool:
        pts = self.points[self._unique]
        centred = pts - pts.mean(axis=0)
        sing = np.linalg.svd(centred, compute_uv=False)
        return bool(sing.size < 2 or sing[1] <= 1e-7 * max(sing[0], 1e-300))

    def _setup_linear(self) -> None:
        pts = self.points[self._unique]
        origin = pts.mean(axis=0)
        _, _, vt = np.linalg.svd(pts - origin, full_matrices=False)
        direction = vt[0]
        position = (pts - origin) @ direction
        order = np.argsort(position, kind="stable")
        self._line_origin = origin
        self._line_dir = direction
        self._line_pos = position[order]
        self._line_idx = self._unique[order]
        self._line_tol = _SAME_EPS * max(float(np.ptp(position)), 1.0)

    def _setup_delaunay(self) -> None:
        from scipy.spatial import Delaunay

        pts = self.points[self._unique]
        tri = Delaunay(pts)
        simplices = tri.simplices.astype(np.int64)
        corners = pts[simplices]  # (T, 3, 2)
        edges = np.stack([corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]], axis=2)
        self._tri_inv = np.linalg.inv(edges)  # (T, 2, 2): (y - a) -> (l1, l2)
        self._tri_origin = corners[:, 0]
        self.triangles = self._unique[simplices]
        hull: list[tuple[int, int, int]] = []  # (triangle, vertex slot a, vertex slot b)
        for t, neighbours in enumerate(tri.neighbors):
            for slot in range(3):
                if neighbours[slot] == -1:  # the edge opposite vertex `slot` is on the hull
                    a, b = [s for s in range(3) if s != slot]
                    hull.append((t, a, b))
        hull_arr = np.array(hull, dtype=np.int64)
        self._hull_tri = hull_arr[:, 0]
        self._hull_slots = hull_arr[:, 1:]
        self._hull_a = corners[hull_arr[:, 0], hull_arr[:, 1]]
        self._hull_d = corners[hull_arr[:, 0], hull_arr[:, 2]] - self._hull_a
        self._hull_len2 = np.maximum((self._hull_d**2).sum(axis=1), 1e-300)
        coeff = self.axes / self.scale  # (2, k): projection of (value - mean)
        self._scalar_axes = [
            (float(m), float(r), float(c0), float(c1))
            for m, r, c0, c1 in zip(self.mean, self._reach, coeff[0], coeff[1], strict=True)
        ]
        self._scalar_hull = [
            (float(a[0]), float(a[1]), float(d[0]), float(d[1]), float(n))
            for a, d, n in zip(self._hull_a, self._hull_d, self._hull_len2, strict=True)
        ]
        self._scalar_tris = [
            (
                float(o[0]),
                float(o[1]),
                float(m[0, 0]),
                float(m[0, 1]),
                float(m[1, 0]),
                float(m[1, 1]),
            )
            for o, m in zip(self._tri_origin, self._tri_inv, strict=True)
        ]

    # -- queries ----------------------------------------------------------------------

    def project(self, query: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """(..., k) physical -> (..., 2) position in the mapping's PCA plane."""
        q = np.asarray(query, dtype=np.float64)
        projected: npt.NDArray[np.float64] = ((q - self.mean) / self.scale) @ self.axes.T
        return projected

    def blend(self, query: npt.ArrayLike) -> Blend:
        """The blend for one query (k,) in physical units.

        NaN entries count as the training mean; values beyond 1e6 standard deviations
        (and infinities) are clamped there.
        """
        q = np.asarray(query, dtype=np.float64)
        if self.mode == "delaunay" and q.shape == self.mean.shape:
            return self._blend_scalar(q.tolist())
        indices, weights, outside = self.blend_many(q[None, :])
        return Blend(indices[0], weights[0], bool(outside[0]))

    def _blend_scalar(self, values: list[float]) -> Blend:
        """Plain-float fast path of ``blend`` for the Delaunay mode (same result as blend_many)."""
        y0 = y1 = 0.0
        for value, (mean, reach, c0, c1) in zip(values, self._scalar_axes, strict=True):
            if value == value:  # not NaN
                offset = min(max(value - mean, -reach), reach)
                y0 += offset * c0
                y1 += offset * c1
        best, best_worst, best_bary = -1, -math.inf, (0.0, 0.0, 0.0)
        for t, (ox, oy, a, b, c, d) in enumerate(self._scalar_tris):
            l1 = a * (y0 - ox) + b * (y1 - oy)
            l2 = c * (y0 - ox) + d * (y1 - oy)
            l0 = 1.0 - l1 - l2
            worst = min(l0, l1, l2)
            if worst > best_worst:
                best, best_worst, best_bary = t, worst, (l0, l1, l2)
        if best_worst < -_INSIDE_EPS:
            return self._hull_scalar(y0, y1)
        clipped = [max(w, 0.0) for w in best_bary]
        total = clipped[0] + clipped[1] + clipped[2]
        weights = np.array([w / total for w in clipped])
        return Blend(self.triangles[best].copy(), weights, False)

    def _hull_scalar(self, y0: float, y1: float) -> Blend:
        best, best_gap, best_t = 0, math.inf, 0.0
        for e, (ax, ay, dx, dy, len2) in enumerate(self._scalar_hull):
            rx, ry = y0 - ax, y1 - ay
            t = min(max((rx * dx + ry * dy) / len2, 0.0), 1.0)
            gap = (rx - t * dx) ** 2 + (ry - t * dy) ** 2
            if gap < best_gap:
                best, best_gap, best_t = e, gap, t
        weights = np.zeros(3)
        slot_a, slot_b = self._hull_slots[best]
        weights[slot_a] = 1.0 - best_t
        weights[slot_b] = best_t
        return Blend(self.triangles[self._hull_tri[best]].copy(), weights, True)

    def blend_many(
        self, queries: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
        """Vectorised ``blend``: (N, k) -> indices (N, 3), weights (N, 3), outside (N,)."""
        q = np.array(queries, dtype=np.float64, ndmin=2)
        if q.shape[1] != self.training.shape[1]:
            raise ValueError(
                f"query has {q.shape[1]} values, "
                f"the part's training points have {self.training.shape[1]}"
            )
        q = np.where(
            np.isnan(q), self.mean, np.clip(q, self.mean - self._reach, self.mean + self._reach)
        )
        y = self.project(q)
        if self.mode == "delaunay":
            return self._blend_delaunay(y)
        if self.mode == "linear":
            return self._blend_linear(y)
        n = len(y)
        only = int(self._unique[0])
        indices = np.full((n, 3), only, dtype=np.int64)
        weights = np.zeros((n, 3))
        weights[:, 0] = 1.0
        outside = np.linalg.norm(y - self.points[only], axis=1) > _SAME_EPS
        return indices, weights, outside

    def dense_weights(self, query: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """(D,) weight of every drawing for one query."""
        return self.blend(query).dense(self.count)

    def _blend_delaunay(
        self, y: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
        n = len(y)
        rel = y[:, None, :] - self._tri_origin[None]  # (N, T, 2)
        lam = np.einsum("tij,ntj->nti", self._tri_inv, rel)  # (N, T, 2)
        bary = np.concatenate([1.0 - lam.sum(axis=2, keepdims=True), lam], axis=2)  # (N, T, 3)
        worst = bary.min(axis=2)
        best = worst.argmax(axis=1)
        inside = worst[np.arange(n), best] >= -_INSIDE_EPS
        indices = self.triangles[best].copy()
        weights = bary[np.arange(n), best].copy()
        if not inside.all():
            out = ~inside
            tri, w = self._nearest_on_hull(y[out])
            indices[out] = self.triangles[tri]
            weights[out] = w
        weights = np.clip(weights, 0.0, None)
        weights /= weights.sum(axis=1, keepdims=True)
        return indices, weights, ~inside

    def _nearest_on_hull(
        self, y: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        rel = y[:, None, :] - self._hull_a[None]  # (M, E, 2)
        t = np.clip((rel * self._hull_d[None]).sum(axis=2) / self._hull_len2, 0.0, 1.0)
        gap = rel - t[..., None] * self._hull_d[None]
        edge = (gap**2).sum(axis=2).argmin(axis=1)  # (M,)
        rows = np.arange(len(y))
        t_best = t[rows, edge]
        weights = np.zeros((len(y), 3))
        slots = self._hull_slots[edge]
        weights[rows, slots[:, 0]] = 1.0 - t_best
        weights[rows, slots[:, 1]] = t_best
        return self._hull_tri[edge], weights

    def _blend_linear(
        self, y: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
        rel = y - self._line_origin
        s = rel @ self._line_dir
        off_line = np.linalg.norm(rel - s[:, None] * self._line_dir, axis=1)
        pos = self._line_pos
        seg = np.clip(np.searchsorted(pos, s, side="right") - 1, 0, len(pos) - 2)
        t = np.clip((s - pos[seg]) / (pos[seg + 1] - pos[seg]), 0.0, 1.0)
        a, b = self._line_idx[seg], self._line_idx[seg + 1]
        indices = np.stack([a, b, b], axis=1)
        weights = np.stack([1.0 - t, t, np.zeros_like(t)], axis=1)
        outside = (
            (s < pos[0] - self._line_tol)
            | (s > pos[-1] + self._line_tol)
            | (off_line > self._line_tol)
        )
        return indices, weights, outside
