"""The face: layout, expressions, eye and mouth geometry, the Painter base, and writing a set.

This file knows the parametric face every style draws, and the art set files (PNGs and
``artset.toml``) made from it; what a stroke looks like is ``strokes``' business, and
each style's own look lives in its module.

Every drawing is made from the *same* parametric face geometry that yields its control
lines, so the lines sit exactly on the drawn features, and the training point of each
drawing is its own geometry measured the way the sender measures a face
(``sender/landmarks.py``): distances in units of the inter-pupil distance (IPD).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np

from .strokes import (
    Colour,
    Curve,
    Pen,
    Sheet,
    Textures,
    Vec,
    arch,
    draw_stroke,
    ellipse,
    fill,
    point_at,
    polyline_lines,
    spline,
)

CANVAS_SIDE = 512  # px, the side of the bundled sets' square canvas
COMMAND = "python -m inkface.artsets.draw"  # what regenerates the sets
PNG_PARAMS = [
    cv2.IMWRITE_PNG_COMPRESSION,
    9,
    cv2.IMWRITE_PNG_STRATEGY,
    cv2.IMWRITE_PNG_STRATEGY_DEFAULT,
]

Region = tuple[int, int, int, int]  # x, y, w, h on the canvas
Lines = list[tuple[Vec, Vec]]  # control lines, canvas px


# --------------------------------------------------------------------------- face model


@dataclass(frozen=True)
class Layout:
    """Where the face sits on the canvas (px) and how big its features are (IPD)."""

    canvas: tuple[int, int] = (CANVAS_SIDE, CANVAS_SIDE)
    ipd: float = 124.0
    pupil_mid: tuple[float, float] = (CANVAS_SIDE / 2, 222.0)
    mouth_centre: tuple[float, float] = (CANVAS_SIDE / 2, 350.0)
    # x, y, w, h of the regions; left empty, they are fitted around the features
    eyes: Region = (0, 0, 0, 0)
    mouth: Region = (0, 0, 0, 0)
    feather: float = 14.0  # px of alpha ramp at the inside edge of each region
    eye_gain: float = 2.7  # cartoon eyes open wider than the generic face's eyelids
    mouth_gain: float = 0.85  # ... and their mouths drop a little less far
    eye_width: float = 0.52  # IPD, corner to corner
    iris: float = 0.16  # IPD, iris radius


@dataclass(frozen=True)
class EyeExpr:
    name: str
    eyelid: tuple[float, float]  # L, R (the subject's own sides), IPD
    brow: tuple[float, float]
    brow_tilt: float = 0.0  # IPD; > 0 lowers the inner end (anger)
    lid_tilt: float = 0.0  # IPD; > 0 lowers the inner end of the upper lid (anger)
    brow_arch: float = 0.06  # IPD


@dataclass(frozen=True)
class MouthExpr:
    name: str
    width: float
    upper: float
    lower: float
    teeth: bool = False
    tongue: bool = False


EYES = (
    EyeExpr("neutral", (0.11, 0.11), (0.28, 0.28)),
    EyeExpr("closed", (0.015, 0.015), (0.26, 0.26), brow_arch=0.05),
    EyeExpr("wide", (0.17, 0.17), (0.40, 0.40), brow_arch=0.09),
    EyeExpr("angry", (0.06, 0.06), (0.20, 0.20), brow_tilt=0.09, lid_tilt=0.05, brow_arch=0.02),
)

MOUTHS = (
    MouthExpr("neutral", 0.82, 0.10, 0.15),
    MouthExpr("smile", 1.04, 0.02, 0.24, teeth=True),
    MouthExpr("open", 0.80, 0.14, 0.45, teeth=True, tongue=True),
    MouthExpr("wide", 0.94, 0.19, 0.70, teeth=True, tongue=True),
    MouthExpr("o", 0.52, 0.20, 0.42, tongue=True),
    MouthExpr("frown", 0.80, 0.18, 0.06),
)


@dataclass
class EyeGeom:
    side: int  # -1 = viewer's left (the subject's right eye), +1 = viewer's right
    pupil: Vec
    inner: Vec
    outer: Vec
    upper: Curve  # inner -> outer
    lower: Curve  # inner -> outer
    brow: Curve  # inner -> outer
    iris_r: float
    opening: float

    def opening_outline(self) -> Curve:
        return np.concatenate([self.upper, self.lower[::-1]])

    def lines(self) -> Lines:
        return (
            polyline_lines(self.upper, 3)
            + polyline_lines(self.lower, 2)
            + polyline_lines(self.brow, 2)
        )


def eye_geometry(layout: Layout, expr: EyeExpr, side: int) -> EyeGeom:
    ipd = layout.ipd
    mx, my = layout.pupil_mid
    # the viewer's left eye (side -1) is the subject's right: eyelid_right / brow_right
    k = 1 if side < 0 else 0
    lid, brow = expr.eyelid[k], expr.brow[k]
    pupil = np.array([mx + side * ipd / 2, my])
    ew = layout.eye_width * ipd
    inner = pupil + (-side * ew * 0.44, 0.02 * ipd)
    outer = pupil + (side * ew * 0.56, -0.01 * ipd)
    opening = max(lid * layout.eye_gain * ipd, 1.2)
    up_h, lo_h = opening * 0.64, opening * 0.36
    tilt = expr.lid_tilt * ipd
    # chords run inner -> outer; for the viewer's left eye that is right-to-left, so the
    # "left of the chord" normal of arch() points down: flip the sign per side
    sgn = 1.0 if side > 0 else -1.0
    up_skew = 1.15
    upper = arch(inner + (0, tilt), outer, sgn * (up_h + tilt * 0.4), power=0.85, skew=up_skew)
    lower = arch(inner, outer, -sgn * lo_h, power=1.1, skew=1.05)
    # brow: above the pupil by `brow` IPD, measured at the pupil's x
    by = my - brow * ipd
    b_in = np.array([pupil[0] - side * 0.25 * ipd, by + 0.02 * ipd + expr.brow_tilt * ipd])
    b_out = np.array([pupil[0] + side * 0.30 * ipd, by + 0.05 * ipd - expr.brow_tilt * ipd * 0.5])
    browc = arch(b_in, b_out, sgn * expr.brow_arch * ipd, power=0.9, skew=1.2)
    # put the curve's height at the pupil's x exactly at `by`
    at = browc[np.argmin(np.abs(browc[:, 0] - pupil[0]))]
    browc = browc + (0.0, by - at[1])
    return EyeGeom(side, pupil, inner, outer, upper, lower, browc, layout.iris * ipd, opening)


@dataclass
class MouthGeom:
    centre: Vec
    left: Vec
    right: Vec
    outer_upper: Curve  # left -> right
    inner_upper: Curve
    inner_lower: Curve
    outer_lower: Curve
    gap: float
    width: float
    closed: bool

    def opening_outline(self) -> Curve:
        return np.concatenate([self.inner_upper, self.inner_lower[::-1]])

    def lips_outline(self) -> Curve:
        return np.concatenate([self.outer_upper, self.outer_lower[::-1]])

    def lines(self) -> Lines:
        return (
            polyline_lines(self.outer_upper, 3)
            + polyline_lines(self.inner_upper, 3)
            + polyline_lines(self.inner_lower, 3)
            + polyline_lines(self.outer_lower, 3)
        )


def mouth_geometry(layout: Layout, expr: MouthExpr) -> MouthGeom:
    ipd = layout.ipd
    c = np.array(layout.mouth_centre)
    w = expr.width * ipd
    u, lo_ = expr.upper * ipd * layout.mouth_gain, expr.lower * ipd * layout.mouth_gain
    left, right = c + (-w / 2, 0.0), c + (w / 2, 0.0)
    k = float(np.clip((0.82 / expr.width) ** 0.6, 0.65, 1.35))
    tu, tl = 0.10 * ipd * k * layout.mouth_gain, 0.15 * ipd * k * layout.mouth_gain
    gap = u + lo_ - tu - tl
    closed = gap < 3.0
    if closed:
        # the lips meet on one line; drawn as a 2 px sliver of mouth so that morphing it
        # toward an open mouth stretches the sliver open instead of cross-fading
        meet = (c[1] - u + tu + c[1] + lo_ - tl) / 2
        iu, il = meet - 1.0 - c[1], meet + 1.0 - c[1]
        gap = 2.0
    else:
        iu, il = -u + tu, lo_ - tl
    roundness = float(np.clip(gap / (0.5 * w), 0.0, 1.0))
    p_in = 1.0 - 0.45 * roundness
    outer_upper = arch(left, right, u, power=0.75, dip=min(0.022 * ipd * k, u * 0.4))
    inner_upper = arch(left, right, -iu, power=p_in)
    inner_lower = arch(left, right, -il, power=1.0 if closed else p_in)
    outer_lower = arch(left, right, -lo_, power=0.7)
    return MouthGeom(
        c, left, right, outer_upper, inner_upper, inner_lower, outer_lower, gap, w, closed
    )


def training_of_eyes(expr: EyeExpr) -> list[float]:
    return [expr.eyelid[0], expr.eyelid[1], expr.brow[0], expr.brow[1]]


def training_of_mouth(expr: MouthExpr) -> list[float]:
    return [expr.width, expr.upper, expr.lower]


def fit_regions(layout: Layout, pad_eyes: float, pad_mouth: float) -> Layout:
    """The layout with its eye and mouth regions fitted around every drawing's features
    (plus ``pad`` px for stroke widths and ornaments, plus the feather ramp)."""

    def rect(curves: list[Curve], pad: float) -> Region:
        pts = np.concatenate(curves)
        m = pad + layout.feather
        x0, y0 = np.floor(pts.min(axis=0) - m).astype(int)
        x1, y1 = np.ceil(pts.max(axis=0) + m).astype(int)
        # even sizes, symmetric about the face's vertical axis
        cx = layout.pupil_mid[0]
        half = int(math.ceil(max(cx - x0, x1 - cx)))
        return (int(cx) - half, int(y0), 2 * half, int(y1 - y0))

    eye_curves: list[Curve] = []
    for eyes in EYES:
        for side in (-1, 1):
            g = eye_geometry(layout, eyes, side)
            eye_curves += [g.upper, g.lower, g.brow, ellipse(g.pupil, g.iris_r, g.iris_r)]
    mouth_curves: list[Curve] = []
    for mouth in MOUTHS:
        m = mouth_geometry(layout, mouth)
        mouth_curves += [m.outer_upper, m.outer_lower]
    return replace(layout, eyes=rect(eye_curves, pad_eyes), mouth=rect(mouth_curves, pad_mouth))


def cut_holes(img: np.ndarray, layout: Layout) -> np.ndarray:
    """Multiply the head's alpha by feathered holes over the eye and mouth regions: 0 well
    inside each region, rising to 1 at the region's edge (a smooth step over ``feather`` px)."""
    h, w = img.shape[:2]
    keep = np.ones((h, w), np.float64)
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64) + 0.5
    for rx, ry, rw, rh in (layout.eyes, layout.mouth):
        # distance inside a rounded rectangle, negative outside
        cx, cy = rx + rw / 2, ry + rh / 2
        radius = min(rw, rh) * 0.35
        qx = np.abs(xs - cx) - (rw / 2 - radius)
        qy = np.abs(ys - cy) - (rh / 2 - radius)
        outside = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0)) + np.minimum(np.maximum(qx, qy), 0)
        inside = radius - outside  # px inside the rounded rectangle's edge
        s = np.clip(inside / layout.feather, 0.0, 1.0)
        s = s * s * (3 - 2 * s)
        keep *= 1.0 - s
    out = img.copy()
    out[..., 3] = np.floor(img[..., 3].astype(np.float64) * keep + 0.5).astype(np.uint8)
    return out


def region_mask(sheet: Sheet, layout: Layout, grow: float) -> np.ndarray:
    """1 over the eye and mouth regions grown by ``grow`` px, softened over a few px (what
    head shading must stay off: the head is see-through there)."""
    polys = []
    for x, y, w, h in (layout.eyes, layout.mouth):
        polys.append(
            np.array(
                [
                    (x - grow, y - grow),
                    (x + w + grow, y - grow),
                    (x + w + grow, y + h + grow),
                    (x - grow, y + h + grow),
                ],
                np.float64,
            )
        )
    mask: np.ndarray = np.clip(sheet.mask_of(polys, blur=grow / 2.0) * 1.5, 0.0, 1.0)
    return mask


# --------------------------------------------------------------------------- styles


@dataclass(frozen=True)
class Style:
    """One bundled set: its name and manifest description, seeds, skin, line pen, the
    painter that draws it and the layout it draws on."""

    name: str
    description: str
    seed: int  # with the name, seeds every drawing's generators (``rng_for``)
    skin: Colour
    line: Pen
    painter: Callable[[Style, Textures], Painter]
    paper: float = 0.0  # strength of the paper mottle (multiplies every pixel)
    grain_scale: float = 1.5
    layout: Layout = field(default_factory=Layout)
    heads: int = 2  # head drawings, cycled by the receiver frame by frame (line boil)
    split_eyes: bool = False  # [layout] split_eyes: the eyes drawings split into L and R


def rng_for(style: Style, *names: str) -> np.random.Generator:
    """The seeded generator of one drawing (or one use) of ``style``, named by ``names``."""
    digest = hashlib.sha256("/".join((style.name, str(style.seed), *names)).encode()).digest()
    return np.random.default_rng(int.from_bytes(digest[:8], "little"))


# --------------------------------------------------------------------------- the painter
# Each style's painter draws eyes, mouth and head from the shared geometry; this base
# draws a plain version of every feature and the parts of a head most styles share.


@dataclass
class Painter:
    style: Style
    textures: Textures

    # palette defaults (RGB)
    eye_white: Colour = (255, 255, 255)
    iris: Colour = (60, 60, 60)
    pupil: Colour = (10, 10, 10)
    mouth_in: Colour = (40, 20, 20)
    teeth: Colour = (255, 255, 255)
    tongue: Colour = (215, 95, 100)
    pad_eyes: float = 6.0
    pad_mouth: float = 8.0

    def __post_init__(self) -> None:
        self.layout = fit_regions(self.style.layout, self.pad_eyes, self.pad_mouth)

    def sheet(self, region: Region | None) -> Sheet:
        """A part's opaque sheet over ``region``, or the head's see-through canvas."""
        if region is None:
            return Sheet(self.layout.canvas, (0, 0), self.style.skin, False, self.textures)
        x, y, w, h = region
        return Sheet((w, h), (x, y), self.style.skin, True, self.textures)

    # ---- eyes
    def draw_eyes(self, expr: EyeExpr) -> tuple[np.ndarray, Lines]:
        sheet = self.sheet(self.layout.eyes)
        rng = rng_for(self.style, "eyes", expr.name)
        lines: Lines = []
        for side in (-1, 1):
            g = eye_geometry(self.layout, expr, side)
            self.eye(sheet, g, expr, rng)
            lines += g.lines()
        return sheet.finish(), lines

    def eye(self, sheet: Sheet, g: EyeGeom, expr: EyeExpr, rng: np.random.Generator) -> None:
        pen = self.style.line
        if g.opening > 7.0:
            opening = g.opening_outline()
            clip = sheet.mask_of([opening])
            fill(sheet, opening, self.eye_white, rng, offset=0.0)
            self.iris_and_pupil(sheet, g, clip, rng)
            draw_stroke(sheet, g.lower, pen.scaled(0.7), rng)
            draw_stroke(sheet, g.upper, pen.scaled(1.25), rng)
        else:
            draw_stroke(sheet, (g.upper + g.lower) / 2, pen.scaled(1.2), rng)
            self.lashes(sheet, g, rng, closed=True)
        self.brow(sheet, g, expr, rng)

    def iris_and_pupil(
        self, sheet: Sheet, g: EyeGeom, clip: np.ndarray, rng: np.random.Generator
    ) -> None:
        c = g.pupil + (0.0, 0.02 * self.layout.ipd)
        fill(sheet, ellipse(c, g.iris_r, g.iris_r), self.iris, rng, clip=clip)
        fill(sheet, ellipse(c, g.iris_r * 0.5, g.iris_r * 0.5), self.pupil, rng, clip=clip)
        hl = c + (-0.35 * g.iris_r, -0.4 * g.iris_r)
        fill(sheet, ellipse(hl, g.iris_r * 0.22, g.iris_r * 0.2), (255, 255, 255), rng, clip=clip)

    def lashes(self, sheet: Sheet, g: EyeGeom, rng: np.random.Generator, closed: bool) -> None:
        pen = self.style.line.scaled(0.55)
        curve = (g.upper + g.lower) / 2 if closed else g.upper
        for f in (0.62, 0.8, 0.95):
            p = point_at(curve, f)
            q = point_at(curve, min(f + 0.02, 1.0))
            d = q - p
            d /= max(np.hypot(*d), 1e-9)
            n = np.array([d[1], -d[0]])
            if (n[1] > 0) != closed:  # lashes point up from an open lid, down from a shut one
                n = -n
            tip = p + n * 0.07 * self.layout.ipd + d * 0.04 * self.layout.ipd
            draw_stroke(sheet, spline([p, (p + tip) / 2 + d * 1.5, tip], 12), pen, rng)

    def brow(self, sheet: Sheet, g: EyeGeom, expr: EyeExpr, rng: np.random.Generator) -> None:
        pen = self.style.line
        brush = replace(pen, width=pen.width * 2.4, taper=0.45, taper_min=0.2)
        draw_stroke(sheet, g.brow, brush, rng)

    # ---- mouth
    def draw_mouth(self, expr: MouthExpr) -> tuple[np.ndarray, Lines]:
        sheet = self.sheet(self.layout.mouth)
        rng = rng_for(self.style, "mouth", expr.name)
        g = mouth_geometry(self.layout, expr)
        self.mouth(sheet, g, expr, rng)
        return sheet.finish(), g.lines()

    def mouth(self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator) -> None:
        pen = self.style.line
        if not g.closed:
            self.mouth_inside(sheet, g, expr, rng)
            draw_stroke(sheet, g.opening_outline(), pen.scaled(1.1), rng)
        else:
            self.closed_line(sheet, g, rng)
        self.lip_marks(sheet, g, expr, rng)

    def closed_line(self, sheet: Sheet, g: MouthGeom, rng: np.random.Generator) -> None:
        pen = self.style.line
        fill(sheet, g.opening_outline(), self.mouth_in, rng)
        draw_stroke(sheet, g.inner_upper, pen.scaled(1.15), rng)
        draw_stroke(sheet, g.inner_lower, pen.scaled(0.6), rng)

    def mouth_inside(
        self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator
    ) -> None:
        opening = g.opening_outline()
        clip = sheet.mask_of([opening])
        fill(sheet, opening, self.mouth_in, rng)
        ipd = self.layout.ipd
        if expr.tongue:
            tc = point_at(g.inner_lower, 0.5) + (0.0, -0.05 * ipd)
            fill(
                sheet,
                ellipse(tc, g.width * 0.28, max(g.gap * 0.32, 4.0)),
                self.tongue,
                rng,
                clip=clip,
            )
        if expr.teeth:
            fill(sheet, self.teeth_outline(g), self.teeth, rng, clip=clip)

    def teeth_outline(self, g: MouthGeom) -> Curve:
        """A band of upper teeth hanging from the opening's top edge."""
        band = self.teeth_band(g)
        top = g.inner_upper[4:-4]
        return np.concatenate([top - (0, 3), (top + (0, band))[::-1]])

    def teeth_band(self, g: MouthGeom) -> float:
        """How far (px) the upper teeth hang into the opening."""
        return max(min(g.gap * 0.3, 0.09 * self.layout.ipd), 3.0)

    def lip_marks(
        self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator
    ) -> None:
        pen = self.style.line
        lo = g.outer_lower
        n = len(lo)
        draw_stroke(sheet, lo[int(n * 0.3) : int(n * 0.7)], pen.scaled(0.8), rng)
        self.corners(sheet, g, expr, rng)

    def corners(
        self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator
    ) -> None:
        pen = self.style.line.scaled(0.7)
        ipd = self.layout.ipd
        curl = expr.lower - expr.upper  # > 0: corners up (smile), < 0: down (frown)
        if abs(curl) < 0.1:
            return
        for side, corner in ((-1, g.left), (1, g.right)):
            s = np.sign(curl)
            a = corner + (side * 0.02 * ipd, -s * 0.05 * ipd)
            b = corner + (side * 0.06 * ipd, s * 0.03 * ipd)
            m = (a + b) / 2 + (side * 0.025 * ipd, 0.0)
            draw_stroke(sheet, spline([a, m, b], 16), pen, rng)

    # ---- head
    def draw_head(self, index: int) -> np.ndarray:
        sheet = self.sheet(None)
        rng = rng_for(self.style, "head", str(index))
        sheet.place_rng = rng_for(self.style, "head", "placement")
        self.head(sheet, rng)
        img = sheet.finish()
        return cut_holes(img, self.layout)

    def head(self, sheet: Sheet, rng: np.random.Generator) -> None:
        raise NotImplementedError

    def shadable(self, sheet: Sheet) -> np.ndarray:
        """Full-sheet mask of where head shading may go: off the see-through regions."""
        allowed: np.ndarray = 1.0 - region_mask(sheet, self.layout, 10)
        return allowed

    def lit_side(self, sheet: Sheet, blur: float = 0.0) -> np.ndarray:
        """Full-sheet mask of the lit part of the face: an ellipse, off-centre toward the
        viewer's left, grown until it holds both regions (plus a margin), so the shadow
        crescent outside it never reaches a see-through region."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        c = np.array([mx - 0.3 * ipd, my + 0.45 * ipd])
        rx, ry = 1.0 * ipd, 1.08 * ipd
        scale = 1.0
        for x, y, w, h in (self.layout.eyes, self.layout.mouth):
            for px, py in (
                (x - 12, y - 12),
                (x + w + 12, y - 12),
                (x - 12, y + h + 12),
                (x + w + 12, y + h + 12),
            ):
                scale = max(scale, math.hypot((px - c[0]) / rx, (py - c[1]) / ry))
        return sheet.mask_of([ellipse(c, rx * scale, ry * scale, n=200)], blur=blur)

    def face_outline(self) -> Curve:
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        half = [(0.0, -1.45), (1.1, -1.08), (1.36, -0.12), (1.3, 0.65), (1.13, 1.32), (0.74, 1.86)]
        right = [(mx + x * ipd, my + y * ipd) for x, y in half]
        left = [(mx - x * ipd, my + y * ipd) for x, y in half[:0:-1]]
        return spline(right + [(mx, my + 2.04 * ipd)] + left, 240, closed=True)

    def check_layout(self) -> None:
        """Every region must lie inside the face, or its opaque corners would show."""
        face = self.face_outline().astype(np.float32)
        for name, (x, y, w, h) in (("eyes", self.layout.eyes), ("mouth", self.layout.mouth)):
            for corner in ((x, y), (x + w, y), (x, y + h), (x + w, y + h)):
                d = cv2.pointPolygonTest(face, (float(corner[0]), float(corner[1])), True)
                if d < 3.0:
                    raise ValueError(
                        f"{self.style.name}: {name} region corner {corner} is "
                        f"{-d:.1f} px outside the face outline"
                    )

    def neck(self, top: float, bottom: float) -> Curve:
        """The neck: ``top`` IPD either side of the face's axis under the jaw, ``bottom``
        IPD at the canvas's bottom edge (run 4 px past it)."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        low = self.layout.canvas[1] + 4
        return np.array(
            [
                (mx - top * ipd, my + 1.5 * ipd),
                (mx - bottom * ipd, low),
                (mx + bottom * ipd, low),
                (mx + top * ipd, my + 1.5 * ipd),
            ]
        )

    def neck_sides(
        self,
        sheet: Sheet,
        rng: np.random.Generator,
        top: tuple[float, float],
        mid_x: float,
        bottom_x: float,
    ) -> None:
        """The neck's two side lines, from ``top`` (x, y IPD from the pupils' midpoint,
        mirrored) through ``mid_x`` to ``bottom_x`` just past the canvas's bottom edge."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        low = self.layout.canvas[1] + 3
        for side in (-1, 1):
            points = [
                (mx + side * top[0] * ipd, my + top[1] * ipd),
                (mx + side * mid_x * ipd, my + 2.1 * ipd),
                (mx + side * bottom_x * ipd, low),
            ]
            draw_stroke(sheet, spline(points, 30), self.style.line, rng)

    def nose(self) -> Curve:
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        return spline(
            [
                (mx - 0.02 * ipd, my + 0.26 * ipd),
                (mx + 0.06 * ipd, my + 0.5 * ipd),
                (mx + 0.11 * ipd, my + 0.61 * ipd),
                (mx + 0.02 * ipd, my + 0.655 * ipd),
                (mx - 0.09 * ipd, my + 0.62 * ipd),
            ],
            40,
        )

    def ear(self, side: int) -> Curve:
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        x = mx + side * 1.38 * ipd
        return spline(
            [
                (x, my - 0.05 * ipd),
                (x + side * 0.22 * ipd, my - 0.12 * ipd),
                (x + side * 0.28 * ipd, my + 0.2 * ipd),
                (x + side * 0.12 * ipd, my + 0.5 * ipd),
                (x - side * 0.02 * ipd, my + 0.55 * ipd),
            ],
            40,
        )

    def stroke_ears(
        self,
        sheet: Sheet,
        ears: list[Curve],
        rng: np.random.Generator,
        fold: tuple[tuple[float, float], tuple[float, float]],
        fold_width: float,
    ) -> None:
        """Each ear's outline, then the fold inside it: a short curve from near the ear's
        root through ``fold`` (two x, y points, IPD; x mirrored per side)."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        pen = self.style.line
        (mid_x, mid_y), (end_x, end_y) = fold
        for side, ear in zip((-1, 1), ears, strict=True):
            draw_stroke(sheet, ear, pen, rng)
            x = mx + side * 1.42 * ipd
            points = [
                (x, my + 0.02 * ipd),
                (x + side * mid_x * ipd, my + mid_y * ipd),
                (x + side * end_x * ipd, my + end_y * ipd),
            ]
            draw_stroke(sheet, spline(points, 20), pen.scaled(fold_width), rng)


# --------------------------------------------------------------------------- art set files


def encode_png(rgba: np.ndarray) -> bytes:
    """``rgba`` as PNG bytes, with fixed encoder settings (so redrawing is byte-identical)."""
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGRA), PNG_PARAMS)
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return bytes(buf.tobytes())


def format_number(v: float, digits: int = 2) -> str:
    """``v`` with ``digits`` decimals, never a negative zero."""
    s = f"{v:.{digits}f}"
    return "0." + "0" * digits if s == "-0." + "0" * digits else s


def lines_toml(lines: Lines, region: Region) -> str:
    # the drawing's own pixels: origin at the top-left corner, pixel (c, r) spans
    # [c, c + 1) x [r, r + 1) (receiver/artset.py's convention, and this package's)
    rows = []
    origin = np.array(region[:2], np.float64)
    for p, q in lines:
        p, q = p - origin, q - origin
        rows.append(
            f"  [[{format_number(p[0])}, {format_number(p[1])}], "
            f"[{format_number(q[0])}, {format_number(q[1])}]],"
        )
    return "[\n" + "\n".join(rows) + "\n]"


def manifest_header(style: Style, layout: Layout) -> list[str]:
    """The manifest's lines up to its drawings: format, [meta] and [layout]."""
    mx, my = layout.pupil_mid
    return [
        f"# Drawn by artsets/draw/ (do not edit by hand: run `{COMMAND}`).",
        "format = 1",
        "",
        "[meta]",
        f'name = "{style.name}"',
        f'style = "{style.description}"',
        'author = "inkface project (artsets/draw/)"',
        'licence = "CC0-1.0"',
        f"canvas = [{layout.canvas[0]}, {layout.canvas[1]}]",
        "",
        "[layout]",
        f"pupil_midpoint = [{format_number(mx, 1)}, {format_number(my, 1)}]",
        "neutral_pupil = [0.5, 0.45]",
        f"eyes = [{', '.join(str(v) for v in layout.eyes)}]",
        f"mouth = [{', '.join(str(v) for v in layout.mouth)}]",
    ] + (["split_eyes = true"] if style.split_eyes else [])


def drawing_entry(
    table: str, name: str, image: str, training: list[float], lines: Lines, region: Region
) -> list[str]:
    """One ``[[eyes]]`` or ``[[mouths]]`` entry."""
    return [
        "",
        f"[[{table}]]",
        f'name = "{name}"',
        f'image = "{image}"',
        f"training = [{', '.join(format_number(v, 3) for v in training)}]",
        f"lines = {lines_toml(lines, region)}",
    ]


def textures_for(style: Style) -> Textures:
    seed = int.from_bytes(hashlib.sha256(style.name.encode()).digest()[:4], "little")
    return Textures(seed, style.layout.canvas, style.paper, style.grain_scale)


def build_set(style: Style, out: Path) -> list[Path]:
    """Draw every picture of ``style`` into ``out`` and write its manifest; returns the files."""
    out.mkdir(parents=True, exist_ok=True)
    painter = style.painter(style, textures_for(style))
    layout = painter.layout
    painter.check_layout()
    written: list[Path] = []

    def save(name: str, rgba: np.ndarray) -> None:
        path = out / name
        path.write_bytes(encode_png(rgba))
        written.append(path)

    toml = manifest_header(style, layout)
    for i in range(style.heads):
        name = f"head_{'abcdefghijklmnop'[i]}"
        save(f"{name}.png", painter.draw_head(i))
        toml += ["", "[[heads]]", f'name = "{name}"', f'image = "{name}.png"']
    for eyes in EYES:
        img, lines = painter.draw_eyes(eyes)
        image = f"eyes_{eyes.name}.png"
        save(image, img)
        toml += drawing_entry("eyes", eyes.name, image, training_of_eyes(eyes), lines, layout.eyes)
    for mouth in MOUTHS:
        img, lines = painter.draw_mouth(mouth)
        image = f"mouth_{mouth.name}.png"
        save(image, img)
        toml += drawing_entry(
            "mouths", mouth.name, image, training_of_mouth(mouth), lines, layout.mouth
        )
    manifest = out / "artset.toml"
    manifest.write_text("\n".join(toml) + "\n", encoding="utf-8")
    written.append(manifest)
    return written
