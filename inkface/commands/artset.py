"""``inkface artset ACTION ...``: art-set tools, one sub-action per table entry.

This file knows the ACTIONS table and the two built-in actions (validate, list); the
other actions live in their own modules and are imported only when chosen.

To add an action, add one line to ACTIONS: ``"name": ("package.module", "one-line help")``
where the module has ``configure(parser)`` and ``run(args) -> int`` (like a command
module); ``"package.module:Object"`` names an object with those two functions instead.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import cast

from inkface.cli import VERBOSE_AFTER, CommandModule, Parser, add_verbose, configure_logging
from inkface.protocol import InkfaceError
from inkface.receiver import artset as artsets

# action -> (module or "module:object", one-line help). Keep alphabetical.
ACTIONS: dict[str, tuple[str, str]] = {
    "annotate": (
        "inkface.authoring.annotate",
        "propose control lines for a folder of drawings or an .ora/.psd file, write the set",
    ),
    "from-video": (
        "inkface.authoring.from_video",
        "build an art set from a video of your face (photoreal)",
    ),
    "list": (
        "inkface.commands.artset:ListAction",
        "print the installed art sets, one per line, name first",
    ),
    "preview": (
        "inkface.authoring.preview",
        "write a contact sheet: drawings, control lines, in-betweens",
    ),
    "validate": (
        "inkface.commands.artset:ValidateAction",
        "check art sets and print every problem",
    ),
}


def configure(parser: argparse.ArgumentParser) -> None:
    lines = "\n".join(
        f"  {name:<12} {help_text}" for name, (_, help_text) in sorted(ACTIONS.items())
    )
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = f"actions:\n{lines}\n\n`inkface artset ACTION --help` for an action's options."
    parser.add_argument(
        "action",
        choices=sorted(ACTIONS),
        metavar="ACTION",
        help="one of: " + ", ".join(sorted(ACTIONS)),
    )
    parser.add_argument("arguments", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)


def run(args: argparse.Namespace) -> int:
    target, help_text = ACTIONS[args.action]
    action = _load(target)
    parser = Parser(prog=f"inkface artset {args.action}", description=help_text)
    action.configure(parser)
    add_verbose(parser)
    sub_args = parser.parse_args(args.arguments)
    after = vars(sub_args).pop(VERBOSE_AFTER, 0)  # `inkface artset list -v`
    sub_args.verbose = getattr(args, "verbose", 0) + after
    if after:
        configure_logging(sub_args.verbose)
    return action.run(sub_args)


def _load(target: str) -> CommandModule:
    module_name, _, attribute = target.partition(":")
    module = importlib.import_module(module_name)
    return cast(CommandModule, getattr(module, attribute) if attribute else module)


class ValidateAction:
    """``inkface artset validate PATH...``: exit 0 when every set is valid, 1 otherwise."""

    @staticmethod
    def configure(parser: argparse.ArgumentParser) -> None:
        parser.add_argument(
            "paths",
            nargs="+",
            metavar="PATH",
            help="art-set folder, its artset.toml, or an installed set's name",
        )
        parser.add_argument(
            "--strict", action="store_true", help="treat warnings as problems too (exit 1)"
        )
        parser.add_argument(
            "-q", "--quiet", action="store_true", help="print problems only, no summary line"
        )

    @staticmethod
    def run(args: argparse.Namespace) -> int:
        failed = False
        for path in args.paths:
            problems = artsets.validate_artset(path)
            for problem in problems:
                print(problem)
            errors = sum(p.severity == "error" for p in problems)
            warnings = len(problems) - errors
            bad = errors > 0 or (args.strict and warnings > 0)
            failed |= bad
            if not args.quiet:
                verdict = "invalid" if bad else "ok"
                print(f"{path}: {verdict} ({errors} error(s), {warnings} warning(s))")
        return 1 if failed else 0


class ListAction:
    """``inkface artset list``: one installed set per line, ``NAME  style (author, licence)``."""

    @staticmethod
    def configure(parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--names", action="store_true", help="print only the names")

    @staticmethod
    def run(args: argparse.Namespace) -> int:
        import tomllib

        for name in artsets.installed_artsets():
            if args.names:
                print(name)
                continue
            try:
                with open(artsets.installed_root() / name / artsets.MANIFEST, "rb") as handle:
                    meta = tomllib.load(handle).get("meta", {})
                credit = f"{meta.get('author', '?')}, {meta.get('licence', '?')}"
                detail = f"{meta.get('style', '')} ({credit})"
            except (OSError, InkfaceError, tomllib.TOMLDecodeError, AttributeError) as error:
                detail = f"(unreadable: {error})"
            print(f"{name}\t{detail}")
        sys.stdout.flush()
        return 0
