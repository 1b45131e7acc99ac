"""``inkface bench morph``: the fast path's error, the mapping's cost, the reference's cost.

This file knows how to measure receiver.warp / receiver.mapping / receiver.reference on
one art set (the first installed one, or the generated test set); it prints one JSON
object with ``--json``.

Figures: ``approx_error_px_median`` / ``_p99``: displacement (drawing pixels) between the
exact 3-way Beier–Neely inverse map and the warp-table approximation (sum of two
interpolated 2-way warps on the 32x32 mesh), over every Delaunay triangle of both parts,
a barycentric weight grid of step 0.1 and pixel centres every 4 px;
``mapping_us_per_query``: mean time of ``PartMapping.blend`` over random queries spanning
each parameter's full range (inside and outside the hull); ``reference_ms_per_frame``:
median time of ``render_reference(method="tables")`` at the output size.

``ghost_ink``: how much of a morph is cross-dissolved rather than carried. For every
pair of drawings (i, j) of a part, the in-between at alpha = 0.5 (weights 0.5, 0.5,
``render_part``) and the two end drawings are turned into darkness (luminance below the
paper's, the median luminance of the two ends, per pixel, clipped at 0; full darkness is
the largest darkness of the two ends); "ink" is darkness of at least 10 % of full, and
"half strength" 25 % to 75 % of full (``inkface.authoring.correspondence.ghost_excess``).
The figure of the pair is the fraction of the in-between's ink at half strength minus
the mean of the same fraction in the two ends; a part's figure is the mean over its
pairs. Cross-dissolved misaligned strokes are exactly such half-strength ink. Reported
as ``ghost_ink[path][part]`` for the paths ``exact`` (Beier–Neely per pixel),
``tables`` (the Beier–Neely warp tables), ``dense`` (warp tables from the dense
correspondence: the set's ``correspondence.npz`` if it has one, else computed now by
``inkface.authoring.correspondence``) and ``default`` (what ``WarpTables.build(part)``
gives, i.e. what the renderers draw), each blended as the renderers blend (the "ink"
blend, ``receiver.reference.blend_samples``). ``ghost_ink_by_rule[rule][part]``: the
``default`` path's figure per blend rule (``"ink"``, what is drawn; ``"dissolve"``, the
plain weighted sum drawn before issue 21). ``extra_ink_by_rule[rule][part]``: the same
pairs' ink area (darkness >= 10 % of full) over the mean of the two ends', minus 1
(``inkface.authoring.correspondence.extra_ink``): 0 when every stroke is carried onto its
counterpart, about +1 for double lines. The ink blend keeps each drawing's ink at full
strength, so misaligned strokes show here (as double lines), not in ``ghost_ink``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from inkface.authoring.correspondence import extra_ink, ghost_excess, part_flows
from inkface.bench.render import add_common_options, pick_artset
from inkface.protocol import NEUTRAL, PARAMETERS, InkfaceError
from inkface.receiver.artset import ArtSet, Part
from inkface.receiver.mapping import Blend
from inkface.receiver.reference import (
    BLEND_RULES,
    BlendRule,
    premultiply,
    render_part,
    render_reference,
)
from inkface.receiver.sinks import parse_size
from inkface.receiver.warp import WarpTables, approximation_errors

_LOW = np.array([p.low for p in PARAMETERS])
_HIGH = np.array([p.high for p in PARAMETERS])


def configure(parser: argparse.ArgumentParser) -> None:
    add_common_options(parser)
    parser.add_argument(
        "--frames", type=int, default=10, metavar="N", help="reference frames to time (default 10)"
    )
    parser.add_argument(
        "--queries",
        type=int,
        default=2000,
        metavar="N",
        help="mapping queries to time (default 2000)",
    )


def run(args: argparse.Namespace) -> int:
    size = parse_size(args.size)
    for option, value in (("--frames", args.frames), ("--queries", args.queries)):
        if value < 1:
            raise InkfaceError(f"{option} is {value}, it must be at least 1")
    with tempfile.TemporaryDirectory(prefix="inkface-bench-") as temp:
        artset, source = pick_artset(args.artset, Path(temp))
        result = measure(artset, size, frames=args.frames, queries=args.queries)
    result = {**result, "artset": artset.name, "artset_source": source}
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"art set {artset.name} ({source}), {size[0]}x{size[1]}: "
            f"fast-path error median {result['approx_error_px_median']:.3f} px, "
            f"p99 {result['approx_error_px_p99']:.3f} px; "
            f"mapping {result['mapping_us_per_query']:.1f} us/query; "
            f"reference {result['reference_ms_per_frame']:.1f} ms/frame"
        )
    return 0


def measure(
    artset: ArtSet, size: tuple[int, int], frames: int = 10, queries: int = 2000, seed: int = 0
) -> dict[str, object]:
    """All the figures for one art set (see the module docstring)."""
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    tables = {part.name: WarpTables.build(part, cache=False) for part in artset.parts}
    build_ms = (time.perf_counter() - start) * 1000
    errors = np.concatenate(
        [
            approximation_errors(
                tables[p.name], p.lines, _triples(p.mapping.triangles, len(p.drawings)), stride=4
            )
            for p in artset.parts
        ]
    )
    mapping_us = {}
    for part in artset.parts:
        axes = list(part.parameter_indices)
        batch = rng.uniform(_LOW[axes], _HIGH[axes], size=(queries, len(axes)))
        part.mapping.blend(batch[0])
        start = time.perf_counter()
        for query in batch:
            part.mapping.blend(query)
        mapping_us[part.name] = (time.perf_counter() - start) / queries * 1e6
    render_reference(artset, NEUTRAL, size)  # warm the table cache
    times = []
    for n in range(frames):
        params = NEUTRAL + rng.uniform(-0.25, 0.25, size=NEUTRAL.shape) * (_HIGH - _LOW)
        params = np.clip(params, _LOW, _HIGH)
        start = time.perf_counter()
        render_reference(artset, params, size, head_index=n)
        times.append((time.perf_counter() - start) * 1000)
    return {
        "approx_error_px_median": float(np.median(errors)),
        "approx_error_px_p99": float(np.percentile(errors, 99)),
        "approx_error_px_max": float(errors.max()),
        "mapping_us_per_query": float(np.mean(list(mapping_us.values()))),
        "mapping_us_per_query_by_part": mapping_us,
        "reference_ms_per_frame": float(np.median(times)),
        "table_build_ms": build_ms,
        "ghost_ink": ghost_figures(artset),
        "ghost_ink_by_rule": (by_rule := blend_figures(artset))["ghost_ink"],
        "extra_ink_by_rule": by_rule["extra_ink"],
        "width": size[0],
        "height": size[1],
    }


def _triples(triangles: np.ndarray, count: int) -> np.ndarray:
    """The mapping's triangles, or consecutive triples for a degenerate mapping."""
    if len(triangles):
        return triangles
    return np.array([[d, (d + 1) % count, (d + 2) % count] for d in range(count)])


GHOST_PATHS = ("exact", "tables", "dense", "default")


def ghost_figures(artset: ArtSet) -> dict[str, dict[str, float]]:
    """``ghost_ink[path][part]`` for every path of ``GHOST_PATHS`` (see the docstring)."""
    out: dict[str, dict[str, float]] = {path: {} for path in GHOST_PATHS}
    for part in artset.parts:
        line_tables = WarpTables.from_lines(part.lines, part.size, cache=False)
        flows = part.flows if part.flows is not None else part_flows(part)
        dense = WarpTables.from_lines(part.lines, part.size, cache=False, flows=flows)
        default = WarpTables.build(part, cache=False)
        out["exact"][part.name] = ghost_ink(part, None)
        out["tables"][part.name] = ghost_ink(part, line_tables)
        out["dense"][part.name] = ghost_ink(part, dense)
        out["default"][part.name] = ghost_ink(part, default)
    return out


def blend_figures(artset: ArtSet) -> dict[str, dict[str, dict[str, float]]]:
    """The default path per blend rule: ``{"ghost_ink": {rule: {part: figure}},
    "extra_ink": {rule: {part: figure}}}`` (``BLEND_RULES``; see the docstring)."""
    out: dict[str, dict[str, dict[str, float]]] = {
        key: {rule: {} for rule in BLEND_RULES} for key in ("ghost_ink", "extra_ink")
    }
    for part in artset.parts:
        default = WarpTables.build(part, cache=False)
        for rule in BLEND_RULES:
            pairs = _pair_figures(part, default, rule)
            out["ghost_ink"][rule][part.name] = _mean([g for g, _ in pairs])
            out["extra_ink"][rule][part.name] = _mean([e for _, e in pairs])
    return out


def ghost_ink(part: Part, tables: WarpTables | None, rule: BlendRule = "ink") -> float:
    """The part's ghosting figure: ``tables`` None = the exact Beier–Neely warp; ``rule``:
    how the warped drawings are blended (``receiver.reference.BLEND_RULES``)."""
    return _mean([ghost for ghost, _ in _pair_figures(part, tables, rule)])


def _mean(values: list[float]) -> float:
    return float(np.mean(values)) if values else 0.0


def _pair_figures(
    part: Part, tables: WarpTables | None, rule: BlendRule
) -> list[tuple[float, float]]:
    """(``ghost_excess``, ``extra_ink``) of every pair's in-between at alpha = 0.5."""
    count = len(part.drawings)
    figures = []
    for i in range(count):
        for j in range(i + 1, count):
            blend = Blend(np.array([i, j, j]), np.array([0.5, 0.5, 0.0]), outside=False)
            if tables is None:
                middle = render_part(part, blend, "exact", rule=rule)
            else:
                middle = render_part(part, blend, "tables", tables, rule=rule)
            ends = [premultiply(part.drawings[k].image).astype(np.float32) / 255 for k in (i, j)]
            figures.append((ghost_excess(middle, ends), extra_ink(middle, ends)))
    return figures
