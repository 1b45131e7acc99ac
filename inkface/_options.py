"""The command-line options several commands share, defined once.

Each ``add_*`` adds one option (or one group) to a parser with the same spelling, type,
metavar and validation everywhere; a command passes only what differs (its default, the
word its help uses for a frame). Flags are interfaces: keep their spelling.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = [
    "add_artset",
    "add_data_dir",
    "add_frames",
    "add_key_file",
    "add_training",
    "add_vmc_options",
    "positive_int",
    "vmc_shapes",
]


def positive_int(text: str) -> int:
    """argparse type: an integer of at least 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is not at least 1")
    return value


def add_artset(
    parser: argparse.ArgumentParser,
    *,
    required: bool = False,
    default: str | None = None,
    help: str = "art set: an installed name (inkface artset list) or a folder",
) -> None:
    """``--artset NAME``: an installed art set's name or an art-set folder."""
    parser.add_argument("--artset", required=required, default=default, metavar="NAME", help=help)


def add_frames(
    parser: argparse.ArgumentParser,
    *,
    what: str = "frames",
    default: int | None = None,
) -> None:
    """``--frames N``: stop after N ``what`` (at least 1)."""
    suffix = f" (default {default})" if default is not None else ""
    parser.add_argument(
        "--frames",
        type=positive_int,
        default=default,
        metavar="N",
        help=f"stop after N {what}{suffix}",
    )


def add_key_file(
    parser: argparse.ArgumentParser,
    *,
    help: str = "pre-shared key file (inkface's key format, docs/protocol.md)",
) -> None:
    """``--key-file FILE``: the pre-shared key that signs or checks every datagram."""
    parser.add_argument("--key-file", type=Path, metavar="FILE", help=help)


def add_training(
    parser: argparse.ArgumentParser,
    *,
    help: str = "a user's training profile (inkface train) replacing the art set's defaults",
) -> None:
    """``--training PROFILE``: a per-user training profile for the receiver's mapping."""
    parser.add_argument("--training", type=Path, metavar="PROFILE", default=None, help=help)


def add_vmc_options(parser: argparse.ArgumentParser, *, context: str = "") -> None:
    """``--vmc-shapes``, ``--vmc-emotions``, ``--vmc-head``: what a VMC stream carries.

    ``context`` starts each help text (``"--output vmc: "`` where VMC is one choice).
    """
    parser.add_argument(
        "--vmc-shapes",
        default="vrm,arkit",
        metavar="SETS",
        help=f"{context}VMC name sets: vrm, arkit or vrm,arkit (default both)",
    )
    parser.add_argument(
        "--vmc-emotions", action="store_true", help=f"{context}also send VRM Joy/Sorrow/Angry"
    )
    parser.add_argument(
        "--vmc-head", action="store_true", help=f"{context}also send the Head bone rotation (roll)"
    )


def vmc_shapes(text: str) -> tuple[str, ...]:
    """``--vmc-shapes`` as a tuple of set names."""
    return tuple(name.strip() for name in text.split(",") if name.strip())


def add_data_dir(parser: argparse.ArgumentParser) -> None:
    """``--data-dir DIR``: the shared real data (clips, labels); else INKFACE_SHARED_DATA."""
    parser.add_argument(
        "--data-dir",
        type=Path,
        metavar="DIR",
        default=None,
        help="folder of the shared real data (videos/, reference_osf/...); "
        "default: $INKFACE_SHARED_DATA",
    )
