"""The numpy CPU reference renderer: ten parameters + an art set -> one RGBA frame.

This file knows how a frame is composed (docs/architecture.md, "Art sets"), pixel by
pixel, in float; it knows nothing about GL, windows or time. It is slow on purpose
(clear rather than fast): it is what the GL renderer (receiver/gl.py) is checked against,
which must match ``method="tables"`` within a mean absolute difference of 2 levels.

The exact conventions, stage by stage:

1. Textures. Every drawing is premultiplied once, in uint8:
   ``rgb_p = (rgb * a + 127) // 255`` (``premultiply``), and sampled as value / 255.
2. Sampling (``sample_bilinear``) is GL_LINEAR with CLAMP_TO_EDGE: a position (x, y) in
   continuous pixel coordinates (pixel (c, r) centred at (c + 0.5, r + 0.5)) reads the
   four texels around (x - 0.5, y - 0.5), indices clamped to the image.
3. A part (eyes, then mouths): ``blend = part.mapping.blend(params[part slice])``; each
   blended drawing i (weight w_i > 0) is warped by the inverse map at every pixel centre X
   of the part's region (``method="exact"``: Beier–Neely from the in-between lines
   sum_k w_k L_k to L_i; ``method="tables"``: X + ``mesh_field(tables.texcoord_offsets(i,
   blend.others(position)))``, i.e. the quad mesh drawn with linear interpolation per
   triangle) and sampled with ``sample_crisp`` (GL_LINEAR with the fraction between texels
   made ``CRISP`` times steeper); the part is ``blend_samples`` of them: the "ink" blend
   (each drawing's ink at full strength from weight ``INK_FULL_WEIGHT``, the darker
   candidate winning per pixel; ``rule="dissolve"``: sum_i w_i * sample_i, the plain
   weighted sum of premultiplied colours).
4. The canvas (``compose_canvas``) starts transparent (0, 0, 0, 0); the eyes part, then
   the mouths part, go "over" it in their regions (part pixel (c, r) = canvas pixel
   (x + c, y + r)); then the head drawing ``heads[head_index % len(heads)]`` goes "over"
   everything: out = src + (1 - src_alpha) * dst, premultiplied. A renderer draws
   frame n with head_index = n % len(heads) (the paper's shimmer).
5. The canvas -> output transform (``canvas_to_output``), canvas pixels to output
   pixels: q = s R(angle) (p - m) + (W/2, H/2) + s (m - c) + (pupil - neutral_pupil) * (W, H),
   with m the pupil midpoint, c the centre of the head box (``head_box``: the bounding
   box of every head drawing's alpha > 0, canvas pixels), s = FIT * min(W / box_w,
   H / box_h), FIT = 0.9, and R(angle) = [[cos, sin], [-sin, cos]] (counter-clockwise on
   screen, y down). So at neutral the whole head is centred and fills 90 % of the
   output's limiting dimension, and the face turns about the pupil midpoint. (Fitting
   the canvas about the pupil midpoint, as before, cut off the chin of every bundled
   set at 640x480: their pupils sit above the canvas centre.)
   Each output pixel centre q is mapped back to p; if p lies on the canvas
   (0 <= p_x < canvas_w and 0 <= p_y < canvas_h: what rasterising the transformed canvas
   quad covers) the canvas is sampled as in 2. (bilinear, clamp-to-edge), otherwise the
   pixel is transparent. That goes "over" the background (straight RGBA, premultiplied
   for the blend).
6. Output: (H, W, 4) uint8, straight alpha (rgb = premultiplied / alpha; 0 where alpha is
   0), each channel ``round(value * 255)``. With an opaque background alpha is 255 and
   straight = premultiplied. Intermediate stages stay float32 (an RGBA8 intermediate
   framebuffer differs by under one level).

NaN parameters (an untracked face) are replaced by the neutral values.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Literal

import numpy as np
import numpy.typing as npt

from inkface.protocol import NEUTRAL, PARAM_COUNT
from inkface.receiver.artset import ArtSet, Part
from inkface.receiver.expressive import ExpressiveEffect, expressive_effect, redden
from inkface.receiver.mapping import Blend, PartMapping
from inkface.receiver.warp import (
    WarpTables,
    beier_neely,
    mesh_field,
    polymorph_lines,
)

__all__ = [
    "BLEND_RULES",
    "CRISP",
    "FIT",
    "INK_CONTRAST",
    "INK_FULL_WEIGHT",
    "LUMA",
    "BlendRule",
    "blend_samples",
    "canvas_to_output",
    "compose_canvas",
    "head_box",
    "pixel_centres",
    "premultiply",
    "part_blend",
    "render_part",
    "render_reference",
    "sample_bilinear",
    "sample_crisp",
]

FIT = 0.9  # the head box fills this fraction of the output's limiting dimension

Method = Literal["tables", "exact"]
Floats = npt.NDArray[np.float32]


def premultiply(image: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """(H, W, 4) uint8 straight alpha -> premultiplied uint8: rgb = (rgb * a + 127) // 255."""
    wide = image.astype(np.uint16)
    out = wide.copy()
    out[..., :3] = (wide[..., :3] * wide[..., 3:4] + 127) // 255
    return out.astype(np.uint8)


def pixel_centres(width: int, height: int) -> npt.NDArray[np.float64]:
    """(H, W, 2) positions (c + 0.5, r + 0.5) of every pixel centre."""
    gx, gy = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    return np.stack([gx, gy], axis=-1)


def sample_bilinear(texture: npt.ArrayLike, points: npt.ArrayLike) -> Floats:
    """GL_LINEAR + CLAMP_TO_EDGE lookup: texture (H, W, n), points (..., 2) -> (..., n) float32.

    A uint8 texture is read as value / 255.
    """
    tex = np.asarray(texture)
    values = tex.astype(np.float32) / 255.0 if tex.dtype == np.uint8 else tex.astype(np.float32)
    pts = np.asarray(points, dtype=np.float64)
    height, width = values.shape[:2]
    fx, fy = pts[..., 0] - 0.5, pts[..., 1] - 0.5
    x0, y0 = np.floor(fx), np.floor(fy)
    tx, ty = (fx - x0).astype(np.float32)[..., None], (fy - y0).astype(np.float32)[..., None]
    xa = np.clip(x0, 0, width - 1).astype(np.intp)
    xb = np.clip(x0 + 1, 0, width - 1).astype(np.intp)
    ya = np.clip(y0, 0, height - 1).astype(np.intp)
    yb = np.clip(y0 + 1, 0, height - 1).astype(np.intp)
    top = values[ya, xa] * (1 - tx) + values[ya, xb] * tx
    bottom = values[yb, xa] * (1 - tx) + values[yb, xb] * tx
    return np.asarray(top * (1 - ty) + bottom * ty, dtype=np.float32)


CRISP = 2.5
"""How much steeper than GL_LINEAR a part's drawings are sampled (``sample_crisp``): a
stroke carried half a pixel off the texel grid stays nearly as sharp as drawn."""


def sample_crisp(texture: npt.ArrayLike, points: npt.ArrayLike, crisp: float = CRISP) -> Floats:
    """``sample_bilinear`` with each axis' fraction t between two texels made ``crisp``
    times steeper about the midpoint: t' = clamp((t - 1/2) crisp + 1/2, 0, 1), so a
    position nearer a texel than (1 - 1/crisp) / 2 reads that texel alone. At texel
    centres (a drawing's own pixels) it is exactly the texture; it is continuous in the
    position, and only mixes texels (no new colours). The shaders do the same by moving
    the coordinate they hand GL_LINEAR."""
    pts = np.asarray(points, dtype=np.float64)
    cell = np.floor(pts - 0.5)
    fraction = np.clip((pts - 0.5 - cell - 0.5) * crisp + 0.5, 0.0, 1.0)
    return sample_bilinear(texture, cell + fraction + 0.5)


BlendRule = Literal["ink", "dissolve"]
BLEND_RULES: tuple[BlendRule, ...] = ("ink", "dissolve")
"""How a part's warped drawings are combined (``blend_samples``): "ink" (the default, what
every renderer draws) or "dissolve" (the plain weighted sum, for comparison)."""

INK_FULL_WEIGHT = 0.3
"""The "ink" blend: from this weight up a drawing's own ink is at full strength."""
INK_CONTRAST = 60.0
"""The "ink" blend: how sharply the darker candidate wins, per unit of darkness (a
difference of 0.05 of full black is e^3 = 20 : 1)."""
LUMA = (0.299, 0.587, 0.114)
"""Rec. 601 luminance weights (darkness = alpha - luminance of the premultiplied rgb)."""


def blend_samples(
    samples: Sequence[Floats], weights: Sequence[float], rule: BlendRule = "ink"
) -> Floats:
    """Combine a part's warped drawings: samples (h, w, 4) premultiplied floats with
    weights w_k > 0 (sum 1) -> (h, w, 4).

    "dissolve": sum_k w_k s_k. "ink": with that sum D, each drawing's candidate is
    c_k = D + f_k (s_k - D), f_k = min(1, w_k / ``INK_FULL_WEIGHT``) (its own drawing,
    at full strength from that weight, else part-way from the dissolve), and per pixel
    the darker candidate wins: out = sum_k u_k c_k / sum_k u_k, u_k = f_k exp(
    ``INK_CONTRAST`` (dark(c_k) - max_k dark(c_k))), dark = alpha - luminance (over white,
    premultiplied). So ink does not go grey where the drawings disagree, a stroke both
    carry to the same place stays single, fills keep their own colours (out is a convex
    mix of the samples, so alpha stays valid), at w_k = 1 it is drawing k exactly, and it
    is continuous in the weights (f_k -> 0 takes candidate k out smoothly).
    """
    if rule not in BLEND_RULES:
        raise ValueError(f"blend rule is {rule!r}; use one of {BLEND_RULES}")
    dissolve = np.zeros_like(samples[0])
    for sample, weight in zip(samples, weights, strict=True):
        dissolve += np.float32(weight) * sample
    if rule == "dissolve" or len(samples) == 1:
        return dissolve
    strengths = [min(1.0, weight / INK_FULL_WEIGHT) for weight in weights]
    candidates = [
        dissolve + np.float32(f) * (sample - dissolve)
        for sample, f in zip(samples, strengths, strict=True)
    ]
    luma = np.array(LUMA, dtype=np.float32)
    darkness = np.stack([c[..., 3] - c[..., :3] @ luma for c in candidates])
    votes = np.exp(np.float32(INK_CONTRAST) * (darkness - darkness.max(axis=0)))
    votes *= np.array(strengths, dtype=np.float32)[:, None, None]
    out = np.zeros_like(dissolve)
    for vote, candidate in zip(votes, candidates, strict=True):
        out += vote[..., None] * candidate
    return np.asarray(out / votes.sum(axis=0)[..., None], dtype=np.float32)


def render_part(
    part: Part,
    blend: Blend,
    method: Method = "tables",
    tables: WarpTables | None = None,
    rule: BlendRule = "ink",
) -> Floats:
    """(h, w, 4) float32 premultiplied in [0, 1]: the part's polymorph for ``blend`` (stage 3;
    ``rule``: ``BLEND_RULES``)."""
    width, height = part.size
    centres = pixel_centres(width, height)
    out = np.zeros((height, width, 4), dtype=np.float32)
    if method == "tables" and tables is None:
        tables = WarpTables.build(part)
    elif method not in ("tables", "exact"):
        raise ValueError(f"method is {method!r}; use 'tables' or 'exact'")
    lines = part.lines
    in_between = polymorph_lines(lines, blend.indices, blend.weights)
    samples: list[Floats] = []
    used: list[float] = []
    for position, (index, weight) in enumerate(zip(blend.indices, blend.weights, strict=True)):
        if weight <= 0:
            continue
        i = int(index)
        if method == "exact":
            source = _exact_source(centres, in_between, lines[i])
        else:
            assert tables is not None
            offsets = tables.texcoord_offsets(i, blend.others(position))
            source = centres + mesh_field(offsets, (width, height))
        texture = premultiply(part.drawings[i].image)
        samples.append(sample_crisp(texture, source))
        used.append(float(weight))
    return blend_samples(samples, used, rule) if samples else out


_EXACT_BLOCK_VALUES = 1 << 22
"""How many (point, line) pairs one Beier–Neely call handles at once: its temporaries are
a few dozen bytes per pair, so a block stays near 100 MiB whatever the part's size."""


def _exact_source(
    centres: npt.NDArray[np.float64], dst_lines: npt.ArrayLike, src_lines: npt.ArrayLike
) -> npt.NDArray[np.float64]:
    """``beier_neely`` over every pixel centre (h, w, 2), a block of rows at a time, so a
    4096-pixel part with 64 lines needs ~100 MiB of temporaries, not tens of GiB."""
    height, width = centres.shape[:2]
    lines = max(1, np.asarray(src_lines).shape[-3])
    rows = max(1, _EXACT_BLOCK_VALUES // (lines * width))
    source = np.empty((height, width, 2), dtype=np.float64)
    for top in range(0, height, rows):
        block = centres[top : top + rows].reshape(-1, 2)
        source[top : top + rows] = beier_neely(block, dst_lines, src_lines).reshape(-1, width, 2)
    return source


def _over(src: Floats, dst: Floats) -> Floats:
    return src + (1.0 - src[..., 3:4]) * dst


def _clean(params: npt.ArrayLike) -> npt.NDArray[np.float64]:
    values = np.asarray(params, dtype=np.float64)
    if values.shape != (PARAM_COUNT,):
        raise ValueError(f"parameters have shape {values.shape}, expected ({PARAM_COUNT},)")
    return np.where(np.isfinite(values), values, NEUTRAL)


def part_blend(part: Part, params: npt.ArrayLike, mapping: PartMapping | None = None) -> Blend:
    """The blend for ``part`` from the ten parameters (its own slice), via its mapping."""
    values = _clean(params)
    return (mapping or part.mapping).blend(values[list(part.parameter_indices)])


def compose_canvas(
    artset: ArtSet,
    params: npt.ArrayLike,
    head_index: int = 0,
    method: Method = "tables",
    mappings: Mapping[str, PartMapping] | None = None,
) -> Floats:
    """(canvas_h, canvas_w, 4) float32 premultiplied: parts then head (stage 4)."""
    width, height = artset.meta.canvas
    canvas = np.zeros((height, width, 4), dtype=np.float32)
    for part in artset.parts:
        blend = part_blend(part, params, (mappings or {}).get(part.name))
        image = render_part(part, blend, method)
        r = part.region
        window = canvas[r.y : r.y + r.height, r.x : r.x + r.width]
        canvas[r.y : r.y + r.height, r.x : r.x + r.width] = _over(image, window)
    head = artset.heads[head_index % len(artset.heads)]
    return _over(premultiply(head.image).astype(np.float32) / 255.0, canvas)


def head_box(artset: ArtSet) -> tuple[float, float, float, float]:
    """(x0, y0, x1, y1) canvas pixels (edges): the box around every head's alpha > 0
    (``ArtSet.head_box``, computed once per art set)."""
    return artset.head_box


FollowHead = Literal["clamp", "on", "off"]
FOLLOW_HEAD_MODES: tuple[FollowHead, ...] = ("clamp", "on", "off")
"""How the cartoon follows the tracked head's position (``--follow-head``): "on" moves it
by the pupils' offset from the art set's neutral position, "off" keeps it centred, and
"clamp" moves it but never so far that more than ``CLAMP_OUTSIDE`` of the head box leaves
the output (a face drifting out of the camera's view doesn't slide the cartoon away)."""

CLAMP_OUTSIDE = 0.25
"""With "clamp": the fraction of the head box (per axis) that may leave the output."""


def canvas_to_output(
    artset: ArtSet,
    params: npt.ArrayLike,
    size: tuple[int, int] = (640, 480),
    follow_head: FollowHead = "on",
) -> npt.NDArray[np.float64]:
    """(2, 3) affine matrix A: output = A @ [canvas_x, canvas_y, 1] (stage 5), pixels."""
    values = _clean(params)
    out_w, out_h = size
    x0, y0, x1, y1 = head_box(artset)
    scale = FIT * min(out_w / (x1 - x0), out_h / (y1 - y0))
    offset = _head_offset(values, artset, size, scale * np.array([x1 - x0, y1 - y0]), follow_head)
    cos, sin = np.cos(values[2]), np.sin(values[2])
    rotation = scale * np.array([[cos, sin], [-sin, cos]])
    midpoint = np.asarray(artset.layout.pupil_midpoint, dtype=np.float64)
    box_centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    centre = np.array([out_w / 2, out_h / 2]) + scale * (midpoint - box_centre) + offset
    return np.concatenate([rotation, (centre - rotation @ midpoint)[:, None]], axis=1)


def _head_offset(
    values: npt.NDArray[np.float64],
    artset: ArtSet,
    size: tuple[int, int],
    box: npt.NDArray[np.float64],
    follow_head: FollowHead,
) -> npt.NDArray[np.float64]:
    """The head's translation in output pixels from the pupils' position (stage 5)."""
    if follow_head not in FOLLOW_HEAD_MODES:
        raise ValueError(f"follow_head is {follow_head!r}; use one of {FOLLOW_HEAD_MODES}")
    out = np.array(size, dtype=np.float64)
    offset = (values[0:2] - np.asarray(artset.layout.neutral_pupil)) * out
    if follow_head == "off":
        return np.zeros(2)
    if follow_head == "clamp":
        reach = np.maximum(out - box, 0.0) / 2 + CLAMP_OUTSIDE * box
        return np.asarray(np.clip(offset, -reach, reach), dtype=np.float64)
    return np.asarray(offset, dtype=np.float64)


def render_reference(
    artset: ArtSet,
    params: npt.ArrayLike,
    size: tuple[int, int] = (640, 480),
    head_index: int = 0,
    background: tuple[int, int, int, int] = (255, 255, 255, 255),
    method: Method = "tables",
    training: Mapping[str, npt.ArrayLike] | None = None,
    follow_head: FollowHead = "on",
    expressive: bool = False,
) -> npt.NDArray[np.uint8]:
    """(H, W, 4) uint8 RGBA straight alpha: the frame for ten physical parameters.

    size: (W, H) of the output. head_index: which head (taken modulo the count).
    method: "tables" (the paper's fast path, what the GL renderer draws) or "exact" (the
    true 3-way polymorph). training: optional per-part training points replacing the art
    set's ({"eyes": (D, 4), "mouths": (D, 3)}, e.g. from a user's training profile).
    follow_head: how the head follows the pupils' position (``FOLLOW_HEAD_MODES``).
    expressive: jitter and redden at strongly raised brows (``receiver.expressive``; the
    jitter is drawn from ``head_index``, the frame index).
    """
    mappings = {
        name: PartMapping(points, log_warnings=False)
        for name, points in artset.training_by_part(training or {}).items()
    }
    canvas = compose_canvas(artset, params, head_index, method, mappings)
    matrix = canvas_to_output(artset, params, size, follow_head)
    effect = expressive_effect(params, head_index, size) if expressive else ExpressiveEffect(0.0)
    matrix = effect.jitter(matrix, size)
    forward, shift = matrix[:, :2], matrix[:, 2]
    out_w, out_h = size
    centres = pixel_centres(out_w, out_h)
    points = (centres - shift) @ np.linalg.inv(forward).T
    canvas_w, canvas_h = artset.meta.canvas
    on = (
        (points[..., 0] >= 0)
        & (points[..., 0] < canvas_w)
        & (points[..., 1] >= 0)
        & (points[..., 1] < canvas_h)
    )
    face = np.zeros((out_h, out_w, 4), dtype=np.float32)
    face[on] = sample_bilinear(canvas, points[on])
    face = redden(face, effect)
    bg = np.asarray(background, dtype=np.float32) / 255.0
    bg_p = np.concatenate([bg[:3] * bg[3], bg[3:]])
    result = _over(face, np.broadcast_to(bg_p, face.shape))
    alpha = result[..., 3:4]
    rgb = np.where(alpha > 0, result[..., :3] / np.maximum(alpha, 1e-12), 0.0)
    straight = np.concatenate([rgb, alpha], axis=-1)
    return np.asarray(np.clip(np.rint(straight * 255.0), 0, 255), dtype=np.uint8)
