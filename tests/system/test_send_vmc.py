"""``inkface send --output vmc``: the inkface tracker drives a VMC avatar app directly.

A real video is tracked and sent to python-osc's own OSC server on 127.0.0.1 (port 0);
what arrives is compared, frame for frame, with the frames the sender recorded.
"""

from __future__ import annotations

import re
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from pythonosc import dispatcher, osc_server

from inkface import cli
from inkface.commands.send import _destination
from inkface.protocol import VMC_PORT, dequantise, parse_vmc, read_recording
from inkface.protocol._vmc import blendshapes_from_parameters
from inkface.sender.daemon import SenderConfig, SenderPipeline, SendError
from inkface.sender.wire import VmcEncoder

FRAMES = 36
VIDEO = "video/liveportrait_d18.mp4"

Message = tuple[float, str, tuple[object, ...]]


@pytest.fixture()
def vmc_server() -> Iterator[tuple[tuple[str, int], list[Message]]]:
    """A python-osc server on 127.0.0.1:0 logging (arrival time, address, args) in order."""
    log: list[Message] = []
    table = dispatcher.Dispatcher()
    table.set_default_handler(lambda address, *args: log.append((time.monotonic(), address, args)))
    server = osc_server.BlockingOSCUDPServer(("127.0.0.1", 0), table)
    server.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    serving = threading.Thread(
        target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True
    )
    serving.start()
    try:
        host, port = server.server_address[:2]
        yield (str(host), int(port)), log
    finally:
        server.shutdown()
        server.server_close()
        serving.join(timeout=5)


def frames_of(log: list[Message]) -> tuple[list[dict[str, float]], list[float]]:
    """The blendshape values of each applied frame and the arrival time of its Apply."""
    frames, times, current = [], [], {}
    for arrived, address, args in log:
        if address == "/VMC/Ext/Blend/Val":
            name, value = args
            assert isinstance(name, str) and isinstance(value, float), args
            current[name] = value
        elif address == "/VMC/Ext/Blend/Apply":
            assert args == ()
            frames.append(current)
            times.append(arrived)
            current = {}
        else:
            raise AssertionError(f"unexpected OSC address {address}")
    assert current == {}, "values after the last Apply"
    return frames, times


def wait_for(log: list[Message], applies: int, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if sum(address == "/VMC/Ext/Blend/Apply" for _, address, _ in log) >= applies:
            return
        time.sleep(0.05)


def test_send_output_vmc_drives_a_vmc_receiver(
    shared_data: Path,
    tmp_path: Path,
    vmc_server: tuple[tuple[str, int], list[Message]],
    capsys: pytest.CaptureFixture[str],
) -> None:
    (host, port), log = vmc_server
    record = tmp_path / "sent.ifp"
    argv = ["send", str(shared_data / VIDEO), "--output", "vmc", "--to", f"{host}:{port}"]
    assert cli.main([*argv, "--frames", str(FRAMES), "--record", str(record)]) == 0

    summary = capsys.readouterr().err
    found = re.search(
        r"(\d+) VMC frames in (\d+) datagrams, face in (\d+)/(\d+) tracked frames; "
        r"of (\d+) captured, (\d+) dropped",
        summary,
    )
    assert found, summary
    sent, datagrams, tracked, tracker_frames, source, dropped = map(int, found.groups())
    assert source == FRAMES and tracker_frames + dropped == FRAMES  # under load: dropped
    assert tracked >= tracker_frames - 4
    # a frame the tracker had no time for is filled from its neighbours, and sent too
    assert tracked <= sent <= tracked + dropped
    assert sent * 2 <= datagrams <= sent * 4  # a few bundles of <= 1200 bytes per frame
    wait_for(log, sent)
    frames, times = frames_of(log)
    assert len(frames) == sent  # one Apply per sent frame, none lost on loopback

    recording = read_recording(record)  # every stream frame; the untracked ones sent nothing
    expected = [
        blendshapes_from_parameters(values)
        for values, ok in zip(dequantise(recording.codes), recording.tracked, strict=True)
        if ok
    ]
    assert len(expected) == sent
    for got, want in zip(frames, expected, strict=True):
        assert set(got) == set(want)
        assert {"Blink_L", "Blink_R", "A", "jawOpen", "eyeBlinkLeft"} <= set(got)
        assert all(0.0 <= v <= 1.0 for v in got.values()), got
        # the recording holds the sent values quantised: half a code step is up to 0.05 of
        # a weight (mouthPress: both lips' half steps over its 0.08 IPD full scale)
        for name, value in want.items():
            assert got[name] == pytest.approx(value, abs=0.06), name
    # the tracked face moves: d18 starts with pursed lips, and the eyelids move
    assert max(f["mouthPucker"] for f in frames) > 0.5
    blinks = [f["Blink_L"] for f in frames]
    assert max(blinks) - min(blinks) > 0.1
    # paced at the file's 30 fps like the normal stream (lower bound only: load slows it)
    assert times[-1] - times[0] >= 0.5 * (sent - 2) / 30


def test_pipeline_sends_tracked_frames_only_after_decimation() -> None:
    pipeline = SenderPipeline(30.0, 10, vmc=VmcEncoder(("arkit",), head=True))
    params = np.array([0.5, 0.45, 0.2, 0.02, 0.11, 0.3, 0.28, 0.82, 0.3, 0.6])
    assert pipeline.feed(params, True, 0.0) == [] and pipeline.feed(params, True, 0.033) == []
    bundles = pipeline.feed(params, True, 0.066)  # the third source frame makes one frame
    assert bundles and all(len(b) <= 1200 for b in bundles)
    messages = [m for b in bundles for m in parse_vmc(b)]
    assert messages[0].address == "/VMC/Ext/Bone/Pos" and messages[0].args[0] == "Head"
    assert [m.address for m in messages].count("/VMC/Ext/Blend/Apply") == 1
    assert messages[-1].address == "/VMC/Ext/Blend/Apply"
    names = {m.args[0] for m in messages if m.address == "/VMC/Ext/Blend/Val"}
    assert "eyeBlinkLeft" in names and "Blink_L" not in names  # arkit only
    for t in (0.1, 0.133, 0.166):
        assert pipeline.feed(None, False, t) == []  # untracked: nothing, the avatar holds
    assert pipeline.flush(0.2) == []
    assert pipeline.frames_sent == 1 and pipeline.tracked == [True, False]
    assert len(pipeline.codes) == 2


def test_to_without_port_is_the_vmc_port() -> None:
    assert _destination(("127.0.0.1", None), "vmc") == ("127.0.0.1", VMC_PORT)
    assert _destination(("127.0.0.1", 5005), "vmc") == ("127.0.0.1", 5005)
    with pytest.raises(SendError, match=r"--to 127.0.0.1: --output ours needs HOST:PORT"):
        _destination(("127.0.0.1", None), "ours")


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--output", "vmc", "--format", "fap"], "--format fap: for --output ours only"),
        (["--output", "vmc", "--link-baud", "2400"], "--link-baud: for --output ours only"),
        (["--output", "vmc", "--key-interval", "10"], "--key-interval: for --output ours only"),
        (["--output", "vmc", "--vmc-shapes", "vrm,live2d"], "--vmc-shapes vrm,live2d: use vrm"),
        (["--vmc-emotions"], "--vmc-shapes/--vmc-emotions/--vmc-head need --output vmc"),
        (["--to", "127.0.0.1"], "--to 127.0.0.1: --output ours needs HOST:PORT"),
    ],
)
def test_nonsense_combinations_are_refused(
    flags: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["send", "no-such-video.mp4", "--to", "127.0.0.1:9", *flags]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("inkface: error: ") and message in err, err
    assert "Traceback" not in err


def test_key_file_and_unknown_output_are_refused() -> None:
    with pytest.raises(SendError, match=r"^--key-file: for --output ours only"):
        SenderConfig(source="x.mp4", to=("127.0.0.1", VMC_PORT), output="vmc", key=b"k" * 16)
    with pytest.raises(SendError, match=r"^--output osc: use ours or vmc$"):
        SenderConfig(source="x.mp4", to=("127.0.0.1", 9), output="osc")  # type: ignore[arg-type]
