"""The "sketch" set: an animator's pencil drawing of a long-faced lad with a scruffy mop.

This file knows the sketch style's character (a long face with a square jaw, a long
nose, freckles, jug ears, an open shirt collar, a mop of hair whose swept fringe falls
over the brow; smaller eyes set closer than the other sets', a mouth set lower), its
palette (graphite over blue construction pencil on cream paper with a grain) and how its
features and head are drawn; the face geometry and the stroke model come from ``faces``
and ``strokes``. Its three heads are the same drawing redrawn with independently seeded
strokes: the receiver cycles them for the line boil of hand-drawn animation.
"""

from __future__ import annotations

import copy
import hashlib
import math
from dataclasses import replace

import numpy as np

from .faces import (
    CANVAS_SIDE,
    EyeExpr,
    EyeGeom,
    Layout,
    MouthExpr,
    MouthGeom,
    Painter,
    Style,
    rng_for,
)
from .strokes import (
    Curve,
    Pen,
    Sheet,
    Textures,
    arch,
    ellipse,
    fill,
    hatch_patches,
    paper_grain,
    pencil_stroke,
    point_at,
    smooth_noise,
    spline,
)

GRAPHITE = (58, 52, 50)  # the clean-up pencil
TONE = (120, 112, 108)  # a smudged graphite tone
BLUE = (96, 140, 196)  # the non-photo blue construction pencil
PAPER_GRAIN = 0.07  # how deep the paper's tooth darkens it
IPD = 88.0  # px: a smaller head than the other sets', on a longer face
PUPILS_Y = 220.0

# the face outline, right half, x, y in IPD from the pupils' midpoint (mirrored)
FACE = (
    (0.0, -1.78),
    (0.72, -1.62),
    (1.1, -1.15),
    (1.2, -0.45),
    (1.2, 0.3),
    (1.12, 1.0),
    (1.02, 1.75),
    (0.9, 2.25),
    (0.5, 2.56),
)
CHIN = 2.62  # IPD below the pupils' midpoint
# the fringe, from the viewer's left sideburn to the right one: the temples, and between
# them the notches and tips of uneven locks swept to the viewer's left, IPD
FRINGE = (
    (-1.27, -0.18),
    (-1.16, -0.74),
    (-1.04, -0.84),
    (-0.92, -1.0),
    (-0.8, -0.76),
    (-0.66, -1.08),
    (-0.52, -0.9),
    (-0.4, -1.14),
    (-0.24, -0.76),
    (-0.08, -1.02),
    (0.06, -0.84),
    (0.2, -1.1),
    (0.34, -0.94),
    (0.5, -1.2),
    (0.62, -0.78),
    (0.8, -1.04),
    (0.98, -0.86),
    (1.16, -0.74),
    (1.27, -0.18),
)
LOCK_TIPS = FRINGE[2:-2:2]  # where the locks end
# the crown's silhouette, from the viewer's right sideburn over the top to the left one
CROWN = (
    (1.3, -0.7),
    (1.4, -1.3),
    (1.16, -1.84),
    (0.7, -2.12),
    (0.42, -2.3),
    (0.3, -2.18),
    (-0.2, -2.22),
    (-0.48, -2.34),
    (-0.62, -2.14),
    (-1.12, -1.86),
    (-1.38, -1.3),
    (-1.32, -0.7),
)


DECKLE_WIDTH = 0.06
"""The sheet's alpha fades to nothing over this fraction of the canvas side at its edges."""


def deckle_edge(canvas: tuple[int, int]) -> np.ndarray:
    """(h, w) alpha factor in [0, 1]: 1 inside, fading to 0 at a rough, torn-looking
    edge (the distance to the canvas border, wobbled by smooth noise along each side)."""
    w, h = canvas
    rng = np.random.default_rng(
        int.from_bytes(hashlib.sha256(b"sketch deckle").digest()[:4], "little")
    )
    band = DECKLE_WIDTH * min(w, h)
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    left, right = smooth_noise(rng, h, 24.0), smooth_noise(rng, h, 24.0)
    top, bottom = smooth_noise(rng, w, 24.0), smooth_noise(rng, w, 24.0)
    wobble = 0.05 * band
    distance = np.minimum.reduce(
        [
            xs - wobble * left[:, None],
            (w - 1 - xs) - wobble * right[:, None],
            ys - wobble * top[None, :],
            (h - 1 - ys) - wobble * bottom[None, :],
        ]
    )
    t = np.clip((distance - 0.25 * band) / (0.75 * band), 0.0, 1.0)
    fade: np.ndarray = t * t * (3.0 - 2.0 * t)
    return fade


class SketchPainter(Painter):
    """Graphite over blue construction lines on grained cream paper."""

    def __init__(self, style: Style, textures: Textures):
        grained = copy.copy(textures)
        seed = int.from_bytes(hashlib.sha256(b"sketch paper").digest()[:4], "little")
        grained.paper = paper_grain(seed, style.layout.canvas, PAPER_GRAIN)
        super().__init__(
            style,
            grained,
            eye_white=style.skin,
            iris=(96, 90, 88),
            pupil=(30, 26, 26),
            mouth_in=(88, 74, 72),
            teeth=style.skin,
            tongue=(176, 150, 146),
            pad_eyes=7.0,
            pad_mouth=8.0,
        )

    # ---- pens
    def pen(self, width: float, opacity: float = 0.92) -> Pen:
        """The graphite line at ``width`` times its own width."""
        return replace(self.style.line, width=self.style.line.width * width, opacity=opacity)

    def construction(self) -> Pen:
        """The light, loose, re-stroked blue pencil of the rough."""
        return Pen(
            width=1.1,
            colour=BLUE,
            opacity=0.5,
            wobble=1.2,
            wobble_len=60,
            pressure=0.6,
            taper=0.3,
            taper_min=0.1,
            passes=2,
            pass_jitter=1.6,
            grain=0.6,
            overshoot=9.0,
        )

    def hatching(self, opacity: float = 0.55) -> Pen:
        """A sharp pencil for hatching: thin, grainy, pressed unevenly."""
        return Pen(
            width=1.3,
            colour=GRAPHITE,
            opacity=opacity,
            wobble=0.4,
            wobble_len=20,
            pressure=0.6,
            pressure_len=10,
            taper_min=0.05,
            grain=0.35,
        )

    def at(self, x: float, y: float) -> tuple[float, float]:
        """The canvas point ``x``, ``y`` IPD from the pupils' midpoint."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        return (mx + x * ipd, my + y * ipd)

    # ---- geometry of the head
    def face_outline(self) -> Curve:
        right = [self.at(x, y) for x, y in FACE]
        left = [self.at(-x, y) for x, y in FACE[:0:-1]]
        return spline(right + [self.at(0.0, CHIN)] + left, 280, closed=True)

    def ear(self, side: int) -> Curve:
        """A jug ear standing out from the side of the head."""
        s = side
        return spline(
            [
                self.at(s * 1.17, -0.2),
                self.at(s * 1.42, -0.42),
                self.at(s * 1.56, -0.12),
                self.at(s * 1.48, 0.3),
                self.at(s * 1.3, 0.56),
                self.at(s * 1.16, 0.6),
            ],
            60,
        )

    def nose_curve(self) -> Curve:
        """A long nose with a round tip, turned a little to the viewer's right."""
        return spline(
            [
                self.at(-0.1, 0.46),
                self.at(-0.04, 0.62),
                self.at(0.12, 0.8),
                self.at(0.24, 0.92),
                self.at(0.14, 1.01),
                self.at(0.02, 0.99),
            ],
            60,
        )

    def hair_outline(self) -> Curve:
        """The mop: over the crown, down to the ears, its fringe in uneven swept locks
        (each edge of a lock a curve bowed to the viewer's left, meeting at sharp tips)."""
        ipd = self.layout.ipd
        pts = [np.array(self.at(x, y)) for x, y in FRINGE]
        t = np.linspace(0.0, 1.0, 16, endpoint=False)[:, None]
        fringe = []
        for p, q in zip(pts[:-1], pts[1:], strict=True):
            bow = (p + q) / 2 + (-0.05 * ipd, 0.0)  # a quadratic Bezier's control point
            fringe.append((1 - t) ** 2 * p + 2 * (1 - t) * t * bow + t**2 * q)
        crown = spline([pts[-1]] + [self.at(x, y) for x, y in CROWN] + [pts[0]], 300)
        return np.concatenate(fringe + [crown[:-1]])

    # ---- eyes
    def eye(self, sheet: Sheet, g: EyeGeom, expr: EyeExpr, rng: np.random.Generator) -> None:
        if g.opening > 6.0:
            opening = g.opening_outline()
            clip = sheet.mask_of([opening])
            self.iris_and_pupil(sheet, g, clip, rng)
            pencil_stroke(sheet, g.lower[6:-4], self.pen(0.55, 0.7), rng, release=0.5)
            pencil_stroke(sheet, g.upper, self.pen(1.35), rng, attack=0.05, release=0.3)
            self.lid_crease(sheet, g, rng)
            self.lashes(sheet, g, rng, closed=False)
        else:
            lid = (g.upper + g.lower) / 2
            pencil_stroke(sheet, lid, self.pen(1.3), rng, attack=0.05, release=0.3)
            self.lashes(sheet, g, rng, closed=True)
        self.brow(sheet, g, expr, rng)

    def iris_and_pupil(
        self, sheet: Sheet, g: EyeGeom, clip: np.ndarray, rng: np.random.Generator
    ) -> None:
        c = g.pupil + (0.0, 0.03 * self.layout.ipd)
        r = g.iris_r
        iris = ellipse(c, r, r * 1.05)
        imask = sheet.mask_of([iris]) * clip
        box = (c[0] - r, c[1] - r, c[0] + r, c[1] + r)
        hatch_patches(sheet, imask, box, 1.2, self.hatching(0.7), rng, length=2.2 * r, spacing=2.4)
        fill(sheet, ellipse(c, r * 0.55, r * 0.58), self.pupil, rng, clip=clip, wobble=0.4)
        pencil_stroke(sheet, iris, self.pen(0.45, 0.8), rng, clip=clip)
        hl = c + (-0.4 * r, -0.4 * r)
        fill(sheet, ellipse(hl, r * 0.24, r * 0.22), self.style.skin, rng, clip=clip)

    def lid_crease(self, sheet: Sheet, g: EyeGeom, rng: np.random.Generator) -> None:
        """The fold above the upper lid: a light line over its middle and outer part."""
        lift = np.array([0.0, -0.07 * self.layout.ipd - 0.12 * g.opening])
        n = len(g.upper)
        crease = g.upper[int(n * 0.25) : int(n * 0.92)] + lift
        pencil_stroke(sheet, crease, self.pen(0.45, 0.45), rng, release=0.5)

    def lashes(self, sheet: Sheet, g: EyeGeom, rng: np.random.Generator, closed: bool) -> None:
        """Three flicks at the outer corner."""
        curve = (g.upper + g.lower) / 2 if closed else g.upper
        ipd = self.layout.ipd
        for f, size in ((0.8, 0.06), (0.9, 0.075), (0.98, 0.08)):
            p = point_at(curve, f)
            q = point_at(curve, min(f + 0.02, 1.0))
            d = (q - p) / max(float(np.hypot(*(q - p))), 1e-9)
            n = np.array([d[1], -d[0]])
            if (n[1] > 0) != closed:
                n = -n
            tip = p + n * size * ipd + d * 0.05 * ipd
            flick = spline([p, (p + tip) / 2 + d * 1.2, tip], 12)
            pencil_stroke(sheet, flick, self.pen(0.55), rng, attack=0.02, release=0.8)

    def brow(self, sheet: Sheet, g: EyeGeom, expr: EyeExpr, rng: np.random.Generator) -> None:
        """A bushy brow of short hairs along the brow line, over one firm stroke."""
        ipd = self.layout.ipd
        pencil_stroke(sheet, g.brow, self.pen(1.5, 0.85), rng, attack=0.1, release=0.5)
        hairs = self.pen(0.6, 0.8)
        count = 13
        for k in range(count):
            f = (k + 0.5) / count
            p = point_at(g.brow, f)
            q = point_at(g.brow, min(f + 0.03, 1.0))
            d = (q - p) / max(float(np.hypot(*(q - p))), 1e-9)
            up = np.array([d[1], -d[0]]) if g.side > 0 else np.array([-d[1], d[0]])
            if up[1] > 0:
                up = -up
            length = (0.07 + 0.05 * math.sin(math.pi * f)) * ipd
            base = p - up * 0.035 * ipd + rng.normal(0.0, 0.6, 2)
            tip = base + (up * 0.55 + d * 0.85) * length
            pencil_stroke(sheet, np.stack([base, tip]), hairs, rng, attack=0.1, release=0.7)

    # ---- mouth
    def mouth(self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator) -> None:
        if not g.closed:
            self.mouth_inside(sheet, g, expr, rng)
            opening = g.opening_outline()
            pencil_stroke(sheet, opening, self.pen(1.0), rng, attack=0.02, release=0.1)
            pencil_stroke(sheet, g.inner_upper, self.pen(1.2), rng, attack=0.1, release=0.3)
        else:
            fill(sheet, g.opening_outline(), self.mouth_in, rng)
            pencil_stroke(sheet, g.inner_upper, self.pen(1.25), rng, attack=0.1, release=0.3)
            pencil_stroke(sheet, g.inner_lower[8:-8], self.pen(0.5, 0.6), rng)
        self.lip_marks(sheet, g, expr, rng)

    def mouth_inside(
        self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator
    ) -> None:
        opening = g.opening_outline()
        clip = sheet.mask_of([opening])
        fill(sheet, opening, self.mouth_in, rng)
        box = (
            float(g.left[0]),
            float(g.centre[1] - g.gap),
            float(g.right[0]),
            float(g.centre[1] + g.gap),
        )
        hatch_patches(sheet, clip, box, 0.7, self.hatching(0.6), rng, length=14.0, spacing=2.6)
        if expr.tongue:
            tc = point_at(g.inner_lower, 0.5) + (0.0, -0.04 * self.layout.ipd)
            tongue = ellipse(tc, g.width * 0.27, max(g.gap * 0.3, 4.0))
            fill(sheet, tongue, self.tongue, rng, clip=clip, wobble=0.8)
            pencil_stroke(sheet, tongue[50:92], self.pen(0.5, 0.7), rng, clip=clip)
        if expr.teeth:
            teeth = self.teeth_outline(g)
            fill(sheet, teeth, self.teeth, rng, clip=clip)
            n = len(teeth) // 2
            pencil_stroke(sheet, teeth[n + 3 : -3], self.pen(0.45, 0.7), rng, clip=clip)

    def lip_marks(
        self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator
    ) -> None:
        """A short stroke under the lower lip, a little hatching below it, the corners."""
        ipd = self.layout.ipd
        lo = g.outer_lower
        n = len(lo)
        pencil_stroke(sheet, lo[int(n * 0.32) : int(n * 0.68)], self.pen(0.7, 0.8), rng)
        c = point_at(lo, 0.5) + (0.0, 0.07 * ipd)
        shade = sheet.mask_of([ellipse(c, 0.17 * ipd, 0.05 * ipd)], blur=1.0)
        box = (c[0] - 0.2 * ipd, c[1] - 0.07 * ipd, c[0] + 0.2 * ipd, c[1] + 0.07 * ipd)
        hatch_patches(sheet, shade, box, 2.3, self.hatching(0.4), rng, length=9.0, threshold=0.2)
        self.corners(sheet, g, expr, rng)

    def corners(
        self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator
    ) -> None:
        """A dimple at each corner, curling up in a smile, down in a frown (none when
        the mouth is at rest)."""
        ipd = self.layout.ipd
        curl = expr.lower - expr.upper
        if abs(curl) < 0.08:
            return
        s = float(np.sign(curl))
        for side, corner in ((-1, g.left), (1, g.right)):
            a = corner + (side * 0.015 * ipd, -s * 0.06 * ipd)
            b = corner + (side * 0.04 * ipd, s * 0.04 * ipd)
            m = (a + b) / 2 + (side * 0.03 * ipd, 0.0)
            pencil_stroke(sheet, spline([a, m, b], 16), self.pen(0.6, 0.8), rng, release=0.6)

    # ---- head
    def draw_head(self, index: int) -> np.ndarray:
        img = super().draw_head(index)
        # the sheet fades out at a rough edge (no hard paper square turning on the
        # background); pencil that reaches the edge band stays
        lum = img[..., :3].astype(np.float64).mean(axis=-1)
        pencil = np.clip((float(np.median(lum)) - lum) / 60.0, 0.0, 1.0)
        keep = np.maximum(deckle_edge(self.layout.canvas), pencil)
        img[..., 3] = np.rint(img[..., 3] * keep).astype(np.uint8)
        # where the head is see-through its colour is never seen: flat paper packs smaller
        hidden = img[..., 3] == 0
        img[hidden, :3] = self.style.skin
        return img

    def head(self, sheet: Sheet, rng: np.random.Generator) -> None:
        w, h = self.layout.canvas
        page = np.array([(-2.0, -2.0), (w + 2.0, -2.0), (w + 2.0, h + 2.0), (-2.0, h + 2.0)])
        fill(sheet, page, self.style.skin, rng)  # the whole sheet of paper
        shadable = self.shadable(sheet)
        self.construction_lines(sheet, shadable, rng)
        self.neck_and_collar(sheet, rng)
        self.freckles(sheet, shadable, rng)
        face = self.face_outline()
        self.face_shading(sheet, face, shadable, rng)
        for side in (-1, 1):
            self.draw_ear(sheet, side, rng)
        self.outline_in_pieces(sheet, face, self.pen(1.2), rng, pieces=4)
        self.draw_nose(sheet, rng)
        self.cheek_lines(sheet, shadable, rng)
        self.hair(sheet, shadable, rng)
        skull = ellipse(self.at(0.0, -0.6), 1.32 * self.layout.ipd, 1.4 * self.layout.ipd, n=160)
        pen = self.construction().tinted(BLUE, 0.35)
        pencil_stroke(sheet, skull[95:150], pen, rng, clip=shadable)  # the rough, over the hair

    def freckles(self, sheet: Sheet, shadable: np.ndarray, rng: np.random.Generator) -> None:
        """A dusting of freckles over the nose and cheeks."""
        ipd = self.layout.ipd
        place = rng_for(self.style, "freckles")  # the same freckles in every head
        for side in (-1, 1):
            for _ in range(11):
                x = side * place.uniform(0.3, 0.85)
                y = 0.56 + place.uniform(0.0, 0.3) - 0.15 * abs(x)
                r = place.uniform(0.009, 0.016) * ipd
                dot = ellipse(self.at(x, y), r, r * 0.8, n=12, rot=place.uniform(0, 3))
                fill(sheet, dot, TONE, rng, opacity=0.6, clip=shadable)

    def construction_lines(
        self, sheet: Sheet, shadable: np.ndarray, rng: np.random.Generator
    ) -> None:
        """The rough an animator starts from, in blue: the jaw, the
        centre line and the eye line (kept off the see-through regions)."""
        pen = self.construction()
        for side in (-1, 1):
            jaw = spline([self.at(side * 1.26, -0.2), self.at(side * 1.1, 1.4), self.at(0, 2.6)])
            pencil_stroke(sheet, jaw, pen, rng, clip=shadable)
            eye_line = np.stack([self.at(side * 1.0, 0.04), self.at(side * 1.75, 0.06)])
            pencil_stroke(sheet, eye_line, pen, rng, clip=shadable)
        centre = spline([self.at(0.02, -2.1), self.at(0.0, 0.4), self.at(0.05, 2.75)])
        pencil_stroke(sheet, centre, pen, rng, clip=shadable)
        mouth_line = np.stack([self.at(-0.95, 1.4), self.at(-0.8, 1.4)])
        pencil_stroke(sheet, mouth_line, pen, rng, clip=shadable)

    def neck_and_collar(self, sheet: Sheet, rng: np.random.Generator) -> None:
        """A thin neck with an Adam's apple, in an open shirt collar."""
        low = self.layout.canvas[1] + 3
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        bottom = (low - my) / ipd
        for side in (-1, 1):
            line = spline([self.at(side * 0.5, 2.5), self.at(side * 0.47, 2.72)], 20)
            pencil_stroke(sheet, line, self.pen(1.0), rng, release=0.3)
            collar = spline(
                [
                    self.at(side * 0.62, 2.62),
                    self.at(side * 0.36, 2.86),
                    self.at(side * 0.04, bottom),
                ],
                30,
            )
            pencil_stroke(sheet, collar, self.pen(1.0), rng)
            flap = spline(
                [self.at(side * 0.62, 2.62), self.at(side * 0.9, 2.8), self.at(side * 1.0, 2.95)],
                30,
            )
            pencil_stroke(sheet, flap, self.pen(0.9), rng)
            shoulder = spline(
                [self.at(side * 0.5, 2.72), self.at(side * 1.3, 2.86), self.at(side * 2.1, 3.0)],
                40,
            )
            pencil_stroke(sheet, shoulder, self.pen(1.0), rng, release=0.6)
        apple = arch(np.array(self.at(-0.06, 2.66)), np.array(self.at(0.08, 2.68)), 0.04 * ipd)
        pencil_stroke(sheet, apple, self.pen(0.6, 0.8), rng)
        # the jaw's shadow on the neck
        neck = np.array(
            [self.at(-0.52, 2.3), self.at(0.52, 2.3), self.at(0.48, 2.75), self.at(-0.48, 2.75)]
        )
        face = self.face_outline()
        below_jaw = sheet.mask_of([face + (0.0, 0.3 * ipd)]) * (1.0 - sheet.mask_of([face]))
        shadow = sheet.mask_of([neck]) * below_jaw
        box = (mx - 0.6 * ipd, my + 2.1 * ipd, mx + 0.6 * ipd, my + 2.8 * ipd)
        hatch_patches(sheet, shadow, box, 0.6, self.hatching(0.5), rng, length=14.0)

    def face_shading(
        self, sheet: Sheet, face: Curve, shadable: np.ndarray, rng: np.random.Generator
    ) -> None:
        """Hatching down the viewer's right side of the face and under the cheekbone."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        inside = sheet.mask_of([face])
        side = sheet.mask_of([ellipse(self.at(1.35, 0.7), 0.55 * ipd, 1.9 * ipd)], blur=3.0)
        region = inside * side * shadable
        box = (mx + 0.4 * ipd, my - 1.2 * ipd, mx + 1.3 * ipd, my + 2.5 * ipd)
        hatch_patches(sheet, region, box, 1.1, self.hatching(0.5), rng, length=20.0, spacing=4.0)
        deep = sheet.mask_of([ellipse(self.at(1.3, 1.2), 0.3 * ipd, 1.0 * ipd)], blur=2.0)
        hatch_patches(
            sheet, region * deep, box, -0.5, self.hatching(0.4), rng, length=12.0, spacing=3.6
        )

    def draw_ear(self, sheet: Sheet, side: int, rng: np.random.Generator) -> None:
        ear = self.ear(side)
        pencil_stroke(sheet, ear, self.pen(1.05), rng, attack=0.05, release=0.2)
        s = side
        fold = spline([self.at(s * 1.24, -0.12), self.at(s * 1.42, -0.1), self.at(s * 1.38, 0.3)])
        pencil_stroke(sheet, fold, self.pen(0.6, 0.8), rng)
        bowl = spline([self.at(s * 1.24, 0.08), self.at(s * 1.3, 0.2), self.at(s * 1.22, 0.36)])
        pencil_stroke(sheet, bowl, self.pen(0.5, 0.7), rng)

    def draw_nose(self, sheet: Sheet, rng: np.random.Generator) -> None:
        ipd = self.layout.ipd
        pencil_stroke(sheet, self.nose_curve(), self.pen(1.05), rng, attack=0.2, release=0.15)
        wing = spline([self.at(-0.1, 0.84), self.at(-0.2, 0.92), self.at(-0.1, 0.99)], 24)
        pencil_stroke(sheet, wing, self.pen(0.8), rng)
        nostril = ellipse(self.at(0.04, 0.96), 0.05 * ipd, 0.02 * ipd, rot=0.2)
        fill(sheet, nostril, GRAPHITE, rng, opacity=0.75, wobble=0.3)
        shadow = sheet.mask_of([ellipse(self.at(0.28, 0.78), 0.1 * ipd, 0.2 * ipd)], blur=1.5)
        box = (*self.at(0.12, 0.5), *self.at(0.45, 1.02))
        hatch_patches(sheet, shadow, box, 1.0, self.hatching(0.45), rng, length=10.0)

    def cheek_lines(self, sheet: Sheet, shadable: np.ndarray, rng: np.random.Generator) -> None:
        """Laugh lines beside the mouth, a cleft under the lip, the chin's bump."""
        for side in (-1, 1):
            fold = spline(
                [self.at(side * 0.5, 0.98), self.at(side * 0.78, 1.16), self.at(side * 0.86, 1.6)]
            )
            pencil_stroke(sheet, fold, self.pen(0.55, 0.6), rng, clip=shadable, release=0.7)
        chin = arch(
            np.array(self.at(-0.22, 2.46)), np.array(self.at(0.22, 2.46)), -0.05 * self.layout.ipd
        )
        pencil_stroke(sheet, chin, self.pen(0.55, 0.6), rng, clip=shadable)

    def hair(self, sheet: Sheet, shadable: np.ndarray, rng: np.random.Generator) -> None:
        """The mop: a light tone, locks of long strokes flowing from the crown to each
        fringe tip, hatching over the top, the silhouette in a few overlapping strokes."""
        ipd = self.layout.ipd
        outline = self.hair_outline()
        fill(sheet, outline, self.style.skin, rng)
        hair_m = sheet.mask_of([outline]) * shadable
        fill(sheet, outline, TONE, rng, opacity=0.3, clip=hair_m, wobble=1.5)
        place = rng_for(self.style, "hair")  # where the strokes go: the same in every head
        for x, y in LOCK_TIPS:
            tip = np.array(self.at(x, y))
            for _ in range(5):
                sx = 0.55 * x + 0.3 + place.normal(0.0, 0.22)
                start = np.array(self.at(sx, -2.02 + 0.18 * abs(sx) + place.uniform(0, 0.15)))
                end = tip + place.normal(0.0, 0.03 * ipd, 2) + (0.0, -0.03 * ipd)
                bend = (start + end) / 2 + (place.uniform(-0.15, 0.05) * ipd, -0.1 * ipd)
                pen = self.pen(place.uniform(0.45, 0.8), 0.7)
                curve = spline([start, bend, end], 40)
                pencil_stroke(sheet, curve, pen, rng, clip=hair_m, attack=0.3, release=0.25)
        self.flyaways(sheet, rng)
        box = (*self.at(-1.45, -2.4), *self.at(1.45, -0.8))
        top = sheet.mask_of([ellipse(self.at(0.5, -1.55), 1.0 * ipd, 0.55 * ipd)], blur=4.0)
        hatch_patches(sheet, hair_m * top, box, 2.0, self.hatching(0.45), rng, length=20.0)
        self.outline_in_pieces(sheet, outline, self.pen(1.15), rng, pieces=7)

    def flyaways(self, sheet: Sheet, rng: np.random.Generator) -> None:
        """A few stray hairs standing off the crown: the mop is never combed."""
        for k, (x, y, dx, dy) in enumerate(
            ((-0.9, -1.9, -0.2, -0.2), (-0.3, -2.2, -0.1, -0.26), (0.55, -2.15, 0.22, -0.2))
        ):
            a, b = np.array(self.at(x, y)), np.array(self.at(x + dx, y + dy))
            bend = (a + b) / 2 + (0.06 * self.layout.ipd * (-1) ** k, 0.0)
            pencil_stroke(sheet, spline([a, bend, b], 20), self.pen(0.5, 0.7), rng, release=0.7)

    def outline_in_pieces(
        self, sheet: Sheet, outline: Curve, pen: Pen, rng: np.random.Generator, pieces: int
    ) -> None:
        """A closed outline drawn as ``pieces`` overlapping strokes, each lifted off at
        its ends, the way a hand goes round a shape."""
        n = len(outline)
        loop = np.concatenate([outline, outline])
        for k in range(pieces):
            a = int(n * k / pieces)
            b = int(n * (k + 1) / pieces + n * 0.03)
            pencil_stroke(sheet, loop[a:b], pen, rng, attack=0.08, release=0.25)


STYLE = Style(
    name="sketch",
    description="animator's pencil on grained paper: a long-faced lad with a scruffy mop",
    seed=71,
    skin=(243, 237, 223),
    line=Pen(
        width=2.3,
        colour=GRAPHITE,
        opacity=0.92,
        wobble=0.5,
        wobble_len=35,
        pressure=0.7,
        pressure_len=18,
        taper_min=0.04,
        passes=2,
        pass_jitter=0.9,
        grain=0.3,
        overshoot=3.0,
    ),
    layout=Layout(
        ipd=IPD,
        pupil_mid=(CANVAS_SIDE / 2, PUPILS_Y),
        mouth_centre=(CANVAS_SIDE / 2, PUPILS_Y + 1.5 * IPD),
        eye_width=0.5,
        iris=0.15,
        eye_gain=2.5,
        mouth_gain=0.75,
    ),
    painter=SketchPainter,
    heads=3,
    split_eyes=True,
)
