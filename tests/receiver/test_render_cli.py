"""``inkface render``: recordings to real files, a real pipe and the error paths, end to end."""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from inkface import cli
from inkface.protocol import NEUTRAL, Recording, param_index, write_recording
from inkface.receiver.artset import ArtSet

pytest.importorskip("moderngl")

SIZE = (320, 240)


def _segments() -> np.ndarray:
    """40 frames: neutral, mouth wide open, eyes closed + brows down, neutral (10 each)."""
    frames = np.tile(NEUTRAL, (40, 1))
    frames[10:20, param_index("lip_lower")] = 0.8
    frames[10:20, param_index("lip_upper")] = 0.35
    frames[10:20, param_index("mouth_width")] = 0.7
    for name in ("eyelid_left", "eyelid_right"):
        frames[20:30, param_index(name)] = 0.01
    for name in ("brow_left", "brow_right"):
        frames[20:30, param_index(name)] = 0.15
    return frames


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rec") / "face.ifp"
    write_recording(path, Recording.from_parameters(30.0, _segments(), metadata={"source": "test"}))
    return path


def _decode(path: Path) -> tuple[list[np.ndarray], tuple[str, str, object]]:
    import av

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        info = (stream.codec_context.name, stream.codec_context.pix_fmt, stream.average_rate)
        frames = [f.to_ndarray(format="rgb24").astype(np.int16) for f in container.decode(video=0)]
    return frames, info


def _cli(recording: Path, artset: Path) -> list[str]:
    """The command line of ``inkface render REC --artset ART`` in a child process."""
    return [sys.executable, "-m", "inkface.cli", "render", str(recording), "--artset", str(artset)]


def _render(*words: object) -> int:
    return cli.main(["render", *[str(w) for w in words]])


def _output_box(artset: ArtSet, region: object) -> tuple[slice, slice]:
    """Rows and columns of the output that a canvas region covers in the neutral pose (+2 px)."""
    from inkface.receiver.reference import canvas_to_output

    r = region
    corners = np.array(
        [[r.x, r.y], [r.x + r.width, r.y], [r.x, r.y + r.height], [r.x + r.width, r.y + r.height]]
    )  # type: ignore[attr-defined]
    matrix = canvas_to_output(artset, NEUTRAL, SIZE)
    points = corners @ matrix[:, :2].T + matrix[:, 2]
    (x0, y0), (x1, y1) = np.floor(points.min(axis=0)) - 2, np.ceil(points.max(axis=0)) + 2
    return slice(max(0, int(y0)), int(y1)), slice(max(0, int(x0)), int(x1))


def test_mp4_frames_change_with_mouth_and_eyes(
    recording: Path,
    tiny_artset_path: Path,
    tiny_artset: ArtSet,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    out = tmp_path / "face.mp4"
    assert _render(recording, "--artset", tiny_artset_path, "-o", out, "--size", "320x240") == 0
    # was: nothing said unless stderr was a terminal; now one line: what, how much, where
    assert capsys.readouterr().err == (
        f"inkface render: wrote 40 frames (1.33 s at 30 fps, 320x240) to {out}\n"
    )
    frames, (codec, pix_fmt, rate) = _decode(out)
    assert (codec, pix_fmt, rate) == ("h264", "yuv420p", 30)
    assert len(frames) == 40
    assert frames[0].shape == (SIZE[1], SIZE[0], 3)
    neutral, mouth, eyes = frames[2], frames[12], frames[22]  # same head (even frames)
    assert np.abs(neutral - frames[4]).mean() < 1.0  # nothing changes while neutral
    assert np.abs(neutral - frames[32]).mean() < 1.0  # ... and it comes back
    mouth_change = np.abs(mouth - neutral).mean(axis=2)
    eyes_change = np.abs(eyes - neutral).mean(axis=2)
    # Each change sits where its region lands on the output (and only there).
    for change, region in [
        (mouth_change, tiny_artset.layout.mouth),
        (eyes_change, tiny_artset.layout.eyes),
    ]:
        box = _output_box(tiny_artset, region)
        inside = change[box].sum() / change.sum()
        assert change[box].mean() > 3.0 and inside > 0.9, (region, change[box].mean(), inside)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["face.mp4"]


def test_fps_resampling_frames_and_png_folder(
    recording: Path, tiny_artset_path: Path, tmp_path: Path
) -> None:
    out = tmp_path / "frames"
    assert (
        _render(
            recording,
            "--artset",
            tiny_artset_path,
            "-o",
            f"{out}/",
            "--size",
            "64x48",
            "--fps",
            "15",
        )
        == 0
    )
    assert len(list(out.glob("frame_*.png"))) == 20  # 40 frames at 30 fps -> 20 at 15
    assert (
        _render(
            recording, "--artset", tiny_artset_path, "-o", out, "--size", "64x48", "--frames", "7"
        )
        == 0
    )
    assert sorted(p.name for p in out.iterdir()) == [f"frame_{i:06d}.png" for i in range(7)]


def test_webm_and_null(recording: Path, tiny_artset_path: Path, tmp_path: Path) -> None:
    out = tmp_path / "face.webm"
    assert (
        _render(
            recording, "--artset", tiny_artset_path, "-o", out, "--size", "160x120", "--frames", "6"
        )
        == 0
    )
    frames, (codec, _, _) = _decode(out)
    assert codec == "vp9" and len(frames) == 6
    assert _render(recording, "--artset", tiny_artset_path, "-o", "null", "--size", "64x48") == 0


def test_schedule_holds_frames() -> None:
    from inkface.commands.render import frame_schedule

    rec = Recording.from_parameters(10.0, np.tile(NEUTRAL, (5, 1)))
    assert frame_schedule(rec, 10.0).tolist() == [0, 1, 2, 3, 4]
    assert frame_schedule(rec, 20.0).tolist() == [0, 0, 1, 1, 2, 2, 3, 3, 4, 4]
    assert frame_schedule(rec, 5.0).tolist() == [0, 2]  # 0.5 s at 5 fps: two frames
    assert frame_schedule(rec, 10.0, limit=2).tolist() == [0, 1]
    timed = Recording.from_parameters(10.0, np.tile(NEUTRAL, (3, 1)), times=[0.0, 0.25, 0.3])
    assert frame_schedule(timed, 10.0).tolist() == [0, 0, 0, 2]  # real timestamps are honoured


def test_raw_pipe_into_another_process(recording: Path, tiny_artset_path: Path) -> None:
    command = [*_cli(recording, tiny_artset_path), "-o", "-", "--size", "64x48", "--frames", "5"]
    result = subprocess.run(command, capture_output=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr.decode()
    assert len(result.stdout) == 5 * 64 * 48 * 3
    frames = np.frombuffer(result.stdout, np.uint8).reshape(5, 48, 64, 3)
    assert (frames[:, 0, 0] == 255).all()  # white background
    assert (frames[0] != 255).any()  # and a face


def test_progress_bar_on_a_terminal(
    recording: Path, tiny_artset_path: Path, tmp_path: Path
) -> None:
    try:
        master, slave = os.openpty()
    except OSError:
        pytest.skip("no pseudo-terminal here")
    command = [*_cli(recording, tiny_artset_path), "-o", "null", "--size", "64x48"]
    try:
        with subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=slave) as child:
            os.close(slave)
            chunks = []
            while True:
                try:
                    chunk = os.read(master, 4096)
                except OSError:
                    break
                if not chunk:
                    break
                chunks.append(chunk)
            assert child.wait(timeout=120) == 0
    finally:
        os.close(master)
    text = b"".join(chunks).decode(errors="replace")
    assert "rendering" in text and "40/40" in text and "100%" in text
    assert "wrote 40 frames" in text


def test_fap_input(tiny_artset_path: Path, tmp_path: Path) -> None:
    # was: importorskip("protocol"), the folder's bare name, so this always skipped
    from inkface.protocol import fap_from_recording, write_fap

    fap = tmp_path / "face.fap"
    write_fap(fap, fap_from_recording(Recording.from_parameters(25.0, _segments()[:12])))
    out = tmp_path / "frames"
    assert _render(fap, "--artset", tiny_artset_path, "-o", out, "--size", "64x48") == 0
    assert len(list(out.glob("*.png"))) == 12


def test_training_profile_changes_the_output(
    recording: Path, tiny_artset: ArtSet, tmp_path: Path
) -> None:
    training = pytest.importorskip("inkface.receiver.training")
    mouths = tiny_artset.mouths
    names = [d.name for d in mouths.drawings]
    # This user's "neutral" face is the open-mouth drawing and vice versa.
    swapped = {names[0]: mouths.drawings[2].training, names[2]: mouths.drawings[0].training}
    picks = tuple(
        training.TrainingPick("mouths", name, frame, tuple(float(v) for v in point))
        for frame, (name, point) in enumerate(swapped.items())
    )
    profile = tmp_path / "me.json"
    training.save_training(profile, training.TrainingProfile(tiny_artset.name, "test", 30.0, picks))
    plain, trained = tmp_path / "plain", tmp_path / "trained"
    root = tiny_artset.root
    assert (
        _render(recording, "--artset", root, "-o", plain, "--size", "64x48", "--frames", "1") == 0
    )
    assert (
        _render(
            recording,
            "--artset",
            root,
            "-o",
            trained,
            "--size",
            "64x48",
            "--frames",
            "1",
            "--training",
            profile,
        )
        == 0
    )
    assert (plain / "frame_000000.png").read_bytes() != (trained / "frame_000000.png").read_bytes()


def test_background_flag(recording: Path, tiny_artset_path: Path, tmp_path: Path) -> None:
    from inkface.commands.render import RenderError, parse_background

    assert parse_background("#102030") == (16, 32, 48)
    assert parse_background("#10203040") == (16, 32, 48, 64)
    assert parse_background("1,2,3") == (1, 2, 3)
    for bad in ["#12", "1,2", "300,0,0", str(tmp_path / "none.png")]:
        with pytest.raises(RenderError, match="background"):
            parse_background(bad)
    command = [*_cli(recording, tiny_artset_path), "-o", "-", "--size", "64x48", "--frames", "1"]
    command += ["--background", "#00ff00"]
    result = subprocess.run(command, capture_output=True, timeout=120, check=True)
    assert np.frombuffer(result.stdout, np.uint8)[:3].tolist() == [0, 255, 0]


@pytest.mark.parametrize(
    ("words", "message"),
    [
        (["{missing}", "--artset", "{artset}", "-o", "{out}/a.mp4"], "does not exist"),
        (["{rec}", "--artset", "no-such-art-set", "-o", "{out}/a.mp4"], "no-such-art-set"),
        (["{rec}", "--artset", "{artset}", "-o", "{out}/no/such/dir/a.mp4"], "does not exist"),
        (["{rec}", "--artset", "{artset}", "-o", "{out}/a.avi"], "unknown sink"),
        (["{rec}", "--artset", "{artset}", "-o", "{out}/a.mp4", "--size", "big"], "WIDTHxHEIGHT"),
        (["{rec}", "--artset", "{artset}", "-o", "{out}/a.mp4", "--size", "321x240"], "odd side"),
        (["{rec}", "--artset", "{artset}", "-o", "{out}/a.mp4", "--fps", "0"], "--fps"),
        (["{junk}", "--artset", "{artset}", "-o", "{out}/a.mp4"], "junk.ifp"),
        (
            ["{rec}", "--artset", "{artset}", "-o", "{out}/a.mp4", "--training", "{missing}"],
            "training profile",
        ),
    ],
)
def test_errors_are_one_line_and_write_nothing(
    words: list[str],
    message: str,
    recording: Path,
    tiny_artset_path: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    (tmp_path / "junk.ifp").write_bytes(b"this is not a recording")
    out = tmp_path / "out"
    out.mkdir()
    values = {"rec": recording, "artset": tiny_artset_path, "out": out,
              "missing": tmp_path / "missing.ifp", "junk": tmp_path / "junk.ifp"}  # fmt: skip
    assert _render(*[w.format(**values) for w in words]) == 2
    err = capsys.readouterr().err
    assert err.startswith("inkface: error: ") and message in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert list(out.iterdir()) == []


@pytest.mark.skipif(not os.environ.get("DISPLAY"), reason="DISPLAY is not set: run under xvfb-run")
def test_render_to_a_window(recording: Path, tiny_artset_path: Path) -> None:
    started = time.monotonic()
    assert _render(recording, "--artset", tiny_artset_path, "-o", "window", "--frames", "9") == 0
    assert time.monotonic() - started >= 8 / 30  # paced to the recording's 30 fps


def _ifp_with(fps: float, *ms: int) -> bytes:
    import struct
    import zlib

    import msgpack

    header = msgpack.packb({"fps": fps, "units": "inkface-params-1", "metadata": {}})
    data = b"\x89IFP\r\n\x1a\n" + struct.pack(">BH", 1, len(header)) + header
    for t in ms:
        data += struct.pack(">B10sI", 1, bytes([128, 115, 128, 88, 88, 89, 89, 131, 128, 88]), t)
    return data + struct.pack(">BII", 0xFF, len(ms), zlib.crc32(data))


def _render_within(seconds: float, *words: object) -> int:
    """``_render(*words)`` in a thread: a read that blocks (a FIFO) fails the test, not hangs."""
    import threading

    result: list[int | BaseException] = []

    def target() -> None:
        try:
            result.append(_render(*words))
        except BaseException as error:  # noqa: BLE001 - re-raised in the test's thread
            result.append(error)

    worker = threading.Thread(target=target, daemon=True)
    worker.start()
    worker.join(seconds)
    assert not worker.is_alive(), f"render {words[0]} did not finish in {seconds} s"
    if isinstance(result[0], BaseException):
        raise result[0]
    return result[0]


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("/dev/zero", "recording /dev/zero is a character device, not a regular file"),
        ("fifo", "fifo.ifp is a FIFO (named pipe), not a regular file"),
        ("gap", "frame 1 field time_ms is 4294967295, 4294967295 ms after the previous frame"),
        ("slow", "recording fps is 0.0001, it must be a number in 1..1000"),
        ("--fps", "--fps 0.0001 must be in 1..1000"),
    ],
)
def test_endless_or_unplayable_inputs_are_one_line_and_leave_no_temp_file(
    case: str,
    message: str,
    recording: Path,
    tiny_artset_path: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    # was: MemoryError (/dev/zero), a hang (FIFO), MemoryError (a frame at 0xffffffff ms),
    # ZeroDivisionError and a 0-byte .a.mp4.XXXX.tmp (0.0001 fps, or --fps 0.0001)
    inputs = tmp_path / "in"
    inputs.mkdir()
    os.mkfifo(inputs / "fifo.ifp")
    (inputs / "gap.ifp").write_bytes(_ifp_with(30.0, 0, 0xFFFFFFFF))
    (inputs / "slow.ifp").write_bytes(_ifp_with(0.0001, 0, 1))
    source = {"fifo": inputs / "fifo.ifp", "gap": inputs / "gap.ifp",
              "slow": inputs / "slow.ifp", "--fps": recording}.get(case, Path(case))  # fmt: skip
    out = tmp_path / "out"
    out.mkdir()
    extra = ["--fps", "0.0001"] if case == "--fps" else []
    code = _render_within(30, source, "--artset", tiny_artset_path, "-o", out / "a.mp4", *extra)
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("inkface: error: ") and message in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert list(out.iterdir()) == []


@pytest.mark.parametrize("name", ["r.mp4", "r.ifp", "link"])
def test_output_that_is_the_input_is_refused(
    name: str, recording: Path, tiny_artset_path: Path, tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    # was: `render r.mp4 -o r.mp4` (an .ifp named .mp4) replaced the recording by the video
    source = tmp_path / ("r.mp4" if name == "link" else name)
    source.write_bytes(recording.read_bytes())
    output = source
    if name == "link":
        output = tmp_path / "link.mp4"
        output.symlink_to(source)
    assert _render(source, "--artset", tiny_artset_path, "-o", output) == 2
    err = capsys.readouterr().err
    assert err == (
        f"inkface: error: refusing to write render output {output}: it is the input {source}, "
        "which writing would destroy\n"
    )
    assert source.read_bytes() == recording.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted({source.name, output.name})


@pytest.mark.parametrize(
    ("name", "head"),
    [
        ("clip.mp4", b"\x00\x00\x00\x18ftypisom"),  # MP4 / MOV
        ("clip.bin", b"\x00\x00\x00\x18ftypmp42"),  # by its first bytes, whatever its name
        ("clip.webm", b"\x1a\x45\xdf\xa3\x9f\x42\x86\x81"),  # Matroska / WebM
        ("clip.avi", b"RIFF\x00\x10\x00\x00AVI LIST"),
        ("my clip.mkv", b"not even a video inside"),  # by its name
    ],
)
def test_a_video_is_refused_with_the_command_that_tracks_it(
    name: str, head: bytes, tiny_artset_path: Path, tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    # was: "inkface: error: not an .ifp recording: it starts with b'\x00\x00\x00\x18ftyp'"
    video = tmp_path / name
    video.write_bytes(head + bytes(200))
    assert _render(video, "--artset", tiny_artset_path, "-o", "null") == 2
    command = f"inkface track {shlex.quote(str(video))} -o {shlex.quote(video.stem + '.ifp')}"
    assert capsys.readouterr().err == (
        f"inkface: error: {video} is a video: track it first: {command}\n"
    )


def test_a_real_video_is_refused(tiny_artset_path: Path, shared_data: Path) -> None:
    video = shared_data / "video" / "liveportrait_d0.mp4"
    if not video.is_file():
        pytest.skip(f"{video} is not here")
    command = [*_cli(video, tiny_artset_path), "-o", "null"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 2
    assert result.stderr == (
        f"inkface: error: {video} is a video: track it first: "
        f"inkface track {video} -o liveportrait_d0.ifp\n"
    )


def test_an_ifp_named_like_a_video_still_renders(
    recording: Path, tiny_artset_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    named = tmp_path / "r.mp4"
    named.write_bytes(recording.read_bytes())
    assert _render(named, "--artset", tiny_artset_path, "-o", "null", "--size", "64x48") == 0
    assert capsys.readouterr().err == (
        "inkface render: wrote 40 frames (1.33 s at 30 fps, 64x48) to the null sink\n"
    )


@pytest.mark.parametrize("frames", ["0", "-3"])
def test_frames_must_be_at_least_one(
    frames: str, recording: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # was: --frames 0 rendered nothing and exited 0; -3 was "--frames -3 must be >= 0"
    with pytest.raises(SystemExit) as exit_info:
        _render(recording, "--artset", "ink", "-o", "null", "--frames", frames)
    assert exit_info.value.code == 2
    assert capsys.readouterr().err == (
        f"inkface render: error: argument --frames: {frames} is not at least 1 "
        "(see inkface render --help)\n"
    )
