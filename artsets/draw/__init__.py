"""Draws the bundled art sets: five hand-drawn styles from parametric face geometry.

    python -m inkface.artsets.draw                 # regenerate every set in place
    python -m inkface.artsets.draw --out DIR ink   # write only "ink" into DIR/ink/

A project tool, not part of the wheel: it ships only the art it draws.

Every drawing is made from the *same* parametric face geometry that yields its control
lines (``faces``); the hand-drawn look comes from the stroke model (``strokes``): seeded
wobble, pressure and taper, imperfect closure, misregistered fills, hatched shading, all
rasterised as antialiased polygons at 4x and averaged down. Each style (``ink``,
``wavy``, ``blue``, ``monster``) is a painter over that geometry; ``sketch`` draws its own
character's head (face, hair, nose, ears) with the same eyes and mouth geometry on its
own proportions, in pencil strokes on grained paper, with three heads for line boil. All
randomness comes from seeded generators (no clock, no global state), blurs run in scipy,
PNGs are written with fixed cv2.imencode parameters: regenerating gives byte-identical
files.
"""

from __future__ import annotations

from . import blue, ink, monster, sketch, wavy
from .faces import CANVAS_SIDE, Layout, Painter, Style, build_set, cut_holes

STYLES: dict[str, Style] = {
    style.name: style for style in (ink.STYLE, wavy.STYLE, blue.STYLE, monster.STYLE, sketch.STYLE)
}

__all__ = ["CANVAS_SIDE", "STYLES", "Layout", "Painter", "Style", "build_set", "cut_holes"]
