"""A small, valid, generated art set for tests and benchmarks (no bundled art needed).

This file knows how to draw a crude but complete art set with numpy alone (2x2
supersampled shapes: ellipses, strokes) and write it in format 1; it knows nothing
about loading (``receiver.artset`` reads what it writes). Deterministic: the same
arguments always write the same bytes.

``make_tiny_artset(folder)`` writes a 256x256-canvas set: 4 mouths (neutral, smile, open,
"O"), 3 eyes (open, closed, wide with raised brows), 2 heads (for shimmer), control lines
placed on the features (4 per mouth, 6 per eyes drawing), written one segment per
manifest line.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from inkface.receiver.images import write_png

__all__ = ["make_tiny_artset", "TINY_CANVAS", "TINY_EYES_REGION", "TINY_MOUTH_REGION"]

TINY_CANVAS = (256, 256)
TINY_EYES_REGION = (48, 60, 160, 72)  # x, y, w, h
TINY_MOUTH_REGION = (78, 158, 100, 64)
_SKIN = (238, 204, 170)
_INK = (40, 28, 30)
_LIP = (150, 45, 55)
_WHITE = (252, 250, 246)
_IRIS = (60, 95, 160)
_SS = 2  # supersampling factor

Floats = npt.NDArray[np.float64]


@dataclass(frozen=True)
class _Mouth:
    name: str
    width: float  # corner to corner, pixels
    up: float  # upper lip height above the centre line
    down: float  # lower lip depth below it
    smile: float  # corners raised by this many pixels
    training: tuple[float, float, float]


@dataclass(frozen=True)
class _Eyes:
    name: str
    open: float  # half lid opening, pixels
    brow: float  # brow height above the eye centre
    training: tuple[float, float, float, float]


_MOUTHS = (
    _Mouth("neutral", 56, 3, 4, 0, (0.82, 0.10, 0.15)),
    _Mouth("smile", 72, 3, 9, 8, (1.05, 0.06, 0.20)),
    _Mouth("open", 56, 9, 22, 0, (0.80, 0.25, 0.60)),
    _Mouth("o", 34, 14, 16, 0, (0.50, 0.30, 0.40)),
)
_EYES = (
    _Eyes("open", 11, 24, (0.11, 0.11, 0.28, 0.28)),
    _Eyes("closed", 1.2, 21, (0.015, 0.015, 0.24, 0.24)),
    _Eyes("wide", 16, 33, (0.17, 0.17, 0.42, 0.42)),
)


def _grid(width: int, height: int) -> tuple[Floats, Floats]:
    """Supersampled pixel-centre coordinates in the image's pixel units."""
    xs = (np.arange(width * _SS) + 0.5) / _SS
    ys = (np.arange(height * _SS) + 0.5) / _SS
    return np.meshgrid(xs, ys)


def _down(mask: Floats) -> Floats:
    """Average _SS x _SS blocks: coverage in [0, 1] at final resolution."""
    h, w = mask.shape[0] // _SS, mask.shape[1] // _SS
    return np.asarray(mask.reshape(h, _SS, w, _SS).mean(axis=(1, 3)), dtype=np.float64)


def _paint(canvas: Floats, coverage: Floats, colour: tuple[int, int, int]) -> None:
    canvas[..., :3] = (
        canvas[..., :3] * (1 - coverage[..., None]) + np.array(colour) * coverage[..., None]
    )


def _segment_distance(
    x: Floats, y: Floats, p: tuple[float, float], q: tuple[float, float]
) -> Floats:
    px, py = p
    dx, dy = q[0] - px, q[1] - py
    t = np.clip(((x - px) * dx + (y - py) * dy) / max(dx * dx + dy * dy, 1e-9), 0, 1)
    return np.hypot(x - px - t * dx, y - py - t * dy)


def _stroke(x: Floats, y: Floats, points: list[tuple[float, float]], width: float) -> Floats:
    dist = np.full(x.shape, np.inf)
    for p, q in zip(points[:-1], points[1:], strict=True):
        dist = np.minimum(dist, _segment_distance(x, y, p, q))
    return _down((dist <= width / 2).astype(np.float64))


def _to_rgba(canvas: Floats) -> npt.NDArray[np.uint8]:
    return np.clip(np.rint(canvas), 0, 255).astype(np.uint8)


def _opaque(width: int, height: int) -> Floats:
    image = np.zeros((height, width, 4))
    image[..., :3] = _SKIN
    image[..., 3] = 255
    return image


def _mouth_image(m: _Mouth) -> tuple[npt.NDArray[np.uint8], list[list[list[float]]]]:
    w, h = TINY_MOUTH_REGION[2:]
    image = _opaque(w, h)
    x, y = _grid(w, h)
    cx, cy = w / 2, h / 2 - 6
    u = np.clip(2 * (x - cx) / m.width, -1, 1)
    inside_x = np.abs(x - cx) <= m.width / 2
    bend = m.smile * u**2  # corners up by `smile`
    top = cy - bend - m.up * np.sqrt(1 - u**2)
    bottom = cy - bend + m.down * np.sqrt(1 - u**2)
    lips = inside_x & (y >= top - 2.5) & (y <= bottom + 2.5)
    mouth = inside_x & (y >= top) & (y <= bottom)
    _paint(image, _down(lips.astype(np.float64)), _INK)
    _paint(image, _down(mouth.astype(np.float64)), _LIP)
    left = (cx - m.width / 2, cy - m.smile)
    right = (cx + m.width / 2, cy - m.smile)
    top_mid = (cx, cy - m.up)
    bottom_mid = (cx, cy + m.down)
    lines = [
        [list(left), list(top_mid)],
        [list(top_mid), list(right)],
        [list(right), list(bottom_mid)],
        [list(bottom_mid), list(left)],
    ]
    return _to_rgba(image), lines


def _eyes_image(e: _Eyes) -> tuple[npt.NDArray[np.uint8], list[list[list[float]]]]:
    w, h = TINY_EYES_REGION[2:]
    image = _opaque(w, h)
    x, y = _grid(w, h)
    lines: list[list[list[float]]] = []
    for cx in (w * 0.27, w * 0.73):
        cy, half = h * 0.62, 17.0
        ell = ((x - cx) / half) ** 2 + ((y - cy) / max(e.open, 0.6)) ** 2
        _paint(image, _down((ell <= 1.0).astype(np.float64)), _WHITE)
        iris = (np.hypot(x - cx, y - cy) <= 7.5) & (ell <= 1.0)
        _paint(image, _down(iris.astype(np.float64)), _IRIS)
        rim = (ell <= 1.0 + 6.0 / max(e.open, 1.0)) & (ell > 1.0)
        _paint(image, _down(rim.astype(np.float64)), _INK)
        _paint(image, _stroke(x, y, [(cx - half - 2, cy), (cx + half + 2, cy)], 1.5), _INK)
        brow_y = cy - e.brow
        brow = [(cx - 16, brow_y + 3), (cx, brow_y - 2), (cx + 16, brow_y + 3)]
        _paint(image, _stroke(x, y, brow, 4.0), _INK)
        lines.append([[cx - 16, brow_y + 3], [cx + 16, brow_y + 3]])
        lines.append([[cx - half, cy], [cx + half, cy]])
        lines.append([[cx, cy - max(e.open, 1.0)], [cx, cy + max(e.open, 1.0)]])
    return _to_rgba(image), lines


def _head_image(variant: int) -> npt.NDArray[np.uint8]:
    w, h = TINY_CANVAS
    x, y = _grid(w, h)
    wobble = 1.5 * np.sin(np.arctan2(y - 128, x - 128) * (5 + variant) + variant)
    face = np.hypot((x - 128) / (98 + wobble), (y - 132) / (118 + wobble)) <= 1.0
    outline = np.hypot((x - 128) / (102 + wobble), (y - 132) / (122 + wobble)) <= 1.0
    image = np.zeros((h, w, 4))
    image[..., :3] = _INK
    image[..., 3] = _down(outline.astype(np.float64)) * 255
    _paint(image, _down(face.astype(np.float64)), _SKIN)
    image[..., :3] = np.where(image[..., 3:] > 0, image[..., :3], 0)
    hole = np.ones((h, w))
    for rx, ry, rw, rh in (TINY_EYES_REGION, TINY_MOUTH_REGION):
        xs, ys = (np.arange(w) + 0.5), (np.arange(h) + 0.5)
        gx, gy = np.meshgrid(xs, ys)
        r = np.hypot((gx - rx - rw / 2) / (rw / 2), (gy - ry - rh / 2) / (rh / 2))
        hole = np.minimum(hole, np.clip((r - 0.7) / 0.3, 0, 1))  # 0 inside, 1 at the edge
    image[..., 3] *= hole
    return _to_rgba(image)


def _fmt(value: float) -> str:
    return f"{value:.6g}"


def _lines_toml(lines: list[list[list[float]]]) -> str:
    rows = [f"  [[{_fmt(p[0])}, {_fmt(p[1])}], [{_fmt(q[0])}, {_fmt(q[1])}]]," for p, q in lines]
    return "lines = [\n" + "\n".join(rows) + "\n]\n"


def make_tiny_artset(
    folder: str | Path, name: str = "tiny", *, mouths: int = 4, eyes: int = 3, heads: int = 2
) -> Path:
    """Write the generated art set into ``folder`` (created); returns the folder.

    ``mouths`` (1..4), ``eyes`` (1..3) and ``heads`` (1..2) choose how many drawings of
    each kind are written (fewer than 3 gives a valid but degenerate set, for tests).
    """
    root = Path(folder)
    root.mkdir(parents=True, exist_ok=True)
    ex, ey, ew, eh = TINY_EYES_REGION
    mx, my, mw, mh = TINY_MOUTH_REGION
    text = [
        "format = 1\n",
        "\n[meta]\n",
        f'name = "{name}"\nstyle = "generated test shapes"\n',
        'author = "inkface tests"\nlicence = "CC0-1.0"\n',
        f"canvas = [{TINY_CANVAS[0]}, {TINY_CANVAS[1]}]\n",
        "\n[layout]\n",
        f"pupil_midpoint = [{ex + ew // 2}, {ey + round(eh * 0.62)}]\n",
        "neutral_pupil = [0.5, 0.45]\n",
        f"eyes = [{ex}, {ey}, {ew}, {eh}]\nmouth = [{mx}, {my}, {mw}, {mh}]\n",
    ]
    for variant in range(heads):
        file = f"head_{variant}.png"
        write_png(root / file, _head_image(variant))
        text.append(f'\n[[heads]]\nname = "head_{variant}"\nimage = "{file}"\n')
    for e in _EYES[:eyes]:
        image, lines = _eyes_image(e)
        write_png(root / f"eyes_{e.name}.png", image)
        training = ", ".join(_fmt(v) for v in e.training)
        text.append(
            f'\n[[eyes]]\nname = "{e.name}"\nimage = "eyes_{e.name}.png"\ntraining = [{training}]\n'
        )
        text.append(_lines_toml(lines))
    for m in _MOUTHS[:mouths]:
        image, lines = _mouth_image(m)
        write_png(root / f"mouth_{m.name}.png", image)
        training = ", ".join(_fmt(v) for v in m.training)
        text.append(
            f'\n[[mouths]]\nname = "{m.name}"\nimage = "mouth_{m.name}.png"\n'
            f"training = [{training}]\n"
        )
        text.append(_lines_toml(lines))
    (root / "artset.toml").write_text("".join(text), encoding="utf-8")
    return root
