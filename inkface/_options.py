"""The command-line options several commands share, defined once.

Each ``add_*`` adds one option (or one group) to a parser with the same spelling, type,
metavar and validation everywhere; a command passes only what differs (its default, the
word its help uses for a frame). Flags are interfaces: keep their spelling.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from inkface.protocol import InkfaceError

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

__all__ = [
    "TRANSPARENT",
    "BackgroundError",
    "add_artset",
    "add_background",
    "add_follow_head",
    "add_data_dir",
    "add_expressive",
    "add_frames",
    "add_key_file",
    "add_pixel_format",
    "add_training",
    "add_vmc_options",
    "parse_background",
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


TRANSPARENT = (0, 0, 0, 0)
"""``--background transparent``: the frames' alpha is the face's (its feathered mask)."""


class BackgroundError(InkfaceError):
    """A ``--background`` that is no colour (nor an image, where one is allowed)."""


def add_background(
    parser: argparse.ArgumentParser, *, default: str = "#ffffff", images: bool = True
) -> None:
    """``--background COLOUR|transparent[|IMAGE]``: what the face is drawn over.

    Parse the value with ``parse_background`` (after the paths are checked: an image
    is an input). ``transparent`` (or any colour whose alpha is under 255) makes the
    frames RGBA: the sink must carry alpha (.webm, .mov, a PNG folder, ``-`` with
    ``--pixel-format rgba``), docs/output.md.
    """
    image = "|IMAGE" if images else ""
    parser.add_argument(
        "--background",
        default=default,
        metavar=f"COLOUR|transparent{image}",
        help="background: #rrggbb, #rrggbbaa, R,G,B[,A], transparent (RGBA output: "
        ".webm, .mov, FOLDER/ or - with --pixel-format rgba)"
        + (", or a PNG image stretched to the output" if images else "")
        + f" (default {'white' if default == '#ffffff' else default})",
    )


def parse_background(text: str, *, images: bool = True) -> tuple[int, ...] | npt.NDArray[np.uint8]:
    """``#rrggbb[aa]``, ``r,g,b[,a]``, ``transparent`` or a PNG path -> a colour tuple
    (3 or 4 values 0..255, straight alpha) or an RGBA image; BackgroundError otherwise."""
    value = text.strip()
    if value.lower() == "transparent":
        return TRANSPARENT
    if value.startswith("#"):
        return _hex_colour(text, value[1:])
    if "," in value:
        return _listed_colour(text, value)
    if not images:
        raise BackgroundError(
            f"background {text!r} is not a colour: use #rrggbb, #rrggbbaa, R,G,B[,A] or transparent"
        )
    return _background_image(text, Path(value))


def _hex_colour(text: str, digits: str) -> tuple[int, ...]:
    if len(digits) in (6, 8) and all(c in "0123456789abcdefABCDEF" for c in digits):
        return tuple(int(digits[i : i + 2], 16) for i in range(0, len(digits), 2))
    raise BackgroundError(f"background {text!r} is not #rrggbb or #rrggbbaa")


def _listed_colour(text: str, value: str) -> tuple[int, ...]:
    try:
        parts = tuple(int(p) for p in value.split(","))
    except ValueError:
        parts = ()
    if len(parts) in (3, 4) and all(0 <= p <= 255 for p in parts):
        return parts
    raise BackgroundError(f"background {text!r} is not R,G,B or R,G,B,A with values 0..255")


def _background_image(text: str, path: Path) -> npt.NDArray[np.uint8]:
    if not path.is_file():
        raise BackgroundError(
            f"background {text!r} is neither a colour (#rrggbb, R,G,B, transparent) "
            "nor an image file"
        )
    from inkface.receiver.images import ImageError, read_png

    try:
        return read_png(path)
    except ImageError as error:
        raise BackgroundError(f"background image: {error}") from None


def add_pixel_format(parser: argparse.ArgumentParser) -> None:
    """``--pixel-format rgb|rgba``: the layout of raw frames on standard output (``-``)."""
    parser.add_argument(
        "--pixel-format",
        choices=("rgb", "rgba"),
        default="rgb",
        help="raw frames on standard output (-): rgb24 (default) or rgba "
        "(with the alpha of --background transparent)",
    )


FOLLOW_HEAD = ("clamp", "on", "off")
"""``receiver.reference.FOLLOW_HEAD_MODES`` (kept here too: --help must not load scipy)."""


def add_expressive(parser: argparse.ArgumentParser) -> None:
    """``--expressive``: the paper's expressive rendering (``receiver.expressive``)."""
    parser.add_argument(
        "--expressive",
        action="store_true",
        help="at strongly raised brows the drawing jitters and shifts towards red "
        "(the paper's expressive rendering)",
    )


def add_follow_head(parser: argparse.ArgumentParser) -> None:
    """``--follow-head clamp|on|off``: how the cartoon follows the head's position."""
    parser.add_argument(
        "--follow-head",
        choices=FOLLOW_HEAD,
        default="clamp",
        help="how the cartoon follows the head's position in the camera: clamp (default: "
        "moves, but never more than a quarter of the head leaves the frame), on (freely), "
        "off (stays centred)",
    )
