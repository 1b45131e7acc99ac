"""``inkface bench link``: a real tracked stream through an emulated slow link.

The stream: the tracker's parameters for the three 30 fps clips of DATA/video (DATA: the
shared real data, ``--data-dir DIR`` or ``$INKFACE_SHARED_DATA``; liveportrait_d3, d18,
d19, the set ``bench bandwidth`` measures), played back to back as one 27 s stream (each
tracked once, cached), or one ``--video``, or ``--input REC.ifp``, or the built-in sample
video when no shared data is given. A long stream matters at 10 fps:
one clip is 118 frames, too few for a 95th percentile that the start-up key datagrams
(two late frames each on an 800-baud line) don't decide alone. The
path: the sender's pipeline (averaging decimation to ``--fps``, SenderSession, rate
control) paced in real time -> UDP on loopback -> the far end, another process: the line
(``inkface.bench.linkemu.LinkModel``: ``--baud`` of UDP payload, serialisation and queueing,
``--loss``, ``--jitter-ms``; each datagram enters it at its kernel receive timestamp) and a
ReceiverSession that wakes when the line delivers (``_bench_link_far``).
Latency is each frame's own capture timestamp at the sender to the moment it is decoded
(one host, one clock): the line's delay plus what the sender's and the receiver's
processes add, scheduling included; ``latency_estimate_ms_*`` is what the receiver itself
can tell from the key datagrams' timestamps (docs/protocol.md 4.4), which also carries the
sender loop's timing jitter (on this 2-core VM a plain 30 Hz sleep loop wakes up to
20-35 ms late). At 800 baud each key datagram (21 bytes, 210 ms) makes two frames late:
itself and the one behind it, 6 of the 273 frames of the default stream (2.2 %).
``frames_over_100ms`` counts frames past the 100 ms target (``_behind_keys``: those;
``_receiver_late``: those the far end's own wake-up made late); ``latency_ms_max`` the
worst.

Prints {"baud", "fps", "frames_sent", "frames_delivered", "delivered_fps",
"latency_ms_p50", "latency_ms_p95", "payload_bits_per_s", "max_queue_ms",
"param_error_max", ...} (``--json``: that object alone). ``view_error_codes_mean`` /
``_p95``: every 10 ms, the newest frame that has arrived against the newest frame captured
(mean |code difference|), which charges late frames and coarsened frames alike.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from inkface._options import add_data_dir, add_key_file
from inkface.bench._link_far import FarEnd, FarEndResult
from inkface.bench.linkemu import LinkConfig, LinkError

__all__ = ["configure", "run", "run_link", "tracked_recording"]

LATENCY_TARGET_MS = 100.0

DEFAULT_VIDEOS = ("liveportrait_d3.mp4", "liveportrait_d18.mp4", "liveportrait_d19.mp4")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--baud", type=float, default=2400.0, help="link rate, bits/s of UDP payload"
    )
    parser.add_argument("--fps", type=int, choices=(30, 15, 10), default=30, help="stream rate")
    parser.add_argument("--loss", type=float, default=0.0, help="datagram loss probability")
    parser.add_argument("--jitter-ms", type=float, default=0.0, help="extra delay, uniform 0..J ms")
    parser.add_argument(
        "--count-headers",
        action="store_true",
        help="count 28 bytes of IPv4+UDP header per datagram against the baud",
    )
    parser.add_argument(
        "--input", type=Path, metavar="REC.ifp", help="a recording instead of tracking"
    )
    parser.add_argument(
        "--video", type=Path, metavar="VIDEO", help="video to track (default: shared data)"
    )
    add_data_dir(parser)
    parser.add_argument("--seconds", type=float, help="stream only the first S seconds")
    parser.add_argument("--frames-per-datagram", type=int, help="default: the sender's choice")
    add_key_file(parser, help="authenticate (adds the tag's bits)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the link's impairments")
    parser.add_argument(
        "--key-interval",
        type=int,
        metavar="N",
        help="frames between key datagrams (default: the sender's: one second, 20 s on an"
        " 800-baud line, where each 21-byte key datagram delays it and the frame after it"
        " past 100 ms)",
    )
    parser.add_argument(
        "--rate-control",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="the sender is told the link's baud and keeps each frame's delay under"
        " max(70 ms, 0.7 frame intervals) by coarsening changes when the line is busy"
        " (default: on)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _shared_videos(data_dir: Path | None) -> list[Path]:
    from inkface.shared_data import find_shared_data

    data = find_shared_data(data_dir)
    if data is None:
        return []
    folder = data / "video"
    return [folder / name for name in DEFAULT_VIDEOS if (folder / name).is_file()]


def tracked_recording(video: Path | None = None, data_dir: Path | None = None) -> Any:
    """The tracker's recording of ``video``; by default the shared clips back to back
    (``data_dir``, else ``$INKFACE_SHARED_DATA``; else the sample video). Each video is
    tracked once and cached."""
    from inkface.protocol import Recording
    from inkface.sample_video import sample_video_path

    if video is not None:
        return _tracked_one(Path(video))
    videos = _shared_videos(data_dir) or [sample_video_path()]
    parts = [_tracked_one(path) for path in videos]
    if len(parts) == 1:
        return parts[0]
    return Recording(
        parts[0].fps,
        np.concatenate([part.codes for part in parts]),
        np.concatenate([part.tracked for part in parts]),
        metadata={"source": " + ".join(str(path) for path in videos), "tool": "inkface bench link"},
    )


def _tracked_one(path: Path) -> Any:
    """The tracker's recording of ``path``, cached under a key of the video file (path,
    size, time) and of the tracker (``tracker_fingerprint``: inkface's version and the
    tracker's code)."""
    from inkface.protocol import Recording, cache_dir, read_recording, write_recording
    from inkface.tracking import track_video, tracker_fingerprint

    stat = path.stat()
    key = hashlib.sha256(
        f"{path.resolve()}|{stat.st_size}|{stat.st_mtime_ns}|{tracker_fingerprint()}".encode()
    ).hexdigest()[:16]
    cached = cache_dir("bench-link") / f"{path.stem}-{key}.ifp"
    if cached.is_file():
        return read_recording(cached)
    video = track_video(path)
    recording = Recording.from_parameters(
        video.fps,
        video.parameters(),
        video.tracked,
        metadata={"source": str(path), "tool": "inkface bench link"},
    )
    cached.parent.mkdir(parents=True, exist_ok=True)
    write_recording(cached, recording)
    return recording


def _pct(values: list[float], q: float) -> float | None:
    return round(float(np.percentile(values, q)), 2) if values else None


def run_link(
    recording: Any,
    baud: float = 2400.0,
    fps: int = 30,
    loss: float = 0.0,
    jitter_ms: float = 0.0,
    seconds: float | None = None,
    count_headers: bool = False,
    frames_per_datagram: int | None = None,
    key: bytes | None = None,
    seed: int = 0,
    rate_control: bool = True,
    key_interval: int | None = None,
) -> dict[str, Any]:
    """Stream ``recording`` through the emulated link; the benchmark's figures."""
    from inkface.protocol import dequantise
    from inkface.sender.wire import make_decimator, make_encoder

    factor = max(1, int(round(recording.fps / fps)))
    stream_fps = recording.fps / factor
    link = LinkConfig(
        baud=baud, count_headers=count_headers, loss=loss, jitter_s=jitter_ms / 1000.0, seed=seed
    )
    decimator = make_decimator(factor)
    encoder = make_encoder(
        stream_fps,
        "ours",
        key,
        per_datagram=frames_per_datagram,
        keys=key_interval,
        clock=time.time,
        link_baud=baud if rate_control else None,
    )
    far = FarEnd(link, key)
    try:
        sent = _stream(recording, seconds, decimator, encoder, far.address)
        seen = far.finish(len(sent.codes))
    finally:
        far.close()
    result = _figures(seen, sent, baud, stream_fps, dequantise, link)
    result.update(_view_error(seen, sent.times, sent.values))
    rate = getattr(encoder, "rate", None)
    result["rate_control"] = rate is not None
    result["frames_coarsened"] = rate.coarsened if rate is not None else 0
    session = getattr(encoder, "session", None)
    result["key_interval"] = session.config.key_interval if session is not None else None
    return result


@dataclass
class _Sent:
    """What the sender sent, frame by frame (index = frame clock)."""

    codes: list[Any] = field(default_factory=list)
    values: list[Any] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    payload: int = 0
    duration: float = 0.0
    behind_keys: set[int] = field(default_factory=set)
    """Frames of key datagrams and of the datagram right after each (on a slow line both
    wait for the key's 21 bytes)."""
    _unsent: list[int] = field(default_factory=list)
    _after_key: bool = False

    def frame(self, codes: Any, values: Any, when: float) -> None:
        self._unsent.append(len(self.codes))
        self.codes.append(codes)
        self.values.append(values)
        self.times.append(when)

    def datagrams(self, datagrams: list[bytes]) -> None:
        from inkface.protocol import split_datagram

        for data in datagrams:
            self.payload += len(data)
            key = split_datagram(data).header.key
            if key or self._after_key:
                self.behind_keys.update(self._unsent)
            self._after_key, self._unsent = key, []


def _stream(
    recording: Any, seconds: float | None, decimator: Any, encoder: Any, to: tuple[str, int]
) -> _Sent:
    """Play ``recording`` in real time through ``decimator`` and ``encoder`` to ``to``."""
    params = recording.parameters()
    count = len(params) if seconds is None else min(len(params), int(seconds * recording.fps))
    sent = _Sent()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    start = time.monotonic()
    try:
        for i in range(count):
            delay = start + i / recording.fps - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            tracked = bool(recording.tracked[i])
            for values, ok, when in decimator.push(
                params[i] if tracked else None, tracked, time.time()
            ):
                codes, datagrams = encoder.encode(values, ok, when)
                sent.frame(codes, values if ok else None, when)
                for data in datagrams:
                    sock.sendto(data, to)
                sent.datagrams(datagrams)
        datagrams = encoder.flush(time.time())
        for data in datagrams:
            sock.sendto(data, to)
        sent.datagrams(datagrams)
        sent.duration = time.monotonic() - start
    finally:
        sock.close()
    return sent


def _figures(
    seen: FarEndResult,
    sent: _Sent,
    baud: float,
    fps: float,
    dequantise: Any,
    link: LinkConfig,
) -> dict[str, Any]:
    duration, stats = sent.duration, seen.link
    return {
        "baud": baud,
        "fps": round(fps, 3),
        "frames_sent": len(sent.codes),
        "frames_delivered": len(seen.frames),
        "delivered_fps": round(len(seen.frames) / duration, 2) if duration > 0 else None,
        **_latency(seen, sent),
        "payload_bits_per_s": round(8 * sent.payload / duration, 1) if duration > 0 else None,
        "max_queue_ms": round(stats.max_queue_s * 1000, 2),
        **_accuracy(seen, sent, dequantise),
        **_queue_trend(stats.queue_delays_s),
        "datagrams": stats.offered,
        "link_lost": stats.lost,
        "receiver_lost": seen.counters["lost"],
        "receiver_approximate": seen.counters["approximate"],
        "receiver_repaired": seen.counters["repaired"],
        "loss": link.loss,
        "jitter_ms": link.jitter_s * 1000,
        "count_headers": link.count_headers,
        "duration_s": round(duration, 2),
    }


def _latency(seen: FarEndResult, sent: _Sent) -> dict[str, Any]:
    """Each frame's own capture timestamp to its decoding (one host, one clock); the
    receiver's estimate (from the last key datagram's timestamp and the nominal rate,
    docs/protocol.md 4.4) also carries the sender loop's jitter, and is reported beside.
    Of the frames over 100 ms, ``_behind_keys`` are a key datagram's or the next one's
    (two per key at 800 baud), ``_receiver_late`` would have made it but for the far end's
    thread waking late (``receiver_late_ms_*``: how late it took datagrams off the line;
    on a busy VM, a stalled vCPU); the rest waited in the line's queue or at the sender."""
    clocks = [c for c in sorted(seen.frames) if 0 <= c < len(sent.times)]
    latencies = [(seen.arrivals[c] - sent.times[c]) * 1000.0 for c in clocks]
    late = [seen.late.get(c, 0.0) * 1000.0 for c in clocks]
    over = [c for c, value in zip(clocks, latencies, strict=True) if value > LATENCY_TARGET_MS]
    woke_late = [
        c
        for c, value, lag in zip(clocks, latencies, late, strict=True)
        if value > LATENCY_TARGET_MS >= value - lag and c not in sent.behind_keys
    ]
    estimates = [seen.frames[c][1] for c in sorted(seen.frames)]
    return {
        "latency_ms_p50": _pct(latencies, 50),
        "latency_ms_p95": _pct(latencies, 95),
        "latency_ms_max": round(max(latencies), 2) if latencies else None,
        "frames_over_100ms": len(over),
        "frames_over_100ms_behind_keys": len(sent.behind_keys.intersection(over)),
        "frames_over_100ms_receiver_late": len(woke_late),
        "receiver_late_ms_p95": _pct(late, 95),
        "receiver_late_ms_max": round(max(late), 2) if late else None,
        "latency_estimate_ms_p50": _pct(estimates, 50),
        "latency_estimate_ms_p95": _pct(estimates, 95),
    }


def _accuracy(seen: FarEndResult, sent: _Sent, dequantise: Any) -> dict[str, Any]:
    """Decoded codes against the codes sent (0: the link lost nothing of what was sent)
    and the parameters they stand for against the tracked values (coarsening included)."""
    errors, code_errors = [], []
    for clock, (codes, _) in sorted(seen.frames.items()):  # frame i has clock i
        if 0 <= clock < len(sent.codes):
            got = np.array(codes, dtype=np.uint8)
            code_errors.append(int(np.abs(got.astype(int) - sent.codes[clock].astype(int)).max()))
            if sent.values[clock] is not None:
                errors.append(float(np.abs(dequantise(got) - sent.values[clock]).max()))
    return {
        "param_error_max": round(max(errors), 5) if errors else None,
        "param_error_p95": round(float(np.percentile(errors, 95)), 5) if errors else None,
        "code_error_max": max(code_errors) if code_errors else None,
    }


def _queue_trend(waits: list[float]) -> dict[str, Any]:
    """The line's queueing delay in the first and the last quarter of the datagrams."""
    quarter = max(1, len(waits) // 4)
    early = float(np.mean(waits[:quarter])) if waits else 0.0
    late = float(np.mean(waits[-quarter:])) if waits else 0.0
    return {
        "queue_ms_first_quarter": round(early * 1000, 2),
        "queue_ms_last_quarter": round(late * 1000, 2),
        "queue_growing": bool(late > early + 0.05),
    }


def _view_error(
    seen: FarEndResult, sent_times: list[float], sent_values: list[Any]
) -> dict[str, float | None]:
    """What a viewer sees against what the face does: every 10 ms from the first arrival
    to the last frame sent, the codes of the newest frame that has arrived against those of
    the newest tracked frame captured (mean |code difference| over the ten parameters).
    Counts late frames and coarsened frames alike, so rate control can't hide either."""
    from inkface.protocol import quantise

    truth = [
        (t, quantise(v)) for t, v in zip(sent_times, sent_values, strict=True) if v is not None
    ]
    shown = sorted(
        ((seen.arrivals[c], seen.frames[c][0]) for c in seen.arrivals),
        key=lambda item: item[0],
    )
    if not truth or not shown:
        return {"view_error_codes_mean": None, "view_error_codes_p95": None}
    truth_t, shown_t = np.array([t for t, _ in truth]), np.array([t for t, _ in shown])
    truth_c = np.array([c for _, c in truth], dtype=int)
    shown_c = np.array([c for _, c in shown], dtype=int)
    samples = np.arange(shown_t[0], sent_times[-1], 0.01)
    if samples.size == 0:
        return {"view_error_codes_mean": None, "view_error_codes_p95": None}
    ti = np.searchsorted(truth_t, samples, "right") - 1
    si = np.searchsorted(shown_t, samples, "right") - 1
    errors = np.abs(truth_c[np.maximum(ti, 0)] - shown_c[si]).mean(axis=1)
    return {
        "view_error_codes_mean": round(float(errors.mean()), 2),
        "view_error_codes_p95": round(float(np.percentile(errors, 95)), 2),
    }


def check_options(args: argparse.Namespace) -> None:
    """Every numeric flag in range, or LinkError naming it (before any slow work)."""
    checks = (
        ("--baud", args.baud, math.isfinite(args.baud) and args.baud > 0, "a positive number"),
        ("--loss", args.loss, 0.0 <= args.loss <= 1.0, "a probability in 0..1"),
        ("--jitter-ms", args.jitter_ms, _finite_at_least(args.jitter_ms, 0), "0 or more"),
        ("--seconds", args.seconds, _finite_at_least(args.seconds, 0, strict=True), "positive"),
        ("--frames-per-datagram", args.frames_per_datagram, _at_least_1(args), "1 or more"),
        (
            "--key-interval",
            args.key_interval,
            args.key_interval is None or args.key_interval >= 1,
            "1 or more",
        ),
    )
    for flag, value, ok, limit in checks:
        if not ok:
            raise LinkError(f"{flag} is {value:g}, it must be {limit}")


def _finite_at_least(value: float | None, low: float, strict: bool = False) -> bool:
    if value is None:
        return True
    return math.isfinite(value) and (value > low if strict else value >= low)


def _at_least_1(args: argparse.Namespace) -> bool:
    return args.frames_per_datagram is None or args.frames_per_datagram >= 1


def run(args: argparse.Namespace) -> int:
    from inkface._addr import read_key

    check_options(args)

    if args.input is not None:
        from inkface.protocol import read_recording

        recording = read_recording(args.input)
        source = str(args.input)
    else:
        recording = tracked_recording(args.video, args.data_dir)
        source = str(recording.metadata.get("source", "tracked video"))
    result = run_link(
        recording,
        args.baud,
        args.fps,
        args.loss,
        args.jitter_ms,
        args.seconds,
        args.count_headers,
        args.frames_per_datagram,
        read_key(args.key_file),
        args.seed,
        args.rate_control,
        args.key_interval,
    )
    result["source"] = source
    if args.json:
        print(json.dumps(result))
        return 0
    print(
        f"link {result['baud']:g} baud, {result['fps']:g} fps: {result['frames_delivered']}/"
        f"{result['frames_sent']} frames delivered, latency p50 {result['latency_ms_p50']} ms "
        f"p95 {result['latency_ms_p95']} ms, {result['payload_bits_per_s']} bit/s payload, "
        f"max queue {result['max_queue_ms']} ms"
    )
    print(json.dumps(result))
    return 0
