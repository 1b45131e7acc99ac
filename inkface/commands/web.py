"""``inkface web``: the browser receiver's server (aiohttp): the page, the art set, the
frames over a WebSocket, and the viewers' stats.

Routes (every one but the page's static modules needs ``?token=``): ``/`` the page,
``/web/NAME`` its ES modules and shaders (``receiver/web/``), ``/artset/NAME`` the art
set as ``receiver.web_export`` exports it, ``/stream`` the WebSocket (23-byte frames,
``inkface.web_core``), ``/stats.json`` what the pages report. Input: a recording played
in real time (``REC.ifp``), an .ifp stream on standard input (``--stdin``), or UDP
(``--udp``) through ``receiver.relay`` with the receiver's sender lock and key rules.

aiohttp, not websockets: one well-kept library serves the HTTP routes and the WebSocket
on one port, and its client drives the test browser over CDP too.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import secrets
import sys
import threading
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web

from inkface._addr import host_port, peer, read_key, show
from inkface._options import add_artset, add_key_file, positive_int
from inkface._signals import stop_on_signals
from inkface.web_core import Hub, RecordingPacer, StatsBoard, WebError

__all__ = ["WebConfig", "WebServer", "configure", "run", "serve_in_thread"]

logger = logging.getLogger(__name__)

_TYPES = {".html": "text/html", ".js": "text/javascript", ".json": "application/json",
          ".png": "image/png", ".bin": "application/octet-stream"}  # fmt: skip


@dataclass(frozen=True, slots=True)
class WebConfig:
    """Everything ``inkface web`` can be told."""

    listen: tuple[str, int]
    """HTTP address to bind (the only one bound); port 0: the kernel picks one."""
    artset: str
    """Art set name or folder."""
    recording: Path | None = None
    """A recording to play in real time. Exactly one of recording / stdin / udp."""
    stdin: bool = False
    """Relay an .ifp stream from standard input as it comes."""
    udp: tuple[str, int] | None = None
    """Relay our UDP stream received here (sender lock, key: as ``inkface receive``)."""
    key: bytes | None = None
    """Pre-shared key for the UDP input. Default none."""
    peers: tuple[tuple[str, int | None], ...] = ()
    """Allowed UDP senders. Default: the first sender locks."""
    token: str | None = None
    """The token every URL needs; default a new random one, printed at start."""
    loop: bool = False
    """Play the recording again and again."""
    wait_viewers: int = 0
    """Start the recording once this many viewers are connected. Default at once."""
    duration_s: float | None = None
    """Stop after this many seconds. Default: until a signal."""


class WebServer:
    """The server on the running asyncio loop: ``await start()``, ``await stop()``."""

    def __init__(self, config: WebConfig) -> None:
        from inkface.protocol import read_any_recording
        from inkface.receiver.artset import load_artset
        from inkface.receiver.web_export import export_artset

        self.config = config
        self.token = config.token or secrets.token_urlsafe(12)
        self.recording = None if config.recording is None else read_any_recording(config.recording)
        if self.recording is not None and len(self.recording) == 0:
            raise WebError(f"recording {config.recording} holds no frames")
        self.exported = export_artset(load_artset(config.artset))
        self.statics = _page_files()
        self.hub = Hub()
        self.board = StatsBoard()
        self.epoch_ms = time.time() * 1000.0
        self.fps = 30.0
        self.recording_done = asyncio.Event()
        self._wakes: dict[int, asyncio.Event] = {}
        self._tasks: list[asyncio.Task[Any]] = []
        self._runner: web.AppRunner | None = None
        self._relay: Any = None
        self.address: tuple[str, int] = config.listen

    # -- lifetime ----------------------------------------------------------------------
    async def start(self) -> None:
        app = web.Application()
        app.add_routes(
            [
                web.get("/", self._index),
                web.get("/web/{name}", self._static),
                web.get("/artset/{name}", self._artset),
                web.get("/stream", self._stream),
                web.get("/stats.json", self._stats),
            ]
        )
        self._runner = web.AppRunner(app, access_log=None)
        await self._runner.setup()
        host, port = self.config.listen
        await web.TCPSite(self._runner, host, port).start()
        bound = self._runner.addresses[0]
        self.address = (str(bound[0]), int(bound[1]))
        if self.config.udp is not None:
            self._open_relay(self.config.udp)
        self.input_task = asyncio.create_task(self._input())
        self._tasks.append(self.input_task)

    @property
    def udp_address(self) -> tuple[str, int] | None:
        """Where the UDP input listens (the kernel's port for port 0), if it does."""
        return None if self._relay is None else self._relay.address

    @property
    def url(self) -> str:
        return f"http://{show(self.address)}/?token={self.token}"

    async def stop(self) -> None:
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        if self._relay is not None:
            self._relay.close()
        if self._runner is not None:
            await self._runner.cleanup()

    # -- frames in ---------------------------------------------------------------------
    def publish(
        self, codes: Any, tracked: bool, media_s: float, captured_wall_s: float, restart: bool
    ) -> None:
        if restart:
            self.hub.restart()
        self.hub.publish(codes, tracked, media_s, captured_wall_s * 1000.0 - self.epoch_ms)
        for wake in self._wakes.values():
            wake.set()

    def _set_fps(self, fps: float) -> None:
        if abs(fps - self.fps) > 1e-9:
            self.fps = fps
            self.hub.announce(json.dumps({"type": "fps", "fps": fps}))

    async def _input(self) -> None:
        config = self.config
        if self.recording is not None:
            await self._play(self.recording)
        elif config.stdin:
            await asyncio.to_thread(self._read_stdin, asyncio.get_running_loop())
        else:
            await self._relay_udp()

    async def _play(self, recording: Any) -> None:
        self._set_fps(float(recording.fps))
        while len(self.hub.viewers) < self.config.wait_viewers:
            await asyncio.sleep(0.02)
        loop = asyncio.get_running_loop()
        times = [float(t) for t in recording.frame_times()]
        pacer = RecordingPacer(
            times, loop.time(), interval=1 / recording.fps, loop=self.config.loop
        )
        codes, tracked = recording.codes.tolist(), recording.tracked.tolist()
        while (deadline := pacer.next_deadline()) is not None:
            await asyncio.sleep(max(0.0, deadline - loop.time()))
            for index, media in pacer.due(loop.time()):
                self.publish(codes[index], tracked[index], media, time.time(), False)
        self.recording_done.set()

    def _read_stdin(self, loop: asyncio.AbstractEventLoop) -> None:
        from inkface.protocol import RecordedFrame, RecordingDecoder, RecordingHeader

        decoder = RecordingDecoder()
        stream = sys.stdin.buffer
        while True:
            chunk = stream.read1(65536) if hasattr(stream, "read1") else stream.read(65536)
            for item in decoder.feed(chunk) if chunk else decoder.close():
                if isinstance(item, RecordingHeader):
                    loop.call_soon_threadsafe(self._set_fps, float(item.fps))
                elif isinstance(item, RecordedFrame):
                    args = (item.codes, item.tracked, item.time, time.time(), False)
                    loop.call_soon_threadsafe(self.publish, *args)
            if not chunk or decoder.finished:
                loop.call_soon_threadsafe(self.recording_done.set)
                return

    def _open_relay(self, listen: tuple[str, int]) -> None:
        from inkface.receiver.relay import RelayedFrame, UdpRelay

        loop = asyncio.get_running_loop()

        def relayed(frame: RelayedFrame) -> None:  # on the relay's thread
            args = (frame.codes, frame.tracked, frame.media_s, frame.captured_wall_s, frame.restart)
            loop.call_soon_threadsafe(self.publish, *args)

        config = self.config
        self._relay = UdpRelay(listen, relayed, key=config.key, peers=config.peers)
        print(f"inkface web: receiving UDP on {show(self._relay.address)}", file=sys.stderr)

    async def _relay_udp(self) -> None:
        assert self._relay is not None
        self._relay.start()
        while True:
            await asyncio.sleep(0.005)
            self._relay.poll()
            if self._relay.fps:
                self._set_fps(float(self._relay.fps))

    # -- routes ------------------------------------------------------------------------
    def _check(self, request: web.Request) -> None:
        from inkface.web_core import token_matches

        if not token_matches(request.query.get("token"), self.token):
            raise web.HTTPForbidden(text="inkface web: a valid ?token= is needed\n")

    async def _index(self, request: web.Request) -> web.Response:
        self._check(request)
        return _reply(self.statics["index.html"], "index.html")

    async def _static(self, request: web.Request) -> web.Response:
        name = request.match_info["name"]
        if name not in self.statics or name == "index.html":
            raise web.HTTPNotFound()
        return _reply(self.statics[name], name)

    async def _artset(self, request: web.Request) -> web.Response:
        self._check(request)
        name = request.match_info["name"]
        if name not in self.exported.files:
            raise web.HTTPNotFound()
        return _reply(self.exported.files[name], name)

    async def _stats(self, request: web.Request) -> web.Response:
        self._check(request)
        snapshot = self.board.snapshot(self.hub, time.monotonic())
        return web.json_response(snapshot, headers={"Cache-Control": "no-store"})

    async def _stream(self, request: web.Request) -> web.WebSocketResponse:
        self._check(request)
        try:
            viewer, queue = self.hub.join()
        except WebError as error:
            raise web.HTTPServiceUnavailable(text=f"inkface web: {error}\n") from None
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=4096)
        await ws.prepare(request)
        wake = self._wakes[viewer] = asyncio.Event()
        hello = {"type": "hello", "id": viewer, "fps": self.fps, "epoch_ms": self.epoch_ms}
        await ws.send_str(json.dumps(hello))
        sender = asyncio.create_task(self._send(ws, queue, wake))
        try:
            async for message in ws:
                if message.type == WSMsgType.TEXT:
                    await self._from_page(ws, viewer, message.data)
        finally:
            sender.cancel()
            self.hub.leave(viewer)
            self._wakes.pop(viewer, None)
            self.board.left(viewer, time.monotonic())
        return ws

    async def _send(self, ws: web.WebSocketResponse, queue: Any, wake: asyncio.Event) -> None:
        """This viewer's frames, one at a time: a slow socket makes only its queue drop."""
        while not ws.closed:
            await wake.wait()
            wake.clear()
            while (item := queue.pop()) is not None and not ws.closed:
                if isinstance(item, str):
                    await ws.send_str(item)
                else:
                    await ws.send_bytes(item)

    async def _from_page(self, ws: web.WebSocketResponse, viewer: int, text: str) -> None:
        try:
            message = json.loads(text)
            kind = message.get("type") if isinstance(message, dict) else None
            if kind == "sync":
                reply = {"type": "sync", "t": message.get("t"), "server_ms": time.time() * 1000}
                await ws.send_str(json.dumps(reply))
            elif kind == "report":
                self.board.report(viewer, message)
        except (ValueError, WebError) as error:
            logger.debug("viewer %d: bad message: %s", viewer, error)


def _reply(data: bytes, name: str) -> web.Response:
    kind = _TYPES.get(Path(name).suffix, "text/plain")
    return web.Response(body=data, content_type=kind, headers={"Cache-Control": "no-cache"})


def _page_files() -> dict[str, bytes]:
    """Every file of ``receiver/web/`` (the page: HTML, ES modules, shaders), by name."""
    folder = resources.files("inkface.receiver").joinpath("web")
    return {item.name: item.read_bytes() for item in folder.iterdir() if item.is_file()}


class ServerThread:
    """A WebServer on an event loop of its own thread (the benchmark, tests)."""

    def __init__(self, config: WebConfig) -> None:
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._config = config
        self.server: WebServer | None = None
        self._thread = threading.Thread(target=self._main, name="inkface-web", daemon=True)
        self._thread.start()
        self._ready.wait()
        if self._error is not None:
            raise self._error

    def _main(self) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self.server = WebServer(self._config)
            self._loop.run_until_complete(self.server.start())
        except BaseException as error:  # noqa: BLE001 - handed to the starting thread
            self._error = error
            self._ready.set()
            return
        self._ready.set()
        self._loop.run_forever()

    def call(self, function: Any, *args: Any) -> Any:
        """Run ``function(*args)`` on the server's thread; its result."""

        async def inside() -> Any:
            return function(*args)

        return asyncio.run_coroutine_threadsafe(inside(), self._loop).result(10)

    def stop(self) -> None:
        if self.server is not None:
            asyncio.run_coroutine_threadsafe(self.server.stop(), self._loop).result(10)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(10)


def serve_in_thread(config: WebConfig) -> ServerThread:
    """Start a server on a thread of its own (returns once it listens)."""
    return ServerThread(config)


# -- the command -----------------------------------------------------------------------


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "input", nargs="?", type=Path, metavar="REC.ifp", help="a recording to play (.ifp or .fap)"
    )
    parser.add_argument(
        "--listen", type=host_port, required=True, metavar="HOST:PORT",
        help="HTTP address to bind (the only one bound; 0.0.0.0 for the LAN)",
    )  # fmt: skip
    add_artset(parser, required=True, help="art set name or folder")
    parser.add_argument("--udp", type=host_port, metavar="HOST:PORT", help="relay UDP from here")
    parser.add_argument("--stdin", action="store_true", help="relay an .ifp stream from stdin")
    add_key_file(parser, help="pre-shared key: accept only authenticated datagrams (--udp)")
    parser.add_argument(
        "--peer", type=peer, action="append", default=[], metavar="HOST[:PORT]",
        help="accept only this UDP sender (repeatable); default: the first sender",
    )  # fmt: skip
    parser.add_argument("--token", metavar="T", help="the URL's token (default: a random one)")
    parser.add_argument("--loop", action="store_true", help="play the recording again and again")
    parser.add_argument(
        "--wait-viewers", type=positive_int, default=0, metavar="N",
        help="start the recording once N viewers are connected",
    )  # fmt: skip
    parser.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")


def _config(args: argparse.Namespace) -> WebConfig:
    given = sum(1 for g in (args.input is not None, args.stdin, args.udp is not None) if g)
    if given != 1:
        raise WebError("give exactly one input: a recording REC.ifp, --stdin or --udp HOST:PORT")
    if args.stdin and sys.stdin.isatty():
        raise WebError("--stdin reads an .ifp stream: pipe one in (inkface play REC --stdout |)")
    if args.token is not None and (len(args.token) < 8 or not args.token.isprintable()):
        raise WebError("--token must be at least 8 printable characters")
    if args.duration is not None and not args.duration > 0:
        raise WebError(f"--duration is {args.duration:g}, it must be positive")
    return WebConfig(
        listen=args.listen, artset=args.artset, recording=args.input, stdin=args.stdin,
        udp=args.udp, key=read_key(args.key_file), peers=tuple(args.peer), token=args.token,
        loop=args.loop, wait_viewers=args.wait_viewers, duration_s=args.duration,
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    config = _config(args)
    return asyncio.run(_serve(config))


async def _serve(config: WebConfig) -> int:
    server = WebServer(config)
    try:
        await server.start()
    except OSError as error:
        raise WebError(
            f"cannot listen on {show(config.listen)}: {error.strerror or error}"
        ) from None
    print(f"inkface web: open {server.url}", file=sys.stderr)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    waiting = asyncio.create_task(stop.wait())

    def on_signal() -> None:
        loop.call_soon_threadsafe(stop.set)

    with stop_on_signals(on_signal):
        try:
            # until a signal or --duration (a recording that ends leaves the pages easing
            # to neutral), or the input fails
            await asyncio.wait(
                [waiting, server.input_task], timeout=config.duration_s,
                return_when=asyncio.FIRST_EXCEPTION,
            )  # fmt: skip
            if server.input_task.done() and server.input_task.exception() is not None:
                raise server.input_task.exception()  # type: ignore[misc]
        finally:
            waiting.cancel()
            await server.stop()
    return 0
