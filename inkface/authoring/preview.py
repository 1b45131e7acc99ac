"""``inkface artset preview NAME -o sheet.png``: a contact sheet of one art set.

This file knows how to lay out a picture of an art set for a person to judge it; it
knows nothing about parsing (``receiver.artset``) or warping (``receiver.warp``,
``receiver.reference``), which it calls. No OpenCV here (receiver/ doesn't import cv2):
lines, dots and the small labels are drawn with numpy.

The sheet, top to bottom:

1. the title (set name, style, author, licence);
2. the heads over a grey checkerboard (so the feathered holes over the eye and mouth
   regions show), then the neutral face composed by the reference renderer
   (``compose_canvas``) over white, with the region rectangles outlined;
3. every eye drawing, then every mouth drawing, each with its control lines overlaid:
   a dot at P, an arrow head at Q, and one colour per line *index*, so the same colour
   must sit on the same feature in every drawing of a part (a line that changes colour
   from one drawing to the next, or a feature without lines, is what to look for);
4. per part, a grid of in-betweens sampled evenly across the part's 2-D PCA plane (the
   plane ``receiver.mapping.PartMapping`` triangulates): each cell is the polymorph
   rendered by ``receiver.reference.render_part`` for the query that projects to the
   cell's centre. Cells outside the training points' convex hull get a grey frame (the
   mapping clamps them to the hull); a cell nearest a training point gets a dark frame.
   Ghosting (double contours), blur and tearing show up here at a glance.
"""

from __future__ import annotations

import argparse
import colorsys
import math
from pathlib import Path

import numpy as np
import numpy.typing as npt

from inkface.protocol import InkfaceError, check_output
from inkface.receiver.artset import ArtSet, Part, load_artset
from inkface.receiver.images import write_png
from inkface.receiver.mapping import Blend
from inkface.receiver.reference import (
    blend_samples,
    compose_canvas,
    pixel_centres,
    premultiply,
    render_part,
    sample_crisp,
)
from inkface.receiver.warp import WarpTables, beier_neely, polymorph_lines

__all__ = ["configure", "run", "contact_sheet", "inbetween_grid", "parse_grid", "render_exact"]

Image = npt.NDArray[np.float32]  # (H, W, 3) float32 RGB in [0, 1]
FloatArray = npt.NDArray[np.float64]

BACKGROUND = (0.96, 0.96, 0.95)
INK = (0.12, 0.12, 0.14)
GAP = 12
MAX_GRID = 16  # in-betweens per side; 16x16 already takes a while with method exact
EXACT_BAND = 2**18  # pixels x control lines per Beier-Neely call of method exact (~4 MiB each)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "artset", metavar="NAME", help="installed set's name, a set folder, or its artset.toml"
    )
    parser.add_argument(
        "-o",
        "--output",
        required=True,
        type=Path,
        metavar="SHEET.png",
        help="where to write the sheet",
    )
    parser.add_argument(
        "--grid",
        default="6x4",
        metavar="COLSxROWS",
        help="in-between samples across each part's PCA plane, 1..16 each (default 6x4)",
    )
    parser.add_argument(
        "--method",
        choices=("tables", "exact"),
        default="tables",
        help="polymorph: the fast warp tables (default, what the renderers draw) or exact",
    )
    parser.add_argument(
        "--lines", action="store_true", help="also overlay the in-between control lines"
    )


def run(args: argparse.Namespace) -> int:
    cols, rows = parse_grid(args.grid)
    check_output(args.output, "contact sheet")  # before the slow part, not after
    artset = load_artset(args.artset)
    sheet = contact_sheet(artset, grid=(cols, rows), method=args.method, inbetween_lines=args.lines)
    write_png(args.output, sheet, what="contact sheet")
    height, width = sheet.shape[:2]
    counts = "".join(f"{len(p.drawings)} {p.name}, " for p in artset.parts)
    print(
        f"{args.output}: {width}x{height} contact sheet of {artset.name!r} "
        f"({len(artset.heads)} heads, {counts}"
        f"{cols}x{rows} in-betweens per part, method {args.method})"
    )
    return 0


# -- the sheet ---------------------------------------------------------------------------


def parse_grid(text: str) -> tuple[int, int]:
    """``"6x4"`` -> (6, 4); InkfaceError unless COLSxROWS with each side 1..MAX_GRID."""
    try:
        cols, rows = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InkfaceError(f"--grid {text!r} is not COLSxROWS (e.g. 6x4)") from None
    if not (1 <= cols <= MAX_GRID and 1 <= rows <= MAX_GRID):
        raise InkfaceError(f"--grid {text!r} is out of range: each side must be 1..{MAX_GRID}")
    return cols, rows


def contact_sheet(
    artset: ArtSet,
    grid: tuple[int, int] = (6, 4),
    method: str = "tables",
    inbetween_lines: bool = False,
) -> npt.NDArray[np.uint8]:
    """(H, W, 3) uint8 RGB: the whole contact sheet (see the module docstring)."""
    meta = artset.meta
    blocks: list[Image] = [
        text_block(f"{meta.name}: {meta.style}", 3),
        text_block(
            f"by {meta.author}, licence {meta.licence}; canvas {meta.canvas[0]}x{meta.canvas[1]}", 2
        ),
    ]
    # heads and the neutral face
    heads = [labelled(checker_under(h.image), f"head {h.name}") for h in artset.heads]
    neutral = compose_canvas(artset, np.full(10, np.nan), 0, "tables")  # NaN -> neutral values
    face = over_colour(neutral, (1.0, 1.0, 1.0))
    for region in (part.region for part in artset.parts):
        rectangle(face, region.x, region.y, region.width, region.height, (0.85, 0.3, 0.3))
    heads.append(labelled(face, "neutral face, regions"))
    blocks.append(row(heads, scale_to=min(320, meta.canvas[1])))
    for part in artset.parts:
        count = len(part.lines[0]) if len(part.drawings) else 0
        blocks.append(
            text_block(f"{part.name}: {len(part.drawings)} drawings, {count} control lines each", 2)
        )
        tiles = []
        for drawing in part.drawings:
            tile = over_colour(
                drawing.image.astype(np.float32) / 255.0, (1.0, 1.0, 1.0), premultiplied=False
            )
            draw_lines(tile, drawing.lines)
            numbers = ", ".join(f"{v:g}" for v in drawing.training)
            tiles.append(labelled(tile, f"{drawing.name} [{numbers}]"))
        width, height = part.size
        blocks.append(
            row(tiles, scale_to=_tile_height(width, height) + (tiles[0].shape[0] - height))
        )
    for part in artset.parts:
        cols, rows_ = grid
        blocks.append(
            text_block(
                f"{part.name}: in-betweens across the PCA plane ({cols}x{rows_}, {method}); "
                "grey frame = outside the hull, dark frame = nearest a drawing",
                2,
            )
        )
        blocks.append(inbetween_grid(part, grid, method, inbetween_lines))
    return to_uint8(stack(blocks))


def render_exact(part: Part, blend: Blend) -> npt.NDArray[np.float32]:
    """``reference.render_part(part, blend, "exact")`` in bands of rows: (h, w, 4) float32.

    The same pixels, but each Beier-Neely call sees at most ``EXACT_BAND`` pixels x
    control lines, so memory stays a few MiB whatever the region's size and line count
    (in one call it is ~100 bytes per pixel and line: 6 GiB for a 1000 x 1000 region of
    64 lines).
    """
    width, height = part.size
    lines = part.lines
    in_between = polymorph_lines(lines, blend.indices, blend.weights)
    rows = max(1, EXACT_BAND // (width * max(lines.shape[1], 1)))
    samples, used = [], []
    for index, weight in zip(blend.indices, blend.weights, strict=True):
        if weight <= 0:
            continue
        i = int(index)
        texture = premultiply(part.drawings[i].image)
        out = np.zeros((height, width, 4), dtype=np.float32)
        for top in range(0, height, rows):
            band = min(rows, height - top)
            centres = pixel_centres(width, band) + np.array([0.0, top])
            source = beier_neely(centres.reshape(-1, 2), in_between, lines[i])
            out[top : top + band] = sample_crisp(texture, source.reshape(band, width, 2))
        samples.append(out)
        used.append(float(weight))
    return blend_samples(samples, used) if samples else np.zeros((height, width, 4), np.float32)


def inbetween_grid(
    part: Part, grid: tuple[int, int] = (6, 4), method: str = "tables", lines: bool = False
) -> Image:
    """The part's in-betweens on a cols x rows grid over its PCA plane, as one image."""
    mapping = part.mapping
    cols, rows_ = grid
    points = mapping.points
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = np.maximum(hi - lo, 1e-6)
    lo, hi = lo - 0.08 * span, hi + 0.08 * span
    tables = WarpTables.build(part) if method == "tables" else None
    width, height = part.size
    nearest: dict[int, tuple[int, int]] = {}
    centres = {}
    for r in range(rows_):
        for c in range(cols):
            u = (c + 0.5) / cols
            v = (r + 0.5) / rows_
            # PCA axis 1 across, axis 2 down (top = high values)
            centres[(r, c)] = np.array([lo[0] + u * (hi[0] - lo[0]), hi[1] - v * (hi[1] - lo[1])])
    for d, p in enumerate(points):
        cell = min(centres, key=lambda rc: float(np.sum((centres[rc] - p) ** 2)))
        nearest[d] = cell
    cells_near = set(nearest.values())
    tiles = []
    for r in range(rows_):
        line_tiles = []
        for c in range(cols):
            plane = centres[(r, c)]
            query = mapping.mean + mapping.scale * (plane @ mapping.axes)
            blend = mapping.blend(query)
            image = (
                render_exact(part, blend)
                if method == "exact"
                else render_part(part, blend, method, tables)  # type: ignore[arg-type]
            )
            tile = over_colour(image, (1.0, 1.0, 1.0))
            if lines:
                mixed = np.einsum("d,dlpq->lpq", blend.weights, part.lines[blend.indices])
                draw_lines(tile, mixed)
            tile = resize(tile, _tile_height(width, height))
            framed = np.empty((tile.shape[0] + 6, tile.shape[1] + 6, 3), np.float32)
            colour = (
                (0.2, 0.2, 0.25)
                if (r, c) in cells_near
                else (0.7, 0.7, 0.7)
                if blend.outside
                else BACKGROUND
            )
            framed[:] = colour
            framed[3:-3, 3:-3] = tile
            line_tiles.append(framed)
        tiles.append(row(line_tiles, gap=4))
    return stack(tiles, gap=4)


MAX_TILE_WIDTH = 300  # larger part drawings are shown scaled down to this width


def _tile_height(width: int, height: int) -> int:
    return max(int(round(height * min(1.0, MAX_TILE_WIDTH / width))), 1)


# -- drawing helpers (numpy only) ----------------------------------------------------------


def to_uint8(image: Image) -> npt.NDArray[np.uint8]:
    return np.clip(np.floor(image * 255.0 + 0.5), 0, 255).astype(np.uint8)


def over_colour(
    rgba: npt.ArrayLike, colour: tuple[float, float, float], premultiplied: bool = True
) -> Image:
    """RGBA float (premultiplied unless told) over an opaque colour -> RGB float."""
    image = np.asarray(rgba, dtype=np.float32)
    alpha = image[..., 3:4]
    rgb = image[..., :3] if premultiplied else image[..., :3] * alpha
    return np.ascontiguousarray(rgb + (1.0 - alpha) * np.asarray(colour, np.float32))


def checker_under(rgba8: npt.NDArray[np.uint8], cell: int = 16) -> Image:
    h, w = rgba8.shape[:2]
    ys, xs = np.mgrid[0:h, 0:w]
    board = np.where(((ys // cell + xs // cell) % 2)[..., None] == 0, 0.78, 0.62).astype(np.float32)
    board = np.repeat(board, 3, axis=2)
    image = rgba8.astype(np.float32) / 255.0
    alpha = image[..., 3:4]
    return image[..., :3] * alpha + board * (1.0 - alpha)


def line_colour(index: int, count: int) -> tuple[float, float, float]:
    hue = (index * 0.61803398875) % 1.0
    return colorsys.hsv_to_rgb(hue, 0.9, 0.85)


def draw_lines(image: Image, lines: npt.ArrayLike) -> None:
    """Control lines P -> Q (continuous pixels) over ``image``, one colour per index."""
    segs = np.asarray(lines, dtype=np.float64)
    for index, (p, q) in enumerate(segs):
        colour = line_colour(index, len(segs))
        segment(image, p, q, colour, 1.6)
        d = q - p
        length = math.hypot(*d)
        if length > 1e-6:
            d = d / length
            n = np.array([-d[1], d[0]])
            head = min(6.0, 0.4 * length)
            segment(image, q, q - d * head + n * head * 0.5, colour, 1.6)
            segment(image, q, q - d * head - n * head * 0.5, colour, 1.6)
        disc(image, p, 2.2, colour)


def segment(
    image: Image,
    p: npt.ArrayLike,
    q: npt.ArrayLike,
    colour: tuple[float, float, float],
    width: float,
) -> None:
    """An antialiased line of ``width`` px from p to q (continuous pixel coordinates)."""
    p, q = np.asarray(p, np.float64), np.asarray(q, np.float64)
    h, w = image.shape[:2]
    pad = width + 1.0
    x0 = max(int(math.floor(min(p[0], q[0]) - pad)), 0)
    x1 = min(int(math.ceil(max(p[0], q[0]) + pad)), w)
    y0 = max(int(math.floor(min(p[1], q[1]) - pad)), 0)
    y1 = min(int(math.ceil(max(p[1], q[1]) + pad)), h)
    if x1 <= x0 or y1 <= y0:
        return
    ys, xs = np.mgrid[y0:y1, x0:x1].astype(np.float64) + 0.5
    d = q - p
    dd = float(d @ d)
    t = (
        np.clip(((xs - p[0]) * d[0] + (ys - p[1]) * d[1]) / dd, 0.0, 1.0)
        if dd > 0
        else np.zeros_like(xs)
    )
    dist = np.hypot(xs - (p[0] + t * d[0]), ys - (p[1] + t * d[1]))
    alpha = np.clip(width / 2.0 + 0.5 - dist, 0.0, 1.0).astype(np.float32)[..., None]
    window = image[y0:y1, x0:x1]
    window += (np.asarray(colour, np.float32) - window) * alpha


def disc(
    image: Image, centre: npt.ArrayLike, radius: float, colour: tuple[float, float, float]
) -> None:
    c = np.asarray(centre, np.float64)
    segment(image, c, c + (1e-3, 0.0), colour, 2.0 * radius)


def rectangle(
    image: Image, x: float, y: float, w: float, h: float, colour: tuple[float, float, float]
) -> None:
    corners = [(x, y), (x + w, y), (x + w, y + h), (x, y + h)]
    for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
        segment(image, a, b, colour, 1.5)


def resize(image: Image, height: int) -> Image:
    """Area-average (down) or nearest (up) resize to ``height`` rows, aspect kept."""
    h, w = image.shape[:2]
    if h == height:
        return image
    width = max(int(round(w * height / h)), 1)
    ys = np.arange(height + 1) * h / height
    xs = np.arange(width + 1) * w / width
    if height < h:
        # box filter via cumulative sums
        cum = np.zeros((h + 1, w + 1, image.shape[2]), np.float64)
        cum[1:, 1:] = image.cumsum(axis=0).cumsum(axis=1)

        def at(yv: npt.NDArray[np.float64], xv: npt.NDArray[np.float64]) -> FloatArray:
            y0 = np.floor(yv).astype(int)
            x0 = np.floor(xv).astype(int)
            corner: FloatArray = cum[np.clip(y0, 0, h)][:, np.clip(x0, 0, w)]
            return corner

        total = (
            at(ys[1:], xs[1:]) - at(ys[:-1], xs[1:]) - at(ys[1:], xs[:-1]) + at(ys[:-1], xs[:-1])
        )
        area = (np.floor(ys[1:]) - np.floor(ys[:-1]))[:, None, None] * (
            np.floor(xs[1:]) - np.floor(xs[:-1])
        )[None, :, None]
        averaged: Image = (total / np.maximum(area, 1)).astype(np.float32)
        return averaged
    yi = np.minimum((np.arange(height) * h / height).astype(int), h - 1)
    xi = np.minimum((np.arange(width) * w / width).astype(int), w - 1)
    nearest: Image = image[yi][:, xi]
    return nearest


def row(tiles: list[Image], gap: int = GAP, scale_to: int | None = None) -> Image:
    if scale_to:
        tiles = [resize(t, scale_to) for t in tiles]
    height = max(t.shape[0] for t in tiles)
    width = sum(t.shape[1] for t in tiles) + gap * (len(tiles) - 1)
    out = np.empty((height, width, 3), np.float32)
    out[:] = BACKGROUND
    x = 0
    for t in tiles:
        out[: t.shape[0], x : x + t.shape[1]] = t
        x += t.shape[1] + gap
    return out


def stack(blocks: list[Image], gap: int = GAP) -> Image:
    width = max(b.shape[1] for b in blocks) + 2 * gap
    height = sum(b.shape[0] for b in blocks) + gap * (len(blocks) + 1)
    out = np.empty((height, width, 3), np.float32)
    out[:] = BACKGROUND
    y = gap
    for b in blocks:
        out[y : y + b.shape[0], gap : gap + b.shape[1]] = b
        y += b.shape[0] + gap
    return out


def labelled(tile: Image, label: str) -> Image:
    text = text_block(label, 1, width=tile.shape[1])
    return stack_tight([tile, text])


def stack_tight(blocks: list[Image]) -> Image:
    width = max(b.shape[1] for b in blocks)
    out = np.empty((sum(b.shape[0] for b in blocks) + 3 * (len(blocks) - 1), width, 3), np.float32)
    out[:] = BACKGROUND
    y = 0
    for b in blocks:
        out[y : y + b.shape[0], : b.shape[1]] = b
        y += b.shape[0] + 3
    return out


# A 3x5 pixel font: enough to name drawings and print numbers. Unknown characters are blank.
_FONT = {
    "a": "010101111101101",
    "b": "110101110101110",
    "c": "011100100100011",
    "d": "110101101101110",
    "e": "111100110100111",
    "f": "111100110100100",
    "g": "011100101101011",
    "h": "101101111101101",
    "i": "111010010010111",
    "j": "001001001101010",
    "k": "101101110101101",
    "l": "100100100100111",
    "m": "101111111101101",
    "n": "110101101101101",
    "o": "010101101101010",
    "p": "110101110100100",
    "q": "010101101110011",
    "r": "110101110101101",
    "s": "011100010001110",
    "t": "111010010010010",
    "u": "101101101101111",
    "v": "101101101101010",
    "w": "101101111111101",
    "x": "101101010101101",
    "y": "101101010010010",
    "z": "111001010100111",
    "0": "111101101101111",
    "1": "010110010010111",
    "2": "110001010100111",
    "3": "110001010001110",
    "4": "101101111001001",
    "5": "111100110001110",
    "6": "011100111101111",
    "7": "111001010010010",
    "8": "111101111101111",
    "9": "111101111001110",
    ".": "000000000000010",
    ",": "000000000010100",
    ":": "000010000010000",
    "-": "000000111000000",
    "_": "000000000000111",
    "(": "010100100100010",
    ")": "010001001001010",
    "[": "110100100100110",
    "]": "011001001001011",
    "/": "001001010100100",
    "'": "010010000000000",
    '"': "101101000000000",
    "=": "000111000111000",
    "+": "000010111010000",
    ";": "000010000010100",
    "!": "010010010000010",
    "?": "110001010000010",
    "*": "000101010101000",
    "<": "001010100010001",
    ">": "100010001010100",
    "&": "010101010101011",
    "%": "101001010100101",
    "#": "101111101111101",
}


def text_block(
    text: str, scale: int = 2, width: int | None = None, colour: tuple[float, float, float] = INK
) -> Image:
    """One line of ``text`` in the 3x5 font at ``scale`` (clipped to ``width`` if given)."""
    glyph_w, glyph_h = 4 * scale, 5 * scale
    natural = max(len(text) * glyph_w, 1)
    out_w = width or natural
    out = np.empty((glyph_h + 2 * scale, out_w, 3), np.float32)
    out[:] = BACKGROUND
    for i, ch in enumerate(text.lower()):
        bits = _FONT.get(ch)
        x = i * glyph_w
        if bits is None or x + 3 * scale > out_w:
            continue
        cell = np.array([int(b) for b in bits], np.float32).reshape(5, 3)
        cell = np.kron(cell, np.ones((scale, scale), np.float32))
        window = out[scale : scale + glyph_h, x : x + 3 * scale]
        window += (np.asarray(colour, np.float32) - window) * cell[..., None]
    return out
