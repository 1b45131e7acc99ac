"""Make docs/demo.png, the README's picture: frames of ``inkface demo`` (source | cartoon).

Run from the repository root: ``.venv/bin/python docs/demo_picture.py [--artset ink]``.
It runs the demo (the built-in sample, tracked and streamed over UDP to a receiver, as
``inkface demo`` does) into a temporary video, takes a few frames spread over it, and
stacks them, scaled down, into one PNG strip.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import av
import cv2
import numpy as np

from inkface import cli


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/demo.png"))
    parser.add_argument("--artset", default="ink")
    parser.add_argument("--frames", type=int, default=3, help="rows in the strip")
    parser.add_argument("--height", type=int, default=200, help="pixels per row")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        video = Path(folder) / "demo.mp4"
        if cli.main(["demo", "--out", str(video), "--artset", args.artset]) != 0:
            return 1
        with av.open(str(video)) as container:
            frames = [f.to_ndarray(format="bgr24") for f in container.decode(video=0)]
    picks = np.linspace(len(frames) * 0.15, len(frames) * 0.85, args.frames).round().astype(int)
    rows = []
    for index in picks:
        frame = frames[int(index)]
        width = round(frame.shape[1] * args.height / frame.shape[0])
        rows.append(cv2.resize(frame, (width, args.height), interpolation=cv2.INTER_AREA))
    strip = np.concatenate(rows, axis=0)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), strip, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    size = args.out.stat().st_size
    print(
        f"wrote {args.out}: {strip.shape[1]}x{strip.shape[0]}, {size // 1024} KiB", file=sys.stderr
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
