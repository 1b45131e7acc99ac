"""Without a key, over real sockets on 127.0.0.1 (issue 22): strangers, forged datagrams
and floods from another port must not take the face or starve the real stream.

Each test says what happened before. Figures are counts and bounds, not timings.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import pytest
from syshelpers import null_daemon, run_receiver, truth_recording

from inkface.commands import receive as cmd_receive
from inkface.protocol import Datagram, decode_datagram, encode_datagram
from inkface.protocol._datagram import HeldFrame
from inkface.receiver.daemon import ReceiverConfig, ReceiverDaemon
from inkface.sender.wire import make_encoder

FPS = 30.0


def _daemon(renderer: object, **kwargs: object) -> ReceiverDaemon:
    return null_daemon(renderer, FPS, **kwargs)  # type: ignore[return-value]


@contextmanager
def _socket() -> Iterator[socket.socket]:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    try:
        yield sock
    finally:
        sock.close()


class _Sender:
    """A real sender's stream from one socket, paced at 30 fps (``send`` some seconds of
    it, pause, send more: the same stream goes on)."""

    def __init__(self, sock: socket.socket, to: tuple[str, int]) -> None:
        self.sock, self.to = sock, to
        self.port = int(sock.getsockname()[1])
        self.encoder = make_encoder(FPS, "ours", None, clock=time.time)
        self.params = truth_recording(seconds=10.0).parameters()
        self.frames = 0
        self.last: bytes = b""

    def send(self, seconds: float) -> None:
        start = time.monotonic()
        for i in range(int(seconds * FPS)):
            time.sleep(max(0.0, start + i / FPS - time.monotonic()))
            values = self.params[self.frames % len(self.params)]
            for data in self.encoder.encode(values, True, time.time())[1]:
                self.sock.sendto(data, self.to)
                self.last = data
            self.frames += 1


def test_a_stranger_that_sends_first_loses_the_face_to_the_sender_that_keeps_going(
    renderer_factory: object,
) -> None:
    # was: the stranger's burst locked the receiver and every datagram of the real
    # sender was foreign for relock_s (3 s) after it: none of its 60 frames was shown
    daemon = _daemon(renderer_factory(), idle_exit_s=0.5)  # type: ignore[operator]
    address = daemon.address
    assert address is not None
    with _socket() as stranger_sock, _socket() as real_sock:
        stranger, real = _Sender(stranger_sock, address), _Sender(real_sock, address)

        def drive() -> None:
            stranger.send(0.1)  # three valid datagrams (two of them keys), then silence
            real.send(2.0)

        stats = run_receiver(daemon, during=drive)
    assert stats["peer"] == f"127.0.0.1:{real.port}"
    assert stats["lock_changes"] == 1
    assert stats["foreign"] <= 30  # the real sender's first second at most


def test_one_datagram_during_a_pause_does_not_take_the_face(renderer_factory: object) -> None:
    # was: after relock_s of silence, the first datagram of anybody took over, and the
    # real sender was foreign when it came back
    daemon = _daemon(renderer_factory(), duration_s=2.6, relock_s=1.0)  # type: ignore[operator]
    address = daemon.address
    assert address is not None
    with _socket() as stranger_sock, _socket() as real_sock:
        stranger, real = _Sender(stranger_sock, address), _Sender(real_sock, address)

        def drive() -> None:
            real.send(0.5)
            time.sleep(1.2)  # the sender pauses (a camera hiccup)
            stranger.encoder.encode(real.params[0], True, time.time())  # its first key...
            stranger.sock.sendto(
                stranger.encoder.encode(real.params[1], True, time.time())[1][0], address
            )
            time.sleep(0.1)
            real.send(0.5)  # ... and the real sender goes on

        stats = run_receiver(daemon, during=drive)
    assert stats["peer"] == f"127.0.0.1:{real.port}"
    assert stats["lock_changes"] == 0 and stats["foreign"] == 1
    assert stats["frames_decoded"] == 30 and stats["lost"] == 0


def test_a_forged_datagram_from_the_senders_address_costs_no_frames(
    renderer_factory: object,
) -> None:
    # was: one 3-byte datagram 60 sequence numbers ahead was taken for a gap: 60 frames
    # counted lost, the real datagrams after it refused as late, a negative latency
    daemon = _daemon(renderer_factory(), idle_exit_s=0.5)  # type: ignore[operator]
    address = daemon.address
    assert address is not None
    with _socket() as sock:
        real = _Sender(sock, address)

        def drive() -> None:
            real.send(1.0)
            seq = (decode_datagram(real.last).seq + 60) % 128
            sock.sendto(encode_datagram(Datagram(seq, (HeldFrame(),) * 8)), address)
            real.send(1.0)

        stats = run_receiver(daemon, during=drive)
    assert stats["frames_decoded"] == 60 and stats["lost"] == 0
    assert stats["implausible"] == 1 and stats["late"] == 0
    assert stats["latency_ms_p50"] >= 0  # type: ignore[operator]


_FLOODER = """
import os, random, socket, sys, time
target, count, seconds = (sys.argv[1], int(sys.argv[2])), int(sys.argv[3]), float(sys.argv[4])
rng = random.Random(1)
junk = [bytes([rng.choice((0x40, 0x44, rng.randrange(256)))]) + os.urandom(rng.randrange(2, 40))
        for _ in range(64)]
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
sock.bind(("127.0.0.1", 0))
sent, end = 0, time.monotonic() + seconds
while sent < count and time.monotonic() < end:
    for data in junk:
        try:
            sock.sendto(data, target)
        except OSError:
            pass
    sent += len(junk)
print(sent)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="a Linux kernel socket filter")
def test_a_flood_from_another_port_does_not_starve_the_stream(renderer_factory: object) -> None:
    # was: the reader took at most a quarter of each frame period and the kernel's default
    # buffer held a few milliseconds of the flood: the kernel dropped most of the real
    # datagrams before anything read them (11-43 % decoded at 66-100 k/s)
    daemon = _daemon(renderer_factory(), idle_exit_s=0.5)  # type: ignore[operator]
    address = daemon.address
    assert address is not None
    flood: dict[str, int] = {}
    with _socket() as sock:
        real = _Sender(sock, address)

        def drive() -> None:
            real.send(0.3)  # the real sender holds the face when the flood begins
            flooder = subprocess.Popen(
                [sys.executable, "-c", _FLOODER, *map(str, address), "400000", "2.5"],
                stdout=subprocess.PIPE,
                text=True,
            )
            sender = threading.Thread(target=real.send, args=(2.5,))
            sender.start()
            flood["sent"] = int(flooder.communicate(timeout=30)[0])
            sender.join()

        stats = run_receiver(daemon, during=drive)
    sent = real.frames
    print(f"flood: {flood['sent']} junk datagrams, {sent} frames sent; stats {stats}")
    assert flood["sent"] > 50_000
    assert stats["frames_decoded"] >= 0.9 * sent
    assert stats["lock_changes"] == 0 and stats["peer"] == f"127.0.0.1:{real.port}"
    assert stats["floods"] >= 1 and stats["kernel_filter_s"] > 0  # type: ignore[operator]


@pytest.mark.parametrize(
    ("host", "key", "fmt", "warns"),
    [
        ("0.0.0.0", None, "ours", True),
        ("192.168.1.20", None, "ours", True),
        ("::", None, "ours", True),
        ("127.0.0.1", None, "ours", False),
        ("::1", None, "ours", False),
        ("0.0.0.0", b"k" * 16, "ours", False),
        ("0.0.0.0", b"k" * 16, "osf", True),  # a key does not cover OpenSeeFace packets
    ],
)
def test_listening_beyond_loopback_without_a_key_warns(
    host: str, key: bytes | None, fmt: str, warns: bool
) -> None:
    warning = cmd_receive.listen_warning((host, 5005), key, fmt)
    assert (warning is not None) == warns
    if warning is not None:
        assert "--key-file" in warning or "--peer" in warning


def test_receive_prints_the_warning_at_start(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture, artset_path: object
) -> None:
    class Daemon:  # stands for the real one: the warning comes before anything runs
        def __init__(self, config: ReceiverConfig) -> None:
            self.address = config.listen

        def run(self) -> dict[str, object]:
            return {}

        def stop(self, at: float | None = None) -> None:
            pass

    monkeypatch.setattr(cmd_receive, "ReceiverDaemon", Daemon)
    from inkface import cli

    argv = ["receive", "--listen", "0.0.0.0:0", "--artset", str(artset_path), "--sink", "null"]
    assert cli.main(argv) == 0
    assert any("without --key-file" in r.getMessage() for r in caplog.records)
