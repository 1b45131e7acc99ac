"""No command prints a traceback on any file (issue 22): every file input of every command,
given an empty file, random bytes, a text file or a folder, is one line and exit 2.

In-process through ``inkface.cli.main`` (an exception escaping it is what would be a
traceback), each call in a thread with a time limit, so a command that hangs on junk
fails the test instead of stalling the suite. Outputs go to a temporary folder, and none
may appear when the input was junk.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from cli_run import main_within

from inkface.protocol import NEUTRAL, Recording, write_recording

JUNK = ("empty", "random", "text", "folder")

# command line with IN (the junk) and OUT (a fresh output folder); the expected codes
CASES: dict[str, tuple[list[str], frozenset[int]]] = {
    "play": (["play", "IN", "--stdout", "--speed", "0"], frozenset({2})),
    "render": (["render", "IN", "--artset", "ink", "-o", "OUT/x.mp4"], frozenset({2})),
    "render training": (
        ["render", "REC", "--artset", "ink", "-o", "OUT/x.mp4", "--training", "IN"],
        frozenset({2}),
    ),
    "render background": (
        ["render", "REC", "--artset", "ink", "-o", "OUT/x.mp4", "--background", "IN"],
        frozenset({2}),
    ),
    "receive": (["receive", "IN", "--artset", "ink", "--sink", "null"], frozenset({2})),
    "receive artset": (["receive", "REC", "--artset", "IN", "--sink", "null"], frozenset({2})),
    "fap import": (["fap", "import", "IN", "-o", "OUT/x.ifp"], frozenset({2})),
    "fap export": (["fap", "export", "IN", "-o", "OUT/x.fap"], frozenset({2})),
    # validate reports problems with exit 1 (a check that found something), bad paths 2
    "artset validate": (["artset", "validate", "IN"], frozenset({1, 2})),
    "artset preview": (["artset", "preview", "IN", "-o", "OUT/sheet.png"], frozenset({2})),
    "track": (["track", "IN", "-o", "OUT/x.ifp"], frozenset({2})),
    "track profile": (["track", "REC", "-o", "OUT/x.ifp", "--profile", "IN"], frozenset({2})),
    "train": (
        ["train", "--artset", "ink", "--video", "IN", "-o", "OUT/p.json", "--auto"],
        frozenset({2}),
    ),
    "send": (["send", "IN", "--to", "127.0.0.1:9"], frozenset({2})),
    "send key": (["send", "REC", "--to", "127.0.0.1:9", "--key-file", "IN"], frozenset({2})),
    "lipsync": (["lipsync", "IN", "-o", "OUT/x.ifp"], frozenset({2})),
}


def _junk(kind: str, folder: Path) -> Path:
    path = folder / f"junk-{kind}.dat"
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "random":
        path.write_bytes(np.random.default_rng(7).bytes(4096))
    elif kind == "text":
        path.write_text("this is not the file you are looking for\n" * 20)
    else:
        path.mkdir()
    return path


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rec") / "rec.ifp"
    write_recording(path, Recording.from_parameters(30.0, np.tile(NEUTRAL, (3, 1))))
    return path


@pytest.mark.parametrize("kind", JUNK)
@pytest.mark.parametrize("case", sorted(CASES))
def test_junk_is_one_line_never_a_traceback(
    case: str,
    kind: str,
    recording: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    template, codes = CASES[case]
    junk = _junk(kind, tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    words = {"IN": str(junk), "REC": str(recording)}
    argv = [words.get(w, w.replace("OUT", str(out))) for w in template]
    code = main_within(60, argv)
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert code in codes, (argv, code, captured.err)
    assert "Traceback" not in captured.err
    assert "Traceback" not in captured.out
    if code == 1:  # artset validate: its report of the problems, on standard output
        assert captured.out.strip(), "a failed check says what it found"
    else:
        errors = [line for line in lines if "error:" in line]
        assert len(errors) == 1 and errors[0].startswith("inkface"), captured.err
    assert os.listdir(out) == [], f"{case} left {os.listdir(out)} behind"
