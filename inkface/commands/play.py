"""``inkface play REC.ifp (--to HOST:PORT | --stdout) [--speed X]``: stream a recording.

Over UDP the frames go through a SenderSession as ``inkface send`` would send them; on
standard output they go as an ``.ifp`` stream (header, frames, end) for
``inkface receive --stdin``. ``--speed 1`` keeps the recording's timing, ``2`` is twice
as fast, ``0`` as fast as possible.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from inkface._addr import host_port, read_key, resolve
from inkface._options import add_key_file
from inkface._signals import stop_on_signals
from inkface.protocol import InkfaceError, Recording

__all__ = ["PlayError", "configure", "run", "play_udp", "play_stream"]

logger = logging.getLogger(__name__)


class PlayError(InkfaceError):
    """A bad ``inkface play`` option: speed, destination, or where the stream goes."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recording", type=Path, metavar="REC", help=".ifp (or .fap) recording")
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--to", type=host_port, metavar="HOST:PORT", help="send over UDP")
    where.add_argument(
        "--stdout", action="store_true", help="write an .ifp stream to standard output"
    )
    where.add_argument("--room", metavar="NAME", help="publish into this room (NATS)")
    parser.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="1 = original timing (default), 0 = as fast as possible",
    )
    parser.add_argument("--format", choices=("ours", "fap"), default="ours", help="UDP payload")
    add_key_file(parser, help="pre-shared key (UDP)")
    from inkface.rooms import add_room_options

    add_room_options(parser, artset=True, room=False)


def _read(path: Path) -> Recording:
    from inkface.protocol import read_any_recording

    recording = read_any_recording(path)
    if recording.truncated:
        logger.warning(
            "recording %s ended early: playing its %d whole frames", path, len(recording)
        )
    return recording


def _pace(start: float, t: float, speed: float, stop: threading.Event) -> bool:
    """Wait until media time ``t``; False when stopped."""
    if speed <= 0:
        return not stop.is_set()
    delay = start + t / speed - time.monotonic()
    return not (delay > 0 and stop.wait(delay)) and not stop.is_set()


def play_udp(
    recording: Recording,
    to: tuple[str, int],
    speed: float = 1.0,
    fmt: str = "ours",
    key: bytes | None = None,
    stop: threading.Event | None = None,
    transport: Any = None,
) -> int:
    """Send every frame of ``recording`` to ``to``; the number of datagrams sent.

    ``transport``: something with ``sendto`` and ``close`` in the socket's place (a room's
    ``sender.room.RoomPublisher``); ``to`` is then not used."""
    from inkface.sender.wire import make_encoder

    stop = stop or threading.Event()
    encoder = make_encoder(recording.fps, fmt, key, clock=time.time)
    family = socket.AF_INET6 if ":" in to[0] else socket.AF_INET
    sock = transport if transport is not None else socket.socket(family, socket.SOCK_DGRAM)
    params = recording.parameters()
    sent = 0
    start = time.monotonic()
    try:
        for t, values, tracked in zip(
            recording.frame_times(), params, recording.tracked, strict=True
        ):
            if not _pace(start, float(t), speed, stop):
                break
            _, datagrams = encoder.encode(values if tracked else None, bool(tracked), time.time())
            for data in datagrams:
                _sendto(sock, data, to)
                sent += 1
            if speed <= 0 and sent % 8 == 0:
                time.sleep(0.0005)  # as fast as possible, without overrunning a socket buffer
        for data in encoder.flush(time.time()):
            _sendto(sock, data, to)
            sent += 1
    finally:
        sock.close()
    return sent


def _sendto(sock: socket.socket, data: bytes, to: tuple[str, int]) -> None:
    with contextlib.suppress(ConnectionRefusedError):  # nobody listening (yet): keep going
        sock.sendto(data, to)


def play_stream(
    recording: Recording,
    out: BinaryIO,
    speed: float = 1.0,
    stop: threading.Event | None = None,
) -> int:
    """Write ``recording`` as an .ifp stream to the binary file ``out``, paced; frames written.

    The stream has no extra record (``recording.extra``, e.g. a .fap import's unused FAPs):
    a receiver draws the codes and has no use for it.
    """
    from inkface.protocol import RecordingEncoder

    stop = stop or threading.Event()
    encoder = RecordingEncoder(recording.fps, recording.metadata)
    out.write(encoder.header())
    out.flush()
    start = time.monotonic()
    count = 0
    for t, codes, tracked in zip(
        recording.frame_times(), recording.codes, recording.tracked, strict=True
    ):
        if not _pace(start, float(t), speed, stop):
            break
        out.write(encoder.frame(np.asarray(codes), bool(tracked), float(t)))
        if speed > 0:
            out.flush()
        count += 1
    out.write(encoder.end())
    out.flush()
    return count


def run(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.speed) and args.speed >= 0):
        raise PlayError(f"--speed is {args.speed:g}, it must be 0 (as fast as possible) or more")
    recording = _read(args.recording)
    if args.stdout and sys.stdout.isatty():
        raise PlayError(
            "refusing to write a binary stream to a terminal; "
            "pipe it into 'inkface receive --stdin'"
        )
    to = None if args.stdout or args.room else resolve(args.to, "--to")[1]
    key = None if args.stdout else read_key(args.key_file)
    stop = threading.Event()
    with stop_on_signals(stop.set):
        if args.room is not None:
            _play_room(args, recording, key, stop)
        elif to is None:  # a reader that leaves (| head) ends it as for every command: 141
            play_stream(recording, sys.stdout.buffer, args.speed, stop)
        else:
            play_udp(recording, to, args.speed, args.format, key, stop)
    return 0


def _play_room(
    args: argparse.Namespace, recording: Recording, key: bytes | None, stop: threading.Event
) -> None:
    """``--room``: the datagrams go to the room's publisher."""
    from inkface.rooms import room_publisher

    with room_publisher(
        args, "inkface play", artset=args.artset, fps=recording.fps, key=key
    ) as publisher:
        play_udp(recording, ("127.0.0.1", 0), args.speed, args.format, key, stop, publisher)
