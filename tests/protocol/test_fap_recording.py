""".fap <-> .ifp: import/export round trips, unused FAPs kept, the CLI, and per-file ranges."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

from inkface.cli import main
from inkface.protocol import (
    NEUTRAL,
    PARAMETERS,
    FaceCalibration,
    FapSequence,
    ProtocolError,
    Recording,
    fap_from_recording,
    format_fap,
    param_index,
    parse_fap,
    quantise,
    read_any_recording,
    read_fap,
    read_fap_recording,
    read_recording,
    recording_from_bytes,
    recording_from_fap,
    write_fap,
    write_recording,
)
from inkface.protocol._fap import PARAMETER_FAPS

DATA = Path(__file__).resolve().parents[1] / "data" / "fap"
SHARED = sorted(
    ["greta_au_interpolation_1270", "xface_anger", "xface_fear", "xface_joy", "xface_test"]
)
UNUSED = [n - 1 for n in range(1, 69) if n not in PARAMETER_FAPS]


def _tracked_like(frames: int = 90, seed: int = 3) -> Recording:
    """A smooth, tracker-like recording: blinks, brow raises, speech, head motion, dropouts."""
    t = np.arange(frames) / 30.0
    rng = np.random.default_rng(seed)
    p = np.tile(NEUTRAL, (frames, 1))
    p[:, 0] += 0.05 * np.sin(t)
    p[:, 1] += 0.03 * np.cos(0.7 * t)
    p[:, 2] += 0.1 * np.sin(0.5 * t)
    p[:, 3:5] *= np.clip(1.0 - np.exp(-(((t % 2.0) - 1.0) ** 2) / 0.005), 0.0, 1.0)[:, None]
    p[:, 5:7] += 0.08 * np.sin(1.3 * t)[:, None]
    p[:, 7] += 0.15 * np.sin(2.1 * t)
    p[:, 8] += 0.05 * np.abs(np.sin(3.0 * t))
    p[:, 9] += 0.4 * np.abs(np.sin(3.0 * t)) + rng.normal(0, 0.01, frames)
    tracked = np.ones(frames, bool)
    tracked[40:44] = False
    return Recording.from_parameters(30.0, p, tracked, metadata={"source": "synthetic"})


def test_export_import_round_trip_is_exact_on_codes(tmp_path: Path) -> None:
    recording = _tracked_like()
    sequence = fap_from_recording(recording)
    assert not sequence.mask[40:44].any()  # frames without a face have an empty mask
    assert sequence.mask[0].sum() == len(PARAMETER_FAPS)
    path = tmp_path / "tracked.fap"
    write_fap(path, sequence)
    again = read_fap_recording(path)
    assert again.fps == 30.0
    assert np.array_equal(again.tracked, recording.tracked)
    assert np.array_equal(again.codes, recording.codes)  # untracked frames hold the last codes


def test_round_trip_with_another_calibration_is_within_one_code() -> None:
    recording = _tracked_like()
    neutral = NEUTRAL * np.array([1, 1, 1, 0.8, 0.9, 1.2, 1.1, 0.9, 1.3, 0.7])
    calibration = FaceCalibration.from_neutral(neutral, mns0=0.3, ipd_width=0.2)
    sequence = parse_fap(format_fap(fap_from_recording(recording, calibration)))
    again = recording_from_fap(sequence, calibration)
    difference = np.abs(again.codes.astype(int) - recording.codes.astype(int))
    assert difference.max() <= 1


@pytest.mark.parametrize("name", SHARED)
def test_fap_to_fap_keeps_unused_faps(shared_data: Path, tmp_path: Path, name: str) -> None:
    original = read_fap(shared_data / "fap" / f"{name}.fap")
    recording = read_fap_recording(shared_data / "fap" / f"{name}.fap")
    write_recording(tmp_path / "r.ifp", recording)
    exported = fap_from_recording(read_recording(tmp_path / "r.ifp"))
    assert exported.name == original.name and exported.fps == original.fps
    assert np.array_equal(exported.mask[:, UNUSED], original.mask[:, UNUSED])
    assert np.array_equal(exported.values[:, UNUSED], original.values[:, UNUSED])
    assert np.array_equal(recording_from_fap(exported).codes, recording.codes)


def _ranges(recording: Recording) -> dict[str, tuple[float, float]]:
    p = recording.parameters()
    return {s.name: (float(p[:, i].min()), float(p[:, i].max())) for i, s in enumerate(PARAMETERS)}


def test_parameters_follow_the_files(shared_data: Path, request: pytest.FixtureRequest) -> None:
    """Per-file parameter ranges: what the renderer is driven by (printed under ``-s``)."""
    ranges = {n: _ranges(read_fap_recording(shared_data / "fap" / f"{n}.fap")) for n in SHARED}
    if request.config.getoption("capture") == "no":
        for name, table in ranges.items():
            print(f"\n{name}")
            for key, (low, high) in table.items():
                rest = NEUTRAL[param_index(key)]
                print(f"  {key:<13} {low:7.3f} .. {high:7.3f}  (neutral {rest:.3f})")
    for name in ("xface_joy", "xface_test", "xface_anger", "xface_fear"):
        assert ranges[name]["lip_lower"][1] > 0.15 + 0.1  # the mouth opens (jaw/lower lip down)
    assert ranges["xface_joy"]["mouth_width"][1] > 0.95  # a wide smile
    assert ranges["xface_joy"]["lip_upper"][0] < 0.06  # the corners rise above the upper lip
    assert ranges["xface_fear"]["brow_left"][1] > 0.31  # brows go up in fear
    assert ranges["xface_anger"]["brow_right"][0] < 0.26  # and down in anger
    assert ranges["xface_fear"]["eyelid_left"][1] > 0.13  # eyes wide in fear
    assert ranges["greta_au_interpolation_1270"]["eyelid_left"][1] < 0.04  # nearly shut


def test_cli_import_export(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    source = DATA / "valid_crlf_tabs.fap"
    rec, out = tmp_path / "r.ifp", tmp_path / "out.fap"
    assert main(["fap", "import", str(source), "-o", str(rec), "--ranges"]) == 0
    assert "2 frames at 10 fps" in capsys.readouterr().out
    assert main(["fap", "export", str(rec), "-o", str(out)]) == 0
    exported = read_fap(out)
    assert exported.name == r"C:\Temp\crlf tabs.fap" and exported.fps == 10
    assert np.array_equal(read_fap_recording(out).codes, read_recording(rec).codes)
    assert (out.stat().st_mode & 0o777) == 0o644


def test_cli_export_of_a_tracked_recording_names_the_file(tmp_path: Path) -> None:
    rec, out = tmp_path / "tracked.ifp", tmp_path / "my take.fap"
    write_recording(rec, _tracked_like())
    assert main(["fap", "export", str(rec), "-o", str(out)]) == 0
    assert out.read_text().splitlines()[0] == "2.1 my_take.fap 30 90"


def test_cli_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = DATA / "invalid_value_count.fap"
    assert main(["fap", "import", str(bad), "-o", str(tmp_path / "r.ifp")]) == 2
    assert "line 5: frame 1 has 3 values, the mask on line 4 calls for 4" in capsys.readouterr().err
    assert not (tmp_path / "r.ifp").exists()
    assert main(["fap", "export", str(DATA / "valid_minimal.fap"), "-o", str(tmp_path / "x")]) == 2
    assert "inkface: error:" in capsys.readouterr().err


def _write_profile(path: Path, neutral: np.ndarray) -> None:
    low = neutral - np.array([0, 0, 0, 0.1, 0.1, 0.08, 0.08, 0.2, 0.1, 0.1])
    high = neutral + np.array([0, 0, 0, 0.05, 0.05, 0.15, 0.1, 0.2, 0.2, 0.5])
    path.write_text(
        json.dumps(
            {
                "format": "inkface-profile",
                "version": 1,
                "neutral": neutral.tolist(),
                "low": low.tolist(),
                "high": high.tolist(),
            }
        )
    )


def test_cli_profile_round_trip(tmp_path: Path) -> None:
    neutral = NEUTRAL * np.array([1.1, 0.9, 0, 0.8, 0.85, 1.2, 1.1, 0.9, 1.3, 0.7])
    neutral[2] = 0.02  # a slightly tilted camera
    profile = tmp_path / "me.json"
    _write_profile(profile, neutral)
    rec, out, back = tmp_path / "r.ifp", tmp_path / "r.fap", tmp_path / "back.ifp"
    recording = _tracked_like()
    write_recording(rec, recording)
    assert main(["fap", "export", str(rec), "-o", str(out), "--profile", str(profile)]) == 0
    assert main(["fap", "import", str(out), "-o", str(back), "--profile", str(profile)]) == 0
    again = read_recording(back)
    assert np.abs(again.codes.astype(int) - recording.codes.astype(int)).max() <= 1
    neutral_codes = Recording(30.0, np.tile(quantise(NEUTRAL), (3, 1)), np.ones(3, bool))
    write_recording(rec, neutral_codes)
    assert main(["fap", "export", str(rec), "-o", str(out), "--profile", str(profile)]) == 0
    assert not read_fap(out).values.any()  # the neutral face is FAP 0 under any profile


def test_malformed_metadata_is_a_protocol_error() -> None:
    recording = read_fap_recording(DATA / "valid_minimal.fap")
    broken = Recording(
        recording.fps,
        recording.codes,
        recording.tracked,
        metadata={"fap": {"extra": {"faps": [3], "mask": b"", "values": b""}}},
    )
    with pytest.raises(ProtocolError, match="recording metadata 'fap.extra' is malformed"):
        fap_from_recording(broken)


# --- issue 22: any length, metadata checked, output = input ------------------------------


def _long_sequence(frames: int = 1000) -> FapSequence:
    """A .fap longer than the old ~362-frame limit, with unused FAPs and visemes set."""
    rng = np.random.default_rng(22)
    mask = np.zeros((frames, 68), bool)
    values = np.zeros((frames, 68), np.int64)
    mask[:, [18, 19, 22, 23, 50]] = True  # FAPs 19, 20 (used), 23, 24 (gaze: unused), 51
    values[:, [18, 19, 22, 23, 50]] = rng.integers(-300, 300, (frames, 5))
    mask[::7, 0] = True  # a viseme now and then
    viseme = np.zeros((frames, 4), np.int64)
    viseme[::7] = [3, 5, 40, 0]
    mask[100:110] = False  # no face
    return FapSequence(25.0, mask, values, name="long", first_frame=1, viseme=viseme)


def test_a_long_fap_imports_exports_and_plays(
    tmp_path: Path, capsysbinary: pytest.CaptureFixture[bytes]
) -> None:
    # was: "recording header is 72505 bytes, the limit is 65535" beyond ~362 frames
    original = _long_sequence()
    source, rec, back = tmp_path / "long.fap", tmp_path / "long.ifp", tmp_path / "back.fap"
    write_fap(source, original)
    assert main(["fap", "import", str(source), "-o", str(rec)]) == 0
    assert main(["fap", "export", str(rec), "-o", str(back)]) == 0
    exported = read_fap(back)
    assert len(exported) == 1000 and exported.first_frame == 1 and exported.name == "long"
    assert np.array_equal(exported.mask[:, UNUSED], original.mask[:, UNUSED])
    assert np.array_equal(exported.values[:, UNUSED], original.values[:, UNUSED])
    visemes = original.mask[:, 0]  # meaningful only where FAP 1 is set
    assert np.array_equal(exported.viseme[visemes], original.viseme[visemes])
    recording = read_recording(rec)
    assert "extra" not in recording.metadata["fap"]  # type: ignore[operator]
    assert set(recording.extra) == {"fap"}
    capsysbinary.readouterr()
    assert main(["play", str(source), "--stdout", "--speed", "0"]) == 0
    streamed = recording_from_bytes(capsysbinary.readouterr().out)
    assert np.array_equal(streamed.codes, recording.codes) and not streamed.truncated


def test_an_import_from_before_issue_22_still_exports_its_unused_faps(tmp_path: Path) -> None:
    original = _long_sequence(50)
    new = recording_from_fap(original)
    meta = dict(new.metadata["fap"])  # type: ignore[call-overload]
    meta["extra"] = new.extra["fap"]  # where an old import kept them: in the header
    old = Recording(new.fps, new.codes, new.tracked, {**new.metadata, "fap": meta})
    write_recording(tmp_path / "old.ifp", old)
    exported = fap_from_recording(read_recording(tmp_path / "old.ifp"))
    assert np.array_equal(exported.values[:, UNUSED], original.values[:, UNUSED])


@pytest.mark.parametrize(
    ("value", "shown"),
    [("x", "'x'"), (float("nan"), "nan"), (float("inf"), "inf"), (-1, "-1"), (True, "True")],
)
def test_export_checks_first_frame_before_use(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], value: object, shown: str
) -> None:
    # was: a traceback from int(meta["first_frame"]) in _fap_recording.py
    recording = read_fap_recording(DATA / "valid_minimal.fap")
    meta = dict(recording.metadata["fap"])  # type: ignore[call-overload]
    meta["first_frame"] = value
    bad = Recording(recording.fps, recording.codes, recording.tracked, {"fap": meta})
    write_recording(tmp_path / "bad.ifp", bad)
    assert main(["fap", "export", str(tmp_path / "bad.ifp"), "-o", str(tmp_path / "o.fap")]) == 2
    err = capsys.readouterr().err
    limit = 2**31 - 1 - (len(recording) - 1)
    assert err == (
        f"inkface: error: recording metadata 'fap.first_frame' is {shown}, "
        f"it must be an integer in 0..{limit}\n"
    )
    assert not (tmp_path / "o.fap").exists()


def test_export_checks_name_version_and_extra_types() -> None:
    recording = read_fap_recording(DATA / "valid_minimal.fap")
    for key, value, fragment in [
        ("name", 5, "'fap.name' is int 5, it must be a string"),
        ("version", 2.1, "'fap.version' is float 2.1, it must be a string"),
    ]:
        meta = {**recording.metadata["fap"], key: value}  # type: ignore[dict-item]
        bad = Recording(recording.fps, recording.codes, recording.tracked, {"fap": meta})
        with pytest.raises(ProtocolError, match=re.escape(fragment)):
            fap_from_recording(bad)
    extra = {**recording.extra["fap"], "faps": [float("inf")]}  # type: ignore[dict-item]
    bad = Recording(recording.fps, recording.codes, recording.tracked, extra={"fap": extra})
    with pytest.raises(ProtocolError, match="'fap.extra' is malformed: .*inf, not an integer"):
        fap_from_recording(bad)


@pytest.mark.parametrize("action", ["import", "export"])
def test_output_that_is_the_input_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], action: str
) -> None:
    # was: `fap import g.fap -o g.fap` and `fap export r.ifp -o r.ifp` destroyed the input
    path = tmp_path / ("g.fap" if action == "import" else "r.ifp")
    if action == "import":
        path.write_bytes((DATA / "valid_minimal.fap").read_bytes())
    else:
        write_recording(path, _tracked_like())
    before = path.read_bytes()
    assert main(["fap", action, str(path), "-o", str(tmp_path / "." / path.name)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("inkface: error: refusing to write ") and err.count("\n") == 1
    assert f"it is the input {path}" in err
    assert path.read_bytes() == before and sorted(os.listdir(tmp_path)) == [path.name]


def test_fap_frame_rate_outside_1_to_1000_names_the_file(tmp_path: Path) -> None:
    # was: 0.0001 fps imported (render then divided by zero); 2000 fps failed without the file
    for fps in ("0.0001", "2000"):
        path = tmp_path / f"fps{fps}.fap"
        path.write_text(f"2.1 x {fps} 0\n")
        with pytest.raises(ProtocolError) as info:
            read_fap_recording(path)
        assert str(info.value) == (
            f"{path}: line 1: header fps is '{fps}', expected a number in 1..1000"
        )
    with pytest.raises(ProtocolError, match="fps is 0.5, it must be a number in 1..1000"):
        FapSequence(0.5, np.zeros((0, 68), bool), np.zeros((0, 68), np.int64))


def test_fap_import_of_a_device_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # was: `fap import /dev/zero` read until MemoryError
    assert main(["fap", "import", "/dev/zero", "-o", str(tmp_path / "z.ifp")]) == 2
    assert capsys.readouterr().err == (
        "inkface: error: FAP file /dev/zero is a character device, not a regular file: "
        "a FAP file is read only from a regular file of at most 32 MiB\n"
    )
    assert list(tmp_path.iterdir()) == []


def test_the_extra_record_holds_the_unused_faps_of_any_readable_fap_file() -> None:
    """The limits fit together: the largest .fap read_fap takes imports and reads back."""
    import msgpack

    from inkface.protocol import EXTRA_LIMIT, FAP_FILE_LIMIT, IFP_FILE_LIMIT

    def extra_bytes(frames: int) -> int:
        sequence = FapSequence(25.0, np.zeros((frames, 68), bool), np.zeros((frames, 68)))
        return len(msgpack.packb(recording_from_fap(sequence).extra, use_bin_type=True))

    per_frame = (extra_bytes(2000) - extra_bytes(1000)) / 1000
    most_frames = FAP_FILE_LIMIT // 136  # a frame is at least a 68-entry mask line (136 bytes)
    largest = extra_bytes(1000) + per_frame * (most_frames - 1000)
    assert largest <= EXTRA_LIMIT
    assert largest + 15 * most_frames + 65_546 + 9 <= IFP_FILE_LIMIT


def test_any_recording_is_read_by_its_extension(tmp_path: Path) -> None:
    """``.fap`` (any case) through the FAP reader, anything else as an ``.ifp``; each with
    its own limit and messages."""
    recording = _tracked_like(30)
    write_fap(tmp_path / "face.FAP", fap_from_recording(recording))
    write_recording(tmp_path / "face.ifp", recording)
    write_recording(tmp_path / "face.rec", recording)
    for name in ("face.FAP", "face.ifp", "face.rec"):
        again = read_any_recording(tmp_path / name)
        assert np.array_equal(again.codes, recording.codes), name
        assert np.array_equal(again.tracked, recording.tracked), name
    assert read_any_recording(tmp_path / "face.FAP").metadata["source"] == str(
        tmp_path / "face.FAP"
    )
    with pytest.raises(OSError, match="^FAP file .*gone.fap does not exist$"):
        read_any_recording(tmp_path / "gone.fap")
    with pytest.raises(OSError, match="^recording .*gone.ifp does not exist$"):
        read_any_recording(str(tmp_path / "gone.ifp"))
    (tmp_path / "text.ifp").write_text("2.1 x 30 1\n")
    with pytest.raises(ProtocolError, match="^" + re.escape(str(tmp_path / "text.ifp")) + ": "):
        read_any_recording(tmp_path / "text.ifp")
    truncated = (tmp_path / "face.ifp").read_bytes()[:-5]
    (tmp_path / "cut.ifp").write_bytes(truncated)
    assert read_any_recording(tmp_path / "cut.ifp").truncated
