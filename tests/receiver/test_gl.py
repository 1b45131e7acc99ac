"""The GL renderer against the numpy reference, on a real EGL context (llvmpipe in CI)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from inkface.protocol import NEUTRAL, PARAMETERS
from inkface.receiver.artset import ArtSet
from inkface.receiver.reference import render_reference

gl = pytest.importorskip("inkface.receiver.gl")

LOW = np.array([p.low for p in PARAMETERS])
HIGH = np.array([p.high for p in PARAMETERS])

# Measured on llvmpipe (LLVM 15, 2 cores) with the tiny art set: mean |GL - reference|
# ~0.01-0.02 levels per channel, maximum 2 levels (RGBA8 canvas, 8-bit sub-texel
# weights). The contract is a mean <= 2; these bounds are tighter so that a convention
# slip (a half-pixel shift, a flipped row order, straight-alpha filtering) fails loudly.
MEAN_BOUND = 0.25
MAX_BOUND = 6


def _cases() -> list[tuple[str, np.ndarray]]:
    rng = np.random.default_rng(42)
    cases = [("neutral", NEUTRAL.copy())]
    for k in range(5):
        params = LOW + rng.random(10) * (HIGH - LOW)
        params[0:2] = 0.5 + (rng.random(2) - 0.5) * 0.3  # keep the face mostly on screen
        cases.append((f"random{k}", params))
    extreme = HIGH.copy()
    extreme[0:3] = (0.62, 0.38, -0.7)  # far outside every hull, rolled the other way
    cases.append(("extreme", extreme))
    nan = NEUTRAL.copy()
    nan[[3, 7, 9]] = np.nan  # untracked values render as neutral
    cases.append(("nan", nan))
    return cases


def _diff(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, int]:
    d = np.abs(a.astype(np.int16) - b.astype(np.int16))
    return d.reshape(-1, d.shape[-1]).mean(axis=0), int(d.max())


@pytest.fixture()
def renderer(gl_context: Any, tiny_artset: ArtSet) -> Any:
    r = gl.Renderer(gl_context, tiny_artset)
    yield r
    r.release()


@pytest.mark.parametrize(("name", "params"), _cases(), ids=[c[0] for c in _cases()])
def test_matches_reference(
    renderer: Any, tiny_artset: ArtSet, name: str, params: np.ndarray
) -> None:
    for frame_index in (0, 1):  # both heads
        frame = renderer.render(params, frame_index)
        assert frame.shape == (480, 640, 4) and frame.dtype == np.uint8
        reference = render_reference(tiny_artset, params, head_index=frame_index, method="tables")
        mean, worst = _diff(frame, reference)
        assert (mean <= MEAN_BOUND).all(), f"{name}: mean |GL - reference| per channel {mean}"
        assert worst <= MAX_BOUND, f"{name}: max |GL - reference| = {worst}"


def test_frame_shows_the_face(renderer: Any) -> None:
    """Not just a background: the face covers a good part of the frame and is centred."""
    frame = renderer.render(NEUTRAL, 0)
    drawn = (frame[..., :3] != 255).any(axis=2)
    assert 0.15 < drawn.mean() < 0.8
    rows, cols = np.nonzero(drawn)
    assert abs(cols.mean() - 320) < 40 and abs(rows.mean() - 240) < 60
    assert (frame[..., 3] == 255).all()


def test_other_sizes_match_reference(gl_context: Any, tiny_artset: ArtSet) -> None:
    params = NEUTRAL.copy()
    params[[2, 7, 9]] = (0.3, 1.2, 0.5)
    for size in [(320, 240), (333, 250), (200, 400)]:
        with gl.Renderer(gl_context, tiny_artset, size=size) as r:
            frame = r.render(params, 1)
        assert frame.shape == (size[1], size[0], 4)
        mean, worst = _diff(frame, render_reference(tiny_artset, params, size=size, head_index=1))
        assert (mean <= MEAN_BOUND).all() and worst <= MAX_BOUND, (size, mean, worst)


def test_deterministic(gl_context: Any, tiny_artset: ArtSet, renderer: Any) -> None:
    cases = [p for _, p in _cases()]
    first = [renderer.render(p, i).copy() for i, p in enumerate(cases)]
    again = [renderer.render(p, i) for i, p in enumerate(cases)]
    reverse = [renderer.render(p, i) for i, p in reversed(list(enumerate(cases)))][::-1]
    with gl.Renderer(gl_context, tiny_artset) as other:
        fresh = [other.render(p, i) for i, p in enumerate(cases)]
    for a, b, c, d in zip(first, again, reverse, fresh, strict=True):
        assert np.array_equal(a, b) and np.array_equal(a, c) and np.array_equal(a, d)


def test_heads_cycle_per_frame(renderer: Any, tiny_artset: ArtSet) -> None:
    assert len(tiny_artset.heads) == 2 and renderer.heads == 2
    f0, f1, f2, f3 = (renderer.render(NEUTRAL, i).copy() for i in range(4))
    assert np.array_equal(f0, f2) and np.array_equal(f1, f3)
    assert not np.array_equal(f0, f1)


def test_parameters_move_the_face(renderer: Any) -> None:
    base = renderer.render(NEUTRAL, 0).copy()
    for index, value in [(0, 0.6), (2, 0.4), (3, 0.01), (9, 0.8)]:
        params = NEUTRAL.copy()
        params[index] = value
        assert not np.array_equal(renderer.render(params, 0), base), PARAMETERS[index].name


def test_out_buffer_is_filled_in_place(renderer: Any) -> None:
    out = np.zeros((480, 640, 4), np.uint8)
    result = renderer.render(NEUTRAL, 0, out=out)
    assert result is out
    assert np.array_equal(out, renderer.render(NEUTRAL, 0))
    with pytest.raises(ValueError, match="C-contiguous"):
        renderer.render(NEUTRAL, 0, out=np.zeros((480, 640, 3), np.uint8))
    with pytest.raises(ValueError, match="shape"):
        renderer.render(np.zeros(9), 0)


def test_render_makes_no_gl_objects(
    renderer: Any, gl_context: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Every GL object is made up front: a frame only uploads vertex data and draws."""
    renderer.render(NEUTRAL, 0)

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("render() created a GL object")

    for name in ("buffer", "texture", "texture_array", "framebuffer", "renderbuffer",
                 "vertex_array", "simple_vertex_array", "program", "sampler"):  # fmt: skip
        monkeypatch.setattr(gl_context, name, refuse)
    for frame_index, (_, params) in enumerate(_cases()):
        renderer.render(params, frame_index)


def test_timings_are_reported(renderer: Any) -> None:
    timings: dict[str, float] = {}
    frame = renderer.render(NEUTRAL, 0, timings=timings)
    assert set(timings) == {"cpu", "upload", "draw", "readback"}
    assert all(v >= 0 for v in timings.values())
    assert np.array_equal(frame, renderer.render(NEUTRAL, 0))


def test_background_colour_and_alpha(gl_context: Any, tiny_artset: ArtSet) -> None:
    params = NEUTRAL.copy()
    for background in [(30, 60, 90, 255), (200, 100, 50, 128), (0, 0, 0, 0)]:
        with gl.Renderer(gl_context, tiny_artset, background=background) as r:
            frame = r.render(params, 0)
        reference = render_reference(tiny_artset, params, background=background)
        assert np.abs(frame[0, 0].astype(int) - reference[0, 0]).max() <= 1  # 8-bit un-premultiply

        # Compare premultiplied: a see-through background un-premultiplies an 8-bit
        # frame, so a pixel of alpha 1..3 has coarse straight colours (in both).
        def premultiplied(image: np.ndarray) -> np.ndarray:
            return image[..., :3].astype(float) * image[..., 3:4] / 255.0

        d = np.abs(premultiplied(frame) - premultiplied(reference))
        assert d.mean() <= MEAN_BOUND and d.max() <= MAX_BOUND, (background, d.mean(), d.max())
        assert np.abs(frame[..., 3].astype(int) - reference[..., 3]).max() <= MAX_BOUND
    with gl.Renderer(gl_context, tiny_artset, background=(10, 20, 30)) as r:
        assert tuple(r.render(params, 0)[5, 5]) == (10, 20, 30, 255)


def test_background_image(gl_context: Any, tiny_artset: ArtSet) -> None:
    image = np.zeros((48, 64, 3), np.uint8)
    image[:, :32] = (255, 0, 0)
    image[:, 32:] = (0, 0, 255)
    with gl.Renderer(gl_context, tiny_artset, size=(640, 480), background=image) as r:
        frame = r.render(NEUTRAL, 0)
    assert tuple(frame[10, 10]) == (255, 0, 0, 255)  # stretched 10x: corners keep their colour
    assert tuple(frame[470, 630]) == (0, 0, 255, 255)
    with_white = render_reference(tiny_artset, NEUTRAL)
    face = with_white[..., 3] == 255
    centre = (slice(200, 280), slice(280, 360))
    assert face[centre].all()
    assert (
        np.abs(frame[centre].astype(int) - with_white[centre]).max() <= MAX_BOUND
    )  # the face covers it


def test_training_points_replace_the_defaults(gl_context: Any, tiny_artset: ArtSet) -> None:
    mouths = tiny_artset.mouths.training_points.copy()
    mouths[[0, 2]] = mouths[[2, 0]]  # swap "neutral" and "open": a neutral face opens its mouth
    training = {"mouths": mouths}
    with gl.Renderer(gl_context, tiny_artset, training=training) as r:
        frame = r.render(NEUTRAL, 0)
    reference = render_reference(tiny_artset, NEUTRAL, training=training)
    mean, worst = _diff(frame, reference)
    assert (mean <= MEAN_BOUND).all() and worst <= MAX_BOUND
    assert np.abs(frame.astype(int) - render_reference(tiny_artset, NEUTRAL)).mean() > 0.1
    with pytest.raises(gl.RendererError, match="shape"):
        gl.Renderer(gl_context, tiny_artset, training={"eyes": np.zeros((2, 4))})
    with pytest.raises(gl.RendererError, match="unknown part"):
        gl.Renderer(gl_context, tiny_artset, training={"nose": np.zeros((2, 4))})


def test_bad_settings(gl_context: Any, tiny_artset: ArtSet) -> None:
    with pytest.raises(gl.RendererError, match="output size"):
        gl.Renderer(gl_context, tiny_artset, size=(0, 480))
    with pytest.raises(gl.RendererError, match="background colour"):
        gl.Renderer(gl_context, tiny_artset, background=(300, 0, 0))
    with pytest.raises(gl.RendererError, match="background image"):
        gl.Renderer(gl_context, tiny_artset, background=np.zeros((4, 4), np.uint8))


def test_release_is_idempotent(gl_context: Any, tiny_artset: ArtSet) -> None:
    r = gl.Renderer(gl_context, tiny_artset)
    r.render(NEUTRAL, 0)
    r.release()
    r.release()
    with pytest.raises(gl.RendererError, match="after release"):
        r.render(NEUTRAL, 0)


def test_strip_indices_make_the_tables_triangles(tiny_artset: ArtSet) -> None:
    from inkface.receiver.warp import WarpTables

    rows, cols = 5, 7
    strip = gl.strip_indices(rows, cols)
    triangles = set()
    for run in np.split(strip, np.nonzero(strip == gl.RESTART)[0]):
        run = run[run != gl.RESTART]
        for k in range(len(run) - 2):
            triangles.add(frozenset(int(v) for v in run[k : k + 3]))
    tables = WarpTables.from_lines(
        tiny_artset.mouths.lines, tiny_artset.mouths.size, grid=(rows, cols), cache=False
    )
    expected = {frozenset(int(v) for v in tri) for tri in tables.triangles()}
    assert triangles == expected


def test_degenerate_sets_match_reference(gl_context: Any, tmp_path: Any) -> None:
    """One mouth, two eyes, one head: the mapping's fallbacks render like the reference."""
    from inkface.receiver.artset import load_artset
    from inkface.receiver.synthetic import make_tiny_artset

    artset = load_artset(make_tiny_artset(tmp_path / "few", mouths=1, eyes=2, heads=1))
    with gl.Renderer(gl_context, artset, size=(320, 240)) as r:
        assert r.heads == 1
        for frame_index, (name, params) in enumerate(_cases()):
            frame = r.render(params, frame_index)
            reference = render_reference(artset, params, size=(320, 240), head_index=frame_index)
            mean, worst = _diff(frame, reference)
            assert (mean <= MEAN_BOUND).all() and worst <= MAX_BOUND, (name, mean, worst)


def test_matches_reference_on_bundled_art(gl_context: Any) -> None:
    """Real drawings (512x512 canvas, feathered heads) at the default 640x480.

    One set: building a set's warp tables takes seconds (bench render covers the rest).
    """
    from inkface.receiver.artset import installed_artsets, load_artset

    names = installed_artsets()
    if not names:
        pytest.skip("no bundled art set installed")
    artset = load_artset(names[0])
    _, params = _cases()[1]
    with gl.Renderer(gl_context, artset) as r:
        frame = r.render(params, 1)
    mean, worst = _diff(frame, render_reference(artset, params, head_index=1))
    assert (mean <= MEAN_BOUND).all() and worst <= MAX_BOUND, (names[0], mean, worst)


@pytest.mark.parametrize("offset", [-0.001, -0.0003, 0.0003, 0.001])
def test_canvas_outline_follows_the_reference_rule(
    gl_context: Any, tiny_artset: ArtSet, offset: float
) -> None:
    """A pixel centre 0.001 px outside/inside the canvas edge: in or out as in the reference.

    (The rasteriser alone snaps edges to its sub-pixel grid and takes the outside ones in.)
    """
    import dataclasses

    from inkface.receiver.artset import Head
    from inkface.receiver.reference import FIT

    opaque = tiny_artset.heads[0].image.copy()
    opaque[..., :3] = (20, 120, 40)
    opaque[..., 3] = 255
    artset = dataclasses.replace(tiny_artset, heads=(Head("opaque", opaque),))
    width, height = 640, 480
    # an opaque head's box is the canvas: the canvas is centred, FIT of the output
    scale = FIT * min(width / artset.meta.canvas[0], height / artset.meta.canvas[1])
    edge = 100.5 - offset  # where the canvas's left edge lands on the output, pixels
    params = NEUTRAL.copy()
    centred = width / 2 - scale * artset.meta.canvas[0] / 2  # the left edge at neutral
    params[0] = artset.layout.neutral_pupil[0] + (edge - centred) / width
    with gl.Renderer(gl_context, artset) as r:
        frame = r.render(params, 0)
    reference = render_reference(artset, params)
    inside = offset > 0  # the edge lands left of the pixel centre 100.5
    assert (tuple(reference[240, 100, :3]) == (20, 120, 40)) == inside
    mean, worst = _diff(frame, reference)
    assert worst <= MAX_BOUND, (offset, worst)


def test_an_output_larger_than_the_context_can_draw_is_one_clear_error(
    gl_context: object, tiny_artset: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A GL whose framebuffers are smaller than the output (a small GPU; llvmpipe says
    16384) refuses it by name before making any GL object (issue 22)."""
    from dataclasses import replace

    real = gl.render_limits(gl_context)  # type: ignore[arg-type]
    monkeypatch.setattr(gl, "render_limits", lambda ctx: replace(real, max_renderbuffer_size=512))
    with pytest.raises(
        gl.RendererError, match=r"output size 640x480 is larger than .* at most 512"
    ):
        gl.Renderer(gl_context, tiny_artset, size=(640, 480))  # type: ignore[arg-type]
    gl.Renderer(gl_context, tiny_artset, size=(320, 240)).release()  # type: ignore[arg-type]
