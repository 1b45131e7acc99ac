"""The "monster" set: a green monster in thick marker, yellow slit eyes, fangs, horns, warts.

This file knows the monster style's palette, its own face and ear shapes and how its
features and head are drawn; the face geometry and the stroke model come from ``faces``
and ``strokes``.
"""

from __future__ import annotations

import numpy as np

from .faces import CANVAS_SIDE, EyeExpr, EyeGeom, Layout, MouthExpr, MouthGeom, Painter, Style
from .strokes import (
    Curve,
    Pen,
    Sheet,
    Textures,
    arch,
    closed,
    draw_stroke,
    ellipse,
    fill,
    point_at,
    spline,
)

DARK_SKIN = (86, 140, 64)  # the marker's darker green: shading, spots, the snout
# warts and spots on the head: x, y (IPD from the pupils' midpoint), radius (IPD)
SPOTS = (
    (-1.05, -0.55, 0.07),
    (-0.7, -0.95, 0.045),
    (1.0, 1.15, 0.06),
    (1.12, 0.75, 0.04),
    (-1.05, 1.2, 0.05),
    (0.35, -1.0, 0.04),
    (-0.25, -1.12, 0.03),
)


class MonsterPainter(Painter):
    """A green monster in thick marker: yellow slit eyes, fangs, horns and warts."""

    def __init__(self, style: Style, textures: Textures):
        super().__init__(
            style,
            textures,
            eye_white=(246, 222, 84),
            iris=(236, 120, 40),
            pupil=(20, 24, 16),
            mouth_in=(74, 22, 58),
            teeth=(250, 246, 226),
            tongue=(206, 84, 120),
            pad_eyes=10.0,
            pad_mouth=16.0,
        )

    def face_outline(self) -> Curve:
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        half = [
            (0.0, -1.3),
            (0.8, -1.25),
            (1.3, -0.75),
            (1.45, 0.1),
            (1.44, 0.9),
            (1.27, 1.5),
            (0.82, 1.9),
        ]
        right = [(mx + x * ipd, my + y * ipd) for x, y in half]
        left = [(mx - x * ipd, my + y * ipd) for x, y in half[:0:-1]]
        return spline(right + [(mx, my + 2.02 * ipd)] + left, 260, closed=True)

    def ear(self, side: int) -> Curve:
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        x = mx + side * 1.4 * ipd
        return spline(
            [
                (x, my - 0.2 * ipd),
                (x + side * 0.3 * ipd, my - 0.45 * ipd),
                (x + side * 0.62 * ipd, my - 0.72 * ipd),
                (x + side * 0.42 * ipd, my + 0.05 * ipd),
                (x + side * 0.1 * ipd, my + 0.45 * ipd),
                (x - side * 0.03 * ipd, my + 0.5 * ipd),
            ],
            60,
        )

    # ---- eyes
    def iris_and_pupil(
        self, sheet: Sheet, g: EyeGeom, clip: np.ndarray, rng: np.random.Generator
    ) -> None:
        c = g.pupil + (0.0, 0.02 * self.layout.ipd)
        r = g.iris_r * 1.05
        fill(sheet, ellipse(c, r, r), self.iris, rng, clip=clip)
        fill(
            sheet,
            ellipse(c + (0, 0.3 * r), r * 0.8, r * 0.6),
            (200, 70, 30),
            rng,
            clip=clip,
            opacity=0.5,
        )
        fill(sheet, ellipse(c, r * 0.2, r * 0.85), self.pupil, rng, clip=clip)
        fill(
            sheet,
            ellipse(c + (-0.45 * r, -0.4 * r), r * 0.2, r * 0.17),
            (255, 255, 240),
            rng,
            clip=clip,
        )

    def eye(self, sheet: Sheet, g: EyeGeom, expr: EyeExpr, rng: np.random.Generator) -> None:
        ipd = self.layout.ipd
        # a dark, baggy socket around the eye
        sock = ellipse(
            (g.pupil[0], g.pupil[1] + 0.04 * ipd), 0.34 * ipd, 0.22 * ipd + g.opening * 0.45
        )
        fill(sheet, sock, (90, 150, 70), rng, opacity=0.55, wobble=1.5, offset=1.0)
        bag = arch(
            g.inner + (0, 0.07 * ipd),
            g.outer + (0, 0.07 * ipd),
            -(1 if g.side > 0 else -1) * 0.08 * ipd,
            power=1.0,
        )
        draw_stroke(sheet, bag, self.style.line.scaled(0.45), rng)
        super().eye(sheet, g, expr, rng)

    def brow(self, sheet: Sheet, g: EyeGeom, expr: EyeExpr, rng: np.random.Generator) -> None:
        """A jagged, bushy brow."""
        pen = self.style.line
        ipd = self.layout.ipd
        top = g.brow + (0, -0.035 * ipd)
        bot = g.brow + (0, 0.035 * ipd)
        t = np.linspace(0, 1, len(top))
        zig = (np.sin(t * 22) * 0.018 * ipd)[:, None] * (0, 1)
        shape = np.concatenate([top + zig, bot[::-1]])
        fill(sheet, shape, (40, 56, 30), rng, wobble=0.6)
        draw_stroke(sheet, g.brow, pen.scaled(0.7), rng)

    # ---- mouth
    def mouth(self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator) -> None:
        pen = self.style.line
        fill(sheet, g.lips_outline(), (76, 128, 66), rng, opacity=0.7, offset=1.0, wobble=1.0)
        if not g.closed:
            self.mouth_inside(sheet, g, expr, rng)
            draw_stroke(sheet, g.opening_outline(), pen.scaled(1.05), rng)
            self.fangs(sheet, g, rng, open_=True)
        else:
            self.closed_line(sheet, g, rng)
            self.fangs(sheet, g, rng, open_=False)
        self.lip_marks(sheet, g, expr, rng)

    def mouth_inside(
        self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator
    ) -> None:
        opening = g.opening_outline()
        clip = sheet.mask_of([opening])
        fill(sheet, opening, self.mouth_in, rng)
        if expr.tongue or g.gap > 20:
            tc = point_at(g.inner_lower, 0.5) + (0.0, -0.04 * self.layout.ipd)
            fill(
                sheet,
                ellipse(tc, g.width * 0.3, max(g.gap * 0.3, 4.0)),
                self.tongue,
                rng,
                clip=clip,
            )
            draw_stroke(
                sheet,
                np.stack([tc + (0, -0.2 * g.gap * 0.3), tc + (0, 0.25 * g.gap * 0.3)]),
                self.style.line.scaled(0.4),
                rng,
                clip=clip,
            )

    def fangs(self, sheet: Sheet, g: MouthGeom, rng: np.random.Generator, open_: bool) -> None:
        """Upper fangs hang from the upper inner contour (an open mouth only); lower tusks
        rise from the lower one."""
        for f in (0.3, 0.7):
            for curve, down in ((g.inner_upper, True), (g.inner_lower, False)):
                if not open_ and down:
                    continue
                self.fang(sheet, curve, f, down, open_, rng)

    def fang(
        self,
        sheet: Sheet,
        curve: Curve,
        f: float,
        down: bool,
        open_: bool,
        rng: np.random.Generator,
    ) -> None:
        """One tooth near ``f`` along ``curve``, pointing down (a fang) or up (a tusk)."""
        ipd = self.layout.ipd
        size = 0.17 * ipd
        p = point_at(curve, f if down else 1 - f + (0.06 if f < 0.5 else -0.06))
        q = point_at(curve, min(f + 0.04, 1.0))
        d = q - p
        d /= max(np.hypot(*d), 1e-9)
        tip = p + (0, size if down else -size * (0.9 if open_ else 1.25))
        root = (0, -4 if down else 4)  # the base reaches into the lip
        tooth = np.stack(
            [
                p - d * 0.045 * ipd,
                tip,
                p + d * 0.045 * ipd,
                p + d * 0.045 * ipd + root,
                p - d * 0.045 * ipd + root,
            ]
        )
        outline = spline(
            [
                tooth[0],
                (tooth[0] + tip) / 2 + d * 0.8,
                tip,
                (tip + tooth[2]) / 2 + d * 0.8,
                tooth[2],
            ],
            40,
        )
        fill(sheet, np.concatenate([outline, tooth[3:]]), self.teeth, rng)
        draw_stroke(sheet, outline, self.style.line.scaled(0.55), rng)

    def lip_marks(
        self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator
    ) -> None:
        pen = self.style.line
        lo = g.outer_lower
        n = len(lo)
        draw_stroke(sheet, lo[int(n * 0.25) : int(n * 0.75)], pen.scaled(0.6), rng)
        self.corners(sheet, g, expr, rng)

    # ---- head
    def head(self, sheet: Sheet, rng: np.random.Generator) -> None:
        skin = self.style.skin
        pen = self.style.line
        face = self.face_outline()
        neck = self.neck(0.8, 1.0)
        fill(sheet, neck, skin, rng)
        fill(sheet, neck, DARK_SKIN, rng, opacity=0.6)
        self.neck_sides(sheet, rng, top=(0.8, 1.7), mid_x=0.85, bottom_x=1.0)
        for side in (-1, 1):
            self.horn(sheet, side, rng)
        ears = [self.ear(-1), self.ear(1)]
        for ear in ears:
            outline = closed(ear)
            fill(sheet, outline, skin, rng)
            fill(sheet, outline * 0.6 + outline.mean(axis=0) * 0.4, DARK_SKIN, rng, opacity=0.7)
        fill(sheet, face, skin, rng)
        shadable = self.shadable(sheet)
        self.marker_shading(sheet, face, shadable)
        self.spots(sheet, shadable, rng)
        self.scar(sheet, shadable, rng)
        for ear in ears:
            draw_stroke(sheet, ear, pen, rng)
        draw_stroke(sheet, face, pen.scaled(1.15), rng)
        self.snout(sheet, rng)
        self.tuft(sheet, rng)

    def horn(self, sheet: Sheet, side: int, rng: np.random.Generator) -> None:
        """A ridged horn behind the head, on the viewer's left (-1) or right (+1)."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        pen = self.style.line
        base = np.array([mx + side * 0.75 * ipd, my - 1.05 * ipd])
        horn = spline(
            [
                base + (-side * 0.18 * ipd, 0.1 * ipd),
                base + (side * 0.05 * ipd, -0.45 * ipd),
                base + (side * 0.45 * ipd, -0.75 * ipd),
                base + (side * 0.3 * ipd, -0.35 * ipd),
                base + (side * 0.3 * ipd, 0.15 * ipd),
            ],
            80,
            closed=True,
        )
        fill(sheet, horn, (236, 226, 190), rng)
        for k in range(3):
            a = point_at(horn[: len(horn) // 2], 0.35 + 0.18 * k)
            b = point_at(horn[len(horn) // 2 :], 0.6 - 0.18 * k)
            draw_stroke(sheet, np.stack([a, b]), pen.scaled(0.4), rng)
        draw_stroke(sheet, horn, pen.scaled(0.9), rng)

    def marker_shading(self, sheet: Sheet, face: Curve, shadable: np.ndarray) -> None:
        """A darker green band along the viewer's right side and the jaw."""
        shade_m = sheet.mask_of([face]) * (1.0 - self.lit_side(sheet, blur=0.8)) * shadable
        sheet.paint((shade_m, (0, 0, sheet.W, sheet.H)), DARK_SKIN, 0.75)

    def spots(self, sheet: Sheet, shadable: np.ndarray, rng: np.random.Generator) -> None:
        """Warts and spots, kept off the regions."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        for x, y, r in SPOTS:
            c = np.array([mx + x * ipd, my + y * ipd])
            spot = ellipse(c, r * ipd, r * ipd * 0.85)
            fill(sheet, spot, DARK_SKIN, rng, clip=shadable, wobble=0.5)
            draw_stroke(sheet, spot[5:70], self.style.line.scaled(0.35), rng, clip=shadable)

    def scar(self, sheet: Sheet, shadable: np.ndarray, rng: np.random.Generator) -> None:
        """A stitched scar across the forehead."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        pen = self.style.line
        scar = spline(
            [
                (mx - 0.9 * ipd, my - 0.72 * ipd),
                (mx - 0.5 * ipd, my - 0.8 * ipd),
                (mx - 0.1 * ipd, my - 0.78 * ipd),
            ],
            40,
        )
        draw_stroke(sheet, scar, pen.scaled(0.6), rng, clip=shadable)
        for f in (0.15, 0.4, 0.65, 0.9):
            p = point_at(scar, f)
            stitch = np.stack([p + (-2, -0.06 * ipd), p + (2, 0.06 * ipd)])
            draw_stroke(sheet, stitch, pen.scaled(0.45), rng, clip=shadable)

    def snout(self, sheet: Sheet, rng: np.random.Generator) -> None:
        """A broad, snouty nose with two nostrils."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        n0 = np.array([mx, my + 0.45 * ipd])
        snout = spline(
            [
                n0 + (-0.2 * ipd, 0.12 * ipd),
                n0 + (-0.12 * ipd, -0.02 * ipd),
                n0 + (0, -0.05 * ipd),
                n0 + (0.12 * ipd, -0.02 * ipd),
                n0 + (0.2 * ipd, 0.12 * ipd),
            ],
            40,
        )
        fill(sheet, np.concatenate([snout, [n0 + (0, 0.16 * ipd)]]), DARK_SKIN, rng, opacity=0.6)
        draw_stroke(sheet, snout, self.style.line.scaled(0.8), rng)
        for side in (-1, 1):
            nostril = ellipse(
                n0 + (side * 0.08 * ipd, 0.1 * ipd), 0.035 * ipd, 0.022 * ipd, rot=side * 0.5
            )
            fill(sheet, nostril, (24, 40, 20), rng)

    def tuft(self, sheet: Sheet, rng: np.random.Generator) -> None:
        """A tuft of hair between the horns."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        for k in range(7):
            x = mx + (k - 3) * 0.12 * ipd
            base = np.array([x, my - 1.22 * ipd])
            tip = base + ((k - 3) * 0.06 * ipd, -0.35 * ipd - 0.05 * ipd * (3 - abs(k - 3)))
            hair = spline([base, (base + tip) / 2 + (0.05 * ipd, 0), tip], 20)
            draw_stroke(sheet, hair, self.style.line.scaled(0.9), rng)


STYLE = Style(
    name="monster",
    split_eyes=True,  # a clear gap between the eyes: winks (issue 21)
    description="green monster in thick marker",
    seed=41,
    skin=(132, 192, 96),
    paper=0.0,
    line=Pen(
        width=4.6,
        colour=(22, 40, 22),
        opacity=0.95,
        wobble=0.7,
        wobble_len=40,
        pressure=0.15,
        taper=0.06,
        taper_min=0.55,
        overshoot=3.0,
    ),
    layout=Layout(
        eye_gain=2.9,
        iris=0.15,
        pupil_mid=(CANVAS_SIDE / 2, 238.0),
        mouth_centre=(CANVAS_SIDE / 2, 364.0),
    ),
    painter=MonsterPainter,
)
