"""``inkface bench room [--faces N] [--publishers M] --json``: a room through real NATS.

A real embedded nats-server (``inkface.rooms``); N participants ``p0..``, each a real
tracked recording (the shared clips, DATA/video/*.mp4, tracked once and cached; else the
built-in sample), played in real time by one child process (``_room_sim play``: a
``sender.room.RoomPublisher`` and its own NATS connection per participant, as ``inkface
play --room`` has, without N Python interpreters: those cost most of a core at 8
faces), into one receiver (``receiver.room.RoomDaemon``: NATS thread, sessions,
playout, the GL grid at 1280x720, null sink) in this process; plus M simulated
publishers on other rooms (a child process, 30 datagram-sized messages a second each,
over M/100 connections) counted by a subscriber in another child.

The players connect and announce themselves before anything is measured, then all start
at once. The render figures are taken over the window from the moment every face had
its first frame decoded to the first moment one of them had its last (``window_s``):
the grid holds all N faces throughout it.

Prints {"faces", "render_fps", "render_ms_p50", "render_ms_p95",
"decoded_fraction_min", "latency_ms_p95", "publishers", "server_msgs_per_s",
"server_cpu_percent"} and "window_s", "frames_sent", "cpu_percent" ({"receiver",
"players", "server", "publishers"}: CPU time over the run / wall time, 100 = one core;
the receiver's includes llvmpipe's threads); with --verbose-json the per-participant
figures too. ``decoded_fraction_min``: the least, over participants, of frames decoded
/ frames in its recording; ``latency_ms_p95``: the worst participant's (sender capture
to decode, one clock); ``server_msgs_per_s``: the server's messages in + out per second
(``/varz``) over the run; ``publisher_loss``: 1 - received / sent of the simulated
publishers.
"""

from __future__ import annotations

import argparse
import contextlib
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
from inkface.protocol import InkfaceError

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
ROOM = "bench"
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


def _sim(kind: str, *args: object) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "inkface.bench._room_sim", kind, *map(str, args)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )


def _players(recordings: list[Any], url: str, folder: Path) -> subprocess.Popen[str]:
    """One process playing every recording into the room (``_room_sim play``), each
    participant on its own connection; returned once all are connected."""
    from inkface.protocol import write_recording

    for index, recording in enumerate(recordings):
        write_recording(folder / f"p{index}.ifp", recording)
    proc = _sim("play", url, ROOM, folder, len(recordings))
    assert proc.stdout is not None
    if not proc.stdout.readline():
        raise InkfaceError(f"the room's players did not start (exit {proc.wait()})")
    return proc


def _wait(condition: Any, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


class _Cpu:
    """CPU per cent (100 = one core) of this process (the receiver: render loop,
    llvmpipe's threads, the NATS thread) and of the children named, from now to
    ``percent()``."""

    def __init__(self, pids: dict[str, int]) -> None:
        self.pids = pids
        self.start = self._now()
        self.t0 = time.monotonic()

    def _now(self) -> dict[str, float]:
        now = {"receiver": _cpu_s(os.getpid())}
        for name, pid in self.pids.items():
            with contextlib.suppress(OSError):
                now[name] = _cpu_s(pid)
        return now

    def percent(self) -> dict[str, float]:
        end, wall = self._now(), max(1e-9, time.monotonic() - self.t0)
        return {k: round(100 * (end[k] - self.start[k]) / wall, 1) for k in end if k in self.start}


def run_room(
    faces: int, publishers: int, seconds: float, size: tuple[int, int], data_dir: Path | None
) -> dict[str, Any]:
    """Run the benchmark; the figures (see the module docstring)."""
    from inkface.receiver.room import RoomDaemon, RoomReceiverConfig
    from inkface.rooms import EmbeddedServer, ServerConfig, free_port

    recordings = _recordings(faces, data_dir, seconds)
    monitor = free_port()
    with (
        EmbeddedServer(ServerConfig(listen=("127.0.0.1", 0), monitor_port=monitor)) as server,
        tempfile.TemporaryDirectory(prefix="inkface-bench-room-") as folder,
    ):
        config = RoomReceiverConfig(
            room=ROOM,
            servers=(server.url,),
            sink="null",
            size=size,
            max_faces=max(1, faces),
            duration_s=seconds + 90.0,
        )
        daemon = RoomDaemon(config)
        render = threading.Thread(target=daemon.run, daemon=True)
        render.start()
        _wait(lambda: daemon.rendered > 0, 30.0)
        players = _players(recordings, server.url, Path(folder)) if faces else None
        sub = _sim("sub", server.url, publishers, seconds + 3.0) if publishers else None
        if sub is not None:
            assert sub.stdout is not None
            sub.stdout.readline()  # subscribed
        pids = {"server": server.process.pid}
        if players is not None:
            pids["players"] = players.pid
        time.sleep(0.5)  # the players' joins are in
        pub = _sim("pub", server.url, publishers, seconds) if publishers else None
        if pub is not None:
            pids["publishers"] = pub.pid
        varz0, cpu, t0 = _varz(monitor), _Cpu(pids), time.monotonic()
        if players is not None:
            assert players.stdin is not None
            players.stdin.write("go\n")
            players.stdin.flush()
            played = json.loads(players.communicate(timeout=seconds + 60)[0].splitlines()[-1])
        else:
            time.sleep(seconds)
            played = {"sent": []}
        cpu_percent, varz1, t1 = cpu.percent(), _varz(monitor), time.monotonic()
        if "cpu_s" in played:  # the players' own count: they have exited by now
            cpu_percent["players"] = round(100 * played["cpu_s"] / max(1e-9, t1 - t0), 1)
        _wait(lambda: not daemon.input.participants, 3.0)  # the leaves are in
        daemon.stop()
        render.join(10)
        sim = _finish(pub, sub)
    stats = daemon.snapshot()
    figures = stats["participants"]
    window = _window(daemon.input.decode_spans(), faces, (t0, t1))
    inside = [
        ms
        for t, ms in zip(daemon.render_times, daemon.render_ms, strict=False)
        if window[0] <= t <= window[1]
    ]
    fractions = [
        figures.get(f"p{i}", {}).get("frames_decoded", 0) / max(1, len(r))
        for i, r in enumerate(recordings)
    ]
    msgs = (varz1["in_msgs"] + varz1["out_msgs"]) - (varz0["in_msgs"] + varz0["out_msgs"])
    return {
        "faces": faces,
        "render_fps": round(len(inside) / max(1e-9, window[1] - window[0]), 2),
        "render_ms_p50": _pct(inside, 50),
        "render_ms_p95": _pct(inside, 95),
        "decoded_fraction_min": round(min(fractions), 4) if fractions else None,
        "latency_ms_p95": stats["latency_ms_p95"],
        "publishers": publishers,
        "server_msgs_per_s": round(msgs / (t1 - t0), 1),
        "server_cpu_percent": cpu_percent.get("server"),
        "window_s": round(window[1] - window[0], 3),
        "frames_sent": sum(played["sent"]),
        "cpu_percent": cpu_percent,
        **sim,
        "participants": figures,
    }


def _window(
    spans: dict[str, tuple[float, float]], faces: int, fallback: tuple[float, float]
) -> tuple[float, float]:
    """From the moment every face had its first frame decoded to the first moment one
    of them had its last: the span in which the grid holds all of them."""
    if faces == 0 or len(spans) < faces:
        return fallback
    start = max(first for first, _ in spans.values())
    end = min(last for _, last in spans.values())
    return (start, end) if end > start else fallback


def _pct(values: list[float], q: float) -> float | None:
    import numpy as np

    return round(float(np.percentile(values, q)), 3) if values else None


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
