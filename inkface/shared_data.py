"""Where the benchmarks find the real test material (clips, reference landmarks, stills).

Only where they are told: ``--data-dir DIR`` (``inkface._options.add_data_dir``), else
``$INKFACE_SHARED_DATA``; never from where the package happens to be installed. The folder
holds ``video/``, ``reference_osf/``, ``landmarks/``, ``fap/``, ``art/``. Knows paths only.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

from inkface.protocol import InkfaceError

__all__ = ["ENV", "SharedDataError", "find_shared_data", "shared_data_dir"]

ENV = "INKFACE_SHARED_DATA"

logger = logging.getLogger(__name__)


class SharedDataError(InkfaceError):
    """No usable shared data where the command needs it (names the command and the fix)."""


def find_shared_data(data_dir: Path | None = None) -> Path | None:
    """``data_dir`` (the ``--data-dir`` option) if given, else ``$INKFACE_SHARED_DATA``;
    None when neither is set (a variable that names no folder is logged and ignored).

    A ``--data-dir`` that is not a folder is refused (SharedDataError): the user asked
    for it."""
    if data_dir is not None:
        return _checked(data_dir)
    env, problem = _from_env()
    if problem is not None:
        logger.warning("%s; ignored", problem)
    return env


def shared_data_dir(data_dir: Path | None, command: str) -> Path:
    """The shared data folder ``command`` ("inkface bench tracker") needs, or
    SharedDataError saying, in one line, how to give it."""
    if data_dir is not None:
        return _checked(data_dir)
    env, problem = _from_env()
    if env is None:
        reason = f"{problem}; " if problem else ""
        raise SharedDataError(
            f"{command}: no shared data: {reason}pass --data-dir DIR or set {ENV}"
        )
    return env


def _checked(data_dir: Path) -> Path:
    if not data_dir.is_dir():
        raise SharedDataError(f"--data-dir {data_dir} is not a folder")
    return data_dir


def _from_env() -> tuple[Path | None, str | None]:
    """(the folder ``$INKFACE_SHARED_DATA`` names, or None; what is wrong with it)."""
    env = os.environ.get(ENV)
    if not env:
        return None, None
    if not Path(env).is_dir():
        return None, f"{ENV} is {env}, which is not a folder"
    return Path(env), None
