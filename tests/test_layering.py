"""The layering rule of docs/architecture.md, read from the imports with ``ast``.

Every ``import`` and ``from ... import`` of the library counts, those inside functions
included. The rule:

* ``inkface.protocol`` imports nothing of ours;
* ``inkface.sender`` and ``inkface.receiver`` import protocol (and the receiver the
  bundled art, ``inkface.artsets``), never each other, never the application layer;
* nothing imports another package's private modules (``inkface.receiver.udp`` from
  outside the receiver); the application layer (``inkface`` itself: the CLI, commands,
  benches, authoring tools) composes the packages through their public modules;
* nobody, tests included, imports the source folders by their bare names (``protocol``,
  ``sender``...): there is one import name, ``inkface``.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# source folder -> the package it is installed as
FOLDERS = {
    "protocol": "inkface.protocol",
    "sender": "inkface.sender",
    "receiver": "inkface.receiver",
    "artsets": "inkface.artsets",
    "inkface": "inkface",
}
LIBRARIES = ("inkface.protocol", "inkface.sender", "inkface.receiver", "inkface.artsets")

# package -> the packages of ours it may import (itself always)
ALLOWED = {
    "inkface.protocol": set(),
    "inkface.sender": {"inkface.protocol"},
    "inkface.receiver": {"inkface.protocol", "inkface.artsets"},
    "inkface.artsets": set(),
    "inkface": {*LIBRARIES},
}
BARE_NAMES = ("protocol", "sender", "receiver", "artsets")


def _modules() -> Iterator[tuple[str, Path]]:
    for folder, package in FOLDERS.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = path.relative_to(ROOT / folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            yield ".".join((package, *parts)), path


def _imports(module: str, path: Path) -> Iterator[tuple[int, list[str]]]:
    """(line, absolute names) of every import statement, relative ones resolved.

    ``from A import b`` gives ``A`` and ``A.b`` (``b`` may be a module: ``_udp``).
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield node.lineno, [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            yield node.lineno, [base, *(f"{base}.{alias.name}" for alias in node.names)]


def _owner(module: str) -> str | None:
    """The package of ours a module belongs to (the app layer is plain ``inkface``)."""
    for package in LIBRARIES:
        if module == package or module.startswith(package + "."):
            return package
    if module == "inkface" or module.startswith("inkface."):
        return "inkface"
    return None


def _private_part(module: str, owner: str) -> bool:
    inner = module[len(owner) :].lstrip(".")
    return any(part.startswith("_") and part != "__init__" for part in inner.split(".") if part)


def layering_violations() -> list[str]:
    found = []
    for module, path in _modules():
        importer = _owner(module)
        assert importer is not None
        where = f"{path.relative_to(ROOT)}"
        for line, targets in _imports(module, path):
            problems = [_problem(importer, target) for target in targets]
            first = next((problem for problem in problems if problem), None)
            if first:
                found.append(f"{where}:{line}: {first}")
    return found


def _problem(importer: str, target: str) -> str | None:
    if target.split(".")[0] in BARE_NAMES:
        return f"imports {target} by its folder name"
    owner = _owner(target)
    if owner is None or owner == importer:
        return None
    if owner not in ALLOWED[importer]:
        return f"{importer} imports {target}"
    if _private_part(target, owner):
        return f"imports the private module {target}"
    return None


def test_the_packages_keep_their_layers() -> None:
    assert layering_violations() == []


def test_tests_use_the_one_import_name() -> None:
    found = []
    for path in sorted((ROOT / "tests").rglob("*.py")):
        for line, targets in _imports("tests." + path.stem, path):
            if any(target.split(".")[0] in BARE_NAMES for target in targets):
                found.append(f"{path.relative_to(ROOT)}:{line}: {targets[0]}")
    assert found == []


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("from inkface.receiver import daemon\n", "inkface.sender imports inkface.receiver"),
        ("def f():\n    import inkface.cli\n", "inkface.sender imports inkface.cli"),
        ("from inkface.protocol._auth import Signer\n", "private module"),
        ("import receiver.gl\n", "by its folder name"),
    ],
)
def test_the_rule_catches_what_it_forbids(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, source: str, expected: str
) -> None:
    """The checker finds a planted import in a copy of the layout (it can fail)."""
    for folder in FOLDERS:
        (tmp_path / folder).mkdir()
    (tmp_path / "sender" / "planted.py").write_text(source)
    monkeypatch.setitem(globals(), "ROOT", tmp_path)
    found = layering_violations()
    assert len(found) == 1 and expected in found[0], found
