"""Frame sinks: real files decoded back with PyAV, a real pipe, a real window under Xvfb."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import zlib
from pathlib import Path

import numpy as np
import pytest

from inkface.receiver.sinks import (
    FolderSink,
    NullSink,
    RawSink,
    SinkClosed,
    SinkError,
    VideoSink,
    encode_png,
    open_sink,
    parse_size,
)

SIZE = (96, 64)  # width, height
FPS = 25


def _frames(count: int, size: tuple[int, int] = SIZE) -> list[np.ndarray]:
    """Frames that differ clearly from each other: a moving bar on a colour field."""
    width, height = size
    frames = []
    for i in range(count):
        frame = np.zeros((height, width, 3), np.uint8)
        frame[:] = (40 + 20 * i % 200, 90, 160)
        x = (i * 7) % (width - 16)
        frame[:, x : x + 16] = (250, 250, 40)
        frames.append(frame)
    return frames


def _decode(path: Path) -> tuple[list[np.ndarray], object]:
    import av

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        info = (stream.codec_context.name, stream.codec_context.pix_fmt, stream.average_rate)
        frames = [frame.to_ndarray(format="rgb24") for frame in container.decode(video=0)]
    return frames, info


# -- choosing ------------------------------------------------------------------------


def test_open_sink_chooses_by_name_and_suffix(tmp_path: Path) -> None:
    assert isinstance(open_sink("null", SIZE, FPS), NullSink)
    for spec, kind in [
        (tmp_path / "a.mp4", VideoSink),
        (tmp_path / "a.webm", VideoSink),
        (str(tmp_path / "seq") + "/", FolderSink),
        (tmp_path / "seq2", FolderSink),
    ]:
        sink = open_sink(spec, SIZE, FPS)
        assert isinstance(sink, kind), spec
        sink.abort()
    assert sorted(os.listdir(tmp_path)) == []  # aborted sinks leave nothing behind


def test_unknown_suffix_and_sizes_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(SinkError, match=r"unknown sink .*\.avi"):
        open_sink(tmp_path / "out.avi", SIZE, FPS)
    with pytest.raises(SinkError, match="odd side"):
        open_sink(tmp_path / "out.mp4", (95, 64), FPS)
    assert parse_size("640x480") == (640, 480)
    for bad in ["640", "640x", "axb", "0x480", "640x480x3"]:
        with pytest.raises(SinkError, match="size"):
            parse_size(bad)


@pytest.mark.parametrize("name", ["out.mp4", "out.webm", "frames/"])
def test_bad_path_fails_at_open(tmp_path: Path, name: str) -> None:
    missing = tmp_path / "no" / "such" / "folder"
    with pytest.raises(SinkError, match="does not exist") as info:
        open_sink(str(missing / name), SIZE, FPS)
    assert str(missing) in str(info.value)
    assert "\n" not in str(info.value)


def test_unwritable_folder_fails_at_open(tmp_path: Path) -> None:
    if os.geteuid() == 0:
        pytest.skip("root can write anywhere; the permission check cannot be seen")
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    with pytest.raises(SinkError, match="not writable"):
        open_sink(locked / "out.mp4", SIZE, FPS)


def test_a_file_in_the_way_of_a_folder(tmp_path: Path) -> None:
    (tmp_path / "seq").write_text("not a folder")
    with pytest.raises(SinkError, match="is a file"):
        FolderSink(tmp_path / "seq", SIZE, FPS)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(SinkError, match="holds other files"):
        open_sink(tmp_path / "other", SIZE, FPS)


# -- the surface ---------------------------------------------------------------------


def test_null_sink_counts_and_checks() -> None:
    with open_sink("null", SIZE, FPS) as sink:
        for frame in _frames(3):
            sink.write(frame)
        sink.write(np.zeros((SIZE[1], SIZE[0], 4), np.uint8))  # RGBA is fine
        with pytest.raises(ValueError, match="opened for 96x64"):
            sink.write(np.zeros((10, 10, 3), np.uint8))
        with pytest.raises(ValueError, match="uint8"):
            sink.write(np.zeros((SIZE[1], SIZE[0], 3), np.float32))
    assert sink.frames_written == 4
    assert sink.closed
    sink.close()  # idempotent
    with pytest.raises(SinkError, match="after close"):
        sink.write(_frames(1)[0])


# -- video files ---------------------------------------------------------------------


def test_mp4_is_h264_yuv420p_and_decodes_back(tmp_path: Path) -> None:
    path = tmp_path / "out.mp4"
    frames = _frames(12)
    with open_sink(path, SIZE, FPS) as sink:
        for frame in frames:
            sink.write(frame)
        assert not path.exists()  # atomic: nothing there until close
    decoded, (codec, pix_fmt, rate) = _decode(path)
    assert codec == "h264" and pix_fmt == "yuv420p" and rate == FPS
    assert len(decoded) == len(frames)
    columns = np.arange(SIZE[0])
    for i, (got, want) in enumerate(zip(decoded, frames, strict=True)):
        # lossy (chroma subsampling at the bar's edges, BT.601 round trip), but close
        error = np.abs(got.astype(int) - want)
        assert error.mean() < 6
        x = (i * 7) % (SIZE[0] - 16)
        flat = np.minimum(np.abs(columns - x), np.abs(columns - x - 16)) > 6
        assert error[:, flat].mean() < 3 and error[:, flat].max() <= 16  # away from the edges
    # successive frames really differ (the bar moves)
    assert np.abs(decoded[0].astype(int) - decoded[5]).mean() > 10
    assert [p.name for p in tmp_path.iterdir()] == ["out.mp4"]  # no temp file left


def test_webm_is_vp9(tmp_path: Path) -> None:
    path = tmp_path / "out.webm"
    frames = _frames(6)
    with open_sink(path, SIZE, 30) as sink:
        for frame in frames:
            sink.write(frame)
    decoded, (codec, pix_fmt, _) = _decode(path)
    assert codec == "vp9" and pix_fmt == "yuv420p"
    assert len(decoded) == len(frames)
    assert np.abs(decoded[-1].astype(int) - frames[-1]).mean() < 8


def test_video_aborted_by_an_exception_leaves_old_output(tmp_path: Path) -> None:
    path = tmp_path / "out.mp4"
    path.write_bytes(b"previous")
    with pytest.raises(RuntimeError), open_sink(path, SIZE, FPS) as sink:
        sink.write(_frames(1)[0])
        raise RuntimeError("render failed")
    assert path.read_bytes() == b"previous"
    assert [p.name for p in tmp_path.iterdir()] == ["out.mp4"]


def test_fractional_frame_rate(tmp_path: Path) -> None:
    path = tmp_path / "ntsc.mp4"
    with open_sink(path, SIZE, 30000 / 1001) as sink:
        for frame in _frames(3):
            sink.write(frame)
    _, (_, _, rate) = _decode(path)
    assert abs(float(rate) - 29.97) < 0.01


# -- PNG sequence --------------------------------------------------------------------


def _read_png(path: Path) -> np.ndarray:
    import av

    with av.open(str(path), format="png_pipe") as container:
        return next(container.decode(video=0)).to_ndarray(format="rgb24")


def test_png_folder_round_trip_and_replace(tmp_path: Path) -> None:
    target = tmp_path / "seq"
    frames = _frames(4)
    with open_sink(str(target) + "/", SIZE, FPS) as sink:
        for frame in frames:
            sink.write(frame)
        assert not target.exists()
    names = sorted(p.name for p in target.iterdir())
    assert names == [f"frame_{i:06d}.png" for i in range(4)]
    for name, frame in zip(names, frames, strict=True):
        assert np.array_equal(_read_png(target / name), frame)  # lossless
    # A second, shorter render replaces the whole sequence (no stale frame_000003.png).
    with open_sink(target, SIZE, FPS) as sink:
        sink.write(frames[0])
    assert sorted(p.name for p in target.iterdir()) == ["frame_000000.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["seq"]


def test_encode_png_is_valid_and_deterministic() -> None:
    rgba = np.random.default_rng(3).integers(0, 256, (7, 5, 4), dtype=np.uint8)
    data = encode_png(rgba)
    assert data == encode_png(rgba.copy())
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    # IDAT holds 'Up'-filtered rows: undo the filter by hand and compare.
    start = data.index(b"IDAT") + 4
    raw = np.frombuffer(zlib.decompress(data[start:]), np.uint8).reshape(7, 1 + 5 * 4)
    assert (raw[:, 0] == 2).all()
    rows = np.cumsum(raw[:, 1:].astype(np.int64), axis=0) % 256
    assert np.array_equal(rows.reshape(7, 5, 4), rgba)


# -- raw pipe ------------------------------------------------------------------------


def test_raw_frames_through_a_real_pipe() -> None:
    width, height = SIZE
    script = textwrap.dedent(
        f"""
        import numpy as np
        from inkface.receiver.sinks import open_sink
        with open_sink("-", ({width}, {height}), 25) as sink:
            for i in range(5):
                sink.write(np.full(({height}, {width}, 4), i * 40, np.uint8))
        """
    )
    result = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, check=True, timeout=60
    )
    data = np.frombuffer(result.stdout, np.uint8)
    assert data.size == 5 * width * height * 3
    frames = data.reshape(5, height, width, 3)
    assert [int(f[0, 0, 0]) for f in frames] == [0, 40, 80, 120, 160]


def test_raw_reader_leaving_is_sink_closed_not_a_traceback() -> None:
    script = textwrap.dedent(
        """
        import numpy as np
        from inkface.receiver.sinks import open_sink, SinkClosed
        sink = open_sink("-", (640, 480), 25)
        try:
            for i in range(1000):
                sink.write(np.zeros((480, 640, 3), np.uint8))
        except SinkClosed as error:
            print("closed:", error, file=__import__("sys").stderr)
        """
    )
    with subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    ) as child:
        assert child.stdout is not None and child.stderr is not None
        child.stdout.read(640 * 480 * 3)  # one frame, then hang up
        child.stdout.close()
        err = child.stderr.read().decode()
        assert child.wait(timeout=60) == 0
    assert "closed: the reader of the raw frames went away" in err
    assert "Traceback" not in err


def test_raw_refuses_a_terminal() -> None:
    try:
        fd_master, fd_slave = os.openpty()
    except OSError:
        pytest.skip("no pseudo-terminal here")
    script = "from inkface.receiver.sinks import open_sink; open_sink('-', (64, 48), 25)"
    try:
        result = subprocess.run(
            [sys.executable, "-c", script],
            stdout=fd_slave,
            stderr=subprocess.PIPE,
            timeout=60,
            check=False,
        )
    finally:
        os.close(fd_master)
        os.close(fd_slave)
    assert result.returncode != 0
    assert b"refusing to write raw video frames to a terminal" in result.stderr


def test_raw_sink_on_a_given_stream() -> None:
    import io

    buffer = io.BytesIO()
    sink = RawSink((4, 2), 10, stream=buffer)
    sink.write(np.arange(24, dtype=np.uint8).reshape(2, 4, 3))
    sink.close()
    assert buffer.getvalue() == bytes(range(24))


# -- window --------------------------------------------------------------------------


def test_no_display_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(SinkError, match="DISPLAY is not set"):
        open_sink("window", SIZE, FPS)


def test_unreachable_display_is_a_clear_error() -> None:
    script = textwrap.dedent(
        """
        from inkface.receiver.sinks import open_sink, SinkError
        try:
            open_sink("window", (64, 48), 25)
        except SinkError as error:
            print(error)
        """
    )
    env = dict(os.environ, DISPLAY=":1999")  # no X server there
    result = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
        check=True,
    )
    assert "no X server answers on display ':1999'" in result.stdout


needs_display = pytest.mark.skipif(
    not os.environ.get("DISPLAY"),
    reason="DISPLAY is not set: run the suite under xvfb-run (./dev test does)",
)


@needs_display
def test_window_shows_the_frames() -> None:
    from inkface.receiver.window import WindowSink, screenshot

    frames = _frames(3, (160, 120))
    rng = np.random.default_rng(5)
    frames.append(rng.integers(0, 256, (120, 160, 3), dtype=np.uint8))  # every pixel counts
    with open_sink("window", (160, 120), 30, title="inkface test") as sink:
        assert isinstance(sink, WindowSink) and sink.realtime
        assert sink.window_id
        for frame in frames:
            sink.write(frame)
            assert sink.flush(timeout=10)
            shot = screenshot(sink.window_id, (160, 120))
            assert np.array_equal(shot, frame)
    assert sink.closed


@needs_display
def test_closed_window_raises_sink_closed() -> None:
    sink = open_sink("window", (64, 48), 30)
    try:
        sink.write(_frames(1, (64, 48))[0])
        sink.flush()
        sink._user_closed = True  # what the window's close button does  # type: ignore[attr-defined]
        with pytest.raises(SinkClosed, match="window was closed"):
            sink.write(_frames(1, (64, 48))[0])
    finally:
        sink.close()
    assert not sink._thread.is_alive()  # type: ignore[attr-defined]


@needs_display
def test_window_shows_the_gl_frame(gl_context: object, tiny_artset: object) -> None:
    """The FBO frame of the EGL renderer (this thread) on a GLX window (its own thread)."""
    from inkface.protocol import NEUTRAL
    from inkface.receiver.gl import Renderer
    from inkface.receiver.window import screenshot

    params = NEUTRAL.copy()
    params[[2, 9]] = (0.2, 0.6)
    with Renderer(gl_context, tiny_artset, size=(320, 240)) as renderer:  # type: ignore[arg-type]
        frames = [renderer.render(params, i) for i in range(2)]  # both heads
        with open_sink("window", (320, 240), 30) as sink:
            for frame in frames:
                sink.write(frame)
                assert sink.flush(timeout=10)  # type: ignore[attr-defined]
                shot = screenshot(sink.window_id, (320, 240))  # type: ignore[attr-defined]
                assert np.array_equal(shot, frame[..., :3])
        again = renderer.render(params, 0)  # the EGL context still works after the window
    assert np.array_equal(again, frames[0])
