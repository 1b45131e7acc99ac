"""The plain-text MPEG-4 FBA ``.fap`` file (Xface, Greta, VREng): parse, format, read, write.

This file knows the text layout and its real-world quirks; it knows nothing about what
the FAPs mean (see _fap.py) or about time. Spec: docs/protocol.md "FAPs" / ".fap files".
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from typing import Final

import numpy as np
import numpy.typing as npt

from ._errors import ProtocolError
from ._fap import FAP_COUNT
from ._files import read_input, write_atomic

__all__ = ["FAP_FILE_LIMIT", "FapSequence", "format_fap", "parse_fap", "read_fap", "write_fap"]

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

VALUE_LIMIT: Final = 2**31 - 1
FAP_FILE_LIMIT: Final = 32 * 2**20
"""Largest .fap file ``read_fap`` reads (bytes): at least 80,000 frames with every FAP set."""
FPS_RANGE: Final = (1.0, 1000.0)
"""Frame rates a sequence may have (as a recording's, protocol.MIN_FPS..MAX_FPS)."""
_EXTRA: Final = {1: 4, 2: 6}  # a masked FAP 1 (viseme) takes 4 numbers, FAP 2 (expression) 6
_INT = re.compile(r"[+-]?\d+\Z")
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?\Z")


@dataclass(frozen=True, eq=False)
class FapSequence:
    """A whole ``.fap`` file: every FAP of every frame, used by us or not.

    ``values`` (N, 68) int64: column j is FAP j + 1, 0 where ``mask`` (N, 68) is False;
    columns 0 and 1 (FAPs 1 and 2) stay 0, their numbers are ``viseme`` (N, 4) and
    ``expression`` (N, 6), meaningful only where the mask sets them.
    """

    fps: float
    mask: BoolArray
    values: IntArray
    name: str = "inkface"
    version: str = "2.1"
    first_frame: int = 0
    viseme: IntArray = field(default_factory=lambda: np.zeros((0, 4), dtype=np.int64))
    expression: IntArray = field(default_factory=lambda: np.zeros((0, 6), dtype=np.int64))

    def __post_init__(self) -> None:
        frames = len(self.mask)
        set_ = object.__setattr__
        set_(self, "mask", np.asarray(self.mask, dtype=np.bool_))
        set_(self, "values", np.asarray(self.values, dtype=np.int64))
        for name, width in (("viseme", 4), ("expression", 6)):
            array = np.asarray(getattr(self, name), dtype=np.int64)
            set_(self, name, np.zeros((frames, width), np.int64) if array.size == 0 else array)
        for name, shape in (
            ("mask", (frames, FAP_COUNT)),
            ("values", (frames, FAP_COUNT)),
            ("viseme", (frames, 4)),
            ("expression", (frames, 6)),
        ):
            if getattr(self, name).shape != shape:
                raise ProtocolError(
                    f"FAP sequence {name} has shape {getattr(self, name).shape}, expected {shape}"
                )
        set_(self, "values", np.where(self.mask, self.values, 0))
        self.values[:, :2] = 0
        low, high = FPS_RANGE
        if not (np.isfinite(self.fps) and low <= self.fps <= high):
            raise ProtocolError(
                f"FAP sequence fps is {self.fps!r}, it must be a number in {low:g}..{high:g}"
            )
        if self.first_frame < 0:
            raise ProtocolError(f"FAP sequence first frame is {self.first_frame}, it must be >= 0")
        if not re.fullmatch(r"\S+", self.version):
            raise ProtocolError(f"FAP version {self.version!r} must be one word")
        if "\n" in self.name or "\r" in self.name:
            raise ProtocolError("FAP sequence name must be one line")
        for name in ("values", "viseme", "expression"):
            if np.abs(getattr(self, name)).max(initial=0) > VALUE_LIMIT:
                raise ProtocolError(f"FAP sequence {name} exceed +-{VALUE_LIMIT}")

    def __len__(self) -> int:
        return len(self.mask)


def _decode(data: bytes | str) -> str:
    if isinstance(data, str):
        return data.removeprefix("\ufeff")
    try:
        return data.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError:
        return data.decode("latin-1")  # Windows paths in Xface headers


def _lines(text: str) -> list[tuple[int, str]]:
    """(1-based line number, stripped text) of every line that is not blank or a # comment."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    out = []
    for number, line in enumerate(lines, start=1):
        stripped = line.strip()
        if stripped and not stripped.startswith("#"):
            out.append((number, stripped))
    return out


def _integer(token: str, what: str, line: int) -> int:
    """An integer token, or a decimal one rounded half away from zero, within +-VALUE_LIMIT."""
    if not _NUMBER.match(token):
        raise ProtocolError(f"line {line}: {what} is {token!r}, not a number")
    magnitude = float(token.lstrip("+-")) if len(token) < 40 else float("inf")
    if not magnitude <= VALUE_LIMIT:
        raise ProtocolError(f"line {line}: {what} is {token[:40]}, beyond +-{VALUE_LIMIT}")
    value = int(token) if _INT.match(token) else int(np.floor(magnitude + 0.5))
    return -abs(value) if token.startswith("-") else abs(value)


@dataclass(frozen=True, slots=True)
class _Header:
    version: str
    name: str
    fps: float
    count: int


def _header(line: int, text: str) -> _Header:
    tokens = text.split()
    if len(tokens) >= FAP_COUNT and all(_INT.match(t) for t in tokens):
        raise ProtocolError(
            f"line {line}: expected the header '<version> <name> <fps> "
            "<frame count>', found what looks like a mask line"
        )
    if len(tokens) < 3:
        raise ProtocolError(
            f"line {line}: header has {len(tokens)} fields, expected "
            "'<version> <name> <fps> <frame count>'"
        )
    version, rest = text.split(None, 1)
    *names, fps_text, count_text = rest.rsplit(None, 2)
    name = names[0].strip() if names else ""
    if not _NUMBER.match(version):
        raise ProtocolError(
            f"line {line}: header version is {version[:40]!r}, not a number like 2.1"
        )
    low, high = FPS_RANGE
    if not _NUMBER.match(fps_text) or not low <= float(fps_text) <= high:
        raise ProtocolError(
            f"line {line}: header fps is {fps_text[:40]!r}, expected a number in {low:g}..{high:g}"
        )
    if not _INT.match(count_text) or len(count_text) > 12 or int(count_text) < 0:
        raise ProtocolError(
            f"line {line}: header frame count is {count_text[:40]!r}, expected an integer >= 0"
        )
    return _Header(version, name, float(fps_text), int(count_text))


def _mask(line: int, text: str) -> BoolArray:
    tokens = text.split()
    if len(tokens) < FAP_COUNT:
        raise ProtocolError(f"line {line}: mask has {len(tokens)} entries, expected {FAP_COUNT}")
    for index, token in enumerate(tokens[:FAP_COUNT]):
        if not _INT.match(token):
            raise ProtocolError(
                f"line {line}: mask entry {index + 1} is {token!r}, expected 0 or 1"
            )
    return np.array([int(t) != 0 for t in tokens[:FAP_COUNT]], dtype=np.bool_)


@dataclass(slots=True)
class _Frames:
    mask: list[BoolArray] = field(default_factory=list)
    values: list[IntArray] = field(default_factory=list)
    viseme: list[list[int]] = field(default_factory=list)
    expression: list[list[int]] = field(default_factory=list)


def _values(line: int, text: str, mask: BoolArray, mask_line: int, out: _Frames) -> int:
    """Parse a value line into ``out``; returns its frame number."""
    tokens = text.split()
    number = _integer(tokens[0], "frame number", line)
    expected = int(mask.sum()) + sum(extra - 1 for fap, extra in _EXTRA.items() if mask[fap - 1])
    if len(tokens) - 1 != expected:
        raise ProtocolError(
            f"line {line}: frame {number} has {len(tokens) - 1} values, "
            f"the mask on line {mask_line} calls for {expected}"
        )
    row = np.zeros(FAP_COUNT, dtype=np.int64)
    extras: dict[int, list[int]] = {1: [0] * 4, 2: [0] * 6}
    position = 1
    for fap in (int(i) + 1 for i in np.flatnonzero(mask)):
        width = _EXTRA.get(fap, 1)
        numbers = [
            _integer(tokens[position + k], f"value {position + k} (FAP {fap})", line)
            for k in range(width)
        ]
        position += width
        if fap in extras:
            extras[fap] = numbers
        else:
            row[fap - 1] = numbers[0]
    out.mask.append(mask)
    out.values.append(row)
    out.viseme.append(extras[1])
    out.expression.append(extras[2])
    return number


def parse_fap(data: bytes | str) -> FapSequence:
    """A ``.fap`` file's content -> FapSequence; ProtocolError naming the line otherwise."""
    lines = _lines(_decode(data))
    if not lines:
        raise ProtocolError("line 1: the file is empty, expected a .fap header")
    header_line, header_text = lines[0]
    header = _header(header_line, header_text)
    frames = _Frames()
    body = lines[1:]
    first = previous = -1
    for k in range(0, len(body), 2):
        mask_line, mask_text = body[k]
        if k + 1 == len(body):
            raise ProtocolError(
                f"line {mask_line}: the file ends after this mask line, its value line is missing"
            )
        value_line, value_text = body[k + 1]
        if len(frames.mask) == header.count:
            raise ProtocolError(
                f"line {mask_line}: frame {header.count + 1} is beyond the "
                f"{header.count} frame(s) that the header on line {header_line} "
                "declares"
            )
        number = _values(value_line, value_text, _mask(mask_line, mask_text), mask_line, frames)
        if number < 0:
            raise ProtocolError(f"line {value_line}: frame number {number} is negative")
        if previous < 0:
            first = number
        elif number != previous + 1:
            raise ProtocolError(
                f"line {value_line}: frame number {number}, expected "
                f"{previous + 1} (frame numbers count up by 1)"
            )
        previous = number
    if len(frames.mask) != header.count:
        last = lines[-1][0]
        raise ProtocolError(
            f"line {last}: the file ends after {len(frames.mask)} frame(s), "
            f"the header on line {header_line} declares {header.count}"
        )
    count = len(frames.mask)
    return FapSequence(
        fps=header.fps,
        mask=np.array(frames.mask, dtype=np.bool_).reshape(count, FAP_COUNT),
        values=np.array(frames.values, dtype=np.int64).reshape(count, FAP_COUNT),
        name=header.name,
        version=header.version,
        first_frame=max(first, 0),
        viseme=np.array(frames.viseme, dtype=np.int64).reshape(count, 4),
        expression=np.array(frames.expression, dtype=np.int64).reshape(count, 6),
    )


def _fps_text(fps: float) -> str:
    return str(int(fps)) if float(fps).is_integer() else repr(float(fps))


def format_fap(sequence: FapSequence) -> str:
    """FapSequence -> ``.fap`` text (LF line ends, 68-entry masks), parseable by parse_fap."""
    s = sequence
    out = [f"{s.version} {s.name or 'unnamed'} {_fps_text(s.fps)} {len(s)}"]
    for index in range(len(s)):
        mask = s.mask[index]
        out.append(" ".join("1" if bit else "0" for bit in mask))
        numbers = [str(s.first_frame + index)]
        for fap in (int(i) + 1 for i in np.flatnonzero(mask)):
            if fap == 1:
                numbers.extend(str(int(v)) for v in s.viseme[index])
            elif fap == 2:
                numbers.extend(str(int(v)) for v in s.expression[index])
            else:
                numbers.append(str(int(s.values[index, fap - 1])))
        out.append(" ".join(numbers))
    return "\n".join(out) + "\n"


def read_fap(path: str | os.PathLike[str]) -> FapSequence:
    """Read a ``.fap`` file; ProtocolError (prefixed with the path) when it is malformed.

    Read through ``read_input`` with FAP_FILE_LIMIT: a device, a FIFO or a larger file is
    refused.
    """
    data = read_input(path, "FAP file", limit=FAP_FILE_LIMIT)
    try:
        return parse_fap(data)
    except ProtocolError as error:
        raise ProtocolError(f"{os.fspath(path)}: {error}") from None


def write_fap(path: str | os.PathLike[str], sequence: FapSequence) -> None:
    """Write ``sequence`` to ``path`` atomically (temporary file in the same folder, rename)."""
    write_atomic(path, format_fap(sequence).encode("utf-8"), "FAP file")
