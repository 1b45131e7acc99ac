"""The room's grid renderer (``receiver.gl.GridRenderer``): one face matches the
single-face Renderer, faces drawn together are the faces drawn one by one, each stays in
its cell, the mesh density follows the cell size; and the room benchmark's window."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

pytest.importorskip("moderngl")

from inkface.protocol import NEUTRAL  # noqa: E402
from inkface.receiver import gl  # noqa: E402
from inkface.receiver.artset import load_artset  # noqa: E402
from inkface.receiver.room import grid_cells  # noqa: E402

WHITE = (255, 255, 255)


@pytest.fixture(scope="module")
def ink() -> Any:
    return load_artset("ink")


def _expression(seed: int) -> np.ndarray:
    """Parameters off neutral: eyes and mouth moved, the head turned a little."""
    rng = np.random.default_rng(seed)
    values = np.array(NEUTRAL, dtype=np.float64)
    values[2] += rng.uniform(-0.15, 0.15)  # roll
    low = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -0.3, -0.3])  # eyelids .. lip_lower
    high = np.array([0.32, 0.32, 0.8, 0.8, 1.6, 0.5, 1.0])
    values[3:] = low + rng.uniform(0.2, 0.8, 7) * (high - low)
    return values


def _grid(ctx: Any, size: tuple[int, int], artset: Any, **options: Any) -> gl.GridRenderer:
    grid = gl.GridRenderer(ctx, size, **options)
    grid.add_artset("ink", artset)
    return grid


@pytest.mark.parametrize("size", [(640, 480), (320, 240)])
@pytest.mark.parametrize("seed", [0, 1])
def test_one_face_matches_the_single_face_renderer(
    gl_context: Any, ink: Any, size: tuple[int, int], seed: int
) -> None:
    params = _expression(seed)
    with gl.Renderer(gl_context, ink, size, (*WHITE, 255)) as single:
        expected = single.render(params)[..., :3].astype(np.int16)
    with _grid(gl_context, size, ink, max_faces=1) as grid:
        frame = grid.render([gl.GridFace("ink", params, (0, 0, *size))])[..., :3]
    difference = np.abs(frame.astype(np.int16) - expected)
    # Measured (ink, wavy; 1280x720, 640x480, 320x240): mean 0.04..0.94, 99th percentile
    # 1..35: each drawing is resampled once into the output, not twice through the
    # canvas, and warped on a mesh fitted to the size shown.
    assert difference.mean() <= 1.5
    assert np.percentile(difference, 99) <= 50


def test_faces_together_are_the_faces_one_by_one(gl_context: Any, ink: Any) -> None:
    size = (640, 480)
    cells = grid_cells(4, size)
    faces = [gl.GridFace("ink", _expression(i), cell) for i, cell in enumerate(cells)]
    with _grid(gl_context, size, ink, max_faces=4) as grid:
        together = grid.render(faces).copy()
        for face in faces:
            alone = grid.render([face])
            x, y, w, h = face.cell
            assert np.array_equal(together[y : y + h, x : x + w], alone[y : y + h, x : x + w])


def test_each_face_stays_in_its_cell(gl_context: Any, ink: Any) -> None:
    size = (400, 300)
    cells = grid_cells(2, size)
    params = _expression(3)
    params[0:2] = (0.98, 0.02)  # the pupils in a corner: the head follows, out of its cell
    with _grid(gl_context, size, ink, max_faces=2, follow_head="on") as grid:
        frame = grid.render([gl.GridFace("ink", params, cells[0])])
    x, y, w, h = cells[0]
    outside = np.ones(frame.shape[:2], dtype=bool)
    outside[y : y + h, x : x + w] = False
    assert (frame[outside][:, :3] == 255).all()
    assert (frame[y : y + h, x : x + w, :3] != 255).any()


def test_follow_head_off_keeps_the_face_centred(gl_context: Any, ink: Any) -> None:
    size = (320, 240)
    params = np.array(NEUTRAL, dtype=np.float64)
    moved = params.copy()
    moved[0:2] += 0.3
    with _grid(gl_context, size, ink, max_faces=1, follow_head="off") as grid:
        still = grid.render([gl.GridFace("ink", params, (0, 0, *size))]).copy()
        shifted = grid.render([gl.GridFace("ink", moved, (0, 0, *size))])
    assert np.array_equal(still, shifted)


def test_a_background_image_fills_the_output(gl_context: Any, ink: Any) -> None:
    image = np.zeros((8, 8, 3), dtype=np.uint8)
    image[..., 0] = 200
    with _grid(gl_context, (320, 240), ink, max_faces=1, background=image) as grid:
        frame = grid.render([gl.GridFace("ink", np.array(NEUTRAL), (0, 0, 160, 120))])
    assert tuple(frame[239, 319, :3]) == (200, 0, 0)
    assert tuple(frame[0, 0, :3]) == (200, 0, 0)


def test_the_mesh_is_coarser_in_smaller_cells(gl_context: Any, ink: Any) -> None:
    with _grid(gl_context, (1280, 720), ink, max_faces=16) as grid:
        parts = grid._sets["ink"].parts
        levels = {scale: [p.level(scale) for p in parts] for scale in (3.0, 1.3, 0.38)}
    # eye_left, eye_right (split: each half the eyes' width, so coarser sooner), mouths
    assert levels == {3.0: [32, 32, 32], 1.3: [8, 8, 16], 0.38: [8, 8, 8]}


def test_head_bands_hold_every_head_pixel(ink: Any) -> None:
    bands = gl.head_bands(ink)
    height, width = ink.heads[0].image.shape[:2]
    covered = np.zeros((height, width), dtype=bool)
    for x0, y0, x1, y1 in bands:
        covered[int(y0) : int(y1), max(0, int(np.ceil(x0))) : int(x1)] = True
    for head in ink.heads:
        assert covered[head.image[..., 3] > 0].all()
    assert covered.mean() < 0.8  # the transparent corners are left out


def test_the_bench_window_is_where_every_face_streams() -> None:
    from inkface.bench.room import _window

    spans = {"p0": (1.0, 9.0), "p1": (2.5, 8.0), "p2": (1.5, 9.5)}
    assert _window(spans, 3, (0.0, 10.0)) == (2.5, 8.0)
    assert _window(spans, 4, (0.0, 10.0)) == (0.0, 10.0)  # a face never decoded


@pytest.mark.slow
def test_the_room_bench_runs_end_to_end(tmp_path: Any) -> None:
    """``inkface bench room`` in small: 2 faces (the built-in sample) and 20 simulated
    publishers through a real server; every key, and counts rather than rates."""
    pytest.importorskip("nats")
    from inkface.bench.room import KEYS, run_room
    from inkface.rooms import find_server_binary

    try:
        find_server_binary()
    except Exception:  # noqa: BLE001
        pytest.skip("no nats-server binary")
    result = run_room(2, 20, 1.5, (320, 240), tmp_path)
    assert set(KEYS) <= set(result)
    assert result["faces"] == 2 and result["publishers"] == 20
    assert set(result["participants"]) == {"p0", "p1"}
    assert result["frames_sent"] > 0
    assert result["decoded_fraction_min"] > 0.5
    assert result["publisher_msgs_sent"] > 0
    assert {"receiver", "server", "players", "publishers"} <= set(result["cpu_percent"])
