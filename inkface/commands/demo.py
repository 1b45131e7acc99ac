"""``inkface demo``: the whole system on a built-in sample, written as a side-by-side video.

A sender (capture -> tracker -> decimate -> encode) runs on the procedural sample face
video (``inkface.sample_video``, rendered into the cache on first use, with progress) or
on ``--source``, in real time, and sends over UDP to 127.0.0.1; a receiver (input
thread -> session -> playout -> GL render, stepping its rate and size down when the CPU
is short) on a loopback port renders with an art set. Each rendered frame is kept with
the position on the source's timeline that it shows; afterwards every source frame is
written beside the newest cartoon frame that shows it or an earlier moment (source |
cartoon, labelled, with a stats caption) into ``--out`` (H.264 mp4, atomically). So the
video lasts exactly as long as the source and stays in sync with it, however few frames
the receiver managed to render; the cartoon's own delay shows in the stats, not as drift.

``--background COLOUR|transparent`` is what the cartoon is drawn over; with
``transparent`` the cartoon panel keeps the face's alpha (the source panel and the
labels are opaque), so ``--out`` must keep alpha: a .webm (VP9 with alpha), a .mov
(ProRes 4444) or a folder of RGBA PNGs (checked before the run).

It fails (one line, exit 2, no video) when no frame reached the receiver, and warns when
more than 10 % of the frames sent never arrived. The summary is text; ``--json`` prints
the stats as one JSON object instead.
"""

from __future__ import annotations

import argparse
import bisect
import json
import logging
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from inkface._options import add_artset, add_background, add_training, parse_background
from inkface.protocol import InkfaceError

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
    add_artset(parser, help="art set (default: the first installed one)")
    parser.add_argument(
        "--source", metavar="VIDEO", help="a video to use instead of the built-in sample"
    )
    add_training(parser, help="training profile for the receiver")
    parser.add_argument(
        "--fps", type=int, choices=(30, 15, 10), default=30, help="stream rate (default 30)"
    )
    add_background(parser, images=False)
    parser.add_argument("--json", action="store_true", help="print the stats as one JSON object")


def _default_artset() -> str:
    from inkface.receiver.artset import installed_artsets

    names = installed_artsets()
    for preferred in ("ink", "straight"):
        if preferred in names:
            return preferred
    if names:
        return names[0]
    from inkface.protocol import cache_dir
    from inkface.receiver.synthetic import make_tiny_artset

    folder = cache_dir("demo-artset")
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
    """Keeps each rendered frame with the source time it shows; at ``close()`` writes
    every source frame beside the newest cartoon frame for it (source | cartoon).

    Encoding a 1280x480 H.264 stream live would take the CPU the tracker and the
    renderer need on a small machine, so the live part only appends raw frames to a
    temporary file; the side-by-side video is encoded after the run.
    """

    def __init__(
        self, out: Path, source: str, background: tuple[int, ...] = (255, 255, 255, 255)
    ) -> None:
        from inkface.receiver.sinks import see_through

        self.out, self.source = out, source
        self.alpha = see_through(background)
        self.channels = 4 if self.alpha else 3
        colour = (*background[:3], background[3] if len(background) == 4 else 255)
        self.neutral = np.empty((SIZE[1], SIZE[0], self.channels), np.uint8)
        self.neutral[:] = colour[: self.channels]  # what shows before the first frame
        self.source_fps = 30.0  # the sender's source rate, told once the sender is made
        self._raw = tempfile.TemporaryFile(prefix="inkface-demo-", suffix=".rgb")  # noqa: SIM115
        self.times: list[float] = []

    def rendered(self, frame: npt.NDArray[np.uint8], expression: Any) -> None:
        if expression is None or not np.isfinite(expression.media_time):
            return  # nothing has arrived yet: the neutral face shows no source moment
        if self.times and expression.media_time < self.times[-1]:
            return  # a restarted timeline; the demo's sender never restarts
        self.times.append(float(expression.media_time))
        self._raw.write(np.ascontiguousarray(frame[..., : self.channels]).tobytes())

    def close(self, caption: tuple[str, str]) -> int:
        """Write the video; the number of frames (= the source's)."""
        from inkface.receiver.sinks import open_sink
        from inkface.sender.capture import open_source

        channels = self.channels
        frame_bytes = SIZE[0] * SIZE[1] * channels
        written, shown, cartoon = 0, -1, self.neutral
        size = (2 * SIZE[0], SIZE[1])
        with (
            open_source(self.source) as source,
            open_sink(self.out, size, self.source_fps, alpha=self.alpha) as sink,
        ):
            for index, frame in enumerate(source):
                # the newest cartoon frame that shows this moment or an earlier one
                moment = (index + 0.5) / self.source_fps
                newest = bisect.bisect_right(self.times, moment) - 1
                if newest > shown:
                    self._raw.seek(newest * frame_bytes)
                    data = self._raw.read(frame_bytes)
                    cartoon = np.frombuffer(data, np.uint8).reshape(SIZE[1], SIZE[0], channels)
                    shown = newest
                left = _opaque(_fit(frame[..., ::-1], SIZE), channels)
                sink.write(_labelled(left, cartoon, caption))
                written += 1
        self._raw.close()
        return written

    def abort(self) -> None:
        self._raw.close()


def _opaque(rgb: npt.NDArray[np.uint8], channels: int) -> npt.NDArray[np.uint8]:
    """``rgb`` with an alpha of 255 when the video has ``channels`` 4."""
    if channels == 3:
        return rgb
    return np.concatenate([rgb, np.full((*rgb.shape[:2], 1), 255, np.uint8)], axis=2)


def _labelled(
    left: npt.NDArray[np.uint8], right: npt.NDArray[np.uint8], caption: tuple[str, str]
) -> npt.NDArray[np.uint8]:
    """source | cartoon with the panel names on top and a caption under each (RGB, or
    RGBA with opaque text)."""
    import cv2

    frame = np.concatenate([left, right], axis=1)
    for x, name, text in ((10, "source", caption[0]), (SIZE[0] + 10, "cartoon", caption[1])):
        _text(cv2, frame, name, (x, 26), 0.7)
        _text(cv2, frame, text, (x, SIZE[1] - 12), 0.45)
    return frame


_OUTLINE = tuple((dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy)
"""Offsets of the dark outline drawn under the white text. (A thicker line is a bolder,
wider font in OpenCV 5's text renderer: its outline ran past the white text.)"""


def _text(
    cv2: Any, frame: npt.NDArray[np.uint8], text: str, at: tuple[int, int], scale: float
) -> None:
    font = cv2.FONT_HERSHEY_SIMPLEX
    if frame.shape[2] == 4:  # OpenCV's anti-aliasing mangles a 4th channel: text on RGB,
        rgb = np.ascontiguousarray(frame[..., :3])  # its outline made opaque
        _text(cv2, rgb, text, at, scale)
        mask = np.zeros(frame.shape[:2], np.uint8)
        for dx, dy in _OUTLINE:
            cv2.putText(mask, text, (at[0] + dx, at[1] + dy), font, scale, 255, 1, cv2.LINE_AA)
        frame[..., :3] = rgb
        np.maximum(frame[..., 3], mask, out=frame[..., 3])
        return
    for dx, dy in _OUTLINE:  # the outline: the same strokes around, not a bolder font
        cv2.putText(frame, text, (at[0] + dx, at[1] + dy), font, scale, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(frame, text, at, font, scale, (255, 255, 255), 1, cv2.LINE_AA)


class DemoError(InkfaceError):
    """A demo that has nothing to show (no face tracked, no frame received)."""


def _check_sender(holder: dict[str, Any], spec: str) -> None:
    """Re-raise the sender's error, or DemoError when it tracked no face: no video then."""
    if "error" in holder:
        raise holder["error"]
    if "stats" not in holder:
        raise DemoError(f"the sender on {spec} did not finish")
    stats = holder["stats"]
    if stats.tracked == 0:
        raise DemoError(f"no face was tracked in {spec} ({stats.source_frames} frames)")


def _check_delivery(result: dict[str, Any], frames_sent: int) -> None:
    """DemoError when nothing arrived; a warning when over 10 % of the frames did not."""
    decoded = int(result.get("frames_decoded", 0))
    if decoded == 0:
        raise DemoError(
            f"the receiver decoded none of the {frames_sent} frames sent to it "
            f"({result.get('datagrams', 0)} datagrams arrived): no video written"
        )
    missing = frames_sent - decoded
    if frames_sent and missing > 0.1 * frames_sent:
        logger.warning(
            "%d of the %d frames sent (%.0f %%) never reached the receiver",
            missing,
            frames_sent,
            100.0 * missing / frames_sent,
        )


def run_demo(
    out: Path,
    artset: str | None = None,
    source: str | None = None,
    training: Path | None = None,
    fps: int = 30,
    progress: Any = None,
    background: tuple[int, ...] = (255, 255, 255, 255),
) -> dict[str, Any]:
    """Run sender and receiver on loopback; write the side-by-side video; return the stats.

    ``progress(done, total)`` is told how the first-use rendering of the sample goes.
    ``background``: the cartoon's (a colour; ``(0, 0, 0, 0)`` for transparent, then
    ``out`` must keep alpha: .webm, .mov or a folder).
    """
    from inkface.protocol import check_output
    from inkface.receiver.daemon import ReceiverConfig, ReceiverDaemon, make_renderer
    from inkface.receiver.sinks import NullSink, check_alpha, see_through
    from inkface.sample_video import resolve_source
    from inkface.sender.daemon import SenderConfig, SenderDaemon

    started = time.monotonic()
    out = Path(out)
    if out.parent == Path("out"):
        out.parent.mkdir(exist_ok=True)  # the default place; any other folder must exist
    check_output(out, "demo video")  # before minutes of work, not after
    if see_through(background):
        check_alpha(out)
    spec = resolve_source(source or "sample", progress=progress)
    artset_name = artset or _default_artset()
    renderer = make_renderer(artset_name, SIZE, training, background)
    side = _SideBySide(out, spec, background)
    receiver = ReceiverDaemon(
        ReceiverConfig(
            artset=artset_name,
            sink="null",
            listen=("127.0.0.1", 0),
            fps=30.0,
            size=SIZE,
            background=background,
        ),
        renderer=renderer,
        sink=NullSink(SIZE, 30.0),
        on_render=side.rendered,
    )
    address = receiver.address
    assert address is not None
    sender = SenderDaemon(SenderConfig(source=spec, to=address, fps=fps, realtime=True))
    side.source_fps = float(sender.source.fps)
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
        _check_delivery(result, holder["stats"].frames_sent)
        video_frames = side.close(_caption(artset_name, result))
    except BaseException:
        sender.stop()
        thread.join(timeout=10)
        side.abort()
        raise
    finally:
        renderer.release()
    sender_stats = holder["stats"]
    fraction = sender_stats.tracked_fraction
    stats = {
        "out": str(out),
        "artset": artset_name,
        "source": spec,
        "source_frames": sender_stats.source_frames,
        "source_fps": round(float(sender.source.fps), 3),
        "tracked_fraction": None if fraction is None else round(fraction, 3),
        "tracker_frames": sender_stats.tracker_frames,
        "frames_sent": sender_stats.frames_sent,
        "dropped_by_sender": sender_stats.dropped,
        "payload_bits_per_s": sender_stats.as_dict()["payload_bits_per_s"],
        "video_frames": video_frames,
        "video_seconds": round(video_frames / float(sender.source.fps), 3),
        **{k: v for k, v in result.items() if k not in ("peer", "video_frames")},
        "wall_s": round(time.monotonic() - started, 2),
    }
    return stats


def _caption(artset: str, result: dict[str, Any]) -> tuple[str, str]:
    """(under the source, under the cartoon): the run's figures, burned in."""
    p95 = result.get("display_latency_ms_p95")
    latency = "-" if p95 is None else f"{p95:.0f} ms"
    degraded = ", ".join(result.get("degraded") or []) or "none"
    return (
        f"{result.get('frames_decoded', 0)} frames received, {result.get('lost', 0)} lost; "
        f"latency p95 {latency}",
        f"art set {artset}; render {result.get('render_fps', 0):.0f} fps; degraded {degraded}",
    )


def summary(stats: dict[str, Any]) -> str:
    """The demo's result for a person: what was written, and how the live run went."""

    def ms(key: str) -> str:
        value = stats.get(key)
        return "-" if value is None else f"{value:.0f} ms"

    fraction = stats.get("tracked_fraction")
    tracked = "-" if fraction is None else f"{100 * fraction:.0f} %"
    degraded = ", ".join(stats.get("degraded") or []) or "no"
    return "\n".join(
        (
            f"inkface demo: wrote {stats['out']} ({stats['video_seconds']:.1f} s, "
            f"{stats['video_frames']} frames: source | cartoon, art set {stats['artset']})",
            f"  sender    {stats['source_frames']} frames captured, face found in {tracked} "
            f"of the {stats['tracker_frames']} tracked ({stats['dropped_by_sender']} dropped "
            f"for lack of CPU); {stats['frames_sent']} sent, "
            f"{stats['payload_bits_per_s']:.0f} bit/s",
            f"  network   {stats['frames_decoded']} frames received, {stats['lost']} lost, "
            f"{stats['malformed']} malformed",
            f"  receiver  {stats['rendered']} frames rendered at {stats['render_fps']:.1f} fps "
            f"({ms('render_ms_p50')} each, p95 {ms('render_ms_p95')}); degraded: {degraded}",
            f"  latency   face to cartoon {ms('display_latency_ms_p50')} median, "
            f"{ms('display_latency_ms_p95')} p95",
            f"  took      {stats['wall_s']:.1f} s",
        )
    )


def run(args: argparse.Namespace) -> int:
    import sys

    from inkface.sample_video import ProgressLine

    progress = ProgressLine("inkface demo: rendering the built-in sample video (first use)")
    background = parse_background(args.background, images=False)
    assert isinstance(background, tuple)  # images=False: a colour
    stats = run_demo(
        args.out, args.artset, args.source, args.training, args.fps, progress, background
    )
    if args.json:
        print(json.dumps(stats))
        return 0
    print(summary(stats), file=sys.stdout)
    return 0
