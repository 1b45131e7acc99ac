"""``inkface send SOURCE --to HOST:PORT``: track a face and stream its parameters over UDP.

``--output ours`` (default) sends our stream, its payload chosen by ``--format ours|fap``
(with ``--key-file``, ``--key-interval``, ``--link-baud``); ``--output vmc`` sends each
tracked frame as VMC blendshape bundles to a VSeeFace/Warudo/VNyan VMC receiver (``--to
HOST`` means port 39539), shaped by ``--vmc-shapes``, ``--vmc-emotions``, ``--vmc-head``.
Options of one output given with the other are refused (``sender.daemon.SendError``).
``--audio FILE|DEVICE`` lets a voice drive the mouth, with SOURCE left out (the eyes then
blink by themselves) or beside it (``--mouth audio|camera|mix``; docs/voice.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from inkface._addr import peer, read_key, resolve
from inkface._options import add_frames, add_key_file, add_vmc_options, vmc_shapes
from inkface._signals import stop_on_signals
from inkface.protocol import VMC_PORT
from inkface.sender.daemon import SenderConfig, SenderDaemon, SendError

__all__ = ["configure", "run"]


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "source",
        metavar="SOURCE",
        nargs="?",
        help="video file, image folder, webcam (index 0, 1..., /dev/videoN, or video=NAME on "
        "Windows), or 'sample' (the built-in sample video)",
    )
    _add_camera_options(parser)
    _add_voice_options(parser)
    parser.add_argument(
        "--to",
        type=peer,
        metavar="HOST:PORT",
        help=f"the receiver's UDP address (--output vmc: HOST alone means port {VMC_PORT}); "
        "or --room",
    )
    parser.add_argument(
        "--output",
        choices=("ours", "vmc"),
        default="ours",
        help="our 80-bit stream (default) or VMC blendshapes for a VMC avatar app",
    )
    parser.add_argument(
        "--fps",
        type=int,
        choices=(30, 15, 10),
        default=30,
        help="stream rate; the source rate is averaged down to it (default 30)",
    )
    parser.add_argument(
        "--record", type=Path, metavar="REC.ifp", help="also write the frames sent as a recording"
    )
    parser.add_argument("--profile", type=Path, metavar="FILE", help="tracker calibration profile")
    parser.add_argument(
        "--calibrate",
        type=float,
        default=None,
        metavar="S",
        help="first hold a neutral face for S seconds: calibrate the --profile FILE from them "
        "(replacing it), then send with it",
    )
    parser.add_argument(
        "--realtime",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="pace file sources at their frame rate (default: yes for files)",
    )
    parser.add_argument(
        "--format",
        choices=("ours", "fap"),
        default="ours",
        help="--output ours payload: the ten parameters (ours) or MPEG-4 FAP frames",
    )
    add_key_file(parser, help="pre-shared key: authenticate every datagram")
    parser.add_argument(
        "--key-interval",
        type=int,
        metavar="FRAMES",
        help="frames between key datagrams, which let a receiver join (default: one second;"
        " 20 s with --link-baud on a line where a key outlasts the latency budget, e.g. 800)",
    )
    parser.add_argument(
        "--link-baud",
        type=float,
        metavar="B",
        help="rate control for a slow link of B bit/s of UDP payload (e.g. 2400)",
    )
    add_frames(parser, what="source frames")
    add_vmc_options(parser, context="--output vmc: ")
    from inkface.rooms import add_room_options

    add_room_options(parser, artset=True)


def _add_camera_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("camera")
    group.add_argument(
        "--list-cameras",
        action="store_true",
        help="list the cameras (INDEX, PATH, NAME, WxH@FPS modes; tab-separated) or 'none', "
        "and exit",
    )
    group.add_argument(
        "--camera-size", metavar="WxH", help="ask the camera for this capture size, e.g. 1280x720"
    )
    group.add_argument(
        "--camera-fps", type=float, metavar="N", help="ask the camera for N frames per second"
    )
    group.add_argument(
        "--preview",
        action="store_true",
        help="show the camera with the tracked features, fps and tracking state in a window",
    )


def _add_voice_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("voice (docs/voice.md)")
    group.add_argument(
        "--audio",
        metavar="FILE|DEVICE",
        help="a sound file (or a video's sound), or an input device ('default', an index, "
        "part of a name; the voice extra): the voice drives the mouth; SOURCE may be left "
        "out, then the eyes blink by themselves",
    )
    group.add_argument(
        "--mouth",
        choices=("audio", "camera", "mix"),
        help="with --audio and a camera: the voice drives the mouth (audio, the default), "
        "the camera does (camera), or the voice moves the camera's lips while it is heard "
        "(mix)",
    )


def _camera_settings(args: argparse.Namespace) -> Any:
    """``--camera-size``/``--camera-fps`` as ``sender.capture.CameraSettings`` (or None)."""
    if args.camera_size is None and args.camera_fps is None:
        return None
    from inkface.sender.capture import CameraSettings, parse_camera_size

    size = None if args.camera_size is None else parse_camera_size(args.camera_size)
    return CameraSettings(size=size, fps=args.camera_fps)


def _list_cameras() -> int:
    from inkface.sender.capture import camera_lines, list_cameras

    for line in camera_lines(list_cameras()):
        print(line)
    return 0


def _open_daemon(config: SenderConfig, args: argparse.Namespace, **options: Any) -> SenderDaemon:
    """The daemon, with the camera options; says what a camera gave for what was asked."""
    from inkface.sender.capture import capture_report

    camera = _camera_settings(args)
    daemon = SenderDaemon(config, camera=camera, preview=args.preview, **options)
    report = capture_report(daemon.source, camera)
    if report is not None:
        print(f"inkface send: {report}", file=sys.stderr)
    return daemon


def _destination(address: tuple[str, int | None], output: str) -> tuple[str, int]:
    """``--to`` with its port: HOST alone is the VMC port for ``--output vmc``."""
    host, port = address
    if port is None:
        if output != "vmc":
            raise SendError(f"--to {host}: --output {output} needs HOST:PORT")
        port = VMC_PORT
    return _resolve((host, port))


def _resolve(address: tuple[str, int]) -> tuple[str, int]:
    """``--to`` as a numeric address, IPv4 or IPv6 (the socket follows its family)."""
    return resolve(address, "--to")[1]


def _progress() -> Callable[[int, int], None] | None:
    """A progress line for the first-use rendering of the sample, on a terminal only."""
    from inkface.sample_video import ProgressLine

    if not sys.stderr.isatty():
        return None
    return ProgressLine("inkface send: rendering the built-in sample video (first use)")


def _calibrate(args: argparse.Namespace, config: SenderConfig) -> None:
    """``--calibrate S``: track the first S seconds of the source (a neutral face) and
    store the profile in ``--profile FILE`` before sending."""
    if args.profile is None or config.source is None or not args.calibrate > 0:
        raise SendError("--calibrate S needs S > 0 seconds, a SOURCE and --profile FILE")
    from inkface.sender.profile import save_profile
    from inkface.tracking import calibrate_neutral

    print(f"inkface send: hold a neutral face for {args.calibrate:g} s", file=sys.stderr)
    profile = calibrate_neutral(config.source, args.calibrate)
    save_profile(args.profile, profile)
    print(f"inkface send: calibrated {args.profile} from {profile.frames} frames", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    if args.list_cameras:
        return _list_cameras()
    if args.source is None and args.audio is None:
        raise SendError(
            "give a SOURCE (a file, a folder, a camera, or 'sample'), --audio FILE|DEVICE, or both"
        )
    if args.source is None and args.preview:
        raise SendError("--preview shows a camera: give a SOURCE beside --audio")
    if (args.to is None) == (args.room is None):
        raise SendError("give --to HOST:PORT or --room NAME (one of them)")
    from inkface.sample_video import resolve_source

    if args.record is not None:
        from inkface.protocol import check_not_input

        inputs = (args.source, args.profile, args.key_file, args.audio)
        check_not_input(args.record, inputs, "recording")  # it is replaced at start
    config = SenderConfig(
        source=args.source,
        to=_destination(args.to, args.output) if args.room is None else ("127.0.0.1", 0),
        fps=args.fps,
        record=args.record,
        profile=args.profile,
        realtime=args.realtime,
        format=args.format,
        key=read_key(args.key_file),
        max_frames=args.frames,
        status=sys.stderr.isatty(),
        link_baud=args.link_baud,
        key_interval=args.key_interval,
        output=args.output,
        vmc_shapes=vmc_shapes(args.vmc_shapes),
        vmc_emotions=args.vmc_emotions,
        vmc_head=args.vmc_head,
        audio=args.audio,
        mouth=args.mouth,
    )
    if args.source is not None:
        source = resolve_source(args.source, progress=_progress())
        config = dataclasses.replace(config, source=source)
    if args.calibrate is not None:
        _calibrate(args, config)
    if args.room is not None:
        stats = _run_room(args, config)
    else:
        daemon = _open_daemon(config, args)
        with stop_on_signals(daemon.stop):
            stats = daemon.run()
    if not config.status:
        s = stats.as_dict()
        what = "VMC frames" if config.output == "vmc" else "frames"
        print(
            f"inkface send: {s['frames_sent']} {what} in {s['datagrams']} datagrams, "
            f"face in {s['tracked']}/{s['tracker_frames']} tracked frames; of "
            f"{s['source_frames']} captured, {s['dropped']} dropped for lack of CPU",
            file=sys.stderr,
        )
    return 0


def _run_room(args: argparse.Namespace, config: SenderConfig) -> Any:
    """``--room``: the stream's datagrams go to the room's publisher, not a socket."""
    from inkface.rooms import room_publisher

    if config.output != "ours":
        raise SendError("--room carries our stream: --output vmc goes with --to only")
    with room_publisher(
        args, "inkface send", artset=args.artset, fps=float(config.fps), key=config.key
    ) as publisher:
        daemon = _open_daemon(config, args, transport=publisher)
        with stop_on_signals(daemon.stop):
            return daemon.run()
