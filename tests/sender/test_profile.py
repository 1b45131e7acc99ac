"""sender.profile: calibration, normalisation, and the JSON file (round trip, errors)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from inkface.protocol import NEUTRAL, PARAMETERS
from inkface.sender.profile import (
    PROFILE_FORMAT,
    PROFILE_VERSION,
    TYPICAL_SPAN_UP,
    Profile,
    ProfileError,
    RestLearner,
    calibrate,
    load_profile,
    save_profile,
)


def _raw(n: int = 200, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    base = np.array([0.52, 0.40, 0.05, 0.09, 0.10, 0.25, 0.26, 0.75, 0.12, 0.13])
    values = base + rng.normal(0.0, 0.01, size=(n, 10))
    values[: n // 10, 9] += 0.5  # the mouth opened wide for a while
    return values


def test_calibrate_neutral_is_the_median_and_ranges_bracket_it() -> None:
    raw = _raw()
    tracked = np.ones(len(raw), bool)
    tracked[:5] = False
    raw[:5] = np.nan
    profile = calibrate(raw, tracked, source="test")
    assert profile.frames == len(raw) - 5
    np.testing.assert_allclose(profile.neutral, np.median(raw[5:], axis=0))
    assert (profile.low <= profile.neutral).all() and (profile.neutral <= profile.high).all()
    assert profile.high[9] > profile.neutral[9] + 0.3


def test_normalise_maps_neutral_to_protocol_neutral_and_scales_by_ranges() -> None:
    profile = calibrate(_raw(), None)
    np.testing.assert_allclose(profile.normalise(profile.neutral), NEUTRAL, atol=1e-12)
    # The user's widest mouth becomes a typical wide mouth (gain clipped to [0.5, 2]).
    wide = profile.neutral.copy()
    wide[9] = profile.high[9]
    expected_gain = np.clip(TYPICAL_SPAN_UP[9] / (profile.high[9] - profile.neutral[9]), 0.5, 2.0)
    assert profile.normalise(wide)[9] == pytest.approx(
        NEUTRAL[9] + expected_gain * (wide[9] - profile.neutral[9])
    )
    # Position and roll: offsets only.
    moved = profile.neutral + np.array([0.1, -0.05, 0.2, 0, 0, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(
        profile.normalise(moved)[:3], NEUTRAL[:3] + [0.1, -0.05, 0.2], atol=1e-12
    )
    # Vectorised, and NaN stays NaN.
    batch = profile.normalise(np.vstack([profile.neutral, np.full(10, np.nan)]))
    assert batch.shape == (2, 10) and np.isnan(batch[1]).all()


def test_unobserved_expression_is_not_scaled() -> None:
    profile = Profile(neutral=NEUTRAL.copy(), low=NEUTRAL - 0.001, high=NEUTRAL + 0.001)
    value = NEUTRAL.copy()
    value[7] += 0.1
    assert profile.normalise(value)[7] == pytest.approx(NEUTRAL[7] + 0.1)


def test_too_few_frames_to_calibrate() -> None:
    with pytest.raises(ProfileError, match="at least 10"):
        calibrate(_raw(5), None)


def test_round_trip_is_exact_json_and_atomic(tmp_path: Path) -> None:
    profile = calibrate(_raw(), None, source="webcam 0")
    path = tmp_path / "me.json"
    save_profile(path, profile)
    data = json.loads(path.read_text(encoding="utf-8"))
    assert data["format"] == PROFILE_FORMAT and data["version"] == PROFILE_VERSION
    assert data["parameters"] == [p.name for p in PARAMETERS]
    loaded = load_profile(path)
    for name in ("neutral", "low", "high"):
        np.testing.assert_allclose(getattr(loaded, name), getattr(profile, name), atol=1e-6)
    assert loaded.frames == profile.frames and loaded.source == "webcam 0"
    assert [p.name for p in tmp_path.iterdir()] == ["me.json"]  # no temporary left behind
    save_profile(path, loaded)  # overwriting is fine
    assert load_profile(path).frames == profile.frames


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("not json", "not JSON"),
        ('{"format": "something else"}', "not an inkface profile"),
        ('{"format": "inkface-profile", "version": 99}', "version 99"),
        (
            '{"format": "inkface-profile", "version": 1, "neutral": [1, 2], "low": [], "high": []}',
            "neutral",
        ),
        (
            '{"format": "inkface-profile", "version": 1, "neutral": [0,0,0,0,0,0,0,0,0,"x"],'
            ' "low": [0,0,0,0,0,0,0,0,0,0], "high": [1,1,1,1,1,1,1,1,1,1]}',
            "not a finite number",
        ),
        (
            '{"format": "inkface-profile", "version": 1, "neutral": [0,0,0,0,0,0,0,0,0,0],'
            ' "low": [1,0,0,0,0,0,0,0,0,0], "high": [0,1,1,1,1,1,1,1,1,1]}',
            "low > high for pupil_x",
        ),
    ],
)
def test_invalid_files_give_one_line_errors(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ProfileError, match=match) as info:
        load_profile(path)
    assert "\n" not in str(info.value) and "bad.json" in str(info.value)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ProfileError, match=r"profile .*absent.json does not exist"):
        load_profile(tmp_path / "absent.json")
    # was: "Is a directory: x" (an OSError), not a ProfileError
    with pytest.raises(ProfileError, match=r"profile .* is a folder, not a file"):
        load_profile(tmp_path)


def test_denormalise_inverts_normalise() -> None:
    profile = calibrate(_raw(), None)
    raw = _raw(20, seed=3)
    np.testing.assert_allclose(profile.denormalise(profile.normalise(raw)), raw, atol=1e-12)


def test_live_calibrator() -> None:
    from inkface.sender.profile import Calibrator

    calibrator = Calibrator(frames=12, source="webcam 0")
    raw = _raw(30)
    results = [calibrator.add(row, tracked=i % 3 != 0) for i, row in enumerate(raw)]
    assert results[0] is None and calibrator.done
    profile = results[-1]
    assert profile is not None and profile.frames == 12 and profile.source == "webcam 0"
    with pytest.raises(ValueError):
        Calibrator(frames=3)


# -- the online rest (issue 16) ------------------------------------------------------------


def _rest_face(brow: float = 0.36, lid: float = 0.08) -> np.ndarray:
    face = np.array(NEUTRAL, dtype=np.float64)
    face[3:5], face[5:7] = lid, brow
    return face


def test_rest_learner_makes_a_high_browed_face_at_rest_neutral() -> None:

    learner = RestLearner(warmup=10, first=3)
    face = _rest_face()
    assert learner.rest is None
    np.testing.assert_array_equal(learner.relative(face), face)  # nothing learnt yet
    for _ in range(10):
        learner.add(face)
    out = learner.relative(face)
    np.testing.assert_allclose(out, NEUTRAL)
    raised = face.copy()
    raised[5:7] += 0.05
    np.testing.assert_allclose(learner.relative(raised)[5:7], NEUTRAL[5:7] + 0.05)
    shut = face.copy()
    shut[3:5] = 0.0
    np.testing.assert_allclose(learner.relative(shut)[3:5], 0.0)  # a shut eye stays shut


def test_rest_learner_follows_a_still_face_and_ignores_blinks() -> None:

    learner = RestLearner(warmup=5, window=5, rate=0.5)
    for _ in range(5):
        learner.add(_rest_face(brow=0.36))
    blink = _rest_face(brow=0.36, lid=0.0)
    learner.add(blink)
    rest = learner.rest
    assert rest is not None and rest[3] == 0.08
    for _ in range(20):
        learner.add(_rest_face(brow=0.30))  # still at a new rest
    rest = learner.rest
    assert rest is not None and abs(rest[5] - 0.30) < 0.01
