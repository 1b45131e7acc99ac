"""The live receiver on a busy machine (issue 14): beside busy-loop processes and with a
renderer made slower on purpose, it decodes every datagram, its latency stays bounded and
does not grow, and its video file keeps real time. Counts and bounds, not exact times."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
from syshelpers import truth_recording

from inkface.bench.receive import hogs, latency_growth_ms, run_receive
from inkface.protocol import write_recording

SECONDS = 4.0


@pytest.fixture(scope="module")
def stream_ifp(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("under-load") / "stream.ifp"
    write_recording(path, truth_recording(seconds=SECONDS))
    return path


def test_a_slow_renderer_beside_busy_processes_loses_nothing_and_does_not_fall_behind(
    stream_ifp: Path, system_cache: Path
) -> None:
    # 100 ms of extra sleep per frame: the receiver can render at most ~9 fps of 30, as the
    # old loop did when it starved its socket (it decoded 16 of 354 frames then)
    report = run_receive(2, "mp4", 100.0, "ink", stream_ifp)
    frames = int(SECONDS * 30)
    assert report["frames_sent"] == report["frames_decoded"] == frames
    render_ms = report["render_ms_p50"]
    assert render_ms >= 100.0
    assert report["display_latency_ms_p95"] <= 300.0 + 2 * render_ms
    assert report["latency_growth_ms"] <= 100.0
    assert report["degraded"]  # it stepped down, and says so
    assert report["repeated_frames"] > 0  # the file got the newest frame repeated
    assert abs(report["video_seconds"] - report["source_seconds"]) <= 0.3


def test_a_300_ms_frame_loses_no_datagram(stream_ifp: Path, system_cache: Path) -> None:
    """Three hundred milliseconds a frame (nine datagrams arrive during each render):
    every datagram is read and decoded, none is left to the kernel's buffer."""
    report = run_receive(0, "null", 300.0, "ink", stream_ifp, seconds=2.0)
    assert report["frames_sent"] == report["frames_decoded"] == 60
    assert report["lost"] == 0
    assert report["render_fps"] <= 4.0  # it really was that slow


def test_the_real_renderer_beside_busy_processes_keeps_up(
    stream_ifp: Path, system_cache: Path
) -> None:
    report = run_receive(2, "null", 0.0, "ink", stream_ifp)
    assert report["frames_decoded"] == report["frames_sent"]
    assert report["display_latency_ms_p95"] <= 400.0
    assert report["latency_growth_ms"] <= 100.0
    assert report["render_fps"] >= 5.0


def test_receive_daemon_beside_busy_processes_reports_its_live_figures(
    stream_ifp: Path, tmp_path: Path, system_cache: Path
) -> None:
    """The CLI daemon, its stats file and its status line, with two busy processes."""
    stats = tmp_path / "stats.json"
    out = tmp_path / "out.mp4"
    with hogs(2):
        receiver = subprocess.Popen(
            [sys.executable, "-m", "inkface.cli", "receive", "--listen", "127.0.0.1:0"]
            + ["--artset", "ink", "--sink", str(out), "--stats-json", str(stats)]
            + ["--idle-exit", "1", "--duration", "60", "--status"],
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            port = _wait_for_port(receiver, stats)
            play = subprocess.run(
                [sys.executable, "-m", "inkface.cli", "play", str(stream_ifp)]
                + ["--to", f"127.0.0.1:{port}"],
                capture_output=True,
                timeout=60,
                check=False,
            )
            assert play.returncode == 0, play.stderr
            _, err = receiver.communicate(timeout=60)
        finally:
            receiver.kill()
    assert receiver.returncode == 0, err
    figures = json.loads(stats.read_text())
    assert figures["frames_decoded"] == int(SECONDS * 30)
    for key in ("render_fps", "degraded", "repeated_frames", "input_backlog_max"):
        assert key in figures
    assert "render" in err and "degraded" in err and "latency" in err  # the status line
    assert out.stat().st_size > 0


def _wait_for_port(receiver: subprocess.Popen[str], stats: Path) -> int:
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        assert receiver.poll() is None, receiver.stderr.read() if receiver.stderr else ""
        if stats.is_file():
            address = json.loads(stats.read_text()).get("listen")
            if address:
                return int(str(address).rsplit(":", 1)[1])
        time.sleep(0.05)
    raise AssertionError("the receiver never wrote its address into its stats file")


def test_latency_growth_is_the_last_two_seconds_against_the_first() -> None:
    samples = [(t / 10, 50.0 + t) for t in range(100)]  # +10 ms a second over 10 s
    growth = latency_growth_ms(samples)
    assert growth is not None and 75.0 <= growth <= 85.0
    assert latency_growth_ms([(0.0, 1.0)]) is None
