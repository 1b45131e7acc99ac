"""The "wavy" set: a loose, wobbly brush in sepia ink with watercolour washes.

This file knows the wavy style's palette and how its features and head are drawn; the
face geometry and the stroke model come from ``faces`` and ``strokes``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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
    point_at,
    spline,
    wash,
)


@dataclass(frozen=True)
class Bob:
    """The wavy bob's outline in four pieces."""

    crown: Curve  # the scalloped outer edge, viewer's left -> right
    right_side: Curve  # from the crown's right end up the viewer's right temple to the bangs
    bangs: Curve  # the scalloped fringe, right -> left
    left_side: Curve  # from the bangs down the viewer's left temple to the crown's left end

    @property
    def hairline(self) -> Curve:
        """Around the face, from the crown's right end to its left end."""
        return np.concatenate([self.right_side, self.bangs, self.left_side])

    @property
    def outline(self) -> Curve:
        return np.concatenate([self.crown, self.hairline])


class WavyPainter(Painter):
    """A loose, wobbly brush in sepia ink with watercolour washes."""

    def __init__(self, style: Style, textures: Textures):
        super().__init__(
            style,
            textures,
            eye_white=(255, 252, 246),
            iris=(86, 120, 70),
            pupil=(30, 20, 16),
            mouth_in=(92, 30, 34),
            teeth=(255, 252, 244),
            tongue=(222, 110, 112),
            pad_eyes=8.0,
            pad_mouth=9.0,
        )

    # ---- eyes and mouth
    def iris_and_pupil(
        self, sheet: Sheet, g: EyeGeom, clip: np.ndarray, rng: np.random.Generator
    ) -> None:
        c = g.pupil + (0.0, 0.025 * self.layout.ipd)
        fill(
            sheet, ellipse(c, g.iris_r, g.iris_r), self.iris, rng, clip=clip, wobble=0.8, offset=0.6
        )
        fill(
            sheet,
            ellipse(c, g.iris_r * 0.5, g.iris_r * 0.52),
            self.pupil,
            rng,
            clip=clip,
            wobble=0.5,
        )
        fill(
            sheet,
            ellipse(c + (-0.3 * g.iris_r, -0.35 * g.iris_r), g.iris_r * 0.24, g.iris_r * 0.2),
            (255, 255, 250),
            rng,
            clip=clip,
        )
        draw_stroke(
            sheet,
            ellipse(c, g.iris_r, g.iris_r, start=rng.random() * 6),
            self.style.line.scaled(0.45),
            rng,
            clip=clip,
        )

    def eye(self, sheet: Sheet, g: EyeGeom, expr: EyeExpr, rng: np.random.Generator) -> None:
        super().eye(sheet, g, expr, rng)
        if g.opening > 7.0:
            # a warm shadow wash over the upper lid crease
            crease = np.concatenate([g.upper, (g.upper + (0, -0.07 * self.layout.ipd))[::-1]])
            wash(sheet, crease, (226, 170, 150), rng, opacity=0.5, soft=1.5, wobble=1.0)
            self.lashes(sheet, g, rng, closed=False)
            draw_stroke(
                sheet, g.upper + (0, -0.06 * self.layout.ipd), self.style.line.scaled(0.35), rng
            )

    def mouth(self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator) -> None:
        wash(
            sheet,
            g.lips_outline(),
            (222, 120, 112),
            rng,
            opacity=0.55,
            soft=1.2,
            wobble=1.2,
            offset=1.0,
        )
        super().mouth(sheet, g, expr, rng)

    def lip_marks(
        self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator
    ) -> None:
        pen = self.style.line
        lo, up = g.outer_lower, g.outer_upper
        n = len(lo)
        draw_stroke(sheet, lo[int(n * 0.25) : int(n * 0.75)], pen.scaled(0.6), rng)
        draw_stroke(sheet, up[int(n * 0.2) : int(n * 0.8)], pen.scaled(0.4), rng)
        self.corners(sheet, g, expr, rng)

    # ---- head
    def head(self, sheet: Sheet, rng: np.random.Generator) -> None:
        skin = self.style.skin
        face = self.face_outline()
        neck = self.neck(0.52, 0.7)
        fill(sheet, neck, skin, rng)
        self.neck_shadow(sheet, face, neck, rng)
        self.neck_sides(sheet, rng, top=(0.52, 1.6), mid_x=0.58, bottom_x=0.72)
        ears = [self.ear(-1), self.ear(1)]
        for ear in ears:
            fill(sheet, closed(ear), skin, rng)
            wash(sheet, closed(ear), (236, 160, 140), rng, opacity=0.45, soft=2.0)
        fill(sheet, face, skin, rng)
        shadable = self.shadable(sheet)
        self.cheeks_and_shadow(sheet, face, shadable, rng)
        self.stroke_ears(sheet, ears, rng, fold=((0.1, 0.12), (0.06, 0.32)), fold_width=0.5)
        # the outline in two overlapping strokes, as a brush is lifted and set down again
        draw_stroke(sheet, face[:130], self.style.line.scaled(1.1), rng)
        draw_stroke(sheet, face[120:], self.style.line.scaled(1.1), rng)
        self.nose_and_shadow(sheet, rng)
        self.hair(sheet, rng)

    def neck_shadow(self, sheet: Sheet, face: Curve, neck: Curve, rng: np.random.Generator) -> None:
        """A wash on the neck in the shape of the jaw, a little lower."""
        neck_m = sheet.mask_of([neck]) * (1.0 - sheet.mask_of([face]))
        wash(
            sheet,
            face + (0.0, 0.28 * self.layout.ipd),
            (200, 150, 130),
            rng,
            opacity=0.6,
            soft=3.0,
            wobble=2.0,
            clip=neck_m,
        )

    def cheeks_and_shadow(
        self, sheet: Sheet, face: Curve, shadable: np.ndarray, rng: np.random.Generator
    ) -> None:
        """Pink cheeks and a shadow down the viewer's right side, kept off the regions."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        for side in (-1, 1):
            wash(
                sheet,
                ellipse((mx + side * 1.02 * ipd, my + 0.8 * ipd), 0.19 * ipd, 0.14 * ipd),
                (240, 140, 130),
                rng,
                opacity=0.45,
                soft=5.0,
                wobble=3.0,
                clip=shadable,
            )
        wash(
            sheet,
            face,
            (214, 170, 150),
            rng,
            opacity=0.5,
            soft=3.0,
            wobble=0.0,
            offset=0.0,
            clip=(1.0 - self.lit_side(sheet)) * shadable,
        )

    def nose_and_shadow(self, sheet: Sheet, rng: np.random.Generator) -> None:
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        draw_stroke(sheet, self.nose(), self.style.line.scaled(0.9), rng)
        wash(
            sheet,
            ellipse((mx + 0.04 * ipd, my + 0.5 * ipd), 0.07 * ipd, 0.12 * ipd),
            (220, 150, 130),
            rng,
            opacity=0.35,
            soft=2.0,
        )

    def bob(self) -> Bob:
        """A wavy bob: scalloped outline, scalloped bangs, temples joining them."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        c = np.array([mx, my - 0.2 * ipd])
        theta = np.linspace(math.radians(196), math.radians(-16), 260)
        scallop = 1.0 + 0.035 * np.sin(theta * 11.0)
        crown = (
            c
            + np.stack([1.58 * ipd * np.cos(theta), -1.5 * ipd * np.sin(theta)], axis=1)
            * scallop[:, None]
        )
        u = np.linspace(0.0, 1.0, 200)
        bangs_y = (
            my
            - 0.86 * ipd
            + 0.07 * ipd * np.abs(np.sin(u * math.pi * 5))
            - 0.06 * ipd * np.sin(u * math.pi)
        )
        bangs = np.stack([mx + 1.28 * ipd - 2.56 * ipd * u, bangs_y], axis=1)
        right_side = spline(
            [
                crown[-1],
                (mx + 1.36 * ipd, my + 0.1 * ipd),
                (mx + 1.3 * ipd, my - 0.5 * ipd),
                bangs[0],
            ],
            40,
        )
        left_side = spline(
            [
                bangs[-1],
                (mx - 1.3 * ipd, my - 0.5 * ipd),
                (mx - 1.36 * ipd, my + 0.1 * ipd),
                crown[0],
            ],
            40,
        )
        return Bob(crown, right_side, bangs, left_side)

    def hair(self, sheet: Sheet, rng: np.random.Generator) -> None:
        """An auburn bob: a fill, a darker wash, S-shaped locks and its outline."""
        pen = self.style.line
        bob = self.bob()
        hair = bob.outline
        fill(sheet, hair, (196, 112, 70), rng, opacity=0.9, offset=1.5, wobble=1.0)
        wash(sheet, hair, (150, 80, 60), rng, opacity=0.5, soft=4.0)
        self.locks(sheet, bob, sheet.mask_of([hair]), rng)
        draw_stroke(sheet, bob.crown, pen.scaled(1.1), rng)
        draw_stroke(sheet, bob.hairline, pen.scaled(0.9), rng)

    def locks(self, sheet: Sheet, bob: Bob, clip: np.ndarray, rng: np.random.Generator) -> None:
        """Thirteen S-shaped locks from the crown to points along the hairline."""
        ipd = self.layout.ipd
        mx, my = self.layout.pupil_mid
        crown = np.array([mx + 0.15 * ipd, my - 1.72 * ipd])
        hairline = bob.hairline[::-1]  # viewer's left -> right
        for k in range(13):
            f = (k + 0.5) / 13
            end = point_at(hairline, 0.04 + 0.92 * f)
            d = end - crown
            n = np.array([-d[1], d[0]]) / max(np.hypot(*d), 1e-9)
            t = np.linspace(0.0, 1.0, 50)[:, None]
            lock = (
                crown
                + d * t
                + n * (0.07 * ipd * np.sin(t * math.pi * 2.0 + k)) * np.sin(t * math.pi)
            )
            draw_stroke(sheet, lock, self.style.line.scaled(0.55 + 0.3 * (k % 2)), rng, clip=clip)


STYLE = Style(
    name="wavy",
    split_eyes=True,  # a clear gap between the eyes: winks (issue 21)
    description="loose wobbly sepia brush with watercolour washes",
    seed=23,
    skin=(250, 228, 206),
    paper=0.0,
    line=Pen(
        width=3.6,
        colour=(62, 36, 28),
        wobble=2.1,
        wobble_len=20,
        pressure=0.95,
        pressure_len=14,
        taper=0.3,
        taper_min=0.05,
        overshoot=6.0,
    ),
    painter=WavyPainter,
)
