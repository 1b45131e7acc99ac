"""Hostile art sets (issue 22): each validated under a 1 GiB address-space limit.

Every case here once validated "ok" and then could not render, or ate memory or time:
a deeply nested manifest (RecursionError), a canvas wider than GL can draw ("framebuffer
is not complete"), a 6 GiB sparse file that starts as a PNG (MemoryError), a 31 KB PNG
of 16000 x 16000 pixels (1.1 GB decoded before its size was checked), 3,000 control
lines a drawing (an 851 MiB warp array at render), a 50 MB manifest (41 s). Each is now
one Problem naming the file, the drawing and the line, found from headers and sizes
before anything big is read or decoded.

The sets are built in a temp folder, small on disk (sparse files, crafted PNG headers).
One child interpreter (``_HARNESS``) sets ``RLIMIT_AS`` and forks once per case, so each
case's peak memory (``ru_maxrss`` from ``wait4``) and time are its own; a regression
fails on the limit instead of swapping.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
import threading
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from inkface.receiver import artset as artset_module
from inkface.receiver.artset import (
    ArtSetError,
    RenderLimits,
    check_render_limits,
    load_artset,
    validate_artset,
)
from inkface.receiver.images import ImageError, png_header, png_size, read_png

AS_LIMIT = 2**30  # RLIMIT_AS of the child that validates the hostile sets
PEAK_LIMIT_MIB = 400  # no case may grow the child's resident set past this
SECONDS_LIMIT = 5.0  # nor take longer to validate

_PNG = b"\x89PNG\r\n\x1a\n"


# -- building hostile files ---------------------------------------------------------------


def _chunk(kind: bytes, payload: bytes) -> bytes:
    crc = zlib.crc32(kind + payload) & 0xFFFFFFFF
    return struct.pack(">I", len(payload)) + kind + payload + struct.pack(">I", crc)


def grey1_png(width: int, height: int) -> bytes:
    """A real, decodable 1-bit grey PNG, all black: tiny on disk for any size."""
    row = b"\0" * (1 + (width + 7) // 8)
    packer = zlib.compressobj(9)
    body = b"".join(packer.compress(row) for _ in range(height)) + packer.flush()
    ihdr = struct.pack(">IIBBBBB", width, height, 1, 0, 0, 0, 0)
    return _PNG + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", body) + _chunk(b"IEND", b"")


def header_only_png(width: int, height: int, depth: int = 8, colour: int = 6) -> bytes:
    """Signature and IHDR only: what a reader sees first."""
    ihdr = struct.pack(">IIBBBBB", width, height, depth, colour, 0, 0, 0)
    return _PNG + _chunk(b"IHDR", ihdr)


def _edit(folder: Path, old: str, new: str) -> None:
    manifest = folder / "artset.toml"
    text = manifest.read_text()
    assert old in text, old
    manifest.write_text(text.replace(old, new))


def _lines(count: int, width: float, height: float) -> str:
    """``lines = [...]`` with ``count`` distinct segments inside a width x height drawing."""
    segments = []
    for n in range(count):
        y = 1 + (n * 7919 % 1000) / 1000 * (height - 2)
        segments.append(f"[[1.0, {y:.3f}], [{width - 1:.1f}, {y:.3f}]]")
    return "lines = [" + ", ".join(segments) + "]"


def _set_lines(folder: Path, count: int) -> None:
    manifest = folder / "artset.toml"
    out: list[str] = []
    skipping = False
    part = ""
    for line in manifest.read_text().splitlines():
        if line.startswith("[["):
            part = line
        if line.startswith("lines = ["):
            size = (160, 72) if "eyes" in part else (100, 64)
            out.append(_lines(count, *size))
            skipping = not line.rstrip().endswith("]")
            continue
        if skipping:
            skipping = line.strip() != "]"
            continue
        out.append(line)
    manifest.write_text("\n".join(out) + "\n")


def _nested_arrays(folder: Path) -> None:
    with (folder / "artset.toml").open("a") as handle:
        handle.write("\ndeep = " + "[" * 5000 + "]" * 5000 + "\n")


def _nested_tables(folder: Path) -> None:
    text = (folder / "artset.toml").read_text()
    (folder / "artset.toml").write_text("deep = " + "{a = " * 2500 + "1" + "}" * 2500 + "\n" + text)


def _wide_canvas(folder: Path) -> None:
    _edit(folder, "canvas = [256, 256]", "canvas = [20000, 512]")
    head = grey1_png(20000, 512)
    for name in ("head_0.png", "head_1.png"):
        (folder / name).write_bytes(head)


def _sparse_6gib(folder: Path) -> None:
    with (folder / "head_0.png").open("r+b") as handle:
        handle.truncate(6 * 2**30)


def _png_16000(folder: Path) -> None:
    (folder / "head_1.png").write_bytes(grey1_png(16000, 16000))


def _png_16000_canvas(folder: Path) -> None:
    _edit(folder, "canvas = [256, 256]", "canvas = [16000, 16000]")
    for name in ("head_0.png", "head_1.png"):
        shutil.copyfile(folder.parent / "png-16000" / "head_1.png", folder / name)


def _png_16000_crop(folder: Path) -> None:
    """A crop source may be larger than its drawing, but not larger than a PNG may be."""
    shutil.copyfile(folder.parent / "png-16000" / "head_1.png", folder / "sheet.png")
    _edit(folder, 'image = "eyes_open.png"', 'image = "sheet.png"\ncrop = [0, 0, 160, 72]')


def _lines_3000(folder: Path) -> None:
    _set_lines(folder, 3000)


def _manifest_50mb(folder: Path) -> None:
    with (folder / "artset.toml").open("r+b") as handle:
        handle.truncate(50 * 10**6)


def _drawings_1000(folder: Path) -> None:
    text = (folder / "artset.toml").read_text()
    start = text.index('[[mouths]]\nname = "neutral"')
    end = text.index("[[mouths]]", start + 1)
    block = text[start:end]
    copies = "".join(block.replace('"neutral"', f'"m{n}"', 1) for n in range(1000))
    (folder / "artset.toml").write_text(text[:start] + copies + text[end:])


def _pixel_budget(folder: Path) -> None:
    _edit(folder, "canvas = [256, 256]", "canvas = [4096, 4096]")
    header = header_only_png(4096, 4096)
    heads = []
    for n in range(5):
        (folder / f"big_{n}.png").write_bytes(header)
        heads.append(f'[[heads]]\nname = "big_{n}"\nimage = "big_{n}.png"\n')
    text = (folder / "artset.toml").read_text()
    first = text.index("[[heads]]")
    last = text.index("[[eyes]]")
    (folder / "artset.toml").write_text(text[:first] + "\n".join(heads) + "\n" + text[last:])


def _many_heads(folder: Path) -> None:
    heads = "".join(
        f'[[heads]]\nname = "h{n}"\nimage = "head_0.png"\n'
        for n in range(artset_module.MAX_HEADS + 1)
    )
    text = (folder / "artset.toml").read_text()
    (folder / "artset.toml").write_text(text.replace("[[eyes]]", heads + "[[eyes]]", 1))


def _warp_work(folder: Path) -> None:
    """Eleven mouths of 64 lines: each allowed alone, 7040 line pairs; twelve are too many."""
    _set_lines(folder, artset_module.MAX_LINES)
    text = (folder / "artset.toml").read_text()
    start = text.index('[[mouths]]\nname = "neutral"')
    end = text.index("[[mouths]]", start + 1)
    block = text[start:end]
    copies = "".join(block.replace('"neutral"', f'"m{n}"', 1) for n in range(9))
    (folder / "artset.toml").write_text(text[:start] + copies + text[end:])


def _huge_crop(folder: Path) -> None:
    _edit(folder, "mouth = [78, 158, 100, 64]", "mouth = [78, 158, 100, 64, 5]")  # no region
    _edit(folder, 'image = "mouth_o.png"', 'image = "mouth_o.png"\ncrop = [0, 0, 200000, 200000]')


def _huge_int(folder: Path) -> None:
    _edit(folder, "training = [0.5, 0.3, 0.4]", f"training = [1{'0' * 400}, 0.3, 0.4]")


def _nul_in_path(folder: Path) -> None:
    _edit(folder, 'image = "mouth_o.png"', 'image = "mouth\\u0000o.png"')


def _long_strings(folder: Path) -> None:
    _edit(folder, 'name = "o"', f'name = "{"o" * 100_000}"')
    _edit(folder, 'image = "eyes_wide.png"', f'image = "{"w" * 100_000}.png"')
    _edit(folder, "canvas = [256, 256]", f"canvas = [{', '.join(['256'] * 20_000)}]")


def _worst_near_limit(folder: Path) -> None:
    """Just under the manifest limit: every kind of cheap-to-write, costly-to-check key."""
    text = (folder / "artset.toml").read_text()
    filler = []
    size = len(text)
    n = 0
    while size < artset_module.MAX_MANIFEST_BYTES - 200:
        entry = f"k{n} = [[{n}, 1], [2, 3]] # {'x' * 20}\n"
        filler.append(entry)
        size += len(entry)
        n += 1
    (folder / "artset.toml").write_text("".join(filler) + text)


REFUSED: dict[str, Callable[[Path], None]] = {
    "nested-arrays": _nested_arrays,
    "nested-tables": _nested_tables,
    "wide-canvas": _wide_canvas,
    "sparse-6gib": _sparse_6gib,
    "png-16000": _png_16000,
    "png-16000-canvas": _png_16000_canvas,
    "png-16000-crop": _png_16000_crop,
    "lines-3000": _lines_3000,
    "manifest-50mb": _manifest_50mb,
    "drawings-1000": _drawings_1000,
    "pixel-budget": _pixel_budget,
    "many-heads": _many_heads,
    "warp-work": _warp_work,
    "huge-crop": _huge_crop,
    "huge-int": _huge_int,
    "nul-in-path": _nul_in_path,
    "long-strings": _long_strings,
}
CASES = {**REFUSED, "worst-near-limit": _worst_near_limit}

# Each child: fork after the imports, validate one set, report; the parent reads wait4's
# rusage for that child alone. OpenBLAS threads would not survive a fork: one thread.
_HARNESS = r"""
import json, os, resource, sys, time, traceback
resource.setrlimit(resource.RLIMIT_AS, (int(sys.argv[1]), int(sys.argv[1])))
from inkface.receiver.artset import validate_artset
assert validate_artset(sys.argv[2]) == []  # a good set first: every lazy import, once
page_mib = os.sysconf("SC_PAGE_SIZE") / 2**20
results = {}
for folder in sys.argv[3:]:
    with open("/proc/self/statm") as statm:
        start_rss = int(statm.read().split()[1]) * page_mib  # resident now, before the fork
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        start = time.perf_counter()
        try:
            if folder.startswith("tables:"):  # tables:L:D - warp tables at the line cap
                import numpy as np
                from inkface.receiver.warp import WarpTables
                _, count, drawings = folder.split(":")
                rng = np.random.default_rng(0)
                lines = rng.uniform(1, 70, (int(drawings), int(count), 2, 2)).astype("f4")
                WarpTables.from_lines(lines, (160, 72), cache=False)
                out = {"problems": []}
            else:
                out = {"problems": [[p.severity, str(p)] for p in validate_artset(folder)]}
        except BaseException as error:
            out = {"exception": traceback.format_exception_only(error)[-1].strip()}
        out["seconds"] = time.perf_counter() - start
        out["base_mib"] = start_rss
        os.write(write, json.dumps(out).encode())
        os._exit(0)
    os.close(write)
    chunks = []
    while chunk := os.read(read, 1 << 16):
        chunks.append(chunk)
    os.close(read)
    _, status, usage = os.wait4(pid, 0)
    out = json.loads(b"".join(chunks) or b'{"exception": "child died"}')
    out["peak_mib"] = usage.ru_maxrss / 1024
    out["status"] = status
    results[folder if folder.startswith("tables:") else os.path.basename(folder)] = out
print(json.dumps(results))
"""


def build_cases(root: Path, template: Path) -> list[Path]:
    folders = []
    for name, make in CASES.items():
        folder = Path(shutil.copytree(template, root / name))
        make(folder)
        folders.append(folder)
    return folders


def run_harness(
    good: Path, folders: list[Path | str], limit: int = AS_LIMIT
) -> dict[str, dict[str, Any]]:
    """Validate each folder in a child of one interpreter that has validated ``good``."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    done = subprocess.run(
        [sys.executable, "-c", _HARNESS, str(limit), str(good), *map(str, folders)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    results: dict[str, dict[str, Any]] = json.loads(done.stdout)
    return results


@pytest.fixture(scope="module")
def hostile(
    tiny_artset_path: Path, tmp_path_factory: pytest.TempPathFactory
) -> dict[str, dict[str, Any]]:
    root = tmp_path_factory.mktemp("hostile")
    tables = f"tables:{artset_module.MAX_LINES}:2"
    return run_harness(tiny_artset_path, [*build_cases(root, tiny_artset_path), tables])


def _errors(result: dict[str, Any]) -> list[str]:
    assert "exception" not in result, result["exception"]
    return [text for severity, text in result["problems"] if severity == "error"]


# -- every case: bounded, one line per problem ------------------------------------------


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_hostile_set_is_refused_within_memory_and_time(
    hostile: dict[str, dict[str, Any]], case: str
) -> None:
    result = hostile[case]
    assert result["status"] == 0
    errors = _errors(result)
    assert errors, f"{case} validated ok"
    assert result["peak_mib"] < PEAK_LIMIT_MIB, result
    assert result["seconds"] < SECONDS_LIMIT, result
    assert len(result["problems"]) <= 20, result["problems"]
    for _, text in result["problems"]:
        assert "\n" not in text and len(text) < 400, text
        assert f"{case}/" in text  # names the file


def _only(hostile: dict[str, dict[str, Any]], case: str) -> str:
    errors = _errors(hostile[case])
    assert len(errors) == 1, errors
    return errors[0]


def test_deep_nesting_is_one_problem_not_a_recursion_error(
    hostile: dict[str, dict[str, Any]],
) -> None:
    for case in ("nested-arrays", "nested-tables"):
        error = _only(hostile, case)
        assert "artset.toml:" in error and "nested" in error, error
        assert f"the limit is {artset_module.MAX_NESTING}" in error, error


def test_canvas_over_the_fixed_ceiling(hostile: dict[str, dict[str, Any]]) -> None:
    error = _only(hostile, "wide-canvas")
    assert "artset.toml:8: error:" in error, error
    assert "canvas 20000x512" in error and "4096 pixels per side" in error, error


def test_sparse_6_gib_png_is_refused_by_its_size(hostile: dict[str, dict[str, Any]]) -> None:
    error = _only(hostile, "sparse-6gib")
    assert "heads 'head_0'" in error and "head_0.png" in error, error
    assert f"{6 * 2**30} bytes" in error and "64 MiB" in error, error


def test_16000_squared_png_is_refused_from_its_header(
    hostile: dict[str, dict[str, Any]],
) -> None:
    error = _only(hostile, "png-16000")
    assert "heads 'head_1'" in error and "16000x16000" in error, error
    assert "the canvas is 256x256" in error, error
    errors = _errors(hostile["png-16000-canvas"])
    assert "canvas 16000x16000" in errors[0], errors
    assert all("16000x16000 = 256000000 pixels" in e for e in errors[1:]), errors
    error = _only(hostile, "png-16000-crop")
    assert "eyes 'open'" in error and "sheet.png" in error, error
    assert "256000000 pixels" in error and "16777216" in error, error
    for case in ("png-16000", "png-16000-canvas", "png-16000-crop"):
        assert hostile[case]["peak_mib"] < 150, hostile[case]  # was 1064 and 2100 MiB


def test_too_many_control_lines_is_one_problem_per_drawing(
    hostile: dict[str, dict[str, Any]],
) -> None:
    errors = _errors(hostile["lines-3000"])
    assert len(errors) == 7, errors  # 3 eyes + 4 mouths
    assert all(f"3000 control lines, at most {artset_module.MAX_LINES}" in e for e in errors), (
        errors
    )
    assert "eyes 'open'" in errors[0] and "artset.toml:" in errors[0]


def test_manifest_over_the_size_limit(hostile: dict[str, dict[str, Any]]) -> None:
    error = _only(hostile, "manifest-50mb")
    assert "50000000 bytes" in error and "1 MiB" in error, error
    assert hostile["manifest-50mb"]["seconds"] < 0.5


def test_too_many_drawings_reads_none_of_them(hostile: dict[str, dict[str, Any]]) -> None:
    error = _only(hostile, "drawings-1000")
    assert f"1003 [[mouths]] drawings, at most {artset_module.MAX_DRAWINGS}" in error, error
    assert hostile["drawings-1000"]["seconds"] < 2.0


def test_the_whole_set_has_a_pixel_budget(hostile: dict[str, dict[str, Any]]) -> None:
    errors = _errors(hostile["pixel-budget"])
    budget = [e for e in errors if "pixel budget" in e]
    assert budget and "heads 'big_4'" in budget[0], errors


def test_more_limits(hostile: dict[str, dict[str, Any]]) -> None:
    error = _only(hostile, "many-heads")
    assert f"{artset_module.MAX_HEADS + 3} [[heads]] drawings, at most 16" in error, error
    error = _only(hostile, "warp-work")
    assert "12 drawings with 64 control lines each need 8448 line pairs" in error, error
    assert "at most 8192" in error
    errors = _errors(hostile["huge-crop"])
    assert any("mouths 'o': crop [0, 0, 200000, 200000] is 40000000000 pixels" in e for e in errors)
    error = _only(hostile, "huge-int")
    assert "mouths 'o': training must be 3 finite numbers" in error, error
    error = _only(hostile, "nul-in-path")
    assert "mouths 'o': image 'mouth\\x00o.png' not found" in error, error
    errors = _errors(hostile["long-strings"])
    assert len(errors) == 2 and "[meta] canvas must be [width, height]" in errors[0], errors
    assert "eyes 'wide': image 'wwwww" in errors[1] and "not found" in errors[1], errors


def test_a_manifest_just_under_the_limit_validates_in_linear_time(
    hostile: dict[str, dict[str, Any]],
) -> None:
    result = hostile["worst-near-limit"]
    assert result["seconds"] < SECONDS_LIMIT and result["peak_mib"] < PEAK_LIMIT_MIB, result
    # some 30,000 unknown keys: ten warnings one by one, then one for the rest
    assert _errors(result) == []
    assert len(result["problems"]) == 11
    assert "more unknown keys (ignored), the first 'k10'" in result["problems"][-1][1]


def test_warp_tables_at_the_line_cap_stay_small(hostile: dict[str, dict[str, Any]]) -> None:
    result = hostile[f"tables:{artset_module.MAX_LINES}:2"]
    assert "exception" not in result, result
    assert result["peak_mib"] < 300, result  # 3,000 lines: an 851 MiB array, then 6 GB


# -- the same limits through the API and the CLI ------------------------------------------


def test_load_artset_raises_one_line_errors(tiny_artset_path: Path, tmp_path: Path) -> None:
    folder = Path(shutil.copytree(tiny_artset_path, tmp_path / "deep"))
    _nested_arrays(folder)
    with pytest.raises(ArtSetError, match=r"artset\.toml:\d+: error: .*nested") as caught:
        load_artset(folder)
    assert "\n" not in str(caught.value)


def test_cli_prints_the_problem_without_a_traceback(
    tiny_artset_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from inkface import cli

    folder = Path(shutil.copytree(tiny_artset_path, tmp_path / "deep"))
    _nested_tables(folder)
    assert cli.main(["artset", "validate", str(folder)]) == 1
    out = capsys.readouterr()
    assert "Traceback" not in out.out + out.err
    assert out.out.splitlines()[-1] == f"{folder}: invalid (1 error(s), 0 warning(s))"


def test_limits_at_the_edge_are_accepted(tiny_artset_path: Path, tmp_path: Path) -> None:
    folder = Path(shutil.copytree(tiny_artset_path, tmp_path / "edge"))
    _set_lines(folder, artset_module.MAX_LINES)
    assert [p for p in validate_artset(folder) if p.severity == "error"] == []
    _set_lines(folder, artset_module.MAX_LINES + 1)
    assert len([p for p in validate_artset(folder) if p.severity == "error"]) == 7


def test_a_smaller_gl_limit_is_used_when_given(tiny_artset_path: Path) -> None:
    small = RenderLimits(200, 200, (200, 200), 256, "this GL")
    errors = [p for p in validate_artset(tiny_artset_path, small) if p.severity == "error"]
    assert len(errors) == 1 and "canvas 256x256" in str(errors[0]), errors
    assert "200 pixels per side (this GL)" in str(errors[0])
    few_layers = RenderLimits(4096, 4096, (4096, 4096), 3, "this GL")
    errors = [p for p in validate_artset(tiny_artset_path, few_layers) if p.severity == "error"]
    assert len(errors) == 1 and "4 [[mouths]] drawings, at most 3" in str(errors[0]), errors


def test_a_loaded_set_is_checked_against_a_context(tiny_artset: Any) -> None:
    check_render_limits(tiny_artset, RenderLimits())
    small = RenderLimits(200, 200, (200, 200), 256, "this GL")
    with pytest.raises(ArtSetError, match="canvas 256x256 .* at most 200 pixels per side"):
        check_render_limits(tiny_artset, small)
    few_layers = RenderLimits(4096, 4096, (4096, 4096), 3, "this GL")
    with pytest.raises(ArtSetError, match=r"4 \[\[mouths\]\] drawings, at most 3"):
        check_render_limits(tiny_artset, few_layers)


# -- PNG headers ----------------------------------------------------------------------------


def test_png_header_is_read_without_decoding(tmp_path: Path) -> None:
    path = tmp_path / "big.png"
    path.write_bytes(grey1_png(16000, 16000))
    header = png_header(path.read_bytes(), path)
    assert (header.width, header.height, header.bit_depth, header.colour_type) == (
        16000,
        16000,
        1,
        0,
    )
    with pytest.raises(ImageError, match=r"big\.png: 16000x16000 = 256000000 pixels"):
        read_png(path)
    ok = tmp_path / "ok.png"
    ok.write_bytes(grey1_png(40, 3))
    assert read_png(ok).shape == (3, 40, 4)
    for bad, message in (
        (b"GIF89a" + b"\0" * 40, "not a PNG"),
        (_PNG + _chunk(b"IHDR", b"\0" * 13)[:-6], "not a PNG"),
        (header_only_png(0, 5), "0x5"),
        (header_only_png(5, 5, depth=3), "bit depth 3"),
    ):
        path.write_bytes(bad)
        with pytest.raises(ImageError, match=message):
            read_png(path)


def test_png_reader_refuses_special_files(tmp_path: Path) -> None:
    """A FIFO named like a PNG is refused at once (it blocked forever)."""
    fifo = tmp_path / "pipe.png"
    os.mkfifo(fifo)
    errors: list[BaseException] = []

    def read_both() -> None:
        for reader in (read_png, png_size):
            try:
                reader(fifo)
            except (OSError, ImageError) as error:
                errors.append(error)

    worker = threading.Thread(target=read_both, daemon=True)
    worker.start()
    worker.join(10)
    assert not worker.is_alive(), "reading a FIFO blocked"
    assert len(errors) == 2 and "is a FIFO" in str(errors[0]), errors
    assert "not a regular file" in str(errors[1]), errors


# -- against the real GL ------------------------------------------------------------------


def test_gl_limits_cover_the_fixed_ceiling(gl_context: Any) -> None:
    from inkface.receiver.gl import render_limits

    limits = render_limits(gl_context)
    ceiling = RenderLimits()
    assert limits.max_side >= ceiling.max_side == artset_module.MAX_SIDE
    assert limits.max_array_layers >= ceiling.max_array_layers >= artset_module.MAX_DRAWINGS


def test_wide_canvas_is_refused_against_the_gl_limits_too(
    gl_context: Any, tiny_artset_path: Path, tmp_path: Path
) -> None:
    from inkface.receiver.gl import render_limits

    limits = render_limits(gl_context)
    folder = Path(shutil.copytree(tiny_artset_path, tmp_path / "wide"))
    width = limits.max_side + 1
    _edit(folder, "canvas = [256, 256]", f"canvas = [{width}, 512]")
    errors = [p for p in validate_artset(folder, limits) if p.severity == "error"]
    assert len(errors) == 1 and f"canvas {width}x512" in str(errors[0]), errors
    assert "GL_MAX_TEXTURE_SIZE" in str(errors[0])


def test_a_canvas_at_the_ceiling_renders(
    gl_context: Any, tiny_artset_path: Path, tmp_path: Path
) -> None:
    """What validates with the fixed ceiling (no context) renders on this GL."""
    from inkface.receiver.gl import Renderer

    side = artset_module.MAX_SIDE
    folder = Path(shutil.copytree(tiny_artset_path, tmp_path / "edge"))
    _edit(folder, "canvas = [256, 256]", f"canvas = [{side}, 256]")
    head = np.zeros((256, side, 4), np.uint8)
    from inkface.receiver.images import write_png

    for name in ("head_0.png", "head_1.png"):
        write_png(folder / name, head)
    artset = load_artset(folder)
    with Renderer(gl_context, artset, size=(64, 48), cache=False) as renderer:
        frame = renderer.render(np.full(10, np.nan))
    assert frame.shape == (48, 64, 4)


# -- the exact preview, in bands -------------------------------------------------------------


def test_exact_preview_is_banded_and_matches_the_reference(
    tiny_artset: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``artset preview --method exact`` was O(region pixels x control lines) in one call."""
    from inkface.authoring import preview as artset_preview
    from inkface.receiver import warp
    from inkface.receiver.reference import render_part

    part = tiny_artset.mouths
    blend = part.mapping.blend(np.array([0.9, 0.2, 0.3]))
    expected = render_part(part, blend, "exact")
    calls: list[int] = []

    def counting(points: Any, dst: Any, src: Any, *rest: Any) -> Any:
        calls.append(len(points) * np.asarray(dst).shape[-3])
        return warp.beier_neely(points, dst, src, *rest)

    monkeypatch.setattr(artset_preview, "beier_neely", counting)
    monkeypatch.setattr(artset_preview, "EXACT_BAND", 4096)
    got = artset_preview.render_exact(part, blend)
    assert np.array_equal(got, expected)
    assert len(calls) > 3 and max(calls) <= 4096, calls
