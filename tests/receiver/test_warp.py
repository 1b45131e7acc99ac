"""Beier–Neely warping, the warp tables (the paper's fast path) and their disk cache."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from inkface.protocol import cache_dir
from inkface.receiver import warp
from inkface.receiver.artset import ArtSet
from inkface.receiver.warp import (
    WarpParams,
    WarpTables,
    approximation_errors,
    barycentric_grid,
    beier_neely,
    mesh_field,
    mesh_grid,
    polymorph_lines,
)

RNG = np.random.default_rng(3)
POINTS = RNG.uniform(-20, 220, size=(500, 2))


def _similarity(
    angle: float, scale: float, shift: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    c, s = np.cos(angle), np.sin(angle)
    return scale * np.array([[c, -s], [s, c]]), np.array(shift)


def test_identity_when_the_lines_do_not_move(tiny_artset: ArtSet) -> None:
    for part in tiny_artset.parts:
        for lines in part.lines:
            np.testing.assert_allclose(beier_neely(POINTS, lines, lines), POINTS, atol=1e-9)


@pytest.mark.parametrize("similarity", [True, False])
def test_one_line_pair_is_a_similarity_transform(similarity: bool) -> None:
    source = np.array([[[30.0, 40.0], [90.0, 55.0]]])
    scale = 1.7 if similarity else 1.0  # the 1992 form only keeps rigid maps rigid
    matrix, shift = _similarity(0.4, scale, (12.0, -7.0))
    dest = source @ matrix.T + shift
    mapped = beier_neely(POINTS, dest, source, WarpParams(similarity=similarity))
    expected = (POINTS - shift) @ np.linalg.inv(matrix).T
    np.testing.assert_allclose(mapped, expected, atol=1e-9)


def test_several_lines_moved_by_one_similarity_give_that_similarity() -> None:
    source = RNG.uniform(0, 100, size=(5, 2, 2))
    matrix, shift = _similarity(-0.3, 0.8, (5.0, 9.0))
    dest = source @ matrix.T + shift
    mapped = beier_neely(POINTS, dest, source)
    np.testing.assert_allclose(mapped, (POINTS - shift) @ np.linalg.inv(matrix).T, atol=1e-8)


def test_points_on_a_line_follow_it() -> None:
    source = np.array([[[10.0, 10.0], [60.0, 10.0]], [[10.0, 80.0], [60.0, 95.0]]])
    dest = source + np.array([[[0.0, 5.0], [0.0, 5.0]], [[3.0, 0.0], [3.0, 0.0]]])
    ends = dest.reshape(-1, 2)
    mapped = beier_neely(ends, dest, source, WarpParams(a=1e-6))
    np.testing.assert_allclose(mapped, source.reshape(-1, 2), atol=1e-3)


def test_zero_length_lines_and_empty_line_sets_are_guarded() -> None:
    good = np.array([[[10.0, 10.0], [60.0, 10.0]]])
    point = np.array([[[20.0, 20.0], [20.0, 20.0]]])
    both = np.concatenate([good, point])
    shifted = both + 3.0
    mapped = beier_neely(POINTS, shifted, both)
    assert np.isfinite(mapped).all()
    np.testing.assert_allclose(mapped, beier_neely(POINTS, shifted[:1], both[:1]))
    np.testing.assert_array_equal(beier_neely(POINTS, point, point + 5), POINTS)  # no usable line
    np.testing.assert_array_equal(
        beier_neely(POINTS, np.zeros((0, 2, 2)), np.zeros((0, 2, 2))), POINTS
    )


def test_leading_axes_broadcast() -> None:
    source = RNG.uniform(0, 100, size=(3, 2, 2))
    dests = source[None] + RNG.normal(0, 3, size=(4, 3, 2, 2))
    batch = beier_neely(POINTS, dests, source[None])
    for n in range(4):
        np.testing.assert_allclose(batch[n], beier_neely(POINTS, dests[n], source))


def test_polymorph_lines_is_the_barycentric_mix(tiny_artset: ArtSet) -> None:
    lines = tiny_artset.mouths.lines
    mixed = polymorph_lines(lines, [0, 2, 3], [0.2, 0.5, 0.3])
    np.testing.assert_allclose(mixed, 0.2 * lines[0] + 0.5 * lines[2] + 0.3 * lines[3], rtol=1e-6)


def test_mesh_grid_covers_the_drawing() -> None:
    grid = mesh_grid((160, 72), (32, 32))
    assert grid.shape == (33, 33, 2) and grid.dtype == np.float32
    assert tuple(grid[0, 0]) == (0, 0) and tuple(grid[-1, -1]) == (160, 72)
    assert tuple(grid[2, 3]) == pytest.approx((3 * 5.0, 2 * 72 / 32))


def test_mesh_field_is_exact_for_affine_fields_and_at_vertices() -> None:
    size = (100, 60)
    grid = mesh_grid(size, (8, 10)).astype(np.float64)
    affine = grid @ np.array([[0.3, -1.2], [2.0, 0.5]]) + np.array([4.0, -1.0])
    points = RNG.uniform(0, 1, size=(300, 2)) * size
    expected = points @ np.array([[0.3, -1.2], [2.0, 0.5]]) + np.array([4.0, -1.0])
    np.testing.assert_allclose(mesh_field(affine, size, points), expected, atol=1e-9)
    values = RNG.normal(size=(9, 11, 3))
    np.testing.assert_allclose(
        mesh_field(values, size, grid.reshape(-1, 2)), values.reshape(-1, 3), atol=1e-12
    )
    assert mesh_field(values, size).shape == (60, 100, 3)


def test_mesh_field_splits_cells_along_the_top_left_diagonal() -> None:
    values = np.zeros((2, 2, 1))
    values[0, 1] = 1.0  # top-right vertex only
    # below the diagonal (lower-left triangle: v00, v11, v10) the top-right vertex has no say
    assert mesh_field(values, (10, 10), np.array([[2.0, 8.0]]))[0, 0] == pytest.approx(0.0)
    assert mesh_field(values, (10, 10), np.array([[8.0, 2.0]]))[0, 0] == pytest.approx(0.6)


def test_tables_shapes_and_conventions(tiny_artset: ArtSet) -> None:
    part = tiny_artset.mouths
    tables = WarpTables.build(part, grid=(16, 20), alphas=9, cache=False)
    count = len(part.drawings)
    assert tables.grid.shape == (17, 21, 2)
    assert tables.offsets.shape == (count, count, 9, 17, 21, 2)
    assert tables.offsets.dtype == np.float32 and tables.size == part.size
    np.testing.assert_allclose(tables.alphas, np.linspace(0, 1, 9))
    assert not tables.offsets[np.arange(count), np.arange(count)].any()
    assert not tables.offsets[:, :, 0].any()  # alpha 0 is the identity
    tris = tables.triangles()
    assert tris.shape == (2 * 16 * 20, 3) and tris.dtype == np.int32
    assert tris[:2].tolist() == [[0, 1, 22], [0, 22, 21]]


def test_table_entries_are_the_directed_two_way_warps(tiny_artset: ArtSet) -> None:
    part = tiny_artset.eyes
    tables = WarpTables.build(part, grid=(8, 8), alphas=5, cache=False)
    lines = part.lines.astype(np.float64)
    vertices = tables.grid.reshape(-1, 2)
    for i, j, m in ((0, 1, 4), (1, 0, 4), (2, 0, 2)):
        alpha = tables.alphas[m]
        dest = (1 - alpha) * lines[i] + alpha * lines[j]
        expected = beier_neely(vertices, dest, lines[i]) - vertices
        np.testing.assert_allclose(tables.offsets[i, j, m].reshape(-1, 2), expected, atol=1e-4)
    assert not np.allclose(tables.offsets[0, 1, 4], tables.offsets[1, 0, 4])  # directed


def test_offsets_interpolate_between_stored_alphas(tiny_artset: ArtSet) -> None:
    tables = WarpTables.build(tiny_artset.mouths, alphas=5, cache=False)
    stored = tables.offsets[1, 2]
    np.testing.assert_allclose(tables.offset(1, 2, 0.5), stored[2], atol=1e-6)
    np.testing.assert_allclose(
        tables.offset(1, 2, 0.6), 0.6 * stored[2] + 0.4 * stored[3], atol=1e-5
    )
    np.testing.assert_allclose(tables.offset(1, 2, 1.7), stored[4], atol=1e-6)
    summed = tables.texcoord_offsets(1, [(2, 0.5), (3, 0.25), (1, 0.9), (0, 0.0)])
    np.testing.assert_allclose(summed, stored[2] + tables.offsets[1, 3, 1], atol=1e-5)
    assert summed.dtype == np.float32
    np.testing.assert_array_equal(tables.texcoord_offsets(0, [(1, 0.0), (2, 0.0)]), 0)
    np.testing.assert_allclose(tables.texcoords(1, [(2, 0.5)]), tables.grid + stored[2], atol=1e-5)


def test_a_two_way_blend_at_a_stored_alpha_is_exact_at_the_vertices(tiny_artset: ArtSet) -> None:
    part = tiny_artset.mouths
    tables = WarpTables.build(part, cache=False)
    lines = part.lines.astype(np.float64)
    vertices = tables.grid.reshape(-1, 2).astype(np.float64)
    dest = polymorph_lines(lines, [0, 1], [0.75, 0.25])
    exact = beier_neely(vertices, dest, lines[0])
    approx = tables.texcoords(0, [(1, 0.25)]).reshape(-1, 2)
    np.testing.assert_allclose(approx, exact, atol=1e-3)


def test_the_fast_path_approximates_the_three_way_warp(tiny_artset: ArtSet) -> None:
    for part in tiny_artset.parts:
        tables = WarpTables.build(part, cache=False)
        errors = approximation_errors(tables, part.lines, part.mapping.triangles, steps=5, stride=4)
        assert errors.size and np.isfinite(errors).all()
        assert np.median(errors) < 0.5, part.name
        assert np.percentile(errors, 99) < 6.0, part.name


def test_barycentric_grid() -> None:
    grid = barycentric_grid(4)
    assert grid.shape == (15, 3) and np.allclose(grid.sum(axis=1), 1) and (grid >= 0).all()


def test_tables_are_cached_on_disk_atomically(
    tiny_artset: ArtSet, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir("warp") == tmp_path / "xdg" / "inkface" / "warp"
    warp._MEMORY.clear()
    first = WarpTables.build(tiny_artset.eyes, grid=(8, 8), alphas=3)
    files = list((tmp_path / "xdg" / "inkface" / "warp").iterdir())
    assert [f.name for f in files] == [f"warp-{first.key}.npz"]
    warp._MEMORY.clear()
    again = WarpTables.build(tiny_artset.eyes, grid=(8, 8), alphas=3)
    assert again is not first and again.key == first.key
    np.testing.assert_array_equal(again.offsets, first.offsets)
    assert WarpTables.build(tiny_artset.eyes, grid=(8, 8), alphas=3) is again  # memory
    other = WarpTables.build(tiny_artset.eyes, grid=(8, 8), alphas=4)
    assert other.key != first.key
    assert (
        WarpTables.build(tiny_artset.eyes, grid=(8, 8), alphas=3, params=WarpParams(a=2.0)).key
        != first.key
    )


def test_a_corrupt_cache_file_is_rebuilt(tiny_artset: ArtSet, tmp_path: Path) -> None:
    warp._MEMORY.clear()
    first = WarpTables.build(tiny_artset.mouths, grid=(4, 4), alphas=3, cache=tmp_path)
    (tmp_path / f"warp-{first.key}.npz").write_bytes(b"not an npz")
    warp._MEMORY.clear()
    again = WarpTables.build(tiny_artset.mouths, grid=(4, 4), alphas=3, cache=tmp_path)
    np.testing.assert_array_equal(again.offsets, first.offsets)


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write anywhere")
def test_an_unwritable_cache_is_not_fatal(tiny_artset: ArtSet, tmp_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    warp._MEMORY.clear()
    tables = WarpTables.build(tiny_artset.mouths, grid=(4, 4), alphas=3, cache=locked / "sub")
    assert tables.offsets.shape[0] == 4


def test_a_cache_path_that_is_a_file_is_not_fatal(tiny_artset: ArtSet, tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    warp._MEMORY.clear()
    tables = WarpTables.build(tiny_artset.mouths, grid=(4, 4), alphas=3, cache=blocker)
    assert tables.offsets.shape[0] == 4
    assert list(tmp_path.iterdir()) == [blocker]
