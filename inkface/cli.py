"""The ``inkface`` command: one front door that dispatches to subcommand modules.

Each subcommand lives in its own module exposing ``configure(parser)`` and
``run(args) -> int``; modules are imported only when their command runs, so
``inkface --help`` stays fast. A command that is not built has no entry here.

The front door also owns what every command shares: one-line usage errors
(``inkface send: error: ...``, exit 2), ``-v`` before or after the command word, a
missing optional extra named with the pip command that installs it (exit 2), and a
reader that goes away (``inkface artset list | head -1``): a quiet exit with status 141,
128 + SIGPIPE, what git and coreutils give when they die of the signal.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import logging
import os
import signal
import sys
from collections.abc import Sequence
from typing import NoReturn, Protocol, cast

from inkface import __version__
from inkface._signals import interrupt_on_signals
from inkface.protocol import InkfaceError

__all__ = [
    "BENCHES",
    "BENCH_EXTRAS",
    "COMMANDS",
    "COMMAND_EXTRAS",
    "EXTRAS",
    "CommandModule",
    "Parser",
    "VERBOSE_AFTER",
    "add_verbose",
    "configure_logging",
    "main",
    "missing_extra",
]

logger = logging.getLogger(__name__)


class CommandModule(Protocol):
    def configure(self, parser: argparse.ArgumentParser) -> None: ...

    def run(self, args: argparse.Namespace) -> int: ...


# name -> (module, one-line help). Keep alphabetical.
COMMANDS: dict[str, tuple[str, str]] = {
    "artset": (
        "inkface.commands.artset",
        "art sets: validate, list, preview, or make one from a video",
    ),
    "bridge": (
        "inkface.commands.bridge",
        "relay OpenSeeFace / VMC / our stream over UDP, converting",
    ),
    "demo": ("inkface.commands.demo", "the whole system on a built-in sample, as a video"),
    "fap": ("inkface.commands.fap", "MPEG-4 .fap files: import into / export from .ifp recordings"),
    "lipsync": ("inkface.commands.lipsync", "a voice (any audio file) into an .ifp recording"),
    "play": ("inkface.commands.play", "stream a recording over UDP or to stdout, timed"),
    "receive": ("inkface.commands.receive", "render a received parameter stream"),
    "render": ("inkface.commands.render", "render a recording offline: video, PNGs, pipe, window"),
    "room": ("inkface.commands.room", "rooms: run the embedded NATS server faces meet on"),
    "say": ("inkface.commands.say", "text to a talking cartoon: video with sound, or .ifp"),
    "send": ("inkface.commands.send", "track a face (video, webcam) and stream it over UDP"),
    "track": (
        "inkface.commands.track",
        "track a face in a video, image folder or webcam into an .ifp recording",
    ),
    "train": (
        "inkface.commands.train",
        "per-user training: pick the user's frame for each drawing",
    ),
    "web": ("inkface.commands.web", "serve the cartoon to browsers (WebGL), e.g. an OBS source"),
}

# `inkface bench NAME`: name -> (module, one-line help).
BENCHES: dict[str, tuple[str, str]] = {
    "bandwidth": (
        "inkface.bench.bandwidth",
        "bits per second of a real tracked stream at 30/15/10 fps",
    ),
    "flood": ("inkface.bench.flood", "the live receiver under a flood of junk datagrams"),
    "lipsync": ("inkface.bench.lipsync", "audio-only mouth vs phoneme timing and tracked mouths"),
    "link": ("inkface.bench.link", "a tracked stream through an emulated slow link"),
    "receive": ("inkface.bench.receive", "the live receiver beside busy processes"),
    "morph": ("inkface.bench.morph", "fast-path warp error, mapping and reference-frame cost"),
    "render": ("inkface.bench.render", "GL ms per 640x480 frame vs the numpy reference"),
    "room": ("inkface.bench.room", "a room of N faces through NATS, and M publishers beside"),
    "tracker": (
        "inkface.bench.tracker",
        "face tracker accuracy vs reference landmarks, blink labels and speed",
    ),
    "web": ("inkface.bench.web", "a recording to N headless browser viewers: fps, latency"),
}

# pyproject's optional extras: name -> the third-party modules it brings (import names).
EXTRAS: dict[str, tuple[str, ...]] = {
    "sender": ("cv2", "av"),
    "receiver": ("moderngl", "glcontext", "av", "scipy"),
    "window": ("pyglet",),
    "rooms": ("nats",),
    "web": ("aiohttp",),
    "voice": ("sounddevice",),
    "virtualcam": ("pyvirtualcam",),
    "authoring": ("psd_tools",),  # artset annotate FILE.psd
}

# The extras each command needs; play, fap and bridge run on the core dependencies.
# (``window`` is asked for only when a module of it is missing: ``-o window``.)
COMMAND_EXTRAS: dict[str, tuple[str, ...]] = {
    "artset": ("sender", "receiver"),  # preview and from-video; list and validate need none
    "bridge": (),
    "demo": ("sender", "receiver"),
    "fap": (),
    "lipsync": ("sender",),
    "play": (),
    "receive": ("receiver",),
    "render": ("receiver",),
    "room": ("rooms",),
    "say": ("sender", "receiver"),
    "send": ("sender",),
    "track": ("sender",),
    "train": ("sender", "receiver"),
    "web": ("receiver", "web"),
}
BENCH_EXTRAS: dict[str, tuple[str, ...]] = {
    "bandwidth": ("sender",),
    "flood": ("receiver",),
    "lipsync": ("sender",),
    "link": ("sender",),
    "receive": ("receiver",),
    "morph": ("sender", "receiver"),
    "render": ("receiver",),
    "room": ("rooms", "receiver"),
    "tracker": ("sender",),
    "web": ("receiver", "web"),
}

_VERBOSE_HELP = "more log output (-v info, -vv debug)"
VERBOSE_AFTER = "verbose_after"  # -v given after the command word, added to the first


def _load(module_name: str) -> CommandModule:
    return cast(CommandModule, importlib.import_module(module_name))


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line, ``PROG: error: ...``, exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def add_verbose(parser: argparse.ArgumentParser) -> None:
    """``-v``/``--verbose`` on a command's parser: counted on top of ``inkface -v``."""
    parser.add_argument(
        "-v",
        "--verbose",
        dest=VERBOSE_AFTER,
        action="count",
        default=argparse.SUPPRESS,
        help=_VERBOSE_HELP,
    )


def _build_parser(argv: Sequence[str]) -> argparse.ArgumentParser:
    parser = Parser(
        prog="inkface",
        description="Performance-driven hand-drawn animation over an 80-bit stream.",
    )
    parser.add_argument("--version", action="version", version=f"inkface {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help=_VERBOSE_HELP)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    chosen = _chosen(argv, COMMANDS)
    for name, (module_name, help_text) in sorted(COMMANDS.items()):
        child = sub.add_parser(name, help=help_text, description=help_text)
        if name == chosen:
            _load(module_name).configure(child)
            child.set_defaults(_module=module_name)
            _finish(child)
    if BENCHES:
        _add_bench(sub, argv)
    return parser


def _add_bench(sub: argparse._SubParsersAction[Parser], argv: Sequence[str]) -> None:
    bench = sub.add_parser(
        "bench",
        help="benchmarks that print their figures as JSON",
        description="Benchmarks: each prints its figures (medians, ratios) as one JSON object "
        "with --json, a short summary without. `inkface bench NAME --help` for its options.",
    )
    bench_sub = bench.add_subparsers(dest="bench", metavar="BENCH")
    rest = list(argv)[list(argv).index("bench") + 1 :] if "bench" in argv else []
    chosen = _chosen(rest, BENCHES)
    for name, (module_name, help_text) in sorted(BENCHES.items()):
        child = bench_sub.add_parser(name, help=help_text, description=help_text)
        if name == chosen:
            _load(module_name).configure(child)
            child.set_defaults(_module=module_name)
    if "bench" in argv:
        _finish(bench)


def _finish(parser: argparse.ArgumentParser) -> None:
    """``-v`` on ``parser`` and every parser below it; each names itself in its namespace
    (``_parser``: the deepest one parsed reports unrecognized arguments)."""
    add_verbose(parser)
    parser.set_defaults(_parser=parser)
    children = {
        id(child): child
        for action in parser._actions
        if isinstance(action, argparse._SubParsersAction)
        for child in action.choices.values()
    }
    for child in children.values():
        _finish(child)


def _chosen(argv: Sequence[str], table: dict[str, tuple[str, str]]) -> str | None:
    for word in argv:
        if word in table:
            return word
    return None


def _command_words(argv: Sequence[str]) -> tuple[str, ...]:
    """``("send",)``, ``("artset", "preview")``, ``("bench", "link")``, or ``()``: the
    command ``argv`` runs, as its messages name it."""
    for index, word in enumerate(argv):
        if word == "artset":
            action = next((w for w in argv[index + 1 :] if not w.startswith("-")), None)
            return ("artset",) if action is None else ("artset", action)
        if word in COMMANDS:
            return (word,)
        if word == "bench":
            bench = _chosen(argv[index + 1 :], BENCHES)
            return ("bench",) if bench is None else ("bench", bench)
    return ()


def configure_logging(verbosity: int) -> None:
    """Log lines ``inkface: LEVEL: ...`` on stderr: warnings, ``-v`` info, ``-vv`` debug.

    Handlers already in place (a host program's, pytest's) are kept.
    """
    level = logging.WARNING - 10 * min(verbosity, 2)
    log_format = "inkface: %(levelname)s: %(message)s"
    logging.basicConfig(level=level, format=log_format, stream=sys.stderr)
    if verbosity > 0:  # asked for: also when logging was set up before (a second call)
        logging.getLogger().setLevel(level)


def missing_extra(error: ModuleNotFoundError, command: Sequence[str]) -> str | None:
    """The one line for a command whose optional extra is not installed; None when the
    missing module belongs to no extra (a bug, or a broken install: let it show)."""
    module = (error.name or "").partition(".")[0]
    owners = [extra for extra, modules in EXTRAS.items() if module in modules]
    if not owners:
        return None
    needs = _extras_of(command)
    # all the command needs at once (one pip command, not one per run); else the extra
    # that only one option needs (pyglet for -o window)
    wanted = needs if any(extra in needs for extra in owners) else tuple(owners[:1])
    names = " and ".join(wanted)
    noun = "extra" if len(wanted) == 1 else "extras"
    label = " ".join(("inkface", *command))
    return (
        f"{label}: needs the {names} {noun} (missing module {module}): "
        f"pip install 'inkface[{','.join(wanted)}]'"
    )


def _extras_of(command: Sequence[str]) -> tuple[str, ...]:
    if not command:
        return ()
    if command[0] == "bench":
        return BENCH_EXTRAS.get(command[1], ()) if len(command) > 1 else ()
    return COMMAND_EXTRAS.get(command[0], ())


def main(argv: list[str] | None = None) -> int:
    """Run the ``inkface`` command line; returns the process exit code."""
    words = sys.argv[1:] if argv is None else argv
    real_process = argv is None
    try:
        code = _dispatch(words, real_process)
        sys.stdout.flush()  # here, where a reader that left is caught, not at exit
        return code
    except SystemExit:  # --help, --version, a usage error
        _flush_stdout(real_process)
        raise
    except BrokenPipeError:
        return _reader_left(real_process)
    except ModuleNotFoundError as error:
        message = missing_extra(error, _command_words(words))
        if message is None:
            raise
        print(message, file=sys.stderr)
        return 2


def _dispatch(words: list[str], real_process: bool) -> int:
    parser = _build_parser(words)
    args, unknown = parser.parse_known_args(words)
    if unknown:
        owner = cast(argparse.ArgumentParser, getattr(args, "_parser", parser))
        owner.error(f"unrecognized arguments: {' '.join(unknown)}")
    args.verbose += vars(args).pop(VERBOSE_AFTER, 0)
    configure_logging(args.verbose)
    module_name = getattr(args, "_module", None)
    if module_name is None:
        parser.print_help()
        return 2 if words else 0
    try:
        if not real_process:  # called from Python: the caller owns the signal handlers
            return _load(module_name).run(args)
        # a real process: SIGTERM unwinds like Ctrl-C, so every command cleans up (the
        # daemons' own handlers turn it into a clean stop while they run)
        with interrupt_on_signals():
            return _load(module_name).run(args)
    except BrokenPipeError:
        raise  # the reader left: no error line (main)
    except InkfaceError as error:
        print(f"inkface: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        print(
            f"inkface: error: {error.strerror or error}: {error.filename or ''}".rstrip(": "),
            file=sys.stderr,
        )
        return 2
    except KeyboardInterrupt:
        print("inkface: interrupted", file=sys.stderr)
        return 130


def _flush_stdout(real_process: bool) -> None:
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _reader_left(real_process)


def _reader_left(real_process: bool) -> int:
    """Standard output's reader has gone (``| head``): stop quietly, status 128 + SIGPIPE.

    What is still buffered goes to /dev/null, so the interpreter's last flush does not
    print "Exception ignored ... BrokenPipeError" on the way out.
    """
    if real_process:
        with contextlib.suppress(OSError, ValueError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            os.close(devnull)
    return 128 + signal.SIGPIPE


if __name__ == "__main__":
    raise SystemExit(main())
