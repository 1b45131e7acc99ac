"""``inkface bridge`` end to end over real UDP sockets on 127.0.0.1.

The real OpenSeeFace packets of liveportrait_d18 are replayed at 30 fps to the bridge;
what comes out is decoded with ``protocol.ReceiverSession`` (our stream) or parsed by
python-osc's own server (VMC).
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from pythonosc import dispatcher, osc_server, udp_client

from inkface import cli
from inkface.commands.bridge import BridgeConfig, BridgeCore, BridgeDaemon, BridgeError
from inkface.protocol import (
    NEUTRAL,
    FrameReceived,
    ReceiverSession,
    SenderSession,
    SenderSessionConfig,
    VmcReceiver,
    decode_osf,
    dequantise,
    parameters_from_osf,
    quantise,
)
from inkface.protocol._vmc import blendshapes_from_parameters, parameters_from_blendshapes

REPO = Path(__file__).resolve().parents[2]
FPS = 30.0


def read_packets(path: Path) -> list[bytes]:
    data = path.read_bytes()
    packets, index = [], 0
    while index < len(data):
        (length,) = struct.unpack_from("<I", data, index)
        packets.append(data[index + 4 : index + 4 + length])
        index += 4 + length
    return packets


@pytest.fixture(scope="module")
def packets(shared_data: Path) -> list[bytes]:
    return read_packets(shared_data / "reference_osf" / "packets_d18.bin")


@pytest.fixture()
def rx() -> Iterator[socket.socket]:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.02)
    yield sock
    sock.close()


class Collector:
    """Drains a socket into a ReceiverSession (our stream) or a VmcReceiver (VMC)."""

    def __init__(self, sock: socket.socket, kind: str) -> None:
        self.sock = sock
        self.session = ReceiverSession()
        self.vmc = VmcReceiver()
        self.kind = kind
        self.frames: list[FrameReceived] = []
        self.params: list[np.ndarray] = []

    def poll(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            try:
                data, _ = self.sock.recvfrom(65535)
            except TimeoutError:
                if time.monotonic() >= end:
                    return
                continue
            if self.kind == "ours":
                for event in self.session.receive_datagram(data, time.time()):
                    if isinstance(event, FrameReceived):
                        self.frames.append(event)
            else:
                self.params.extend(self.vmc.feed(data))
            if time.monotonic() >= end:
                return


def replay(packets: list[bytes], to: tuple[str, int], collector: Collector | None = None) -> None:
    """Send the packets at 30 fps (draining the collector in between)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        start = time.monotonic()
        for k, packet in enumerate(packets):
            delay = start + k / FPS - time.monotonic()
            if collector is not None:
                collector.poll(max(0.0, delay))
            elif delay > 0:
                time.sleep(delay)
            tx.sendto(packet, to)


def start_bridge(config: BridgeConfig) -> tuple[BridgeDaemon, threading.Thread, dict[str, object]]:
    daemon = BridgeDaemon(config)
    result: dict[str, object] = {}
    thread = threading.Thread(target=lambda: result.update(daemon.run()), daemon=True)
    thread.start()
    return daemon, thread, result


def expected_codes(packets: list[bytes]) -> list[tuple[int, ...]]:
    return [tuple(int(c) for c in quantise(parameters_from_osf(decode_osf(p)[0]))) for p in packets]


def check_stream(frames: list[FrameReceived], packets: list[bytes]) -> None:
    """Every tracked frame is one of the replayed packets, in replay order, most of them seen."""
    expected = expected_codes(packets)
    tracked = [f for f in frames if f.tracked and f.exact]  # after a loss: approximate
    assert tracked, "no tracked frame came through"
    # Match each frame to the earliest packet at or after the previous match (two packets
    # may quantise to the same codes); a frame with no such packet was never sent.
    order, at = [], 0
    for frame in tracked:
        at = next(k for k in range(at, len(expected)) if expected[k] == frame.codes)
        order.append(at)
    assert len(set(order)) >= 0.5 * len(packets)  # the ticks sample the newest input
    assert order[-1] == len(packets) - 1
    clocks = [f.clock for f in frames]
    assert clocks == list(range(clocks[0], clocks[0] + len(clocks)))  # no frame lost on loopback


# --- the core, with made-up clocks ---------------------------------------------------------


def _decode_all(datagrams: list[bytes]) -> list[FrameReceived]:
    session = ReceiverSession()
    return [
        e
        for d in datagrams
        for e in session.receive_datagram(d, 0.0)
        if isinstance(e, FrameReceived)
    ]


def test_core_ticks_at_the_stream_rate_whatever_the_input_rate(packets: list[bytes]) -> None:
    """Input at 50 fps for 1 s, output at 30 fps: 30 frames of the newest input, then hold,
    then untracked frames, then quiet; input again starts a new stream."""
    config = BridgeConfig(
        source="osf", listen=("127.0.0.1", 0), to=("127.0.0.1", 9), hold=0.2, idle=0.5
    )
    core = BridgeCore(config)
    sender = ("127.0.0.1", 5000)
    out: list[bytes] = []
    t, step = 0.0, 1 / 600
    inputs = iter(packets[:50])
    next_input = 0.0
    while t < 2.0:
        if t >= next_input and next_input < 1.0:
            assert core.receive(next(inputs), sender, 100 + t, t) == []
            next_input += 1 / 50
        tick = core.next_tick()
        if tick is not None and t >= tick:
            out.extend(core.tick(100 + t, t))
        t += step
    assert core.next_tick() is None  # quiet after --idle
    frames = _decode_all(out)
    tracked = [f for f in frames if f.tracked]
    # 1 s of input + 0.2 s hold at 30 fps, then 0.3 s untracked until idle.
    assert abs(len(tracked) - 36) <= 1 and abs((len(frames) - len(tracked)) - 9) <= 1
    assert core.frames_in == 50 and core.superseded >= 50 - 31
    assert core.streams == 1
    # Input returns from a restarted tracker (a new port): it takes over, a new stream begins.
    assert core.receive(packets[0], ("127.0.0.1", 5001), 103.0, 3.0) == []
    assert core.peer == ("127.0.0.1", 5001) and core.streams == 2 and core.foreign == 0
    assert core.receive(packets[0], sender, 103.01, 3.01) == []
    assert core.foreign == 1


def test_core_vmc_output_is_immediate(packets: list[bytes]) -> None:
    config = BridgeConfig(source="osf", listen=("127.0.0.1", 0), to=("127.0.0.1", 9), format="vmc")
    core = BridgeCore(config)
    datagrams = core.receive(packets[0], ("127.0.0.1", 5000), 0.0, 0.0)
    assert len(datagrams) == 3 and core.next_tick() is None
    assert VmcReceiver().feed(datagrams[0]) == []  # Apply comes with the last bundle
    receiver = VmcReceiver()
    (frame,) = [p for d in datagrams for p in receiver.feed(d)]
    weights = blendshapes_from_parameters(parameters_from_osf(decode_osf(packets[0])[0]))
    np.testing.assert_allclose(frame, parameters_from_blendshapes(weights), atol=1e-6)


# --- OpenSeeFace in ----------------------------------------------------------------------


def test_cli_osf_to_our_stream_in_a_subprocess_ends_cleanly_on_sigterm(
    packets: list[bytes], rx: socket.socket, tmp_path: Path
) -> None:
    stats = tmp_path / "bridge.json"
    to = f"127.0.0.1:{rx.getsockname()[1]}"
    command = [
        sys.executable,
        "-m",
        "inkface.cli",
        "bridge",
        "osf",
        "--listen",
        "127.0.0.1:0",
        "--to",
        to,
    ]
    command += ["--duration", "30", "--stats-json", str(stats)]
    env = dict(os.environ, PYTHONPATH=str(REPO))
    process = subprocess.Popen(command, cwd=REPO, env=env, stderr=subprocess.PIPE, text=True)
    try:
        assert process.stderr is not None
        ready, _, _ = select.select([process.stderr], [], [], 20)
        assert ready, "bridge did not start"
        line = process.stderr.readline()
        assert "listening on 127.0.0.1:" in line, line
        port = int(line.split("listening on 127.0.0.1:")[1].split(",")[0])
        collector = Collector(rx, "ours")
        replay(packets, ("127.0.0.1", port), collector)
        collector.poll(0.3)
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 0, err
    assert "60 frames in" in err
    check_stream(collector.frames, packets)
    # The key datagram of the stream starts with the replay's first packet.
    assert collector.frames[0].codes == expected_codes(packets)[0]
    counters = json.loads(stats.read_text())
    assert counters["frames_in"] == 60 and counters["malformed"] == 0 and counters["foreign"] == 0
    assert counters["input"]["records"] == 60
    # ~80 bits a frame instead of 1785 bytes: under 12 bytes per frame on average.
    assert counters["bytes_out"] / counters["frames_out"] < 12


def test_osf_to_vmc_parsed_by_python_osc_server(packets: list[bytes]) -> None:
    applied: list[dict[str, float]] = []
    current: dict[str, float] = {}
    table = dispatcher.Dispatcher()
    table.map("/VMC/Ext/Blend/Val", lambda _a, name, value: current.__setitem__(name, value))

    def on_apply(_address: str) -> None:
        applied.append(dict(current))
        current.clear()

    table.map("/VMC/Ext/Blend/Apply", on_apply)
    server = osc_server.BlockingOSCUDPServer(("127.0.0.1", 0), table)
    serving = threading.Thread(
        target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True
    )
    serving.start()
    try:
        config = BridgeConfig(
            source="osf",
            listen=("127.0.0.1", 0),
            to=server.server_address,
            format="vmc",
            frames=60,
            duration=20,
        )
        daemon, thread, result = start_bridge(config)
        replay(packets, daemon.address)
        thread.join(20)
        assert not thread.is_alive()
        deadline = time.monotonic() + 5
        while len(applied) < 60 and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        server.shutdown()
        server.server_close()
    assert result["frames_out"] == 60 and result["malformed"] == 0
    assert len(applied) == 60
    for packet, seen in zip(packets, applied, strict=True):
        expected = blendshapes_from_parameters(parameters_from_osf(decode_osf(packet)[0]))
        assert set(seen) == set(expected)
        for name, value in expected.items():
            assert seen[name] == pytest.approx(value, abs=1e-6)


def test_malformed_and_foreign_datagrams_are_counted_and_dropped(
    packets: list[bytes], rx: socket.socket
) -> None:
    config = BridgeConfig(
        source="osf", listen=("127.0.0.1", 0), to=rx.getsockname(), duration=20, idle=0.5
    )
    daemon, thread, result = start_bridge(config)
    collector = Collector(rx, "ours")
    try:
        with (
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx,
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other,
        ):
            for packet in packets[:30]:
                tx.sendto(packet, daemon.address)
                tx.sendto(packet[:-1], daemon.address)  # truncated
                tx.sendto(b"\xff" * 1785, daemon.address)  # NaN everywhere
                other.sendto(packets[-1], daemon.address)  # a second tracker
                collector.poll(1 / FPS)
        collector.poll(0.2)
    finally:
        daemon.stop()
        thread.join(10)
    assert result["malformed"] == 60 and result["foreign"] == 30 and result["frames_in"] == 30
    assert "1785" in str(result["last_error"]) or "nan" in str(result["last_error"])
    check_stream(collector.frames, packets[:30])


def test_receiver_renders_real_openseeface_packets_through_the_bridge(
    packets: list[bytes], tmp_path: Path, gl_context_session: object
) -> None:
    """Done-when of issue 10: OSF packets replayed over UDP -> bridge -> ``inkface receive``."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    stats, frames_dir = tmp_path / "receive.json", tmp_path / "frames"
    command = [sys.executable, "-m", "inkface.cli", "receive", "--listen", f"127.0.0.1:{port}"]
    command += ["--artset", "ink", "--sink", f"{frames_dir}/", "--size", "160x120"]
    command += ["--duration", "30", "--stats-json", str(stats)]
    env = dict(os.environ, PYTHONPATH=str(REPO))
    receiver = subprocess.Popen(command, cwd=REPO, env=env, stderr=subprocess.PIPE, text=True)
    bridge = None
    try:
        deadline = time.monotonic() + 30
        while not stats.exists() and receiver.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert stats.exists(), receiver.stderr.read() if receiver.poll() is not None else "no stats"
        config = BridgeConfig(source="osf", listen=("127.0.0.1", 0), to=("127.0.0.1", port))
        bridge, thread, result = start_bridge(config)
        replay(packets, bridge.address)
        # Wait (on a loaded machine the receiver may lag) until it has decoded the stream.
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and receiver.poll() is None:
            with contextlib.suppress(OSError, ValueError):
                if json.loads(stats.read_text())["frames_decoded"] >= 60:
                    break
            time.sleep(0.1)
        receiver.send_signal(signal.SIGTERM)
        _, err = receiver.communicate(timeout=30)
        bridge.stop()
        thread.join(10)
    finally:
        if bridge is not None:
            bridge.stop()
        if receiver.poll() is None:
            receiver.kill()
            receiver.wait()
    assert receiver.returncode == 0, err
    counters = json.loads(stats.read_text())
    assert counters["frames_decoded"] >= 60, counters
    assert counters["malformed"] == 0 and counters["lost"] == 0, counters
    assert counters["rendered"] > 30
    assert result["frames_in"] == 60
    images = sorted(frames_dir.glob("*.png"))
    assert len(images) == counters["video_frames"]  # one per slot of the rate, real time
    distinct = {image.read_bytes() for image in images}
    assert len(distinct) > 5  # the cartoon moved with the tracked face


# --- our stream in, VMC in -------------------------------------------------------------


def test_our_stream_to_vmc(rx: socket.socket) -> None:
    """The inkface tracker drives a VMC avatar on another machine: ours in, VMC out."""
    rng = np.random.default_rng(7)
    sent = []
    for _ in range(40):
        p = NEUTRAL.copy()
        p[3:5] = rng.uniform(0.01, 0.17, 2)
        p[5:7] = rng.uniform(0.2, 0.4, 2)
        p[7] = rng.uniform(0.6, 1.05)
        opening, curve = rng.uniform(0.0, 0.5), rng.uniform(-0.06, 0.1)
        p[8] = NEUTRAL[8] + opening / 2 - curve
        p[9] = NEUTRAL[9] + opening / 2 + curve
        sent.append(dequantise(quantise(p)))
    config = BridgeConfig(
        source="ours", listen=("127.0.0.1", 0), to=rx.getsockname(), format="vmc", frames=40
    )
    daemon, thread, result = start_bridge(config)
    collector = Collector(rx, "vmc")
    session = SenderSession(SenderSessionConfig(fps=FPS))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        for params in sent:
            for datagram in session.push_parameters(params, True, time.time()):
                tx.sendto(datagram, daemon.address)
            collector.poll(1 / FPS)
    thread.join(10)
    collector.poll(0.2)
    assert not thread.is_alive() and result["frames_out"] == 40
    assert len(collector.params) == 40
    for params, back in zip(sent, collector.params, strict=True):
        np.testing.assert_allclose(back[3:], params[3:], atol=2e-6)


def test_vmc_tracker_to_our_stream(rx: socket.socket) -> None:
    """A VMC tracker (python-osc's client, one message per datagram) -> our stream."""
    config = BridgeConfig(source="vmc", listen=("127.0.0.1", 0), to=rx.getsockname(), duration=20)
    daemon, thread, result = start_bridge(config)
    collector = Collector(rx, "ours")
    client = udp_client.SimpleUDPClient(*daemon.address)
    try:
        for k in range(15):
            client.send_message("/VMC/Ext/Blend/Val", ["jawOpen", k / 14])
            client.send_message("/VMC/Ext/Blend/Val", ["eyeBlinkLeft", 1.0])
            client.send_message("/VMC/Ext/Blend/Apply", [])
            collector.poll(1 / FPS)
        collector.poll(0.3)
    finally:
        daemon.stop()
        thread.join(10)
    assert result["frames_in"] == 15 and result["malformed"] == 0
    tracked = [f.parameters() for f in collector.frames if f.tracked]
    assert tracked
    assert all(p[3] == 0.0 for p in tracked)  # left eye shut
    openings = [p[8] + p[9] for p in tracked]
    assert openings == sorted(openings) and openings[-1] > openings[0] + 0.4


# --- the command line --------------------------------------------------------------------


def test_cli_ends_cleanly_on_sigint(tmp_path: Path, rx: socket.socket) -> None:
    stats = tmp_path / "s.json"
    to = f"127.0.0.1:{rx.getsockname()[1]}"
    command = [sys.executable, "-m", "inkface.cli", "bridge", "ours", "--listen", "127.0.0.1:0"]
    command += ["--to", to, "--stats-json", str(stats)]
    env = dict(os.environ, PYTHONPATH=str(REPO))
    process = subprocess.Popen(command, cwd=REPO, env=env, stderr=subprocess.PIPE, text=True)
    try:
        assert process.stderr is not None
        assert "listening on" in process.stderr.readline()
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 0 and "Traceback" not in err, err
    assert json.loads(stats.read_text())["frames_out"] == 0


def test_cli_in_process_runs_for_its_duration(tmp_path: Path, rx: socket.socket) -> None:
    stats = tmp_path / "s.json"
    to = f"127.0.0.1:{rx.getsockname()[1]}"
    code = cli.main(
        [
            "bridge",
            "ours",
            "--listen",
            "127.0.0.1:0",
            "--to",
            to,
            "--duration",
            "0.3",
            "--stats-json",
            str(stats),
        ]
    )
    assert code == 0
    counters = json.loads(stats.read_text())
    assert (
        counters["source"] == "ours" and counters["format"] == "vmc" and counters["frames_out"] == 0
    )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["bridge", "ours", "--to", "127.0.0.1:9"], "needs --listen"),
        (
            ["bridge", "vmc", "--listen", "127.0.0.1:0", "--to", "127.0.0.1:9", "--format", "vmc"],
            "relay to itself",
        ),
        (
            [
                "bridge",
                "osf",
                "--listen",
                "127.0.0.1:0",
                "--to",
                "127.0.0.1:9",
                "--vmc-shapes",
                "live2d",
            ],
            "vmc-shapes",
        ),
        (
            ["bridge", "osf", "--listen", "127.0.0.1:0", "--to", "127.0.0.1:9", "--fps", "0"],
            "--fps",
        ),
    ],
)
def test_bad_options_are_one_line_errors(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("inkface: error: ") and message in err and "Traceback" not in err


def test_address_in_use_is_a_clean_error(capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        assert (
            cli.main(["bridge", "osf", "--listen", f"127.0.0.1:{port}", "--to", "127.0.0.1:9"]) == 2
        )
    assert f"cannot listen on 127.0.0.1:{port}" in capsys.readouterr().err


def test_bad_address_syntax_is_an_argparse_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        cli.main(["bridge", "osf", "--to", "nowhere"])
    assert info.value.code == 2
    assert "HOST:PORT" in capsys.readouterr().err


def test_bridge_error_is_an_inkface_error() -> None:
    with pytest.raises(BridgeError):
        BridgeConfig(source="osf", listen=("127.0.0.1", 0), to=("127.0.0.1", 9), frames=0)
