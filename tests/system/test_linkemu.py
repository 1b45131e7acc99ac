"""The link emulator: the sans-IO schedule with made-up times, and the real UDP relay."""

from __future__ import annotations

import socket
import sys
import time

import pytest

from inkface.bench.linkemu import (
    LinkConfig,
    LinkModel,
    LinkRelay,
    enable_timestamps,
    receive_stamped,
)


def _drain(model: LinkModel, until: float) -> list[tuple[float, bytes]]:
    out = []
    while (deadline := model.next_deadline()) is not None and deadline <= until:
        out.extend((deadline, d) for d in model.poll(deadline))
    return out


def test_serialisation_delay_is_bits_over_baud() -> None:
    model = LinkModel(LinkConfig(baud=2400))
    model.offer(bytes(30), 1.0)  # 240 bits at 2400 bit/s = 100 ms
    assert model.next_deadline() == pytest.approx(1.1)
    assert model.poll(1.0999) == []
    assert model.poll(1.1) == [bytes(30)]


def test_headers_counted_only_when_asked() -> None:
    assert LinkModel(LinkConfig(count_headers=False)).bits(bytes(10)) == 80
    assert LinkModel(LinkConfig(count_headers=True)).bits(bytes(10)) == 80 + 224


def test_back_to_back_datagrams_queue_in_order() -> None:
    model = LinkModel(LinkConfig(baud=800))
    for i in range(5):
        model.offer(bytes([i]) * 10, 0.0)  # 80 bits = 100 ms each
    out = _drain(model, 10.0)
    assert [d[0] for _, d in out] == [0, 1, 2, 3, 4]
    assert [round(t, 6) for t, _ in out] == [0.1, 0.2, 0.3, 0.4, 0.5]
    assert model.stats.max_queue_s == pytest.approx(0.4)


def test_a_stream_below_capacity_does_not_queue() -> None:
    model = LinkModel(LinkConfig(baud=2400))
    for k in range(300):  # 60 bits every 1/30 s = 1800 bit/s
        model.offer(bytes(7), k / 30)  # 7 bytes = 56 bits
    assert model.stats.max_queue_s == 0.0


def test_tail_drop_beyond_max_queue() -> None:
    model = LinkModel(LinkConfig(baud=80, max_queue_s=0.5))  # 10 bytes = 1 s each
    for _ in range(3):
        model.offer(bytes(10), 0.0)
    assert model.stats.queue_dropped == 2


def test_loss_jitter_reorder_duplicate_are_seeded() -> None:
    config = LinkConfig(baud=1e9, loss=0.2, jitter_s=0.05, reorder=0.1, duplicate=0.1, seed=7)

    def run() -> list[bytes]:
        model = LinkModel(config)
        for k in range(2000):
            model.offer(k.to_bytes(2, "big"), k / 30)
        return [d for _, d in _drain(model, 1e6)]

    first, second = run(), run()
    assert first == second
    model = LinkModel(config)
    for k in range(2000):
        model.offer(k.to_bytes(2, "big"), k / 30)
    out = [int.from_bytes(d, "big") for _, d in _drain(model, 1e6)]
    s = model.stats
    assert 0.17 < s.lost / 2000 < 0.23
    assert s.duplicated > 100 and len(out) == 2000 - s.lost + s.duplicated
    assert out != sorted(out)  # reordered


def test_relay_forwards_through_real_sockets() -> None:
    receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiver.bind(("127.0.0.1", 0))
    receiver.settimeout(2.0)
    with LinkRelay(receiver.getsockname(), LinkConfig(baud=2400)) as relay:
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        start = time.monotonic()
        for i in range(3):
            sender.sendto(bytes([i]) * 30, relay.address)  # 100 ms each on the line
        got = []
        for _ in range(3):
            data, source = receiver.recvfrom(100)
            got.append(data[0])
        elapsed = time.monotonic() - start
        assert source == relay.source_address
        sender.close()
    receiver.close()
    assert got == [0, 1, 2]
    assert 0.28 < elapsed < 0.6
    assert relay.stats().offered == 3 and relay.stats().delivered == 3


def _pair() -> tuple[socket.socket, socket.socket]:
    receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiver.bind(("127.0.0.1", 0))
    receiver.setblocking(False)
    return receiver, socket.socket(socket.AF_INET, socket.SOCK_DGRAM)


def _until_stamped(receiver: socket.socket) -> None:
    """Linux turns receive timestamps on for the whole stack in deferred work: until it has
    run, a datagram is stamped when it is read. Wait for that (at most 2 s)."""
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for _ in range(100):
        probe.sendto(b"probe", receiver.getsockname())
        time.sleep(0.02)
        _, arrived = receive_stamped(receiver)
        if time.monotonic() - arrived >= 0.015:
            break
    probe.close()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="SO_TIMESTAMPNS is Linux's")
def test_a_datagram_is_stamped_when_it_came_not_when_it_was_read() -> None:
    receiver, sender = _pair()
    assert enable_timestamps(receiver)
    _until_stamped(receiver)
    sent = time.monotonic()
    sender.sendto(b"x", receiver.getsockname())
    time.sleep(0.15)  # the reader wakes late
    data, arrived = receive_stamped(receiver)
    read = time.monotonic()
    assert data == b"x"
    assert sent - 0.01 <= arrived <= sent + 0.1 and read - arrived >= 0.14
    with pytest.raises(BlockingIOError):
        receive_stamped(receiver)
    receiver.close()
    sender.close()


def test_without_stamps_a_datagram_arrives_when_read() -> None:
    receiver, sender = _pair()
    sender.sendto(b"y", receiver.getsockname())
    time.sleep(0.05)
    before = time.monotonic()
    data, arrived = receive_stamped(receiver)
    assert data == b"y" and arrived >= before
    receiver.close()
    sender.close()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="SO_TIMESTAMPNS is Linux's")
def test_the_bench_far_end_puts_a_datagram_on_the_line_when_it_was_sent() -> None:
    """The far end's thread reads two 21-byte key datagrams 300 ms late: on an 800-baud
    line they leave 210 and 420 ms after they were sent, not after they were read, and
    each frame is decoded when its datagram has left the line, never before."""
    from inkface.bench._link_far import _Receiver
    from inkface.protocol import SenderSession, SenderSessionConfig

    far = _Receiver(LinkConfig(baud=800), None)
    _until_stamped(far.sock)
    session = SenderSession(SenderSessionConfig(fps=10, startup_keys=2))
    keys = [d for i in range(2) for d in session.push((100,) * 10, True, i / 10)]
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent, sent_wall = time.monotonic(), time.time()
    for data in keys:
        sender.sendto(data, far.sock.getsockname())
    reading = time.monotonic() + 0.3
    time.sleep(0.3)  # the thread wakes late
    far._offer()
    first = far.line.next_deadline()
    assert [len(d) for d in keys] == [21, 21] and far.line.stats.offered == 2
    assert first is not None and sent + 0.2 <= first <= reading - 0.3 + 0.22  # not read + 0.21
    far._deliver()
    assert all(far.arrivals[clock] >= sent_wall + 0.21 * (clock + 1) for clock in far.frames)
    time.sleep(max(0.0, first - time.monotonic()))
    far._deliver()
    assert 0 in far.frames and far.late[0] >= 0.0
    sender.close()
    far.sock.close()


def test_the_bench_far_end_waits_on_two_cpus_where_it_can() -> None:
    import os

    from inkface.bench._link_far import _cpus

    cpus = _cpus(2)
    allowed = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else set()
    if len(allowed) >= 2:
        assert len(set(cpus)) == 2 and set(cpus) <= allowed  # type: ignore[arg-type]
    else:
        assert cpus == [None, None]
