"""``inkface bench render``: what a GL frame costs, and how close it is to the reference.

This file knows how to time ``receiver.gl.Renderer`` against
``receiver.reference.render_reference(method="tables")`` on one art set (``--artset``,
default the first installed one; with none installed, a generated one, and the output
says so in ``artset_source``); it prints one JSON object with ``--json``.

Figures: ``gl_ms_per_frame`` / ``gl_ms_per_frame_p95``: median / 95th percentile of the
wall time of ``Renderer.render(params, k, out=buffer)`` over ``--frames`` (>= 200)
consecutive frames of a smooth pseudo-random walk through every parameter's range (the
whole frame: mappings, mesh source positions, upload, the draws and the readback);
``breakdown_ms``: the mean time of each stage measured in a second pass with
``glFinish`` between the stages ("cpu": numpy, "upload": vertex buffers, "draw": every
pass, "readback": glReadPixels); ``cpu_reference_ms_per_frame``: median time of
``render_reference`` over ``--reference-frames`` frames of the same walk;
``speedup`` = the two ratio; ``mean_abs_diff_vs_reference`` /
``max_abs_diff_vs_reference``: |GL - reference| in 8-bit levels over those frames.
Context for the timings: ``gl_process_cpu_ms_per_frame`` (CPU time of the whole process
per GL frame, every thread: llvmpipe's rasteriser threads included) and
``load_average_1min`` (wall times on a shared, loaded machine are inflated).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import numpy.typing as npt

from inkface._options import add_artset
from inkface.protocol import NEUTRAL, PARAMETERS, InkfaceError
from inkface.receiver.artset import ArtSet, installed_artsets, load_artset
from inkface.receiver.sinks import parse_size

_LOW = np.array([p.low for p in PARAMETERS])
_HIGH = np.array([p.high for p in PARAMETERS])


MIN_FRAMES = 200  # fewer gives an unstable median


def add_common_options(parser: argparse.ArgumentParser) -> None:
    """``--json``, ``--artset`` and ``--size``: the options every receiver bench takes."""
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    add_artset(parser, help="art-set name or folder (default: the first installed, else generated)")
    parser.add_argument(
        "--size", default="640x480", metavar="WxH", help="output size, pixels (default 640x480)"
    )


def configure(parser: argparse.ArgumentParser) -> None:
    add_common_options(parser)
    parser.add_argument(
        "--frames",
        type=int,
        default=300,
        metavar="N",
        help=f"GL frames to time (default 300, at least {MIN_FRAMES})",
    )
    parser.add_argument(
        "--reference-frames",
        type=int,
        default=8,
        metavar="N",
        help="reference frames to time and compare (default 8)",
    )


def walk(frames: int, seed: int = 0) -> npt.NDArray[np.float64]:
    """(frames, 10) a smooth, deterministic walk through the parameters' ranges.

    Expressions sweep each range end to end (inside and outside the training hulls);
    the pose stays near the centre (pupil +-0.1 frame, roll +-0.35 rad) so the face is
    on screen.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(frames, dtype=np.float64)[:, None] / 30.0
    speeds = rng.uniform(0.15, 0.6, size=10)
    phases = rng.uniform(0, 2 * np.pi, size=10)
    wave = 0.5 + 0.5 * np.sin(2 * np.pi * speeds * t + phases)  # 0..1
    params: npt.NDArray[np.float64] = _LOW + wave * (_HIGH - _LOW)
    params[:, 0] = 0.5 + 0.2 * (wave[:, 0] - 0.5)
    params[:, 1] = NEUTRAL[1] + 0.2 * (wave[:, 1] - 0.5)
    params[:, 2] = 0.7 * (wave[:, 2] - 0.5)
    return params


def pick_artset(name: str | None, scratch: Path) -> tuple[ArtSet, str]:
    """(art set, where it came from): ``name`` ("given"), else the first installed set
    ("installed"), else one generated in ``scratch`` ("generated")."""
    if name:
        return load_artset(name), "given"
    installed = installed_artsets()
    if installed:
        return load_artset(installed[0]), "installed"
    from inkface.receiver.synthetic import make_tiny_artset

    return load_artset(make_tiny_artset(scratch / "tiny")), "generated"


def measure(
    artset: ArtSet, size: tuple[int, int] = (640, 480), frames: int = 300, reference_frames: int = 8
) -> dict[str, object]:
    """Every figure of the benchmark for one art set (see the module docstring)."""
    from inkface.receiver import gl
    from inkface.receiver.reference import render_reference

    width, height = size
    params = walk(frames)
    ctx = gl.create_context()
    try:
        renderer = gl.Renderer(ctx, artset, size=size)
        out = np.empty((height, width, 4), dtype=np.uint8)
        for k in range(min(30, frames)):  # warm up: shaders compiled, caches hot
            renderer.render(params[k], k, out=out)
        times = np.empty(frames)
        clock = time.perf_counter
        cpu_start = time.process_time()
        for k in range(frames):
            start = clock()
            renderer.render(params[k], k, out=out)
            times[k] = clock() - start
        cpu_ms = (time.process_time() - cpu_start) / frames * 1000.0
        times *= 1000.0
        stages: dict[str, float] = {}
        staged = min(frames, 100)
        for k in range(staged):
            renderer.render(params[k], k, out=out, timings=stages)
        breakdown = {key: round(value / staged, 3) for key, value in stages.items()}

        picks = np.linspace(0, frames - 1, max(1, reference_frames)).astype(int)
        ref_times, diffs, worst = [], [], 0
        for k in picks:
            frame = renderer.render(params[k], int(k))
            start = clock()
            reference = render_reference(
                artset, params[k], size, head_index=int(k), method="tables"
            )
            ref_times.append((clock() - start) * 1000.0)
            d = np.abs(frame.astype(np.int16) - reference.astype(np.int16))
            diffs.append(float(d.mean()))
            worst = max(worst, int(d.max()))
        info = ctx.info
        renderer.release()
    finally:
        ctx.release()
    gl_ms = float(np.median(times))
    ref_ms = float(np.median(ref_times))
    return {
        "width": width,
        "height": height,
        "frames": frames,
        "gl_ms_per_frame": round(gl_ms, 3),
        "gl_ms_per_frame_p95": round(float(np.percentile(times, 95)), 3),
        "cpu_reference_ms_per_frame": round(ref_ms, 1),
        "speedup": round(ref_ms / gl_ms, 1),
        "mean_abs_diff_vs_reference": round(float(np.mean(diffs)), 4),
        "max_abs_diff_vs_reference": worst,
        "reference_frames": len(picks),
        "breakdown_ms": breakdown,
        "gl_process_cpu_ms_per_frame": round(cpu_ms, 3),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "gl_renderer": str(info.get("GL_RENDERER", "?")),
    }


def run(args: argparse.Namespace) -> int:
    size = parse_size(args.size)
    if args.frames < MIN_FRAMES:
        raise InkfaceError(f"--frames is {args.frames}, it must be at least {MIN_FRAMES}")
    if args.reference_frames < 1:
        raise InkfaceError(f"--reference-frames is {args.reference_frames}, it must be at least 1")
    frames = int(args.frames)
    with tempfile.TemporaryDirectory(prefix="inkface-bench-") as scratch:
        artset, source = pick_artset(args.artset, Path(scratch))
        result = measure(artset, size, frames=frames, reference_frames=args.reference_frames)
    result = {**result, "artset": artset.name, "artset_source": source}
    if args.json:
        print(json.dumps(result))
    else:
        r = result
        b = r["breakdown_ms"]
        assert isinstance(b, dict)
        stages = ", ".join(f"{key} {value}" for key, value in b.items())
        print(
            f"art set {artset.name} ({source}), {size[0]}x{size[1]}, {r['gl_renderer']}: "
            f"GL {r['gl_ms_per_frame']} ms/frame median, p95 {r['gl_ms_per_frame_p95']} ms "
            f"(stages, ms: {stages}); reference {r['cpu_reference_ms_per_frame']} ms/frame, "
            f"speedup x{r['speedup']}; |GL - reference| mean "
            f"{r['mean_abs_diff_vs_reference']}, max {r['max_abs_diff_vs_reference']}"
        )
    return 0
