"""The OpenSeeFace side of ``inkface bench tracker --peer-osf DIR``: a script, run by the
peer's own interpreter (``python osf_worker.py DIR``), never imported by inkface.

OpenSeeFace needs onnxruntime and OpenCV 4 (OpenCV 5 breaks its ``solvePnP`` use), so it
cannot share our process. This script uses only the standard library, numpy and the
checkout in DIR. It builds ``tracker.Tracker`` as ``facetracker.py`` does for
``--model 0 --faces 1 --max-threads 1`` with every other option at its default, then
times only ``Tracker.predict`` on frames it is sent.

The pipe protocol (all little-endian). First the worker writes one JSON line:
``{"ok": true, "onnxruntime": VERSION, "opencv": VERSION}``, or ``{"ok": false, "error":
TEXT}`` and exits 3. Then it reads messages of a 16-byte header ``<4sIII`` (kind, width,
height, channels):

* ``FRAM``: followed by ``width * height * channels`` bytes of a BGR uint8 frame; the
  answer is ``<di``: the milliseconds ``predict`` took and how many faces it returned.
* ``RSET``: the next frame starts a new video (a fresh tracker); no answer.
* ``QUIT``: exit 0.

Anything the checkout prints goes to stderr, so it cannot corrupt the answers. An
exception in ``predict`` is printed to stderr and ends the worker with status 4.
"""

from __future__ import annotations

import importlib
import json
import os
import struct
import sys
import time
import traceback
from typing import Any, BinaryIO

HEADER = struct.Struct("<4sIII")
ANSWER = struct.Struct("<di")
LANDMARK_MODEL = "lm_model0_opt.onnx"


def _tracker_args(folder: str) -> dict[str, Any]:
    """``facetracker.py``'s ``Tracker(...)`` arguments for ``--model 0 --faces 1
    --max-threads 1``, all else default (as in shared/data/reference_osf/README.md)."""
    return {
        "threshold": None,
        "max_threads": 1,
        "max_faces": 1,
        "discard_after": 10,
        "scan_every": 3,
        "silent": True,
        "model_type": 0,
        "model_dir": os.path.join(folder, "models"),
        "no_gaze": False,
        "detection_threshold": 0.6,
        "use_retinaface": 0,
        "max_feature_updates": 900,
        "static_model": True,
        "try_hard": False,
    }


def _hello(channel: BinaryIO, message: dict[str, Any]) -> None:
    channel.write((json.dumps(message) + "\n").encode("utf-8"))
    channel.flush()


class _Refused(Exception):
    """The peer cannot run; the text says why."""


def _load(folder: str) -> tuple[Any, Any, dict[str, Any]]:
    """(numpy, OpenSeeFace's tracker module, versions); _Refused naming what is missing."""
    try:
        onnxruntime = importlib.import_module("onnxruntime")
    except ImportError as error:
        raise _Refused(f"onnxruntime is not installed for {sys.executable} ({error})") from None
    try:
        numpy = importlib.import_module("numpy")
        cv2 = importlib.import_module("cv2")
    except ImportError as error:
        raise _Refused(f"{error} (OpenSeeFace needs numpy and opencv-python < 5)") from None
    sys.path.insert(0, folder)
    try:
        module = importlib.import_module("tracker")
    except Exception as error:  # noqa: BLE001 - any failure to import is the peer's
        raise _Refused(f"cannot import OpenSeeFace's tracker.py: {error!r}") from None
    if not hasattr(module, "Tracker"):
        raise _Refused(f"{folder}/tracker.py has no Tracker class")
    versions = {"onnxruntime": onnxruntime.__version__, "opencv": cv2.__version__}
    return numpy, module, versions


def _read_exactly(source: BinaryIO, size: int) -> bytes:
    data = bytearray()
    while len(data) < size:
        chunk = source.read(size - len(data))
        if not chunk:
            raise EOFError
        data += chunk
    return bytes(data)


def _serve(folder: str, numpy: Any, module: Any, source: BinaryIO, channel: BinaryIO) -> int:
    tracker: Any = None
    size = (0, 0)
    args = _tracker_args(folder)
    while True:
        try:
            kind, width, height, channels = HEADER.unpack(_read_exactly(source, HEADER.size))
        except EOFError:
            return 0
        if kind == b"QUIT":
            return 0
        if kind == b"RSET":
            tracker = None
            continue
        raw = _read_exactly(source, width * height * channels)
        frame = numpy.frombuffer(raw, numpy.uint8).reshape(height, width, channels).copy()
        if tracker is None or size != (width, height):
            tracker = module.Tracker(width, height, **args)
            size = (width, height)
        start = time.perf_counter()
        faces = tracker.predict(frame)
        elapsed = (time.perf_counter() - start) * 1000.0
        channel.write(ANSWER.pack(elapsed, len(faces)))
        channel.flush()


def main(argv: list[str]) -> int:
    # Our answers go over the original stdout; whatever OpenSeeFace prints, to stderr.
    channel = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    os.environ["OMP_NUM_THREADS"] = "1"  # as facetracker.py sets for --max-threads 1
    if len(argv) != 2:
        _hello(channel, {"ok": False, "error": "usage: osf_worker.py OPENSEEFACE_DIR"})
        return 3
    folder = os.path.abspath(argv[1])
    # This script's own folder (inkface/bench, with a tracker.py) must not shadow the peer's.
    here = os.path.dirname(os.path.abspath(__file__))
    sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != here]
    try:
        numpy, module, versions = _load(folder)
    except _Refused as refusal:
        _hello(channel, {"ok": False, "error": str(refusal)})
        return 3
    _hello(channel, {"ok": True, **versions})
    try:
        return _serve(folder, numpy, module, sys.stdin.buffer, channel)
    except BrokenPipeError:
        return 0
    except Exception:  # noqa: BLE001 - reported on stderr, the bench names the exit
        traceback.print_exc()
        return 4


if __name__ == "__main__":
    sys.exit(main(sys.argv))
