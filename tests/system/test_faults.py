"""Faults over real sockets on 127.0.0.1: an impaired link, and a flood of junk datagrams."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from syshelpers import null_daemon, run_receiver, truth_recording

from inkface.bench.linkemu import LinkConfig, LinkRelay
from inkface.commands.play import play_udp
from inkface.protocol import ReceiverSession
from inkface.receiver.daemon import ReceiverDaemon

FPS = 30.0


def _daemon(renderer: object, **kwargs: object) -> ReceiverDaemon:
    return null_daemon(renderer, FPS, **kwargs)  # type: ignore[return-value]


def _record(
    daemon: ReceiverDaemon,
) -> tuple[list[tuple[float, str, float, float]], list[tuple[float, int]]]:
    """(render time, state, media time, playout delay) per rendered frame; (arrival, clock)
    per decoded frame."""
    renders: list[tuple[float, str, float, float]] = []
    decoded: list[tuple[float, int]] = []
    daemon._on_render = lambda _frame, e: renders.append(
        (time.monotonic(), e.state, e.media_time, daemon.playout.delay_s)
    )
    net = daemon.network
    assert net is not None
    original = net._frame

    def frame(event: object, mono: float) -> None:
        decoded.append((mono, event.clock))  # type: ignore[attr-defined]
        original(event, mono)  # type: ignore[arg-type]

    net._frame = frame  # type: ignore[method-assign]
    return renders, decoded


def test_impaired_link_keeps_render_rate_and_recovers_live(renderer_factory: object) -> None:
    daemon = _daemon(renderer_factory(), idle_exit_s=0.6)  # type: ignore[operator]
    renders, decoded = _record(daemon)
    address = daemon.address
    assert address is not None
    clean = LinkConfig(baud=1e6, seed=3)
    impaired = LinkConfig(
        baud=1e6, loss=0.2, reorder=0.1, reorder_s=0.04, duplicate=0.1, jitter_s=0.05, seed=3
    )
    relay = LinkRelay(address, clean).start()
    phases: dict[str, float] = {}

    def drive() -> None:
        sender = threading.Thread(
            target=play_udp, args=(truth_recording(seconds=5.0), relay.address)
        )
        sender.start()
        time.sleep(1.0)
        phases["impaired"] = time.monotonic()
        relay.configure(impaired)
        time.sleep(2.5)
        relay.configure(clean)
        phases["clean"] = time.monotonic()
        sender.join()

    try:
        stats = run_receiver(daemon, during=drive)
    finally:
        relay.close()
    link = relay.stats()
    assert link.lost > 0 and link.duplicated > 0 and link.reordered > 0
    t_imp, t_clean = phases["impaired"], phases["clean"]
    during = [r for r in renders if t_imp <= r[0] < t_clean]
    assert len(during) >= 0.9 * FPS * (t_clean - t_imp), "render rate fell under impairment"
    assert len({round(r[2], 3) for r in during}) > 20, "the face froze under impairment"
    # decoding goes on through the losses (approximate until refreshed or repaired): the
    # face is live, not held, for most of the impairment
    states = {state: sum(r[1] == state for r in during) / len(during) for _, state, _, _ in during}
    live = states.get("live", 0.0) + states.get("interpolated", 0.0)
    assert live > 0.6, f"under impairment the face was live or interpolated only {states}"
    # after the loss ends (+ what was still in flight: jitter and reordering), the first
    # frame decoded is on screen within one render period once the jitter allowance that
    # the playout adapted to under the 50 ms of jitter has passed
    settle = t_clean + impaired.jitter_s + impaired.reorder_s
    first_time, first_clock = next((t, c) for t, c in decoded if t > settle)
    shown = [r for r in renders if r[0] >= first_time]
    assert shown, "nothing rendered after the loss ended"
    on_time = [r for r in shown if r[2] >= first_clock / FPS - 1e-6 and r[1] == "live"]
    allowance = shown[0][3]
    # counted from the first render after the decode: a stall of this (shared, 2-core)
    # machine between the two delays both and is not the playout's doing
    assert on_time and on_time[0][0] - shown[0][0] <= allowance + 1.0 / FPS + 0.035
    rate = len(during) / (t_clean - t_imp)
    print(
        f"impairment: {link.lost} lost, {link.duplicated} duplicated, {link.reordered} reordered;"
        f" rendered {rate:.1f} fps under impairment, states {states}; first decode"
        f" after the loss {first_time - t_clean:.3f} s after it ended; on screen"
        f" {on_time[0][0] - first_time:.3f} s later (jitter allowance {allowance:.3f} s);"
        f" stats {stats}"
    )


_SENDER = """
import os, socket, sys, time
import numpy as np
from inkface.sender.wire import make_encoder
from syshelpers import truth_recording
target, seconds = (sys.argv[1], int(sys.argv[2])), float(sys.argv[3])
junk_on = sys.argv[4] == "junk"
rec = truth_recording(seconds=seconds)
encoder = make_encoder(30.0, "ours", None, clock=time.time)
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
junk = [os.urandom(n) for n in (3, 9, 12, 24, 60, 200, 1000)] * 4
start, sent = time.monotonic(), 0
for i, (values, tracked) in enumerate(zip(rec.parameters(), rec.tracked)):
    for data in encoder.encode(values, bool(tracked), time.time())[1]:
        sock.sendto(data, target)
    # junk from the sender's own address (what a spoofer or a broken sender sends):
    # it goes through the session's decoder, not the cheap "foreign" check
    # up to 1680 junk datagrams per frame period (~50k/s, about 2,000 times the real
    # stream's rate): a flood the receiver must shrug off, capped so that on a 2-core
    # machine the flooder itself doesn't take the receiver's CPU away
    budget = 60
    while time.monotonic() < start + (i + 1) / 30:
        if junk_on and budget:
            budget -= 1
            for data in junk:
                try:
                    sock.sendto(data, target)
                except OSError:
                    pass
            sent += len(junk)
        else:
            time.sleep(0.001)
print(sent)
"""


def _render_rate(renderer: object, junk: bool) -> tuple[float, dict[str, object], int]:
    import os
    from pathlib import Path

    daemon = _daemon(renderer, idle_exit_s=0.5)
    renders, _ = _record(daemon)
    address = daemon.address
    assert address is not None
    env = dict(
        os.environ,
        PYTHONPATH=os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")]),
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", _SENDER, *map(str, address), "2.0", "junk" if junk else "clean"],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    stats = run_receiver(daemon, during=lambda: proc.wait(timeout=60))
    sent = int(proc.communicate(timeout=20)[0])
    times = [r[0] for r in renders if r[1] != "neutral"]  # from the first frame on
    rate = (len(times) - 1) / (times[-1] - times[0])
    return rate, stats, sent


def test_junk_flood_does_not_stall_rendering(renderer_factory: object) -> None:
    renderer = renderer_factory()  # type: ignore[operator]
    base, base_stats, _ = _render_rate(renderer, junk=False)
    flooded, stats, sent = _render_rate(renderer, junk=True)
    print(
        f"flood: {sent} junk datagrams sent, {stats['datagrams']} read,"
        f" {stats['malformed']} malformed; render {base:.1f} fps -> {flooded:.1f} fps;"
        f" frames decoded {base_stats['frames_decoded']} ->"
        f" {stats['frames_decoded']}; longest input slice {stats['input_ms_max']} ms"
        f" ({stats['input_cpu_ms_max']} ms CPU)"
    )
    assert sent > 10_000
    assert stats["malformed"] > 5000  # type: ignore[operator]
    assert flooded >= 0.9 * base


def test_work_per_junk_datagram_is_bounded() -> None:
    rng = np.random.default_rng(5)
    junk = [rng.bytes(int(n)) for n in rng.integers(0, 1400, 20_000)]
    session = ReceiverSession()
    start = time.perf_counter()
    for i, data in enumerate(junk):
        session.receive_datagram(data, i * 1e-4)
    per = (time.perf_counter() - start) / len(junk) * 1e6
    print(f"junk: {per:.1f} us per datagram through ReceiverSession")
    assert per < 200


def test_a_stats_file_that_cannot_be_written_is_a_warning_not_the_end(
    renderer_factory: object, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """Issue 22: the stats file's folder goes away mid-run (as a full disk would fail
    it): one warning, and the session goes on to decode its stream."""
    import shutil
    import socket

    from inkface.protocol import SenderSession, SenderSessionConfig

    folder = tmp_path / "stats"
    folder.mkdir()
    renderer = renderer_factory()  # type: ignore[operator]
    daemon = _daemon(renderer, stats_json=folder / "stats.json", idle_exit_s=0.5)
    address = daemon.address
    assert address is not None

    def send() -> None:
        session = SenderSession(SenderSessionConfig(fps=FPS))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            for i in range(45):
                if i == 10:
                    shutil.rmtree(folder)
                for data in session.push([128] * 10, True, time.time()):
                    sock.sendto(data, address)
                time.sleep(1 / FPS)

    with caplog.at_level("WARNING"):
        stats = run_receiver(daemon, during=send)
    assert stats["frames_decoded"] == 45
    warnings = [r for r in caplog.records if "the session goes on" in r.getMessage()]
    assert len(warnings) == 1
