"""Pens, curves, sheets, fills and hatching: the hand-drawn stroke model.

This file knows curves in canvas pixels and how to lay ink down on a supersampled sheet;
it knows nothing about faces, expressions or art set files.

Every stroke is a polygon around a resampled centre line that wobbles by seeded smooth
noise, whose width follows a seeded "pressure" curve with tapered ends, drawn a little
past (or short of) its closing point. Polygons are rasterised antialiased at ``SS`` times
the canvas resolution and averaged down by ``Sheet.finish``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import cv2
import numpy as np
from scipy import ndimage

SS = 4  # supersampling factor
SHIFT = 4  # cv2.fillPoly sub-pixel bits
STROKE_STEP = 0.75  # px between the resampled points of a stroke's centre line

Vec = np.ndarray  # (2,) float64
Curve = np.ndarray  # (N, 2) float64, canvas pixels (pixel i covers [i, i+1))
Point = Sequence[float] | np.ndarray  # an (x, y) pair, canvas pixels
Colour = tuple[int, int, int]  # RGB, 0-255
Coverage = tuple[np.ndarray, tuple[int, int, int, int]]  # mask, (x0, y0, x1, y1) on a sheet


# --------------------------------------------------------------------------- curves


def bump(t: np.ndarray, power: float = 1.0, skew: float = 1.0) -> np.ndarray:
    """0 at both ends, 1 at the apex; ``skew`` > 1 moves the apex toward t = 1."""
    s = np.clip(t, 0.0, 1.0) ** (1.0 / skew)
    out: np.ndarray = np.sin(np.pi * s) ** power
    return out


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
    out: Curve = p0 + chord * t[:, None] + normal * h[:, None]
    return out


def _arc_lengths(curve: Curve) -> np.ndarray:
    """Cumulative arc length at each point of ``curve``, starting at 0."""
    seg = np.hypot(*np.diff(curve, axis=0).T)
    return np.concatenate([[0.0], np.cumsum(seg)])


def resample(curve: Curve, step: float) -> Curve:
    """``curve`` at (about) ``step`` px spacing along its length, ends kept."""
    s = _arc_lengths(curve)
    n = max(int(math.ceil(s[-1] / step)) + 1, 2)
    u = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(u, s, curve[:, 0]), np.interp(u, s, curve[:, 1])], axis=1)


def curve_length(curve: Curve) -> float:
    return float(np.hypot(*np.diff(curve, axis=0).T).sum())


def point_at(curve: Curve, fraction: float) -> Vec:
    """The point at ``fraction`` of the curve's arc length."""
    s = _arc_lengths(curve)
    u = fraction * s[-1]
    return np.array([np.interp(u, s, curve[:, 0]), np.interp(u, s, curve[:, 1])])


def polyline_lines(curve: Curve, pieces: int) -> list[tuple[Vec, Vec]]:
    """``pieces`` control lines along a curve, at equal arc-length steps, in its direction."""
    pts = [point_at(curve, i / pieces) for i in range(pieces + 1)]
    return [(pts[i], pts[i + 1]) for i in range(pieces)]


def ellipse(
    centre: Point,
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


def spline(points: Sequence[Point], n: int = 120, closed: bool = False) -> Curve:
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


def closed(curve: Curve) -> Curve:
    """``curve`` with its first point repeated at the end."""
    return np.concatenate([curve, curve[:1]])


def smooth_noise(rng: np.random.Generator, n: int, corr: float) -> np.ndarray:
    """n samples of zero-mean, unit-ish smooth noise with correlation length ``corr`` samples."""
    corr = max(corr, 1.0)
    pad = int(3 * corr) + 2
    raw = rng.standard_normal(n + 2 * pad)
    smooth = ndimage.gaussian_filter1d(raw, corr, mode="nearest")[pad : pad + n]
    out: np.ndarray = smooth * math.sqrt(2.0 * math.sqrt(math.pi) * corr)
    return out


# --------------------------------------------------------------------------- pens


@dataclass(frozen=True)
class Pen:
    """How one kind of stroke is laid down."""

    width: float  # canvas px at full pressure
    colour: Colour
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
        return replace(self, width=self.width * factor)

    def tinted(self, colour: Colour, opacity: float | None = None) -> Pen:
        return replace(self, colour=colour, opacity=self.opacity if opacity is None else opacity)


# --------------------------------------------------------------------------- sheets


class Textures:
    """Canvas-wide seeded textures: a faint paper mottle and a pencil grain."""

    def __init__(self, seed: int, canvas: tuple[int, int], paper: float, grain_scale: float):
        rng = np.random.default_rng(seed)
        w, h = canvas
        mottle = ndimage.gaussian_filter(rng.standard_normal((h, w)), 6.0)
        mottle /= max(float(np.abs(mottle).max()), 1e-9)
        self.paper: np.ndarray = (1.0 - paper * (0.5 + 0.5 * mottle)).astype(np.float64)
        raw = rng.random((h * SS, w * SS)).astype(np.float32)
        streak = ndimage.gaussian_filter(raw, (grain_scale * 0.4, grain_scale * 1.2))
        streak = (streak - streak.mean()) / max(float(streak.std()), 1e-9)
        self.grain: np.ndarray = np.clip(0.5 + 0.35 * streak, 0.0, 1.0).astype(np.float32)

    def paper_at(self, x: int, y: int, w: int, h: int) -> np.ndarray:
        """The paper factor of canvas pixels [x, x + w) x [y, y + h)."""
        return self.paper[y : y + h, x : x + w]

    def grain_at(self, x: int, y: int, w: int, h: int) -> np.ndarray:
        """The grain of supersampled canvas pixels [x, x + w) x [y, y + h)."""
        return self.grain[y : y + h, x : x + w]


class Sheet:
    """A supersampled RGBA drawing surface placed at ``origin`` on the face canvas.

    Textures (paper, pencil grain) are functions of *canvas* position, so a part drawing
    and the head it shows through carry the very same texture at the same place.
    """

    def __init__(
        self,
        size: tuple[int, int],
        origin: tuple[int, int],
        ground: Colour,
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

    def _fixed(self, pts: np.ndarray) -> np.ndarray:
        """Canvas px -> this sheet's supersampled fillPoly coordinates."""
        local = (pts - (self.ox, self.oy)) * SS - 0.5
        out: np.ndarray = np.round(local * (1 << SHIFT)).astype(np.int32)
        return out

    def coverage(self, polys: Sequence[np.ndarray]) -> Coverage | None:
        """Antialiased coverage of ``polys`` (canvas px) over their bounding box, or None
        where nothing of them falls on the sheet."""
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
        cov: Coverage | None,
        colour: Colour,
        opacity: float = 1.0,
        grain: float = 0.0,
        clip: np.ndarray | None = None,
    ) -> None:
        """Lay ``colour`` down over the sheet through ``cov``, thinned by the pencil grain
        and by a full-sheet ``clip`` mask."""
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


# --------------------------------------------------------------------------- strokes


def imperfect_closure(pts: Curve, overshoot: float, rng: np.random.Generator) -> Curve:
    """``pts`` run a little past (or stopped a little short of) each end, by up to about
    ``overshoot`` px."""
    for end in (0, 1):
        amount = overshoot * (0.4 + 0.9 * rng.random()) * (1 if rng.random() < 0.7 else -0.6)
        n = len(pts)
        d = pts[0] - pts[min(3, n - 1)] if end == 0 else pts[-1] - pts[max(n - 4, 0)]
        d = d / max(np.hypot(*d), 1e-9)
        if amount > 0:
            extra = (pts[0] if end == 0 else pts[-1]) + d * np.linspace(0, amount, 6)[1:, None]
            pts = np.concatenate([extra[::-1], pts]) if end == 0 else np.concatenate([pts, extra])
        else:
            cut = min(int(-amount / STROKE_STEP), len(pts) // 3)
            if cut:
                pts = pts[cut:] if end == 0 else pts[:-cut]
    return pts


def _wandering_path(
    centre: Curve, pen: Pen, rng: np.random.Generator
) -> tuple[Curve, np.ndarray, float] | None:
    """(points, unit normals, step): ``centre`` resampled, closed imperfectly if the pen
    overshoots, and wandering sideways by ``pen.wobble``; None for a curve too short."""
    pts = resample(centre, STROKE_STEP)
    if len(pts) < 2:
        return None
    if pen.overshoot:
        pts = imperfect_closure(pts, pen.overshoot, rng)
    n = len(pts)
    step = curve_length(pts) / max(n - 1, 1)
    tangent = np.gradient(pts, axis=0)
    tangent /= np.maximum(np.hypot(*tangent.T), 1e-9)[:, None]
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    wander = smooth_noise(rng, n, pen.wobble_len / step) * pen.wobble
    return pts + normal * wander[:, None], normal, step


def stroke_polygon(centre: Curve, pen: Pen, rng: np.random.Generator) -> np.ndarray | None:
    """The outline of one stroke of ``pen`` along ``centre``: wandering, pressure-varying,
    tapered at both ends."""
    path = _wandering_path(centre, pen, rng)
    if path is None:
        return None
    pts, normal, step = path
    n = len(pts)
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
    """Stroke ``centre`` with ``pen``: its first pass, then fainter, shifted re-strokes."""
    for k in range(pen.passes):
        c = centre
        if k and pen.pass_jitter:
            c = centre + rng.normal(0.0, pen.pass_jitter, 2)
            # a discarded draw: it keeps the sequence the committed drawings were made with
            rng.standard_normal(11)
        poly = stroke_polygon(c, pen, rng)
        if poly is None:
            continue
        op = pen.opacity if k == 0 else pen.opacity * 0.55
        sheet.paint(sheet.coverage([poly]), pen.colour, op, pen.grain, clip)


# --------------------------------------------------------------------------- fills


def fill(
    sheet: Sheet,
    outline: Curve,
    colour: Colour,
    rng: np.random.Generator,
    opacity: float = 1.0,
    offset: float = 0.0,
    wobble: float = 0.0,
    grain: float = 0.0,
    clip: np.ndarray | None = None,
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
    sheet.paint(sheet.coverage([pts]), colour, opacity, grain, clip)


def wash(
    sheet: Sheet,
    outline: Curve,
    colour: Colour,
    rng: np.random.Generator,
    opacity: float = 0.6,
    soft: float = 2.0,
    edge: float = 0.35,
    wobble: float = 2.0,
    offset: float = 1.5,
    clip: np.ndarray | None = None,
) -> None:
    """A watercolour-like wash: a soft, misregistered tint whose edge pools darker. It
    multiplies the colour and never changes the coverage."""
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


# --------------------------------------------------------------------------- hatching


def _runs_inside(sheet: Sheet, region: np.ndarray, pts: Curve) -> list[tuple[int, int]]:
    """[start, stop) index ranges of the points of ``pts`` that lie on the sheet and in the
    full-sheet mask ``region``, each grown by 2 points; runs shorter than 3 are dropped."""
    local = pts - (sheet.ox, sheet.oy)
    ix = np.clip((local[:, 0] * SS).astype(int), 0, sheet.W - 1)
    iy = np.clip((local[:, 1] * SS).astype(int), 0, sheet.H - 1)
    on_sheet = (
        (local[:, 0] >= 0) & (local[:, 0] < sheet.w) & (local[:, 1] >= 0) & (local[:, 1] < sheet.h)
    )
    on = (region[iy, ix] > 0.05) & on_sheet
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(np.int8), [0]])))
    runs = []
    for s0, s1 in zip(edges[::2], edges[1::2], strict=True):
        start, stop = max(int(s0) - 2, 0), min(int(s1) + 2, len(pts))
        if stop - start >= 3:
            runs.append((start, stop))
    return runs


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
    """Parallel strokes across ``bbox`` (canvas px), clipped by the full-sheet mask ``region``.

    Each line is sampled through the region and only the runs that fall inside it are
    stroked (each run tapers like a real hatch stroke); all runs are painted in one go.
    Where the lines go comes from ``sheet.place_rng`` when the sheet has one.
    """
    x0, y0, x1, y1 = bbox
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    r = math.hypot(x1 - x0, y1 - y0) / 2 + 4
    d = np.array([math.cos(angle), math.sin(angle)])
    nrm = np.array([-d[1], d[0]])
    placement = sheet.place_rng if sheet.place_rng is not None else rng
    polys = []
    k = -r
    while k <= r:
        off = k + placement.normal(0.0, jitter * spacing)
        pts = centre + nrm * off - d * r + d * np.arange(0.0, 2 * r, 1.0)[:, None]
        for start, stop in _runs_inside(sheet, region, pts):
            poly = stroke_polygon(pts[start:stop], pen, rng)
            if poly is not None:
                polys.append(poly)
        k += spacing
    if polys:
        sheet.paint(sheet.coverage(polys), pen.colour, pen.opacity, pen.grain, region)


# --------------------------------------------------------------------------- pencil
# A pencil stroke lands heavy and lifts off slowly: its width follows an asymmetric
# pressure envelope (a short attack, a long tapering release) times a seeded pressure
# wander, and re-strokes are shorter, fainter and shifted, as a quick hand leaves them.


def pencil_polygon(
    centre: Curve,
    pen: Pen,
    rng: np.random.Generator,
    attack: float = 0.12,
    release: float = 0.35,
) -> np.ndarray | None:
    """The outline of one pencil stroke along ``centre``: wandering like ``stroke_polygon``,
    its width rising over the first ``attack`` and falling to ``pen.taper_min`` over the
    last ``release`` of its length (each varied per stroke), pressed harder or lighter by
    a smooth seeded pressure curve."""
    path = _wandering_path(centre, pen, rng)
    if path is None:
        return None
    pts, normal, step = path
    n = len(pts)
    t = np.linspace(0.0, 1.0, n)
    rise = max(attack * (0.6 + 0.8 * rng.random()), 1e-3)
    fall = max(release * (0.6 + 0.8 * rng.random()), 1e-3)
    envelope = np.minimum(np.clip(t / rise, 0.0, 1.0) ** 0.5, np.clip((1.0 - t) / fall, 0.0, 1.0))
    envelope = pen.taper_min + (1.0 - pen.taper_min) * envelope
    wander = smooth_noise(rng, n, pen.pressure_len / step)
    pressure = np.clip(1.0 + pen.pressure * 0.5 * wander, 0.35, 1.8)
    half = 0.5 * pen.width * envelope * pressure
    left = pts + normal * half[:, None]
    right = pts - normal * half[:, None]
    return np.concatenate([left, right[::-1]])


def pencil_stroke(
    sheet: Sheet,
    centre: Curve,
    pen: Pen,
    rng: np.random.Generator,
    clip: np.ndarray | None = None,
    attack: float = 0.12,
    release: float = 0.35,
) -> None:
    """One pencil stroke, then ``pen.passes - 1`` loose re-strokes: each a random middle
    stretch of the line, shifted sideways by about ``pen.pass_jitter`` px, at half the
    opacity (the sketchy doubling of a hand feeling for the line)."""
    for k in range(max(pen.passes, 1)):
        c = centre
        op = pen.opacity
        if k:
            pts = resample(centre, 1.0)
            n = len(pts)
            a = int(n * rng.uniform(0.0, 0.2))
            b = max(int(n * rng.uniform(0.75, 1.0)), a + 2)
            c = pts[a:b] + rng.normal(0.0, pen.pass_jitter, 2)
            op = pen.opacity * 0.5
        poly = pencil_polygon(c, pen, rng, attack, release)
        if poly is not None:
            sheet.paint(sheet.coverage([poly]), pen.colour, op, pen.grain, clip)


def hatch_patches(
    sheet: Sheet,
    region: np.ndarray,
    bbox: tuple[float, float, float, float],
    angle: float,
    pen: Pen,
    rng: np.random.Generator,
    length: float = 16.0,
    spacing: float = 3.2,
    angle_jitter: float = 0.18,
    threshold: float = 0.35,
) -> None:
    """Hand hatching over the full-sheet mask ``region``: little patches of 3 to 6 short,
    slightly bowed, parallel pencil strokes, one patch per cell of a jittered grid over
    ``bbox`` (canvas px) wherever the region is above ``threshold``, each patch turned a
    little from ``angle``. Where patches go comes from ``sheet.place_rng`` when the sheet
    has one (the same in every head), how each stroke is drawn from ``rng``."""
    x0, y0, x1, y1 = bbox
    placement = sheet.place_rng if sheet.place_rng is not None else rng
    cell = length * 0.8
    for cy in np.arange(y0, y1, cell):
        for cx in np.arange(x0, x1, cell):
            jitter = placement.uniform(-0.35, 0.35, 2) * cell
            turn = placement.normal(0.0, angle_jitter)
            count = int(placement.integers(3, 7))
            sizes = placement.uniform(0.65, 1.15, count)
            c = np.array([cx, cy]) + jitter
            lx, ly = int((c[0] - sheet.ox) * SS), int((c[1] - sheet.oy) * SS)
            if not (0 <= lx < sheet.W and 0 <= ly < sheet.H) or region[ly, lx] < threshold:
                continue
            a = angle + turn
            d = np.array([math.cos(a), math.sin(a)])
            nrm = np.array([-d[1], d[0]])
            for i in range(count):
                half = 0.5 * length * sizes[i]
                mid = c + nrm * (i - (count - 1) / 2) * spacing
                bow = nrm * rng.normal(0.6, 0.3)
                stroke = spline([mid - d * half, mid + bow, mid + d * half], 16)
                poly = pencil_polygon(stroke, pen, rng, attack=0.05, release=0.5)
                if poly is not None:
                    sheet.paint(sheet.coverage([poly]), pen.colour, pen.opacity, pen.grain, region)


def paper_grain(seed: int, canvas: tuple[int, int], strength: float, levels: int = 3) -> np.ndarray:
    """A paper factor (what ``Sheet.finish`` multiplies every pixel by) for the whole
    canvas: the tooth of drawing paper (fine noise, slightly stretched along the fibres)
    over a broad mottle, between 1 and ``1 - strength``, quantised to ``levels`` steps so
    that the PNGs carrying it stay small."""
    rng = np.random.default_rng(seed)
    w, h = canvas

    def unit(a: np.ndarray) -> np.ndarray:
        out: np.ndarray = (a - a.mean()) / max(float(a.std()), 1e-9)
        return out

    tooth = unit(ndimage.gaussian_filter(rng.standard_normal((h, w)), (0.8, 1.4)))
    mottle = unit(ndimage.gaussian_filter(rng.standard_normal((h, w)), 20.0))
    depth = np.clip(0.5 + 0.18 * tooth + 0.1 * mottle, 0.0, 1.0)
    steps = np.floor(depth * levels + 0.5) / levels
    factor: np.ndarray = 1.0 - strength * steps
    return factor
