"""The drawings ``inkface artset annotate`` starts from: a folder of PNGs or a layered
file (``layered.read_layered``), checked; each part's region on the canvas, its
reference drawing and its region-sized images (docs/annotate.md, "A folder of drawings").
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from inkface.authoring._annotate_ink import ink_mask
from inkface.authoring.layered import read_layered
from inkface.protocol import InkfaceError
from inkface.receiver.images import read_png

logger = logging.getLogger(__name__)

# -- the drawings ----------------------------------------------------------------------------

PARTS = ("eyes", "mouths")
REGION_KEY = {"eyes": "eyes", "mouths": "mouth"}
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


def bounding_box(mask: npt.NDArray[np.bool_]) -> Box | None:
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
    box = bounding_box(visible)
    if box is not None and box[2] * box[3] < width * height:
        x, y, w, h = box
        if float(visible[y : y + h, x : x + w].mean()) >= SHEET_FILL:
            return box
    inked = bounding_box(ink)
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
