"""Headless Chromium driven over the Chrome DevTools Protocol, for the browser receiver's
benchmark and tests: open pages, evaluate JavaScript in them, close.

This file knows how to start Debian's ``chromium`` with software WebGL (ANGLE on
SwiftShader) and no way off the loopback, and the few CDP calls the project needs
(Target.createTarget / attachToTarget, Runtime.evaluate), over aiohttp's WebSocket
client; it knows nothing about inkface's pages.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import aiohttp

from inkface.protocol import InkfaceError

__all__ = [
    "Browser", "BrowserError", "Page", "find_chromium", "group_threads", "CHROMIUM_FLAGS"
]  # fmt: skip

CHROMIUM_FLAGS = (
    "--headless=new",
    "--no-sandbox",  # root in containers and CI
    "--use-gl=angle",
    "--use-angle=swiftshader",  # software WebGL2: no GPU on this machine
    "--enable-unsafe-swiftshader",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-extensions",
    "--disable-sync",
    "--disable-component-update",
    "--disable-background-networking",
    "--disable-default-apps",
    "--disable-domain-reliability",
    "--no-pings",
    "--disable-background-timer-throttling",  # every page draws, not only the front one
    "--disable-renderer-backgrounding",
    "--disable-backgrounding-occluded-windows",
    "--autoplay-policy=no-user-gesture-required",
    # nothing but the loopback resolves: no request can leave the machine
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE localhost, EXCLUDE 127.0.0.1",
    "--window-size=640,480",
)


class BrowserError(InkfaceError):
    """Chromium could not start, or a page failed (names what and why)."""


def find_chromium() -> str | None:
    """The Chromium executable ($INKFACE_CHROMIUM, else chromium on PATH), or None."""
    given = os.environ.get("INKFACE_CHROMIUM")
    if given:
        return given
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


class Page:
    """One tab: ``evaluate`` JavaScript in it (awaiting promises, values by JSON)."""

    def __init__(self, browser: Browser, target: str, session: str) -> None:
        self.browser, self.target, self.session = browser, target, session

    async def evaluate(self, expression: str, timeout: float = 30.0) -> Any:
        result = await self.browser.call(
            "Runtime.evaluate",
            {"expression": expression, "awaitPromise": True, "returnByValue": True},
            session=self.session,
            timeout=timeout,
        )
        if "exceptionDetails" in result:
            details = result["exceptionDetails"]
            text = details.get("exception", {}).get("description") or details.get("text")
            raise BrowserError(f"page: {text}")
        return result["result"].get("value")

    async def wait_for(self, expression: str, timeout: float = 30.0) -> Any:
        """Poll ``expression`` until it is truthy; its value. BrowserError at the timeout."""
        deadline = time.monotonic() + timeout
        while True:
            value = await self.evaluate(expression)
            if value:
                return value
            if time.monotonic() > deadline:
                raise BrowserError(f"page: {expression} still false after {timeout:g} s")
            await asyncio.sleep(0.1)

    async def close(self) -> None:
        await self.browser.call("Target.closeTarget", {"targetId": self.target})


class Browser:
    """``async with Browser() as browser: page = await browser.open(url)``."""

    def __init__(self, executable: str | None = None, extra_flags: tuple[str, ...] = ()) -> None:
        found = executable or find_chromium()
        if found is None:
            raise BrowserError("no chromium on PATH (apt-get install chromium)")
        self.executable = found
        self.extra_flags = extra_flags
        self._ids = itertools.count(1)
        self._waiting: dict[int, asyncio.Future[dict[str, Any]]] = {}
        self._process: subprocess.Popen[bytes] | None = None
        self._profile: tempfile.TemporaryDirectory[str] | None = None
        self._http: aiohttp.ClientSession | None = None
        self._ws: aiohttp.ClientWebSocketResponse | None = None
        self._reader: asyncio.Task[None] | None = None

    async def __aenter__(self) -> Browser:
        self._profile = tempfile.TemporaryDirectory(
            prefix="inkface-chromium-", ignore_cleanup_errors=True
        )
        profile = Path(self._profile.name)
        command = [
            self.executable, *CHROMIUM_FLAGS, *self.extra_flags,
            f"--user-data-dir={profile}", "--remote-debugging-port=0", "about:blank",
        ]  # fmt: skip
        self._process = subprocess.Popen(
            command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            stdin=subprocess.DEVNULL, start_new_session=True,  # its own group, ended whole
        )  # fmt: skip
        try:
            url = await self._devtools_url(profile / "DevToolsActivePort")
            self._http = aiohttp.ClientSession()
            self._ws = await self._http.ws_connect(url, max_msg_size=0)
        except BaseException:
            await self.close()
            raise
        self._reader = asyncio.create_task(self._read())
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    @property
    def group(self) -> int | None:
        """The process group Chromium leads (all its processes), None when not running."""
        return None if self._process is None else self._process.pid

    async def _devtools_url(self, port_file: Path, timeout: float = 30.0) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            assert self._process is not None
            if self._process.poll() is not None:
                raise BrowserError(f"chromium exited with status {self._process.returncode}")
            with contextlib.suppress(OSError, ValueError):
                port, path = port_file.read_text().split("\n")[:2]
                return f"ws://127.0.0.1:{int(port)}{path}"
            await asyncio.sleep(0.05)
        raise BrowserError(f"chromium did not open its DevTools port within {timeout:g} s")

    async def _read(self) -> None:
        assert self._ws is not None
        async for message in self._ws:
            if message.type != aiohttp.WSMsgType.TEXT:
                continue
            data = json.loads(message.data)
            future = self._waiting.pop(data.get("id", -1), None)
            if future is not None and not future.done():
                future.set_result(data)
        for future in self._waiting.values():
            if not future.done():
                future.set_exception(BrowserError("chromium closed the DevTools connection"))

    async def call(
        self,
        method: str,
        params: dict[str, Any] | None = None,
        *,
        session: str | None = None,
        timeout: float = 30.0,
    ) -> dict[str, Any]:
        """One CDP command; its result. BrowserError with CDP's message if it failed."""
        assert self._ws is not None
        ident = next(self._ids)
        message: dict[str, Any] = {"id": ident, "method": method, "params": params or {}}
        if session is not None:
            message["sessionId"] = session
        future: asyncio.Future[dict[str, Any]] = asyncio.get_running_loop().create_future()
        self._waiting[ident] = future
        await self._ws.send_str(json.dumps(message))
        try:
            reply = await asyncio.wait_for(future, timeout)
        except TimeoutError:
            raise BrowserError(f"CDP {method}: no answer within {timeout:g} s") from None
        if "error" in reply:
            raise BrowserError(f"CDP {method}: {reply['error'].get('message')}")
        result: dict[str, Any] = reply.get("result", {})
        return result

    async def open(self, url: str) -> Page:
        """A new tab (its own window, so it is never in the background) showing ``url``.
        Its window has the browser's toolbar: the page gets less than --window-size (640 x
        393 CSS px of 640 x 480), and the toolbar is composited with it."""
        created = await self.call("Target.createTarget", {"url": url, "newWindow": True})
        target = created["targetId"]
        attached = await self.call("Target.attachToTarget", {"targetId": target, "flatten": True})
        return Page(self, target, attached["sessionId"])

    async def open_first(self, url: str) -> Page:
        """The tab Chromium started with (in its first window: with --kiosk, full screen
        and without the browser's toolbar), navigated to ``url``."""
        targets = await self.call("Target.getTargets")
        first = next((t for t in targets["targetInfos"] if t["type"] == "page"), None)
        if first is None:
            return await self.open(url)
        target = first["targetId"]
        attached = await self.call("Target.attachToTarget", {"targetId": target, "flatten": True})
        page = Page(self, target, attached["sessionId"])
        await self.call("Page.navigate", {"url": url}, session=page.session)
        return page

    async def close(self) -> None:
        if self._ws is not None:
            with contextlib.suppress(Exception):
                await self._ws.close()
        if self._reader is not None:
            self._reader.cancel()
            await asyncio.gather(self._reader, return_exceptions=True)
        if self._http is not None:
            await self._http.close()
        if self._process is not None:
            await asyncio.to_thread(_end_group, self._process)
        if self._profile is not None:
            self._profile.cleanup()
        self._ws = self._http = self._reader = self._process = self._profile = None


def group_threads(groups: set[int]) -> dict[tuple[int, int], tuple[str, float]]:
    """Every thread of the processes in ``groups`` (process group ids, as
    ``Browser.group``): (pid, tid) -> ("process-type/thread-name", CPU seconds so far,
    user + system), from /proc (Linux; empty elsewhere). Threads that ended are gone."""
    ticks = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    out: dict[tuple[int, int], tuple[str, float]] = {}
    for entry in Path("/proc").glob("[0-9]*"):
        with contextlib.suppress(OSError, ValueError, IndexError):
            if int(_stat_fields(entry / "stat")[2]) not in groups:
                continue
            kind = _process_type((entry / "cmdline").read_bytes())
            for task in (entry / "task").iterdir():
                with contextlib.suppress(OSError, ValueError, IndexError):
                    fields = _stat_fields(task / "stat")
                    name = (task / "comm").read_text().strip()
                    seconds = (int(fields[11]) + int(fields[12])) / ticks
                    out[(int(entry.name), int(task.name))] = (f"{kind}/{name}", seconds)
    return out


def _stat_fields(path: Path) -> list[str]:
    """/proc/.../stat's fields after the command name: [state, ppid, pgrp, ...]."""
    text = path.read_text()
    return text[text.rindex(")") + 2 :].split()


def _process_type(cmdline: bytes) -> str:
    for arg in cmdline.replace(b"\0", b" ").split():  # Chromium rewrites its title
        if arg.startswith(b"--type="):
            return arg[7:].decode(errors="replace")
    return "browser"


def _end_group(process: subprocess.Popen[bytes]) -> None:
    """SIGTERM to the process group Chromium leads (the wrapper script, the browser and
    its helpers), SIGKILL after 10 s; then reap it."""
    import signal

    for sig, wait in ((signal.SIGTERM, 10.0), (signal.SIGKILL, 5.0)):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, sig)
        try:
            process.wait(wait)
            time.sleep(0.2)  # helpers leave right after the browser
            return
        except subprocess.TimeoutExpired:
            continue
