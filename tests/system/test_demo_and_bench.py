"""`inkface demo` end to end (on a short sample), and `inkface bench link`."""

from __future__ import annotations

import json
from pathlib import Path

import av
import numpy as np
import pytest
from syshelpers import truth_recording

from inkface import cli
from inkface.bench.link import run_link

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
    system_cache: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    out = tmp_path / "demo.mp4"
    code = cli.main(
        ["demo", "--source", str(short_video), "--artset", "ink", "--out", str(out), "--json"]
    )
    assert code == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["out"] == str(out) and stats["source_frames"] == 75
    # real time: a frame the tracker can't keep up with is dropped (and counted), not queued
    assert stats["tracker_frames"] + stats["dropped_by_sender"] == 75
    assert stats["frames_decoded"] == stats["frames_sent"] >= 60
    assert stats["tracked_fraction"] > 0.8  # of the frames the tracker ran on
    with av.open(str(out)) as container:
        stream = container.streams.video[0]
        assert (stream.width, stream.height) == (1280, 480)
        cartoons = [f.to_ndarray(format="rgb24")[:, 640:] for f in container.decode(video=0)]
    # as long as the source, frame for frame, whatever the receiver managed to render
    assert len(cartoons) == stats["video_frames"] == 75
    # the cartoon follows the face: it changes through the clip, not one frozen drawing
    changes = [
        float(np.abs(a.astype(np.int16) - b.astype(np.int16)).mean())
        for a, b in zip(cartoons[10::5], cartoons[15::5], strict=False)
    ]
    assert sum(change > 0.2 for change in changes) >= len(changes) // 2


def test_demo_summary_is_text_for_a_person(
    tmp_path: Path, short_video: Path, system_cache: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "demo.mp4"
    assert cli.main(["demo", "--source", str(short_video), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert text.startswith(f"inkface demo: wrote {out} (2.5 s, 75 frames")
    assert "frames received" in text and "face to cartoon" in text
    assert "{" not in text  # the JSON is behind --json


def test_demo_fails_when_nothing_arrived_and_warns_when_much_was_lost(
    caplog: pytest.LogCaptureFixture,
) -> None:
    from inkface.commands.demo import DemoError, _check_delivery

    with pytest.raises(DemoError, match="decoded none of the 75 frames sent to it"):
        _check_delivery({"frames_decoded": 0, "datagrams": 0}, 75)
    with caplog.at_level("WARNING"):
        _check_delivery({"frames_decoded": 60}, 75)
    assert "15 of the 75 frames sent (20 %) never reached the receiver" in caplog.text
    caplog.clear()
    with caplog.at_level("WARNING"):
        _check_delivery({"frames_decoded": 70}, 75)
    assert caplog.text == ""


def test_link_bench_delivers_a_stream_through_2400_baud() -> None:
    result = run_link(truth_recording(seconds=2.0), baud=2400, fps=30)
    assert set(result) >= BENCH_KEYS
    assert result["frames_sent"] == result["frames_delivered"] == 60
    assert result["payload_bits_per_s"] < 2400
    # quantisation only, unless the sender's loop woke late and two frames met on the line
    # (a busy machine): then the rate control coarsens a frame or two, by a few codes
    assert result["frames_coarsened"] <= 6
    assert result["param_error_max"] < (0.01 if result["frames_coarsened"] == 0 else 0.1)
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
    from inkface.bench.link import tracked_recording

    result = run_link(tracked_recording(), baud=baud, fps=fps)
    print(json.dumps(result))
    assert result["frames_delivered"] == result["frames_sent"]
    assert not result["queue_growing"]
    assert result["latency_ms_p95"] <= 100
