"""``inkface track`` end to end on a short real clip, and its clean failures."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import av
import numpy as np
import pytest
import trackhelpers

from inkface import cli
from inkface.protocol import read_recording
from inkface.sender.profile import load_profile
from inkface.sender.tracker import FEATURE_COLUMNS

FRAMES = 30


@pytest.fixture(scope="module")
def track_run(shared_data: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    clip = trackhelpers.clip_path(shared_data)
    out = tmp_path_factory.mktemp("track")
    paths = {
        "rec": out / "rec.ifp",
        "csv": out / "m.csv",
        "mp4": out / "overlay.mp4",
        "profile": out / "me.json",
    }
    code = cli.main(
        [
            "track",
            str(clip),
            "-o",
            str(paths["rec"]),
            "--measurements",
            str(paths["csv"]),
            "--overlay",
            str(paths["mp4"]),
            "--profile",
            str(paths["profile"]),
            "--max-frames",
            str(FRAMES),
        ]
    )
    assert code == 0
    return paths


def test_writes_a_recording(track_run: dict[str, Path]) -> None:
    recording = read_recording(track_run["rec"])
    assert len(recording) == FRAMES and recording.fps == pytest.approx(30.0)
    assert recording.tracked.all()
    assert (
        recording.metadata["tool"] == "inkface track" and recording.metadata["normalised"] is True
    )
    params = recording.parameters()
    assert np.isfinite(params).all()


def test_measurements_csv_columns(track_run: dict[str, Path]) -> None:
    with track_run["csv"].open(newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    assert tuple(rows[0]) == FEATURE_COLUMNS
    assert rows[0][:6] == [
        "frame",
        "tracked",
        "pupil_left_x",
        "pupil_left_y",
        "pupil_right_x",
        "pupil_right_y",
    ]
    assert len(rows) == FRAMES + 1
    for index, row in enumerate(rows[1:]):
        assert row[0] == str(index) and row[1] == "1"
        values = [float(v) for v in row[2:]]
        assert all(0 <= v < 480 for v in values)  # source-frame pixels of a 480x480 clip
        assert values[0] > values[2]  # subject's left pupil is on the viewer's right


def test_overlay_is_h264_with_every_frame(track_run: dict[str, Path]) -> None:
    with av.open(str(track_run["mp4"])) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264"
        assert (stream.width, stream.height) == (480, 480)
        assert sum(1 for _ in container.decode(stream)) == FRAMES
    assert not list(track_run["mp4"].parent.glob(".*"))  # no temporary files left


def test_profile_is_created_then_reused(
    track_run: dict[str, Path], shared_data: Path, tmp_path: Path
) -> None:
    profile = load_profile(track_run["profile"])
    assert profile.frames == FRAMES
    before = json.loads(track_run["profile"].read_text(encoding="utf-8"))
    again = tmp_path / "again.ifp"
    code = cli.main(
        [
            "track",
            str(trackhelpers.clip_path(shared_data)),
            "-o",
            str(again),
            "--profile",
            str(track_run["profile"]),
            "--max-frames",
            "10",
        ]
    )
    assert code == 0
    assert (
        json.loads(track_run["profile"].read_text(encoding="utf-8")) == before
    )  # reused, not rewritten
    first, second = read_recording(track_run["rec"]), read_recording(again)
    np.testing.assert_array_equal(first.codes[:10], second.codes)


def test_no_face_is_a_one_line_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    video = trackhelpers.no_face_video(tmp_path)
    out = tmp_path / "x.ifp"
    code = cli.main(
        [
            "track",
            str(video),
            "-o",
            str(out),
            "--measurements",
            str(tmp_path / "x.csv"),
            "--overlay",
            str(tmp_path / "x.mp4"),
        ]
    )
    err = capsys.readouterr().err
    assert code != 0
    assert err.startswith("inkface: error: no face found") and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["noface.mp4"]  # nothing half-written


@pytest.mark.parametrize("source", ["missing.mp4", "garbage.mp4"])
def test_bad_source_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], source: str
) -> None:
    path = tmp_path / source
    if source == "garbage.mp4":
        path.write_bytes(b"\0" * 1000)
    code = cli.main(["track", str(path), "-o", str(tmp_path / "x.ifp")])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("inkface: error:") and err.count("\n") == 1
    assert not (tmp_path / "x.ifp").exists()


@pytest.mark.parametrize("flag", ["-o", "--overlay", "--measurements"])
def test_an_output_that_is_the_source_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], flag: str
) -> None:
    # was: `inkface track v.mp4 -o v.mp4` replaced the video by the recording
    video = tmp_path / "v.mp4"
    video.write_bytes(b"\0" * 1000)  # refused before the source is even opened
    words = ["track", str(video), "-o", str(video if flag == "-o" else tmp_path / "r.ifp")]
    if flag != "-o":
        words += [flag, str(video)]
    assert cli.main(words) == 2
    err = capsys.readouterr().err
    assert err.startswith("inkface: error: refusing to write ") and err.count("\n") == 1
    assert f"it is the input {video}" in err
    assert video.read_bytes() == b"\0" * 1000 and sorted(os.listdir(tmp_path)) == ["v.mp4"]


def test_an_output_that_is_the_existing_profile_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    video, profile = tmp_path / "v.mp4", tmp_path / "me.json"
    video.write_bytes(b"\0" * 1000)
    profile.write_text("{}")
    code = cli.main(["track", str(video), "-o", str(profile), "--profile", str(profile)])
    assert code == 2
    assert f"refusing to write recording {profile}: it is the input" in capsys.readouterr().err
    assert profile.read_text() == "{}"
