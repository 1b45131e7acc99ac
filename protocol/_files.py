"""Reading input files (bounded) and writing output files atomically, with one-line errors.

This file knows paths, temporary siblings and renames; it knows nothing about formats
(each reader passes its own size limit). Every command's file I/O goes through here so a
bad path reads the same everywhere: ``"<what> <path> does not exist"``,
``"cannot write <what> <path>: folder x does not exist"``.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Iterable
from pathlib import Path
from typing import Final

from ._errors import InkfaceError, ProtocolError
from ._partial import Partial, remove_stale

__all__ = [
    "DEFAULT_INPUT_LIMIT",
    "FileError",
    "cache_dir",
    "InputRefused",
    "check_not_input",
    "check_output",
    "read_input",
    "size_text",
    "write_atomic",
]

DEFAULT_INPUT_LIMIT: Final = 64 * 2**20
"""Bytes ``read_input`` reads at most when the caller names no limit of its own."""

_CHUNK: Final = 2**20
_NOT_REGULAR: Final = (
    (stat.S_ISCHR, "character device"),
    (stat.S_ISBLK, "block device"),
    (stat.S_ISFIFO, "FIFO (named pipe)"),
    (stat.S_ISSOCK, "socket"),
)


class FileError(InkfaceError, OSError):
    """An input file could not be read, or an output file could not be written.

    Also an OSError, so code that handled the plain OSError before still does.
    """


class InputRefused(FileError, ProtocolError):
    """An input that is not a regular file (a device, a FIFO) or is over its size limit.

    Both a FileError (it is about the path) and a ProtocolError (a limit of the format).
    """


def size_text(size: int) -> str:
    """``64 MiB``, ``64 KiB`` or ``123 bytes``."""
    for unit, name in ((2**20, "MiB"), (2**10, "KiB")):
        if size >= unit and size % unit == 0:
            return f"{size // unit} {name}"
    return f"{size} bytes"


def _refuse_special(mode: int, what: str, source: Path, limit: int) -> None:
    for test, kind in _NOT_REGULAR:
        if test(mode):
            raise InputRefused(
                f"{what} {source} is a {kind}, not a regular file: a {what} is read "
                f"only from a regular file of at most {size_text(limit)}"
            )


def read_input(
    path: str | os.PathLike[str], what: str, *, limit: int = DEFAULT_INPUT_LIMIT
) -> bytes:
    """The bytes of regular file ``path``, at most ``limit`` of them.

    FileError naming ``what`` and the path when it is missing, a folder or unreadable;
    InputRefused when it is a device, a FIFO or a socket (never opened, so never waited
    on) or longer than ``limit`` (read no further than ``limit + 1`` bytes).
    """
    source = Path(path)
    try:
        mode = os.stat(source).st_mode
    except (FileNotFoundError, NotADirectoryError):
        raise FileError(f"{what} {source} does not exist") from None
    except OSError as error:
        raise FileError(f"cannot read {what} {source}: {error.strerror or error}") from None
    if stat.S_ISDIR(mode):
        raise FileError(f"{what} {source} is a folder, not a file")
    _refuse_special(mode, what, source, limit)
    try:
        fd = os.open(source, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    except OSError as error:
        raise FileError(f"cannot read {what} {source}: {error.strerror or error}") from None
    try:
        return _read_bounded(fd, what, source, limit)
    except FileError:
        raise
    except OSError as error:
        raise FileError(f"cannot read {what} {source}: {error.strerror or error}") from None
    finally:
        os.close(fd)


def _read_bounded(fd: int, what: str, source: Path, limit: int) -> bytes:
    info = os.fstat(fd)  # the file opened, in case the path changed since the stat
    _refuse_special(info.st_mode, what, source, limit)
    if not stat.S_ISREG(info.st_mode):
        raise InputRefused(f"{what} {source} is not a regular file")
    if info.st_size > limit:
        raise InputRefused(
            f"{what} {source} is {info.st_size} bytes, the limit for a {what} is {size_text(limit)}"
        )
    chunks: list[bytes] = []
    got = 0
    while got <= limit:
        chunk = os.read(fd, min(_CHUNK, limit + 1 - got))
        if not chunk:
            return b"".join(chunks)
        chunks.append(chunk)
        got += len(chunk)
    raise InputRefused(f"{what} {source} is over {size_text(limit)}, the limit for a {what}")


def check_not_input(
    output: str | os.PathLike[str],
    inputs: Iterable[str | os.PathLike[str] | None],
    what: str,
) -> None:
    """FileError when ``output`` is (or links to) one of ``inputs``: writing it would destroy it.

    Compares what the paths resolve to (``os.path.samefile``: symlinks and hard links
    included); inputs that are None or do not exist are skipped.
    """
    target = Path(output)
    if not target.exists():
        return
    for given in inputs:
        if given is None:
            continue
        source = Path(given)
        try:
            same = source.exists() and os.path.samefile(target, source)
        except OSError:
            continue
        if same:
            raise FileError(
                f"refusing to write {what} {target}: it is the input {source}, "
                "which writing would destroy"
            )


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
    """Write ``data`` to ``path`` via a locked partial sibling (``_partial``:
    ``.OUT.inkface-partial-PID-XXXXXXXX.tmp``) and a rename (mode 0644).

    Readers see the old file or the whole new one, never part of it; on failure the
    partial file is removed and FileError names ``what`` and ``path`` (never the
    temporary name); partial files a killed run left for the same output are removed
    first. ``durable`` fsyncs before the rename.
    """
    target = check_output(path, what)
    remove_stale(target)
    try:
        partial = Partial(target)
    except OSError as error:
        raise FileError(f"cannot write {what} {target}: {error.strerror or error}") from None
    try:
        with open(partial.fd, "wb", closefd=False) as handle:
            handle.write(data)
            if durable:
                handle.flush()
                os.fsync(handle.fileno())
        os.chmod(partial.path, 0o644)  # mkstemp makes it private; this is an ordinary file
        os.replace(partial.path, target)
        partial.release()
    except OSError as error:
        partial.remove()
        raise FileError(f"cannot write {what} {target}: {error.strerror or error}") from None
    except BaseException:
        partial.remove()
        raise


def cache_dir(*parts: str) -> Path:
    """``$XDG_CACHE_HOME/inkface[/parts...]`` (else ``~/.cache/inkface``): the one folder
    of every cache of ours (warp tables, the sample video, bench recordings). Knows the
    path only; creating it is the writer's business."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base, "inkface", *parts)
