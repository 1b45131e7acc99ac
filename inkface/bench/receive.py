"""``inkface bench receive``: the live receiver on a busy machine.

A real tracked recording (DATA/video/liveportrait_d3.mp4, tracked once and cached, where
DATA is the shared real data: ``--data-dir DIR``, else ``$INKFACE_SHARED_DATA``; or
``--input REC.ifp``; or the built-in sample when no shared data is given) is played by
a real ``inkface play`` process over loopback UDP into a real receiver (this process:
input thread, playout, GL renderer, sink) while ``--hogs N`` busy-loop processes compete
for the CPU. ``--extra-render-ms MS`` adds a sleep to every render, to stand for a slower
machine.

Prints {"hogs", "sink", "extra_render_ms", "frames_sent", "frames_decoded",
"decoded_fraction", "display_latency_ms_p50", "display_latency_ms_p95",
"display_latency_ms_max", "latency_growth_ms", "render_fps", "repeated_frames",
"video_seconds", "source_seconds", ...}. Display latency is each frame's sender
timestamp to the end of the render that shows it (one host, one clock);
``latency_growth_ms`` is the median of the last 2 s minus that of the first 2 s (a
receiver that falls behind shows it there). ``render_fps`` counts the renders while
the stream played. ``video_seconds`` is the length of the mp4 the receiver wrote (read
back with PyAV), ``source_seconds`` that of the recording.
``targets`` says which of the issue's targets held: decoded_fraction 1.0, display p95
<= 150 ms + 2 render times (the median render), growth <= 50 ms, |video - source| <=
0.2 s for an mp4.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from inkface._options import add_artset, add_data_dir

__all__ = ["configure", "hogs", "run", "run_receive"]

DEFAULT_VIDEO = "liveportrait_d3.mp4"
_IDLE_EXIT_S = 1.5  # the receiver stops this long after the last datagram
_SIZE = (640, 480)
_TAIL_S = 0.1  # after the player's last datagram: about one playout delay


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--hogs", type=int, default=0, help="busy-loop processes beside it")
    parser.add_argument("--sink", choices=("null", "mp4"), default="null", help="where frames go")
    parser.add_argument(
        "--extra-render-ms", type=float, default=0.0, metavar="MS", help="sleep added per render"
    )
    add_artset(parser, default="ink", help="art set (default ink)")
    parser.add_argument(
        "--input", type=Path, metavar="REC.ifp", help="a recording (default: a tracked clip)"
    )
    add_data_dir(parser)
    parser.add_argument("--seconds", type=float, help="play only the first S seconds")
    parser.add_argument(
        "--no-degrade", action="store_true", help="keep the full render rate and size"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")


@contextlib.contextmanager
def hogs(count: int) -> Iterator[list[subprocess.Popen[bytes]]]:
    """``count`` busy-loop processes for the duration of the block (always killed)."""
    procs = [
        subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(max(0, count))
    ]
    try:
        yield procs
    finally:
        for proc in procs:
            proc.kill()
        for proc in procs:
            proc.wait()


class SlowRenderer:
    """A renderer with ``extra_ms`` of sleep added to each frame (a slower machine)."""

    def __init__(self, inner: Any, extra_ms: float) -> None:
        self.inner, self.extra_s = inner, extra_ms / 1000.0
        self.size = inner.size

    def render(self, params: npt.NDArray[np.float64], index: int) -> npt.NDArray[np.uint8]:
        frame: npt.NDArray[np.uint8] = self.inner.render(params, index)
        time.sleep(self.extra_s)
        return frame

    def scaled(self, scale: float) -> SlowRenderer:
        return SlowRenderer(self.inner.scaled(scale), self.extra_s * 1000.0)

    def release(self) -> None:
        self.inner.release()


def _recording(path: Path | None, seconds: float | None, data_dir: Path | None) -> Any:
    from inkface.protocol import Recording, read_recording

    if path is not None:
        recording = read_recording(path)
    else:
        from inkface.bench.link import tracked_recording
        from inkface.shared_data import find_shared_data

        data = find_shared_data(data_dir)
        video = None if data is None else data / "video" / DEFAULT_VIDEO
        recording = tracked_recording(video if video is not None and video.is_file() else None)
    if seconds is not None:
        keep = max(2, int(round(seconds * recording.fps)))
        recording = Recording(
            recording.fps, recording.codes[:keep], recording.tracked[:keep], recording.metadata
        )
    return recording


def _video_seconds(path: Path) -> float | None:
    """How long the video plays: its last frame's time plus one frame period (a repeat
    is a longer frame, not another one, so frames are not counted)."""
    import av

    if not path.is_file():
        return None
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        rate = float(stream.average_rate or stream.guessed_rate or 30)
        if stream.codec_context.framerate:
            rate = float(stream.codec_context.framerate)
        starts = [
            float(packet.pts * packet.time_base)
            for packet in container.demux(stream)
            if packet.pts is not None
        ]
    return max(starts) + 1.0 / rate if starts else 0.0


def _stream_render_fps(rendered: list[float], samples: list[tuple[float, float]]) -> float:
    """Frames rendered per second while the stream played (first to last shown frame)."""
    if len(samples) < 2:
        return 0.0
    first, last = samples[0][0], samples[-1][0]
    count = sum(1 for t in rendered if first <= t <= last)
    return round((count - 1) / max(last - first, 1e-9), 2) if count > 1 else 0.0


def latency_growth_ms(samples: list[tuple[float, float]], span: float = 2.0) -> float | None:
    """Median display latency of the last ``span`` s minus that of the first ``span`` s."""
    if len(samples) < 4:
        return None
    first_t, last_t = samples[0][0], samples[-1][0]
    head = [ms for t, ms in samples if t - first_t <= span]
    tail = [ms for t, ms in samples if last_t - t <= span]
    return round(statistics.median(tail) - statistics.median(head), 3)


def _play(recording_path: Path, address: tuple[str, int]) -> subprocess.Popen[bytes]:
    command = [sys.executable, "-m", "inkface.cli", "play", str(recording_path)]
    command += ["--to", f"{address[0]}:{address[1]}"]
    return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def run_receive(
    hog_count: int = 0,
    sink: str = "null",
    extra_render_ms: float = 0.0,
    artset: str = "ink",
    input_path: Path | None = None,
    seconds: float | None = None,
    degrade: bool = True,
    data_dir: Path | None = None,
) -> dict[str, Any]:
    """Run the benchmark once; the figures as a dict (see the module docstring)."""
    from inkface.protocol import write_recording
    from inkface.receiver.daemon import ReceiverConfig, ReceiverDaemon, make_renderer

    recording = _recording(input_path, seconds, data_dir)
    source_seconds = len(recording) / recording.fps
    with tempfile.TemporaryDirectory(prefix="inkface-bench-receive-") as folder:
        rec_path = Path(folder) / "stream.ifp"
        write_recording(rec_path, recording)
        out = Path(folder) / "out.mp4"
        renderer: Any = make_renderer(artset, _SIZE)
        if extra_render_ms > 0:
            renderer = SlowRenderer(renderer, extra_render_ms)
        config = ReceiverConfig(
            artset=artset,
            sink=str(out) if sink == "mp4" else "null",
            listen=("127.0.0.1", 0),
            size=_SIZE,
            idle_exit_s=_IDLE_EXIT_S,
            duration_s=source_seconds + 60.0,
            degrade=degrade,
        )
        daemon = ReceiverDaemon(config, renderer=renderer)
        address = daemon.address
        assert address is not None
        played: dict[str, Any] = {}

        def play_then_stop() -> None:
            time.sleep(0.3)  # the receiver's warm-up render
            player = _play(rec_path, address)
            network = daemon.network
            assert network is not None
            # the session ends a playout delay after the last frame arrived (not when the
            # player's interpreter has finished exiting)
            counters = network.session.counters
            while player.poll() is None and counters.frames_decoded < len(recording):
                time.sleep(0.005)
            time.sleep(_TAIL_S)
            daemon.stop(at=min(network.last_any + _TAIL_S, time.monotonic()))
            played["err"] = player.communicate(timeout=source_seconds + 120)[1]
            played["code"] = player.returncode

        with hogs(hog_count):
            # GL contexts belong to the thread that made them: the receiver runs here
            thread = threading.Thread(target=play_then_stop, daemon=True)
            thread.start()
            result = daemon.run()
            thread.join(timeout=source_seconds + 60)
        renderer.release()
        if played.get("code") != 0:
            message = played.get("err", b"did not finish").decode(errors="replace").strip()
            raise RuntimeError(f"inkface play failed: {message}")
        video_seconds = _video_seconds(out) if sink == "mp4" else None
        samples = list(daemon.stats.display_samples)
        result["render_fps"] = _stream_render_fps(list(daemon.stats.rendered_at), samples)
    return _report(
        result,
        samples,
        hog_count=hog_count,
        sink=sink,
        extra_render_ms=extra_render_ms,
        frames_sent=len(recording),
        source_seconds=source_seconds,
        video_seconds=video_seconds,
    )


def _report(
    stats: dict[str, Any],
    samples: list[tuple[float, float]],
    *,
    hog_count: int,
    sink: str,
    extra_render_ms: float,
    frames_sent: int,
    source_seconds: float,
    video_seconds: float | None,
) -> dict[str, Any]:
    decoded = int(stats.get("frames_decoded", 0))
    render_ms = stats.get("render_ms_p50") or 0.0
    report: dict[str, Any] = {
        "hogs": hog_count,
        "sink": sink,
        "extra_render_ms": extra_render_ms,
        "frames_sent": frames_sent,
        "frames_decoded": decoded,
        "decoded_fraction": round(decoded / max(frames_sent, 1), 4),
        "display_latency_ms_p50": stats.get("display_latency_ms_p50"),
        "display_latency_ms_p95": stats.get("display_latency_ms_p95"),
        "display_latency_ms_max": stats.get("display_latency_ms_max"),
        "latency_growth_ms": latency_growth_ms(samples),
        "render_fps": stats.get("render_fps"),
        "repeated_frames": stats.get("repeated_frames", 0),
        "video_seconds": None if video_seconds is None else round(video_seconds, 3),
        "source_seconds": round(source_seconds, 3),
        "render_ms_p50": render_ms,
        "degraded": stats.get("degraded"),
        "degrade_changes": stats.get("degrade_changes"),
        "dropped_ticks": stats.get("dropped_ticks"),
        "input_backlog_max": stats.get("input_backlog_max"),
        "input_delay_ms_max": stats.get("input_delay_ms_max"),
        "playout_delay_ms": stats.get("playout_delay_ms"),
        "lost": stats.get("lost"),
        "cpus": os.cpu_count(),
    }
    report["targets"] = _targets(report, float(render_ms))
    return report


def _targets(report: dict[str, Any], render_ms: float) -> dict[str, bool]:
    p95 = report["display_latency_ms_p95"]
    growth = report["latency_growth_ms"]
    targets = {
        "decoded_fraction": report["decoded_fraction"] >= 1.0,
        "display_latency_ms_p95": p95 is not None and p95 <= 150.0 + 2.0 * render_ms,
        "latency_growth_ms": growth is not None and growth <= 50.0,
    }
    if report["sink"] == "mp4":
        video = report["video_seconds"]
        targets["video_seconds"] = (
            video is not None and abs(video - report["source_seconds"]) <= 0.2
        )
    return targets


def run(args: argparse.Namespace) -> int:
    report = run_receive(
        args.hogs,
        args.sink,
        args.extra_render_ms,
        args.artset,
        args.input,
        args.seconds,
        degrade=not args.no_degrade,
        data_dir=args.data_dir,
    )
    if args.json:
        print(json.dumps(report))
        return 0
    held = all(report["targets"].values())
    print(
        f"bench receive: hogs {report['hogs']}, sink {report['sink']}, +"
        f"{report['extra_render_ms']:g} ms/render: decoded {report['frames_decoded']}/"
        f"{report['frames_sent']}, display latency p50/p95/max "
        f"{report['display_latency_ms_p50']}/{report['display_latency_ms_p95']}/"
        f"{report['display_latency_ms_max']} ms, growth {report['latency_growth_ms']} ms, "
        f"render {report['render_fps']} fps, repeated {report['repeated_frames']}, video "
        f"{report['video_seconds']} s of {report['source_seconds']} s; targets "
        f"{'met' if held else 'MISSED'}"
    )
    print(json.dumps(report))
    return 0
