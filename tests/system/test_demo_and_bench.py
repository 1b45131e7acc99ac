"""`inkface demo` end to end (on a short sample), and `inkface bench link`."""

from __future__ import annotations

import json
from pathlib import Path

import av
import pytest
from syshelpers import truth_recording

from receiver import cli
from receiver.bench_link import run_link

BENCH_KEYS = {
    "baud",
    "fps",
    "frames_sent",
    "frames_delivered",
    "delivered_fps",
    "latency_ms_p50",
    "latency_ms_p95",
    "payload_bits_per_s",
    "max_queue_ms",
    "param_error_max",
}


def test_demo_writes_a_side_by_side_video(
    tmp_path: Path,
    short_video: Path,
    artset_path: Path,
    system_cache: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    out = tmp_path / "demo.mp4"
    code = cli.main(
        [
            "demo",
            "--source",
            str(short_video),
            "--artset",
            str(artset_path),
            "--out",
            str(out),
            "--json",
        ]
    )
    assert code == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["out"] == str(out) and stats["source_frames"] == 75
    # real time: a frame the tracker can't keep up with is dropped (and counted), not queued
    assert stats["frames_sent"] + stats["dropped_by_sender"] == 75
    assert stats["frames_decoded"] == stats["frames_sent"] >= 60
    assert stats["tracked_fraction"] > 0.8
    with av.open(str(out)) as container:
        stream = container.streams.video[0]
        assert (stream.width, stream.height) == (1280, 480)
        frames = sum(1 for _ in container.decode(video=0))
    assert frames == stats["video_frames"] >= 60


def test_link_bench_delivers_a_stream_through_2400_baud() -> None:
    result = run_link(truth_recording(seconds=2.0), baud=2400, fps=30)
    assert set(result) >= BENCH_KEYS
    assert result["frames_sent"] == result["frames_delivered"] == 60
    assert result["payload_bits_per_s"] < 2400
    assert result["param_error_max"] < 0.01  # quantisation only
    assert result["code_error_max"] == 0
    assert result["view_error_codes_mean"] is not None  # what the viewer sees vs the face


def test_link_bench_cli_json(
    tmp_path: Path, truth_ifp: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = cli.main(
        [
            "bench",
            "link",
            "--baud",
            "800",
            "--fps",
            "10",
            "--input",
            str(truth_ifp),
            "--seconds",
            "1.5",
            "--json",
        ]
    )
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result) >= BENCH_KEYS
    assert result["fps"] == 10 and result["frames_sent"] == 15 == result["frames_delivered"]


@pytest.mark.slow
@pytest.mark.parametrize(("baud", "fps"), [(2400, 30), (800, 10)])
def test_link_targets_on_a_real_tracked_stream(baud: int, fps: int) -> None:
    """The issue's targets: every frame delivered, the queue not growing, p95 <= 100 ms."""
    from receiver.bench_link import tracked_recording

    result = run_link(tracked_recording(), baud=baud, fps=fps)
    print(json.dumps(result))
    assert result["frames_delivered"] == result["frames_sent"]
    assert not result["queue_growing"]
    assert result["latency_ms_p95"] <= 100
