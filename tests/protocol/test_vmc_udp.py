"""VMC over real UDP sockets on 127.0.0.1: our sender to our receiver, and python-osc's own
server and client on the other end."""

from __future__ import annotations

import socket
import threading
from collections.abc import Iterator

import numpy as np
import pytest
from pythonosc import dispatcher, osc_server, udp_client

from inkface.protocol import NEUTRAL, VmcReceiver, vmc_bundles
from inkface.protocol._vmc import FULL_SCALE, blendshapes_from_parameters

TIMEOUT = 5.0


def frames_of_a_smile(count: int) -> list[np.ndarray]:
    """A face that opens its mouth, smiles, blinks its left eye and tilts its head."""
    out = []
    for k in range(count):
        t = k / max(1, count - 1)
        p = NEUTRAL.copy()
        p[2] = 0.3 * (t - 0.5)
        p[3] = NEUTRAL[3] * (1 - t)
        p[5] = 0.28 + 0.1 * t
        p[7] = 0.82 + 0.2 * t
        p[8] = NEUTRAL[8] + 0.2 * t - 0.05 * t
        p[9] = NEUTRAL[9] + 0.2 * t + 0.05 * t
        out.append(p)
    return out


@pytest.fixture()
def udp_pair() -> Iterator[tuple[socket.socket, socket.socket]]:
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(TIMEOUT)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    yield tx, rx
    tx.close()
    rx.close()


def test_round_trip_through_real_udp(udp_pair: tuple[socket.socket, socket.socket]) -> None:
    tx, rx = udp_pair
    sent = frames_of_a_smile(20)
    receiver = VmcReceiver()
    got: list[np.ndarray] = []
    for index, params in enumerate(sent):
        for datagram in vmc_bundles(params, head=True):
            assert len(datagram) <= 1200
            tx.sendto(datagram, rx.getsockname())
        while receiver.frames <= index:  # one frame at a time: loopback never drops then
            data, _ = rx.recvfrom(65535)
            got.extend(receiver.feed(data))
    assert len(got) == len(sent)
    for params, back in zip(sent, got, strict=True):
        np.testing.assert_allclose(back[2:], params[2:], atol=2e-6)
    assert receiver.malformed == 0 and receiver.unknown_names == 0


def test_python_osc_server_parses_our_bundles() -> None:
    """python-osc's own UDP server and dispatcher see every Val with its value, then Apply."""
    values: list[dict[str, float]] = []
    current: dict[str, float] = {}
    done = threading.Event()

    def on_val(address: str, name: str, value: float) -> None:
        current[name] = value

    def on_apply(address: str) -> None:
        values.append(dict(current))
        current.clear()
        if len(values) == 3:
            done.set()

    table = dispatcher.Dispatcher()
    table.map("/VMC/Ext/Blend/Val", on_val)
    table.map("/VMC/Ext/Blend/Apply", on_apply)
    server = osc_server.BlockingOSCUDPServer(("127.0.0.1", 0), table)  # one datagram at a time
    thread = threading.Thread(
        target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True
    )
    thread.start()
    frames = frames_of_a_smile(3)
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            for params in frames:
                for datagram in vmc_bundles(params, emotions=True):
                    tx.sendto(datagram, server.server_address)
        assert done.wait(TIMEOUT)
    finally:
        server.shutdown()
        server.server_close()
    for params, seen in zip(frames, values, strict=True):
        expected = blendshapes_from_parameters(params, emotions=True)
        assert set(seen) == set(expected)
        for name, value in expected.items():
            assert seen[name] == pytest.approx(value, abs=1e-6), name
    assert values[-1]["eyeBlinkLeft"] == pytest.approx(1.0)
    assert values[-1]["Blink_L"] == pytest.approx(1.0)


def test_python_osc_client_drives_our_receiver(
    udp_pair: tuple[socket.socket, socket.socket],
) -> None:
    """A third-party sender (python-osc's SimpleUDPClient: one message per datagram)."""
    _, rx = udp_pair
    host, port = rx.getsockname()
    client = udp_client.SimpleUDPClient(host, port)
    client.send_message("/VMC/Ext/Blend/Val", ["JawOpen", 1.0])  # perfect-sync capitalisation
    client.send_message("/VMC/Ext/Blend/Val", ["eyeBlink_R", 1.0])
    client.send_message("/VMC/Ext/Blend/Val", ["nonsense", 1.0])
    client.send_message("/VMC/Ext/Blend/Val", ["jawOpen"])  # malformed: no value
    client.send_message("/VMC/Ext/Blend/Apply", [])
    receiver = VmcReceiver()
    frames: list[np.ndarray] = []
    while not frames:
        data, _ = rx.recvfrom(65535)
        frames.extend(receiver.feed(data))
    (p,) = frames
    assert p[4] == 0.0 and p[3] == pytest.approx(NEUTRAL[3])
    assert p[8] + p[9] == pytest.approx(NEUTRAL[8] + NEUTRAL[9] + FULL_SCALE["mouth_open"])
    assert receiver.counters() == {
        "datagrams": 5,
        "messages": 5,
        "frames": 1,
        "malformed": 1,
        "unknown_names": 1,
        "ignored": 0,
    }
