"""The "blue" set: a blue pencil sketch on toned paper, re-stroked lines, grainy hatching.

This file knows the blue style's palette and how its features and head are drawn; the
face geometry and the stroke model come from ``faces`` and ``strokes``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .faces import EyeExpr, EyeGeom, MouthExpr, MouthGeom, Painter, Style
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


class BluePainter(Painter):
    """A blue pencil sketch on toned paper: re-stroked lines, grainy hatching."""

    def __init__(self, style: Style, textures: Textures):
        line = style.line
        super().__init__(
            style,
            textures,
            eye_white=style.skin,
            iris=line.colour,
            pupil=(22, 40, 96),
            mouth_in=(40, 62, 128),
            teeth=style.skin,
            tongue=(120, 140, 190),
            pad_eyes=8.0,
            pad_mouth=9.0,
        )

    def shade(
        self,
        sheet: Sheet,
        region: np.ndarray,
        bbox: tuple[float, float, float, float],
        rng: np.random.Generator,
        angle: float = 0.9,
        spacing: float = 3.6,
        cross: bool = False,
        opacity: float = 0.45,
    ) -> None:
        """Grainy pencil hatching over ``region``, optionally cross-hatched."""
        pen = Pen(
            width=1.0,
            colour=self.style.line.colour,
            opacity=opacity,
            wobble=0.5,
            wobble_len=30,
            pressure=0.5,
            taper=0.3,
            taper_min=0.05,
            grain=0.7,
        )
        hatch(sheet, region, bbox, angle, spacing, pen, rng, jitter=0.3)
        if cross:
            hatch(
                sheet,
                region,
                bbox,
                angle - 1.3,
                spacing * 1.3,
                pen.tinted(pen.colour, opacity * 0.7),
                rng,
            )

    # ---- eyes
    def iris_and_pupil(
        self, sheet: Sheet, g: EyeGeom, clip: np.ndarray, rng: np.random.Generator
    ) -> None:
        c = g.pupil + (0.0, 0.02 * self.layout.ipd)
        r = g.iris_r
        m = sheet.mask_of([ellipse(c, r, r)]) * clip
        self.shade(
            sheet,
            m,
            (c[0] - r, c[1] - r, c[0] + r, c[1] + r),
            rng,
            angle=1.1,
            spacing=2.2,
            cross=True,
            opacity=0.6,
        )
        fill(
            sheet,
            ellipse(c, r * 0.46, r * 0.46),
            self.pupil,
            rng,
            clip=clip,
            opacity=0.9,
            grain=0.4,
        )
        fill(
            sheet,
            ellipse(c + (-0.35 * r, -0.38 * r), r * 0.22, r * 0.2),
            self.style.skin,
            rng,
            clip=clip,
        )
        draw_stroke(
            sheet,
            ellipse(c, r, r, start=rng.random() * 6),
            self.style.line.scaled(0.6),
            rng,
            clip=clip,
        )

    def eye(self, sheet: Sheet, g: EyeGeom, expr: EyeExpr, rng: np.random.Generator) -> None:
        super().eye(sheet, g, expr, rng)
        ipd = self.layout.ipd
        # crease above the lid and a soft shadow under the brow
        draw_stroke(sheet, g.upper + (0, -0.07 * ipd), self.style.line.scaled(0.4), rng)
        band = np.concatenate([g.brow + (0, 0.05 * ipd), (g.upper + (0, -0.09 * ipd))[::-1]])
        m = sheet.mask_of([band], blur=2.0)
        x0, y0 = np.minimum(g.brow.min(axis=0), g.upper.min(axis=0))
        x1, y1 = np.maximum(g.brow.max(axis=0), g.upper.max(axis=0))
        self.shade(
            sheet,
            m,
            (x0, y0, x1, y1),
            rng,
            angle=0.5 if g.side > 0 else -0.5 + math.pi,
            spacing=3.4,
            opacity=0.3,
        )

    def brow(self, sheet: Sheet, g: EyeGeom, expr: EyeExpr, rng: np.random.Generator) -> None:
        """Short feathery strokes along the brow, then its line."""
        pen = self.style.line
        hair = replace(pen, width=1.3, passes=1, taper=0.45, overshoot=0.0)
        for i in range(16):
            f = i / 15
            p = point_at(g.brow, f)
            q = point_at(g.brow, min(f + 0.12, 1.0))
            d = q - p
            d /= max(np.hypot(*d), 1e-9)
            lift = 0.03 * self.layout.ipd * (1 - abs(f - 0.4))
            a = p + (0, lift * (rng.random() - 0.2))
            b = a + d * 0.09 * self.layout.ipd + (0, -0.015 * self.layout.ipd)
            draw_stroke(sheet, np.stack([a, b]), hair, rng)
        draw_stroke(sheet, g.brow, pen.scaled(1.1), rng)

    # ---- mouth
    def mouth(self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator) -> None:
        super().mouth(sheet, g, expr, rng)
        pen = self.style.line
        draw_stroke(sheet, g.outer_upper, pen.scaled(0.45), rng)
        lips = g.lips_outline()
        m = sheet.mask_of([np.concatenate([g.inner_lower, g.outer_lower[::-1]])], blur=0.8)
        x0, y0 = lips.min(axis=0)
        x1, y1 = lips.max(axis=0)
        self.shade(sheet, m, (x0, y0, x1, y1), rng, angle=0.2, spacing=3.0, opacity=0.35)

    def mouth_inside(
        self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator
    ) -> None:
        opening = g.opening_outline()
        clip = sheet.mask_of([opening])
        x0, y0 = opening.min(axis=0)
        x1, y1 = opening.max(axis=0)
        fill(sheet, opening, self.mouth_in, rng, opacity=0.55, grain=0.6)
        self.shade(
            sheet, clip, (x0, y0, x1, y1), rng, angle=0.8, spacing=2.0, cross=True, opacity=0.7
        )
        ipd = self.layout.ipd
        if expr.tongue:
            tc = point_at(g.inner_lower, 0.5) + (0.0, -0.05 * ipd)
            tongue = ellipse(tc, g.width * 0.28, max(g.gap * 0.32, 4.0))
            fill(sheet, tongue, (170, 178, 205), rng, clip=clip, grain=0.3)
            draw_stroke(sheet, tongue[10:40], self.style.line.scaled(0.5), rng, clip=clip)
        if expr.teeth:
            fill(sheet, self.teeth_outline(g), self.teeth, rng, clip=clip)
            edge = g.inner_upper[4:-4] + (0, self.teeth_band(g))
            draw_stroke(sheet, edge, self.style.line.scaled(0.5), rng, clip=clip)

    # ---- head
    def head(self, sheet: Sheet, rng: np.random.Generator) -> None:
        skin = self.style.skin
        face = self.face_outline()
        neck = self.neck(0.5, 0.62)
        fill(sheet, neck, skin, rng)
        self.neck_shadow(sheet, face, neck, rng)
        self.neck_sides(sheet, rng, top=(0.5, 1.62), mid_x=0.55, bottom_x=0.64)
        ears = [self.ear(-1), self.ear(1)]
        for ear in ears:
            fill(sheet, closed(ear), skin, rng)
        fill(sheet, face, skin, rng)
        self.face_shadow(sheet, face, self.shadable(sheet), rng)
        self.stroke_ears(sheet, ears, rng, fold=((0.1, 0.1), (0.08, 0.3)), fold_width=0.6)
        draw_stroke(sheet, face, self.style.line.scaled(1.1), rng)
        self.nose_and_shadow(sheet, rng)
        self.hair(sheet, rng)

    def neck_shadow(self, sheet: Sheet, face: Curve, neck: Curve, rng: np.random.Generator) -> None:
        """Cross-hatching on the neck in the shape of the jaw, a little lower."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        neck_m = sheet.mask_of([neck]) * (1.0 - sheet.mask_of([face]))
        self.shade(
            sheet,
            neck_m * sheet.mask_of([face + (0, 0.35 * ipd)]),
            (mx - ipd, my + 1.4 * ipd, mx + ipd, self.layout.canvas[1]),
            rng,
            angle=0.7,
            spacing=3.0,
            cross=True,
            opacity=0.45,
        )

    def face_shadow(
        self, sheet: Sheet, face: Curve, shadable: np.ndarray, rng: np.random.Generator
    ) -> None:
        """Hatching on the face outside its softened lit side."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        self.shade(
            sheet,
            sheet.mask_of([face]) * (1.0 - self.lit_side(sheet, blur=4.0)) * shadable,
            (mx - 1.5 * ipd, my - 1.5 * ipd, mx + 1.5 * ipd, my + 2.2 * ipd),
            rng,
            angle=1.0,
            spacing=3.2,
            opacity=0.4,
        )

    def nose_and_shadow(self, sheet: Sheet, rng: np.random.Generator) -> None:
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        nose = self.nose()
        draw_stroke(sheet, nose, self.style.line, rng)
        side_m = sheet.mask_of([np.concatenate([nose, nose[::-1] + (0.06 * ipd, 0)])], blur=1.5)
        self.shade(
            sheet,
            side_m,
            (mx - 0.2 * ipd, my + 0.2 * ipd, mx + 0.3 * ipd, my + 0.7 * ipd),
            rng,
            angle=1.2,
            spacing=2.6,
            opacity=0.4,
        )

    def hair_points(self) -> list[tuple[float, float]]:
        """The hair's outline through the top of the head; from index 6 on, back along the
        hairline (viewer's right -> left)."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        return [
            (mx - 1.46 * ipd, my + 0.1 * ipd),
            (mx - 1.42 * ipd, my - 0.95 * ipd),
            (mx - 0.8 * ipd, my - 1.62 * ipd),
            (mx + 0.1 * ipd, my - 1.76 * ipd),
            (mx + 1.0 * ipd, my - 1.52 * ipd),
            (mx + 1.47 * ipd, my - 0.85 * ipd),
            (mx + 1.5 * ipd, my + 0.1 * ipd),
            (mx + 1.3 * ipd, my - 0.62 * ipd),
            (mx + 0.6 * ipd, my - 1.02 * ipd),
            (mx - 0.25 * ipd, my - 0.98 * ipd),
            (mx - 0.95 * ipd, my - 0.88 * ipd),
            (mx - 1.3 * ipd, my - 0.55 * ipd),
        ]

    def hair(self, sheet: Sheet, rng: np.random.Generator) -> None:
        """Lightly hatched hair with long sketchy strands, and its outline."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        pts = self.hair_points()
        hair = spline(pts, 320, closed=True)
        fill(sheet, hair, self.style.skin, rng)
        hm = sheet.mask_of([hair])
        self.shade(
            sheet,
            hm,
            (mx - 1.6 * ipd, my - 1.9 * ipd, mx + 1.6 * ipd, my + 0.3 * ipd),
            rng,
            angle=1.3,
            spacing=3.0,
            opacity=0.3,
        )
        self.strands(sheet, spline(pts[6:] + pts[:1], 200), hm, rng)
        draw_stroke(sheet, hair, self.style.line, rng)

    def strands(
        self, sheet: Sheet, hairline: Curve, clip: np.ndarray, rng: np.random.Generator
    ) -> None:
        """Long strands combed from a side parting down to points along ``hairline``."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        strand = replace(
            self.style.line, width=1.1, passes=1, taper=0.4, overshoot=0.0, opacity=0.75
        )
        parting = np.array([mx + 0.45 * ipd, my - 1.66 * ipd])
        for k in range(46):
            u = (k + rng.random() * 0.6) / 46
            end = point_at(hairline, 1.0 - u)
            start = parting + rng.normal(0.0, 2.5, 2) + ((u - 0.7) * 0.25 * ipd, 0.0)
            toward = -1.0 if end[0] < parting[0] else 1.0  # which way the strand is combed
            mid = (start + end) / 2 + (
                toward * 0.3 * ipd * (1 - abs(end[0] - mx) / (1.5 * ipd)),
                -0.28 * ipd,
            )
            draw_stroke(sheet, spline([start, mid, end], 60), strand, rng, clip=clip)


STYLE = Style(
    name="blue",
    split_eyes=True,  # a clear gap between the eyes: winks (issue 21)
    description="blue pencil sketch on toned paper",
    seed=37,
    skin=(238, 233, 216),
    paper=0.0,
    line=Pen(
        width=1.7,
        colour=(44, 82, 168),
        opacity=0.85,
        wobble=0.7,
        wobble_len=25,
        pressure=0.6,
        taper=0.25,
        taper_min=0.1,
        passes=3,
        pass_jitter=0.7,
        grain=0.55,
        overshoot=7.0,
    ),
    painter=BluePainter,
)
