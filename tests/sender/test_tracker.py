"""sender.tracker on real video: accuracy against the reference, blinks, losing and
finding the face again, determinism, profiles."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import cv2
import numpy as np
import pytest
import trackhelpers

from inkface.protocol import PARAMETERS
from inkface.sender import _track_colour as colour
from inkface.sender import tracker as tracker_module
from inkface.sender.capture import open_source
from inkface.sender.profile import calibrate
from inkface.sender.tracker import FEATURE_COLUMNS, FaceTracker, TrackerConfig

LOW = np.array([p.low for p in PARAMETERS])
HIGH = np.array([p.high for p in PARAMETERS])


@pytest.fixture(scope="module")
def track_frames(shared_data: Path) -> list[np.ndarray]:
    return trackhelpers.read_frames(trackhelpers.clip_path(shared_data), 40)


@pytest.fixture(scope="module")
def track_measurements(track_frames: list[np.ndarray]) -> list:
    tracker = FaceTracker(TrackerConfig())
    return [tracker.update(frame) for frame in track_frames]


def test_tracks_a_real_clip_within_error_bounds(
    shared_data: Path, track_measurements: list
) -> None:
    reference = trackhelpers.reference_landmarks(shared_data)
    assert all(m.tracked for m in track_measurements)
    pupil, corner = [], []
    for i, m in enumerate(track_measurements):
        p = reference[i]
        ipd = np.hypot(*(p[67] - p[66]))
        f = m.features
        pupil += [np.hypot(*(f.pupil_right - p[66])) / ipd, np.hypot(*(f.pupil_left - p[67])) / ipd]
        corner += [
            np.hypot(*(f.mouth_right - p[58])) / ipd,
            np.hypot(*(f.mouth_left - p[62])) / ipd,
        ]
    assert np.median(pupil) < 0.05
    assert np.percentile(pupil, 90) < 0.08
    assert np.median(corner) < 0.12


def test_parameters_and_features_are_sane(track_measurements: list) -> None:
    for m in track_measurements:
        assert m.parameters.shape == (10,) and np.isfinite(m.parameters).all()
        # no profile: raw, but brows and eyelids relative to the rest learnt online
        unchanged = [0, 1, 2, 7, 8, 9]
        np.testing.assert_array_equal(m.parameters[unchanged], m.raw_parameters[unchanged])
        assert (m.parameters >= LOW - 0.05).all() and (m.parameters <= HIGH + 0.05).all()
        f = m.features
        assert f.pupil_left[0] > f.pupil_right[0]  # the subject's left is the viewer's right
        assert f.mouth_left[0] > f.mouth_right[0]
        assert f.brow_left[1] < f.eyelid_left_top[1] <= f.eyelid_left_bottom[1]
        assert f.lip_upper[1] < f.lip_lower[1]
        assert f.pupil_left[1] < f.lip_upper[1]
        assert len(f.row()) == len(FEATURE_COLUMNS) - 2
    assert track_measurements[0].state == "learning" and track_measurements[-1].state == "tracking"


def test_is_deterministic(track_frames: list[np.ndarray], track_measurements: list) -> None:
    tracker = FaceTracker()
    again = [tracker.update(frame) for frame in track_frames[:15]]
    for a, b in zip(again, track_measurements, strict=False):
        np.testing.assert_array_equal(a.raw_parameters, b.raw_parameters)


def test_no_face_is_not_tracked(tmp_path: Path) -> None:
    tracker = FaceTracker()
    with open_source(trackhelpers.no_face_video(tmp_path)) as source:
        measurements = [tracker.update(frame) for frame in source]
    assert measurements and not any(m.tracked for m in measurements)
    m = measurements[-1]
    assert m.state == "searching" and m.features is None and np.isnan(m.parameters).all()


def test_reinitialises_after_the_face_is_lost(track_frames: list[np.ndarray]) -> None:
    black = np.zeros_like(track_frames[0])
    noise = np.random.default_rng(0).integers(0, 255, size=track_frames[0].shape, dtype=np.uint8)
    sequence = track_frames[:12] + [black] * 6 + [noise] * 4 + track_frames[12:32]
    tracker = FaceTracker()
    tracked = [tracker.update(frame).tracked for frame in sequence]
    assert all(tracked[:12])
    assert not any(tracked[12:22])
    back = tracked[22:].index(True)
    assert back < 15  # tracked again within 15 frames of the face coming back
    assert all(tracked[22 + back :])


def test_blink_is_seen(shared_data: Path) -> None:
    path = shared_data / "video" / "liveportrait_d0.mp4"
    if not path.is_file():
        pytest.skip("clip missing")
    tracker = FaceTracker()
    with open_source(path) as source:
        closed = [any(tracker.update(frame).eyes_closed) for frame in source]
    # tests/data/blinks.json: both eyes closed in frames 64-68, open before.
    assert any(closed[62:71])
    assert sum(closed[10:60]) <= 8  # a glance aside (frames 11-26) may dip below the threshold


def test_profile_normalises_and_keeps_raw(
    track_frames: list[np.ndarray], track_measurements: list
) -> None:
    raw = np.array([m.raw_parameters for m in track_measurements])
    profile = calibrate(raw, None)
    tracker = FaceTracker(profile=profile)
    for frame, plain in zip(track_frames[:10], track_measurements, strict=False):
        m = tracker.update(frame)
        np.testing.assert_allclose(m.raw_parameters, plain.raw_parameters)
        np.testing.assert_allclose(m.parameters, profile.normalise(m.raw_parameters))


def test_rejects_frames_that_are_not_images() -> None:
    with pytest.raises(ValueError, match="BGR uint8"):
        FaceTracker().update(np.zeros((4, 4, 3), np.float32))


def test_config_is_frozen_and_checked() -> None:
    config = TrackerConfig()
    with pytest.raises(AttributeError):
        config.detect_every = 3  # type: ignore[misc]
    with pytest.raises(ValueError, match="detect_every must be at least 1"):
        TrackerConfig(detect_every=0)
    with pytest.raises(ValueError, match="colour_every must be at least 1"):
        TrackerConfig(colour_every=0)
    with pytest.raises(ValueError, match="max_drift must not be negative"):
        TrackerConfig(max_drift=-0.1)


def test_every_config_field_is_documented() -> None:
    """Each TrackerConfig field has a docstring under it (its unit and meaning)."""
    source = Path(tracker_module.__file__).read_text(encoding="utf-8")
    config = next(
        node
        for node in ast.walk(ast.parse(source))
        if isinstance(node, ast.ClassDef) and node.name == "TrackerConfig"
    )
    documented = set()
    for field, after in zip(config.body, config.body[1:], strict=False):
        if (
            isinstance(field, ast.AnnAssign)
            and isinstance(field.target, ast.Name)
            and isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            documented.add(field.target.id)
    assert documented == {f.name for f in dataclasses.fields(TrackerConfig)}


def test_the_fast_colour_statistics_give_numpys_numbers() -> None:
    """The colour models' mean, covariance, trimming quantile, Otsu histogram and lip
    features are numpy's own numbers bit for bit (issue 16: faster, same output)."""
    rng = np.random.default_rng(16)
    for trial in range(200):
        n, d = int(rng.integers(2, 1500)), int(rng.choice([3, 4]))
        x = rng.normal(size=(n, d)) * rng.uniform(1, 30) + 100
        if trial % 2:
            x = np.round(x)  # integer levels, as OpenCV's 8-bit Lab and YCrCb give
        mean, cov = colour._moments(x)
        assert mean.tobytes() == x.mean(axis=0).tobytes()
        assert cov.tobytes() == (np.cov(x.T) + colour._MIN_VAR * np.eye(d)).tobytes()
        d2 = rng.gamma(2.0, size=n)
        assert colour._quantile(d2, 0.8) == np.quantile(d2, 0.8)
        values = rng.normal(size=n).astype(np.float32).astype(np.float64)
        lo, hi = float(values.min()), float(values.max())
        counts, edges = colour._histogram(values, 64, lo, hi)
        expected_counts, expected_edges = np.histogram(values, bins=64, range=(lo, hi))
        assert (counts == expected_counts).all() and edges.tobytes() == expected_edges.tobytes()
    bgr = rng.integers(0, 256, size=(30, 40, 3), dtype=np.uint8)
    red, green = bgr[:, :, 2].astype(np.float32), bgr[:, :, 1].astype(np.float32)
    lab = cv2.cvtColor(bgr, cv2.COLOR_BGR2Lab).astype(np.float32)
    expected = np.dstack([lab, 255.0 * red / (red + green + 1.0)])
    assert colour.lip_features(bgr).tobytes() == expected.tobytes()
