"""Partial outputs: how every output of ours is named, locked and cleaned up while written.

This file knows paths, advisory locks, process ids and free space (the room kept back
to finish a video on a full disk); it knows nothing about video or images. The
receiver's file sinks, the tracker's overlay video and ``write_atomic`` (every JSON,
profile, recording and PNG we write) use it, so a killed run of any command leaves only
names of this one pattern, which the next run on the same output removes.

A writer puts ``OUT`` into a sibling named ``.OUT.inkface-partial-PID-XXXXXXXX.tmp`` (PID
is the writing process, ``XXXXXXXX`` random), holding an exclusive ``flock`` on it while it
writes, and renames it onto ``OUT`` when done. A video sink also keeps room back in
``.OUT.inkface-partial-PID-XXXXXXXX.reserve.tmp`` (``Reserve``: freed to finish the file
when the disk fills). A run killed with SIGKILL leaves these files behind; the next sink
that opens ``OUT`` removes each (``remove_stale``) when nobody holds its lock and its
process is gone (or it has not changed for STALE_AFTER_S). Only names that match this
pattern exactly, for the same ``OUT``, owned by this user and not links, are touched.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import logging
import os
import resource
import shutil
import stat
import tempfile
import time
from pathlib import Path
from typing import Final

__all__ = [
    "FULL_ERRNOS",
    "PARTIAL_TAG",
    "STALE_AFTER_S",
    "GuardedFile",
    "Partial",
    "Reserve",
    "partial_prefix",
    "remove_stale",
]

logger = logging.getLogger(__name__)

PARTIAL_TAG: Final = "inkface-partial"
"""The word in every partial output's name: ``.OUT.inkface-partial-PID-XXXXXXXX.tmp``."""

STALE_AFTER_S: Final = 600.0
"""An unlocked partial output this old is stale even if a process of its PID runs (a PID
reused since); an unlocked one whose process is gone is stale at once."""

FULL_ERRNOS: Final = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})
"""Write errors that mean "no more room": the disk, the quota or the file size limit."""


def partial_prefix(target: Path) -> str:
    """``.OUT.inkface-partial-``: how every partial output of ``target`` begins."""
    return f".{target.name}.{PARTIAL_TAG}-"


class Partial:
    """A locked temporary file or folder beside ``target`` (see the module docstring).

    ``path`` is the partial output; the lock is held until ``release()`` (idempotent).
    OSError from the file system as it comes (the caller names the output).
    """

    def __init__(self, target: Path, *, folder: bool = False, suffix: str = ".tmp") -> None:
        prefix = f"{partial_prefix(target)}{os.getpid()}-"
        parent = target.parent if str(target.parent) else Path(".")
        self.folder = folder
        if folder:
            self.path = Path(tempfile.mkdtemp(prefix=prefix, suffix=suffix, dir=parent))
            try:
                self._fd = os.open(self.path, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
            except BaseException:
                self.path.rmdir()
                raise
        else:
            self._fd, name = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=parent)
            self.path = Path(name)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as error:  # a file system without locks: cleaned up by age only
            logger.debug("cannot lock %s: %s", self.path, error)
        except BaseException:
            self.remove()
            raise

    @property
    def fd(self) -> int:
        """The descriptor holding the lock (the file itself, for a file)."""
        return self._fd

    def release(self) -> None:
        """Drop the lock (the path stays); idempotent."""
        if self._fd >= 0:
            with contextlib.suppress(OSError):
                os.close(self._fd)
            self._fd = -1

    def remove(self) -> None:
        """Release and delete the partial output (whatever it holds); idempotent."""
        self.release()
        if self.folder:
            shutil.rmtree(self.path, ignore_errors=True)
        else:
            self.path.unlink(missing_ok=True)


def remove_stale(target: Path) -> list[Path]:
    """Remove the partial outputs of ``target`` that killed runs left; the paths removed."""
    parent = target.parent if str(target.parent) else Path(".")
    prefix = partial_prefix(target)
    removed: list[Path] = []
    try:
        entries = [e for e in os.scandir(parent) if e.name.startswith(prefix)]
    except OSError:
        return removed
    for entry in entries:
        pid = _owner_pid(entry.name[len(prefix) :])
        if pid is None or not _is_stale(Path(entry.path), pid):
            continue
        path = Path(entry.path)
        if entry.is_dir(follow_symlinks=False):
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
        removed.append(path)
        logger.info("removed %s, left by a run of %s that was killed (pid %d)", path, target, pid)
    return removed


def _owner_pid(rest: str) -> int | None:
    """The PID in ``PID-XXXXXXXX.tmp`` (or ``...reserve.tmp``); None if it isn't our pattern."""
    pid, dash, tail = rest.partition("-")
    if not (dash and pid.isdigit() and tail.endswith(".tmp")):
        return None
    return int(pid)


def _is_stale(path: Path, pid: int) -> bool:
    """Ours (this user's, not a link), unlocked, and its process gone or itself old."""
    try:
        info = os.lstat(path)
    except OSError:
        return False
    if stat.S_ISLNK(info.st_mode) or info.st_uid != os.geteuid():
        return False
    if not (stat.S_ISREG(info.st_mode) or stat.S_ISDIR(info.st_mode)):
        return False
    locked = _locked(path)
    old = time.time() - info.st_mtime > STALE_AFTER_S
    if locked is None:  # no locks here: only age can tell
        return old
    return not locked and (old or not _running(pid))


def _locked(path: Path) -> bool | None:
    """Whether some process holds the partial output's lock (it is being written); None
    when this file system can't say."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError:
        return True  # can't open it: leave it
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return None
    finally:
        os.close(fd)  # also drops the lock, if taken
    return False


def _running(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # exists, another user's
    return True


class Reserve:
    """Room kept back on the output's file system: a locked partial file of ``size`` bytes.

    ``ensure(n)`` grows it to at least ``n`` bytes (False when the disk is too full to);
    ``release()`` deletes it, freeing that room to finish the output in.
    """

    def __init__(self, target: Path) -> None:
        self._partial: Partial | None = Partial(target, suffix=".reserve.tmp")
        self.size = 0

    GROW: Final = 64 * 1024
    """Bytes it grows by beyond what is asked, so that it grows rarely."""

    def ensure(self, size: int) -> bool:
        if self._partial is None or size <= self.size:
            return self._partial is not None
        grown = size + self.GROW if self.size else size
        try:
            os.posix_fallocate(self._partial.fd, 0, grown)
        except OSError as error:
            if error.errno in FULL_ERRNOS:
                return False
            logger.debug("cannot reserve room beside the output: %s", error)
        self.size = grown
        return True

    def release(self) -> None:
        if self._partial is not None:
            self._partial.remove()
            self._partial = None


class GuardedFile:
    """The file object an encoder writes through: "full" is noticed while there is room left.

    When a write fails for lack of room (FULL_ERRNOS), the reserve is released and the
    write retried; ``full`` then holds that error and the caller finishes the file in the
    room freed. A process file size limit (RLIMIT_FSIZE) is treated the same way, ``room``
    bytes before it. Other errors (and a retry that fails too) are raised as they come.
    """

    def __init__(self, fd: int, reserve: Reserve) -> None:
        self.fd = fd
        self.reserve = reserve
        self.full: OSError | None = None
        self.written = 0
        soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
        self._size_limit = None if soft == resource.RLIM_INFINITY else int(soft)

    def write(self, data: bytes) -> int:
        end = os.lseek(self.fd, 0, os.SEEK_CUR) + len(data)
        if self._size_limit is not None and end > self._size_limit - self.reserve.size:
            self._mark_full(OSError(errno.EFBIG, os.strerror(errno.EFBIG)))
        try:
            count = os.write(self.fd, data)
        except OSError as error:
            if error.errno not in FULL_ERRNOS or self.full is not None:
                raise
            self._mark_full(error)
            count = os.write(self.fd, data)
        self.written += count
        return count

    def mark_full(self, error: OSError) -> None:
        """Declare the output full (e.g. the reserve could not grow)."""
        self._mark_full(error)

    def _mark_full(self, error: OSError) -> None:
        if self.full is None:
            self.full = error
            self.reserve.release()

    def seek(self, offset: int, whence: int = os.SEEK_SET) -> int:
        return os.lseek(self.fd, offset, whence)

    def tell(self) -> int:
        return os.lseek(self.fd, 0, os.SEEK_CUR)

    def seekable(self) -> bool:
        return True

    def writable(self) -> bool:
        return True
