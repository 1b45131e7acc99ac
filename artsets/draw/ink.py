"""The "ink" set: clean black pen on white, cross-hatched shading.

This file knows the ink style's palette and how its features and head are drawn; the face
geometry and the stroke model come from ``faces`` and ``strokes``.
"""

from __future__ import annotations

import math

import numpy as np

from .faces import EyeGeom, MouthExpr, MouthGeom, Painter, Style
from .strokes import (
    Curve,
    Pen,
    Sheet,
    Textures,
    closed,
    draw_stroke,
    ellipse,
    fill,
    hatch,
    point_at,
    spline,
)


class InkPainter(Painter):
    """Clean black pen on white, cross-hatched shading."""

    def __init__(self, style: Style, textures: Textures):
        super().__init__(
            style,
            textures,
            eye_white=style.skin,
            iris=(70, 70, 70),
            pupil=(12, 12, 12),
            mouth_in=(28, 24, 24),
            teeth=(252, 250, 244),
            tongue=(150, 150, 150),
        )

    # ---- eyes and mouth
    def iris_and_pupil(
        self, sheet: Sheet, g: EyeGeom, clip: np.ndarray, rng: np.random.Generator
    ) -> None:
        c = g.pupil + (0.0, 0.02 * self.layout.ipd)
        pen = self.style.line.scaled(0.6)
        iris = ellipse(c, g.iris_r, g.iris_r)
        imask = sheet.mask_of([iris]) * clip
        hatch(
            sheet,
            imask,
            (c[0] - g.iris_r, c[1] - g.iris_r, c[0] + g.iris_r, c[1] + g.iris_r),
            0.9,
            3.2,
            pen.scaled(0.7),
            rng,
        )
        fill(sheet, ellipse(c, g.iris_r * 0.48, g.iris_r * 0.48), self.pupil, rng, clip=clip)
        draw_stroke(sheet, iris, pen, rng, clip=clip)
        hl = c + (-0.38 * g.iris_r, -0.38 * g.iris_r)
        fill(sheet, ellipse(hl, g.iris_r * 0.2, g.iris_r * 0.18), self.style.skin, rng, clip=clip)

    def lip_marks(
        self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator
    ) -> None:
        super().lip_marks(sheet, g, expr, rng)
        up = g.outer_upper
        n = len(up)
        draw_stroke(sheet, up[int(n * 0.36) : int(n * 0.64)], self.style.line.scaled(0.5), rng)
        # a few hatch strokes under the lower lip
        ipd = self.layout.ipd
        lo = g.outer_lower
        c = point_at(lo, 0.5)
        shade = ellipse(c + (0, 0.09 * ipd), 0.16 * ipd, 0.05 * ipd)
        m = sheet.mask_of([shade], blur=1.5)
        hatch(
            sheet,
            m,
            (c[0] - 0.2 * ipd, c[1], c[0] + 0.2 * ipd, c[1] + 0.2 * ipd),
            2.2,
            3.5,
            self.style.line.scaled(0.45),
            rng,
        )

    # ---- head
    def head(self, sheet: Sheet, rng: np.random.Generator) -> None:
        skin = self.style.skin
        face = self.face_outline()
        ears = [self.ear(-1), self.ear(1)]
        neck = self.neck(0.55, 0.62)
        fill(sheet, neck, skin, rng)
        self.neck_shadow(sheet, face, neck, rng)
        self.neck_sides(sheet, rng, top=(0.55, 1.6), mid_x=0.58, bottom_x=0.64)
        for ear in ears:
            fill(sheet, closed(ear), skin, rng)
        fill(sheet, face, skin, rng)
        shadable = self.shadable(sheet)
        self.cheek_shadow(sheet, face, shadable, rng)
        self.stroke_ears(sheet, ears, rng, fold=((0.1, 0.1), (0.08, 0.3)), fold_width=0.6)
        draw_stroke(sheet, face, self.style.line.scaled(1.15), rng)
        self.nose_and_nostril(sheet, rng)
        self.hair(sheet, shadable, rng)

    def neck_shadow(self, sheet: Sheet, face: Curve, neck: Curve, rng: np.random.Generator) -> None:
        """Hatching on the neck where the jaw shades it."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        face_m = sheet.mask_of([face])
        jaw_shadow = sheet.mask_of([face + (0.0, 0.3 * ipd)]) * (1.0 - face_m)
        neck_m = sheet.mask_of([neck]) * jaw_shadow
        bbox = (mx - ipd, my + 1.5 * ipd, mx + ipd, self.layout.canvas[1])
        hatch(sheet, neck_m, bbox, 0.75, 4.0, self.style.line.scaled(0.45), rng)

    def cheek_shadow(
        self, sheet: Sheet, face: Curve, shadable: np.ndarray, rng: np.random.Generator
    ) -> None:
        """A hatched crescent along the viewer's right jaw."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        crescent = sheet.mask_of([face]) * (1.0 - self.lit_side(sheet)) * shadable
        bbox = (mx, my - 0.5 * ipd, mx + 1.5 * ipd, my + 2.3 * ipd)
        hatch(sheet, crescent, bbox, 0.95, 4.2, self.style.line.scaled(0.4), rng)

    def nose_and_nostril(self, sheet: Sheet, rng: np.random.Generator) -> None:
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        draw_stroke(sheet, self.nose(), self.style.line, rng)
        nostril = ellipse((mx + 0.06 * ipd, my + 0.6 * ipd), 0.03 * ipd, 0.014 * ipd)
        fill(sheet, nostril, (20, 20, 20), rng, opacity=0.8)

    def hair_outline(self) -> Curve:
        """A cap of hair, with the hairline dipping into a swoosh of bangs."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        return spline(
            [
                (mx - 1.47 * ipd, my - 0.05 * ipd),
                (mx - 1.4 * ipd, my - 1.0 * ipd),
                (mx - 0.8 * ipd, my - 1.6 * ipd),
                (mx + 0.1 * ipd, my - 1.75 * ipd),
                (mx + 0.95 * ipd, my - 1.5 * ipd),
                (mx + 1.45 * ipd, my - 0.9 * ipd),
                (mx + 1.48 * ipd, my - 0.05 * ipd),
                (mx + 1.25 * ipd, my - 0.75 * ipd),
                (mx + 0.4 * ipd, my - 0.92 * ipd),
                (mx - 0.2 * ipd, my - 0.8 * ipd),
                (mx - 0.65 * ipd, my - 1.0 * ipd),
                (mx - 1.25 * ipd, my - 0.8 * ipd),
            ],
            320,
            closed=True,
        )

    def hair(self, sheet: Sheet, shadable: np.ndarray, rng: np.random.Generator) -> None:
        """The cap, hatched and cross-hatched toward the crown, outlined, with strands."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        pen = self.style.line
        hair = self.hair_outline()
        hair_m = sheet.mask_of([hair]) * shadable
        fill(sheet, hair, self.style.skin, rng)
        bbox = (mx - 1.6 * ipd, my - 1.9 * ipd, mx + 1.6 * ipd, my)
        hatch(sheet, hair_m, bbox, 1.15, 3.0, pen.scaled(0.5), rng)
        crown = sheet.mask_of([ellipse((mx - 0.3 * ipd, my - 1.0 * ipd), 1.1 * ipd, 0.55 * ipd)])
        hatch(sheet, hair_m * crown, bbox, -0.6, 3.5, pen.scaled(0.45), rng)
        draw_stroke(sheet, hair, pen.scaled(1.1), rng)
        self.strands(sheet, rng)

    def strands(self, sheet: Sheet, rng: np.random.Generator) -> None:
        """Seven curved strands fanning across the cap toward the bangs."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        for k in range(7):
            a = -0.9 + 0.28 * k
            p0 = np.array([mx + math.sin(a) * 0.6 * ipd, my - 1.55 * ipd + abs(a) * 0.3 * ipd])
            p1 = p0 + (0.35 * ipd, 0.35 * ipd + 0.1 * ipd * math.cos(a * 2))
            strand = spline([p0, (p0 + p1) / 2 + (0.1 * ipd, -0.05 * ipd), p1], 24)
            draw_stroke(sheet, strand, self.style.line.scaled(0.55), rng)


STYLE = Style(
    name="ink",
    split_eyes=True,  # a clear gap between the eyes: winks (issue 21)
    description="clean black pen, cross-hatched shading",
    seed=11,
    skin=(253, 251, 246),
    paper=0.0,
    line=Pen(
        width=2.6,
        colour=(18, 18, 20),
        wobble=0.45,
        wobble_len=45,
        pressure=0.45,
        taper=0.16,
        overshoot=2.5,
    ),
    painter=InkPainter,
)
