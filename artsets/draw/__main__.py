"""``python -m inkface.artsets.draw [--out DIR] [NAMES]``: redraw the bundled art sets."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from . import STYLES, build_set
from . import __doc__ as package_doc

ARTSETS = Path(__file__).resolve().parents[1]  # the artsets/ folder, where the sets live


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m inkface.artsets.draw",
        description=(package_doc or "").splitlines()[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("names", nargs="*", help=f"sets to draw (default all: {', '.join(STYLES)})")
    parser.add_argument(
        "--out", type=Path, default=ARTSETS, help="parent folder (default: artsets/)"
    )
    args = parser.parse_args(argv)
    names = args.names or list(STYLES)
    for name in names:
        if name not in STYLES:
            parser.error(f"unknown style {name!r}; known: {', '.join(STYLES)}")
        files = build_set(STYLES[name], args.out / name)
        size = sum(f.stat().st_size for f in files)
        print(f"{name}: {len(files)} files, {size / 1024:.0f} KiB -> {args.out / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
