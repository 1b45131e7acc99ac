"""``inkface bench tracker --peer-osf DIR``: OpenSeeFace timed in its own interpreter.

The error paths and the pipe run against fake OpenSeeFace folders (a ``tracker.py`` and
model files that are not real) and a fake interpreter (a shell script that runs this
Python with a fake ``onnxruntime`` module, or with one that cannot be imported). The real
peer runs only where ``INKFACE_OSF_DIR`` (a checkout) and ``INKFACE_OSF_PYTHON`` (its
interpreter, with onnxruntime and opencv-python < 5) are set.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest
import trackhelpers

from inkface import cli
from inkface.bench import tracker as bench_tracker

FAKE_TRACKER = """
import os, time

class Tracker:
    def __init__(self, width, height, **kwargs):
        assert kwargs["model_type"] == 0 and kwargs["max_threads"] == 1
        self.calls = 0

    def predict(self, frame):
        assert frame.dtype.name == "uint8" and frame.ndim == 3
        self.calls += 1
        print("noise on stdout must not reach the bench")
        {behaviour}
        return [object()]
"""


def _fake_osf(folder: Path, behaviour: str = "pass") -> Path:
    (folder / "models").mkdir(parents=True)
    for name in bench_tracker.OSF_MODELS:
        (folder / "models" / name).write_bytes(b"not a real model")
    (folder / "tracker.py").write_text(FAKE_TRACKER.format(behaviour=behaviour))
    return folder


def _fake_python(folder: Path, onnxruntime: str) -> Path:
    """A shell script that runs this interpreter with ``onnxruntime`` faked."""
    modules = folder / "modules"
    modules.mkdir(parents=True)
    (modules / "onnxruntime.py").write_text(onnxruntime)
    script = folder / "python"
    script.write_text(f'#!/bin/sh\nPYTHONPATH={modules} exec {sys.executable} "$@"\n')
    script.chmod(0o755)
    return script


@pytest.fixture
def clip(tmp_path: Path) -> Path:
    rng = np.random.default_rng(1)
    frames = [rng.integers(0, 255, (48, 64, 3), dtype=np.uint8) for _ in range(6)]
    return trackhelpers.write_video(tmp_path / "noise.mp4", frames)


def _bench(clip: Path, *options: str) -> list[str]:
    return ["bench", "tracker", str(clip), "--landmarks-dir", "", "--json", *options]


def _error(capsys: pytest.CaptureFixture[str]) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def test_a_folder_that_is_not_a_checkout_is_refused(
    tmp_path: Path, clip: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(_bench(clip, "--peer-osf", str(tmp_path))) == 2
    assert "not an OpenSeeFace checkout" in _error(capsys)


def test_a_missing_model_or_lfs_pointer_is_refused(
    tmp_path: Path, clip: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    osf = _fake_osf(tmp_path / "osf")
    (osf / "models" / "lm_model0_opt.onnx").write_bytes(b"version https://git-lfs.github.com")
    assert cli.main(_bench(clip, "--peer-osf", str(osf))) == 2
    assert "models/lm_model0_opt.onnx is a Git LFS pointer" in _error(capsys)
    (osf / "models" / "lm_model0_opt.onnx").write_bytes(b"a model")
    (osf / "models" / "mnv3_detection_opt.onnx").unlink()
    assert cli.main(_bench(clip, "--peer-osf", str(osf))) == 2
    assert "mnv3_detection_opt.onnx is missing" in _error(capsys)


def test_missing_onnxruntime_is_one_line(
    tmp_path: Path, clip: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    osf = _fake_osf(tmp_path / "osf")
    python = _fake_python(tmp_path / "py", "raise ImportError('No module named onnxruntime')")
    code = cli.main(_bench(clip, "--peer-osf", str(osf), "--peer-python", str(python)))
    assert code == 2
    assert "onnxruntime is not installed" in _error(capsys)


def test_peer_python_must_exist_and_needs_peer_osf(
    tmp_path: Path, clip: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    osf = _fake_osf(tmp_path / "osf")
    missing = tmp_path / "nope" / "python"
    assert cli.main(_bench(clip, "--peer-osf", str(osf), "--peer-python", str(missing))) == 2
    assert "--peer-python" in _error(capsys)
    assert cli.main(_bench(clip, "--peer-python", sys.executable)) == 2
    assert "needs --peer-osf" in _error(capsys)


@pytest.mark.parametrize(
    ("behaviour", "expected"),
    [("os._exit(9)", "(exit 9:"), ("raise RuntimeError('boom')", "RuntimeError: boom")],
)
def test_a_peer_that_crashes_is_one_line(
    tmp_path: Path, clip: Path, capsys: pytest.CaptureFixture[str], behaviour: str, expected: str
) -> None:
    osf = _fake_osf(tmp_path / "osf", behaviour)
    python = _fake_python(tmp_path / "py", "__version__ = '0-fake'")
    code = cli.main(_bench(clip, "--peer-osf", str(osf), "--peer-python", str(python)))
    assert code == 2
    line = _error(capsys)
    assert "OpenSeeFace crashed" in line and expected in line


def test_the_peer_gets_every_frame_and_is_compared(
    tmp_path: Path, clip: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    osf = _fake_osf(tmp_path / "osf", "time.sleep(0.002)")
    python = _fake_python(tmp_path / "py", "__version__ = '0-fake'")
    code = cli.main(_bench(clip, "--peer-osf", str(osf), "--peer-python", str(python)))
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    peer = report["peer_osf"]
    assert peer["frames"] == report["videos"]["noise"]["frames"] == 6
    assert peer["onnxruntime"] == "0-fake" and peer["python"] == str(python)
    assert peer["ms_per_frame_median"] >= 2.0
    assert peer["inkface_speedup"] > 0
    assert peer["videos"]["noise"]["faces_fraction"] == 1.0


def test_the_real_openseeface(shared_data: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder, python = os.environ.get("INKFACE_OSF_DIR"), os.environ.get("INKFACE_OSF_PYTHON")
    if not folder or not python:
        pytest.skip("set INKFACE_OSF_DIR and INKFACE_OSF_PYTHON to run the real OpenSeeFace")
    clip = trackhelpers.clip_path(shared_data)
    options = ["--max-frames", "30", "--peer-osf", folder, "--peer-python", python]
    assert cli.main(_bench(clip, *options)) == 0
    peer = json.loads(capsys.readouterr().out)["peer_osf"]
    assert peer["frames"] == 30 and peer["videos"][clip.stem]["faces_fraction"] > 0.9
    assert 1.0 < peer["ms_per_frame_median"] < 200.0


FAKE_FACETRACKER = """
import argparse, socket, struct, time
parser = argparse.ArgumentParser()
parser.add_argument("-c"); parser.add_argument("-i"); parser.add_argument("-p", type=int)
parser.add_argument("--log-data")
for option in ("--model", "--faces", "--visualize", "--silent", "--max-threads"):
    parser.add_argument(option)
args = parser.parse_args()
assert args.model == "0" and args.faces == "1" and args.silent == "0" and args.max_threads == "1"
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
with open(args.log_data, "w") as log:
    log.write("Frame,Time,Width,Height\\r\\n")
    for frame in range(1, 4):
        now = time.time() + frame
        print("Took 1.00ms")
        if frame == 2:
            continue  # no face in the second frame
        points = [float(frame + k % 30) for k in range(136)]
        record = struct.pack(
            "<di2f2fBf4f3f3f68f136f210f14f", now, 0, 64.0, 48.0, 1.0, 0.5, 1, 2.0,
            *[0.0, 0.0, 0.0, 1.0], *[180.0, 0.0, 90.0], *[0.0, 0.0, -3.0],
            *[0.9] * 68, *points, *[0.25] * 210, *[0.1] * 14,
        )
        sock.sendto(record, (args.i, args.p))
        log.write(f"{frame},{now},64,48\\r\\n")
time.sleep(0.2)
"""


def test_osf_reference_matches_packets_to_frames(tmp_path: Path, clip: Path) -> None:
    from inkface.bench import osf_reference

    osf = _fake_osf(tmp_path / "osf")
    (osf / "facetracker.py").write_text(FAKE_FACETRACKER)
    out = tmp_path / "out"
    python = _fake_python(tmp_path / "py", "__version__ = '0-fake'")
    argv = ["--osf", str(osf), "--python", str(python), "-o", str(out), str(clip)]
    assert osf_reference.main(argv) == 0
    ref = np.load(out / "noise.npz")
    assert ref["frame"].tolist() == [0, 1, 2]  # one row per Took line
    assert ref["detected"].tolist() == [True, False, True]
    assert ref["landmarks"].dtype == np.float32 and ref["landmarks"].shape == (3, 68, 2)
    assert ref["landmarks"][2, 0].tolist() == [3.0, 4.0]
    assert np.isnan(ref["landmarks"][1]).all() and ref["success"].tolist() == [1, 0, 1]
    assert ref["points3d"].dtype == np.float16 and ref["eye_open"][0].tolist() == [1.0, 0.5]
    assert int(ref["width"]) == 64 and int(ref["height"]) == 48
    assert list(ref["feature_names"])[:2] == ["eye_l", "eye_r"]


def test_osf_reference_refuses_a_folder_that_is_not_a_checkout(
    tmp_path: Path, clip: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from inkface.bench import osf_reference

    assert osf_reference.main(["--osf", str(tmp_path), "-o", str(tmp_path), str(clip)]) == 2
    assert "not an OpenSeeFace checkout" in capsys.readouterr().err
