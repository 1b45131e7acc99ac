"""``inkface demo``: the whole system on a built-in sample, written as a side-by-side video.

A sender (capture -> tracker -> decimate -> encode) runs on the procedural sample face
video (``sender.sample_video``, rendered into the cache on first use) or on ``--source``,
in real time, and sends over UDP to 127.0.0.1; a receiver (session -> playout -> GL
render) on a loopback port renders each tick with an art set; every rendered frame is
put beside the source frame it shows (source | cartoon) and written to ``--out``
(H.264 mp4, atomically). Prints the output path and the stats.
"""

from __future__ import annotations

import argparse
import json
import logging
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from protocol import InkfaceError

__all__ = ["DemoError", "configure", "run", "run_demo"]

logger = logging.getLogger(__name__)

SIZE = (640, 480)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("out/demo.mp4"),
        metavar="PATH",
        help="side-by-side video to write (default out/demo.mp4)",
    )
    parser.add_argument(
        "--artset", metavar="NAME", help="art set (default: the first installed one)"
    )
    parser.add_argument(
        "--source", metavar="VIDEO", help="a video to use instead of the built-in sample"
    )
    parser.add_argument(
        "--training", type=Path, metavar="PROFILE", help="training profile for the receiver"
    )
    parser.add_argument(
        "--fps", type=int, choices=(30, 15, 10), default=30, help="stream rate (default 30)"
    )
    parser.add_argument("--json", action="store_true", help="print the stats as one JSON object")


def _default_artset() -> str:
    from receiver.artset import installed_artsets

    names = installed_artsets()
    for preferred in ("ink", "straight"):
        if preferred in names:
            return preferred
    if names:
        return names[0]
    from receiver.synthetic import make_tiny_artset
    from sender.sample_video import _cache_dir

    folder = _cache_dir().parent / "demo-artset"
    if not (folder / "artset.toml").is_file():
        make_tiny_artset(folder)
    logger.warning("no art set installed: using a generated test set at %s", folder)
    return str(folder)


def _fit(frame: npt.NDArray[np.uint8], size: tuple[int, int]) -> npt.NDArray[np.uint8]:
    import cv2

    if (frame.shape[1], frame.shape[0]) == size:
        return frame
    h, w = frame.shape[:2]
    scale = min(size[0] / w, size[1] / h)
    resized = cv2.resize(
        frame, (max(1, round(w * scale)), max(1, round(h * scale))), interpolation=cv2.INTER_AREA
    )
    out = np.zeros((size[1], size[0], 3), np.uint8)
    y, x = (size[1] - resized.shape[0]) // 2, (size[0] - resized.shape[1]) // 2
    out[y : y + resized.shape[0], x : x + resized.shape[1]] = resized
    return out


class _SideBySide:
    """Records each rendered frame with the source frame index it shows; at ``close()``
    writes them beside the source frames (source | cartoon).

    Encoding a 1280x480 H.264 stream live would take the CPU the tracker and the
    renderer need on a small machine, so the live part only appends raw frames to a
    temporary file; the side-by-side video is encoded after the run.
    """

    def __init__(self, out: Path, fps: float, source: str, source_fps: float) -> None:
        self.out, self.fps, self.source, self.source_fps = out, fps, source, source_fps
        self._raw = tempfile.TemporaryFile(prefix="inkface-demo-", suffix=".rgb")  # noqa: SIM115
        self.indices: list[int] = []

    def rendered(self, frame: npt.NDArray[np.uint8], expression: Any) -> None:
        index = self.indices[-1] if self.indices else 0
        if expression is not None and np.isfinite(expression.media_time):
            index = max(0, int(round(expression.media_time * self.source_fps)))
        self.indices.append(index)
        self._raw.write(np.ascontiguousarray(frame[..., :3]).tobytes())

    def close(self) -> int:
        from receiver.sinks import open_sink
        from sender.capture import open_source

        frame_bytes = SIZE[0] * SIZE[1] * 3
        self._raw.seek(0)
        written = 0
        with (
            open_source(self.source) as source,
            open_sink(self.out, (2 * SIZE[0], SIZE[1]), self.fps) as sink,
        ):
            frames = iter(source)
            current, position = None, -1
            for index in self.indices:
                while position < index:
                    nxt = next(frames, None)
                    if nxt is None:
                        break
                    current, position = _fit(nxt[..., ::-1], SIZE), position + 1
                data = self._raw.read(frame_bytes)
                cartoon = np.frombuffer(data, np.uint8).reshape(SIZE[1], SIZE[0], 3)
                left = current if current is not None else np.zeros_like(cartoon)
                sink.write(np.concatenate([left, cartoon], axis=1))
                written += 1
        self._raw.close()
        return written

    def abort(self) -> None:
        self._raw.close()


class DemoError(InkfaceError):
    """A demo that has nothing to show (no face tracked in its source)."""


def _check_sender(holder: dict[str, Any], spec: str) -> None:
    """Re-raise the sender's error, or DemoError when it tracked no face: no video then."""
    if "error" in holder:
        raise holder["error"]
    if "stats" not in holder:
        raise DemoError(f"the sender on {spec} did not finish")
    stats = holder["stats"]
    if stats.tracked == 0:
        raise DemoError(f"no face was tracked in {spec} ({stats.source_frames} frames)")


def run_demo(
    out: Path,
    artset: str | None = None,
    source: str | None = None,
    training: Path | None = None,
    fps: int = 30,
) -> dict[str, Any]:
    """Run sender and receiver on loopback; write the side-by-side video; return the stats."""
    from protocol import check_output
    from receiver.daemon import ReceiverConfig, ReceiverDaemon, make_renderer
    from receiver.sinks import NullSink
    from sender.daemon import SenderConfig, SenderDaemon, resolve_source

    started = time.monotonic()
    out = Path(out)
    if out.parent == Path("out"):
        out.parent.mkdir(exist_ok=True)  # the default place; any other folder must exist
    check_output(out, "demo video")  # before minutes of work, not after
    spec = resolve_source(source or "sample")
    artset_name = artset or _default_artset()
    renderer = make_renderer(artset_name, SIZE, training)
    receiver = ReceiverDaemon(
        ReceiverConfig(
            artset=artset_name, sink="null", listen=("127.0.0.1", 0), fps=30.0, size=SIZE
        ),
        renderer=renderer,
        sink=NullSink(SIZE, 30.0),
    )
    address = receiver.address
    assert address is not None
    sender = SenderDaemon(SenderConfig(source=spec, to=address, fps=fps, realtime=True))
    side = _SideBySide(out, 30.0, spec, sender.source.fps)
    receiver._on_render = side.rendered
    # GL contexts belong to the thread that made them: the receiver runs here, the sender
    # (capture, tracking and network threads of its own) beside it.
    holder: dict[str, Any] = {}

    def send() -> None:
        try:
            holder["stats"] = sender.run()
        except BaseException as error:  # noqa: BLE001 - reported below
            holder["error"] = error
        finally:
            time.sleep(0.4)  # let the last frames play out
            receiver.stop()

    thread = threading.Thread(target=send, name="sender", daemon=True)
    try:
        thread.start()
        result = receiver.run()
        thread.join(timeout=30)
        _check_sender(holder, spec)
        video_frames = side.close()
    except BaseException:
        sender.stop()
        thread.join(timeout=10)
        side.abort()
        raise
    finally:
        renderer.release()
    sender_stats = holder["stats"]
    stats = {
        "out": str(out),
        "artset": artset_name,
        "source": spec,
        "source_frames": sender_stats.source_frames,
        "tracked_fraction": round(sender_stats.tracked / max(sender_stats.source_frames, 1), 3),
        "frames_sent": sender_stats.frames_sent,
        "dropped_by_sender": sender_stats.dropped,
        "payload_bits_per_s": sender_stats.as_dict()["payload_bits_per_s"],
        "video_frames": video_frames,
        **{k: v for k, v in result.items() if k not in ("peer",)},
        "wall_s": round(time.monotonic() - started, 2),
    }
    return stats


def run(args: argparse.Namespace) -> int:
    stats = run_demo(args.out, args.artset, args.source, args.training, args.fps)
    if args.json:
        print(json.dumps(stats))
        return 0
    print(
        f"inkface demo: wrote {stats['out']} ({stats['video_frames']} frames, source | cartoon, "
        f"art set {stats['artset']})"
    )
    keys = (
        "source_frames",
        "tracked_fraction",
        "frames_sent",
        "payload_bits_per_s",
        "datagrams",
        "frames_decoded",
        "lost",
        "rendered",
        "render_ms_p50",
        "render_ms_p95",
        "latency_ms_p50",
        "latency_ms_p95",
        "wall_s",
    )
    print(json.dumps({k: stats.get(k) for k in keys}))
    return 0
