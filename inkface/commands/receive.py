"""``inkface receive``: render a stream of face parameters with an art set.

Input: ``--listen HOST:PORT`` (UDP), ``--stdin`` (an .ifp stream, e.g. from
``inkface play --stdout``) or a recording path (.ifp / .fap).
"""

from __future__ import annotations

import argparse
import ipaddress
import json
import logging
import math
import socket
import sys
from pathlib import Path
from typing import Any

from inkface._addr import host_port, peer, read_key, resolve, show
from inkface._options import (
    BackgroundError,
    add_artset,
    add_background,
    add_expressive,
    add_follow_head,
    add_frames,
    add_key_file,
    add_pixel_format,
    add_training,
    parse_background,
)
from inkface._signals import stop_on_signals
from inkface.protocol import InkfaceError
from inkface.receiver.daemon import ReceiverConfig, ReceiverDaemon

__all__ = ["ReceiveError", "configure", "listen_warning", "run", "STATS_KEYS"]

logger = logging.getLogger(__name__)


class ReceiveError(InkfaceError):
    """A bad ``inkface receive`` option (names the option and the value)."""


STATS_KEYS = (
    "datagrams",
    "frames_decoded",
    "malformed",
    "foreign",
    "lost",
    "duplicates",
    "late",
    "rendered",
    "render_ms_p50",
    "render_ms_p95",
    "latency_ms_p50",
    "latency_ms_p95",
    "display_latency_ms_p50",
    "display_latency_ms_p95",
    "render_fps",
    "degraded",
    "repeated_frames",
    "input_backlog_max",
)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "input", nargs="?", type=Path, metavar="PATH", help="a recording to render (.ifp or .fap)"
    )
    parser.add_argument(
        "--listen",
        type=host_port,
        metavar="HOST:PORT",
        help="UDP address to bind (the only one bound)",
    )
    parser.add_argument(
        "--stdin", action="store_true", help="read an .ifp stream from standard input"
    )
    parser.add_argument(
        "--input",
        dest="input_format",
        choices=("ours", "osf", "vmc"),
        default="ours",
        help="UDP payload: our stream (default), OpenSeeFace packets, or VMC blendshapes",
    )
    add_artset(parser, help="art set name or folder (needed but with --room: there it overrides)")
    parser.add_argument(
        "--sink",
        required=True,
        metavar="SINK",
        help="window, null, - (raw frames), OUT.mp4, OUT.webm, OUT.mov, FOLDER/ or "
        "virtualcam[:DEVICE] (the [virtualcam] extra)",
    )
    add_background(parser)
    add_follow_head(parser)
    add_expressive(parser)
    add_pixel_format(parser)
    add_frames(parser, what="rendered frames")
    parser.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (UDP)")
    parser.add_argument(
        "--idle-exit",
        type=float,
        metavar="S",
        help="stop S seconds after the last datagram, once one came (UDP)",
    )
    parser.add_argument(
        "--stats-json", type=Path, metavar="FILE", help="write stats here every second and at exit"
    )
    parser.add_argument("--fps", type=float, default=30.0, help="render rate (default 30)")
    parser.add_argument(
        "--size", default="640x480", metavar="WxH", help="output size (default 640x480)"
    )
    parser.add_argument(
        "--peer",
        type=peer,
        action="append",
        default=[],
        metavar="HOST[:PORT]",
        help="accept only this sender (repeatable); default: the first sender",
    )
    add_key_file(parser, help="pre-shared key: accept only authenticated datagrams")
    add_training(parser, help="training profile: per-part training points replacing the art set's")
    parser.add_argument(
        "--status",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="a live status line on standard error (default: when it is a terminal)",
    )
    parser.add_argument(
        "--degrade",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="when the CPU is short, render fewer frames, then smaller ones, and step back"
        " up when it can (default: on; UDP input)",
    )
    from inkface.rooms import add_room_options

    add_room_options(parser, name=False)


def _sources(args: argparse.Namespace) -> int:
    return sum(
        1 for given in (args.listen is not None, args.stdin, args.input is not None) if given
    )


def _check_numbers(args: argparse.Namespace) -> None:
    """--duration, --idle-exit and --fps: positive (finite) or absent (--frames: argparse)."""
    for option, value in (
        ("--duration", args.duration),
        ("--idle-exit", args.idle_exit),
        ("--fps", args.fps),
    ):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ReceiveError(f"{option} is {value:g}, it must be a positive number")
    from inkface.protocol import MAX_FPS, MIN_FPS

    if not MIN_FPS <= args.fps <= MAX_FPS:
        raise ReceiveError(f"--fps is {args.fps:g}, it must be {MIN_FPS:g}..{MAX_FPS:g}")


def _peer(host: str, port: int | None, family: int) -> tuple[str, int | None]:
    """A ``--peer`` with its host resolved in the listening socket's family."""
    _, (numeric, _) = resolve((host, port or 0), "--peer", family)
    return numeric, port


def _listen_address(listen: tuple[str, int]) -> tuple[str, int]:
    """``--listen`` resolved (IPv4 or IPv6) and checked free, so a bad one fails with its name."""
    family, address = resolve(listen, "--listen")
    with socket.socket(family, socket.SOCK_DGRAM) as probe:
        try:
            probe.bind(address)
        except OSError as error:
            reason = error.strerror or error
            raise ReceiveError(f"cannot listen on {show(listen)}: {reason}") from None
    return address


def listen_warning(listen: tuple[str, int], key: bytes | None, input_format: str) -> str | None:
    """What to warn about when ``listen`` can be reached from other machines and nothing
    but the first datagram says who may drive the face (docs/protocol.md 4.5)."""
    try:
        loopback = ipaddress.ip_address(listen[0].split("%")[0]).is_loopback
    except ValueError:
        loopback = False
    if loopback or (key is not None and input_format == "ours"):
        return None
    if input_format == "ours":
        what, remedy = "without --key-file", "--key-file FILE (the same on the sender)"
    else:
        what, remedy = f"for {input_format} packets (never authenticated)", "--peer HOST"
    return (
        f"listening on {show(listen)} {what}: anyone who can reach it can send the "
        f"face, and the first sender keeps it until it falls silent; use {remedy}"
    )


def _background(args: argparse.Namespace) -> tuple[int, ...] | Any:
    """``--background``, parsed; with alpha, the sink checked to keep it (before binding)."""
    try:
        background = parse_background(args.background)
    except BackgroundError as error:
        raise ReceiveError(str(error)) from None
    from inkface.receiver.sinks import check_alpha, see_through

    if see_through(background):
        check_alpha(args.sink, args.pixel_format)
    return background


def run(args: argparse.Namespace) -> int:
    if args.room is not None:
        return _run_room(args)
    if args.artset is None:
        raise ReceiveError("--artset NAME is needed (but with --room)")
    if _sources(args) != 1:
        raise ReceiveError(
            "give exactly one input: --listen HOST:PORT, --stdin or a recording PATH"
        )
    if args.stdin and sys.stdin.isatty():
        raise ReceiveError(
            "--stdin reads an .ifp stream: pipe one in "
            "(inkface play REC.ifp --stdout | inkface receive --stdin ...)"
        )
    from inkface.protocol import check_not_input, check_output
    from inkface.receiver.sinks import is_virtualcam, parse_size

    if args.stats_json is not None:
        check_output(args.stats_json, "stats file")
        check_not_input(args.stats_json, (args.input, args.training, args.key_file), "stats file")
    if args.sink not in ("window", "null", "-") and not is_virtualcam(args.sink):
        inputs = (args.input, args.training, args.key_file, args.background)
        check_not_input(args.sink, inputs, "sink")
    _check_numbers(args)
    background = _background(args)
    listen = None if args.listen is None else _listen_address(args.listen)
    family = socket.AF_INET6 if listen is not None and ":" in listen[0] else socket.AF_INET
    peers = tuple(_peer(host, port, family) for host, port in args.peer or ())
    config = ReceiverConfig(
        artset=args.artset,
        sink=args.sink,
        listen=listen,
        stdin=args.stdin,
        path=args.input,
        frames=args.frames,
        duration_s=args.duration,
        idle_exit_s=args.idle_exit,
        input_format=args.input_format,
        stats_json=args.stats_json,
        fps=args.fps,
        size=parse_size(args.size),
        peers=peers,
        key=read_key(args.key_file),
        training=args.training,
        status=sys.stderr.isatty() if args.status is None else args.status,
        degrade=args.degrade,
        background=background,
        pixel_format=args.pixel_format,
        follow_head=args.follow_head,
        expressive=args.expressive,
    )
    daemon = ReceiverDaemon(config)
    if daemon.address is not None:
        print(f"inkface receive: listening on {show(daemon.address)}", file=sys.stderr)
        warning = listen_warning(daemon.address, config.key, config.input_format)
        if warning is not None:
            logger.warning(warning)
    with stop_on_signals(daemon.stop):
        stats = daemon.run()
    if args.sink != "-":
        print(json.dumps({k: stats.get(k) for k in STATS_KEYS}), file=sys.stderr)
    return 0


def _run_room(args: argparse.Namespace) -> int:
    """``--room NAME``: every participant of the room in a grid (``receiver.room``)."""
    if _sources(args) != 0:
        raise ReceiveError("--room is the input: no --listen, --stdin or recording PATH with it")
    from inkface.protocol import check_output
    from inkface.receiver.room import RoomDaemon, RoomReceiverConfig
    from inkface.receiver.sinks import parse_size
    from inkface.rooms import nats_options, participant_name, room_servers

    participant_name(argparse.Namespace(room=args.room, name="receiver"))  # checks --room
    if args.stats_json is not None:
        check_output(args.stats_json, "stats file")
    _check_numbers(args)
    background = _room_background(args)
    with room_servers(args.server, "inkface receive") as urls:
        config = RoomReceiverConfig(
            room=args.room,
            servers=tuple(urls),
            sink=args.sink,
            artset=args.artset or "ink",
            override=args.artset is not None,
            size=parse_size(args.size),
            fps=args.fps,
            frames=args.frames,
            duration_s=args.duration,
            idle_exit_s=args.idle_exit,
            stats_json=args.stats_json,
            key=read_key(args.key_file),
            options=nats_options(args.creds),
            background=background,
            follow_head=args.follow_head,
        )
        daemon = RoomDaemon(config)
        with stop_on_signals(daemon.stop):
            stats = daemon.run()
    if args.sink != "-":
        keys = (*ROOM_STATS_KEYS, "participants")
        print(json.dumps({k: stats.get(k) for k in keys}), file=sys.stderr)
    return 0


def _room_background(args: argparse.Namespace) -> tuple[int, ...] | Any:
    """``--background`` for the grid: a colour or an image, opaque (the grid has no alpha)."""
    from inkface.receiver.sinks import see_through

    try:
        background = parse_background(args.background)
    except BackgroundError as error:
        raise ReceiveError(str(error)) from None
    if see_through(background):
        raise ReceiveError(
            f"--background {args.background}: a room's grid is opaque, give an opaque colour "
            "or image"
        )
    return background


ROOM_STATS_KEYS = (
    "room",
    "datagrams",
    "frames_decoded",
    "lost",
    "rendered",
    "render_fps",
    "render_ms_p50",
    "render_ms_p95",
    "latency_ms_p95",
    "faces_max",
    "joins",
    "leaves",
)
