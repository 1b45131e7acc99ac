"""``inkface bench flood``: the live receiver under a flood of junk datagrams.

A real stream (the sample video's own parameters, or ``--input REC.ifp``) is played by a
real ``inkface play`` process over loopback UDP into a real receiver (this process: input
thread, sender lock, playout, GL renderer, null sink) while another process floods the
same port from another loopback port at ``--rate`` datagrams per second. The flood is
bounded in count and time (``rate x`` its length: from ``--flood-after`` s into the
stream, or that long before it when negative, until the stream's end) and goes to
127.0.0.1 only. Its datagrams are a mix of random
bytes, random bodies behind a v1 header, and well-formed datagrams of a stream of its own
sent as fast as they go (``--junk``); with ``--key-file`` both sides use the key and the
junk carries the auth flag with a random tag.

Prints {"flood_rate", "flood_sent", "flood_rate_achieved", "legit_sent", "legit_decoded",
"decoded_fraction", "render_fps", "render_fps_flood", "lock_changes", ...}:
``legit_sent`` counts the frames ``inkface play`` sent, ``legit_decoded`` the frames of
that stream the receiver decoded, ``render_fps`` the whole run's render rate and
``render_fps_flood`` the rate while the flood was on; ``lock_changes`` how often the
face changed hands (0: the flood never took it). ``--runs N`` repeats the run and
reports the median of each figure (and every run under "runs"). ``targets`` says
whether the issue's targets held: decoded_fraction >= 0.9, render_fps >= 28 (during the
flood) and lock_changes == 0.
"""

from __future__ import annotations

import argparse
import contextlib
import ipaddress
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from inkface._options import add_artset, add_key_file

__all__ = ["configure", "run", "run_flood"]

_SIZE = (640, 480)
_TAIL_S = 0.5  # after the player and the flooder are done: the last frames play out
_BURST = 64  # the flooder sends this many, then sleeps until the rate allows more
_MAX_FLOOD = 5_000_000  # datagrams, whatever the rate and length


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--rate", type=float, default=100_000.0, help="junk datagrams per second (0: none)"
    )
    add_key_file(parser, help="pre-shared key, both sides")
    parser.add_argument("--seconds", type=float, default=8.0, help="length of the stream")
    parser.add_argument(
        "--input", type=Path, metavar="REC.ifp", help="a recording (default: the sample truth)"
    )
    parser.add_argument(
        "--junk", choices=("mix", "random", "header", "valid"), default="mix", help="flood content"
    )
    parser.add_argument(
        "--flood-after",
        type=float,
        default=1.0,
        metavar="S",
        help="the flood starts S s into the stream (negative: S s before it)",
    )
    parser.add_argument(
        "--rcvbuf", type=int, metavar="BYTES", help="ask for this socket receive buffer"
    )
    parser.add_argument(
        "--no-kernel-filter",
        action="store_true",
        help="never install the kernel filter (to compare: the reader's budget alone)",
    )
    add_artset(parser, default="ink", help="art set (default ink)")
    parser.add_argument("--runs", type=int, default=1, help="repeat and report medians")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


# ------------------------------------------------------------------ the flooder process


def _junk(kind: str, key: bool, rng: random.Random) -> list[bytes]:
    """256 flood datagrams of ``kind``; with ``key`` they carry the auth flag."""
    from inkface.protocol import SenderSession, SenderSessionConfig

    auth = 0x08 if key else 0
    random_bytes = [rng.randbytes(rng.randrange(3, 61)) for _ in range(256)]
    header = [
        bytes([0x40 | auth | rng.choice((0, 0x04)), rng.randrange(256)])
        + rng.randbytes(rng.randrange(1, 30))
        for _ in range(256)
    ]
    session = SenderSession(SenderSessionConfig(stream_id=rng.randrange(256), key_interval=8))
    valid: list[bytes] = []
    while len(valid) < 256:
        codes = [rng.randrange(256) for _ in range(10)]
        for data in session.push(codes, True, time.time()):
            valid.append(data + rng.randbytes(4) if key else data)
    if key:  # the flag set: the tag is a random guess
        valid = [bytes([data[0] | 0x08]) + data[1:] for data in valid]
    chosen = {"random": random_bytes, "header": header, "valid": valid}.get(kind)
    if chosen is not None:
        return chosen
    mix = random_bytes[:86] + header[:85] + valid[:85]
    rng.shuffle(mix)
    return mix


def flood(
    target: tuple[str, int],
    rate: float,
    count: int,
    seconds: float,
    junk: list[bytes],
    bound: list[int] | None = None,
) -> int:
    """Send ``junk`` round and round to ``target`` (loopback only) at ``rate`` datagrams/s,
    at most ``count`` of them and for at most ``seconds``; the number sent. The source
    port it used is appended to ``bound``."""
    import socket

    if not ipaddress.ip_address(target[0]).is_loopback:
        raise ValueError(f"the flood goes to loopback only, not {target[0]}")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    if bound is not None:
        bound.append(int(sock.getsockname()[1]))
    sent, start = 0, time.monotonic()
    end = start + seconds
    count = min(count, _MAX_FLOOD)
    while sent < count:
        now = time.monotonic()
        if now >= end:
            break
        ahead = start + sent / rate - now
        if ahead > 0:
            time.sleep(ahead)
        for data in junk[sent % len(junk) : sent % len(junk) + _BURST]:
            with contextlib.suppress(OSError):  # a full buffer: counted, the flood goes on
                sock.sendto(data, target)
            sent += 1
    sock.close()
    return sent


def _flood_main() -> None:
    host, port, rate, count, seconds, kind, key = sys.argv[1:8]
    junk = _junk(kind, key == "1", random.Random(22))
    start, bound = time.monotonic(), list[int]()
    sent = flood((host, int(port)), float(rate), int(count), float(seconds), junk, bound)
    print(json.dumps({"sent": sent, "seconds": time.monotonic() - start, "port": bound[0]}))


# ------------------------------------------------------------------ one run


def _recording(path: Path | None, seconds: float) -> Any:
    from inkface import sample_video
    from inkface.protocol import Recording, read_recording

    if path is not None:
        recording = read_recording(path)
        keep = max(2, int(round(seconds * recording.fps)))
        return Recording(
            recording.fps, recording.codes[:keep], recording.tracked[:keep], recording.metadata
        )
    import numpy as np

    params = np.array([sample_video.truth(i / 30.0) for i in range(int(seconds * 30))])
    return Recording.from_parameters(30.0, params, metadata={"source": "sample truth"})


def _python(*args: str) -> list[str]:
    return [sys.executable, *args]


def run_flood(
    rate: float,
    key_file: Path | None = None,
    seconds: float = 8.0,
    input_path: Path | None = None,
    junk: str = "mix",
    flood_after: float = 1.0,
    rcvbuf: int | None = None,
    artset: str = "ink",
    kernel_filter: bool = True,
) -> dict[str, Any]:
    """Run the benchmark once; the figures as a dict (see the module docstring)."""
    from inkface._addr import read_key
    from inkface.protocol import write_recording
    from inkface.receiver.daemon import ReceiverConfig, ReceiverDaemon, make_renderer

    recording = _recording(input_path, seconds)
    length = len(recording) / recording.fps
    key = read_key(key_file)
    renders: list[float] = []
    with tempfile.TemporaryDirectory(prefix="inkface-bench-flood-") as folder:
        rec_path = Path(folder) / "stream.ifp"
        write_recording(rec_path, recording)
        renderer: Any = make_renderer(artset, _SIZE)
        config = ReceiverConfig(
            artset=artset,
            sink="null",
            listen=("127.0.0.1", 0),
            size=_SIZE,
            key=key,
            duration_s=length + 60.0,  # a safety net: drive() stops it
        )
        daemon = ReceiverDaemon(
            config, renderer=renderer, on_render=lambda _f, _e: renders.append(time.monotonic())
        )
        network = daemon.network
        assert network is not None
        network.flood.supported = kernel_filter
        if rcvbuf is not None:
            from inkface.receiver.udp import set_receive_buffer

            network.receive_buffer = set_receive_buffer(network.sock, rcvbuf)
        address = network.address
        side: dict[str, Any] = {}

        def start_flood() -> subprocess.Popen[str]:
            side["flood_start"] = time.monotonic()
            worker = "from inkface.bench.flood import _flood_main; _flood_main()"
            seconds = length - flood_after  # until the stream's end
            args = [address[0], str(address[1]), str(rate), str(int(rate * seconds)), str(seconds)]
            args += [junk, "1" if key is not None else "0"]
            return subprocess.Popen(_python("-c", worker, *args), stdout=subprocess.PIPE, text=True)

        def drive() -> None:
            time.sleep(0.3)  # the receiver's warm-up render
            flooder = start_flood() if rate > 0 and flood_after < 0 else None
            time.sleep(max(0.0, -flood_after))  # a flood that comes first: it is on by now
            command = _python("-m", "inkface.cli", "play", str(rec_path))
            command += ["--to", f"{address[0]}:{address[1]}"]
            if key_file is not None:
                command += ["--key-file", str(key_file)]
            player = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            side["play_start"] = time.monotonic()
            if rate > 0 and flood_after >= 0:
                time.sleep(flood_after)
                flooder = start_flood()
            side["err"] = player.communicate(timeout=length + 120)[1]
            side["code"] = player.returncode
            side["play_end"] = time.monotonic()
            if flooder is not None:
                side["flood"] = json.loads(flooder.communicate(timeout=60)[0])
                side["flood_end"] = time.monotonic()
            # not --idle-exit: with the kernel filter on, nothing may arrive for a while
            time.sleep(_TAIL_S)
            daemon.stop()

        thread = threading.Thread(target=drive, daemon=True)
        thread.start()
        cpu = time.process_time()
        result = daemon.run()  # GL contexts belong to the thread that made them: here
        side["cpu_s"] = time.process_time() - cpu
        side["input_cpu_s"] = sum(daemon.stats.input_cpu_ms) / 1000.0
        side["held_decoded"] = network.session.current.counters.frames_decoded
        thread.join(timeout=length + 60)
        renderer.release()
    if side.get("code") != 0:
        message = side.get("err", b"did not finish").decode(errors="replace").strip()
        raise RuntimeError(f"inkface play failed: {message}")
    report = _report(result, side, renders, rate=rate, legit_sent=len(recording), key=key)
    report["kernel_filter"] = kernel_filter
    return report


def _report(
    stats: dict[str, Any],
    side: dict[str, Any],
    renders: list[float],
    *,
    rate: float,
    legit_sent: int,
    key: bytes | None,
) -> dict[str, Any]:
    flood = side.get("flood", {"sent": 0, "seconds": 0.0, "port": None})
    # the frames of the stream that holds the face at the end, unless that is the flood
    flood_holds = stats.get("peer") == f"127.0.0.1:{flood['port']}"
    decoded = 0 if flood_holds else int(side["held_decoded"])
    during = _rate(renders, side["flood_start"], side["flood_end"]) if "flood" in side else None
    stream = _rate(renders, side["play_start"], side["play_end"])
    return {
        "flood_rate": rate,
        "flood_sent": flood["sent"],
        "flood_rate_achieved": round(flood["sent"] / max(flood["seconds"], 1e-9)),
        "key": key is not None,
        "legit_sent": legit_sent,
        "legit_decoded": decoded,
        "decoded_fraction": round(decoded / max(legit_sent, 1), 4),
        "render_fps": stats.get("render_fps"),
        "render_fps_stream": stream,
        "render_fps_flood": during,
        "render_ms_p50": stats.get("render_ms_p50"),
        "render_ms_p95": stats.get("render_ms_p95"),
        "lock_changes": stats.get("lock_changes", 0),
        "flood_holds_the_face": flood_holds,
        "frames_decoded_all": stats.get("frames_decoded"),
        "lost": stats.get("lost"),
        "datagrams_read": stats.get("datagrams"),
        "foreign": stats.get("foreign"),
        "malformed": stats.get("malformed"),
        "implausible": stats.get("implausible"),
        "floods": stats.get("floods"),
        "kernel_filter_s": stats.get("kernel_filter_s"),
        "receive_buffer_bytes": stats.get("receive_buffer_bytes"),
        "input_delay_ms_max": stats.get("input_delay_ms_max"),
        "input_backlog_max": stats.get("input_backlog_max"),
        "display_latency_ms_p50": stats.get("display_latency_ms_p50"),
        "display_latency_ms_p95": stats.get("display_latency_ms_p95"),
        "dropped_ticks": stats.get("dropped_ticks"),
        "degraded": stats.get("degraded"),
        "degrade_changes": stats.get("degrade_changes"),
        "receiver_cpu_s": round(side["cpu_s"], 3),
        "input_cpu_s": round(side["input_cpu_s"], 3),
        "cpus": os.cpu_count(),
        "load_average": round(os.getloadavg()[0], 2),
    }


def _rate(times: list[float], start: float, end: float) -> float:
    """Renders per second between ``start`` and ``end`` (monotonic)."""
    inside = [t for t in times if start <= t <= end]
    return round(max(len(inside) - 1, 0) / max(end - start, 1e-9), 2)


def _median_report(runs: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = dict(runs[0])
    for name, value in runs[0].items():
        values = [r[name] for r in runs]
        if isinstance(value, int | float) and not isinstance(value, bool) and None not in values:
            out[name] = statistics.median(values)
    out["runs"] = runs
    return out


def _targets(report: dict[str, Any]) -> dict[str, bool]:
    fps = report["render_fps_flood"]
    if fps is None:  # no flood: the stream's
        fps = report["render_fps_stream"]
    return {
        "decoded_fraction": report["decoded_fraction"] >= 0.9,
        "render_fps": fps >= 28.0,
        "lock_changes": report["lock_changes"] == 0,
    }


def run(args: argparse.Namespace) -> int:
    runs = [
        run_flood(
            args.rate,
            args.key_file,
            args.seconds,
            args.input,
            args.junk,
            args.flood_after,
            args.rcvbuf,
            args.artset,
            kernel_filter=not args.no_kernel_filter,
        )
        for _ in range(max(1, args.runs))
    ]
    report = runs[0] if len(runs) == 1 else _median_report(runs)
    report["targets"] = _targets(report)
    if not args.json:
        held = all(report["targets"].values())
        print(
            f"bench flood: {report['flood_rate']:g} junk/s ({report['flood_rate_achieved']} "
            f"achieved), key {'yes' if report['key'] else 'no'}: decoded "
            f"{report['legit_decoded']}/{report['legit_sent']} "
            f"({report['decoded_fraction']:.1%}), render {report['render_fps']} fps "
            f"({report['render_fps_flood']} in the flood), lock changes "
            f"{report['lock_changes']}; targets {'met' if held else 'MISSED'}"
        )
    print(json.dumps(report))
    return 0
