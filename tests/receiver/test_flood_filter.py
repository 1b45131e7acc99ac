"""The receiver socket's flood mode: the kernel filter (real sockets on loopback) and when
it is on (``FloodGuard``), and the flood benchmark's bounds."""

from __future__ import annotations

import random
import socket
import sys
from collections.abc import Iterator

import pytest

from inkface.bench.flood import _junk, flood
from inkface.receiver._flood import FloodConfig, FloodGuard
from inkface.receiver.udp import FilterSpec, attach_filter, detach_filter, filter_program

linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="SO_ATTACH_FILTER")


@pytest.fixture()
def sockets() -> Iterator[list[socket.socket]]:
    made = []
    for _ in range(3):
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(0.2)
        made.append(sock)
    yield made
    for sock in made:
        sock.close()


def _received(sock: socket.socket) -> list[bytes]:
    out = []
    try:
        while True:
            out.append(sock.recv(2048))
    except TimeoutError:
        return out


@linux
def test_the_filter_lets_only_the_given_source_through(sockets: list[socket.socket]) -> None:
    receiver, sender, stranger = sockets
    port = sender.getsockname()[1]
    assert attach_filter(receiver, FilterSpec((("127.0.0.1", port),)))
    for sock, data in ((sender, b"\x40a"), (stranger, b"\x40b"), (sender, b"\x80c")):
        sock.sendto(data, receiver.getsockname())
    assert _received(receiver) == [b"\x40a", b"\x80c"]  # no header check: junk counts
    detach_filter(receiver)
    stranger.sendto(b"\x40d", receiver.getsockname())
    assert _received(receiver) == [b"\x40d"]


@linux
def test_with_a_key_the_filter_also_wants_the_auth_flag(sockets: list[socket.socket]) -> None:
    receiver, sender, _ = sockets
    spec = FilterSpec((("127.0.0.1", None),), (0xE8, 0x48), 3)
    assert attach_filter(receiver, spec)
    for data in (b"\x48\x00\x01", b"\x40\x00\x01", b"\x48\x00", b"\x58\x00\x01", b"\xc8\x00\x01"):
        sender.sendto(data, receiver.getsockname())
    assert _received(receiver) == [b"\x48\x00\x01", b"\x58\x00\x01"]  # kinds 0 and 1 (FAP)


def test_filter_programs_jump_forward_only() -> None:
    spec = FilterSpec(tuple((f"127.0.0.{i}", 5000 + i) for i in range(8)), (0xE0, 0x40), 3)
    for family in (socket.AF_INET, socket.AF_INET6):
        program = filter_program(spec, family)
        assert program[-1] == (0x06, 0, 0, 0)  # ends with "drop"
        assert all(0 <= jt < 256 and 0 <= jf < 256 for _, jt, jf, _ in program)


def test_flood_mode_starts_at_the_threshold_and_ends_after_a_quiet_probe(
    sockets: list[socket.socket],
) -> None:
    guard = FloodGuard(sockets[0], FloodConfig(threshold=100, probe_s=1.0))
    assert not guard.read(99, 0.0) and not guard.filtering
    assert guard.read(1, 0.01) and guard.filtering and guard.floods == 1
    guard.window(0.033, exhausted=True)
    assert guard.filtering
    guard.window(1.02, exhausted=False)  # a probe: the filter comes off for a period
    assert guard.flooded and not guard.filtering
    assert guard.read(150, 1.03) and guard.filtering  # still flooded: back on at once
    guard.window(2.1, exhausted=False)
    guard.window(2.15, exhausted=False)  # a quiet probe period: the flood is over
    assert not guard.flooded and guard.floods == 1


def test_the_flooder_goes_to_loopback_only() -> None:
    with pytest.raises(ValueError, match="loopback only"):
        flood(("192.0.2.1", 9), 1000.0, 10, 1.0, [b"x"])


def test_keyed_junk_carries_the_auth_flag() -> None:
    for kind in ("random", "header", "valid", "mix"):
        junk = _junk(kind, True, random.Random(1))
        assert len(junk) >= 256
        if kind in ("header", "valid"):
            assert all(data[0] & 0x08 for data in junk)


@pytest.mark.slow
def test_bench_flood_prints_its_figures(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from inkface import cli

    argv = ["bench", "flood", "--rate", "20000", "--seconds", "3", "--flood-after", "0.5"]
    assert cli.main([*argv, "--json"]) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in ("flood_rate", "legit_sent", "legit_decoded", "decoded_fraction"):
        assert key in report
    assert report["legit_sent"] == 90 and report["flood_sent"] > 10_000
    assert report["decoded_fraction"] >= 0.9 and report["lock_changes"] == 0
