"""The numpy reference renderer: polymorph, compositing and the canvas -> output transform."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from inkface import cli
from inkface.protocol import NEUTRAL
from inkface.receiver.artset import ArtSet, load_artset
from inkface.receiver.mapping import Blend
from inkface.receiver.reference import (
    FIT,
    canvas_to_output,
    compose_canvas,
    head_box,
    part_blend,
    premultiply,
    render_part,
    render_reference,
    sample_bilinear,
)
from inkface.receiver.synthetic import make_tiny_artset


def _vertex_blend(d: int, count: int) -> Blend:
    others = [(d + 1) % count, (d + 2) % count]
    return Blend(np.array([d, *others]), np.array([1.0, 0.0, 0.0]), False)


def _params(**values: float) -> np.ndarray:
    from inkface.protocol import param_index

    params = NEUTRAL.copy()
    for name, value in values.items():
        params[param_index(name)] = value
    return params


def test_premultiply_rounds_exactly() -> None:
    image = np.array([[[255, 128, 0, 128], [10, 20, 30, 0], [200, 100, 50, 255]]], np.uint8)
    out = premultiply(image)
    assert out[0, 0].tolist() == [128, 64, 0, 128]
    assert out[0, 1].tolist() == [0, 0, 0, 0]
    assert out[0, 2].tolist() == [200, 100, 50, 255]


def test_bilinear_sampling_is_gl_linear_clamp_to_edge() -> None:
    texture = np.arange(12, dtype=np.float32).reshape(3, 4, 1)
    centres = np.array([[0.5, 0.5], [3.5, 2.5], [1.5, 0.5]])
    np.testing.assert_allclose(sample_bilinear(texture, centres)[:, 0], [0, 11, 1])
    np.testing.assert_allclose(
        sample_bilinear(texture, [[1.0, 0.5]])[:, 0], [0.5]
    )  # between two texels
    np.testing.assert_allclose(sample_bilinear(texture, [[1.0, 1.0]])[:, 0], [2.5])
    np.testing.assert_allclose(
        sample_bilinear(texture, [[-5.0, -5.0], [50.0, 0.5]])[:, 0], [0, 3]
    )  # clamp
    uint8 = np.full((2, 2, 4), 255, np.uint8)
    np.testing.assert_allclose(sample_bilinear(uint8, [[1.0, 1.0]]), 1.0)


@pytest.mark.parametrize("method", ["tables", "exact"])
def test_a_weight_vertex_reproduces_its_drawing_exactly(tiny_artset: ArtSet, method: str) -> None:
    for part in tiny_artset.parts:
        count = len(part.drawings)
        for d, drawing in enumerate(part.drawings):
            image = render_part(part, _vertex_blend(d, count), method)  # type: ignore[arg-type]
            np.testing.assert_array_equal(
                np.rint(image * 255).astype(np.uint8), premultiply(drawing.image)
            )


def test_training_points_select_their_drawing(tiny_artset: ArtSet) -> None:
    part = tiny_artset.mouths
    for drawing in part.drawings:
        params = NEUTRAL.copy()
        params[list(part.parameter_indices)] = drawing.training
        blend = part_blend(part, params)
        image = render_part(part, blend)
        np.testing.assert_array_equal(
            np.rint(image * 255).astype(np.uint8), premultiply(drawing.image)
        )


def test_in_betweens_differ_from_a_cross_fade(tiny_artset: ArtSet) -> None:
    part = tiny_artset.mouths
    blend = Blend(np.array([0, 2, 3]), np.array([0.4, 0.4, 0.2]), False)
    morph = render_part(part, blend, "exact")
    fade = sum(
        w * premultiply(part.drawings[i].image) / 255.0
        for i, w in zip([0, 2, 3], blend.weights, strict=True)
    )
    assert np.abs(morph - fade).mean() > 0.005
    assert np.isfinite(morph).all() and morph.min() >= 0 and morph.max() <= 1 + 1e-6


def test_tables_and_exact_agree_closely(tiny_artset: ArtSet) -> None:
    rng = np.random.default_rng(5)
    for _ in range(3):
        params = NEUTRAL.copy()
        params[3:10] = [
            rng.uniform(0.0, 0.2),
            rng.uniform(0.0, 0.2),
            rng.uniform(0.2, 0.45),
            0.3,
            0.9,
            0.2,
            0.5,
        ]
        fast = render_reference(tiny_artset, params, (320, 240), method="tables").astype(int)
        exact = render_reference(tiny_artset, params, (320, 240), method="exact").astype(int)
        assert np.abs(fast - exact).mean() < 0.5


def test_frame_shape_background_and_alpha(tiny_artset: ArtSet) -> None:
    frame = render_reference(tiny_artset, NEUTRAL, (200, 120), background=(10, 20, 30, 255))
    assert frame.shape == (120, 200, 4) and frame.dtype == np.uint8
    assert frame[0, 0].tolist() == [10, 20, 30, 255]
    assert (frame[..., 3] == 255).all()
    clear = render_reference(tiny_artset, NEUTRAL, (200, 120), background=(0, 0, 0, 0))
    assert clear[0, 0].tolist() == [0, 0, 0, 0]
    face = clear[60, 100]
    assert face[3] == 255 and (face[:3] == frame[60, 100, :3]).all()


def test_neutral_pose_centres_the_head_box(tiny_artset: ArtSet) -> None:
    x0, y0, x1, y1 = head_box(tiny_artset)
    alpha = np.logical_or.reduce([head.image[..., 3] > 0 for head in tiny_artset.heads])
    rows, cols = np.nonzero(alpha)
    assert (x0, y0, x1, y1) == (cols.min(), rows.min(), cols.max() + 1, rows.max() + 1)
    matrix = canvas_to_output(tiny_artset, NEUTRAL, (640, 480))
    np.testing.assert_allclose(matrix @ [(x0 + x1) / 2, (y0 + y1) / 2, 1.0], [320, 240], atol=1e-9)
    scale = FIT * min(640 / (x1 - x0), 480 / (y1 - y0))
    np.testing.assert_allclose(np.linalg.det(matrix[:, :2]), scale**2)


@pytest.mark.parametrize("name", ["ink", "blue", "wavy", "monster", "sketch"])
@pytest.mark.parametrize("size", [(640, 480), (480, 640), (320, 240)])
def test_whole_head_of_every_bundled_set_is_in_the_output(name: str, size: tuple[int, int]) -> None:
    """Was: the canvas fitted about the pupil midpoint, and the chin left a 640x480 frame."""
    artset = load_artset(name)
    x0, y0, x1, y1 = head_box(artset)
    corners = np.array([[x0, y0, 1], [x1, y0, 1], [x0, y1, 1], [x1, y1, 1]], dtype=float)
    points = corners @ canvas_to_output(artset, NEUTRAL, size).T
    assert (points >= 0).all() and (points[:, 0] <= size[0]).all()
    assert (points[:, 1] <= size[1]).all()
    if size != (320, 240):
        return  # one rendering per set is enough (the reference renderer is slow)
    frame = render_reference(artset, NEUTRAL, size, background=(0, 0, 0, 0))
    alpha = frame[..., 3]
    assert alpha.any() and not alpha[[0, -1]].any() and not alpha[:, [0, -1]].any()


def test_angle_turns_counter_clockwise_about_the_pupil_midpoint(tiny_artset: ArtSet) -> None:
    matrix = canvas_to_output(tiny_artset, _params(angle=0.3), (640, 480))
    mx, my = tiny_artset.layout.pupil_midpoint
    cx, cy = matrix @ [mx, my, 1.0]
    np.testing.assert_allclose(
        [cx, cy], canvas_to_output(tiny_artset, NEUTRAL, (640, 480)) @ [mx, my, 1.0], atol=1e-9
    )
    x, y = matrix @ [mx + 50, my, 1.0]
    assert x > cx and y < cy  # the viewer's right goes up
    assert np.degrees(np.arctan2(cy - y, x - cx)) == pytest.approx(np.degrees(0.3))


def test_pupil_translates_the_face_by_the_output_size(tiny_artset: ArtSet) -> None:
    base = render_reference(tiny_artset, NEUTRAL, (320, 240)).astype(int)
    moved = render_reference(
        tiny_artset, _params(pupil_x=0.5 + 0.125, pupil_y=0.45 - 0.125), (320, 240)
    ).astype(int)
    # +40 px right, -30 px up
    assert np.abs(moved[:-30, 40:] - base[30:, :-40]).max() <= 1
    assert not np.array_equal(moved, base)


def test_head_cycles_modulo_the_head_count(tiny_artset: ArtSet) -> None:
    frames = [render_reference(tiny_artset, NEUTRAL, (160, 120), head_index=n) for n in range(3)]
    assert not np.array_equal(frames[0], frames[1])
    np.testing.assert_array_equal(frames[0], frames[2])


def test_the_head_goes_over_the_parts(tiny_artset: ArtSet) -> None:
    canvas = compose_canvas(tiny_artset, NEUTRAL)
    head = premultiply(tiny_artset.heads[0].image) / 255.0
    opaque = tiny_artset.heads[0].image[..., 3] == 255
    np.testing.assert_allclose(canvas[opaque], head[opaque], atol=1e-6)
    r = tiny_artset.layout.mouth
    hole = tiny_artset.heads[0].image[r.y + r.height // 2, r.x + r.width // 2, 3]
    assert hole == 0
    part = render_part(tiny_artset.mouths, part_blend(tiny_artset.mouths, NEUTRAL))
    np.testing.assert_allclose(
        canvas[r.y + r.height // 2, r.x + r.width // 2],
        part[r.height // 2, r.width // 2],
        atol=1e-6,
    )


def test_expression_changes_the_frame(tiny_artset: ArtSet) -> None:
    base = render_reference(tiny_artset, NEUTRAL, (160, 120))
    assert not np.array_equal(
        base, render_reference(tiny_artset, _params(lip_lower=0.6, lip_upper=0.25), (160, 120))
    )
    assert not np.array_equal(
        base,
        render_reference(tiny_artset, _params(eyelid_left=0.01, eyelid_right=0.01), (160, 120)),
    )


def test_nan_parameters_render_as_neutral(tiny_artset: ArtSet) -> None:
    params = np.full(10, np.nan)
    np.testing.assert_array_equal(
        render_reference(tiny_artset, params, (64, 48)),
        render_reference(tiny_artset, NEUTRAL, (64, 48)),
    )
    with pytest.raises(ValueError, match="shape"):
        render_reference(tiny_artset, np.zeros(9), (64, 48))


def test_training_override(tiny_artset: ArtSet) -> None:
    part = tiny_artset.mouths
    swapped = part.training_points[[1, 0, 2, 3]]
    params = NEUTRAL.copy()
    params[list(part.parameter_indices)] = part.drawings[0].training
    custom = render_reference(tiny_artset, params, (160, 120), training={"mouths": swapped})
    params[list(part.parameter_indices)] = part.drawings[1].training
    assert np.array_equal(custom, render_reference(tiny_artset, params, (160, 120)))


def test_degenerate_sets_render(tmp_path: Path) -> None:
    artset = load_artset(make_tiny_artset(tmp_path / "few", mouths=2, eyes=1, heads=1))
    frame = render_reference(artset, _params(lip_lower=0.4), (160, 120))
    assert frame.shape == (120, 160, 4)


BENCH_KEYS = (
    "approx_error_px_median",
    "approx_error_px_p99",
    "mapping_us_per_query",
    "reference_ms_per_frame",
)


def test_bench_morph_prints_the_figures(tiny_bench_morph: dict[str, Any]) -> None:
    result = tiny_bench_morph
    for key in BENCH_KEYS:
        assert isinstance(result[key], float) and result[key] >= 0
    assert result["artset"] == "tiny" and result["artset_source"] == "given"
    assert (result["width"], result["height"]) == (640, 480)
    assert result["mapping_us_per_query"] < 100
    assert result["approx_error_px_median"] < 0.5


@pytest.mark.slow
def test_bench_morph_default_set(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["bench", "morph", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(BENCH_KEYS) <= set(result) and result["artset_source"] in ("installed", "generated")


def test_bench_morph_refuses_a_bad_size(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["bench", "morph", "--size", "big"]) == 2
    assert "expected WxH" in capsys.readouterr().err
