"""``inkface bench bandwidth``: bits per second of a real tracked stream at 30, 15 and 10 fps.

This file knows how to turn a stream of parameters into datagrams and count them; the
codec and sessions are protocol's. By default the stream is what our own tracker
(``inkface.tracking.track_video``) measures on the real 30 fps clips in DATA/video, where
DATA is the shared real data (``--data-dir DIR``, else ``$INKFACE_SHARED_DATA``);
``--reference`` derives it from OpenSeeFace landmarks of the same clips
(DATA/reference_osf, via protocol.parameters_from_landmarks) instead,
and ``--input REC.ifp`` measures a recording (no shared data needed).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from inkface._options import add_data_dir
from inkface.protocol import (
    PARAMETERS,
    FrameReceived,
    InkfaceError,
    ReceiverSession,
    SenderSession,
    SenderSessionConfig,
    decimate,
    dequantise,
    parameters_from_landmarks,
    quantise,
    read_recording,
)
from inkface.shared_data import shared_data_dir

__all__ = [
    "RATE_SETTINGS",
    "Stream",
    "configure",
    "measure",
    "reference_streams",
    "run",
    "tracked_streams",
]

FloatArray = npt.NDArray[np.float64]

REFERENCE_CLIPS = ("liveportrait_d3", "liveportrait_d18", "liveportrait_d19")
UDP_IPV4_OVERHEAD_BYTES = 20 + 8
TARGETS = {1: 2400, 3: 800}  # decimation factor -> payload bit/s the paper's budget allows

# decimation factor -> (frames per datagram, key interval in frames). One frame per
# datagram keeps latency at one frame period; a key datagram about every second bounds
# the damage of a loss to about a second (docs/protocol.md 4.3).
RATE_SETTINGS: dict[int, tuple[int, int]] = {1: (1, 30), 2: (1, 15), 3: (1, 10)}


@dataclass(frozen=True)
class Stream:
    name: str
    fps: float
    parameters: FloatArray  # (N, 10) physical; NaN rows when not tracked
    tracked: npt.NDArray[np.bool_]


_COMMAND = "inkface bench bandwidth"


def reference_streams(root: Path | None = None) -> list[Stream]:
    """The three 30 fps reference clips as parameter streams (landmarks -> parameters);
    ``root``: the shared data (default: ``$INKFACE_SHARED_DATA``)."""
    folder = (root or shared_data_dir(None, _COMMAND)) / "reference_osf"
    streams = []
    for name in REFERENCE_CLIPS:
        path = folder / f"{name}.npz"
        if not path.is_file():
            raise InkfaceError(
                f"reference landmarks {path} not found; "
                "give --input REC.ifp, or --data-dir DIR with the shared data"
            )
        with np.load(path) as data:
            size = (int(data["width"]), int(data["height"]))
            detected = np.asarray(data["detected"], dtype=np.bool_)
            values = np.full((len(detected), len(PARAMETERS)), np.nan)
            for i in np.flatnonzero(detected):
                values[i] = parameters_from_landmarks(data["landmarks"][i], size)
            tracked = detected & ~np.isnan(values).any(axis=1)
            streams.append(Stream(name, float(data["fps"]), values, tracked))
    return streams


def tracked_streams(root: Path | None = None) -> list[Stream]:
    """The three 30 fps clips as tracked by our own tracker, one stream each; ``root``:
    the shared data (default: ``$INKFACE_SHARED_DATA``)."""
    from inkface.tracking import track_video

    folder = (root or shared_data_dir(None, _COMMAND)) / "video"
    streams = []
    for name in REFERENCE_CLIPS:
        path = folder / f"{name}.mp4"
        if not path.is_file():
            raise InkfaceError(
                f"video {path} not found; give --input REC.ifp, or --data-dir DIR with the "
                "shared data"
            )
        video = track_video(path)
        values = video.parameters()
        tracked = video.tracked & ~np.isnan(values).any(axis=1)
        streams.append(Stream(name, video.fps, values, tracked))
    return streams


def recording_stream(path: str) -> Stream:
    recording = read_recording(path)
    values = recording.parameters()
    values[~recording.tracked] = np.nan
    return Stream(Path(path).name, recording.fps, values, recording.tracked.copy())


@dataclass(frozen=True)
class _Sent:
    fps: float
    frames: int
    datagrams: int
    key_datagrams: int
    payload_bytes: int
    max_datagram_bytes: int
    frames_per_datagram: int
    key_interval: int
    lossless: bool
    max_error: FloatArray  # (10,) physical units

    @property
    def seconds(self) -> float:
        return self.frames / self.fps


def _send(stream: Stream, factor: int) -> _Sent:
    """Decimate, send through a SenderSession, decode with a ReceiverSession, count bytes."""
    default = (1, max(1, round(stream.fps / factor)))
    frames_per_datagram, key_interval = RATE_SETTINGS.get(factor, default)
    fps = stream.fps / factor
    values, tracked = decimate(stream.parameters, stream.tracked, factor)
    config = SenderSessionConfig(
        fps=fps, frames_per_datagram=frames_per_datagram, key_interval=key_interval, stream_id=1
    )
    sender = SenderSession(config)
    receiver = ReceiverSession()
    sizes: list[int] = []
    decoded: list[tuple[int, ...]] = []
    for i, (row, ok) in enumerate(zip(values, tracked, strict=True)):
        now = i / fps
        datagrams = sender.push_parameters(row if ok else None, bool(ok), now)
        if i == len(values) - 1:
            datagrams += sender.flush()
        for datagram in datagrams:
            sizes.append(len(datagram))
            events = receiver.receive_datagram(datagram, now)
            decoded += [e.codes for e in events if isinstance(e, FrameReceived)]
    good = values[tracked]
    codes = quantise(good) if len(good) else np.zeros((0, len(PARAMETERS)), np.uint8)
    got = np.array(decoded, dtype=np.uint8).reshape(-1, len(PARAMETERS))
    lossless = len(got) == len(values) and bool(np.array_equal(got[tracked], codes))
    error = np.abs(dequantise(codes) - good).max(axis=0) if len(good) else np.zeros(len(PARAMETERS))
    return _Sent(
        fps=fps,
        frames=len(values),
        datagrams=len(sizes),
        key_datagrams=sender.counters.key_datagrams,
        payload_bytes=sum(sizes),
        max_datagram_bytes=max(sizes, default=0),
        frames_per_datagram=frames_per_datagram,
        key_interval=key_interval,
        lossless=lossless,
        max_error=error,
    )


def _rate_key(fps: float) -> str:
    return f"{fps:.2f}".rstrip("0").rstrip(".")


def _per_second(bits: float, seconds: float) -> float:
    return round(bits / seconds, 1) if seconds > 0 else 0.0


def _rate_entry(parts: dict[str, _Sent], target: int | None) -> dict[str, object]:
    sent = list(parts.values())
    seconds = sum(p.seconds for p in sent)
    payload = sum(p.payload_bytes for p in sent)
    datagrams = sum(p.datagrams for p in sent)
    frames = sum(p.frames for p in sent)
    error = np.max([p.max_error for p in sent], axis=0)
    entry: dict[str, object] = {
        "fps": round(sent[0].fps, 3),
        "frames": frames,
        "seconds": round(seconds, 3),
        "datagrams": datagrams,
        "key_datagrams": sum(p.key_datagrams for p in sent),
        "frames_per_datagram": sent[0].frames_per_datagram,
        "key_interval_frames": sent[0].key_interval,
        "payload_bits_per_s": _per_second(payload * 8, seconds),
        "wire_bits_per_s": _per_second(
            (payload + datagrams * UDP_IPV4_OVERHEAD_BYTES) * 8, seconds
        ),
        "payload_bits_per_frame": round(payload * 8 / frames, 2) if frames else 0.0,
        "max_datagram_bytes": max(p.max_datagram_bytes for p in sent),
        "lossless": all(p.lossless for p in sent),
        "max_quant_error": {
            spec.name: float(f"{e:.6g}") for spec, e in zip(PARAMETERS, error, strict=True)
        },
        "per_stream_payload_bits_per_s": {
            name: _per_second(p.payload_bytes * 8, p.seconds) for name, p in parts.items()
        },
    }
    if target is not None:
        entry["target_payload_bits_per_s"] = target
        entry["within_target"] = _per_second(payload * 8, seconds) <= target
    return entry


def measure(streams: list[Stream], factors: tuple[int, ...] = (1, 2, 3)) -> dict[str, object]:
    """The benchmark's "rates" object for ``streams`` (each sent as its own stream)."""
    rates: dict[str, object] = {}
    for factor in factors:
        parts = {s.name: _send(s, factor) for s in streams}
        thirty = all(s.fps == 30.0 for s in streams)
        target = TARGETS.get(factor) if thirty else None
        rates[_rate_key(streams[0].fps / factor)] = _rate_entry(parts, target)
    return {"rates": rates}


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--input", metavar="REC.ifp", help="measure this recording instead of the shared clips"
    )
    add_data_dir(parser)
    parser.add_argument(
        "--reference",
        action="store_true",
        help="derive the stream from OpenSeeFace's landmarks of the clips, not our tracker",
    )


def run(args: argparse.Namespace) -> int:
    if args.input:
        streams = [recording_stream(args.input)]
        source = (
            f"recording {args.input} ({streams[0].fps:g} fps, {len(streams[0].tracked)} frames)"
        )
    elif args.reference:
        streams = reference_streams(shared_data_dir(args.data_dir, _COMMAND))
        source = (
            "OpenSeeFace landmarks of real video (shared/data/reference_osf: "
            + ", ".join(REFERENCE_CLIPS)
            + ", 30 fps) -> protocol.parameters_from_landmarks; "
            "each clip sent as its own stream, lower rates decimated by averaging"
        )
    else:
        streams = tracked_streams(shared_data_dir(args.data_dir, _COMMAND))
        source = (
            "inkface's tracker on real video (shared/data/video: "
            + ", ".join(REFERENCE_CLIPS)
            + ", 30 fps); each clip sent as its own stream, lower rates decimated by averaging"
        )
    result = {"source": source, **measure(streams)}
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"source: {source}")
    rates = result["rates"]
    assert isinstance(rates, dict)
    for key, entry in rates.items():
        target = entry.get("target_payload_bits_per_s")
        note = f" (target {target})" if target is not None else ""
        print(
            f"{key:>6} fps: payload {entry['payload_bits_per_s']:7.1f} bit/s{note}, "
            f"wire {entry['wire_bits_per_s']:7.1f} bit/s, {entry['frames']} frames, "
            f"{entry['frames_per_datagram']} frame(s)/datagram, "
            f"key every {entry['key_interval_frames']} frames"
        )
    return 0
