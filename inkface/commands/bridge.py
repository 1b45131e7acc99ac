"""``inkface bridge``: a UDP relay between OpenSeeFace, VMC and our 80-bit stream.

    inkface bridge osf  --listen 127.0.0.1:11573 --to HOST:PORT [--format ours|vmc]
    inkface bridge vmc  --listen 127.0.0.1:39540 --to HOST:PORT            (VMC in, ours out)
    inkface bridge ours --listen 0.0.0.0:PORT   --to HOST:39539 [--format vmc]

Input: OpenSeeFace records (``protocol.OsfInput``), VMC blendshapes
(``VmcInput``) or our stream (``OursInput``). Output: our stream (``protocol.SenderSession``
at a steady ``--fps``: each tick sends the newest input frame, so the frame clock runs at
the declared rate whatever the tracker's rate; a tick with no fresh input sends an
untracked frame, and after ``--idle`` seconds without input the bridge goes quiet and
starts a new stream when input returns) or VMC (``protocol.vmc_bundles``, one frame per
input frame, at once). ``BridgeCore`` is the sans-IO part (datagrams and time in,
datagrams out); ``BridgeDaemon`` owns the sockets and the loop. SIGINT/SIGTERM, ``--frames``
or ``--duration`` end it cleanly; ``--stats-json`` gets the counters every second and at
exit. The first sender heard is locked onto; datagrams from other addresses count as
``foreign``, until it has been silent for ``--idle`` seconds (a restarted tracker sends
from a new port).
"""

from __future__ import annotations

import argparse
import json
import logging
import select
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any

from inkface._addr import host_port, show
from inkface._options import add_frames, add_vmc_options, vmc_shapes
from inkface._signals import stop_on_signals
from inkface.protocol import (
    OSF_PORT,
    VMC_PORT,
    write_atomic,
)
from inkface.sender.bridge_core import BridgeConfig, BridgeCore, BridgeError, Format

__all__ = ["BridgeConfig", "BridgeCore", "BridgeDaemon", "configure", "run"]

logger = logging.getLogger(__name__)


DEFAULT_LISTEN: dict[str, tuple[str, int] | None] = {
    "osf": ("127.0.0.1", OSF_PORT),
    "vmc": ("127.0.0.1", VMC_PORT),
    "ours": None,
}
DEFAULT_FORMAT: dict[str, Format] = {"osf": "ours", "vmc": "ours", "ours": "vmc"}


class BridgeDaemon:
    """Runs a BridgeConfig: binds ``listen`` at construction (``address`` is the bound one)."""

    def __init__(self, config: BridgeConfig) -> None:
        self.config = config
        self.core = BridgeCore(config)
        self.send_errors = 0
        self._stop = threading.Event()
        self._rx = socket.socket(_family(config.listen[0]), socket.SOCK_DGRAM)
        try:
            self._rx.bind(config.listen)
        except OSError as error:
            self._rx.close()
            raise BridgeError(
                f"cannot listen on {show(config.listen)}: {error.strerror or error}"
            ) from None
        self._rx.setblocking(False)
        try:
            self._to = _resolve(config.to)
        except BridgeError:
            self._rx.close()
            raise
        self._tx = socket.socket(_family(self._to[0]), socket.SOCK_DGRAM)
        self.address: tuple[str, int] = self._rx.getsockname()[:2]

    def stop(self) -> None:
        """Ask ``run`` to end (thread- and signal-safe)."""
        self._stop.set()

    def counters(self) -> dict[str, Any]:
        counters = self.core.counters()
        counters["send_errors"] = self.send_errors
        counters["listen"] = show(self.address)
        counters["to"] = show(self.config.to)
        return counters

    def run(self) -> dict[str, Any]:
        """Relay until stopped; returns the final counters."""
        start = time.monotonic()
        deadline = start + self.config.duration if self.config.duration is not None else None
        next_stats = start
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                if deadline is not None and now >= deadline:
                    break
                if self.config.frames is not None and self.core.frames_out >= self.config.frames:
                    break
                if self.config.stats_json is not None and now >= next_stats:
                    self._write_stats()
                    next_stats = now + 1.0
                waits = [0.1, next_stats - now]
                tick = self.core.next_tick()
                if tick is not None:
                    waits.append(tick - now)
                if deadline is not None:
                    waits.append(deadline - now)
                timeout = max(0.0, min(waits))
                readable, _, _ = select.select([self._rx], [], [], timeout)
                if readable:
                    self._drain()
                now = time.monotonic()
                tick = self.core.next_tick()
                if tick is not None and now >= tick and not self._frames_done():
                    self._send(self.core.tick(time.time(), now))
            self._send(self.core.flush())
        finally:
            self._rx.close()
            self._tx.close()
            if self.config.stats_json is not None:
                self._write_stats()
        return self.counters()

    def _frames_done(self) -> bool:
        return self.config.frames is not None and self.core.frames_out >= self.config.frames

    def _drain(self) -> None:
        """Read what is queued (bounded, so a flood cannot starve the ticks)."""
        for _ in range(256):
            try:
                data, sender = self._rx.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as error:  # e.g. ICMP errors surfacing on the socket
                logger.debug("receive error: %s", error)
                return
            self._send(self.core.receive(data, sender[:2], time.time(), time.monotonic()))
            if self._frames_done():
                return

    def _send(self, datagrams: list[bytes]) -> None:
        for datagram in datagrams:
            try:
                self._tx.sendto(datagram, self._to)
            except OSError as error:
                self.send_errors += 1
                logger.debug("send error: %s", error)

    def _write_stats(self) -> None:
        path = self.config.stats_json
        assert path is not None
        text = json.dumps(self.counters(), indent=1, sort_keys=True) + "\n"
        write_atomic(path, text.encode("utf-8"), "stats", durable=False)


def _resolve(address: tuple[str, int]) -> tuple[str, int]:
    """``--to`` as a numeric address, looked up once (not per datagram); BridgeError if not."""
    host, port = address
    try:
        found = socket.getaddrinfo(host, port, _family(host), socket.SOCK_DGRAM)
    except OSError as error:
        raise BridgeError(f"cannot send to {show(address)}: {error.strerror or error}") from None
    return str(found[0][4][0]), int(found[0][4][1])


def _family(host: str) -> socket.AddressFamily:
    return socket.AF_INET6 if ":" in host else socket.AF_INET


# --- CLI -------------------------------------------------------------------------------


def configure(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = (
        "examples:\n"
        "  inkface bridge osf --to 192.168.1.20:9100            OpenSeeFace -> our stream\n"
        "  inkface bridge osf --to 127.0.0.1:39539 --format vmc  OpenSeeFace -> VSeeFace\n"
        "  inkface bridge ours --listen 0.0.0.0:9100 --to 127.0.0.1:39539\n"
        "                                                       our stream -> VMC (VSeeFace)\n"
        "see docs/bridges.md for what maps to what."
    )
    parser.add_argument(
        "source",
        choices=["osf", "vmc", "ours"],
        help="what arrives: OpenSeeFace, VMC or our stream",
    )
    parser.add_argument(
        "--listen",
        type=host_port,
        metavar="HOST:PORT",
        help=f"UDP address to receive on (default: osf 127.0.0.1:{OSF_PORT}, "
        f"vmc 127.0.0.1:{VMC_PORT}; required for ours)",
    )
    parser.add_argument(
        "--to",
        type=host_port,
        required=True,
        metavar="HOST:PORT",
        help="UDP address to send to (a name is looked up once, at start)",
    )
    parser.add_argument(
        "--format",
        choices=["ours", "vmc"],
        help="output: our 80-bit stream or VMC (default: ours; vmc for ours)",
    )
    parser.add_argument(
        "--fps",
        type=float,
        default=30.0,
        metavar="HZ",
        help="our stream's frame rate, 0.5..240 (default 30)",
    )
    parser.add_argument(
        "--hold",
        type=float,
        default=0.5,
        metavar="S",
        help="seconds an input frame stays fresh (default 0.5)",
    )
    parser.add_argument(
        "--idle",
        type=float,
        default=2.0,
        metavar="S",
        help="seconds without input before our stream goes quiet (default 2)",
    )
    parser.add_argument(
        "--face-id",
        type=int,
        metavar="ID",
        help="OpenSeeFace face id to follow (default: the first seen)",
    )
    add_vmc_options(parser)
    add_frames(parser, what="frames sent")
    parser.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    parser.add_argument(
        "--stats-json",
        type=Path,
        metavar="FILE",
        help="write counters here every second and at exit",
    )


def config_from_args(args: argparse.Namespace) -> BridgeConfig:
    listen = args.listen or DEFAULT_LISTEN[args.source]
    if listen is None:
        raise BridgeError(f"bridge {args.source} needs --listen HOST:PORT")
    return BridgeConfig(
        source=args.source,
        listen=listen,
        to=args.to,
        format=args.format or DEFAULT_FORMAT[args.source],
        fps=args.fps,
        hold=args.hold,
        idle=max(args.idle, args.hold) if args.idle > 0 else args.idle,
        face_id=args.face_id,
        vmc_shapes=vmc_shapes(args.vmc_shapes),
        vmc_emotions=args.vmc_emotions,
        vmc_head=args.vmc_head,
        frames=args.frames,
        duration=args.duration,
        stats_json=args.stats_json,
    )


def run(args: argparse.Namespace) -> int:
    config = config_from_args(args)
    daemon = BridgeDaemon(config)
    with stop_on_signals(daemon.stop):  # before the banner: a signal after it is a clean stop
        print(
            f"inkface bridge: {config.source} -> {config.format}, "
            f"listening on {show(daemon.address)}, sending to {show(config.to)}",
            file=sys.stderr,
            flush=True,
        )
        counters = daemon.run()
    print(
        f"inkface bridge: {counters['frames_in']} frames in, {counters['frames_out']} out "
        f"({counters['datagrams_out']} datagrams, {counters['bytes_out']} bytes), "
        f"{counters['malformed']} malformed, {counters['foreign']} foreign, "
        f"{counters['dropped']} dropped",
        file=sys.stderr,
    )
    return 0
