"""Beier–Neely field warping, the 3-way polymorph's geometry, and the paper's warp tables.

This file knows line-based inverse maps (numpy, vectorised) and the fast path of the
paper (Section 3.2): directed 2-way warps precomputed on a quad mesh at discrete alphas,
summed to approximate a 3-way warp, cached on disk; it knows nothing about colours,
compositing or GL.

Conventions (shared with receiver.reference and receiver.gl):

- Positions are continuous pixel coordinates of a drawing: x right, y down, origin at
  the top-left corner; pixel (c, r) has its centre at (c + 0.5, r + 0.5).
- Every warp is an *inverse map*: for a destination position X (where a pixel of the
  in-between is drawn) it gives the source position X' to sample in the drawing.
  "Offset" means X' - X.
- Beier–Neely (SIGGRAPH 1992) with the unsigned distance to the segment:
  u = (X-P).(Q-P) / |Q-P|^2,  v = (X-P).perp(Q-P) / |Q-P|,  perp(x, y) = (-y, x);
  X'_l = P' + u (Q'-P') + v perp(Q'-P') / |Q-P|   (``similarity=True``, the default: a
  single line pair gives exactly the similarity mapping Q-P onto Q'-P'), or
  X'_l = P' + u (Q'-P') + v perp(Q'-P') / |Q'-P'|  (``similarity=False``, the 1992 form);
  dist = |v| if 0 <= u <= 1, else the distance to the nearer endpoint;
  weight_l = (|Q-P|^p / (a + dist))^b;  X' = X + sum_l weight_l (X'_l - X) / sum_l weight_l.
  Defaults ``WarpParams()``: a = 4 px, b = 2, p = 0.5, similarity. Lines shorter than 1e-6 px (in
  either set) get weight 0; a zero weight sum (no usable line) gives the identity.
- Warp tables: ``grid`` (R+1, C+1, 2) float32 holds the mesh vertices, vertex [r, c] =
  (c * W / C, r * H / R), so the mesh covers the drawing [0, W] x [0, H] exactly.
  ``offsets[i, j, m]`` (R+1, C+1, 2) is the inverse-map offset of the directed 2-way warp
  i -> j at alpha = m / (A - 1): destination lines (1 - alpha) L_i + alpha L_j, source
  lines L_i (sample drawing i). Offsets at an alpha between stored ones are linearly
  interpolated; ``texcoord_offsets`` sums them over the other two drawings of a blend.
  Drawn as a mesh: vertex positions = grid, texcoords = grid + offsets (in pixels of
  drawing i; divide by (W, H) for GL's [0, 1] texture coordinates).
- Each quad cell (r, c) is two triangles split along the diagonal from its top-left
  vertex [r, c] to its bottom-right vertex [r+1, c+1]: (v[r,c], v[r,c+1], v[r+1,c+1]) and
  (v[r,c], v[r+1,c+1], v[r+1,c]) (``WarpTables.triangles()``); texcoords are interpolated
  linearly inside each triangle (``mesh_field`` does exactly that on the CPU).
- Dense correspondence (``flows``, the art set's ``correspondence.npz``, docs/artsets.md):
  for every unordered drawing pair i < j (lexicographic order: (0, 1), (0, 2), ...,
  (1, 2), ...), a forward map F_ij on drawing i: the point X of drawing i is the point
  X + F_ij(X) of drawing j. Stored as (P, h, w, 2) float32 pixels, node [r, c] at the
  position ((c + 0.5) W / w, (r + 0.5) H / h), read between nodes bilinearly (clamped to
  the nearest node at the border, ``flow_at``). With flows the tables carry every stroke
  along it instead of the Beier–Neely field: at alpha the point X sits at
  X + alpha F_ij(X), so for a destination Y the 2-way warp i -> j samples drawing i at
  the X solving X + alpha F_ij(X) = Y (``invert_flow``, Newton's method)
  and the warp j -> i at alpha' = 1 - alpha samples drawing j at X + F_ij(X), the same
  point: both ends of a pair land on the same in-between position by construction.
  Without flows (``flows=None``) the tables are exactly the Beier–Neely ones.
"""

from __future__ import annotations

import hashlib
import io
import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from inkface.protocol import cache_dir, write_atomic

if TYPE_CHECKING:
    from inkface.receiver.artset import Part

__all__ = [
    "WarpParams",
    "WarpTables",
    "approximation_errors",
    "barycentric_grid",
    "beier_neely",
    "flow_at",
    "invert_flow",
    "mesh_field",
    "mesh_grid",
    "pair_index",
    "polymorph_lines",
]

logger = logging.getLogger(__name__)

_MIN_LENGTH = 1e-6
_TABLE_VERSION = "inkface-warp-tables-1"
_DENSE_VERSION = "inkface-dense-tables-2"
_INVERT_STEPS = 30
"""Newton steps of ``invert_flow`` (each a bilinear read of the flow at the mesh)."""
_MAX_STEP = 8.0
"""Pixels one Newton step of ``invert_flow`` moves at most."""
_MEMORY: dict[str, WarpTables] = {}
_MEMORY_MAX = 16

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class WarpParams:
    """Beier–Neely constants: a (pixels, > 0), b (>= 0), p (>= 0); see the module docstring.

    similarity: True (default) measures the perpendicular coordinate v in units of the
    line's length, so one line pair maps by exactly the similarity (rotation, uniform
    scale, translation) taking the destination line onto the source line; False is the
    1992 paper's absolute v (a rigid map plus stretch along the line only).
    """

    a: float = 4.0
    b: float = 2.0
    p: float = 0.5
    similarity: bool = True


def beier_neely(
    points: npt.ArrayLike,
    dst_lines: npt.ArrayLike,
    src_lines: npt.ArrayLike,
    params: WarpParams = WarpParams(),  # noqa: B008 - frozen, shared default
) -> Array:
    """Inverse map: destination points -> source points.

    points: (N, 2) pixels. dst_lines: (..., L, 2, 2) lines P->Q where the in-between has
    its features; src_lines: (..., L, 2, 2) the same lines in the drawing being sampled
    (leading axes broadcast). Returns (..., N, 2) float64 source positions.
    """
    x = np.asarray(points, dtype=np.float64)
    dst = np.asarray(dst_lines, dtype=np.float64)
    src = np.asarray(src_lines, dtype=np.float64)
    if dst.shape[-3] == 0:
        return np.broadcast_to(
            x, np.broadcast_shapes(dst.shape[:-3], src.shape[:-3]) + x.shape
        ).copy()
    p, d = (
        dst[..., None, :, 0, :],
        dst[..., None, :, 1, :] - dst[..., None, :, 0, :],
    )  # (..., 1, L, 2)
    sp, sd = src[..., None, :, 0, :], src[..., None, :, 1, :] - src[..., None, :, 0, :]
    length = np.sqrt((d**2).sum(axis=-1))  # (..., 1, L)
    slength = np.sqrt((sd**2).sum(axis=-1))
    usable = (length > _MIN_LENGTH) & (slength > _MIN_LENGTH)
    safe = np.maximum(length, _MIN_LENGTH)
    ssafe = np.maximum(slength, _MIN_LENGTH)
    rel = x[:, None, :] - p  # (..., N, L, 2)
    u = (rel * d).sum(axis=-1) / safe**2  # (..., N, L)
    v = (rel[..., 0] * -d[..., 1] + rel[..., 1] * d[..., 0]) / safe
    sperp = np.stack([-sd[..., 1], sd[..., 0]], axis=-1)
    sperp = sperp / (safe[..., None] if params.similarity else ssafe[..., None])
    source = sp + u[..., None] * sd + v[..., None] * sperp  # (..., N, L, 2)
    to_q = np.sqrt(((rel - d) ** 2).sum(axis=-1))
    to_p = np.sqrt((rel**2).sum(axis=-1))
    dist = np.where(u < 0, to_p, np.where(u > 1, to_q, np.abs(v)))
    weight = (safe**params.p / (params.a + dist)) ** params.b * usable
    total = weight.sum(axis=-1)  # (..., N)
    moved = (weight[..., None] * (source - x[:, None, :])).sum(axis=-2)
    return x + np.where(
        total[..., None] > 0, moved / np.where(total > 0, total, 1.0)[..., None], 0.0
    )


def polymorph_lines(lines: npt.ArrayLike, indices: npt.ArrayLike, weights: npt.ArrayLike) -> Array:
    """The in-between's lines sum_k weights[k] * lines[indices[k]]: (D, L, 2, 2) -> (L, 2, 2)."""
    all_lines = np.asarray(lines, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    return np.tensordot(w, all_lines[np.asarray(indices, dtype=np.int64)], axes=1)


def mesh_grid(size: tuple[int, int], grid: tuple[int, int]) -> npt.NDArray[np.float32]:
    """(R+1, C+1, 2) float32 vertex positions over a (W, H) drawing; grid = (R rows, C columns)."""
    width, height = size
    rows, cols = grid
    xs = np.arange(cols + 1, dtype=np.float64) * width / cols
    ys = np.arange(rows + 1, dtype=np.float64) * height / rows
    gx, gy = np.meshgrid(xs, ys)
    return np.stack([gx, gy], axis=-1).astype(np.float32)


def mesh_field(
    values: npt.ArrayLike, size: tuple[int, int], points: npt.ArrayLike | None = None
) -> Array:
    """Interpolate per-vertex values like the GL rasteriser does (linear per triangle).

    values: (R+1, C+1, n) at the vertices of the uniform mesh over a (W, H) drawing.
    points: (..., 2) positions; default every pixel centre, giving (H, W, n).
    Returns (..., n) float64. Positions outside the mesh use the nearest cell's plane.
    """
    vals = np.asarray(values, dtype=np.float64)
    rows, cols = vals.shape[0] - 1, vals.shape[1] - 1
    width, height = size
    if points is None:
        gx, gy = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
        pts = np.stack([gx, gy], axis=-1)
    else:
        pts = np.asarray(points, dtype=np.float64)
    fx = pts[..., 0] * cols / width
    fy = pts[..., 1] * rows / height
    c = np.clip(np.floor(fx).astype(np.int64), 0, cols - 1)
    r = np.clip(np.floor(fy).astype(np.int64), 0, rows - 1)
    s, t = (fx - c)[..., None], (fy - r)[..., None]
    v00, v01 = vals[r, c], vals[r, c + 1]
    v10, v11 = vals[r + 1, c], vals[r + 1, c + 1]
    upper = v00 + s * (v01 - v00) + t * (v11 - v01)  # triangle (v00, v01, v11): s >= t
    lower = v00 + t * (v10 - v00) + s * (v11 - v10)  # triangle (v00, v11, v10): s < t
    return np.asarray(np.where(s >= t, upper, lower), dtype=np.float64)


@dataclass(frozen=True, eq=False)
class WarpTables:
    """Directed 2-way warp tables for one part (see the module docstring for conventions).

    grid: (R+1, C+1, 2) float32 vertex positions in drawing pixels (destination space).
    alphas: (A,) float64, 0 .. 1 evenly spaced.
    offsets: (D, D, A, R+1, C+1, 2) float32; offsets[i, i] is zero.
    size: (W, H) of the part's drawings; params: the Beier–Neely constants; key: the hash
    of everything the tables depend on (the part's control lines and size, its dense
    correspondence if any, grid, alphas, params, table version) that names the cache file.
    """

    grid: npt.NDArray[np.float32]
    alphas: npt.NDArray[np.float64]
    offsets: npt.NDArray[np.float32]
    size: tuple[int, int]
    params: WarpParams
    key: str

    @classmethod
    def build(
        cls,
        part: Part,
        grid: tuple[int, int] = (32, 32),
        alphas: int = 17,
        params: WarpParams = WarpParams(),  # noqa: B008
        cache: bool | str | os.PathLike[str] = True,
    ) -> WarpTables:
        """Tables for ``part`` (an ``artset.Part``): from memory, the disk cache, or computed.

        cache: True = ``cache_dir("warp")`` (protocol's); a path = that folder; False =
        compute, store nothing.
        The cache file is written atomically; an unwritable cache is only logged.
        A part with a dense correspondence (``part.flows``) gets the dense tables.
        """
        return cls.from_lines(part.lines, part.size, grid, alphas, params, cache, part.flows)

    @classmethod
    def from_lines(
        cls,
        lines: npt.ArrayLike,
        size: tuple[int, int],
        grid: tuple[int, int] = (32, 32),
        alphas: int = 17,
        params: WarpParams = WarpParams(),  # noqa: B008
        cache: bool | str | os.PathLike[str] = True,
        flows: npt.ArrayLike | None = None,
    ) -> WarpTables:
        """Tables from raw control lines (D, L, 2, 2) of drawings of size (W, H); with
        ``flows`` (P, h, w, 2), the dense correspondence (module docstring), from that."""
        all_lines = np.ascontiguousarray(lines, dtype=np.float32)
        if alphas < 2:
            raise ValueError(f"alphas is {alphas}; at least 2 are needed")
        dense = None if flows is None else np.ascontiguousarray(flows, dtype=np.float32)
        if dense is not None:
            count = all_lines.shape[0]
            if dense.ndim != 4 or dense.shape[0] != count * (count - 1) // 2 or dense.shape[3] != 2:
                raise ValueError(f"flows have shape {dense.shape} for {count} drawings")
        key = _table_key(all_lines, size, grid, alphas, params, dense)
        if key in _MEMORY:
            return _MEMORY[key]
        folder = None if cache is False else (cache_dir("warp") if cache is True else Path(cache))
        tables = _read_cache(folder, key, size, grid, alphas, params) if folder else None
        if tables is None:
            if dense is None:
                tables = cls._compute(all_lines, size, grid, alphas, params, key)
            else:
                tables = cls._compute_dense(
                    dense, all_lines.shape[0], size, grid, alphas, params, key
                )
            if folder:
                _write_cache(folder, tables)
        if len(_MEMORY) >= _MEMORY_MAX:
            _MEMORY.pop(next(iter(_MEMORY)))
        _MEMORY[key] = tables
        return tables

    @classmethod
    def _compute(
        cls,
        lines: npt.NDArray[np.float32],
        size: tuple[int, int],
        grid: tuple[int, int],
        alphas: int,
        params: WarpParams,
        key: str,
    ) -> WarpTables:
        vertices = mesh_grid(size, grid)
        points = vertices.reshape(-1, 2).astype(np.float64)
        alpha = np.linspace(0.0, 1.0, alphas)
        count = lines.shape[0]
        offsets = np.zeros((count, count, alphas, grid[0] + 1, grid[1] + 1, 2), dtype=np.float32)
        src = lines.astype(np.float64)
        for i in range(count):
            for j in range(count):
                if i == j:
                    continue
                dst = (
                    src[i][None] + alpha[:, None, None, None] * (src[j] - src[i])[None]
                )  # (A, L, 2, 2)
                mapped = beier_neely(points, dst, src[i][None], params)  # (A, N, 2)
                offsets[i, j] = (mapped - points[None]).reshape(alphas, grid[0] + 1, grid[1] + 1, 2)
        offsets[:, :, 0] = 0.0  # alpha 0 is the identity, exactly
        for array in (vertices, alpha, offsets):
            array.flags.writeable = False
        return cls(vertices, alpha, offsets, (int(size[0]), int(size[1])), params, key)

    @classmethod
    def _compute_dense(
        cls,
        flows: npt.NDArray[np.float32],
        count: int,
        size: tuple[int, int],
        grid: tuple[int, int],
        alphas: int,
        params: WarpParams,
        key: str,
    ) -> WarpTables:
        vertices = mesh_grid(size, grid)
        points = vertices.reshape(-1, 2).astype(np.float64)
        alpha = np.linspace(0.0, 1.0, alphas)
        shape = (alphas, grid[0] + 1, grid[1] + 1, 2)
        offsets = np.zeros((count, count, *shape), dtype=np.float32)
        every = np.tile(points, (alphas, 1))  # (A N, 2): the mesh at every alpha
        weight = np.repeat(alpha, len(points))
        for i in range(count):
            for j in range(i + 1, count):
                flow = flows[pair_index(i, j, count)]
                source = invert_flow(flow, size, every, weight)
                target = source + flow_at(flow, size, source)
                offsets[i, j] = (source - every).reshape(shape)
                offsets[j, i] = (target - every).reshape(shape)[::-1]  # alpha' = 1 - alpha
        offsets[:, :, 0] = 0.0  # alpha 0 is the identity, exactly
        for array in (vertices, alpha, offsets):
            array.flags.writeable = False
        return cls(vertices, alpha, offsets, (int(size[0]), int(size[1])), params, key)

    @property
    def count(self) -> int:
        """D, the number of drawings."""
        return int(self.offsets.shape[0])

    def offset(self, i: int, j: int, alpha: float) -> npt.NDArray[np.float32]:
        """(R+1, C+1, 2) offset of the 2-way warp i -> j at ``alpha`` (clamped to 0..1),
        linearly interpolated between the stored alphas."""
        steps = len(self.alphas) - 1
        x = min(max(float(alpha), 0.0), 1.0) * steps
        m = min(int(x), steps - 1)
        f = np.float32(x - m)
        table = self.offsets[i, j]
        return np.asarray((np.float32(1.0) - f) * table[m] + f * table[m + 1], dtype=np.float32)

    def texcoord_offsets(
        self, i: int, others: Sequence[tuple[int, float]]
    ) -> npt.NDArray[np.float32]:
        """(R+1, C+1, 2) float32: drawing i's offsets toward a blend (the paper's fast path).

        others: [(j, w_j)] for the other drawings of the blend (``Blend.others(position)``);
        entries with j == i or w_j <= 0 are skipped. grid + result = where to sample drawing i.
        """
        out = np.zeros(self.grid.shape, dtype=np.float32)
        for j, weight in others:
            if int(j) != int(i) and weight > 0:
                out += self.offset(int(i), int(j), weight)
        return out

    def texcoords(self, i: int, others: Sequence[tuple[int, float]]) -> npt.NDArray[np.float32]:
        """grid + texcoord_offsets(i, others): (R+1, C+1, 2) source positions in pixels."""
        return self.grid + self.texcoord_offsets(i, others)

    def triangles(self) -> npt.NDArray[np.int32]:
        """(2 R C, 3) int32 vertex indices (vertex [r, c] is r * (C+1) + c), per cell
        (top-left, top-right, bottom-right) then (top-left, bottom-right, bottom-left)."""
        rows, cols = self.grid.shape[0] - 1, self.grid.shape[1] - 1
        r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
        v00 = (r * (cols + 1) + c).ravel()
        v01, v10 = v00 + 1, v00 + cols + 1
        v11 = v10 + 1
        tris = np.stack([np.stack([v00, v01, v11], 1), np.stack([v00, v11, v10], 1)], axis=1)
        return tris.reshape(-1, 3).astype(np.int32)


def pair_index(i: int, j: int, count: int) -> int:
    """Index of the unordered pair i < j among ``count`` drawings' pairs (0, 1), (0, 2), ..."""
    if not 0 <= i < j < count:
        raise ValueError(f"pair ({i}, {j}) of {count} drawings: need 0 <= i < j < count")
    return i * count - i * (i + 1) // 2 + (j - i - 1)


def flow_at(flow: npt.ArrayLike, size: tuple[int, int], points: npt.ArrayLike) -> Array:
    """The flow (h, w, 2) over a (W, H) drawing read at ``points`` (N, 2): bilinear
    between nodes ((c + 0.5) W / w, (r + 0.5) H / h), clamped to the border nodes."""
    field = np.asarray(flow, dtype=np.float64)
    pts = np.asarray(points, dtype=np.float64)
    rows, cols = field.shape[:2]
    fx = np.clip(pts[:, 0] * cols / size[0] - 0.5, 0.0, cols - 1)
    fy = np.clip(pts[:, 1] * rows / size[1] - 0.5, 0.0, rows - 1)
    c0 = np.minimum(np.floor(fx).astype(np.intp), max(cols - 2, 0))
    r0 = np.minimum(np.floor(fy).astype(np.intp), max(rows - 2, 0))
    c1, r1 = np.minimum(c0 + 1, cols - 1), np.minimum(r0 + 1, rows - 1)
    tx, ty = (fx - c0)[:, None], (fy - r0)[:, None]
    top = field[r0, c0] * (1 - tx) + field[r0, c1] * tx
    bottom = field[r1, c0] * (1 - tx) + field[r1, c1] * tx
    return np.asarray(top * (1 - ty) + bottom * ty, dtype=np.float64)


def invert_flow(
    flow: npt.ArrayLike, size: tuple[int, int], points: npt.ArrayLike, alpha: npt.ArrayLike
) -> Array:
    """X with X + alpha F(X) = Y for every destination Y of ``points`` (N, 2); alpha a
    number or (N,) one per point. Newton's method from X = Y with the flow's Jacobian
    (finite differences between nodes, read like the flow), each step at most
    ``_MAX_STEP`` pixels; where the map folds (Jacobian determinant <= 0.05) a damped
    fixed-point step instead. Exact for an invertible map, strong expansions included
    (a closed eye's lid line opening into an eye); where the flow folds it settles on
    one of the preimages."""
    field = np.asarray(flow, dtype=np.float64)
    targets = np.asarray(points, dtype=np.float64)
    weight = np.asarray(alpha, dtype=np.float64)
    weight = weight[..., None] if weight.ndim else weight
    source = targets.copy()
    if not np.any(weight):
        return source
    jacobian = _flow_jacobian(field, size)  # (h, w, 4): dFx/dx, dFx/dy, dFy/dx, dFy/dy
    w = weight[..., 0] if np.ndim(weight) else weight
    for _ in range(_INVERT_STEPS):
        residual = source + weight * flow_at(field, size, source) - targets
        jx, jy = flow_at(jacobian[..., :2], size, source), flow_at(jacobian[..., 2:], size, source)
        a, b = 1 + w * jx[:, 0], w * jx[:, 1]
        c, d = w * jy[:, 0], 1 + w * jy[:, 1]
        det = a * d - b * c
        good = det > 0.05
        safe = np.where(good, det, 1.0)
        newton = (
            np.stack(
                [
                    (d * residual[:, 0] - b * residual[:, 1]),
                    (a * residual[:, 1] - c * residual[:, 0]),
                ],
                axis=-1,
            )
            / safe[:, None]
        )
        step = np.where(good[:, None], newton, 0.5 * residual)
        length = np.linalg.norm(step, axis=1, keepdims=True)
        source -= step * np.minimum(1.0, _MAX_STEP / np.maximum(length, 1e-12))
    return source


def _flow_jacobian(field: Array, size: tuple[int, int]) -> Array:
    """(h, w, 4) the flow's derivatives per pixel, [dFx/dx, dFx/dy, dFy/dx, dFy/dy]."""
    rows, cols = field.shape[:2]
    spacing_x, spacing_y = size[0] / cols, size[1] / rows
    parts = []
    for k in range(2):
        if rows > 1 and cols > 1:
            d_dy, d_dx = np.gradient(field[..., k], spacing_y, spacing_x)
        else:
            d_dy = d_dx = np.zeros(field.shape[:2])
        parts += [d_dx, d_dy]
    return np.stack(parts, axis=-1)


def _table_key(
    lines: npt.NDArray[np.float32],
    size: tuple[int, int],
    grid: tuple[int, int],
    alphas: int,
    params: WarpParams,
    flows: npt.NDArray[np.float32] | None = None,
) -> str:
    digest = hashlib.sha256(_TABLE_VERSION.encode())
    digest.update(repr((lines.shape, tuple(size), tuple(grid), alphas, params)).encode())
    digest.update(lines.tobytes())
    if flows is not None:
        digest.update(_DENSE_VERSION.encode())
        digest.update(repr(flows.shape).encode())
        digest.update(flows.tobytes())
    return digest.hexdigest()[:32]


def _cache_file(folder: Path, key: str) -> Path:
    return folder / f"warp-{key}.npz"


def _read_cache(
    folder: Path,
    key: str,
    size: tuple[int, int],
    grid: tuple[int, int],
    alphas: int,
    params: WarpParams,
) -> WarpTables | None:
    path = _cache_file(folder, key)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            vertices = data["grid"].astype(np.float32)
            alpha = data["alphas"].astype(np.float64)
            offsets = data["offsets"].astype(np.float32)
        if (
            vertices.shape != (grid[0] + 1, grid[1] + 1, 2)
            or alpha.shape != (alphas,)
            or offsets.shape[2:] != (alphas, *vertices.shape)
        ):
            raise ValueError(f"shapes {vertices.shape} {alpha.shape} {offsets.shape}")
    except Exception as error:  # noqa: BLE001 - a bad cache file is rebuilt, never fatal
        logger.info("ignoring warp-table cache %s: %s", path, error)
        return None
    for array in (vertices, alpha, offsets):
        array.flags.writeable = False
    return WarpTables(vertices, alpha, offsets, (int(size[0]), int(size[1])), params, key)


def _write_cache(folder: Path, tables: WarpTables) -> None:
    buffer = io.BytesIO()
    np.savez(buffer, grid=tables.grid, alphas=tables.alphas, offsets=tables.offsets)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        write_atomic(_cache_file(folder, tables.key), buffer.getvalue(), "warp-table cache")
    except OSError as error:  # protocol.FileError is one too
        logger.info("can't write warp-table cache in %s: %s", folder, error)


def barycentric_grid(steps: int) -> Array:
    """(M, 3) every weight triple with entries in multiples of 1/steps summing to 1."""
    rows = [(a, b, steps - a - b) for a in range(steps + 1) for b in range(steps + 1 - a)]
    return np.array(rows, dtype=np.float64) / steps


def approximation_errors(
    tables: WarpTables,
    lines: npt.ArrayLike,
    triples: npt.ArrayLike,
    steps: int = 10,
    stride: int = 2,
) -> Array:
    """Displacement errors (pixels) of the fast path against the exact 3-way warp.

    For every triple of drawings (T, 3) and every weight triple of ``barycentric_grid(steps)``,
    and every drawing of the triple with weight > 0: the distance between the exact
    inverse map (Beier–Neely from the in-between lines to that drawing's lines) and the
    table approximation (grid + summed 2-way offsets, interpolated per triangle), at
    pixel centres every ``stride`` pixels. Returns a flat float64 array of distances.
    """
    all_lines = np.asarray(lines, dtype=np.float64)
    width, height = tables.size
    gx, gy = np.meshgrid(np.arange(0, width, stride) + 0.5, np.arange(0, height, stride) + 0.5)
    points = np.stack([gx.ravel(), gy.ravel()], axis=-1)
    errors: list[Array] = []
    for triple in np.asarray(triples, dtype=np.int64):
        for weights in barycentric_grid(steps):
            in_between = polymorph_lines(all_lines, triple, weights)
            for position, i in enumerate(triple):
                if weights[position] <= 0:
                    continue
                exact = beier_neely(points, in_between, all_lines[i], tables.params)
                others = [
                    (int(j), float(w))
                    for p, (j, w) in enumerate(zip(triple, weights, strict=True))
                    if p != position and j != i
                ]
                approx = points + mesh_field(
                    tables.texcoord_offsets(int(i), others), tables.size, points
                )
                errors.append(np.linalg.norm(exact - approx, axis=1))
    return np.concatenate(errors) if errors else np.zeros(0)
