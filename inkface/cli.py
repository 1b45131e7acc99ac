"""The ``inkface`` command: one front door that dispatches to subcommand modules.

Each subcommand lives in its own module exposing ``configure(parser)`` and
``run(args) -> int``; modules are imported only when their command runs, so
``inkface --help`` stays fast. A command that is not built has no entry here.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence
from typing import NoReturn, Protocol, cast

from inkface import __version__
from inkface._signals import interrupt_on_signals
from inkface.protocol import InkfaceError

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
    "play": ("inkface.commands.play", "stream a recording over UDP or to stdout, timed"),
    "receive": ("inkface.commands.receive", "render a received parameter stream"),
    "render": ("inkface.commands.render", "render a recording offline: video, PNGs, pipe, window"),
    "send": ("inkface.commands.send", "track a face (video, webcam) and stream it over UDP"),
    "track": (
        "inkface.commands.track",
        "track a face in a video, image folder or webcam into an .ifp recording",
    ),
    "train": (
        "inkface.commands.train",
        "per-user training: pick the user's frame for each drawing",
    ),
}

# `inkface bench NAME`: name -> (module, one-line help).
BENCHES: dict[str, tuple[str, str]] = {
    "bandwidth": (
        "inkface.bench.bandwidth",
        "bits per second of a real tracked stream at 30/15/10 fps",
    ),
    "flood": ("inkface.bench.flood", "the live receiver under a flood of junk datagrams"),
    "link": ("inkface.bench.link", "a tracked stream through an emulated slow link"),
    "receive": ("inkface.bench.receive", "the live receiver beside busy processes"),
    "morph": ("inkface.bench.morph", "fast-path warp error, mapping and reference-frame cost"),
    "render": ("inkface.bench.render", "GL ms per 640x480 frame vs the numpy reference"),
    "tracker": (
        "inkface.bench.tracker",
        "face tracker accuracy vs reference landmarks, blink labels and speed",
    ),
}


def _load(module_name: str) -> CommandModule:
    return cast(CommandModule, importlib.import_module(module_name))


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line, ``inkface: error: ...``, exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"inkface: error: {self.prog}: {message} (see {self.prog} --help)\n")


def _build_parser(argv: Sequence[str]) -> argparse.ArgumentParser:
    parser = Parser(
        prog="inkface",
        description="Performance-driven hand-drawn animation over an 80-bit stream.",
    )
    parser.add_argument("--version", action="version", version=f"inkface {__version__}")
    parser.add_argument(
        "-v", "--verbose", action="count", default=0, help="more log output (-v info, -vv debug)"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    chosen = _chosen(argv, COMMANDS)
    for name, (module_name, help_text) in sorted(COMMANDS.items()):
        child = sub.add_parser(name, help=help_text, description=help_text)
        if name == chosen:
            _load(module_name).configure(child)
            child.set_defaults(_module=module_name)
    if BENCHES:
        _add_bench(sub, argv)
    return parser


def _add_bench(
    sub: argparse._SubParsersAction[argparse.ArgumentParser], argv: Sequence[str]
) -> None:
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


def _chosen(argv: Sequence[str], table: dict[str, tuple[str, str]]) -> str | None:
    for word in argv:
        if word in table:
            return word
    return None


def _configure_logging(verbosity: int) -> None:
    level = logging.WARNING - 10 * min(verbosity, 2)
    logging.basicConfig(
        level=level, format="inkface: %(levelname)s: %(message)s", stream=sys.stderr
    )


def main(argv: list[str] | None = None) -> int:
    """Run the ``inkface`` command line; returns the process exit code."""
    words = sys.argv[1:] if argv is None else argv
    parser = _build_parser(words)
    args = parser.parse_args(words)
    _configure_logging(args.verbose)
    module_name = getattr(args, "_module", None)
    if module_name is None:
        parser.print_help()
        return 2 if words else 0
    try:
        if argv is not None:  # called from Python: the caller owns the signal handlers
            return _load(module_name).run(args)
        # a real process: SIGTERM unwinds like Ctrl-C, so every command cleans up (the
        # daemons' own handlers turn it into a clean stop while they run)
        with interrupt_on_signals():
            return _load(module_name).run(args)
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


if __name__ == "__main__":
    raise SystemExit(main())
