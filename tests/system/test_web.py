"""The browser receiver in a real browser: headless Chromium (Debian's ``chromium``, software
WebGL2) driven over CDP, the server on the loopback only.

- a recording drives the page; a frame read back from the canvas matches ``inkface
  render`` of the same codes (mean absolute difference <= 3 levels at 640x480, both over
  white), and the canvas is transparent where there is no face;
- a live UDP stream at 30 fps reaches two viewers, each gets every frame and keeps up;
- the page's mapping and playout (JavaScript) agree with receiver.mapping and
  receiver.playout;
- the token guards every route but the page's static modules.
"""

from __future__ import annotations

import asyncio
import base64
import json
import threading
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("aiohttp", reason="the web extra (aiohttp) is not installed")

from inkface.headless import Browser, find_chromium  # noqa: E402
from inkface.protocol import Recording, quantise, read_recording, write_recording  # noqa: E402

pytestmark = pytest.mark.skipif(
    find_chromium() is None, reason="chromium is not installed (apt-get install chromium)"
)

TOKEN = "web-test-token"
READY = "window.inkface && (window.inkface.ready || window.inkface.error)"


def _recording(path: Path, frames: int, seed: int = 3) -> Path:
    from inkface.bench.render import walk

    codes = quantise(walk(frames, seed))
    write_recording(path, Recording(fps=30.0, codes=codes, tracked=np.ones(frames, bool)))
    return path


@pytest.fixture()
def server(request: pytest.FixtureRequest, artset_path: Path, tmp_path: Path) -> Iterator[Any]:
    from inkface.commands.web import WebConfig, serve_in_thread

    options = dict(getattr(request, "param", {}))
    if "udp" not in options:
        options.setdefault("recording", _recording(tmp_path / "walk.ifp", 90))
        options.setdefault("wait_viewers", 1)
    config = WebConfig(listen=("127.0.0.1", 0), artset=str(artset_path), token=TOKEN, **options)
    thread = serve_in_thread(config)
    yield thread
    thread.stop()


def _get(url: str) -> tuple[int, bytes]:
    try:
        with urllib.request.urlopen(url, timeout=10) as reply:
            return reply.status, reply.read()
    except urllib.error.HTTPError as error:
        return error.code, error.read()


async def _open(browser: Browser, url: str) -> Any:
    page = await browser.open(url)
    await page.wait_for(READY, 60)
    assert await page.evaluate("window.inkface.error") is None
    return page


def _pixels(capture: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(capture), np.uint8).reshape(480, 640, 4)


def test_a_frame_matches_inkface_render(server: Any, artset_path: Path, tmp_path: Path) -> None:
    from inkface import cli

    async def drive() -> tuple[dict[str, Any], dict[str, Any]]:
        async with Browser() as browser:
            page = await _open(browser, server.server.url)
            stats: dict[str, Any] = {}
            for _ in range(300):  # the recording plays: the face moves (a busy box is slower)
                await asyncio.sleep(0.1)
                stats = await page.evaluate("window.inkface.stats()")
                if stats["frames_received"] > 20 and stats["frames_drawn"] > 20:
                    break
            return await page.evaluate("window.inkface.captureLast()"), stats

    last, stats = asyncio.run(drive())
    assert stats["frames_received"] > 20 and stats["frames_drawn"] > 20
    page = _pixels(last["pixels"]).astype(np.float64)
    assert page[0, 0, 3] == 0 and page[-1, -1, 3] == 0  # transparent around the face
    assert page[..., 3].max() == 255  # and the face is there
    one = tmp_path / "one.ifp"
    codes = np.array([last["codes"]], np.uint8)
    write_recording(one, Recording(fps=30.0, codes=codes, tracked=np.ones(1, bool)))
    frames = tmp_path / "frames"
    command = ["render", str(one), "--artset", str(artset_path), "-o", f"{frames}/"]
    assert cli.main([*command, "--background", "#ffffff", "--size", "640x480"]) == 0
    from inkface.receiver.images import read_png

    rendered = read_png(sorted(frames.glob("*.png"))[0]).astype(np.float64)
    over_white = page[..., :3] + (255.0 - page[..., 3:4])
    difference = np.abs(over_white - rendered[..., :3]).mean()
    assert difference <= 3.0, difference


def test_every_part_program_matches_the_gl_renderer(server: Any, artset_path: Path) -> None:
    """part.frag is compiled for 1, 2 and 3 drawings of weight > 0 (the rest left out),
    and a part no other part overlaps gets the head over it in its own pass: frames whose
    blends use these programs match receiver.gl like the general path."""
    from inkface.bench.web import gl_difference
    from inkface.protocol import NEUTRAL, quantise

    rng = np.random.default_rng(11)
    neutral = quantise(NEUTRAL).astype(int)
    cases = [neutral, *(np.clip(neutral + rng.integers(-90, 90, 10), 0, 255) for _ in range(5))]
    for low_or_high in (0, 255):
        extreme = neutral.copy()
        extreme[3:] = low_or_high
        cases.append(extreme)

    async def drive() -> list[tuple[str, list[int]]]:
        async with Browser() as browser:
            page = await _open(browser, server.server.url)
            out = []
            drawings = "window.inkface.renderer.parts.map((part) => part.drawings)"
            for codes in cases:
                capture = f"window.inkface.capture({json.dumps(codes.tolist())})"
                out.append((await page.evaluate(capture), await page.evaluate(drawings)))
            return out

    used: set[int] = set()
    for codes, (pixels, drawings) in zip(cases, asyncio.run(drive()), strict=True):
        rgba = base64.b64decode(pixels)
        difference = gl_difference(str(artset_path), codes.tolist(), rgba, (640, 480))
        assert difference <= 3.0, (codes.tolist(), drawings, difference)
        used.update(drawings)
    assert len(used) >= 2, used  # more than one of the programs was drawn with


@pytest.mark.parametrize("server", [{"udp": ("127.0.0.1", 0)}], indirect=True)
def test_two_viewers_get_every_frame_of_a_live_udp_stream(server: Any, tmp_path: Path) -> None:
    from inkface import cli

    recording = _recording(tmp_path / "live.ifp", 90, seed=5)
    target = f"127.0.0.1:{server.server.udp_address[1]}"

    async def drive() -> list[dict[str, Any]]:
        async with Browser() as browser:
            pages = [await _open(browser, server.server.url) for _ in range(2)]
            await asyncio.sleep(0.5)
            sender = threading.Thread(
                target=cli.main, args=(["play", str(recording), "--to", target],)
            )
            sender.start()
            await asyncio.to_thread(sender.join, 30)
            await asyncio.sleep(0.5)
            for page in pages:
                await page.evaluate("window.inkface.report()")
            await asyncio.sleep(0.3)
            return [await page.evaluate("window.inkface.stats()") for page in pages]

    stats = asyncio.run(drive())
    frames = len(read_recording(recording))
    assert server.server.hub.frames_sent == frames
    for viewer in stats:
        assert viewer["frames_received"] == frames and viewer["frames_dropped"] == 0, viewer
        # keeps up: it draws the newest frame, nothing queues behind it (the rate itself
        # is what `inkface bench web` measures; a test on a shared box asserts counts)
        assert viewer["frames_drawn"] > 0, viewer
        assert viewer["drawn_after_seq"] == viewer["last_received_seq"], viewer
    status, body = _get(server.server.url.replace("/?", "/stats.json?"))
    reported = json.loads(body)["viewers"]
    assert status == 200 and len(reported) == 2
    assert {"id", "frames_received", "frames_drawn", "fps", "latency_ms_p95"} <= set(reported[0])


MAPPING_JS = """
(async () => {
  const { Mapping } = await import('./web/mapping.js');
  const parts = window.inkface.manifest.parts;
  const queries = %s;
  return parts.map((part, p) => queries[p].map((q) => new Mapping(part.mapping).blend(q)));
})()
"""

PLAYOUT_JS = """
(async () => {
  const { Playout, defaultConfig } = await import('./web/playout.js');
  const playout = new Playout(window.inkface.manifest.params.neutral, defaultConfig(30));
  const out = [];
  for (const [kind, ...args] of %s) {
    if (kind === 'push') playout.push(args[0], args[1], args[2], args[3]);
    else out.push(Array.from(playout.expressionAt(args[0]).params));
  }
  return out;
})()
"""


def test_the_page_maps_and_plays_out_like_the_receiver(server: Any, artset_path: Path) -> None:
    from inkface.protocol import NEUTRAL
    from inkface.receiver.artset import load_artset
    from inkface.receiver.playout import Playout

    artset = load_artset(artset_path)
    rng = np.random.default_rng(7)
    queries = []
    for part in artset.parts:
        spread = part.training_points.std(axis=0) + 0.05
        centre = part.training_points.mean(axis=0)
        queries.append((centre + rng.normal(0, 2, (40, len(centre))) * spread).tolist())
    script: list[list[Any]] = []
    playout = Playout()
    expected = []
    now = 10.0
    for frame in [*range(10), *range(16, 20)]:  # a short gap after frame 9
        media = frame / 30
        params = (NEUTRAL + rng.normal(0, 0.02, 10)).tolist()
        now = 10.0 + media + abs(rng.normal(0, 0.01))
        script.append(["push", media, params, True, now])
        playout.push(media, params, True, now)
        script.append(["at", now + 0.005])
        expected.append(playout.expression_at(now + 0.005).params)
    for later in (0.2, 0.6, 0.9, 1.5):  # hold, ease, neutral
        script.append(["at", now + later])
        expected.append(playout.expression_at(now + later).params)

    async def drive() -> tuple[Any, Any]:
        async with Browser() as browser:
            page = await _open(browser, server.server.url)
            blends = await page.evaluate(MAPPING_JS % json.dumps(queries))
            return blends, await page.evaluate(PLAYOUT_JS % json.dumps(script))

    blends, played = asyncio.run(drive())
    for part, part_blends, part_queries in zip(artset.parts, blends, queries, strict=True):
        for blend, query in zip(part_blends, part_queries, strict=True):
            want = part.mapping.blend(np.array(query)).dense(len(part.drawings))
            got = np.zeros(len(part.drawings))
            np.add.at(got, blend["indices"], blend["weights"])
            np.testing.assert_allclose(got, want, atol=1e-9)
    np.testing.assert_allclose(np.array(played), np.array(expected), atol=1e-9)


def test_the_token_guards_every_route_but_the_static_modules(server: Any) -> None:
    base = server.server.url.split("?")[0]
    for path in ("", "stats.json", "artset/manifest.json", "stream"):
        assert _get(f"{base}{path}")[0] == 403, path
        assert _get(f"{base}{path}?token=wrong-token")[0] == 403, path
    assert _get(f"{base}?token={TOKEN}")[0] == 200
    status, body = _get(f"{base}artset/manifest.json?token={TOKEN}")
    assert status == 200 and json.loads(body)["format"] == "inkface-web-1"
    assert _get(f"{base}web/main.js")[0] == 200
    assert _get(f"{base}web/nothing.js")[0] == 404
