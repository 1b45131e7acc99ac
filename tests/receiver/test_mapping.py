"""Expression mapping: barycentric weights over a Delaunay triangulation of PCA-2D points."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from inkface.receiver.artset import ArtSet
from inkface.receiver.mapping import Blend, PartMapping

RNG = np.random.default_rng(7)
MOUTHS = np.array(
    [
        [0.82, 0.10, 0.15],
        [1.05, 0.06, 0.20],
        [0.80, 0.25, 0.60],
        [0.95, 0.35, 0.90],
        [0.50, 0.30, 0.40],
        [0.75, 0.02, 0.05],
    ]
)


def _check(blend: Blend, count: int) -> None:
    assert blend.indices.shape == (3,) and blend.weights.shape == (3,)
    assert ((blend.indices >= 0) & (blend.indices < count)).all()
    assert (blend.weights >= 0).all()
    assert abs(blend.weights.sum() - 1.0) < 1e-12


def test_training_points_reproduce_their_drawing() -> None:
    mapping = PartMapping(MOUTHS)
    assert mapping.mode == "delaunay" and mapping.warnings == ()
    for d, point in enumerate(MOUTHS):
        blend = mapping.blend(point)
        assert not blend.outside
        np.testing.assert_allclose(blend.dense(len(MOUTHS)), np.eye(len(MOUTHS))[d], atol=1e-12)


def test_the_generated_sets_vertices_reproduce(tiny_artset: ArtSet) -> None:
    for part in tiny_artset.parts:
        for d, drawing in enumerate(part.drawings):
            dense = part.mapping.dense_weights(drawing.training)
            assert dense[d] == pytest.approx(1.0, abs=1e-12)


def test_standardisation_and_pca_are_kept() -> None:
    mapping = PartMapping(MOUTHS)
    np.testing.assert_allclose(mapping.mean, MOUTHS.mean(axis=0))
    np.testing.assert_allclose(mapping.scale, MOUTHS.std(axis=0))
    np.testing.assert_allclose(mapping.axes @ mapping.axes.T, np.eye(2), atol=1e-12)
    np.testing.assert_allclose(mapping.project(MOUTHS), mapping.points)


def test_units_do_not_matter() -> None:
    """Standardising first: rescaling one parameter (and the queries) changes nothing."""
    scale = np.array([10.0, 1.0, 0.1])
    plain, scaled = PartMapping(MOUTHS), PartMapping(MOUTHS * scale)
    for query in RNG.uniform(-0.5, 1.5, size=(200, 3)):
        np.testing.assert_allclose(
            plain.dense_weights(query), scaled.dense_weights(query * scale), atol=1e-9
        )


def test_weights_are_valid_everywhere_including_far_outside() -> None:
    mapping = PartMapping(MOUTHS)
    queries = np.concatenate([RNG.uniform(-1, 2, (3000, 3)), RNG.normal(0, 1e6, (200, 3))])
    for query in queries:
        _check(mapping.blend(query), len(MOUTHS))
    indices, weights, outside = mapping.blend_many(queries)
    assert (weights >= 0).all() and np.allclose(weights.sum(axis=1), 1, atol=1e-12)
    assert outside[-200:].all()


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=3, max_size=3),
)
def test_any_query_gives_a_valid_blend(query: list[float]) -> None:
    mapping = PartMapping(MOUTHS)
    blend = mapping.blend(np.array(query))
    _check(blend, len(MOUTHS))


def test_scalar_and_vectorised_queries_agree() -> None:
    mapping = PartMapping(MOUTHS)
    queries = RNG.uniform(-0.5, 1.5, (2000, 3))
    indices, weights, outside = mapping.blend_many(queries)
    for n, query in enumerate(queries):
        blend = mapping.blend(query)
        assert blend.outside == outside[n]
        np.testing.assert_allclose(
            blend.dense(6), np.bincount(indices[n], weights[n], 6), atol=1e-12
        )


def _to_physical(mapping: PartMapping, point2d: np.ndarray) -> np.ndarray:
    """A physical query that projects to ``point2d`` (axes are orthonormal rows)."""
    return mapping.mean + (point2d @ mapping.axes) * mapping.scale


def test_continuity_across_every_shared_delaunay_edge() -> None:
    mapping = PartMapping(MOUTHS)
    edges: dict[tuple[int, int], int] = {}
    for tri in mapping.triangles:
        for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            key = (int(min(a, b)), int(max(a, b)))
            edges[key] = edges.get(key, 0) + 1
    shared = [edge for edge, n in edges.items() if n == 2]
    assert shared
    for a, b in shared:
        pa, pb = mapping.points[a], mapping.points[b]
        direction = pb - pa
        normal = np.array([-direction[1], direction[0]]) / np.linalg.norm(direction)
        for t in (0.2, 0.5, 0.8):
            on_edge = pa + t * direction
            for eps in (1e-4, 1e-7):
                one = mapping.dense_weights(_to_physical(mapping, on_edge + eps * normal))
                two = mapping.dense_weights(_to_physical(mapping, on_edge - eps * normal))
                assert np.abs(one - two).max() < 50 * eps
                assert one[a] + one[b] > 1 - 50 * eps  # on the edge only its ends are blended


def test_outside_maps_to_the_nearest_hull_point() -> None:
    mapping = PartMapping(MOUTHS)
    hull = set()
    for tri in mapping.triangles:
        for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            hull ^= {(int(min(a, b)), int(max(a, b)))}
    assert len(hull) >= 3
    for a, b in hull:  # just outside each hull edge, 30% of the way along it
        pa, pb = mapping.points[a], mapping.points[b]
        direction = pb - pa
        normal = np.array([-direction[1], direction[0]]) / np.linalg.norm(direction)
        centre = mapping.points.mean(axis=0)
        if np.dot(pa - centre, normal) < 0:
            normal = -normal
        on_edge = pa + 0.3 * direction
        inside = mapping.dense_weights(_to_physical(mapping, on_edge - 1e-9 * normal))
        blend = mapping.blend(_to_physical(mapping, on_edge + 1e-3 * normal))
        far = mapping.dense_weights(_to_physical(mapping, on_edge + 1e-3 * normal))
        assert blend.outside
        assert (blend.weights > 0).sum() <= 2
        np.testing.assert_allclose(far, inside, atol=1e-6)
        assert far[a] == pytest.approx(0.7, abs=1e-6) and far[b] == pytest.approx(0.3, abs=1e-6)


def test_far_away_queries_snap_to_a_vertex_or_edge() -> None:
    mapping = PartMapping(MOUTHS)
    for direction in RNG.normal(size=(100, 3)):
        blend = mapping.blend(mapping.mean + 1e5 * direction)
        assert blend.outside and (blend.weights > 1e-12).sum() <= 2


@pytest.mark.parametrize(
    ("points", "mode"),
    [
        (MOUTHS[:1], "nearest"),
        (MOUTHS[:2], "linear"),
        (np.array([[0.1, 0.1, 0.1], [0.2, 0.2, 0.2], [0.4, 0.4, 0.4], [0.3, 0.3, 0.3]]), "linear"),
        (np.array([[0.5, 0.5, 0.5]] * 4), "nearest"),
        (np.concatenate([MOUTHS[:3], MOUTHS[:3]]), "delaunay"),
    ],
    ids=["one", "two", "collinear", "all-duplicates", "duplicated-triangle"],
)
def test_degenerate_sets_fall_back_without_crashing(points: np.ndarray, mode: str) -> None:
    mapping = PartMapping(points, log_warnings=False)
    assert mapping.mode == mode and mapping.warnings
    for query in np.concatenate([RNG.uniform(-1, 2, (300, 3)), points]):
        _check(mapping.blend(query), len(points))


def test_linear_fallback_interpolates_between_neighbours() -> None:
    points = np.array([[0.0, 0.0, 0.0], [2.0, 2.0, 2.0], [1.0, 1.0, 1.0]])
    mapping = PartMapping(points, log_warnings=False)
    np.testing.assert_allclose(
        mapping.dense_weights([0.25, 0.25, 0.25]), [0.75, 0.0, 0.25], atol=1e-12
    )
    np.testing.assert_allclose(mapping.dense_weights([1.5, 1.5, 1.5]), [0.0, 0.5, 0.5], atol=1e-12)
    beyond = mapping.blend([5.0, 5.0, 5.0])
    assert beyond.outside and beyond.dense(3)[1] == pytest.approx(1.0)
    assert not mapping.blend([1.5, 1.5, 1.5]).outside


def test_degenerate_warning_is_logged(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level("WARNING"):
        PartMapping(MOUTHS[:2], ("a", "b"))
    assert "2 drawing(s)" in caplog.text


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="finite"):
        PartMapping(np.array([[0.0, np.nan, 1.0], [1, 2, 3], [4, 5, 6]]))
    with pytest.raises(ValueError, match="query has 2 values"):
        PartMapping(MOUTHS).blend_many(np.zeros((1, 2)))


def test_blend_others_lists_the_other_drawings() -> None:
    blend = Blend(np.array([4, 1, 1]), np.array([0.6, 0.4, 0.0]), False)
    assert blend.others(0) == [(1, 0.4), (1, 0.0)]
    assert blend.others(1) == [(4, 0.6)]


def test_a_query_costs_well_under_a_tenth_of_a_millisecond() -> None:
    mapping = PartMapping(MOUTHS)
    queries = RNG.uniform(0, 1.5, (3000, 3))
    for query in queries[:100]:
        mapping.blend(query)
    start = time.perf_counter()
    for query in queries:
        mapping.blend(query)
    per_query = (time.perf_counter() - start) / len(queries)
    assert per_query < 100e-6, f"{per_query * 1e6:.1f} us per query"
