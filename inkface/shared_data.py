"""Where the benchmarks find the real test material.

``$INKFACE_SHARED_DATA`` when set, else ``shared/data`` beside the checkout (the layout
CI uses: the clone and ``shared/`` side by side). Knows paths only.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["shared_data_dir"]


def shared_data_dir() -> Path:
    """The folder holding ``video/``, ``reference_osf/``, ``landmarks/``, ``fap/``, ``art/``."""
    env = os.environ.get("INKFACE_SHARED_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "data"
