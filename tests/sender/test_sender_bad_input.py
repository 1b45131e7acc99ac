"""Bad input to the finished sender commands through the real front door (review, issue Q).

Every check here runs before any video is opened, so no real footage is needed.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from inkface import cli
from inkface.authoring.from_video import FromVideoError, build_from_video
from inkface.commands.bridge import BridgeConfig, BridgeDaemon, BridgeError


def _fails(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    code = cli.main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("inkface: error: "), err
    return lines[0]


def test_from_video_checks_the_output_first(tmp_path: Path) -> None:
    # was: made every missing parent folder; wrote into a non-empty folder; a file -> EEXIST
    video = tmp_path / "never-opened.mp4"
    with pytest.raises(FromVideoError, match="folder .*nodir does not exist"):
        build_from_video(video, tmp_path / "nodir" / "set")
    (tmp_path / "file").write_text("x")
    with pytest.raises(FromVideoError, match="it is a file, not a folder"):
        build_from_video(video, tmp_path / "file")
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    with pytest.raises(FromVideoError, match="holds files and is not an art set"):
        build_from_video(video, tmp_path / "busy")
    assert not (tmp_path / "nodir").exists()
    assert [p.name for p in (tmp_path / "busy").iterdir()] == ["notes.txt"]


@pytest.mark.parametrize(
    ("words", "message"),
    [
        (["--mouths", "0"], "--mouths is 0, it must be 1..32"),
        (["--eyes", "99"], "--eyes is 99, it must be 1..32"),
        (["--max-frames", "0"], "--max-frames is 0, it must be at least 3"),
    ],
)
def test_from_video_checks_counts(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, words: list[str], message: str
) -> None:
    # was: --mouths 0 built a set with one mouth; --max-frames -4 "only 0 of 0 frames tracked"
    argv = ["artset", "from-video", str(tmp_path / "v.mp4"), "-o", str(tmp_path / "s"), *words]
    assert message in _fails(capsys, argv)


def test_train_checks_its_outputs_before_tracking(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    # was: --sheet in a missing folder failed after the tracking and after the profile was saved
    base = ["train", "--artset", "ink", "--video", str(tmp_path / "v.mp4"), "--auto"]
    profile = tmp_path / "p.json"
    sheet = tmp_path / "nodir" / "s.png"
    line = _fails(capsys, [*base, "-o", str(profile), "--sheet", str(sheet)])
    assert line.endswith(
        f"cannot write contact sheet {sheet}: folder {sheet.parent} does not exist"
    )
    assert not profile.exists()
    line = _fails(capsys, [*base, "-o", str(tmp_path)])
    assert line.endswith(f"cannot write training profile {tmp_path}: it is a folder")


def _config(**changes: object) -> BridgeConfig:
    fields: dict[str, object] = {
        "source": "osf",
        "listen": ("127.0.0.1", 0),
        "to": ("127.0.0.1", 9),
    }
    return BridgeConfig(**{**fields, **changes})  # type: ignore[arg-type]


def test_bridge_checks_idle_and_stats_path(tmp_path: Path) -> None:
    # was: --idle -1 silently became --hold; a bad --stats-json failed only after the run
    with pytest.raises(BridgeError, match="--idle is -1.0, it must be positive"):
        _config(idle=-1.0)
    with pytest.raises(Exception, match="cannot write stats .*: folder .* does not exist"):
        _config(stats_json=tmp_path / "nodir" / "s.json")


def test_bridge_resolves_its_destination_once_at_start() -> None:
    # was: an unknown --to host was accepted and every datagram failed silently
    with pytest.raises(BridgeError, match=r"cannot send to nosuchhost\.invalid:9"):
        BridgeDaemon(_config(to=("nosuchhost.invalid", 9)))
    daemon = BridgeDaemon(_config(to=("localhost", 9)))
    try:
        assert daemon._to[0] in ("127.0.0.1", "::1")
    finally:
        daemon._rx.close()
        daemon._tx.close()
