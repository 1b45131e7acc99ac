"""``inkface bench room [--faces N] [--publishers M] --json``: a room through real NATS.

A real embedded nats-server (``inkface.rooms``); N participants, each a real tracked
recording (the shared clips, DATA/video/*.mp4, tracked once and cached; else the
built-in sample) played in real time by its own ``sender.room.RoomPublisher`` (threads
of this process), into one receiver (``receiver.room.RoomDaemon``: NATS thread,
sessions, playout, the GL grid at 1280x720, null sink) in this process; plus M
simulated publishers on other rooms (a child process, 30 datagram-sized messages a
second each, over M/100 connections) counted by a subscriber in another child.

Prints {"faces", "render_fps", "render_ms_p50", "render_ms_p95",
"decoded_fraction_min", "latency_ms_p95", "publishers", "server_msgs_per_s",
"server_cpu_percent"}; with --verbose-json the per-participant figures too.
``decoded_fraction_min``: the least, over participants, of frames decoded / frames
sent; ``latency_ms_p95``: the worst participant's (sender capture to decode, one clock);
``server_msgs_per_s``: the server's messages in + out per second (``/varz``) over the
run; ``server_cpu_percent``: its CPU time over the run / wall time (100 = one core);
``publisher_loss``: 1 - received / sent of the simulated publishers.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path
from typing import Any

from inkface._options import add_data_dir

__all__ = ["configure", "run", "run_room"]

KEYS = (
    "faces",
    "render_fps",
    "render_ms_p50",
    "render_ms_p95",
    "decoded_fraction_min",
    "latency_ms_p95",
    "publishers",
    "server_msgs_per_s",
    "server_cpu_percent",
)
CLIPS = ("liveportrait_d3", "liveportrait_d9", "liveportrait_d11", "liveportrait_d0")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--faces", type=int, default=8, help="participants in the room (8)")
    parser.add_argument(
        "--publishers", type=int, default=0, help="simulated publishers on other rooms (0)"
    )
    parser.add_argument("--seconds", type=float, default=10.0, help="stream length (10 s)")
    parser.add_argument("--size", default="1280x720", help="grid size (1280x720)")
    add_data_dir(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--verbose-json", action="store_true", help="also per participant")


def _recordings(count: int, data_dir: Path | None, seconds: float) -> list[Any]:
    from inkface.bench.link import tracked_recording
    from inkface.protocol import Recording
    from inkface.shared_data import find_shared_data

    data = find_shared_data(data_dir)
    found = [data / "video" / f"{c}.mp4" for c in CLIPS] if data else []
    videos: list[Path | None] = [v for v in found if v.is_file()] or [None]
    out = []
    for index in range(count):
        rec = tracked_recording(videos[index % len(videos)])
        keep = min(len(rec), max(2, round(seconds * rec.fps)))
        out.append(Recording(rec.fps, rec.codes[:keep], rec.tracked[:keep], rec.metadata))
    return out


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _varz(port: int) -> dict[str, Any]:
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/varz", timeout=2) as reply:
        data: dict[str, Any] = json.loads(reply.read())
        return data


def _sim(kind: str, url: str, count: int, seconds: float) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "inkface.bench._room_sim", kind, url, str(count), str(seconds)],
        stdout=subprocess.PIPE,
        text=True,
    )


def _players(recordings: list[Any], url: str, folder: Path) -> list[subprocess.Popen[bytes]]:
    """A real ``inkface play --room`` process per recording."""
    from inkface.protocol import write_recording

    procs = []
    for index, recording in enumerate(recordings):
        path = folder / f"p{index}.ifp"
        write_recording(path, recording)
        command = [sys.executable, "-m", "inkface", "play", str(path), "--room", "bench"]
        procs.append(subprocess.Popen([*command, "--server", url, "--name", f"p{index}"]))
    return procs


def run_room(
    faces: int, publishers: int, seconds: float, size: tuple[int, int], data_dir: Path | None
) -> dict[str, Any]:
    """Run the benchmark; the figures (see the module docstring)."""
    from inkface.receiver.room import RoomDaemon, RoomReceiverConfig
    from inkface.rooms import EmbeddedServer, ServerConfig, free_port

    recordings = _recordings(faces, data_dir, seconds)
    monitor = free_port()
    with EmbeddedServer(ServerConfig(listen=("127.0.0.1", 0), monitor_port=monitor)) as server:
        config = RoomReceiverConfig(
            room="bench",
            servers=(server.url,),
            sink="null",
            size=size,
            max_faces=max(1, faces),
            duration_s=seconds + 3.0,
        )
        daemon = RoomDaemon(config)
        sub = _sim("sub", server.url, publishers, seconds + 2.0) if publishers else None
        if sub is not None:
            assert sub.stdout is not None
            sub.stdout.readline()  # ready
        pub = _sim("pub", server.url, publishers, seconds) if publishers else None
        render = threading.Thread(target=daemon.run, daemon=True)
        render.start()
        time.sleep(1.0)
        cpu0, varz0, t0 = _cpu_s(server.process.pid), _varz(monitor), time.monotonic()
        with tempfile.TemporaryDirectory(prefix="inkface-bench-room-") as folder:
            players = _players(recordings, server.url, Path(folder))
            for proc in players:
                proc.wait()
        cpu1, varz1, t1 = _cpu_s(server.process.pid), _varz(monitor), time.monotonic()
        time.sleep(0.5)
        daemon.stop()
        render.join(10)
        sim = _finish(pub, sub)
    stats = daemon.snapshot()
    figures = stats["participants"]
    fractions = [
        figures.get(f"p{i}", {}).get("frames_decoded", 0) / max(1, len(r))
        for i, r in enumerate(recordings)
    ]
    msgs = (varz1["in_msgs"] + varz1["out_msgs"]) - (varz0["in_msgs"] + varz0["out_msgs"])
    result = {
        "faces": faces,
        "render_fps": _render_fps(daemon, t0, t1),
        "render_ms_p50": stats["render_ms_p50"],
        "render_ms_p95": stats["render_ms_p95"],
        "decoded_fraction_min": round(min(fractions), 4) if fractions else None,
        "latency_ms_p95": stats["latency_ms_p95"],
        "publishers": publishers,
        "server_msgs_per_s": round(msgs / (t1 - t0), 1),
        "server_cpu_percent": round(100 * (cpu1 - cpu0) / (t1 - t0), 1),
        **sim,
        "participants": figures,
    }
    return result


def _render_fps(daemon: Any, t0: float, t1: float) -> float:
    times = daemon.render_times
    inside = [t for t in times if t0 <= t <= t1]
    return round(len(inside) / max(1e-9, t1 - t0), 2)


def _finish(pub: Any, sub: Any) -> dict[str, Any]:
    if pub is None or sub is None:
        return {}
    sent = json.loads(pub.communicate(timeout=60)[0].strip().splitlines()[-1])["sent"]
    received = json.loads(sub.communicate(timeout=60)[0].strip().splitlines()[-1])["received"]
    return {
        "publisher_msgs_sent": sent,
        "publisher_msgs_received": received,
        "publisher_loss": round(1 - received / max(1, sent), 6),
    }


def run(args: argparse.Namespace) -> int:
    from inkface.receiver.sinks import parse_size

    result = run_room(
        args.faces, args.publishers, args.seconds, parse_size(args.size), args.data_dir
    )
    shown = (
        result if args.verbose_json else {k: v for k, v in result.items() if k != "participants"}
    )
    if args.json or args.verbose_json:
        print(json.dumps(shown))
    else:
        print(
            f"{result['faces']} faces: {result['render_fps']} fps, render p50 "
            f"{result['render_ms_p50']} ms, decoded >= {result['decoded_fraction_min']}, "
            f"latency p95 {result['latency_ms_p95']} ms; {result['publishers']} publishers, "
            f"server {result['server_msgs_per_s']} msg/s at {result['server_cpu_percent']} % CPU"
        )
    return 0
