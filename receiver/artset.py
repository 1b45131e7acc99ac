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
  ``training`` of k finite numbers (eyes k = 4, eye_left / eye_right k = 2, mouths
  k = 3, ``PART_INDICES``; outside the parameter's
  physical range: warning), ``lines`` a list of ``[[x0, y0], [x1, y1]]`` segments of
  finite numbers, none of zero length, the same count in every drawing of the part
  (endpoints off the drawing: warning; no lines at all: warning, the part cross-fades).
- Left and right eyes (issue 21; docs/artsets.md, "Left and right eyes"): instead of
  ``eyes``, ``[layout]`` may give ``eye_left`` and ``eye_right`` regions (both, and then
  no ``eyes`` region and no ``[[eyes]]``) with ``[[eye_left]]`` / ``[[eye_right]]``
  drawings, each ``training`` k = 2 (that eye's eyelid, brow); or a set with ``[[eyes]]``
  may say ``[layout] split_eyes = true`` (the region's middle) or ``= x`` (an integer,
  0 < x < the eyes region's width) to have each eyes drawing cut into those two parts at
  load (``split_eyes``; a half without control lines, or lines crossing the cut:
  warning). ``eye_left`` is the *screen's right* half: see ``split_eyes`` for why.
- Image paths are relative to the folder holding ``artset.toml`` (``..`` allowed);
  ``~`` and ``${VAR}`` / ``$VAR`` are expanded first (an unset variable: error naming it).
  Unknown keys: warning.
- Optional keys (for third-party art): ``crop = [x, y, w, h]`` in a part drawing (the
  drawing is that rectangle of the file, transparent past its edges; w, h must equal the
  region's size), ``fill = [r, g, b]`` (the drawing is composited over that opaque
  colour at load), ``mask = "file.png"`` in a head (canvas-sized; the head's alpha is
  multiplied by the mask's alpha if it has one, else by its grey/red channel, / 255).

Limits (what the renderer can do, and bounded work; each broken one is an error found
from sizes and headers before anything big is read or decoded; docs/artsets.md, "Limits"):

- the manifest is at most ``MAX_MANIFEST_BYTES`` (1 MiB), with arrays and inline tables
  nested at most ``MAX_NESTING`` (32) deep (``tomllib`` recurses);
- the canvas (so every texture: heads, masks, part regions lie on it) at most
  ``RenderLimits.max_side`` pixels per side: the context's GL_MAX_TEXTURE_SIZE,
  GL_MAX_RENDERBUFFER_SIZE and GL_MAX_VIEWPORT_DIMS when validated against one
  (``receiver.gl.render_limits``), else the fixed ceiling ``MAX_SIDE`` (4096; llvmpipe
  draws 16384, desktop GL 3.3 GPUs 8192 or more);
- at most ``MAX_HEADS`` (16) heads and ``MAX_DRAWINGS`` (32, and at most the GL's array
  texture layers) drawings per part, ``MAX_LINES`` (64) control lines per drawing, and
  drawings x (drawings - 1) x lines at most ``MAX_WARP_WORK`` (8192) per part (the warp
  tables' memory grows with the lines, their build time with all three);
- every PNG file at most ``images.MAX_PNG_BYTES`` (64 MiB) and ``images.MAX_PNG_PIXELS``
  (4096 x 4096), and all the set's images together at most ``MAX_TOTAL_PIXELS``
  (64 Mi pixels, 256 MiB as RGBA8).

Dense correspondence (optional; docs/artsets.md, "Dense correspondence"): a file
``correspondence.npz`` beside ``artset.toml`` holds, per drawn part (arrays ``eyes`` and
``mouths``, or ``eye_left``, ``eye_right``, ``mouths``; any may be missing; a split set's
``eyes`` is for its whole drawings, checked so, then sliced onto each half at load:
``ArtSet.drawn_parts``), a (D (D - 1) / 2, h, w, 2) float array: for every
drawing pair i < j the forward map of drawing i onto drawing j (``receiver.warp``'s
``flows``), 2 <= h <= the drawing's height, 2 <= w <= its width, every value finite and
at most ``MAX_FLOW_FACTOR`` times the drawing's larger side; beside it ``eyes_source`` /
``mouths_source``, the part's ``correspondence_digest`` (32 uint8) when it was computed:
a part whose drawings or lines changed since gets a warning and renders without it (as
does one without a digest). The file is at most
``MAX_CORRESPONDENCE_BYTES`` (16 MiB) on disk and unpacked (checked from the zip
directory before anything is decompressed); a broken one is an error. Without it a part
renders with the Beier–Neely warp of its control lines, exactly as before.

Coordinates: continuous pixel coordinates of the image they belong to, x right, y down,
origin at the top-left *corner*; pixel (column c, row r) covers [c, c+1) x [r, r+1) and
its centre is (c + 0.5, r + 0.5). Regions are integer pixel offsets on the canvas, so
part pixel (c, r) is canvas pixel (x + c, y + r).
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

from inkface.protocol import EYES_SLICE, MOUTH_SLICE, InkfaceError, param_index
from inkface.receiver.mapping import PartMapping
from inkface.receiver.warp import flow_at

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
    "RenderLimits",
    "check_render_limits",
    "correspondence_digest",
    "read_correspondence",
    "split_eyes",
    "split_lines",
    "installed_artsets",
    "installed_root",
    "load_artset",
    "resolve_artset",
    "validate_artset",
]

logger = logging.getLogger(__name__)

MANIFEST = "artset.toml"
CORRESPONDENCE = "correspondence.npz"
FORMAT = 1
EYE_SIDES: Final = ("eye_left", "eye_right")
"""The parts of a set with separate eyes (the subject's left eye, then the right)."""
PART_INDICES: Final[dict[str, tuple[int, ...]]] = {
    "eyes": tuple(range(EYES_SLICE.start, EYES_SLICE.stop)),  # eyelids l, r; brows l, r
    "eye_left": (param_index("eyelid_left"), param_index("brow_left")),
    "eye_right": (param_index("eyelid_right"), param_index("brow_right")),
    "mouths": tuple(range(MOUTH_SLICE.start, MOUTH_SLICE.stop)),
}
"""Part name -> the indices of the ten parameters driving it (its training points' axes)."""
PART_K: Final = {name: len(indices) for name, indices in PART_INDICES.items()}
PART_REGION: Final = {  # part table -> [layout] region key
    "eyes": "eyes",
    "eye_left": "eye_left",
    "eye_right": "eye_right",
    "mouths": "mouth",
}

MAX_MANIFEST_BYTES: Final = 2**20
"""Bytes of artset.toml at most (the bundled manifests are ~6 KB)."""
MAX_NESTING: Final = 32
"""Arrays and inline tables nested at most this deep (control lines need 3)."""
MAX_SIDE: Final = 4096
"""Pixels per side of the canvas at most, without a GL context to ask (the bundled
canvases are 512, the third-party example 795 x 908; llvmpipe draws 16384, desktop GL 3.3
GPUs 8192 or more)."""
MAX_HEADS: Final = 16
"""Head drawings at most (each a canvas-sized texture; two or three make the shimmer)."""
MAX_DRAWINGS: Final = 32
"""Drawings per part at most (the bundled sets have 4 and 6; from-video makes <= 32)."""
MAX_LINES: Final = 64
"""Control lines per drawing at most (the bundled sets have 12 and 14, from-video 8 and
4): building a part's warp tables holds ~2 MiB and takes ~9 ms per line and drawing pair
(2 cores), so 64 lines cost ~120 MiB and a 6-drawing part ~17 s before its first cache."""
MAX_WARP_WORK: Final = 8192
"""Ordered drawing pairs x control lines per part at most, D (D - 1) L: the warp tables'
build time (~70 s at the limit on 2 cores, once: then they are cached). The bundled
sets need 420, from-video's largest 7936."""
MAX_TOTAL_PIXELS: Final = 64 * 2**20
"""Pixels of all the set's images together at most (256 MiB as RGBA8: four 4096 x 4096
canvases), counted from the PNG headers before decoding."""


MAX_CORRESPONDENCE_BYTES: Final = 16 * 2**20
"""Bytes of correspondence.npz at most, on disk and unpacked (the bundled ones are ~120 KiB)."""
MAX_FLOW_FACTOR: Final = 2.0
"""A dense-correspondence displacement is at most this many times the drawing's larger side."""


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
class RenderLimits:
    """What the renderer's GL can draw; an art set is validated against it.

    The defaults are the fixed ceiling used without a GL context (``MAX_SIDE`` per side,
    the 256 array layers every GL 3.3 has); ``receiver.gl.render_limits(ctx)`` gives a
    context's own. ``source`` says where the numbers come from, for messages.
    """

    max_texture_size: int = MAX_SIDE
    max_renderbuffer_size: int = MAX_SIDE
    max_viewport: tuple[int, int] = (MAX_SIDE, MAX_SIDE)
    max_array_layers: int = 256
    source: str = "the fixed ceiling without a GL context"

    @property
    def max_side(self) -> int:
        """Pixels per side of the largest canvas: a texture, a framebuffer and a viewport."""
        return min(self.max_texture_size, self.max_renderbuffer_size, *self.max_viewport)

    @property
    def max_drawings(self) -> int:
        """Drawings per part at most: ``MAX_DRAWINGS``, and one array layer each."""
        return min(MAX_DRAWINGS, self.max_array_layers)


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
    """The ``[layout]`` table. ``eyes`` is the region of the ``[[eyes]]`` drawings, or for a
    set with separate eye drawings the box around ``eye_left`` and ``eye_right`` (their
    regions; None otherwise). ``split_eyes``: where a split set's ``[[eyes]]`` drawings are
    cut in two (x in eyes-region pixels), None when they are not."""

    pupil_midpoint: tuple[float, float]  # canvas pixels
    neutral_pupil: tuple[float, float]  # frame units (pupil_x, pupil_y)
    eyes: Region
    mouth: Region
    eye_left: Region | None = None
    eye_right: Region | None = None
    split_eyes: int | None = None

    @property
    def drawn_regions(self) -> tuple[tuple[str, Region], ...]:
        """(region key, region) of every part's drawings as the manifest gives them."""
        if self.eye_left is not None and self.eye_right is not None:
            return ("eye_left", self.eye_left), ("eye_right", self.eye_right), ("mouth", self.mouth)
        return ("eyes", self.eyes), ("mouth", self.mouth)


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
    training: (k,) float64 physical units (eyes k = 4, eye_left / eye_right k = 2,
    mouths k = 3: the parameters ``PART_INDICES`` names).
    """

    name: str
    image: npt.NDArray[np.uint8]
    lines: npt.NDArray[np.float32]
    training: npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Part:
    """One part (eyes, eye_left, eye_right or mouths): drawings of one region, and their
    expression mapping."""

    name: str  # "eyes" | "eye_left" | "eye_right" | "mouths"
    region: Region
    drawings: tuple[Drawing, ...]
    mapping: PartMapping
    flows: npt.NDArray[np.float32] | None = None
    """(D (D - 1) / 2, h, w, 2) dense correspondence (``receiver.warp``), or None."""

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
    def parameter_indices(self) -> tuple[int, ...]:
        """Indices of the ten parameters driving this part (``PART_INDICES``): eyes
        (3, 4, 5, 6), eye_left (3, 5), eye_right (4, 6), mouths (7, 8, 9)."""
        return PART_INDICES[self.name]

    def values(self, params: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """This part's parameters (the last axis) out of the ten: ``params[..., indices]``."""
        return np.asarray(params[..., list(PART_INDICES[self.name])], dtype=np.float64)


@dataclass(frozen=True, eq=False)
class ArtSet:
    """A loaded art set.

    ``parts`` are what is rendered, in compositing order: (eyes, mouths) for a set that
    draws both eyes together, (eye_left, eye_right, mouths) for one with separate eye
    drawings or with ``split_eyes`` (then ``drawn_eyes`` is its ``[[eyes]]`` part as drawn,
    before the split: what dense correspondence and training profiles are made for).
    """

    meta: Meta
    layout: Layout
    heads: tuple[Head, ...]
    parts: tuple[Part, ...]
    root: Path  # the folder holding artset.toml
    content_hash: str = ""  # sha256 (hex) of the manifest, every image's bytes, correspondence.npz
    warnings: tuple[Problem, ...] = field(default=())
    drawn_eyes: Part | None = None

    @property
    def name(self) -> str:
        return self.meta.name

    def part(self, name: str) -> Part:
        """The rendered part called ``name``; ArtSetError naming the set's parts otherwise."""
        for part in self.parts:
            if part.name == name:
                return part
        have = ", ".join(p.name for p in self.parts)
        raise ArtSetError(f"art set {self.name!r} has no part {name!r} (it has {have})")

    @property
    def drawn_parts(self) -> tuple[Part, ...]:
        """The parts as the manifest draws them: ``parts``, with a split set's two eye
        halves replaced by its whole ``[[eyes]]`` part."""
        if self.drawn_eyes is None:
            return self.parts
        return (self.drawn_eyes, *(p for p in self.parts if p.name not in EYE_SIDES))

    @property
    def eyes(self) -> Part:
        """The ``[[eyes]]`` part as drawn (a split set's too); ArtSetError for a set with
        separate ``[[eye_left]]`` / ``[[eye_right]]`` drawings (use ``part``)."""
        return self.drawn_eyes if self.drawn_eyes is not None else self.part("eyes")

    @property
    def mouths(self) -> Part:
        return self.part("mouths")

    def with_drawn_parts(self, changed: Mapping[str, Part]) -> ArtSet:
        """The set with some drawn parts replaced (by name; e.g. with flows or a user's
        training points); a split set's halves are cut again from a new ``eyes``."""
        drawn_eyes = self.drawn_eyes
        if drawn_eyes is not None and "eyes" in changed:
            drawn_eyes = changed["eyes"]
            assert self.layout.split_eyes is not None
            left, right = split_eyes(drawn_eyes, self.layout.split_eyes)
            changed = {**changed, "eye_left": left, "eye_right": right}
        parts = tuple(changed.get(p.name, p) for p in self.parts)
        return replace(self, parts=parts, drawn_eyes=drawn_eyes)

    def training_by_part(
        self, training: Mapping[str, npt.ArrayLike]
    ) -> dict[str, npt.NDArray[np.float64]]:
        """Per-part training points ({part name: (D, k)}) for the rendered parts: a split
        set's ``eyes`` (D, 4) points become its halves' (D, 2), as ``split_eyes`` does."""
        out = {name: np.asarray(points, dtype=np.float64) for name, points in training.items()}
        if self.drawn_eyes is not None and "eyes" in out and out["eyes"].ndim == 2:
            points = out.pop("eyes")
            for side in EYE_SIDES:
                out.setdefault(side, points[:, list(_columns_of(side))])
        return out

    @functools.cached_property
    def head_box(self) -> tuple[float, float, float, float]:
        """(x0, y0, x1, y1) canvas pixels (edges): the box around every head drawing's
        alpha > 0 (the whole canvas when no head has a visible pixel); what the output is
        fitted to (``reference.canvas_to_output``). Computed once, on first use."""
        canvas_w, canvas_h = self.meta.canvas
        seen = np.zeros((canvas_h, canvas_w), dtype=bool)
        for head in self.heads:
            alpha = head.image[..., 3] > 0
            h, w = min(canvas_h, alpha.shape[0]), min(canvas_w, alpha.shape[1])
            seen[:h, :w] |= alpha[:h, :w]
        rows, cols = np.flatnonzero(seen.any(axis=1)), np.flatnonzero(seen.any(axis=0))
        if not rows.size:
            return 0.0, 0.0, float(canvas_w), float(canvas_h)
        return float(cols[0]), float(rows[0]), float(cols[-1] + 1), float(rows[-1] + 1)


# -- splitting eyes -----------------------------------------------------------------------


def split_eyes(part: Part, at: int) -> tuple[Part, Part]:
    """(eye_left, eye_right): an ``eyes`` part cut in two at x = ``at`` (region pixels).

    Which half is which: the tracker measures the camera image as it is, not mirrored,
    and names the eyes by the subject's own sides, so the subject's left eye is at the
    image's right; the renderer places the cartoon as the camera sees the face (pupil_x
    = 0 at the frame's left edge, nothing flipped). So **eye_left is the right half**
    ([at, width), on the screen's right, as the subject's left eye is in the camera
    frames the demo shows) and eye_right the left half ([0, at)).

    Each half has its columns of every drawing, the control lines whose both endpoints
    lie in it in every drawing (shifted into its own pixels), the training points' values
    of its side (eyelid, brow), a mapping of those, and its columns of the flows (dense
    correspondence, resampled onto the half's own node grid) when the part has them.
    """
    region = part.region
    halves = {
        "eye_right": (0, at),
        "eye_left": (at, region.width),
    }
    made = {side: _eye_half(part, side, start, stop) for side, (start, stop) in halves.items()}
    return made["eye_left"], made["eye_right"]


def split_lines(part: Part, at: int) -> dict[str, npt.NDArray[np.bool_]]:
    """{side: (L,) bool}: the control lines of an ``eyes`` part wholly in each half of a
    cut at x = ``at`` in every drawing (``split_eyes``); a line in neither crosses it."""
    xs = part.lines[..., 0]
    left: npt.NDArray[np.bool_] = np.asarray((xs >= at).all(axis=(0, 2)))
    right: npt.NDArray[np.bool_] = np.asarray((xs <= at).all(axis=(0, 2)))
    return {"eye_left": left, "eye_right": right}


def _columns_of(side: str) -> tuple[int, ...]:
    """Where a side's parameters sit among the ``eyes`` part's four."""
    return tuple(PART_INDICES["eyes"].index(i) for i in PART_INDICES[side])


def _eye_half(part: Part, side: str, start: int, stop: int) -> Part:
    region = part.region
    keep = split_lines(part, start if side == "eye_left" else stop)[side]
    columns = list(_columns_of(side))
    drawings = []
    for drawing in part.drawings:
        image = np.ascontiguousarray(drawing.image[:, start:stop])
        lines = np.ascontiguousarray(drawing.lines[keep], dtype=np.float32)
        lines[..., 0] -= start
        training = np.ascontiguousarray(drawing.training[columns])
        for array in (image, lines, training):
            array.flags.writeable = False
        drawings.append(Drawing(drawing.name, image, lines, training))
    names = tuple(d.name for d in drawings)
    mapping = PartMapping(np.stack([d.training for d in drawings]), names, log_warnings=False)
    flows = None if part.flows is None else _flow_columns(part.flows, part.size, start, stop)
    half = Region(region.x + start, region.y, stop - start, region.height)
    return Part(side, half, tuple(drawings), mapping, flows)


def _flow_columns(
    flows: npt.NDArray[np.float32], size: tuple[int, int], start: int, stop: int
) -> npt.NDArray[np.float32]:
    """The flows (P, h, w, 2) of a (W, H) drawing on its columns [start, stop): the same
    rows, and about as many node columns per pixel, read bilinearly at the half's own
    node positions ((c + 0.5) (stop - start) / w' + start); displacements are unchanged."""
    width, height = size
    rows, cols = flows.shape[1], flows.shape[2]
    half_cols = max(2, round(cols * (stop - start) / width))
    xs = (np.arange(half_cols) + 0.5) * (stop - start) / half_cols + start
    ys = (np.arange(rows) + 0.5) * height / rows
    points = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    out = np.zeros((flows.shape[0], rows, half_cols, 2), dtype=np.float32)
    for pair, flow in enumerate(flows):
        out[pair] = flow_at(flow, size, points).reshape(rows, half_cols, 2)
    out.flags.writeable = False
    return out


# -- finding sets ------------------------------------------------------------------------


def installed_root() -> Path:
    """The folder of the installed package ``artsets`` (the bundled sets)."""
    import inkface.artsets as bundled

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


def validate_artset(
    path: str | os.PathLike[str], limits: RenderLimits | None = None
) -> list[Problem]:
    """Every problem with the art set at ``path`` (a folder or its artset.toml).

    Errors and warnings alike, in manifest order; [] for a perfect set. Never raises for
    a bad set (an unreadable or missing manifest is a problem too). ``limits``: what the
    GL that will render it can draw (``receiver.gl.render_limits(ctx)``); by default the
    fixed ceiling, so a set without errors renders on any GL 3.3.
    """
    try:
        manifest = resolve_artset(path)
    except ArtSetError as error:
        return [Problem(os.fspath(path), str(error))]
    from inkface.receiver._artset_check import Loader

    artset, problems = Loader(manifest, limits or RenderLimits()).run()
    if artset is not None:
        problems = problems + read_correspondence(artset)[1]
    return problems


def load_artset(name_or_path: str | os.PathLike[str], limits: RenderLimits | None = None) -> ArtSet:
    """Load and fully validate an art set; ArtSetError naming the first problem otherwise.

    Never half-succeeds. Warnings (e.g. a part with fewer than 3 drawings) are logged
    and kept in ``ArtSet.warnings``. ``limits`` as for ``validate_artset``.
    """
    manifest = resolve_artset(name_or_path)
    from inkface.receiver._artset_check import Loader

    artset, problems = Loader(manifest, limits or RenderLimits()).run()
    if artset is not None:
        flows, dense_problems = read_correspondence(artset)
        problems = problems + dense_problems
        if flows:
            parts = {p.name: replace(p, flows=flows.get(p.name)) for p in artset.drawn_parts}
            digest = hashlib.sha256(artset.content_hash.encode())
            digest.update((artset.root / CORRESPONDENCE).read_bytes())
            artset = replace(artset.with_drawn_parts(parts), content_hash=digest.hexdigest())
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


def check_render_limits(artset: ArtSet, limits: RenderLimits) -> None:
    """ArtSetError unless a loaded set fits ``limits`` (a context's, when it is smaller
    than the ceiling the set was loaded with): canvas side and drawings per part."""
    width, height = artset.meta.canvas
    if max(width, height) > limits.max_side:
        raise ArtSetError(
            f"{artset.root / MANIFEST}: error: canvas {width}x{height} is larger than the "
            f"renderer can draw: at most {limits.max_side} pixels per side ({limits.source})"
        )
    for part in artset.parts:
        if len(part.drawings) > limits.max_drawings:
            raise ArtSetError(
                f"{artset.root / MANIFEST}: error: {len(part.drawings)} [[{part.name}]] "
                f"drawings, at most {limits.max_drawings} ({limits.source})"
            )


def read_correspondence(
    artset: ArtSet,
) -> tuple[dict[str, npt.NDArray[np.float32]], list[Problem]]:
    """The set's dense correspondence ({part name: flows}) and the problems with its
    ``correspondence.npz`` ({} and [] without one); see the module docstring."""
    path = artset.root / CORRESPONDENCE
    if not path.is_file():
        return {}, []
    name = os.fspath(path)
    try:
        arrays = _read_npz(path)
    except (OSError, ValueError, zipfile.BadZipFile) as error:
        return {}, [Problem(name, f"can't read the dense correspondence: {error}")]
    flows: dict[str, npt.NDArray[np.float32]] = {}
    problems: list[Problem] = []
    parts = {p.name: p for p in artset.drawn_parts}  # a split set's: its whole eyes
    digests = {f"{p}{_SOURCE}" for p in parts}
    for key in sorted(set(arrays) - set(parts) - digests):
        problems.append(Problem(name, f"unknown array {key!r}", severity="warning"))
    for key in sorted(set(arrays) & set(parts)):
        part, array = parts[key], arrays[key]
        message = _flow_problem(array, part)
        if message:
            problems.append(Problem(name, message, drawing=key))
        elif arrays.get(f"{key}{_SOURCE}", np.zeros(0)).tobytes() != correspondence_digest(part):
            problems.append(
                Problem(
                    name,
                    "stale: computed for other drawings or lines, so not used; "
                    "recompute it: python -m inkface.authoring.correspondence "
                    f"{artset.root}",
                    drawing=key,
                    severity="warning",
                )
            )
        else:
            flows[key] = np.ascontiguousarray(array, dtype=np.float32)
            flows[key].flags.writeable = False
    return flows, problems


_SOURCE = "_source"


def correspondence_digest(part: Part) -> bytes:
    """sha256 (32 bytes) of what a part's dense correspondence is computed from: its
    drawings' sizes, pixels and control lines, in order."""
    digest = hashlib.sha256(b"inkface-correspondence-1")
    for drawing in part.drawings:
        digest.update(repr((drawing.image.shape, drawing.lines.shape)).encode())
        digest.update(np.ascontiguousarray(drawing.image).tobytes())
        digest.update(np.ascontiguousarray(drawing.lines, dtype=np.float32).tobytes())
    return digest.digest()


def _read_npz(path: Path) -> dict[str, npt.NDArray[np.float64]]:
    if path.stat().st_size > MAX_CORRESPONDENCE_BYTES:
        raise ValueError(f"larger than {MAX_CORRESPONDENCE_BYTES} bytes")
    with zipfile.ZipFile(path) as archive:
        unpacked = sum(info.file_size for info in archive.infolist())
        if unpacked > MAX_CORRESPONDENCE_BYTES:
            raise ValueError(f"unpacks to {unpacked} bytes, more than {MAX_CORRESPONDENCE_BYTES}")
    with np.load(path, allow_pickle=False) as data:
        return {key: np.asarray(data[key]) for key in data.files}


def _flow_problem(array: npt.NDArray[np.float64], part: Part) -> str | None:
    count = len(part.drawings)
    width, height = part.size
    pairs = count * (count - 1) // 2
    if array.dtype.kind != "f":
        return f"flows have dtype {array.dtype}, expected floats"
    if array.ndim != 4 or array.shape[0] != pairs or array.shape[3] != 2:
        return f"flows have shape {array.shape}, expected ({pairs}, h, w, 2) for {count} drawings"
    if not (2 <= array.shape[1] <= height and 2 <= array.shape[2] <= width):
        return f"flow grid {array.shape[2]}x{array.shape[1]} is not within 2x2..{width}x{height}"
    if not np.isfinite(array).all():
        return "flows hold a value that is not finite"
    bound = MAX_FLOW_FACTOR * max(width, height)
    if float(np.abs(array).max(initial=0.0)) > bound:
        return f"a flow displacement is larger than {bound:g} pixels"
    return None
