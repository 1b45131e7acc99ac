"""Writing an annotated set: the images it lacks, a head mask and part fills for
see-through layers, ``correspondence.npz``, the check sheet and ``artset.toml`` last.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import numpy.typing as npt

from inkface.authoring._annotate_drawings import Box, Picture
from inkface.authoring._annotate_plan import PartPlan, Plan
from inkface.authoring._annotate_sheet import check_sheet
from inkface.authoring.correspondence import write_correspondence
from inkface.protocol import write_atomic
from inkface.receiver.artset import MANIFEST, ArtSet, Part, load_artset
from inkface.receiver.images import write_png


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


def file_name(text: str) -> str:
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
            output, f"head_{file_name(head.name)}.png", head.image
        )
    cropped_parts = []
    for part in plan.parts:
        prefix = "eyes" if part.name == "eyes" else "mouth"
        pictures = []
        for k, picture in enumerate(part.pictures):
            if picture.file is None:  # from a layered file: written cropped to the region
                image = part.images[k]
                file = _written(output, f"{prefix}_{file_name(picture.name)}.png", image)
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
