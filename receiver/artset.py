"""Art sets: the ``artset.toml`` manifest + RGBA PNG drawings, parsed and validated.

This file knows the art-set format (docs/architecture.md, "Art sets", format 1) and
turns a folder into frozen dataclasses, or a list of every problem with the file, the
drawing and the manifest line; it knows nothing about warping or rendering.

Rules (errors unless marked warning):

- ``format = 1``; ``[meta]`` has a non-empty ``name`` (style/author/licence missing:
  warning) and ``canvas = [width, height]`` (positive integers).
- ``[layout]``: ``pupil_midpoint`` (2 finite numbers; off the canvas: warning),
  ``neutral_pupil`` (2 finite numbers), ``eyes`` and ``mouth`` regions ``[x, y, w, h]``
  (integers, w, h > 0, entirely on the canvas).
- ``[[heads]]`` >= 1, each image exactly canvas-sized (alpha over the middle of a part
  region that is mostly opaque: warning, the part would not show).
- ``[[eyes]]`` / ``[[mouths]]`` >= 1 drawing each; **fewer than 3 is a warning**, not an
  error: the format asks for >= 3, but such a set still loads and the mapping falls back
  (``receiver.mapping``: 1 drawing -> that drawing, 2 -> linear interpolation); likewise
  duplicate or collinear training points are warnings with that fallback.
  Each drawing: unique ``name`` within its part, an ``image`` exactly the region's size,
  ``training`` of k finite numbers (eyes k = 4, mouths k = 3; outside the parameter's
  physical range: warning), ``lines`` a list of ``[[x0, y0], [x1, y1]]`` segments of
  finite numbers, none of zero length, the same count in every drawing of the part
  (endpoints off the drawing: warning; no lines at all: warning, the part cross-fades).
- Image paths are relative to the folder holding ``artset.toml`` (``..`` allowed);
  ``~`` and ``${VAR}`` / ``$VAR`` are expanded first (an unset variable: error naming it).
  Unknown keys: warning.
- Optional keys (for third-party art): ``crop = [x, y, w, h]`` in a part drawing (the
  drawing is that rectangle of the file, transparent past its edges; w, h must equal the
  region's size), ``fill = [r, g, b]`` (the drawing is composited over that opaque
  colour at load), ``mask = "file.png"`` in a head (canvas-sized; the head's alpha is
  multiplied by the mask's alpha if it has one, else by its grey/red channel, / 255).

Coordinates: continuous pixel coordinates of the image they belong to, x right, y down,
origin at the top-left *corner*; pixel (column c, row r) covers [c, c+1) x [r, r+1) and
its centre is (c + 0.5, r + 0.5). Regions are integer pixel offsets on the canvas, so
part pixel (c, r) is canvas pixel (x + c, y + r).
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt

from protocol import EYES_SLICE, MOUTH_SLICE, InkfaceError

from .mapping import PartMapping

__all__ = [
    "ArtSet",
    "ArtSetError",
    "Drawing",
    "Head",
    "Layout",
    "Meta",
    "Part",
    "Problem",
    "Region",
    "installed_artsets",
    "installed_root",
    "load_artset",
    "resolve_artset",
    "validate_artset",
]

logger = logging.getLogger(__name__)

MANIFEST = "artset.toml"
FORMAT = 1
PART_K = {
    "eyes": EYES_SLICE.stop - EYES_SLICE.start,
    "mouths": MOUTH_SLICE.stop - MOUTH_SLICE.start,
}
PART_SLICE = {"eyes": EYES_SLICE, "mouths": MOUTH_SLICE}
PART_REGION = {"eyes": "eyes", "mouths": "mouth"}  # part table -> [layout] region key


class ArtSetError(InkfaceError):
    """An art set could not be found, read or validated (one-line message)."""


@dataclass(frozen=True)
class Problem:
    """One thing wrong with an art set: where (file, drawing, manifest line) and what."""

    file: str
    message: str
    drawing: str | None = None  # e.g. "mouths 'smile'" or "heads[1]"
    line: int | None = None  # 1-based line in the manifest
    severity: Literal["error", "warning"] = "error"

    def __str__(self) -> str:
        where = self.file if self.line is None else f"{self.file}:{self.line}"
        what = f"{self.drawing}: " if self.drawing else ""
        return f"{where}: {self.severity}: {what}{self.message}"


@dataclass(frozen=True)
class Region:
    """A part's rectangle on the canvas, integer pixels."""

    x: int
    y: int
    width: int
    height: int


@dataclass(frozen=True)
class Meta:
    name: str
    style: str
    author: str
    licence: str
    canvas: tuple[int, int]  # width, height


@dataclass(frozen=True)
class Layout:
    pupil_midpoint: tuple[float, float]  # canvas pixels
    neutral_pupil: tuple[float, float]  # frame units (pupil_x, pupil_y)
    eyes: Region
    mouth: Region


@dataclass(frozen=True, eq=False)
class Head:
    """A head drawing: image (H, W, 4) uint8 RGBA straight alpha, canvas-sized."""

    name: str
    image: npt.NDArray[np.uint8]


@dataclass(frozen=True, eq=False)
class Drawing:
    """One eyes or mouth drawing.

    image: (H, W, 4) uint8 RGBA straight alpha, the region's size.
    lines: (L, 2, 2) float32 control lines P -> Q, ``lines[l, 0]`` = P = (x, y) pixels.
    training: (k,) float64 physical units (eyes k = 4, mouths k = 3).
    """

    name: str
    image: npt.NDArray[np.uint8]
    lines: npt.NDArray[np.float32]
    training: npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Part:
    """The eyes or the mouths: drawings of one region, and their expression mapping."""

    name: str  # "eyes" | "mouths"
    region: Region
    drawings: tuple[Drawing, ...]
    mapping: PartMapping

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of every drawing of the part."""
        return self.region.width, self.region.height

    @property
    def training_points(self) -> npt.NDArray[np.float64]:
        """(D, k) float64."""
        return np.stack([d.training for d in self.drawings])

    @property
    def lines(self) -> npt.NDArray[np.float32]:
        """(D, L, 2, 2) float32: every drawing's control lines."""
        return np.stack([d.lines for d in self.drawings])

    @property
    def parameter_slice(self) -> slice:
        """The ten parameters' slice driving this part (protocol.EYES_SLICE / MOUTH_SLICE)."""
        return PART_SLICE[self.name]


@dataclass(frozen=True, eq=False)
class ArtSet:
    meta: Meta
    layout: Layout
    heads: tuple[Head, ...]
    eyes: Part
    mouths: Part
    root: Path  # the folder holding artset.toml
    content_hash: str = ""  # sha256 (hex) of the manifest and every image's bytes
    warnings: tuple[Problem, ...] = field(default=())

    @property
    def parts(self) -> tuple[Part, Part]:
        """(eyes, mouths), in compositing order."""
        return self.eyes, self.mouths

    @property
    def name(self) -> str:
        return self.meta.name


# -- finding sets ------------------------------------------------------------------------


def installed_root() -> Path:
    """The folder of the installed package ``receiver.artsets`` (the bundled sets)."""
    import receiver.artsets as bundled

    return Path(bundled.__file__).resolve().parent


def installed_artsets() -> list[str]:
    """Names (folder names) of the bundled sets, sorted; [] when there are none."""
    root = installed_root()
    return sorted(p.name for p in root.iterdir() if (p / MANIFEST).is_file())


def resolve_artset(name_or_path: str | os.PathLike[str]) -> Path:
    """The manifest path for an installed set's name, a set folder, or an artset.toml path."""
    path = Path(name_or_path).expanduser()
    if path.is_dir() and (path / MANIFEST).is_file():
        return path / MANIFEST
    if path.is_file():
        if path.suffix.lower() != ".toml":
            raise ArtSetError(
                f"{path} is not an art set: give its folder or its {MANIFEST}, "
                "or an installed set's name"
            )
        return path
    text = os.fspath(name_or_path)
    if os.sep not in text and "/" not in text:
        candidate = installed_root() / text / MANIFEST
        if candidate.is_file():
            return candidate
    installed = ", ".join(installed_artsets()) or "none"
    if path.is_dir():
        raise ArtSetError(f"{path}: folder has no {MANIFEST}")
    raise ArtSetError(
        f"no art set {text!r}: not a folder with {MANIFEST} "
        f"nor an installed set (installed: {installed})"
    )


# -- loading and validating ----------------------------------------------------------------


def validate_artset(path: str | os.PathLike[str]) -> list[Problem]:
    """Every problem with the art set at ``path`` (a folder or its artset.toml).

    Errors and warnings alike, in manifest order; [] for a perfect set. Never raises for
    a bad set (an unreadable or missing manifest is a problem too).
    """
    try:
        manifest = resolve_artset(path)
    except ArtSetError as error:
        return [Problem(os.fspath(path), str(error))]
    from ._artset_check import Loader

    return Loader(manifest).run()[1]


def load_artset(name_or_path: str | os.PathLike[str]) -> ArtSet:
    """Load and fully validate an art set; ArtSetError naming the first problem otherwise.

    Never half-succeeds. Warnings (e.g. a part with fewer than 3 drawings) are logged
    and kept in ``ArtSet.warnings``.
    """
    manifest = resolve_artset(name_or_path)
    from ._artset_check import Loader

    artset, problems = Loader(manifest).run()
    errors = [p for p in problems if p.severity == "error"]
    if errors or artset is None:
        more = (
            f" (and {len(errors) - 1} more; run: inkface artset validate {manifest.parent})"
            if len(errors) > 1
            else ""
        )
        raise ArtSetError(f"{errors[0] if errors else 'invalid art set'}{more}")
    for warning in artset.warnings:
        logger.warning("%s", warning)
    return artset
