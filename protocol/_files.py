"""Reading input files and writing output files atomically, with one-line errors.

This file knows paths, temporary siblings and renames; it knows nothing about formats.
Every command's file I/O goes through here so a bad path reads the same everywhere:
``"<what> <path> does not exist"``, ``"cannot write <what> <path>: folder x does not exist"``.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ._errors import InkfaceError

__all__ = ["FileError", "check_output", "read_input", "write_atomic"]


class FileError(InkfaceError, OSError):
    """An input file could not be read, or an output file could not be written.

    Also an OSError, so code that handled the plain OSError before still does.
    """


def read_input(path: str | os.PathLike[str], what: str) -> bytes:
    """The bytes of input file ``path``; FileError naming ``what`` and the path otherwise."""
    source = Path(path)
    if not source.exists():
        raise FileError(f"{what} {source} does not exist")
    if source.is_dir():
        raise FileError(f"{what} {source} is a folder, not a file")
    try:
        return source.read_bytes()
    except OSError as error:
        raise FileError(f"cannot read {what} {source}: {error.strerror or error}") from None


def check_output(path: str | os.PathLike[str], what: str) -> Path:
    """``path`` as a Path if a file can be written there, else FileError saying why.

    Checks what can be checked before any work is done: the folder exists (and is one) and
    ``path`` itself is not a folder. An existing file is fine: it is replaced.
    """
    target = Path(path)
    parent = target.parent
    if target.is_dir():
        raise FileError(f"cannot write {what} {target}: it is a folder")
    if not parent.exists():
        raise FileError(f"cannot write {what} {target}: folder {parent} does not exist")
    if not parent.is_dir():
        raise FileError(f"cannot write {what} {target}: {parent} is not a folder")
    return target


def write_atomic(
    path: str | os.PathLike[str], data: bytes, what: str, *, durable: bool = True
) -> None:
    """Write ``data`` to ``path`` via a temporary sibling and a rename (mode 0644).

    Readers see the old file or the whole new one, never part of it; on failure the
    temporary file is removed and FileError names ``what`` and ``path`` (never the
    temporary name). ``durable`` fsyncs before the rename.
    """
    target = check_output(path, what)
    try:
        fd, temp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as error:
        raise FileError(f"cannot write {what} {target}: {error.strerror or error}") from None
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            if durable:
                handle.flush()
                os.fsync(handle.fileno())
        os.chmod(temp, 0o644)  # mkstemp makes it private; this is an ordinary file
        os.replace(temp, target)
    except OSError as error:
        Path(temp).unlink(missing_ok=True)
        raise FileError(f"cannot write {what} {target}: {error.strerror or error}") from None
    except BaseException:
        Path(temp).unlink(missing_ok=True)
        raise
