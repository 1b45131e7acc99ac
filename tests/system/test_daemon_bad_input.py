"""Bad input to the daemons, the demo and the link bench: one named line, exit 2, no output.

Each test names the bug it pins ("was: ...") and goes through the real CLI.
"""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

import av
import numpy as np
import pytest
from syshelpers import run_receiver, truth_recording

from inkface import cli
from inkface.commands.play import play_udp
from inkface.protocol import write_recording
from inkface.receiver.daemon import ReceiverConfig, ReceiverDaemon
from inkface.receiver.sinks import NullSink

INKFACE = [sys.executable, "-m", "inkface.cli"]


def _one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("inkface: error: "), err
    return lines[0].removeprefix("inkface: error: ")


def _write_png(path: Path, height: int, width: int) -> None:
    from inkface.receiver.images import write_png

    write_png(path, np.zeros((height, width, 3), np.uint8))


def _ipv6_loopback() -> None:
    try:
        with socket.socket(socket.AF_INET6, socket.SOCK_DGRAM) as probe:
            probe.bind(("::1", 0))
    except OSError:
        pytest.skip("no IPv6 loopback here")


def test_send_capture_failure_exits_2_and_writes_no_recording(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # was: "inkface: ERROR: capture stopped: ..." logged, exit 0, a partial recording
    folder = tmp_path / "frames"
    folder.mkdir()
    for i in range(3):
        _write_png(folder / f"f{i}.png", 64, 64)
    _write_png(folder / "f3.png", 32, 48)
    record = tmp_path / "sent.ifp"
    argv = ["send", str(folder), "--to", "127.0.0.1:9", "--record", str(record), "--no-realtime"]
    assert cli.main(argv) == 2
    message = _one_error_line(capsys)
    assert message.startswith("capture stopped after 3 frames: image ")
    assert "f3.png is 48x32" in message and "is 64x64" in message
    assert not record.exists() and list(tmp_path.iterdir()) == [folder]


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        # (--frames 0 or -1, which sent nothing with exit 0: argparse's error now, test_cli)
        # was: accepted
        (["--link-baud", "0"], "--link-baud is 0, it must be a positive number"),
        (["--link-baud", "-5"], "--link-baud is -5, it must be a positive number"),
        (["--link-baud", "nan"], "--link-baud is nan, it must be a positive number"),
        (["--key-interval", "0"], "--key-interval is 0, it must be 1 or more"),
    ],
)
def test_send_refuses_numbers_out_of_range(
    flags: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(["send", "sample", "--to", "127.0.0.1:9", *flags]) == 2
    assert _one_error_line(capsys) == message


def test_send_fps_outside_the_choices_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        cli.main(["send", "sample", "--to", "127.0.0.1:9", "--fps", "25"])
    assert exit_.value.code == 2
    assert capsys.readouterr().err == (  # a usage error names its command
        "inkface send: error: argument --fps: invalid choice: 25 (choose from 30, 15, 10) "
        "(see inkface send --help)\n"
    )


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        # was: a ValueError traceback from linkemu
        (["--baud", "0"], "--baud is 0, it must be a positive number"),
        (["--baud", "-5"], "--baud is -5, it must be a positive number"),
        # was: accepted silently
        (["--loss", "2"], "--loss is 2, it must be a probability in 0..1"),
        (["--loss", "-0.1"], "--loss is -0.1, it must be a probability in 0..1"),
        (["--seconds", "-1"], "--seconds is -1, it must be positive"),
        (["--seconds", "0"], "--seconds is 0, it must be positive"),
        (["--frames-per-datagram", "0"], "--frames-per-datagram is 0, it must be 1 or more"),
        (["--jitter-ms", "-3"], "--jitter-ms is -3, it must be 0 or more"),
        (["--key-interval", "0"], "--key-interval is 0, it must be 1 or more"),
    ],
)
def test_bench_link_refuses_numbers_out_of_range(
    flags: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(["bench", "link", *flags]) == 2
    assert _one_error_line(capsys) == message


def test_link_config_refuses_nonsense() -> None:
    from inkface.bench.linkemu import LinkConfig, LinkModel
    from inkface.protocol import InkfaceError

    with pytest.raises(InkfaceError, match="loss is 1.5, it must be a probability in 0..1"):
        LinkConfig(loss=1.5)
    with pytest.raises(InkfaceError, match="jitter_s is -1, it must be 0 or more"):
        LinkConfig(jitter_s=-1)
    with pytest.raises(ValueError, match="baud is 0, it must be > 0"):  # still a ValueError
        LinkModel(LinkConfig(baud=0))


def test_demo_without_a_face_fails_and_writes_nothing(
    tmp_path: Path, system_cache: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # was: wrote a video with 0% tracked and exited 0
    source = tmp_path / "wall.mp4"
    with av.open(str(source), "w") as container:
        stream = container.add_stream("libx264", rate=30)
        stream.width, stream.height, stream.pix_fmt = 160, 120, "yuv420p"
        for i in range(10):
            frame = av.VideoFrame.from_ndarray(np.full((120, 160, 3), 80 + i, np.uint8), "rgb24")
            container.mux(stream.encode(frame))
        container.mux(stream.encode())
    out = tmp_path / "demo.mp4"
    assert cli.main(["demo", "--source", str(source), "--out", str(out)]) == 2
    assert _one_error_line(capsys) == f"no face was tracked in {source} (10 frames)"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["wall.mp4"]


def test_send_and_receive_over_ipv6_loopback(renderer_factory: object, short_video: Path) -> None:
    # was: "Address family for hostname not supported" both ways (AF_INET sockets only)
    _ipv6_loopback()
    from inkface.sender.daemon import SenderConfig, SenderDaemon

    renderer = renderer_factory()  # type: ignore[operator]
    config = ReceiverConfig(
        artset="unused", sink="null", listen=("::1", 0), size=renderer.size, idle_exit_s=0.6
    )
    daemon = ReceiverDaemon(config, renderer=renderer, sink=NullSink(renderer.size, 30.0))
    address = daemon.address
    assert address is not None and address[0] == "::1"
    result: dict[str, object] = {}

    def send() -> None:
        sender = SenderConfig(source=str(short_video), to=address, max_frames=20, realtime=False)
        result["stats"] = SenderDaemon(sender).run()

    stats = run_receiver(daemon, during=send)
    assert result["stats"].frames_sent == 20  # type: ignore[attr-defined]
    assert stats["frames_decoded"] == 20 and str(stats["peer"]).startswith("[::1]:")


def test_send_cli_to_ipv6_and_receive_listen_ipv6(short_video: Path) -> None:
    _ipv6_loopback()
    from inkface.commands.receive import _listen_address

    assert _listen_address(("::1", 0)) == ("::1", 0)
    with socket.socket(socket.AF_INET6, socket.SOCK_DGRAM) as server:
        server.bind(("::1", 0))
        server.settimeout(10)
        port = server.getsockname()[1]
        argv = ["send", str(short_video), "--to", f"[::1]:{port}", "--frames", "3"]
        assert cli.main([*argv, "--no-realtime"]) == 0
        assert len(server.recv(2048)) > 0


def test_receive_ipv6_datagrams_from_play(renderer_factory: object) -> None:
    _ipv6_loopback()
    renderer = renderer_factory()  # type: ignore[operator]
    config = ReceiverConfig(
        artset="unused", sink="null", listen=("::1", 0), size=renderer.size, idle_exit_s=0.5
    )
    daemon = ReceiverDaemon(config, renderer=renderer, sink=NullSink(renderer.size, 30.0))
    address = daemon.address
    assert address is not None
    recording = truth_recording(seconds=0.5)
    stats = run_receiver(daemon, during=lambda: play_udp(recording, address, speed=0))
    assert stats["frames_decoded"] == 15 and stats["malformed"] == 0


def test_receive_stdin_garbage_is_one_line(artset_path: Path) -> None:
    # spot check: random bytes on --stdin
    garbage = np.random.default_rng(7).integers(0, 256, 3000, dtype=np.uint8).tobytes()
    argv = [*INKFACE, "receive", "--stdin", "--artset", str(artset_path), "--sink", "null"]
    done = subprocess.run(argv, input=garbage, capture_output=True, timeout=60, check=False)
    assert done.returncode == 2
    err = done.stderr.decode().strip()
    assert err.startswith("inkface: error: not an .ifp recording: it starts with ")
    assert "\n" not in err


def test_receive_truncated_recording_plays_whole_frames_and_warns(
    tmp_path: Path, artset_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    whole = tmp_path / "whole.ifp"
    write_recording(whole, truth_recording(seconds=1.0))
    cut = tmp_path / "cut.ifp"
    data = whole.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    with caplog.at_level("WARNING"):
        assert cli.main(["receive", str(cut), "--artset", str(artset_path), "--sink", "null"]) == 0
    assert f"recording {cut} ended early: playing its" in caplog.text


def test_png_sink_folder_rules(
    tmp_path: Path, truth_ifp: Path, artset_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    base = ["receive", str(truth_ifp), "--artset", str(artset_path), "--frames", "2"]
    empty = tmp_path / "seq"  # an existing folder, no trailing slash: a PNG sequence in it
    empty.mkdir()
    assert cli.main([*base, "--sink", str(empty), "--size", "64x48"]) == 0
    assert sorted(p.name for p in empty.iterdir()) == ["frame_000000.png", "frame_000001.png"]
    assert cli.main([*base, "--sink", str(empty), "--size", "64x48"]) == 0  # an earlier sequence
    capsys.readouterr()
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    assert cli.main([*base, "--sink", f"{other}/", "--size", "64x48"]) == 2
    assert _one_error_line(capsys) == (
        f"cannot write PNG sequence {other}: the folder holds other files (notes.txt)"
    )
    assert [p.name for p in other.iterdir()] == ["notes.txt"]
