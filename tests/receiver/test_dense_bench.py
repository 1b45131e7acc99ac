"""``inkface bench morph --json``'s ghosting figure, ``ghost_ink``, per path and part."""

from __future__ import annotations

from typing import Any

from inkface.bench.morph import GHOST_PATHS


def test_bench_morph_reports_ghost_ink_per_path_and_part(tiny_bench_morph: dict[str, Any]) -> None:
    ghost = tiny_bench_morph["ghost_ink"]
    assert set(ghost) == set(GHOST_PATHS) == {"exact", "tables", "dense", "default"}
    for path in GHOST_PATHS:
        assert set(ghost[path]) == {"eyes", "mouths"}
        assert all(isinstance(v, float) and -1.0 <= v <= 1.0 for v in ghost[path].values())
    # the tiny set has no correspondence.npz: the default path is the Beier–Neely tables
    assert ghost["default"] == ghost["tables"]
