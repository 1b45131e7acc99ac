"""``--expressive``: at strongly raised brows the face jitters and shifts towards red,
the same in the GL renderer and the numpy reference, and not at all at rest."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from inkface.protocol import NEUTRAL
from inkface.receiver import gl
from inkface.receiver.artset import ArtSet, load_artset
from inkface.receiver.expressive import FULL, ONSET, expressive_effect, expressive_strength
from inkface.receiver.reference import render_reference

BROWS = (5, 6)


def _brows(height: float) -> np.ndarray:
    params = NEUTRAL.copy()
    params[list(BROWS)] = height
    return params


def _redness(frame: np.ndarray) -> float:
    """Mean of red minus the mean of green and blue over the opaque pixels."""
    rgb = frame[..., :3].astype(np.float64)
    return float((rgb[..., 0] - rgb[..., 1:].mean(axis=-1)).mean())


def test_strength_is_zero_at_rest_and_full_at_strongly_raised_brows() -> None:
    assert expressive_strength(NEUTRAL) == 0.0
    assert expressive_strength(_brows(ONSET)) == 0.0
    assert expressive_strength(_brows(FULL)) == 1.0
    middle = expressive_strength(_brows((ONSET + FULL) / 2))
    assert 0.0 < middle < 1.0
    assert expressive_strength(_brows(float("nan"))) == 0.0


def test_jitter_is_drawn_from_the_frame_index_and_bounded() -> None:
    size = (640, 480)
    effects = [expressive_effect(_brows(FULL), k, size) for k in range(40)]
    assert effects[0] == expressive_effect(_brows(FULL), 0, size)  # deterministic
    shifts = np.array([e.shift for e in effects])
    assert np.abs(shifts).max() <= 6.0 + 1e-9
    assert len({tuple(s) for s in shifts}) >= 15  # a new pose every two frames
    assert not expressive_effect(NEUTRAL, 3, size).active


@pytest.fixture()
def ink() -> ArtSet:
    return load_artset("ink")


def test_reference_is_unchanged_at_rest_and_red_and_moved_when_surprised(ink: ArtSet) -> None:
    plain = render_reference(ink, NEUTRAL, head_index=2)
    assert np.array_equal(plain, render_reference(ink, NEUTRAL, head_index=2, expressive=True))
    surprised = _brows(FULL)
    calm = render_reference(ink, surprised, head_index=2)
    hot = render_reference(ink, surprised, head_index=2, expressive=True)
    assert _redness(hot) > _redness(calm) + 5.0
    # moved: the face's alpha (over a transparent background) is not where it was
    clear = (0, 0, 0, 0)
    still = render_reference(ink, surprised, head_index=2, background=clear)
    for k in (2, 5):
        moved = render_reference(ink, surprised, head_index=k, background=clear, expressive=True)
        assert np.abs(moved[..., 3].astype(int) - still[..., 3]).mean() > 0.5
    # the white background stays white: only the face reddens
    assert (hot[0, 0] == 255).all()


def test_gl_matches_the_reference_with_the_effect_on(gl_context: Any, ink: ArtSet) -> None:
    renderer = gl.Renderer(gl_context, ink, expressive=True)
    try:
        for params, k in ((_brows(FULL), 3), (_brows((ONSET + FULL) / 2), 7), (NEUTRAL, 1)):
            frame = renderer.render(params, k)
            reference = render_reference(ink, params, head_index=k, expressive=True)
            d = np.abs(frame.astype(np.int16) - reference.astype(np.int16))
            assert d.reshape(-1, 4).mean(axis=0).max() <= 0.5, d.reshape(-1, 4).mean(axis=0)
    finally:
        renderer.release()


def test_render_command_takes_the_flag(tmp_path: Any) -> None:
    """``inkface render REC --expressive``: raised-brow frames come out redder; rest ones equal."""
    from inkface import cli
    from inkface.protocol import Recording, write_recording

    frames = np.tile(NEUTRAL, (4, 1))
    frames[2:, list(BROWS)] = FULL
    recording = tmp_path / "brows.ifp"
    write_recording(recording, Recording.from_parameters(30.0, frames))
    outputs = {}
    for flag in ((), ("--expressive",)):
        out = tmp_path / ("hot" if flag else "calm")
        words = [str(recording), "--artset", "ink", "-o", f"{out}/", "--size", "160x120", *flag]
        assert cli.main(["render", *words]) == 0
        outputs[bool(flag)] = [np.asarray(_read_png(p)) for p in sorted(out.glob("*.png"))]
    calm, hot = outputs[False], outputs[True]
    assert len(calm) == len(hot) == 4
    assert np.array_equal(calm[0], hot[0])  # at rest: unchanged
    assert _redness(hot[3]) > _redness(calm[3]) + 5.0


def _read_png(path: Any) -> np.ndarray:
    import cv2

    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    return np.asarray(
        cv2.cvtColor(image, cv2.COLOR_BGRA2RGBA if image.shape[2] == 4 else cv2.COLOR_BGR2RGB)
    )
