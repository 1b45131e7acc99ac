"""The "ink" blend of a part's warped drawings (issue 21): ``reference.blend_samples``,
``reference.sample_crisp`` and the GL shaders that draw the same."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from inkface.receiver.artset import ArtSet
from inkface.receiver.mapping import Blend
from inkface.receiver.reference import (
    CRISP,
    INK_FULL_WEIGHT,
    blend_samples,
    premultiply,
    render_part,
    sample_bilinear,
    sample_crisp,
)
from inkface.receiver.warp import WarpTables

PAPER = np.array([0.96, 0.98, 0.99, 1.0], dtype=np.float32)
INK = np.array([0.05, 0.05, 0.06, 1.0], dtype=np.float32)
RED = np.array([0.8, 0.1, 0.1, 1.0], dtype=np.float32)
BLUE = np.array([0.1, 0.1, 0.6, 1.0], dtype=np.float32)
CLEAR = np.zeros(4, dtype=np.float32)


def _image(*pixels: np.ndarray) -> np.ndarray:
    """A 1 x n premultiplied image of the given pixels."""
    return np.stack(pixels)[None, :, :].astype(np.float32)


def _pair(i: int, j: int, alpha: float) -> Blend:
    return Blend(np.array([i, j, j]), np.array([1.0 - alpha, alpha, 0.0]), outside=False)


# -- the rule on made-up samples -------------------------------------------------------------


def test_one_drawing_alone_is_itself_and_a_matched_stroke_stays_single() -> None:
    a = _image(INK, PAPER, RED)
    assert np.array_equal(blend_samples([a], [1.0]), a)
    for w in (0.05, 0.3, 0.5, 0.9):
        np.testing.assert_allclose(blend_samples([a, a], [w, 1 - w]), a, atol=1e-6)
        np.testing.assert_allclose(blend_samples([a, a, a], [w / 2, w / 2, 1 - w]), a, atol=1e-6)


def test_ink_against_paper_is_full_strength_from_the_full_weight_on() -> None:
    a, b = _image(INK), _image(PAPER)
    for w in (INK_FULL_WEIGHT, 0.5, 1 - INK_FULL_WEIGHT):
        np.testing.assert_allclose(blend_samples([a, b], [w, 1 - w]), a, atol=1e-4)
    dissolve = blend_samples([a, b], [0.5, 0.5], "dissolve")
    np.testing.assert_allclose(dissolve, (a + b) / 2, atol=1e-6)  # the old grey


def test_two_fills_keep_their_own_colours() -> None:
    """The darker fill wins; no third colour (a per-channel min of red and blue is black)."""
    red, blue = _image(RED), _image(BLUE)
    for w in (0.35, 0.5, 0.65):
        np.testing.assert_allclose(blend_samples([red, blue], [w, 1 - w]), blue, atol=1e-3)


def test_alpha_stays_premultiplied_on_a_transparent_background() -> None:
    a = _image(INK, CLEAR, 0.5 * INK)
    b = _image(CLEAR, 0.5 * RED, RED)
    for w in np.linspace(0.0, 1.0, 21):
        weights = [w, 1 - w] if 0 < w < 1 else [1.0]
        samples = [a, b] if 0 < w < 1 else [a if w == 1 else b]
        out = blend_samples(samples, weights)
        assert (out[..., :3] <= out[..., 3:4] + 1e-6).all() and (out >= -1e-6).all()
        assert (out[..., 3] <= 1 + 1e-6).all()
    middle = blend_samples([a, b], [0.5, 0.5])
    np.testing.assert_allclose(middle[0, 0], INK, atol=1e-4)  # a stroke over nothing: whole
    np.testing.assert_allclose(middle[0, 1], 0.5 * RED, atol=1e-4)


def test_the_blend_is_continuous_in_the_weights() -> None:
    """No pop: along a fine sweep no step changes a pixel by more than a few times the
    sweep's step (the ramp's slope is 1 / INK_FULL_WEIGHT of the contrast)."""
    a = _image(INK, PAPER, RED, INK, CLEAR)
    b = _image(PAPER, INK, BLUE, INK * 0.98, INK)
    steps = 400
    frames = []
    for w in np.linspace(0.0, 1.0, steps + 1):
        frames.append(blend_samples([a, b], [1 - w, w]) if 0 < w < 1 else (b if w else a))
    largest = max(float(np.abs(q - p).max()) for p, q in zip(frames, frames[1:], strict=False))
    assert largest <= 3.0 / INK_FULL_WEIGHT / steps


def test_an_unknown_rule_is_an_error() -> None:
    with pytest.raises(ValueError, match="blend rule is 'max'"):
        blend_samples([_image(INK)], [1.0], "max")  # type: ignore[arg-type]


# -- crisp sampling ------------------------------------------------------------------------


def test_crisp_sampling_is_exact_at_texel_centres_and_steeper_between() -> None:
    texture = np.array([[[0.0], [1.0]]], dtype=np.float32)  # 1 x 2, one channel
    centres = np.array([[0.5, 0.5], [1.5, 0.5]])
    np.testing.assert_array_equal(sample_crisp(texture, centres)[:, 0], [0.0, 1.0])
    xs = np.linspace(0.5, 1.5, 41)
    points = np.stack([xs, np.full_like(xs, 0.5)], axis=-1)
    crisp, plain = sample_crisp(texture, points)[:, 0], sample_bilinear(texture, points)[:, 0]
    assert crisp[20] == pytest.approx(0.5) and np.all(np.diff(crisp) >= 0)  # monotonic
    assert crisp[5] == 0.0 and crisp[35] == 1.0 and 0 < plain[5] < plain[35] < 1
    assert np.abs(np.diff(crisp)).max() <= CRISP * np.abs(np.diff(plain)).max() + 1e-6


# -- the polymorph of an art set -------------------------------------------------------------


def test_a_drawings_own_weights_give_that_drawing_exactly(tiny_artset: ArtSet) -> None:
    for part in tiny_artset.parts:
        tables = WarpTables.build(part, cache=False)
        count = len(part.drawings)
        for d in range(count):
            blend = Blend(np.array([d, (d + 1) % count, (d + 2) % count]), np.eye(3)[0], False)
            expected = premultiply(part.drawings[d].image).astype(np.float32) / 255
            for rule in ("ink", "dissolve"):
                got = render_part(part, blend, "tables", tables, rule=rule)
                assert np.array_equal(got, expected), (part.name, d, rule)


def _sweep_steps(part: Any, tables: WarpTables, j: int, rule: str, steps: int) -> list[float]:
    frames = [
        render_part(part, _pair(0, j, alpha), "tables", tables, rule=rule)  # type: ignore[arg-type]
        for alpha in np.linspace(0.0, 1.0, steps + 1)
    ]
    return [float(np.abs(q - p)[..., :3].mean()) for p, q in zip(frames, frames[1:], strict=False)]


def test_a_sweep_has_no_pop(tiny_artset: ArtSet) -> None:
    """Along alpha 0..1 in 20 frames, the largest frame-to-frame change (mean over the
    part) stays a small share of the whole change, as for the plain dissolve: a switch
    would put nearly all of it into one frame. Measured (tiny set): at most 0.25 of the
    whole change in one frame, at most 2.5x the dissolve's largest step."""
    steps = 20
    for part in tiny_artset.parts:
        tables = WarpTables.build(part, cache=False)
        for j in range(1, len(part.drawings)):
            ink = _sweep_steps(part, tables, j, "ink", steps)
            dissolve = _sweep_steps(part, tables, j, "dissolve", steps)
            ends = sum(dissolve)  # the dissolve's path is about as long as its ends' difference
            assert max(ink) <= 0.35 * ends, (part.name, j, max(ink), ends)
            slope = 1.5 + 1 / INK_FULL_WEIGHT  # the ramp: 1 + 1 / INK_FULL_WEIGHT, at most
            assert max(ink) <= slope * max(dissolve), (part.name, j, max(ink), max(dissolve))


def test_the_ink_blend_has_no_half_strength_ghost_where_the_dissolve_has(
    tiny_artset: ArtSet,
) -> None:
    from inkface.bench.morph import ghost_ink

    for part in tiny_artset.parts:
        tables = WarpTables.from_lines(part.lines, part.size, cache=False)  # no dense flows
        ink, dissolve = ghost_ink(part, tables, "ink"), ghost_ink(part, tables, "dissolve")
        assert ink <= 0.03 and ink < dissolve / 2, (part.name, ink, dissolve)


# -- the GL renderer draws the same ----------------------------------------------------------


def test_gl_draws_the_ink_blend(gl_context: Any, tiny_artset: ArtSet) -> None:
    """GL (part.frag) against the reference at in-betweens; the old weighted sum stays a
    uniform away (``dissolve``) and differs there."""
    from inkface.protocol import PARAMETERS
    from inkface.receiver import gl
    from inkface.receiver.reference import render_reference

    low = np.array([p.low for p in PARAMETERS])
    high = np.array([p.high for p in PARAMETERS])
    rng = np.random.default_rng(7)
    with gl.Renderer(gl_context, tiny_artset, cache=False) as renderer:
        for _ in range(3):
            params = low + rng.uniform(0.3, 0.7, 10) * (high - low)
            params[0:3] = (0.5, 0.45, 0.0)
            frame = renderer.render(params).astype(np.int16)
            reference = render_reference(tiny_artset, params).astype(np.int16)
            assert np.abs(frame - reference).mean() <= 0.25
            assert np.abs(frame - reference).max() <= 6
        renderer._part_program["dissolve"] = True
        dissolved = renderer.render(params).astype(np.int16)
    assert np.abs(dissolved - frame).max() > 20  # the in-between's ink went grey
