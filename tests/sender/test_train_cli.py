"""`inkface train` end to end on a real video, and the effect of the profile it writes."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from inkface.cli import main
from inkface.protocol import parameters_from_landmarks
from inkface.receiver.artset import ArtSet, load_artset
from inkface.receiver.training import apply_training, load_training
from inkface.sender.capture import open_source
from inkface.sender.tracker import FaceTracker

CLIP = "liveportrait_d0"  # neutral, a broad smile, a blink, back to neutral


@pytest.fixture(scope="module")
def video(shared_data: Path) -> Path:
    return shared_data / "video" / f"{CLIP}.mp4"


@pytest.fixture(scope="module")
def trained(video: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("train")
    profile, sheet = folder / "me.json", folder / "sheet.png"
    code = main(
        [
            "train",
            "--artset",
            "ink",
            "--video",
            str(video),
            "-o",
            str(profile),
            "--auto",
            "--sheet",
            str(sheet),
        ]
    )
    assert code == 0
    return profile, sheet


def test_auto_training_writes_a_profile_and_a_sheet(trained: tuple[Path, Path]) -> None:
    profile_path, sheet = trained
    profile = load_training(profile_path)
    artset = load_artset("ink")
    assert {p.drawing for p in profile.picks if p.part == "mouths"} == {
        d.name for d in artset.mouths.drawings
    }
    assert any(p.how == "auto" for p in profile.picks)
    image = cv2.imread(str(sheet))
    assert image is not None and image.shape[0] > 200 and image.shape[1] > 400


def _weights(artset: ArtSet, rows: np.ndarray, drawing: str) -> float:
    names = [d.name for d in artset.mouths.drawings]
    index = names.index(drawing)
    dense = [artset.mouths.mapping.blend(row[7:10]).dense(len(names))[index] for row in rows]
    return float(np.mean(dense))


def test_the_profile_gives_the_smile_more_weight_on_smiling_frames(
    trained: tuple[Path, Path], video: Path, shared_data: Path
) -> None:
    tracker = FaceTracker()
    with open_source(video) as source:
        measured = [tracker.update(frame) for frame in source]
    params = np.array([m.parameters for m in measured])
    tracked = np.array([m.tracked for m in measured])
    # "smiling" is decided by an outside tracker (OpenSeeFace), not by ours
    reference = np.load(shared_data / "reference_osf" / f"{CLIP}.npz")
    size = (int(reference["width"]), int(reference["height"]))
    width = np.array([parameters_from_landmarks(p, size)[7] for p in reference["landmarks"]])
    smiling = tracked & (width >= np.percentile(width, 75))
    assert smiling.sum() >= 10
    defaults = load_artset("ink")
    personal = apply_training(defaults, load_training(trained[0]))
    before = _weights(defaults, params[smiling], "smile")
    after = _weights(personal, params[smiling], "smile")
    print(f"smile weight on smiling frames: defaults {before:.3f}, trained {after:.3f}")
    assert after > before


@pytest.mark.parametrize(
    ("pick", "message"),
    [
        ("mouth:grin=3", "no mouths drawing 'grin'"),
        ("nose:smile=3", "unknown part 'nose'"),
        ("mouth:smile=x", "is not a whole number"),
        ("mouth:smile=99999", "out of range"),
        ("smile", "expected PART:DRAWING=FRAME"),
    ],
)
def test_bad_picks_get_one_line_errors(
    pick: str, message: str, video: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(
        [
            "train",
            "--artset",
            "ink",
            "--video",
            str(video),
            "-o",
            str(tmp_path / "p.json"),
            "--pick",
            pick,
        ]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "p.json").exists()


def test_a_frame_without_a_face_is_refused(
    video: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "frames"
    folder.mkdir()
    with open_source(video) as source:
        for index, frame in enumerate(source):
            if index == 30:
                break
            cv2.imwrite(str(folder / f"{index:03d}.png"), frame if index < 25 else frame * 0)
    code = main(
        [
            "train",
            "--artset",
            "ink",
            "--video",
            str(folder),
            "-o",
            str(tmp_path / "p.json"),
            "--pick",
            "mouth:smile=27",
            "--json",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert "not tracked in frame 27" in err


def test_nothing_to_train(video: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert (
        main(["train", "--artset", "ink", "--video", str(video), "-o", str(tmp_path / "p.json")])
        == 2
    )
    assert "nothing to train" in capsys.readouterr().err


def test_json_report(
    trained: tuple[Path, Path], video: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    profile = load_training(trained[0])
    neutral = next(p for p in profile.picks if p.drawing == "neutral" and p.frame is not None)
    code = main(
        [
            "train",
            "--artset",
            "ink",
            "--video",
            str(video),
            "-o",
            str(tmp_path / "p.json"),
            "--pick",
            f"mouth:neutral={neutral.frame}",
            "--json",
        ]
    )
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert report["picks"]["mouths"]["neutral"]["how"] == "pick"
    assert {row["drawing"] for row in report["leave_one_out"]["mouths"]} >= {"neutral", "smile"}
