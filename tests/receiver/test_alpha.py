"""Alpha end to end (issue 17): ``--background transparent`` into every format that keeps
alpha, each file decoded back: the corners are alpha 0, the face is alpha 255.

Run as a script to measure the alpha formats (file size, encode ms per frame)::

    xvfb-run -a .venv/bin/python tests/receiver/test_alpha.py [--artset ink] [--frames 150]
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from inkface import cli
from inkface.protocol import NEUTRAL, Recording, param_index, write_recording
from inkface.receiver.sinks import (
    FolderSink,
    RawSink,
    SinkError,
    VideoSink,
    check_alpha,
    open_sink,
    see_through,
)

SIZE = (320, 240)
FRAMES = 12


def _header(path: Path) -> Any:
    from inkface.receiver.images import png_header

    return png_header(path.read_bytes(), path)


def _parameters(count: int = FRAMES) -> np.ndarray:
    """Neutral, then the mouth opening: the face moves, its outline stays."""
    frames = np.tile(NEUTRAL, (count, 1))
    frames[count // 2 :, param_index("lip_lower")] = 0.8
    return frames


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("alpha-rec") / "face.ifp"
    write_recording(path, Recording.from_parameters(30.0, _parameters()))
    return path


def _render(recording: Path, artset: Path, out: Path | str, *extra: str) -> int:
    words = ["render", str(recording), "--artset", str(artset), "-o", str(out)]
    words += ["--size", f"{SIZE[0]}x{SIZE[1]}", "--background", "transparent", *extra]
    return cli.main(words)


def _corners(alpha: np.ndarray) -> np.ndarray:
    """The 8x8 pixels at each corner of an (H, W) alpha plane."""
    return np.concatenate(
        [alpha[:8, :8], alpha[:8, -8:], alpha[-8:, :8], alpha[-8:, -8:]], axis=None
    )


def _face(alpha: np.ndarray) -> np.ndarray:
    """A 9x9 patch at the middle of the frame: inside the generated face's head."""
    h, w = alpha.shape
    return alpha[h // 2 - 4 : h // 2 + 5, w // 2 - 4 : w // 2 + 5]


def _assert_cut_out(rgba: np.ndarray, tolerance: int = 0) -> None:
    """Corners see-through, the face opaque, and a feathered (or sharp) edge between."""
    assert rgba.shape == (SIZE[1], SIZE[0], 4), rgba.shape
    alpha = rgba[..., 3]
    assert _corners(alpha).max() <= tolerance, _corners(alpha).max()
    assert _face(alpha).min() >= 255 - tolerance, _face(alpha).min()
    opaque = (alpha >= 255 - tolerance).mean()
    clear = (alpha <= tolerance).mean()
    assert 0.05 < opaque < 0.95 and 0.05 < clear < 0.95, (opaque, clear)


def _reference_alpha(tiny_artset: Any) -> np.ndarray:
    from inkface.receiver.reference import render_reference

    frame = render_reference(tiny_artset, NEUTRAL, SIZE, background=(0, 0, 0, 0))
    return frame[..., 3]


def test_the_renderer_gives_the_face_as_alpha(tiny_artset: Any) -> None:
    """What the formats are checked against: the reference's alpha of the generated face."""
    alpha = _reference_alpha(tiny_artset)
    assert _corners(alpha).max() == 0 and _face(alpha).min() == 255


# -- PNG ------------------------------------------------------------------------------
def test_png_folder_is_rgba(recording: Path, tiny_artset_path: Path, tmp_path: Path) -> None:
    from inkface.receiver.images import read_png

    out = tmp_path / "frames"
    assert _render(recording, tiny_artset_path, f"{out}/") == 0
    files = sorted(out.glob("frame_*.png"))
    assert len(files) == FRAMES
    header = _header(files[0])
    assert header.colour_type == 6 and header.bit_depth == 8  # RGBA, 8 bits a channel
    for path in (files[0], files[-1]):
        _assert_cut_out(read_png(path))


def test_a_colour_with_alpha_makes_rgba_too(
    recording: Path, tiny_artset_path: Path, tmp_path: Path
) -> None:
    """The issue's first try, ``--background '#00000000'``: now RGBA, colour type 6."""
    out = tmp_path / "frames"
    words = ["render", str(recording), "--artset", str(tiny_artset_path), "-o", f"{out}/"]
    assert cli.main([*words, "--background", "#00000000", "--frames", "2"]) == 0
    assert _header(out / "frame_000000.png").colour_type == 6
    opaque = tmp_path / "opaque"
    words[-1] = f"{opaque}/"
    assert cli.main([*words, "--background", "#102030", "--frames", "2"]) == 0
    assert _header(opaque / "frame_000000.png").colour_type == 2  # RGB as before


# -- WebM -----------------------------------------------------------------------------
def _decode_vp9_alpha(path: Path) -> tuple[list[np.ndarray], dict[str, str], str]:
    """Every frame as RGBA through libvpx's VP9 decoder (FFmpeg's own vp9 decoder drops
    the alpha stream: it lives in Matroska's BlockAdditional), the track's tags, and the
    pixel format decoded."""
    import av

    frames: list[np.ndarray] = []
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        tags = dict(stream.metadata)
        decoder = av.CodecContext.create("libvpx-vp9", "r")
        pix_fmt = ""
        for packet in container.demux(stream):
            for frame in decoder.decode(packet):  # the last, empty packet flushes
                pix_fmt = frame.format.name
                frames.append(frame.to_ndarray(format="rgba"))
    return frames, tags, pix_fmt


def test_webm_is_vp9_with_alpha(recording: Path, tiny_artset_path: Path, tmp_path: Path) -> None:
    out = tmp_path / "face.webm"
    assert _render(recording, tiny_artset_path, out) == 0
    frames, tags, pix_fmt = _decode_vp9_alpha(out)
    assert tags.get("alpha_mode") == "1", tags  # Matroska AlphaMode 1, as ffprobe shows it
    assert pix_fmt == "yuva420p"
    assert len(frames) == FRAMES
    for frame in (frames[0], frames[-1]):
        _assert_cut_out(frame, tolerance=2)  # the alpha plane is VP9 too (crf 30)


def test_webm_alpha_as_ffprobe_reports_it(
    recording: Path, tiny_artset_path: Path, tmp_path: Path
) -> None:
    import shutil

    if shutil.which("ffprobe") is None:
        pytest.skip("ffprobe is not installed (apt-get install ffmpeg)")
    out = tmp_path / "face.webm"
    assert _render(recording, tiny_artset_path, out, "--frames", "3") == 0
    probe = subprocess.run(
        ["ffprobe", "-v", "error", "-show_entries", "stream=codec_name:stream_tags", str(out)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "codec_name=vp9" in probe and "TAG:alpha_mode=1" in probe, probe


def test_an_opaque_webm_has_no_alpha_flag(
    recording: Path, tiny_artset_path: Path, tmp_path: Path
) -> None:
    out = tmp_path / "opaque.webm"
    words = ["render", str(recording), "--artset", str(tiny_artset_path), "-o", str(out)]
    assert cli.main([*words, "--size", "320x240", "--frames", "3"]) == 0
    _, tags, pix_fmt = _decode_vp9_alpha(out)
    assert "alpha_mode" not in tags and pix_fmt == "yuv420p"


# -- MOV ------------------------------------------------------------------------------
def test_mov_is_prores_4444_with_alpha(
    recording: Path, tiny_artset_path: Path, tmp_path: Path
) -> None:
    import av

    out = tmp_path / "face.mov"
    assert _render(recording, tiny_artset_path, out) == 0
    with av.open(str(out)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "prores"
        assert stream.codec_context.profile == "4444"
        frames = list(container.decode(video=0))
    assert len(frames) == FRAMES
    assert frames[0].format.name.startswith("yuva444p")  # 10 bits written, 12 decoded
    for frame in (frames[0], frames[-1]):
        _assert_cut_out(frame.to_ndarray(format="rgba"), tolerance=1)


# -- raw ------------------------------------------------------------------------------
def test_raw_rgba_on_stdout(recording: Path, tiny_artset_path: Path, tmp_path: Path) -> None:
    out = tmp_path / "face.rgba"
    command = [sys.executable, "-m", "inkface.cli", "render", str(recording)]
    command += ["--artset", str(tiny_artset_path), "-o", "-", "--size", "320x240"]
    command += ["--background", "transparent", "--pixel-format", "rgba"]
    with open(out, "wb") as stdout:
        done = subprocess.run(command, stdout=stdout, stderr=subprocess.PIPE, timeout=120)
    assert done.returncode == 0, done.stderr
    data = out.read_bytes()
    assert len(data) == FRAMES * SIZE[0] * SIZE[1] * 4
    frames = np.frombuffer(data, np.uint8).reshape(FRAMES, SIZE[1], SIZE[0], 4)
    _assert_cut_out(frames[0])
    _assert_cut_out(frames[-1])


def test_raw_sink_pixel_formats() -> None:
    import io

    stream = io.BytesIO()
    rgba = np.zeros((2, 4, 4), np.uint8)
    rgba[..., 3] = 7
    with RawSink((4, 2), 30, stream=stream, pixel_format="rgba") as sink:
        sink.write(rgba)
        sink.write(rgba[..., :3])  # an RGB frame becomes opaque RGBA
        sink.hold()
    assert sink.ffmpeg_format == "rgba"
    data = np.frombuffer(stream.getvalue(), np.uint8).reshape(3, 2, 4, 4)
    assert (data[0, ..., 3] == 7).all() and (data[1, ..., 3] == 255).all()
    assert (data[2] == data[1]).all()
    with pytest.raises(SinkError, match="rgb or rgba"):
        RawSink((4, 2), 30, stream=io.BytesIO(), pixel_format="bgr")


# -- what refuses alpha -----------------------------------------------------------------
@pytest.mark.parametrize(
    ("output", "extra", "message"),
    [
        ("{tmp}/face.mp4", [], "H.264 in .mp4 has no alpha channel; write .webm"),
        ("-", [], "raw RGB has no alpha: add --pixel-format rgba"),
        ("virtualcam", [], "a virtual camera has no alpha channel"),
    ],
)
def test_formats_without_alpha_refuse_transparent(
    recording: Path,
    tiny_artset_path: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    output: str,
    extra: list[str],
    message: str,
) -> None:
    target = output.format(tmp=tmp_path)
    assert _render(recording, tiny_artset_path, target, *extra) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert list(tmp_path.iterdir()) == []  # nothing written, no partial file left


def test_pixel_format_is_for_raw_frames_only(
    recording: Path, tiny_artset_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    words = ["render", str(recording), "--artset", str(tiny_artset_path)]
    words += ["-o", str(tmp_path / "a.webm"), "--pixel-format", "rgba"]
    assert cli.main(words) == 2
    assert "pixel format rgba is for raw frames on standard output (-)" in capsys.readouterr().err


def test_see_through_and_check_alpha() -> None:
    assert see_through((0, 0, 0, 0)) and see_through((255, 255, 255, 254))
    assert not see_through((1, 2, 3)) and not see_through((1, 2, 3, 255))
    image = np.full((4, 4, 4), 255, np.uint8)
    assert not see_through(image) and not see_through(image[..., :3])
    image[0, 0, 3] = 0
    assert see_through(image)
    for fine in ("a.webm", "a.mov", "frames/", "frames", "null", "window"):
        check_alpha(fine)
    check_alpha("-", "rgba")
    for refused in ("a.mp4", "A.MP4", "-", "virtualcam", "virtualcam:/dev/video3"):
        with pytest.raises(SinkError, match="needs an output with alpha"):
            check_alpha(refused)


def test_alpha_sinks_keep_alpha_and_make_rgb_opaque(tmp_path: Path) -> None:
    from inkface.receiver.images import read_png

    rgba = np.zeros((16, 16, 4), np.uint8)
    rgba[4:12, 4:12] = (10, 20, 30, 128)
    with FolderSink(tmp_path / "seq", (16, 16), 30, alpha=True) as sink:
        sink.write(rgba)
        sink.write(rgba[..., :3])
    first, second = (read_png(tmp_path / "seq" / f"frame_00000{i}.png") for i in (0, 1))
    assert (first == rgba).all()
    assert (second[..., 3] == 255).all() and (second[..., :3] == rgba[..., :3]).all()
    with pytest.raises(SinkError, match="H.264 in .mp4 has no alpha"):
        VideoSink(tmp_path / "a.mp4", (16, 16), 30, alpha=True)
    with open_sink(tmp_path / "a.webm", (16, 16), 30, alpha=True) as video:
        assert video.alpha and video.description.startswith("libvpx-vp9")
        video.write(rgba)


# -- receive and demo ---------------------------------------------------------------------
def test_receive_renders_transparent_into_a_png_folder(
    recording: Path, tiny_artset_path: Path, tmp_path: Path
) -> None:
    from inkface.receiver.images import read_png

    out = tmp_path / "live"
    words = ["receive", str(recording), "--artset", str(tiny_artset_path), "--sink", f"{out}/"]
    words += ["--size", "320x240", "--background", "transparent", "--frames", "4"]
    assert cli.main(words) == 0
    files = sorted(out.glob("frame_*.png"))
    assert files and _header(files[0]).colour_type == 6
    _assert_cut_out(read_png(files[0]))


def test_receive_refuses_transparent_into_mp4_before_listening(
    tiny_artset_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    words = ["receive", "--listen", "127.0.0.1:0", "--artset", str(tiny_artset_path)]
    words += ["--sink", str(tmp_path / "a.mp4"), "--background", "transparent"]
    assert cli.main(words) == 2
    err = capsys.readouterr().err
    assert "H.264 in .mp4 has no alpha channel" in err and "listening" not in err


def test_receive_background_colour_reaches_the_frames(
    recording: Path, tiny_artset_path: Path, tmp_path: Path
) -> None:
    from inkface.receiver.images import read_png

    out = tmp_path / "green"
    words = ["receive", str(recording), "--artset", str(tiny_artset_path), "--sink", f"{out}/"]
    words += ["--size", "320x240", "--background", "#00ff00", "--frames", "2"]
    assert cli.main(words) == 0
    frame = read_png(out / "frame_000000.png")
    assert (frame[0, 0, :3] == (0, 255, 0)).all()


def test_demo_side_by_side_keeps_the_cartoon_alpha(tiny_artset: Any, tmp_path: Path) -> None:
    """The demo's writer with a transparent background: the source panel and the
    labels opaque, the cartoon panel the face's alpha (a 10-frame source made here)."""
    from types import SimpleNamespace

    from inkface.commands.demo import SIZE as PANEL
    from inkface.commands.demo import _SideBySide
    from inkface.receiver.reference import render_reference

    source = tmp_path / "source.mp4"
    with open_sink(source, PANEL, 30) as sink:
        for _ in range(10):
            sink.write(np.full((PANEL[1], PANEL[0], 3), 90, np.uint8))
    cartoon = render_reference(tiny_artset, NEUTRAL, PANEL, background=(0, 0, 0, 0))
    out = tmp_path / "demo.webm"
    side = _SideBySide(out, str(source), (0, 0, 0, 0))
    for index in range(10):
        side.rendered(cartoon, SimpleNamespace(media_time=index / 30))
    assert side.close(("left caption", "right caption")) == 10
    frames, tags, _ = _decode_vp9_alpha(out)
    assert tags.get("alpha_mode") == "1" and len(frames) == 10
    alpha = frames[5][..., 3]
    assert alpha[:, : PANEL[0]].min() >= 253  # the source panel: opaque
    right = alpha[:, PANEL[0] :]
    assert right[60:70, -10:].max() <= 2  # the cartoon panel's right edge: see-through
    h, w = right.shape
    assert right[h // 2 - 4 : h // 2 + 5, w // 2 - 4 : w // 2 + 5].min() >= 253  # the face


def test_demo_refuses_transparent_into_mp4_at_once(tmp_path: Path) -> None:
    from inkface.commands.demo import run_demo

    started = time.monotonic()
    with pytest.raises(SinkError, match="H.264 in .mp4 has no alpha"):
        run_demo(tmp_path / "demo.mp4", background=(0, 0, 0, 0))
    assert time.monotonic() - started < 5  # before the sample video, the tracker, the run


# -- the figures ------------------------------------------------------------------------
def measure(artset: str = "ink", frames: int = 150, size: tuple[int, int] = (640, 480)) -> Any:
    """File size and encode ms per frame of each alpha format, for frames of ``artset``
    rendered over a transparent background first (encoding alone is timed)."""
    import tempfile

    from inkface.receiver import gl
    from inkface.receiver.artset import load_artset

    params = np.tile(NEUTRAL, (frames, 1))
    params[:, param_index("lip_lower")] = 0.2 + 0.6 * np.abs(np.sin(np.arange(frames) / 9))
    ctx = gl.create_context()
    with gl.Renderer(ctx, load_artset(artset), size=size, background=(0, 0, 0, 0)) as renderer:
        images = [renderer.render(p, k).copy() for k, p in enumerate(params)]
    ctx.release()
    rows: dict[str, Any] = {}
    formats = {
        "png_rgba": "frames/",
        "webm_vp9_alpha": "a.webm",
        "mov_prores_4444": "a.mov",
        "mov_qtrle_argb (not used)": "q.mov",
        "raw_rgba": "-",
    }
    with tempfile.TemporaryDirectory() as folder:
        for name, spec in formats.items():
            path = Path(folder) / spec
            if spec == "-":
                rows[name] = {"bytes_per_frame": size[0] * size[1] * 4, "encode_ms": 0.0}
                continue
            sink = (
                _qtrle(path, size) if name.startswith("mov_qtrle") else
                open_sink(path, size, 30, alpha=True)
            )  # fmt: skip
            start = time.perf_counter()
            for image in images:
                sink.write(image)
            sink.close()
            took = time.perf_counter() - start
            total = sum(p.stat().st_size for p in path.rglob("*")) if path.is_dir() else 0
            total = total or path.stat().st_size
            rows[name] = {
                "bytes_per_frame": round(total / frames),
                "mbit_per_s_at_30fps": round(total / frames * 30 * 8 / 1e6, 2),
                "encode_ms": round(took / frames * 1000, 2),
            }
    return {"artset": artset, "size": f"{size[0]}x{size[1]}", "frames": frames, "formats": rows}


class _QtrleSink:
    """QuickTime Animation (qtrle, argb), only to compare with ProRes 4444."""

    def __init__(self, path: Path, size: tuple[int, int]) -> None:
        import av

        self._av = av
        self._container = av.open(str(path), "w", format="mov")
        self._stream = self._container.add_stream("qtrle", rate=30)
        self._stream.width, self._stream.height = size
        self._stream.pix_fmt = "argb"
        self._count = 0

    def write(self, rgba: np.ndarray) -> None:
        frame = self._av.VideoFrame.from_ndarray(rgba, format="rgba")
        frame.pts = self._count
        self._count += 1
        for packet in self._stream.encode(frame):
            self._container.mux(packet)

    def close(self) -> None:
        for packet in self._stream.encode(None):
            self._container.mux(packet)
        self._container.close()


def _qtrle(path: Path, size: tuple[int, int]) -> _QtrleSink:
    return _QtrleSink(path, size)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="size and encode time of each alpha format")
    parser.add_argument("--artset", default="ink")
    parser.add_argument("--frames", type=int, default=150)
    args = parser.parse_args()
    print(json.dumps(measure(args.artset, args.frames), indent=1))
