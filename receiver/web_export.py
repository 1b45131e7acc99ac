"""An art set as the browser receiver draws it: premultiplied PNG textures, the warp
tables as one binary file, and a JSON manifest with the mappings and the layout.

This file knows how ``receiver.gl`` draws (which meshes, textures and transforms) and
writes down exactly that for ``receiver/web/`` (docs/web.md, "The art-set format"); it
knows nothing about HTTP, sockets or time.

What the page gets (``WebArtSet.files``, names relative to the art set's URL):

- ``manifest.json``: ``format`` ("inkface-web-1"), ``name``, ``canvas`` [w, h], ``fit``
  (``reference.FIT``), ``pupil_midpoint`` [x, y] canvas px, ``neutral_pupil`` [x, y],
  ``params`` {``low``, ``high``, ``neutral``} (10 each: dequantise is
  low + code / 255 * (high - low)), ``heads`` [PNG names], ``parts`` (``ArtSet.parts``:
  eyes, or eye_left and eye_right, then mouths, the compositing order), each {``name``,
  ``region`` [x, y, w, h], ``indices`` [the indices of the ten parameters driving it,
  ``Part.parameter_indices``; e.g. eye_left [3, 5]] (and ``slice`` [start, stop] when
  they are consecutive, for older pages), ``textures`` [PNG names, one per drawing], ``grid``
  [rows, cols], ``alphas`` A, ``offsets`` {``byte_offset``, ``shape``} into
  ``tables.bin``, ``mapping`` (below)}.
- ``tables.bin``: every part's ``WarpTables.offsets`` (D, D, A, R+1, C+1, 2) as
  little-endian float32, C order, one after the other (each at a multiple of 4 bytes).
  The mesh's vertex [r, c] is (c * w / C, r * h / R) (``warp.mesh_grid``); the page
  draws it as ``gl.strip_indices`` does (one strip per row, primitive restart).
- ``<part>-<d>.png`` and ``head-<h>.png``: RGBA8 PNGs holding the *premultiplied*
  drawings (``reference.premultiply``, the bytes ``gl.Renderer`` uploads), so that the
  page uploads them as they are, with no premultiplication or colour conversion of its
  own.

``mapping``: ``mode`` ("delaunay" | "linear" | "nearest") and what ``PartMapping.blend``
needs for it, in float64 (JSON numbers round-trip exactly):

- every mode: ``mean`` (k), ``reach`` (k: queries are clamped to mean +- reach),
  ``coeff`` (2 x k: the projection, ``axes / scale``, of query - mean);
- delaunay: ``triangles`` (T x 3 drawing indices), ``tris`` (T x 6: origin x, y and the
  inverse edge matrix a, b, c, d: l1 = a dx + b dy, l2 = c dx + d dy),
  ``hull`` (E x 5: a x, y, d x, y, |d|^2 of each hull edge) with ``hull_tri`` (E) and
  ``hull_slots`` (E x 2), ``inside_eps``;
- linear: ``origin`` (2), ``direction`` (2), ``positions`` (n, sorted) and
  ``indices`` (n drawing indices) of the line;
- nearest: ``only`` (the one drawing).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from inkface.protocol import NEUTRAL, PARAMETERS
from inkface.receiver.artset import ArtSet, Part
from inkface.receiver.images import encode_png
from inkface.receiver.mapping import PartMapping
from inkface.receiver.reference import FIT, head_box, premultiply
from inkface.receiver.warp import WarpTables

__all__ = ["FORMAT", "WebArtSet", "export_artset", "mapping_data"]

FORMAT = "inkface-web-1"
_INSIDE_EPS = 1e-9  # receiver.mapping's tolerance for "inside a triangle"
_REACH = 1e6  # receiver.mapping clamps queries to mean +- this many standard deviations


@dataclass(frozen=True)
class WebArtSet:
    """An exported art set: ``files`` maps each name to its bytes (``manifest.json``
    among them); ``manifest`` is that file parsed."""

    manifest: dict[str, Any]
    files: dict[str, bytes]

    @property
    def total_bytes(self) -> int:
        return sum(len(data) for data in self.files.values())


def export_artset(
    artset: ArtSet,
    *,
    grid: tuple[int, int] = (32, 32),
    alphas: int = 17,
    cache: bool | str = True,
) -> WebArtSet:
    """The files the page needs to draw ``artset`` as ``gl.Renderer`` does (its defaults)."""
    files: dict[str, bytes] = {}
    tables_blob: list[bytes] = []
    parts = []
    offset = 0
    for part in artset.parts:
        tables = WarpTables.build(part, grid=grid, alphas=alphas, cache=cache)
        data = np.ascontiguousarray(tables.offsets, dtype="<f4").tobytes()
        parts.append(_part_entry(part, tables, offset, files))
        tables_blob.append(data)
        offset += len(data)
    heads = []
    for index, head in enumerate(artset.heads):
        name = f"head-{index}.png"
        files[name] = encode_png(premultiply(head.image), compress_level=6)
        heads.append(name)
    files["tables.bin"] = b"".join(tables_blob)
    manifest = {
        "format": FORMAT,
        "name": artset.name,
        "canvas": list(artset.meta.canvas),
        "fit": FIT,
        "head_box": list(head_box(artset)),
        "pupil_midpoint": list(artset.layout.pupil_midpoint),
        "neutral_pupil": list(artset.layout.neutral_pupil),
        "params": {
            "low": [p.low for p in PARAMETERS],
            "high": [p.high for p in PARAMETERS],
            "neutral": [float(v) for v in NEUTRAL],
        },
        "heads": heads,
        "parts": parts,
        "tables_bytes": offset,
    }
    files["manifest.json"] = json.dumps(manifest, separators=(",", ":")).encode()
    return WebArtSet(manifest, files)


def _part_entry(
    part: Part, tables: WarpTables, byte_offset: int, files: dict[str, bytes]
) -> dict[str, Any]:
    textures = []
    for index, drawing in enumerate(part.drawings):
        name = f"{part.name}-{index}.png"
        files[name] = encode_png(premultiply(drawing.image), compress_level=6)
        textures.append(name)
    region = part.region
    rows, cols = tables.grid.shape[0] - 1, tables.grid.shape[1] - 1
    return {
        "name": part.name,
        "region": [region.x, region.y, region.width, region.height],
        "indices": list(part.parameter_indices),
        **_slice_of(part.parameter_indices),
        "textures": textures,
        "grid": [rows, cols],
        "alphas": len(tables.alphas),
        "offsets": {"byte_offset": byte_offset, "shape": list(tables.offsets.shape)},
        "mapping": mapping_data(part.mapping),
    }


def _slice_of(indices: tuple[int, ...]) -> dict[str, list[int]]:
    """{"slice": [start, stop]} when the indices are consecutive, else {}."""
    if indices and list(indices) == list(range(indices[0], indices[-1] + 1)):
        return {"slice": [indices[0], indices[-1] + 1]}
    return {}


def mapping_data(mapping: PartMapping) -> dict[str, Any]:
    """What ``PartMapping.blend`` computes with, as plain lists (see the module docstring)."""
    coeff = mapping.axes / mapping.scale
    data: dict[str, Any] = {
        "mode": mapping.mode,
        "mean": mapping.mean.tolist(),
        "reach": (_REACH * mapping.scale).tolist(),
        "coeff": coeff.tolist(),
    }
    if mapping.mode == "delaunay":
        data.update(_delaunay_data(mapping))
    elif mapping.mode == "linear":
        data.update(_linear_data(mapping))
    else:
        data["only"] = _only(mapping)
    return data


def _delaunay_data(mapping: PartMapping) -> dict[str, Any]:
    """Triangles with their inverse edge matrices, and the hull edges in the order
    ``PartMapping`` searches them (per triangle, per vertex slot: the edge opposite)."""
    triangles = mapping.triangles
    corners = mapping.points[triangles]  # (T, 3, 2)
    edges = np.stack([corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]], axis=2)
    inverse = np.linalg.inv(edges)
    tris = [
        [float(o[0]), float(o[1]), float(m[0, 0]), float(m[0, 1]), float(m[1, 0]), float(m[1, 1])]
        for o, m in zip(corners[:, 0], inverse, strict=True)
    ]
    shared: dict[frozenset[int], int] = {}
    for triangle in triangles:
        for slot in range(3):
            key = frozenset(int(v) for s, v in enumerate(triangle) if s != slot)
            shared[key] = shared.get(key, 0) + 1
    hull, hull_tri, hull_slots = [], [], []
    for t, triangle in enumerate(triangles):
        for slot in range(3):
            a, b = [s for s in range(3) if s != slot]
            if shared[frozenset((int(triangle[a]), int(triangle[b])))] != 1:
                continue
            start, delta = corners[t, a], corners[t, b] - corners[t, a]
            length2 = max(float((delta**2).sum()), 1e-300)
            hull.append(
                [float(start[0]), float(start[1]), float(delta[0]), float(delta[1]), length2]
            )
            hull_tri.append(t)
            hull_slots.append([a, b])
    return {
        "triangles": triangles.tolist(),
        "tris": tris,
        "hull": hull,
        "hull_tri": hull_tri,
        "hull_slots": hull_slots,
        "inside_eps": _INSIDE_EPS,
    }


def _linear_data(mapping: PartMapping) -> dict[str, Any]:
    """The line of a linear mapping (set up by ``PartMapping._setup_linear``; read here,
    in the same package, because the line is not otherwise exposed)."""
    return {
        "origin": mapping._line_origin.tolist(),
        "direction": mapping._line_dir.tolist(),
        "positions": mapping._line_pos.tolist(),
        "indices": [int(i) for i in mapping._line_idx],
        "tolerance": float(mapping._line_tol),
    }


def _only(mapping: PartMapping) -> int:
    indices, _, _ = mapping.blend_many(mapping.mean[None, :])
    return int(indices[0, 0])
