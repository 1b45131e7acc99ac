"""``inkface bench web --viewers N``: a recording through ``inkface web`` to N headless
Chromium pages; how fast they draw, how late, and how close to the GL renderer.

This file knows how to run the server (``inkface.commands.web``) and the pages
(``inkface.headless``) together and read their figures; it prints one JSON object with
``--json``:

- ``viewers``: N; ``frames_sent``: frames the server relayed (the recording's, once);
- ``frames_drawn_min``: the fewest frames a page drew since its first frame came;
- ``fps_min``: the slowest page's drawing rate over its last 5 s (reported as the
  recording ends);
- ``latency_ms_p95``: the worst page's 95th percentile of (first drawn - the sender's
  capture time), the page's clock synchronised to the server's;
- ``server_cpu_ms_per_frame``: CPU time of the server's thread while the recording
  played, per frame sent (every viewer's frames together);
- ``browser_cpu_ms_per_frame``: CPU time (user + system) of every process of every
  viewer's Chromium while the recording played, per frame drawn (all pages' frames
  together): what a machine's cores must give a page a frame (4 pages at 30 fps on 2
  cores: <= ~14 ms); ``--threads`` breaks it down by process type and thread;
- ``mean_abs_diff_vs_gl``: one page's frame of the last codes (drawn exactly, head 0)
  over white vs ``receiver.gl.Renderer`` of the same codes over white, 8-bit levels
  averaged over R, G, B at the output size.

Targets (issue 18): 4 viewers, every page >= 29 fps, p95 <= 100 ms, difference <= 3.

Bench-only choices (none of them is in the page): each viewer is a headless Chromium of
its own (viewers are separate browsers; 4 tabs of one browser share its GPU process's
one thread and its frame scheduling, and drew ~4 times slower here: 2.6 fps a page
against ~10), started with ``inkface.headless.CHROMIUM_FLAGS`` and ``BROWSER_FLAGS``
(software WebGL2 on SwiftShader: here the page's draws and the compositing are CPU work;
the page full screen at 640 x 480, without the browser's toolbar).

Where a frame's CPU goes (one viewer, ms of SwiftShader's threads a frame, this 2-core
box under load 10-18, so inflated): compositing the 640 x 480 canvas onto the page ~5,
the canvas-onto-page (band) pass ~4.5, the parts ~4.5 (3 drawings each; was ~6.5 before
part.frag was specialised and the head drawn in the parts' pass); then ~2 in the GPU
process's main thread, ~2 in the page's. Four pages at 30 fps on 2 cores leave ~14 ms a
page-frame for everything (16.7 less the server's and the system's): see
``browser_cpu_ms_per_frame``.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import contextlib
import json
import sys
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np

from inkface._options import add_artset, positive_int

BROWSER_FLAGS: tuple[str, ...] = ("--kiosk", "--screen-info={640x480}")
"""Flags on top of ``inkface.headless.CHROMIUM_FLAGS`` for each viewer's browser: its
first window full screen on a 640 x 480 screen, without the browser's toolbar, and the
page shown there (``Browser.open_first``): the page is 640 x 480 CSS px, its canvas
composited 1:1, as an OBS Browser Source of that size shows it. In a window of
--window-size=640,480 the toolbar took 87 px, the canvas was scaled to 524 x 393 and the
toolbar composited with it each frame; a 640 x 567 window that gave the page 640 x 480
cost more (the whole window composited). Measured per frame drawn, one viewer, the page
only clearing its canvas: 11.9 ms of the browser's CPU against 14.3 (toolbar, scaled)
and 20.9 (toolbar, 640 x 567).

Tried, not used: ``--disable-gpu-compositing`` cut the CPU a frame by ~20% (the page is
composited in software, its WebGL canvas read back once a frame) but the readback stalls
the page's main thread, and the playout's jitter delay grew with it: latency p95 +70 ms
with one viewer, 500-700 ms instead of 200-340 with four (this 2-core box, load 8-14).
``--in-process-gpu``, ``--enable-features=SkiaGraphite``, ``--enable-features=Vulkan
--use-vulkan=swiftshader``, ``--num-raster-threads=1`` and a transparent default
background (Emulation.setDefaultBackgroundColorOverride): no change beyond the noise in
SwiftShader's CPU a frame (its two worker threads per GPU process)."""

KEYS = (
    "viewers",
    "frames_sent",
    "frames_drawn_min",
    "fps_min",
    "latency_ms_p95",
    "server_cpu_ms_per_frame",
    "mean_abs_diff_vs_gl",
    "browser_cpu_ms_per_frame",
)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--viewers", type=positive_int, default=4, metavar="N", help="pages (default 4)"
    )
    add_artset(parser, default="blue", help="art set name or folder (default blue)")
    parser.add_argument(
        "--threads",
        action="store_true",
        help="also print the browsers' CPU by process type and thread (ms, on stderr)",
    )
    parser.add_argument(
        "--seconds", type=positive_int, default=10, metavar="S", help="recording (default 10 s)"
    )


def _recording(folder: Path, seconds: int) -> Path:
    from inkface.bench.render import walk
    from inkface.protocol import Recording, quantise, write_recording

    codes = quantise(walk(seconds * 30))
    path = folder / "bench-web.ifp"
    write_recording(path, Recording(fps=30.0, codes=codes, tracked=np.ones(len(codes), bool)))
    return path


def gl_difference(artset_name: str, codes: list[int], rgba: bytes, size: tuple[int, int]) -> float:
    """Mean |page over white - GL over white| (R, G, B, 8-bit levels) for ``codes``."""
    from inkface.protocol import dequantise
    from inkface.receiver import gl
    from inkface.receiver.artset import load_artset

    width, height = size
    page = np.frombuffer(rgba, np.uint8).reshape(height, width, 4).astype(np.float64)
    over_white = page[..., :3] + (255.0 - page[..., 3:4])  # premultiplied "over" white
    ctx = gl.create_context()
    try:
        with gl.Renderer(ctx, load_artset(artset_name), size=size) as renderer:
            frame = renderer.render(dequantise(np.array(codes, np.uint8)), 0)
    finally:
        ctx.release()
    return float(np.abs(over_white - frame[..., :3]).mean())


class _Window:
    """The playback window's marks: the server thread's CPU clock and every browser's
    threads (inkface.headless.group_threads) as the first frame goes out and as the
    recording ends."""

    def __init__(self) -> None:
        self.server: dict[str, float] = {}
        self.threads: dict[str, dict[tuple[int, int], tuple[str, float]]] = {}
        self.groups: set[int] = set()

    def browser_cpu_s(self) -> float:
        start, end = self.threads.get("start", {}), self.threads.get("end", {})
        return sum(seconds - start.get(key, ("", 0.0))[1] for key, (_, seconds) in end.items())

    def by_thread(self) -> dict[str, float]:
        """CPU seconds in the window by "process-type/thread-name", summed over browsers."""
        start, end = self.threads.get("start", {}), self.threads.get("end", {})
        out: dict[str, float] = {}
        for key, (name, seconds) in end.items():
            out[name] = out.get(name, 0.0) + seconds - start.get(key, ("", 0.0))[1]
        return dict(sorted(out.items(), key=lambda item: -item[1]))


async def _viewers(url: str, count: int, done: Any, window: _Window) -> tuple[list[Any], Any]:
    from inkface.headless import Browser, group_threads

    async with contextlib.AsyncExitStack() as stack:
        pages = []
        for _ in range(count):  # a browser each, as viewers are (BROWSER_FLAGS)
            browser = await stack.enter_async_context(Browser(extra_flags=BROWSER_FLAGS))
            assert browser.group is not None
            window.groups.add(browser.group)
            pages.append(await browser.open_first(url))
        for page in pages:
            ready = "window.inkface && (window.inkface.ready || window.inkface.error)"
            await page.wait_for(ready, 120)
            error = await page.evaluate("window.inkface.error")
            if error:
                raise RuntimeError(f"the page failed: {error}")
        while not done():
            if "start" in window.server and "start" not in window.threads:
                window.threads["start"] = group_threads(window.groups)
            await asyncio.sleep(0.05)
        window.threads["end"] = group_threads(window.groups)
        drawn = "window.inkface.stats().frames_drawn"
        drawn_at_end = [await page.evaluate(drawn) for page in pages]
        await asyncio.sleep(0.3)  # the playout's delay: the last frames get drawn
        for page in pages:
            await page.evaluate("window.inkface.report()")
        last = await pages[0].evaluate("window.inkface.captureLast()")
        await asyncio.sleep(0.3)
        return drawn_at_end, last


def measure(viewers: int, artset: str, seconds: int) -> dict[str, Any]:
    from inkface.commands.web import WebConfig, serve_in_thread

    with tempfile.TemporaryDirectory(prefix="inkface-bench-web-") as tmp:
        config = WebConfig(
            listen=("127.0.0.1", 0), artset=artset, recording=_recording(Path(tmp), seconds),
            wait_viewers=viewers,
        )  # fmt: skip
        thread = serve_in_thread(config)
        server = thread.server
        assert server is not None
        window = _Window()
        try:

            def done() -> bool:
                if "start" not in window.server and server.hub.frames_sent:
                    window.server["start"] = thread.call(time.thread_time)
                finished = bool(thread.call(server.recording_done.is_set))
                if finished and "end" not in window.server:
                    window.server["end"] = thread.call(time.thread_time)
                return finished

            drawn, last = asyncio.run(_viewers(server.url, viewers, done, window))
            stats_url = server.url.replace("/?", "/stats.json?")
            with urllib.request.urlopen(stats_url, timeout=10) as reply:
                stats = json.loads(reply.read())
        finally:
            thread.stop()
        cpu = window.server
    frames = int(stats["frames_sent"])
    pages = [v for v in stats["viewers"] if v.get("frames_drawn") is not None]
    latencies = [v["latency_ms_p95"] for v in pages if v["latency_ms_p95"] is not None]
    pixels = base64.b64decode(last["pixels"])
    return {
        "viewers": viewers,
        "frames_sent": frames,
        "frames_drawn_min": min((int(v["frames_drawn"]) for v in pages), default=0),
        "fps_min": round(min((float(v["fps"]) for v in pages), default=0.0), 2),
        "latency_ms_p95": round(max(latencies), 1) if latencies else None,
        "server_cpu_ms_per_frame": round(
            (cpu.get("end", 0.0) - cpu.get("start", 0.0)) * 1000 / max(frames, 1), 4
        ),
        "mean_abs_diff_vs_gl": round(gl_difference(artset, last["codes"], pixels, (640, 480)), 3),
        "browser_cpu_ms_per_frame": round(
            window.browser_cpu_s() * 1000 / max(sum(int(n or 0) for n in drawn), 1), 2
        ),
        "browser_threads_ms": {
            name: round(seconds * 1000, 1) for name, seconds in window.by_thread().items()
        },
    }


def run(args: argparse.Namespace) -> int:
    result = measure(args.viewers, args.artset, args.seconds)
    if args.threads:
        print(json.dumps(result["browser_threads_ms"], indent=1), file=sys.stderr)
    if args.json:
        print(json.dumps({key: result[key] for key in KEYS}))
    else:
        print(
            f"{result['viewers']} viewers: {result['frames_sent']} frames sent, slowest page "
            f"{result['fps_min']} fps ({result['frames_drawn_min']} drawn), latency p95 "
            f"{result['latency_ms_p95']} ms, server {result['server_cpu_ms_per_frame']} ms CPU "
            f"a frame, {result['mean_abs_diff_vs_gl']} levels from GL"
        )
    return 0
