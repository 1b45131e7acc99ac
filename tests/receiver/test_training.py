"""Per-user training: profile file, frame proposal, applying, leave-one-out (pure parts)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from inkface.receiver.artset import ArtSet
from inkface.receiver.training import (
    TrainingError,
    TrainingPick,
    TrainingProfile,
    apply_training,
    evaluate,
    load_training,
    propose_frames,
    save_training,
    shifted_default,
)


def _profile() -> TrainingProfile:
    return TrainingProfile(
        artset="tiny",
        source="me.mp4",
        fps=30.0,
        picks=(
            TrainingPick("mouths", "smile", 12, (1.0, 0.05, 0.1), "auto"),
            TrainingPick("eyes", "closed", None, (0.01, 0.01, 0.27, 0.27), "shifted"),
        ),
    )


def test_profile_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "me.json"
    save_training(path, _profile())
    assert load_training(path) == _profile()
    assert json.loads(path.read_text())["format"] == "inkface-training"
    assert not list(tmp_path.glob(".*tmp"))  # the temp file was renamed away


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{", "not a readable training profile"),
        ('{"format": "other"}', "not an inkface training profile"),
        ('{"format": "inkface-training", "version": 9}', "version 9"),
        ('{"format": "inkface-training", "version": 1, "artset": "a"}', "malformed"),
        (
            '{"format": "inkface-training", "version": 1, "artset": "a", "picks": '
            '[{"part": "nose", "drawing": "x", "frame": 1, "training": [1]}]}',
            "unknown part 'nose'",
        ),
    ],
)
def test_bad_profiles_are_refused_by_name(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(TrainingError, match=message) as info:
        load_training(path)
    assert str(path) in str(info.value)


def test_missing_profile(tmp_path: Path) -> None:
    with pytest.raises(TrainingError, match="no such training profile"):
        load_training(tmp_path / "absent.json")


def test_apply_replaces_points_and_rebuilds_the_mapping(tiny_artset: ArtSet) -> None:
    mouth = tiny_artset.mouths.drawings[1]
    point = tuple(float(v) + 0.05 for v in mouth.training)
    profile = TrainingProfile(
        tiny_artset.name, "v", 30.0, (TrainingPick("mouths", mouth.name, 3, point),)
    )
    trained = apply_training(tiny_artset, profile)
    np.testing.assert_allclose(trained.mouths.drawings[1].training, point)
    blend = trained.mouths.mapping.blend(np.array(point))
    assert blend.dense(len(trained.mouths.drawings))[1] == pytest.approx(1.0)
    # the original is untouched, the eyes too
    assert tiny_artset.mouths.drawings[1].training[0] != pytest.approx(point[0])
    assert trained.eyes is tiny_artset.eyes


def test_apply_refuses_unknown_drawings_and_wrong_lengths(tiny_artset: ArtSet) -> None:
    unknown = TrainingProfile(
        tiny_artset.name, "v", 30.0, (TrainingPick("mouths", "nope", 1, (1, 2, 3)),)
    )
    with pytest.raises(TrainingError, match="'nope'"):
        apply_training(tiny_artset, unknown)
    name = tiny_artset.eyes.drawings[0].name
    short = TrainingProfile(tiny_artset.name, "v", 30.0, (TrainingPick("eyes", name, 1, (0.1,)),))
    with pytest.raises(TrainingError, match="1 values, expected 4"):
        apply_training(tiny_artset, short)


def _user_footage(
    rest: np.ndarray, displacements: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """Frames at rest with one short burst per displacement, plus tracker noise."""
    frames = [np.repeat(rest[None], 30, axis=0)]
    for step in displacements:
        frames.append(np.repeat((rest + step)[None], 8, axis=0))
        frames.append(np.repeat(rest[None], 10, axis=0))
    stacked = np.concatenate(frames)
    return stacked + rng.normal(0, 0.004, stacked.shape)


def test_propose_frames_finds_each_expression_of_another_face() -> None:
    rng = np.random.default_rng(7)
    neutral = np.array([0.82, 0.10, 0.15])
    defaults = neutral + np.array(
        [[0, 0, 0], [0.2, -0.06, 0.0], [0.0, 0.05, 0.35], [-0.3, 0.08, 0.2]]
    )
    rest = np.array([0.74, 0.13, 0.12])  # a narrower mouth, fuller lips
    shown = defaults[1:] - neutral  # the user shows every expression but the neutral
    observed = _user_footage(rest, shown * 0.8, rng)  # ... a bit less strongly
    tracked = np.ones(len(observed), dtype=bool)
    frames = propose_frames(defaults, observed, tracked, neutral, rest=rest)
    assert frames[0] < 30  # neutral: a frame at rest
    for drawing in (1, 2, 3):
        start = 30 + (drawing - 1) * 18
        assert start <= frames[drawing] < start + 8, (drawing, frames[drawing])


def test_expressions_the_footage_lacks_are_left_out_and_fixed_picks_kept() -> None:
    rng = np.random.default_rng(3)
    neutral = np.array([0.82, 0.10, 0.15])
    defaults = neutral + np.array([[0, 0, 0], [0.2, -0.06, 0.0], [0.0, 0.05, 0.35]])
    rest = neutral.copy()
    observed = _user_footage(rest, np.array([[0.2, -0.06, 0.0]]), rng)  # only a smile
    tracked = np.ones(len(observed), dtype=bool)
    tracked[5] = False
    frames = propose_frames(defaults, observed, tracked, neutral, fixed={0: 5}, rest=rest)
    assert frames[0] == 5  # the user's own pick stays, even untracked (the CLI checks that)
    assert 30 <= frames[1] < 38
    assert 2 not in frames  # no open mouth in the footage
    np.testing.assert_allclose(
        shifted_default(defaults[2], neutral, rest + 0.01), defaults[2] + 0.01
    )


def test_leave_one_out_reports_weights_of_the_others() -> None:
    points = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [0.5, 0.5]])
    results = evaluate(points, ["a", "b", "c", "d", "e"])
    centre = results[4]
    assert centre.error == pytest.approx(0.0, abs=1e-9)  # the corners reproduce the centre
    assert sum(centre.weights.values()) == pytest.approx(1.0, abs=1e-3)
    assert all(r.self_weight == pytest.approx(1.0) for r in results)
    assert results[0].error > 0.5  # a corner is outside the others' hull
