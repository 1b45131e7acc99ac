"""Make OpenSeeFace reference landmarks for more clips, the way ``reference_osf`` was made.

``python -m inkface.bench.osf_reference --osf DIR [--python PATH] -o OUT CLIP...`` runs
OpenSeeFace's own ``facetracker.py`` on each clip with exactly the command of
``shared/data/reference_osf/README.md`` (``--model 0 --faces 1 --visualize 0 --silent 0
--max-threads 1 --log-data``, every other option at its default) in the peer's
interpreter (onnxruntime, opencv-python < 5), receives its UDP datagrams on a free port
of 127.0.0.1, matches each packet to its frame by its ``time`` field (the ``--log-data``
CSV pairs the same double with the 1-based frame counter) and writes ``OUT/<stem>.npz``
with the README's fields: one row per decoded frame (the number of ``Took`` lines, one per
``Tracker.predict`` call), NaN where no face was sent.

The output is a local cache, not shipped data; ``inkface bench tracker --reference-dir
OUT`` scores against it. Nothing here tunes anything.
"""

from __future__ import annotations

import argparse
import csv
import socket
import subprocess
import sys
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from inkface.bench.tracker import BenchError, check_osf_checkout, peer_python
from inkface.protocol import OSF_FEATURE_NAMES, InkfaceError, OsfRecord, decode_osf

_POINTS, _POINTS_3D = 68, 70


@dataclass
class _Listener:
    """Every datagram that reaches a UDP socket on 127.0.0.1, on a thread."""

    sock: socket.socket
    datagrams: list[bytes] = field(default_factory=list)
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None

    @classmethod
    def open(cls) -> _Listener:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(0.1)
        listener = cls(sock)
        listener._thread = threading.Thread(target=listener._receive, daemon=True)
        listener._thread.start()
        return listener

    @property
    def port(self) -> int:
        return int(self.sock.getsockname()[1])

    def _receive(self) -> None:
        while not self._stop.is_set():
            try:
                self.datagrams.append(self.sock.recv(65535))
            except TimeoutError:
                continue

    def close(self) -> list[bytes]:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        self.sock.close()
        return self.datagrams


def _frames_by_time(log: Path) -> dict[float, int]:
    """{packet time: 0-based frame} from the ``--log-data`` CSV (``Frame`` is 1-based)."""
    with log.open(newline="", encoding="utf-8") as handle:
        rows = csv.reader(handle)
        next(rows, None)
        return {float(row[1]): int(row[0]) - 1 for row in rows if row}


def run_facetracker(
    osf: Path, python: str, clip: Path
) -> tuple[list[bytes], dict[float, int], int]:
    """(datagrams, {time: frame}, predict calls) of one ``facetracker.py`` run on ``clip``."""
    listener = _Listener.open()
    with tempfile.TemporaryDirectory() as scratch:
        log = Path(scratch) / "log.csv"
        command = [
            python,
            "facetracker.py",
            "-c",
            str(clip.resolve()),
            "--model",
            "0",
            "--faces",
            "1",
            "--visualize",
            "0",
            "--silent",
            "0",
            "--max-threads",
            "1",
            "-i",
            "127.0.0.1",
            "-p",
            str(listener.port),
            "--log-data",
            str(log),
        ]
        done = subprocess.run(command, cwd=osf, capture_output=True, text=True, check=False)
        datagrams = listener.close()
        if done.returncode != 0 or not log.is_file():
            tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no message"]
            raise BenchError(f"facetracker.py on {clip} failed (exit {done.returncode}: {tail[0]})")
        calls = sum(line.startswith("Took ") for line in done.stdout.splitlines())
        return datagrams, _frames_by_time(log), calls


def _container(clip: Path) -> tuple[int, int, float]:
    capture = cv2.VideoCapture(str(clip))
    try:
        width = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH))
        height = int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
        return width, height, float(capture.get(cv2.CAP_PROP_FPS))
    finally:
        capture.release()


def reference_arrays(
    records: dict[int, OsfRecord], frames: int, size: tuple[int, int, float]
) -> dict[str, np.ndarray]:
    """The README's ``.npz`` fields for ``frames`` rows from {frame: record}."""
    nan = np.float32(np.nan)
    out: dict[str, np.ndarray] = {
        "frame": np.arange(frames, dtype=np.int32),
        "detected": np.zeros(frames, bool),
        "time": np.full(frames, np.nan),
        "success": np.zeros(frames, np.uint8),
        "eye_open": np.full((frames, 2), nan, np.float32),
        "landmarks": np.full((frames, _POINTS, 2), nan, np.float32),
        "confidence": np.full((frames, _POINTS), nan, np.float32),
        "euler": np.full((frames, 3), nan, np.float32),
        "quaternion": np.full((frames, 4), nan, np.float32),
        "translation": np.full((frames, 3), nan, np.float32),
        "pnp_error": np.full(frames, nan, np.float32),
        "points3d": np.full((frames, _POINTS_3D, 3), np.nan, np.float16),
        "features": np.full((frames, len(OSF_FEATURE_NAMES)), nan, np.float32),
    }
    for i, record in records.items():
        if not 0 <= i < frames:
            raise BenchError(f"packet for frame {i} of {frames}")
        out["detected"][i] = True
        out["time"][i] = record.time
        out["success"][i] = int(record.success)
        out["pnp_error"][i] = record.pnp_error
        for name in (
            "eye_open",
            "landmarks",
            "confidence",
            "euler",
            "quaternion",
            "translation",
            "features",
        ):
            out[name][i] = getattr(record, name)
        out["points3d"][i] = record.points3d.astype(np.float16)
    width, height, fps = size
    out["feature_names"] = np.array(OSF_FEATURE_NAMES)
    out["width"], out["height"] = np.array(width, np.int32), np.array(height, np.int32)
    out["fps"] = np.array(fps, np.float32)
    return out


def make_reference(osf: Path, python: str, clip: Path, out: Path) -> dict[str, int]:
    """Run OpenSeeFace on ``clip`` and write ``out/<stem>.npz``; counts for the log."""
    datagrams, frame_of, calls = run_facetracker(osf, python, clip)
    records: dict[int, OsfRecord] = {}
    for datagram in datagrams:
        record = decode_osf(datagram)[0]  # --faces 1: one record a datagram
        if record.time not in frame_of:
            raise BenchError(f"{clip.name}: a packet whose time is not in the CSV")
        records[frame_of[record.time]] = record
    if len(records) != len(frame_of):
        raise BenchError(
            f"{clip.name}: {len(frame_of)} frames logged but {len(records)} packets received"
        )
    arrays = reference_arrays(records, calls, _container(clip))
    out.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out / f"{clip.stem}.npz", **arrays)  # type: ignore[arg-type]
    return {"frames": calls, "detected": len(records)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m inkface.bench.osf_reference")
    parser.add_argument("clips", nargs="+", type=Path, help="videos to run OpenSeeFace on")
    parser.add_argument("--osf", type=Path, required=True, help="an OpenSeeFace checkout")
    parser.add_argument("--python", type=Path, default=None, help="its interpreter")
    parser.add_argument("-o", "--out", type=Path, required=True, help="folder for the .npz files")
    args = parser.parse_args(argv)
    try:
        check_osf_checkout(args.osf, "--osf")
        python = peer_python(args.osf, args.python)
        for clip in args.clips:
            if not clip.is_file():
                raise BenchError(f"{clip} does not exist")
            counts = make_reference(args.osf, python, clip, args.out)
            print(f"{clip.stem}: {counts['detected']} of {counts['frames']} frames with a face")
    except InkfaceError as error:
        print(f"osf_reference: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
