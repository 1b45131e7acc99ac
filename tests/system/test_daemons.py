"""The daemons over real sockets on 127.0.0.1, through a pipe, and from a file."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import av
import numpy as np
import pytest
from syshelpers import run_receiver, truth_recording

from inkface import cli
from inkface.commands.play import play_udp
from inkface.protocol import read_recording
from inkface.receiver.daemon import ReceiverConfig, ReceiverDaemon
from inkface.receiver.sinks import NullSink

STATS_KEYS = {
    "datagrams",
    "frames_decoded",
    "malformed",
    "foreign",
    "lost",
    "duplicates",
    "late",
    "rendered",
    "render_ms_p50",
    "render_ms_p95",
    "latency_ms_p50",
    "latency_ms_p95",
}
INKFACE = [sys.executable, "-m", "inkface.cli"]


def _daemon(renderer: object, **kwargs: object) -> ReceiverDaemon:
    size = renderer.size  # type: ignore[attr-defined]
    config = ReceiverConfig(
        artset="unused", sink="null", listen=("127.0.0.1", 0), size=size, **kwargs
    )  # type: ignore[arg-type]
    return ReceiverDaemon(config, renderer=renderer, sink=NullSink(size, 30.0))


def _frames(path: Path) -> list[np.ndarray]:
    with av.open(str(path)) as container:
        return [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]


def test_play_stdout_pipes_into_receive_stdin(
    tmp_path: Path, truth_ifp: Path, artset_path: Path, system_cache: Path
) -> None:
    out, stats = tmp_path / "out.mp4", tmp_path / "stats.json"
    play = subprocess.Popen(
        [*INKFACE, "play", str(truth_ifp), "--stdout", "--speed", "0"], stdout=subprocess.PIPE
    )
    receive = subprocess.run(
        [
            *INKFACE,
            "receive",
            "--stdin",
            "--artset",
            str(artset_path),
            "--sink",
            str(out),
            "--size",
            "160x120",
            "--stats-json",
            str(stats),
        ],
        stdin=play.stdout,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert play.stdout is not None
    play.stdout.close()
    assert play.wait(timeout=30) == 0
    assert receive.returncode == 0, receive.stderr
    frames = _frames(out)
    assert len(frames) == 90  # 3 s at 30 fps, every frame
    moving = [np.abs(frames[i].astype(int) - frames[0].astype(int)).mean() for i in range(1, 90)]
    assert max(moving) > 1.0  # the face changes (blinks, brows, mouth)
    figures = json.loads(stats.read_text())
    assert set(figures) >= STATS_KEYS
    assert figures["frames_decoded"] == 90 and figures["rendered"] == 90


def test_receive_renders_a_recording_path(
    tmp_path: Path, truth_ifp: Path, artset_path: Path, system_cache: Path
) -> None:
    stats = tmp_path / "s.json"
    code = cli.main(
        [
            "receive",
            str(truth_ifp),
            "--artset",
            str(artset_path),
            "--sink",
            "null",
            "--size",
            "96x72",
            "--frames",
            "45",
            "--stats-json",
            str(stats),
        ]
    )
    assert code == 0
    figures = json.loads(stats.read_text())
    assert figures["rendered"] == 45


def test_udp_loopback_play_to_receive(renderer_factory: object, tmp_path: Path) -> None:
    recording = truth_recording(seconds=2.0)
    stats_path = tmp_path / "stats.json"
    daemon = _daemon(renderer_factory(), stats_json=stats_path, idle_exit_s=0.5)  # type: ignore[operator]
    address = daemon.address
    assert address is not None

    stats = run_receiver(daemon, during=lambda: play_udp(recording, address, speed=1.0))
    assert stats["frames_decoded"] == 60
    assert stats["lost"] == 0 and stats["malformed"] == 0 and stats["foreign"] == 0
    assert stats["rendered"] >= 45  # ~2 s at 30 fps (a loaded machine drops a few ticks)
    assert stats["latency_ms_p50"] is not None and stats["latency_ms_p50"] < 50  # loopback
    on_disk = json.loads(stats_path.read_text())
    assert set(on_disk) >= STATS_KEYS


def test_send_tracks_a_video_and_streams_it(
    renderer_factory: object, short_video: Path, tmp_path: Path
) -> None:
    from inkface.sender.daemon import SenderConfig, SenderDaemon

    daemon = _daemon(renderer_factory(), idle_exit_s=0.6)  # type: ignore[operator]
    record = tmp_path / "sent.ifp"
    address = daemon.address
    assert address is not None
    result: dict[str, object] = {}

    def send() -> None:
        config = SenderConfig(source=str(short_video), to=address, record=record, realtime=False)
        sender = SenderDaemon(config)  # not real time: no frame is dropped
        result["stats"] = sender.run()

    stats = run_receiver(daemon, during=send)
    sent = result["stats"]
    assert sent.source_frames == 75 and sent.frames_sent == 75  # type: ignore[attr-defined]
    assert stats["frames_decoded"] == 75
    recording = read_recording(record)
    assert len(recording) == 75 and recording.fps == 30
    assert recording.tracked.mean() > 0.8  # the tracker follows the sample face


def test_send_decimates_to_10_fps(renderer_factory: object, short_video: Path) -> None:
    from inkface.sender.daemon import SenderConfig, SenderDaemon

    daemon = _daemon(renderer_factory(), idle_exit_s=0.6)  # type: ignore[operator]
    address = daemon.address
    assert address is not None
    result: dict[str, object] = {}

    def send() -> None:
        config = SenderConfig(source=str(short_video), to=address, fps=10, realtime=False)
        result["stats"] = SenderDaemon(config).run()

    stats = run_receiver(daemon, during=send)
    assert result["stats"].frames_sent == 25  # type: ignore[attr-defined]
    assert stats["frames_decoded"] == 25


def test_send_cli_stops_cleanly_on_sigterm(short_video: Path, tmp_path: Path) -> None:
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    record = tmp_path / "r.ifp"
    proc = subprocess.Popen(
        [
            *INKFACE,
            "send",
            str(short_video),
            "--to",
            f"127.0.0.1:{sink.getsockname()[1]}",
            "--record",
            str(record),
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    sink.settimeout(20)
    sink.recv(100)  # streaming has begun
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=20)
    sink.close()
    assert proc.returncode == 0, err
    assert "Traceback" not in err
    assert 1 <= len(read_recording(record)) < 75


def test_first_sender_wins_and_others_are_foreign(renderer_factory: object) -> None:
    recording = truth_recording(seconds=1.5)
    daemon = _daemon(renderer_factory(), idle_exit_s=0.5)  # type: ignore[operator]
    address = daemon.address
    assert address is not None

    def two_senders() -> None:
        first = threading.Thread(target=play_udp, args=(recording, address))
        first.start()
        time.sleep(0.3)
        play_udp(truth_recording(seconds=1.0), address)  # a second sender, another port
        first.join()

    stats = run_receiver(daemon, during=two_senders)
    assert stats["frames_decoded"] == 45
    assert stats["foreign"] == 30


def test_peer_allow_list_refuses_other_senders(renderer_factory: object) -> None:
    daemon = _daemon(renderer_factory(), peers=(("127.0.0.9", None),), duration_s=1.5)  # type: ignore[operator]
    address = daemon.address
    assert address is not None
    stats = run_receiver(
        daemon, during=lambda: play_udp(truth_recording(seconds=0.5), address, speed=0)
    )
    assert stats["frames_decoded"] == 0 and stats["foreign"] == stats["datagrams"] > 0


def _capture_datagrams(recording: object, key: bytes | None) -> list[bytes]:
    from inkface.sender.wire import make_encoder

    encoder = make_encoder(30.0, "ours", key, clock=time.time)
    out: list[bytes] = []
    for values, tracked in zip(recording.parameters(), recording.tracked, strict=True):  # type: ignore[attr-defined]
        out += encoder.encode(values, bool(tracked), time.time())[1]
    return out + encoder.flush(time.time())


def _settled(daemon: ReceiverDaemon, decoded: int, refused: int, limit_s: float = 20.0) -> None:
    """Wait until the daemon has decoded ``decoded`` frames and refused ``refused``
    datagrams as unauthenticated (or ``limit_s`` passed: the asserts then say what)."""
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        figures = daemon.snapshot()
        if figures["frames_decoded"] >= decoded and figures["unauthenticated"] >= refused:
            time.sleep(0.2)  # anything still on its way is counted too
            return
        time.sleep(0.05)


def test_key_file_authenticates_and_refuses_replays(
    renderer_factory: object, tmp_path: Path
) -> None:
    key = b"0123456789abcdef0123456789abcdef"
    daemon = _daemon(renderer_factory(), key=key, duration_s=30.0)  # type: ignore[operator]
    address = daemon.address
    assert address is not None
    good = _capture_datagrams(truth_recording(seconds=0.5), key)
    forged = _capture_datagrams(truth_recording(seconds=0.5), b"another key, also 32 bytes long!")
    plain = _capture_datagrams(truth_recording(seconds=0.5), None)

    def attack() -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for data in good:
            sock.sendto(data, address)
            time.sleep(0.005)
        time.sleep(0.2)
        for batch in (forged, plain, good):  # wrong key, no tag, a replay of the good stream
            for data in batch:
                sock.sendto(data, address)
                time.sleep(0.002)
        sock.close()
        _settled(daemon, 15, len(forged) + len(plain) + len(good))
        daemon.stop()  # once all it was sent is accounted for (not after a fixed time)

    stats = run_receiver(daemon, during=attack)
    assert stats["frames_decoded"] == 15
    refused = len(forged) + len(plain) + len(good)
    assert stats["unauthenticated"] == refused and stats["malformed"] == refused


def test_command_line_errors_are_one_line(artset_path: Path, truth_ifp: Path) -> None:
    both = subprocess.run(
        [
            *INKFACE,
            "receive",
            str(truth_ifp),
            "--stdin",
            "--artset",
            str(artset_path),
            "--sink",
            "null",
        ],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert both.returncode == 2 and "exactly one input" in both.stderr
    missing = subprocess.run(
        [*INKFACE, "play", "/nonexistent.ifp", "--to", "127.0.0.1:9"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert missing.returncode == 2 and missing.stderr.startswith("inkface: error:")
    assert "Traceback" not in missing.stderr
    env = dict(os.environ)
    bad_art = subprocess.run(
        [*INKFACE, "receive", str(truth_ifp), "--artset", "no-such-set", "--sink", "null"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
        env=env,
    )
    assert bad_art.returncode == 2 and "Traceback" not in bad_art.stderr


@pytest.mark.parametrize("speed", [0.0, 2.0])
def test_play_speed(truth_ifp: Path, speed: float) -> None:
    from inkface.commands.play import play_stream

    class Sink:
        def __init__(self) -> None:
            self.data = bytearray()

        def write(self, b: bytes) -> None:
            self.data += b

        def flush(self) -> None:
            pass

    start = time.monotonic()
    count = play_stream(read_recording(truth_ifp), Sink(), speed)
    elapsed = time.monotonic() - start
    assert count == 90
    assert elapsed < 0.5 if speed == 0 else 1.3 < elapsed < 2.5


def test_fap_format_over_udp(renderer_factory: object) -> None:
    recording = truth_recording(seconds=1.0)
    daemon = _daemon(renderer_factory(), idle_exit_s=0.5)  # type: ignore[operator]
    address = daemon.address
    assert address is not None
    stats = run_receiver(daemon, during=lambda: play_udp(recording, address, speed=0, fmt="fap"))
    assert stats["frames_decoded"] == 30 and stats["malformed"] == 0


def test_receive_takes_openseeface_packets_directly(
    renderer_factory: object, shared_data: Path
) -> None:
    import struct

    data = (shared_data / "reference_osf" / "packets_d18.bin").read_bytes()
    packets, index = [], 0
    while index < len(data):
        (length,) = struct.unpack_from("<I", data, index)
        packets.append(data[index + 4 : index + 4 + length])
        index += 4 + length
    daemon = _daemon(renderer_factory(), input_format="osf", idle_exit_s=0.5)  # type: ignore[operator]
    address = daemon.address
    assert address is not None

    def replay() -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            for packet in packets:
                sock.sendto(packet, address)
                time.sleep(1 / 30)

    stats = run_receiver(daemon, during=replay)
    assert stats["frames_decoded"] == len(packets) and stats["malformed"] == 0


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["send", "sample", "--to", "127.0.0.1:9", "--record", "/nonexistent/x.ifp"],
            "cannot write recording /nonexistent/x.ifp: folder /nonexistent does not exist",
        ),
        (
            ["play", "REC", "--to", "127.0.0.1:9", "--key-file", "/nonexistent/key"],
            "key file /nonexistent/key does not exist",
        ),
        (
            ["demo", "--out", "/nonexistent/d.mp4"],
            "cannot write demo video /nonexistent/d.mp4: folder /nonexistent does not exist",
        ),
    ],
)
def test_bad_paths_fail_at_once_with_one_line(
    argv: list[str], message: str, truth_ifp: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [str(truth_ifp) if word == "REC" else word for word in argv]
    assert cli.main(argv) == 2
    assert capsys.readouterr().err.strip() == f"inkface: error: {message}"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        # was: "inkface play: --speed must be >= 0" without the prefix, exit 1; nan played
        (["play", "REC", "--to", "127.0.0.1:9", "--speed", "-1"], "--speed is -1, it must be"),
        (["play", "REC", "--to", "127.0.0.1:9", "--speed", "nan"], "--speed is nan, it must be"),
        # was: "inkface: error: Name or service not known" (which name?)
        (
            ["play", "REC", "--to", "nohost.invalid:5"],
            "--to nohost.invalid:5: cannot resolve nohost.invalid",
        ),
        (
            ["receive", "--listen", "nohost.invalid:5", "--artset", "ink", "--sink", "null"],
            "--listen nohost.invalid:5: cannot resolve nohost.invalid",
        ),
        # was: rendered nothing and exited 0 (--frames -1: argparse's error now, test_cli)
        (["receive", "REC", "--artset", "ink", "--sink", "null", "--duration", "-1"], "--duration"),
        (["receive", "REC", "--artset", "ink", "--sink", "null", "--fps", "0"], "--fps is 0"),
    ],
)
def test_bad_options_fail_with_one_named_line(
    argv: list[str], message: str, truth_ifp: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [str(truth_ifp) if word == "REC" else word for word in argv]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"inkface: error: {message}") and err.count("\n") == 1, err


def test_receive_on_a_busy_port_names_the_address(capsys: pytest.CaptureFixture[str]) -> None:
    # was: "inkface: error: Address already in use" (which address?)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        argv = ["receive", "--listen", f"127.0.0.1:{port}", "--artset", "ink", "--sink", "null"]
        assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err == f"inkface: error: cannot listen on 127.0.0.1:{port}: Address already in use\n"


def test_play_sends_to_an_ipv6_address(truth_ifp: Path) -> None:
    # was: only IPv4 (gethostbyname): "[::1]:PORT" failed with "Address family ... not supported"
    try:
        server = socket.socket(socket.AF_INET6, socket.SOCK_DGRAM)
        server.bind(("::1", 0))
    except OSError:
        pytest.skip("no IPv6 loopback here")
    with server:
        server.settimeout(5)
        port = server.getsockname()[1]
        assert cli.main(["play", str(truth_ifp), "--to", f"[::1]:{port}", "--speed", "0"]) == 0
        assert len(server.recv(2048)) > 0


def test_key_file_errors_name_the_file(
    truth_ifp: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # was: "key is 0 bytes, ..." without the file
    key = tmp_path / "key"
    key.write_bytes(b"")
    assert cli.main(["play", str(truth_ifp), "--to", "127.0.0.1:9", "--key-file", str(key)]) == 2
    assert capsys.readouterr().err.startswith(f"inkface: error: key file {key}: key is 0 bytes")
