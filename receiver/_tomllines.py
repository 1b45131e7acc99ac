"""Line numbers for a TOML document, so art-set problems can name the manifest line.

This file knows just enough TOML lexing (strings, comments, brackets, headers, keys) to
say on which line a table, a key or an array element starts; it does not parse values
(tomllib does that) and knows nothing about art sets.
"""

from __future__ import annotations

import contextlib
import re
from dataclasses import dataclass, field

__all__ = ["TomlLines"]

_HEADER = re.compile(r"\[\[\s*([^\]\s]+)\s*\]\]|\[\s*([^\]\s]+)\s*\]")
_KEY = re.compile(r"\s*([A-Za-z0-9_.\-\"']+)\s*=")


@dataclass
class _Block:
    line: int
    keys: dict[str, int] = field(default_factory=dict)
    items: dict[str, list[int]] = field(default_factory=dict)


class TomlLines:
    """Where things start in a TOML text (1-based line numbers; None when not found).

    ``table("meta")`` is the ``[meta]`` header; ``table("eyes", 2)`` the third
    ``[[eyes]]`` header; ``key("eyes", 2, "lines")`` the line of ``lines =`` in that
    block; ``item("eyes", 2, "lines", 4)`` the line where the fifth element of that
    array value starts. Top-level keys live in table ``""``.
    """

    def __init__(self, text: str) -> None:
        self._blocks: dict[tuple[str, int], _Block] = {("", 0): _Block(1)}
        self._counts: dict[str, int] = {}
        # line numbers are a courtesy, never a failure
        with contextlib.suppress(Exception):
            self._scan(text)

    def table(self, name: str, index: int = 0) -> int | None:
        block = self._blocks.get((name, index))
        return block.line if block else None

    def key(self, name: str, index: int, key: str) -> int | None:
        block = self._blocks.get((name, index))
        if block is None:
            return None
        return block.keys.get(key, block.line)

    def item(self, name: str, index: int, key: str, item: int) -> int | None:
        block = self._blocks.get((name, index))
        if block is None:
            return None
        items = block.items.get(key, [])
        if 0 <= item < len(items):
            return items[item]
        return self.key(name, index, key)

    def _scan(self, text: str) -> None:
        block = self._blocks[("", 0)]
        line_no = 1
        depth = 0
        in_value = False
        current_key = ""
        pos = 0
        at_line_start = True
        expect_item = False
        n = len(text)
        while pos < n:
            char = text[pos]
            if char == "\n":
                line_no += 1
                pos += 1
                at_line_start = True
                if depth == 0:
                    in_value = False
                continue
            if char in " \t\r":
                pos += 1
                continue
            if char == "#":
                end = text.find("\n", pos)
                pos = n if end < 0 else end
                continue
            if not in_value and depth == 0 and at_line_start:
                end = text.find("\n", pos)
                line = text[pos:] if end < 0 else text[pos:end]
                header = _HEADER.match(line)
                if char == "[" and header:
                    name = header.group(1) or header.group(2)
                    index = self._counts.get(name, 0) if header.group(1) else 0
                    if header.group(1):
                        self._counts[name] = index + 1
                    block = _Block(line_no)
                    self._blocks[(name, index)] = block
                    pos += header.end()
                    at_line_start = False
                    continue
                key = _KEY.match(line)
                if key:
                    current_key = key.group(1).strip("\"'")
                    block.keys.setdefault(current_key, line_no)
                    block.items.setdefault(current_key, [])
                    in_value = True
                    pos += key.end()
                    at_line_start = False
                    continue
            at_line_start = False
            if depth == 1 and expect_item and char not in "],":
                block.items[current_key].append(line_no)
                expect_item = False
            if char in "\"'":
                pos, line_no = self._skip_string(text, pos, line_no)
                continue
            if char in "[{":
                depth += 1
                expect_item = depth == 1 and char == "["
            elif char in "]}":
                depth = max(depth - 1, 0)
            elif char == "," and depth == 1:
                expect_item = True
            pos += 1

    @staticmethod
    def _skip_string(text: str, pos: int, line_no: int) -> tuple[int, int]:
        quote = text[pos]
        triple = text[pos : pos + 3] == quote * 3
        if triple:
            end = text.find(quote * 3, pos + 3)
            end = len(text) if end < 0 else end + 3
        else:
            end = pos + 1
            while end < len(text) and text[end] not in (quote, "\n"):
                end += 2 if quote == '"' and text[end] == "\\" else 1
            end += 1
        return end, line_no + text.count("\n", pos, min(end, len(text)))
