"""Draws the bundled art sets: four hand-drawn styles from one face geometry.

    python artsets/draw.py                 # regenerate every set in place (artsets/<name>/)
    python artsets/draw.py --out DIR ink   # write only "ink" into DIR/ink/

Every drawing is made from the *same* parametric face geometry that yields its control
lines, so the lines sit exactly on the drawn features, and the training point of each
drawing is its own geometry measured the way the sender measures a face
(``sender/landmarks.py``): distances in units of the inter-pupil distance (IPD).

The hand-drawn look comes from the stroke model, not from the geometry: every stroke is a
polygon around a resampled centre line that wobbles by seeded smooth noise, whose width
follows a seeded "pressure" curve with tapered ends, drawn a little past (or short of)
its closing point; fills are slightly misregistered, shading is hatched. Everything is
rasterised as antialiased polygons at 4x and averaged down. All randomness comes from
seeded generators (no clock, no global state), blurs run in scipy, PNGs are written with
fixed cv2.imencode parameters: regenerating gives byte-identical files.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage

SS = 4  # supersampling factor
SHIFT = 4  # cv2.fillPoly sub-pixel bits
PNG_PARAMS = [
    cv2.IMWRITE_PNG_COMPRESSION,
    9,
    cv2.IMWRITE_PNG_STRATEGY,
    cv2.IMWRITE_PNG_STRATEGY_DEFAULT,
]
HERE = Path(__file__).resolve().parent

Vec = np.ndarray  # (2,) float64
Curve = np.ndarray  # (N, 2) float64, canvas pixels (pixel i covers [i, i+1))


# --------------------------------------------------------------------------- geometry


def lerp(a: Vec, b: Vec, t: float | np.ndarray) -> np.ndarray:
    t = np.asarray(t, dtype=np.float64)
    return a + (b - a) * t[..., None] if t.ndim else a + (b - a) * float(t)


def bump(t: np.ndarray, power: float = 1.0, skew: float = 1.0) -> np.ndarray:
    """0 at both ends, 1 at the apex; ``skew`` > 1 moves the apex toward t = 1."""
    s = np.clip(t, 0.0, 1.0) ** (1.0 / skew)
    return np.sin(np.pi * s) ** power


def arch(
    p0: Vec,
    p1: Vec,
    height: float,
    n: int = 64,
    power: float = 1.0,
    skew: float = 1.0,
    dip: float = 0.0,
    dip_width: float = 0.08,
) -> Curve:
    """A curve from p0 to p1 that bulges ``height`` px to the left of p0->p1 (up for
    a left-to-right chord), optionally with a small dip at its middle (a Cupid's bow)."""
    t = np.linspace(0.0, 1.0, n)
    chord = p1 - p0
    normal = np.array([chord[1], -chord[0]]) / max(np.hypot(*chord), 1e-9)
    h = height * bump(t, power, skew)
    if dip:
        h = h - dip * np.exp(-(((t - 0.5) / dip_width) ** 2)) * bump(t, 0.5)
    return p0 + chord * t[:, None] + normal * h[:, None]


def resample(curve: Curve, step: float) -> Curve:
    seg = np.hypot(*np.diff(curve, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(int(math.ceil(s[-1] / step)) + 1, 2)
    u = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(u, s, curve[:, 0]), np.interp(u, s, curve[:, 1])], axis=1)


def curve_length(curve: Curve) -> float:
    return float(np.hypot(*np.diff(curve, axis=0).T).sum())


def point_at(curve: Curve, fraction: float) -> Vec:
    """The point at ``fraction`` of the curve's arc length."""
    seg = np.hypot(*np.diff(curve, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    u = fraction * s[-1]
    return np.array([np.interp(u, s, curve[:, 0]), np.interp(u, s, curve[:, 1])])


def polyline_lines(curve: Curve, pieces: int) -> list[tuple[Vec, Vec]]:
    """``pieces`` control lines along a curve, at equal arc-length steps, in its direction."""
    pts = [point_at(curve, i / pieces) for i in range(pieces + 1)]
    return [(pts[i], pts[i + 1]) for i in range(pieces)]


def ellipse(
    centre: Vec,
    rx: float,
    ry: float,
    n: int = 96,
    rot: float = 0.0,
    start: float = 0.0,
    sweep: float = 2 * math.pi,
) -> Curve:
    a = start + np.linspace(0.0, sweep, n)
    c, s = math.cos(rot), math.sin(rot)
    x, y = rx * np.cos(a), ry * np.sin(a)
    return np.stack([centre[0] + c * x - s * y, centre[1] + s * x + c * y], axis=1)


def spline(points: Sequence[Sequence[float]], n: int = 120, closed: bool = False) -> Curve:
    """Centripetal-free (uniform) Catmull-Rom through ``points``."""
    p = np.asarray(points, dtype=np.float64)
    if closed:
        p = np.concatenate([p[-1:], p, p[:2]])
    else:
        p = np.concatenate([2 * p[:1] - p[1:2], p, 2 * p[-1:] - p[-2:-1]])
    segs = len(p) - 3
    per = max(n // segs, 4)
    out = []
    for i in range(segs):
        p0, p1, p2, p3 = p[i], p[i + 1], p[i + 2], p[i + 3]
        t = np.linspace(0.0, 1.0, per, endpoint=(i == segs - 1))[:, None]
        out.append(
            0.5
            * (
                (2 * p1)
                + (-p0 + p2) * t
                + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t**2
                + (-p0 + 3 * p1 - 3 * p2 + p3) * t**3
            )
        )
    return np.concatenate(out)


def smooth_noise(rng: np.random.Generator, n: int, corr: float) -> np.ndarray:
    """n samples of zero-mean, unit-ish smooth noise with correlation length ``corr`` samples."""
    corr = max(corr, 1.0)
    pad = int(3 * corr) + 2
    raw = rng.standard_normal(n + 2 * pad)
    out = ndimage.gaussian_filter1d(raw, corr, mode="nearest")[pad : pad + n]
    return out * math.sqrt(2.0 * math.sqrt(math.pi) * corr)


# --------------------------------------------------------------------------- strokes


@dataclass(frozen=True)
class Pen:
    """How one kind of stroke is laid down."""

    width: float  # canvas px at full pressure
    colour: tuple[int, int, int]
    opacity: float = 1.0
    wobble: float = 0.6  # px of sideways wander
    wobble_len: float = 40.0  # px, correlation length of the wander
    pressure: float = 0.35  # 0 = constant width, 1 = strongly varying
    pressure_len: float = 30.0
    taper: float = 0.18  # fraction of the length over which each end tapers
    taper_min: float = 0.12
    passes: int = 1  # sketchy re-strokes
    pass_jitter: float = 0.0  # px between passes
    grain: float = 0.0  # 0..1, pencil grain that eats into the stroke
    overshoot: float = 0.0  # px past the ends (imperfect closure), sign random

    def scaled(self, factor: float) -> Pen:
        return Pen(**{**self.__dict__, "width": self.width * factor})

    def tinted(self, colour: tuple[int, int, int], opacity: float | None = None) -> Pen:
        return Pen(
            **{
                **self.__dict__,
                "colour": colour,
                "opacity": self.opacity if opacity is None else opacity,
            }
        )


class Sheet:
    """A supersampled RGBA drawing surface placed at ``origin`` on the face canvas.

    Textures (paper, pencil grain) are functions of *canvas* position, so a part drawing
    and the head it shows through carry the very same texture at the same place.
    """

    def __init__(
        self,
        size: tuple[int, int],
        origin: tuple[int, int],
        ground: tuple[int, int, int],
        opaque: bool,
        textures: Textures,
    ):
        self.w, self.h = size
        self.ox, self.oy = origin
        self.W, self.H = self.w * SS, self.h * SS
        self.rgb = np.empty((self.H, self.W, 3), np.float32)
        self.rgb[:] = np.asarray(ground, np.float32) / 255.0
        self.alpha = np.full((self.H, self.W), 1.0 if opaque else 0.0, np.float32)
        self.tex = textures
        # where hatch lines go: shared by a set's heads, so that they differ only in how
        # each stroke is drawn (a gentle line boil, not flickering shading)
        self.place_rng: np.random.Generator | None = None

    # coordinates: canvas px -> this sheet's supersampled fillPoly coordinates
    def _fixed(self, pts: np.ndarray) -> np.ndarray:
        local = (pts - (self.ox, self.oy)) * SS - 0.5
        return np.round(local * (1 << SHIFT)).astype(np.int32)

    def coverage(
        self, polys: Sequence[np.ndarray]
    ) -> tuple[np.ndarray, tuple[int, int, int, int]] | None:
        fixed = [self._fixed(p) for p in polys if len(p) >= 3]
        if not fixed:
            return None
        allp = np.concatenate(fixed) >> SHIFT
        x0 = max(int(allp[:, 0].min()) - 2, 0)
        y0 = max(int(allp[:, 1].min()) - 2, 0)
        x1 = min(int(allp[:, 0].max()) + 3, self.W)
        y1 = min(int(allp[:, 1].max()) + 3, self.H)
        if x1 <= x0 or y1 <= y0:
            return None
        mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
        off = np.array([x0 << SHIFT, y0 << SHIFT], np.int32)
        cv2.fillPoly(mask, [f - off for f in fixed], 255, cv2.LINE_AA, SHIFT)
        return mask.astype(np.float32) / 255.0, (x0, y0, x1, y1)

    def paint(
        self,
        cov: tuple[np.ndarray, tuple[int, int, int, int]] | None,
        colour: tuple[int, int, int],
        opacity: float = 1.0,
        grain: float = 0.0,
        clip: np.ndarray | None = None,
        mode: str = "over",
    ) -> None:
        if cov is None:
            return
        mask, (x0, y0, x1, y1) = cov
        a = mask * opacity
        if grain:
            g = self.tex.grain_at(self.ox * SS + x0, self.oy * SS + y0, x1 - x0, y1 - y0)
            a = a * np.clip(1.0 - grain * g, 0.0, 1.0)
        if clip is not None:
            a = a * clip[y0:y1, x0:x1]
        col = np.asarray(colour, np.float32) / 255.0
        rgb = self.rgb[y0:y1, x0:x1]
        if mode == "multiply":
            rgb *= 1.0 - a[..., None] * (1.0 - col)
        else:
            rgb += (col - rgb) * a[..., None]
        al = self.alpha[y0:y1, x0:x1]
        al += (1.0 - al) * a

    def mask_of(self, polys: Sequence[np.ndarray], blur: float = 0.0) -> np.ndarray:
        """Full-sheet coverage of ``polys`` (for clipping fills and hatching)."""
        full = np.zeros((self.H, self.W), np.float32)
        cov = self.coverage(polys)
        if cov is not None:
            m, (x0, y0, x1, y1) = cov
            full[y0:y1, x0:x1] = m
        if blur:
            full = ndimage.gaussian_filter(full, blur * SS)
        return full

    def finish(self) -> np.ndarray:
        """Average down to canvas resolution: (h, w, 4) uint8 RGBA, straight alpha."""
        a = self.alpha.reshape(self.h, SS, self.w, SS).mean(axis=(1, 3), dtype=np.float64)
        premul = (self.rgb * self.alpha[..., None]).reshape(self.h, SS, self.w, SS, 3)
        premul = premul.mean(axis=(1, 3), dtype=np.float64)
        rgb = np.where(a[..., None] > 1e-6, premul / np.maximum(a[..., None], 1e-6), 0.0)
        paper = self.tex.paper_at(self.ox, self.oy, self.w, self.h)
        rgb = rgb * paper[..., None]
        out = np.empty((self.h, self.w, 4), np.uint8)
        out[..., :3] = np.clip(np.floor(rgb * 255.0 + 0.5), 0, 255)
        out[..., 3] = np.clip(np.floor(a * 255.0 + 0.5), 0, 255)
        return out


class Textures:
    """Canvas-wide seeded textures: a faint paper mottle and a pencil grain."""

    def __init__(self, seed: int, canvas: tuple[int, int], paper: float, grain_scale: float):
        rng = np.random.default_rng(seed)
        w, h = canvas
        mottle = ndimage.gaussian_filter(rng.standard_normal((h, w)), 6.0)
        mottle /= max(float(np.abs(mottle).max()), 1e-9)
        # quantised in 1/255 steps so that flat areas stay cheap to store
        self.paper = (1.0 - paper * (0.5 + 0.5 * mottle)).astype(np.float64)
        raw = rng.random((h * SS, w * SS)).astype(np.float32)
        streak = ndimage.gaussian_filter(raw, (grain_scale * 0.4, grain_scale * 1.2))
        streak = (streak - streak.mean()) / max(float(streak.std()), 1e-9)
        self.grain = np.clip(0.5 + 0.35 * streak, 0.0, 1.0).astype(np.float32)
        self.canvas = canvas

    def paper_at(self, x: int, y: int, w: int, h: int) -> np.ndarray:
        return self.paper[y : y + h, x : x + w]

    def grain_at(self, x: int, y: int, w: int, h: int) -> np.ndarray:
        return self.grain[y : y + h, x : x + w]


def stroke_polygon(centre: Curve, pen: Pen, rng: np.random.Generator) -> np.ndarray | None:
    pts = resample(centre, 0.75)
    n = len(pts)
    if n < 2:
        return None
    length = curve_length(pts)
    if pen.overshoot:
        # run a little past (or stop a little short of) each end: imperfect closure
        for end in (0, 1):
            amount = (
                pen.overshoot * (0.4 + 0.9 * rng.random()) * (1 if rng.random() < 0.7 else -0.6)
            )
            n = len(pts)
            d = pts[0] - pts[min(3, n - 1)] if end == 0 else pts[-1] - pts[max(n - 4, 0)]
            d = d / max(np.hypot(*d), 1e-9)
            if amount > 0:
                extra = (pts[0] if end == 0 else pts[-1]) + d * np.linspace(0, amount, 6)[1:, None]
                pts = (
                    np.concatenate([extra[::-1], pts]) if end == 0 else np.concatenate([pts, extra])
                )
            else:
                cut = min(int(-amount / 0.75), len(pts) // 3)
                if cut:
                    pts = pts[cut:] if end == 0 else pts[:-cut]
        n = len(pts)
        length = curve_length(pts)
    step = length / max(n - 1, 1)
    tangent = np.gradient(pts, axis=0)
    tangent /= np.maximum(np.hypot(*tangent.T), 1e-9)[:, None]
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    wander = smooth_noise(rng, n, pen.wobble_len / step) * pen.wobble
    pts = pts + normal * wander[:, None]
    t = np.linspace(0.0, 1.0, n)
    pressure = 1.0 + pen.pressure * 0.5 * np.tanh(smooth_noise(rng, n, pen.pressure_len / step))
    taper_len = max(pen.taper, 1e-3)
    ends = np.minimum(t, 1.0 - t) / taper_len
    taper = pen.taper_min + (1.0 - pen.taper_min) * np.clip(ends, 0.0, 1.0) ** 0.7
    half = 0.5 * pen.width * pressure * taper
    left = pts + normal * half[:, None]
    right = pts - normal * half[:, None]
    return np.concatenate([left, right[::-1]])


def draw_stroke(
    sheet: Sheet, centre: Curve, pen: Pen, rng: np.random.Generator, clip: np.ndarray | None = None
) -> None:
    for k in range(pen.passes):
        c = centre
        if k and pen.pass_jitter:
            shift = rng.normal(0.0, pen.pass_jitter, 2)
            c = centre + shift + smooth_noise(rng, 1, 1)[0] * 0.0
        poly = stroke_polygon(c, pen, rng)
        if poly is None:
            continue
        op = pen.opacity if k == 0 else pen.opacity * 0.55
        sheet.paint(sheet.coverage([poly]), pen.colour, op, pen.grain, clip)


def fill(
    sheet: Sheet,
    outline: Curve,
    colour: tuple[int, int, int],
    rng: np.random.Generator,
    opacity: float = 1.0,
    offset: float = 0.0,
    wobble: float = 0.0,
    grain: float = 0.0,
    clip: np.ndarray | None = None,
    mode: str = "over",
) -> None:
    """Flat fill of a closed outline, misregistered by up to ``offset`` px like a hand fill."""
    pts = resample(outline, 1.0)
    if wobble:
        c = pts.mean(axis=0)
        r = pts - c
        rad = np.maximum(np.hypot(*r.T), 1e-9)
        pts = c + r * (1.0 + wobble * smooth_noise(rng, len(pts), 20.0)[:, None] / rad[:, None])
    if offset:
        pts = pts + rng.normal(0.0, offset, 2)
    sheet.paint(sheet.coverage([pts]), colour, opacity, grain, clip, mode)


def hatch(
    sheet: Sheet,
    region: np.ndarray,
    bbox: tuple[float, float, float, float],
    angle: float,
    spacing: float,
    pen: Pen,
    rng: np.random.Generator,
    jitter: float = 0.25,
) -> None:
    """Parallel strokes across ``bbox`` (canvas px), clipped by the full-sheet mask ``region``."""
    x0, y0, x1, y1 = bbox
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    r = math.hypot(x1 - x0, y1 - y0) / 2 + 4
    d = np.array([math.cos(angle), math.sin(angle)])
    nrm = np.array([-d[1], d[0]])
    # sample the region along each hatch line and stroke only the runs that fall inside it
    # (each run tapers like a real hatch stroke); all runs are painted in one go
    step = 1.0
    polys = []
    k = -r
    while k <= r:
        off = k + (sheet.place_rng or rng).normal(0.0, jitter * spacing)
        a = np.array([cx, cy]) + nrm * off - d * r
        t = np.arange(0.0, 2 * r, step)
        pts = a + d * t[:, None]
        ix = np.clip(((pts[:, 0] - sheet.ox) * SS).astype(int), 0, sheet.W - 1)
        iy = np.clip(((pts[:, 1] - sheet.oy) * SS).astype(int), 0, sheet.H - 1)
        inside_sheet = (
            ((pts[:, 0] - sheet.ox) >= 0)
            & ((pts[:, 0] - sheet.ox) < sheet.w)
            & ((pts[:, 1] - sheet.oy) >= 0)
            & ((pts[:, 1] - sheet.oy) < sheet.h)
        )
        on = (region[iy, ix] > 0.05) & inside_sheet
        edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(np.int8), [0]])))
        for s0, s1 in zip(edges[::2], edges[1::2], strict=True):
            s0, s1 = max(s0 - 2, 0), min(s1 + 2, len(pts))
            if s1 - s0 < 3:
                continue
            poly = stroke_polygon(pts[s0:s1], pen, rng)
            if poly is not None:
                polys.append(poly)
        k += spacing
    if polys:
        sheet.paint(sheet.coverage(polys), pen.colour, pen.opacity, pen.grain, region)


# --------------------------------------------------------------------------- face model


@dataclass(frozen=True)
class Layout:
    canvas: tuple[int, int] = (512, 512)
    ipd: float = 124.0
    pupil_mid: tuple[float, float] = (256.0, 222.0)
    mouth_centre: tuple[float, float] = (256.0, 350.0)
    # x, y, w, h of the regions; left empty, they are fitted around the features
    eyes: tuple[int, int, int, int] = (0, 0, 0, 0)
    mouth: tuple[int, int, int, int] = (0, 0, 0, 0)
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

    def lines(self) -> list[tuple[Vec, Vec]]:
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

    def lines(self) -> list[tuple[Vec, Vec]]:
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


# --------------------------------------------------------------------------- styles


@dataclass(frozen=True)
class Style:
    name: str
    description: str
    seed: int
    skin: tuple[int, int, int]
    line: Pen
    paper: float = 0.0  # strength of the paper mottle (multiplies every pixel)
    grain_scale: float = 1.5
    layout: Layout = field(default_factory=Layout)
    painter: str = "ink"


def rng_for(style: Style, *names: str) -> np.random.Generator:
    digest = hashlib.sha256("/".join((style.name, str(style.seed), *names)).encode()).digest()
    return np.random.default_rng(int.from_bytes(digest[:8], "little"))


# --------------------------------------------------------------------------- painters
# Each painter draws eyes, mouth and head for one style from the shared geometry.


@dataclass
class Painter:
    style: Style
    textures: Textures

    # palette defaults (RGB)
    eye_white: tuple[int, int, int] = (255, 255, 255)
    iris: tuple[int, int, int] = (60, 60, 60)
    pupil: tuple[int, int, int] = (10, 10, 10)
    lip: tuple[int, int, int] | None = None
    mouth_in: tuple[int, int, int] = (40, 20, 20)
    teeth: tuple[int, int, int] = (255, 255, 255)
    tongue: tuple[int, int, int] = (215, 95, 100)
    blush: tuple[int, int, int] | None = None
    pad_eyes: float = 6.0
    pad_mouth: float = 8.0

    def __post_init__(self) -> None:
        self.layout = fit_regions(self.style.layout, self.pad_eyes, self.pad_mouth)

    def sheet(self, region: tuple[int, int, int, int] | None) -> Sheet:
        if region is None:
            return Sheet(self.layout.canvas, (0, 0), self.style.skin, False, self.textures)
        x, y, w, h = region
        return Sheet((w, h), (x, y), self.style.skin, True, self.textures)

    # ---- eyes
    def draw_eyes(self, expr: EyeExpr) -> tuple[np.ndarray, list[tuple[Vec, Vec]]]:
        sheet = self.sheet(self.layout.eyes)
        rng = rng_for(self.style, "eyes", expr.name)
        lines: list[tuple[Vec, Vec]] = []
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
        draw_stroke(
            sheet,
            g.brow,
            Pen(**{**pen.__dict__, "width": pen.width * 2.4, "taper": 0.45, "taper_min": 0.2}),
            rng,
        )

    # ---- mouth
    def draw_mouth(self, expr: MouthExpr) -> tuple[np.ndarray, list[tuple[Vec, Vec]]]:
        sheet = self.sheet(self.layout.mouth)
        rng = rng_for(self.style, "mouth", expr.name)
        g = mouth_geometry(self.layout, expr)
        self.mouth(sheet, g, expr, rng)
        return sheet.finish(), g.lines()

    def mouth(self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator) -> None:
        pen = self.style.line
        if self.lip is not None:
            fill(sheet, g.lips_outline(), self.lip, rng, opacity=0.85, offset=0.8)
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
            band = max(min(g.gap * 0.3, 0.09 * ipd), 3.0)
            top = g.inner_upper[4:-4]
            teeth = np.concatenate([top - (0, 3), (top + (0, band))[::-1]])
            fill(sheet, teeth, self.teeth, rng, clip=clip)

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

    # shared head parts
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


# --------------------------------------------------------------------------- output


def encode_png(rgba: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGRA), PNG_PARAMS)
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def fmt(v: float, digits: int = 2) -> str:
    s = f"{v:.{digits}f}"
    return "0." + "0" * digits if s in ("-0." + "0" * digits,) else s


def lines_toml(lines: list[tuple[Vec, Vec]], region: tuple[int, int, int, int]) -> str:
    # the drawing's own pixels: origin at the top-left corner, pixel (c, r) spans
    # [c, c + 1) x [r, r + 1) (receiver/artset.py's convention, and this file's)
    rows = []
    origin = np.array(region[:2], np.float64)
    for p, q in lines:
        p, q = p - origin, q - origin
        rows.append(f"  [[{fmt(p[0])}, {fmt(p[1])}], [{fmt(q[0])}, {fmt(q[1])}]],")
    return "[\n" + "\n".join(rows) + "\n]"


def build_set(style: Style, out: Path) -> list[Path]:
    """Draw every picture of ``style`` into ``out`` and write its manifest; returns the files."""
    out.mkdir(parents=True, exist_ok=True)
    textures = Textures(
        int.from_bytes(hashlib.sha256(style.name.encode()).digest()[:4], "little"),
        style.layout.canvas,
        style.paper,
        style.grain_scale,
    )
    painter = PAINTERS[style.painter](style, textures)
    lay = painter.layout
    painter.check_layout()
    written: list[Path] = []

    def save(name: str, rgba: np.ndarray) -> None:
        path = out / name
        path.write_bytes(encode_png(rgba))
        written.append(path)

    toml = [
        "# Drawn by artsets/draw.py (do not edit by hand: run `python artsets/draw.py`).",
        "format = 1",
        "",
        "[meta]",
        f'name = "{style.name}"',
        f'style = "{style.description}"',
        'author = "inkface project (artsets/draw.py)"',
        'licence = "CC0-1.0"',
        f"canvas = [{lay.canvas[0]}, {lay.canvas[1]}]",
        "",
        "[layout]",
        f"pupil_midpoint = [{fmt(lay.pupil_mid[0], 1)}, {fmt(lay.pupil_mid[1], 1)}]",
        "neutral_pupil = [0.5, 0.45]",
        f"eyes = [{', '.join(str(v) for v in lay.eyes)}]",
        f"mouth = [{', '.join(str(v) for v in lay.mouth)}]",
    ]
    for i in range(2):
        name = f"head_{'ab'[i]}"
        save(f"{name}.png", painter.draw_head(i))
        toml += ["", "[[heads]]", f'name = "{name}"', f'image = "{name}.png"']
    for expr in EYES:
        img, lines = painter.draw_eyes(expr)
        save(f"eyes_{expr.name}.png", img)
        toml += [
            "",
            "[[eyes]]",
            f'name = "{expr.name}"',
            f'image = "eyes_{expr.name}.png"',
            f"training = [{', '.join(fmt(v, 3) for v in training_of_eyes(expr))}]",
            f"lines = {lines_toml(lines, lay.eyes)}",
        ]
    for expr in MOUTHS:
        img, lines = painter.draw_mouth(expr)
        save(f"mouth_{expr.name}.png", img)
        toml += [
            "",
            "[[mouths]]",
            f'name = "{expr.name}"',
            f'image = "mouth_{expr.name}.png"',
            f"training = [{', '.join(fmt(v, 3) for v in training_of_mouth(expr))}]",
            f"lines = {lines_toml(lines, lay.mouth)}",
        ]
    manifest = out / "artset.toml"
    manifest.write_text("\n".join(toml) + "\n", encoding="utf-8")
    written.append(manifest)
    return written


def fit_regions(layout: Layout, pad_eyes: float, pad_mouth: float) -> Layout:
    """The layout with its eye and mouth regions fitted around every drawing's features
    (plus ``pad`` px for stroke widths and ornaments, plus the feather ramp)."""

    def rect(curves: list[Curve], pad: float) -> tuple[int, int, int, int]:
        pts = np.concatenate(curves)
        m = pad + layout.feather
        x0, y0 = np.floor(pts.min(axis=0) - m).astype(int)
        x1, y1 = np.ceil(pts.max(axis=0) + m).astype(int)
        # even sizes, symmetric about the face's vertical axis
        cx = layout.pupil_mid[0]
        half = int(math.ceil(max(cx - x0, x1 - cx)))
        return (int(cx) - half, int(y0), 2 * half, int(y1 - y0))

    eye_curves: list[Curve] = []
    for expr in EYES:
        for side in (-1, 1):
            g = eye_geometry(layout, expr, side)
            eye_curves += [g.upper, g.lower, g.brow, ellipse(g.pupil, g.iris_r, g.iris_r)]
    mouth_curves: list[Curve] = []
    for mexpr in MOUTHS:
        g2 = mouth_geometry(layout, mexpr)
        mouth_curves += [g2.outer_upper, g2.outer_lower]
    return Layout(
        **{
            **layout.__dict__,
            "eyes": rect(eye_curves, pad_eyes),
            "mouth": rect(mouth_curves, pad_mouth),
        }
    )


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
    return np.clip(sheet.mask_of(polys, blur=grow / 2.0) * 1.5, 0.0, 1.0)


# --------------------------------------------------------------------------- "ink"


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

    def mouth_inside(
        self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator
    ) -> None:
        super().mouth_inside(sheet, g, expr, rng)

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

    def head(self, sheet: Sheet, rng: np.random.Generator) -> None:
        lay = self.layout
        ipd = lay.ipd
        mx, my = lay.pupil_mid
        pen = self.style.line
        face = self.face_outline()
        ears = [self.ear(-1), self.ear(1)]
        neck = np.array(
            [
                (mx - 0.55 * ipd, my + 1.5 * ipd),
                (mx - 0.62 * ipd, 512 + 4),
                (mx + 0.62 * ipd, 512 + 4),
                (mx + 0.55 * ipd, my + 1.5 * ipd),
            ]
        )
        fill(sheet, neck, self.style.skin, rng)
        # shadow on the neck under the jaw
        face_m = sheet.mask_of([face])
        jaw_shadow = sheet.mask_of([face + (0.0, 0.3 * ipd)]) * (1.0 - face_m)
        neck_m = sheet.mask_of([neck]) * jaw_shadow
        hatch(
            sheet,
            neck_m,
            (mx - ipd, my + 1.5 * ipd, mx + ipd, 512),
            0.75,
            4.0,
            pen.scaled(0.45),
            rng,
        )
        for side in (-1, 1):
            draw_stroke(
                sheet,
                spline(
                    [
                        (mx + side * 0.55 * ipd, my + 1.6 * ipd),
                        (mx + side * 0.58 * ipd, my + 2.1 * ipd),
                        (mx + side * 0.64 * ipd, 512 + 3),
                    ],
                    30,
                ),
                pen,
                rng,
            )
        for e in ears:
            fill(sheet, np.concatenate([e, e[:1]]), self.style.skin, rng)
        fill(sheet, face, self.style.skin, rng)
        avoid = 1.0 - region_mask(sheet, lay, 10)
        # cheek shading: hatch a crescent along the viewer's right jaw
        cres = self.lit_side(sheet)
        crescent = face_m * (1.0 - cres) * avoid
        hatch(
            sheet,
            crescent,
            (mx, my - 0.5 * ipd, mx + 1.5 * ipd, my + 2.3 * ipd),
            0.95,
            4.2,
            pen.scaled(0.4),
            rng,
        )
        # ears
        for side, e in zip((-1, 1), ears, strict=True):
            draw_stroke(sheet, e, pen, rng)
            x = mx + side * 1.42 * ipd
            draw_stroke(
                sheet,
                spline(
                    [
                        (x, my + 0.02 * ipd),
                        (x + side * 0.1 * ipd, my + 0.1 * ipd),
                        (x + side * 0.08 * ipd, my + 0.3 * ipd),
                    ],
                    20,
                ),
                pen.scaled(0.6),
                rng,
            )
        draw_stroke(sheet, face, pen.scaled(1.15), rng)
        # nose
        draw_stroke(sheet, self.nose(), pen, rng)
        nostril = ellipse((mx + 0.06 * ipd, my + 0.6 * ipd), 0.03 * ipd, 0.014 * ipd)
        fill(sheet, nostril, (20, 20, 20), rng, opacity=0.8)
        # hair: a cap of hatched strands with a swoosh of bangs
        hair = spline(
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
        hair_m = sheet.mask_of([hair]) * avoid
        fill(sheet, hair, self.style.skin, rng)
        hatch(
            sheet,
            hair_m,
            (mx - 1.6 * ipd, my - 1.9 * ipd, mx + 1.6 * ipd, my),
            1.15,
            3.0,
            pen.scaled(0.5),
            rng,
        )
        hatch(
            sheet,
            hair_m
            * sheet.mask_of([ellipse((mx - 0.3 * ipd, my - 1.0 * ipd), 1.1 * ipd, 0.55 * ipd)]),
            (mx - 1.6 * ipd, my - 1.9 * ipd, mx + 1.6 * ipd, my),
            -0.6,
            3.5,
            pen.scaled(0.45),
            rng,
        )
        draw_stroke(sheet, hair, pen.scaled(1.1), rng)
        for k in range(7):
            a = -0.9 + 0.28 * k
            p0 = np.array([mx + math.sin(a) * 0.6 * ipd, my - 1.55 * ipd + abs(a) * 0.3 * ipd])
            p1 = p0 + (0.35 * ipd, 0.35 * ipd + 0.1 * ipd * math.cos(a * 2))
            draw_stroke(
                sheet,
                spline([p0, (p0 + p1) / 2 + (0.1 * ipd, -0.05 * ipd), p1], 24),
                pen.scaled(0.55),
                rng,
            )


def wash(
    sheet: Sheet,
    outline: Curve,
    colour: tuple[int, int, int],
    rng: np.random.Generator,
    opacity: float = 0.6,
    soft: float = 2.0,
    edge: float = 0.35,
    wobble: float = 2.0,
    offset: float = 1.5,
    clip: np.ndarray | None = None,
) -> None:
    """A watercolour-like wash: a soft, misregistered tint whose edge pools darker."""
    pts = resample(outline, 1.0)
    c = pts.mean(axis=0)
    r = pts - c
    rad = np.maximum(np.hypot(*r.T), 1e-9)
    pts = c + r * (1.0 + wobble * smooth_noise(rng, len(pts), 25.0)[:, None] / rad[:, None])
    pts = pts + rng.normal(0.0, offset, 2)
    m = sheet.mask_of([pts])
    body = ndimage.gaussian_filter(m, soft * SS)
    rim = np.clip(m - ndimage.gaussian_filter(m, 2.5 * SS), 0.0, 1.0)
    a = np.clip(body * (1.0 - edge) + rim * edge * 2.0, 0.0, 1.0) * opacity
    if clip is not None:
        a = a * clip
    col = np.asarray(colour, np.float32) / 255.0
    sheet.rgb *= 1.0 - a[..., None] * (1.0 - col)
    sheet.alpha += (1.0 - sheet.alpha) * a * 0.0  # a wash never changes coverage


# --------------------------------------------------------------------------- "wavy"


class WavyPainter(Painter):
    """A loose, wobbly brush in sepia ink with watercolour washes."""

    def __init__(self, style: Style, textures: Textures):
        super().__init__(
            style,
            textures,
            eye_white=(255, 252, 246),
            iris=(86, 120, 70),
            pupil=(30, 20, 16),
            lip=None,
            mouth_in=(92, 30, 34),
            teeth=(255, 252, 244),
            tongue=(222, 110, 112),
            pad_eyes=8.0,
            pad_mouth=9.0,
        )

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

    def head(self, sheet: Sheet, rng: np.random.Generator) -> None:
        lay = self.layout
        ipd = lay.ipd
        mx, my = lay.pupil_mid
        pen = self.style.line
        face = self.face_outline()
        neck = np.array(
            [
                (mx - 0.52 * ipd, my + 1.5 * ipd),
                (mx - 0.7 * ipd, 512 + 4),
                (mx + 0.7 * ipd, 512 + 4),
                (mx + 0.52 * ipd, my + 1.5 * ipd),
            ]
        )
        fill(sheet, neck, self.style.skin, rng)
        face_m = sheet.mask_of([face])
        neck_m = sheet.mask_of([neck]) * (1.0 - face_m)
        wash(
            sheet,
            face + (0.0, 0.28 * ipd),
            (200, 150, 130),
            rng,
            opacity=0.6,
            soft=3.0,
            wobble=2.0,
            clip=neck_m,
        )
        for side in (-1, 1):
            draw_stroke(
                sheet,
                spline(
                    [
                        (mx + side * 0.52 * ipd, my + 1.6 * ipd),
                        (mx + side * 0.58 * ipd, my + 2.1 * ipd),
                        (mx + side * 0.72 * ipd, 512 + 3),
                    ],
                    30,
                ),
                pen,
                rng,
            )
        ears = [self.ear(-1), self.ear(1)]
        for e in ears:
            fill(sheet, np.concatenate([e, e[:1]]), self.style.skin, rng)
            wash(sheet, np.concatenate([e, e[:1]]), (236, 160, 140), rng, opacity=0.45, soft=2.0)
        fill(sheet, face, self.style.skin, rng)
        avoid = 1.0 - region_mask(sheet, lay, 10)
        # cheeks and a shadow down the viewer's right side of the face, kept off the regions
        for side in (-1, 1):
            wash(
                sheet,
                ellipse((mx + side * 1.02 * ipd, my + 0.8 * ipd), 0.19 * ipd, 0.14 * ipd),
                (240, 140, 130),
                rng,
                opacity=0.45,
                soft=5.0,
                wobble=3.0,
                clip=avoid,
            )
        cres = self.lit_side(sheet)
        wash(
            sheet,
            face,
            (214, 170, 150),
            rng,
            opacity=0.5,
            soft=3.0,
            wobble=0.0,
            offset=0.0,
            clip=(1.0 - cres) * avoid,
        )
        for side, e in zip((-1, 1), ears, strict=True):
            draw_stroke(sheet, e, pen, rng)
            x = mx + side * 1.42 * ipd
            draw_stroke(
                sheet,
                spline(
                    [
                        (x, my + 0.02 * ipd),
                        (x + side * 0.1 * ipd, my + 0.12 * ipd),
                        (x + side * 0.06 * ipd, my + 0.32 * ipd),
                    ],
                    20,
                ),
                pen.scaled(0.5),
                rng,
            )
        draw_stroke(sheet, face[:130], pen.scaled(1.1), rng)
        draw_stroke(sheet, face[120:], pen.scaled(1.1), rng)
        draw_stroke(sheet, self.nose(), pen.scaled(0.9), rng)
        wash(
            sheet,
            ellipse((mx + 0.04 * ipd, my + 0.5 * ipd), 0.07 * ipd, 0.12 * ipd),
            (220, 150, 130),
            rng,
            opacity=0.35,
            soft=2.0,
        )
        # hair: a wavy auburn bob: scalloped outline, scalloped bangs, S-shaped locks
        c = np.array([mx, my - 0.2 * ipd])
        theta = np.linspace(math.radians(196), math.radians(-16), 260)
        scallop = 1.0 + 0.035 * np.sin(theta * 11.0)
        outer = (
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
                outer[-1],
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
                outer[0],
            ],
            40,
        )
        hair = np.concatenate([outer, right_side, bangs, left_side])
        fill(sheet, hair, (196, 112, 70), rng, opacity=0.9, offset=1.5, wobble=1.0)
        wash(sheet, hair, (150, 80, 60), rng, opacity=0.5, soft=4.0)
        hm = sheet.mask_of([hair])
        crown = np.array([mx + 0.15 * ipd, my - 1.72 * ipd])
        for k in range(13):
            f = (k + 0.5) / 13
            end = point_at(
                np.concatenate([left_side[::-1], bangs[::-1], right_side[::-1]]), 0.04 + 0.92 * f
            )
            d = end - crown
            n = np.array([-d[1], d[0]]) / max(np.hypot(*d), 1e-9)
            t = np.linspace(0.0, 1.0, 50)[:, None]
            lock = (
                crown
                + d * t
                + n * (0.07 * ipd * np.sin(t * math.pi * 2.0 + k)) * np.sin(t * math.pi)
            )
            draw_stroke(sheet, lock, pen.scaled(0.55 + 0.3 * (k % 2)), rng, clip=hm)
        draw_stroke(sheet, outer, pen.scaled(1.1), rng)
        draw_stroke(sheet, np.concatenate([right_side, bangs, left_side]), pen.scaled(0.9), rng)


# --------------------------------------------------------------------------- "blue"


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
        # short feathery strokes along the brow
        pen = self.style.line
        hair = Pen(**{**pen.__dict__, "width": 1.3, "passes": 1, "taper": 0.45, "overshoot": 0.0})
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
            band = max(min(g.gap * 0.3, 0.09 * ipd), 3.0)
            top = g.inner_upper[4:-4]
            teeth = np.concatenate([top - (0, 3), (top + (0, band))[::-1]])
            fill(sheet, teeth, self.teeth, rng, clip=clip)
            draw_stroke(sheet, top + (0, band), self.style.line.scaled(0.5), rng, clip=clip)

    def head(self, sheet: Sheet, rng: np.random.Generator) -> None:
        lay = self.layout
        ipd = lay.ipd
        mx, my = lay.pupil_mid
        pen = self.style.line
        face = self.face_outline()
        neck = np.array(
            [
                (mx - 0.5 * ipd, my + 1.5 * ipd),
                (mx - 0.62 * ipd, 512 + 4),
                (mx + 0.62 * ipd, 512 + 4),
                (mx + 0.5 * ipd, my + 1.5 * ipd),
            ]
        )
        fill(sheet, neck, self.style.skin, rng)
        face_m = sheet.mask_of([face])
        neck_m = sheet.mask_of([neck]) * (1.0 - face_m)
        self.shade(
            sheet,
            neck_m * sheet.mask_of([face + (0, 0.35 * ipd)]),
            (mx - ipd, my + 1.4 * ipd, mx + ipd, 512),
            rng,
            angle=0.7,
            spacing=3.0,
            cross=True,
            opacity=0.45,
        )
        for side in (-1, 1):
            draw_stroke(
                sheet,
                spline(
                    [
                        (mx + side * 0.5 * ipd, my + 1.62 * ipd),
                        (mx + side * 0.55 * ipd, my + 2.1 * ipd),
                        (mx + side * 0.64 * ipd, 512 + 3),
                    ],
                    30,
                ),
                pen,
                rng,
            )
        ears = [self.ear(-1), self.ear(1)]
        for e in ears:
            fill(sheet, np.concatenate([e, e[:1]]), self.style.skin, rng)
        fill(sheet, face, self.style.skin, rng)
        avoid = 1.0 - region_mask(sheet, lay, 10)
        cres = self.lit_side(sheet, blur=4.0)
        self.shade(
            sheet,
            face_m * (1.0 - cres) * avoid,
            (mx - 1.5 * ipd, my - 1.5 * ipd, mx + 1.5 * ipd, my + 2.2 * ipd),
            rng,
            angle=1.0,
            spacing=3.2,
            opacity=0.4,
        )
        for side, e in zip((-1, 1), ears, strict=True):
            draw_stroke(sheet, e, pen, rng)
            x = mx + side * 1.42 * ipd
            draw_stroke(
                sheet,
                spline(
                    [
                        (x, my + 0.02 * ipd),
                        (x + side * 0.1 * ipd, my + 0.1 * ipd),
                        (x + side * 0.08 * ipd, my + 0.3 * ipd),
                    ],
                    20,
                ),
                pen.scaled(0.6),
                rng,
            )
        draw_stroke(sheet, face, pen.scaled(1.1), rng)
        nose = self.nose()
        draw_stroke(sheet, nose, pen, rng)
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
        # hair: long sketchy strands combed from a side parting down to the hairline
        pts = [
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
        hairline = spline(pts[6:] + pts[:1], 200)  # right -> left, along the forehead
        strand = Pen(
            **{
                **pen.__dict__,
                "width": 1.1,
                "passes": 1,
                "taper": 0.4,
                "overshoot": 0.0,
                "opacity": 0.75,
            }
        )
        parting = np.array([mx + 0.45 * ipd, my - 1.66 * ipd])
        for k in range(46):
            u = (k + rng.random() * 0.6) / 46
            end = point_at(hairline, 1.0 - u)
            start = parting + rng.normal(0.0, 2.5, 2) + ((u - 0.7) * 0.25 * ipd, 0.0)
            side = -1.0 if end[0] < parting[0] else 1.0
            mid = (start + end) / 2 + (
                side * 0.3 * ipd * (1 - abs(end[0] - mx) / (1.5 * ipd)),
                -0.28 * ipd,
            )
            draw_stroke(sheet, spline([start, mid, end], 60), strand, rng, clip=hm)
        draw_stroke(sheet, hair, pen, rng)


# --------------------------------------------------------------------------- "monster"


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
        pen = self.style.line
        ipd = self.layout.ipd
        top = g.brow + (0, -0.035 * ipd)
        bot = g.brow + (0, 0.035 * ipd)
        # jagged, bushy brow
        t = np.linspace(0, 1, len(top))
        zig = (np.sin(t * 22) * 0.018 * ipd)[:, None] * (0, 1)
        shape = np.concatenate([top + zig, bot[::-1]])
        fill(sheet, shape, (40, 56, 30), rng, wobble=0.6)
        draw_stroke(sheet, g.brow, pen.scaled(0.7), rng)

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
        ipd = self.layout.ipd
        pen = self.style.line.scaled(0.55)
        size = 0.17 * ipd
        for f in (0.3, 0.7):
            # upper fangs hang from the upper inner contour; lower tusks rise from the lower one
            for curve, down in ((g.inner_upper, True), (g.inner_lower, False)):
                if not open_ and down:
                    continue
                p = point_at(curve, f if down else 1 - f + (0.06 if f < 0.5 else -0.06))
                q = point_at(curve, min(f + 0.04, 1.0))
                d = q - p
                d /= max(np.hypot(*d), 1e-9)
                tip = p + (0, size if down else -size * (0.9 if open_ else 1.25))
                tooth = np.stack(
                    [
                        p - d * 0.045 * ipd,
                        tip,
                        p + d * 0.045 * ipd,
                        p + d * 0.045 * ipd + (0, -4 if down else 4),
                        p - d * 0.045 * ipd + (0, -4 if down else 4),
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
                body = np.concatenate([outline, tooth[3:]])
                fill(sheet, body, self.teeth, rng)
                draw_stroke(sheet, outline, pen, rng)

    def lip_marks(
        self, sheet: Sheet, g: MouthGeom, expr: MouthExpr, rng: np.random.Generator
    ) -> None:
        pen = self.style.line
        lo = g.outer_lower
        n = len(lo)
        draw_stroke(sheet, lo[int(n * 0.25) : int(n * 0.75)], pen.scaled(0.6), rng)
        self.corners(sheet, g, expr, rng)

    def head(self, sheet: Sheet, rng: np.random.Generator) -> None:
        lay = self.layout
        ipd = lay.ipd
        mx, my = lay.pupil_mid
        pen = self.style.line
        skin = self.style.skin
        dark = (86, 140, 64)
        face = self.face_outline()
        neck = np.array(
            [
                (mx - 0.8 * ipd, my + 1.5 * ipd),
                (mx - 1.0 * ipd, 512 + 4),
                (mx + 1.0 * ipd, 512 + 4),
                (mx + 0.8 * ipd, my + 1.5 * ipd),
            ]
        )
        fill(sheet, neck, skin, rng)
        fill(sheet, neck, dark, rng, opacity=0.6)
        for side in (-1, 1):
            draw_stroke(
                sheet,
                spline(
                    [
                        (mx + side * 0.8 * ipd, my + 1.7 * ipd),
                        (mx + side * 0.85 * ipd, my + 2.1 * ipd),
                        (mx + side * 1.0 * ipd, 512 + 3),
                    ],
                    30,
                ),
                pen,
                rng,
            )
        # horns behind the head
        for side in (-1, 1):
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
        ears = [self.ear(-1), self.ear(1)]
        for e in ears:
            closed = np.concatenate([e, e[:1]])
            fill(sheet, closed, skin, rng)
            fill(sheet, closed * 0.6 + closed.mean(axis=0) * 0.4, dark, rng, opacity=0.7)
        fill(sheet, face, skin, rng)
        avoid = 1.0 - region_mask(sheet, lay, 10)
        face_m = sheet.mask_of([face])
        # marker shading: a darker green band along the viewer's right side and the jaw
        cres = self.lit_side(sheet, blur=0.8)
        shade_m = face_m * (1.0 - cres) * avoid
        sheet.paint((shade_m, (0, 0, sheet.W, sheet.H)), dark, 0.75)
        # warts and spots (off the regions)
        spots = [
            (-1.05, -0.55, 0.07),
            (-0.7, -0.95, 0.045),
            (1.0, 1.15, 0.06),
            (1.12, 0.75, 0.04),
            (-1.05, 1.2, 0.05),
            (0.35, -1.0, 0.04),
            (-0.25, -1.12, 0.03),
        ]
        for x, y, r in spots:
            c = np.array([mx + x * ipd, my + y * ipd])
            spot = ellipse(c, r * ipd, r * ipd * 0.85)
            fill(sheet, spot, dark, rng, clip=avoid, wobble=0.5)
            draw_stroke(sheet, spot[5:70], pen.scaled(0.35), rng, clip=avoid)
        # a stitched scar across the forehead
        scar = spline(
            [
                (mx - 0.9 * ipd, my - 0.72 * ipd),
                (mx - 0.5 * ipd, my - 0.8 * ipd),
                (mx - 0.1 * ipd, my - 0.78 * ipd),
            ],
            40,
        )
        draw_stroke(sheet, scar, pen.scaled(0.6), rng, clip=avoid)
        for f in (0.15, 0.4, 0.65, 0.9):
            p = point_at(scar, f)
            draw_stroke(
                sheet,
                np.stack([p + (-2, -0.06 * ipd), p + (2, 0.06 * ipd)]),
                pen.scaled(0.45),
                rng,
                clip=avoid,
            )
        for e in ears:
            draw_stroke(sheet, e, pen, rng)
        draw_stroke(sheet, face, pen.scaled(1.15), rng)
        # a broad, snouty nose with two nostrils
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
        fill(sheet, np.concatenate([snout, [n0 + (0, 0.16 * ipd)]]), dark, rng, opacity=0.6)
        draw_stroke(sheet, snout, pen.scaled(0.8), rng)
        for side in (-1, 1):
            fill(
                sheet,
                ellipse(
                    n0 + (side * 0.08 * ipd, 0.1 * ipd), 0.035 * ipd, 0.022 * ipd, rot=side * 0.5
                ),
                (24, 40, 20),
                rng,
            )
        # a tuft of hair between the horns
        for k in range(7):
            x = mx + (k - 3) * 0.12 * ipd
            base = np.array([x, my - 1.22 * ipd])
            tip = base + ((k - 3) * 0.06 * ipd, -0.35 * ipd - 0.05 * ipd * (3 - abs(k - 3)))
            draw_stroke(
                sheet,
                spline([base, (base + tip) / 2 + (0.05 * ipd, 0), tip], 20),
                pen.scaled(0.9),
                rng,
            )


PAINTERS: dict[str, Callable[[Style, Textures], Painter]] = {
    "ink": InkPainter,
    "wavy": WavyPainter,
    "blue": BluePainter,
    "monster": MonsterPainter,
}

STYLES: dict[str, Style] = {
    "ink": Style(
        name="ink",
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
        painter="ink",
    ),
    "wavy": Style(
        name="wavy",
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
        painter="wavy",
    ),
    "blue": Style(
        name="blue",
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
        painter="blue",
    ),
    "monster": Style(
        name="monster",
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
            eye_gain=2.9, iris=0.15, pupil_mid=(256.0, 238.0), mouth_centre=(256.0, 364.0)
        ),
        painter="monster",
    ),
}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("names", nargs="*", help=f"sets to draw (default all: {', '.join(STYLES)})")
    parser.add_argument("--out", type=Path, default=HERE, help="parent folder (default: artsets/)")
    args = parser.parse_args(argv)
    names = args.names or list(STYLES)
    for name in names:
        if name not in STYLES:
            parser.error(f"unknown style {name!r}; known: {', '.join(STYLES)}")
        files = build_set(STYLES[name], args.out / name)
        size = sum(f.stat().st_size for f in files)
        print(f"{name}: {len(files)} files, {size / 1024:.0f} KiB -> {args.out / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
