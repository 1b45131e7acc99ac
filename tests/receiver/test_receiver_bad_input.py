"""Bad input through the real ``inkface`` front door: one ``inkface: error:`` line, exit 2.

Each case here was a bug found by trying what a user gets wrong (review, issue Q).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from inkface import cli
from inkface.authoring.preview import parse_grid
from inkface.protocol import Recording, write_recording
from inkface.receiver.artset import ArtSetError, resolve_artset
from inkface.receiver.images import write_png


def _fails(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """Run the CLI; it must exit 2 (returned or via SystemExit) with one error line."""
    try:
        code = cli.main(argv)
    except SystemExit as exit_info:
        code = exit_info.code  # type: ignore[assignment]
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    # a usage error names its command (inkface artset list: error: ...), argparse's way
    assert len(lines) == 1 and lines[0].startswith("inkface") and ": error: " in lines[0], err
    assert "Traceback" not in err and ".tmp" not in err
    return lines[0]


def test_usage_errors_are_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    # was: a usage block plus "inkface artset list: error: ..." (two or more lines)
    line = _fails(capsys, ["artset", "list", "extra"])
    assert "unrecognized arguments: extra" in line and "inkface artset list --help" in line
    assert "invalid choice: 'bogus'" in _fails(capsys, ["artset", "bogus"])
    assert "required: ACTION" in _fails(capsys, ["fap"])


def test_preview_grid_is_checked(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    # was: SystemExit(text) with exit 1; 1000x1000 ran for minutes
    out = str(tmp_path / "s.png")
    assert "is not COLSxROWS" in _fails(
        capsys, ["artset", "preview", "x", "-o", out, "--grid", "a"]
    )
    line = _fails(capsys, ["artset", "preview", "x", "-o", out, "--grid", "1000x1000"])
    assert "out of range: each side must be 1..16" in line
    assert parse_grid("6X4") == (6, 4)
    with pytest.raises(Exception, match="out of range"):
        parse_grid("0x3")


def test_preview_output_is_checked_before_the_work(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, tiny_artset_path: Path
) -> None:
    # was: "No such file or directory: /…/nodir/.s.png.5sz63g8s.tmp" after building the sheet
    bad = tmp_path / "nodir" / "s.png"
    line = _fails(capsys, ["artset", "preview", str(tiny_artset_path), "-o", str(bad)])
    assert (
        line
        == f"inkface: error: cannot write contact sheet {bad}: folder {bad.parent} does not exist"
    )
    line = _fails(capsys, ["artset", "preview", str(tiny_artset_path), "-o", str(tmp_path)])
    assert line.endswith(f"contact sheet {tmp_path}: it is a folder")


def test_a_file_that_is_not_a_manifest_is_not_an_art_set(tmp_path: Path) -> None:
    # was: "x.ifp: error: manifest is not UTF-8 ..." / "format is None ..."
    stray = tmp_path / "face.png"
    write_png(stray, [[[0, 0, 0, 255]]])
    with pytest.raises(ArtSetError, match=r"face\.png is not an art set: give its folder"):
        resolve_artset(stray)


def test_render_rejects_a_wrong_kind_of_art_set_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    rec = tmp_path / "r.ifp"
    write_recording(rec, Recording.from_parameters(30.0, [[0.5] * 10]))
    line = _fails(capsys, ["render", str(rec), "--artset", str(rec), "-o", "null"])
    assert "r.ifp is not an art set" in line
    line = _fails(capsys, ["render", str(tmp_path), "--artset", "ink", "-o", "null"])
    assert line.endswith(f"recording {tmp_path} is a folder, not a file")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["bench", "morph", "--frames", "0"], "--frames is 0, it must be at least 1"),
        (["bench", "morph", "--queries", "-5"], "--queries is -5, it must be at least 1"),
        (["bench", "morph", "--size", "3x3"], "out of range"),
        (["bench", "render", "--frames", "5"], "--frames is 5, it must be at least 200"),
        (["bench", "render", "--reference-frames", "0"], "--reference-frames is 0"),
    ],
)
def test_bench_counts_are_checked(
    capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    # was: bench morph --queries 0 -> IndexError traceback, --frames 0 -> NaN figures;
    # bench render silently ran 200 frames for --frames 5 / -1
    assert message in _fails(capsys, argv)


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_sink_open_failure_names_the_output_not_the_temporary() -> None:
    # was: "No such file or directory: /proc/.out.mp4.66ph7pn5.tmp"
    from inkface.receiver.sinks import SinkError, open_sink

    for spec, what in (("/proc/inkface-q.mp4", "video"), ("/proc/inkface-q/", "PNG sequence")):
        with pytest.raises(SinkError, match=f"cannot write {what} /proc/inkface-q") as info:
            open_sink(spec, (64, 48), 30.0)
        assert ".tmp" not in str(info.value)


def test_sink_parent_that_is_a_file(tmp_path: Path) -> None:
    # was: "folder x.ifp does not exist" for a parent that exists but is a file
    from inkface.receiver.sinks import SinkError, open_sink

    (tmp_path / "x.ifp").write_bytes(b"")
    with pytest.raises(SinkError, match=r"x\.ifp is not a folder"):
        open_sink(tmp_path / "x.ifp" / "out.mp4", (64, 48), 30.0)


def test_training_profile_that_is_a_folder(tmp_path: Path) -> None:
    from inkface.receiver.training import TrainingError, load_training

    with pytest.raises(TrainingError, match="is a folder, not a training profile"):
        load_training(tmp_path)
    (tmp_path / "bin.json").write_bytes(b"\x89PNG")
    with pytest.raises(TrainingError, match=r"not a readable training profile \(not UTF-8 text\)"):
        load_training(tmp_path / "bin.json")
