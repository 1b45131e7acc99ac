"""The text side of art-set checking: a manifest's nesting depth, bounded messages.

This file knows just enough TOML lexing to find brackets outside strings and comments,
and how to show a value or a message in one short line; it knows nothing about the
art-set format (``_artset_check.Loader`` uses it). Private: use receiver.artset.
"""

from __future__ import annotations

import re
import reprlib

import numpy as np

from inkface.receiver.artset import MAX_NESTING

__all__ = ["clip", "shown", "shown_path", "too_deep"]

MESSAGE_CHARS = 300  # a problem's message at most (a value may be a megabyte long)

# What can hold brackets that are not nesting: strings and comments. Every alternative
# matches wherever it starts (an unterminated string runs to the end of its line, or of
# the text), so removing them is one linear pass, whatever the text holds.
_STRINGS_AND_COMMENTS = re.compile(
    r'"""(?:[^"\\]|\\[\s\S]?|"(?!""))*(?:"""|\Z)'
    r"|'''[\s\S]*?(?:'''|\Z)"
    r'|"(?:[^"\\\n]|\\.?)*(?:"|$)'
    r"|'[^'\n]*(?:'|$)"
    r"|#[^\n]*",
    re.MULTILINE,
)

_SHOWN = reprlib.Repr()
_SHOWN.maxlevel, _SHOWN.maxlist, _SHOWN.maxtuple, _SHOWN.maxdict = 4, 6, 6, 4
_SHOWN.maxstring, _SHOWN.maxother, _SHOWN.maxlong = 120, 40, 40


def shown(value: object) -> str:
    """repr(value) for a message, bounded: long strings and lists are elided with ``...``
    without walking all of them (a hostile manifest may hold a megabyte in one value)."""
    return _SHOWN.repr(value)


def too_deep(text: str) -> int | None:
    """The 1-based line where arrays / inline tables first nest deeper than MAX_NESTING
    (brackets in strings and comments aside), or None. Linear, no parsing: the depth is
    the running sum of +1 per opening and -1 per closing bracket, kept from going below 0."""
    skeleton = _STRINGS_AND_COMMENTS.sub(lambda m: "\n" * m.group().count("\n"), text)
    data = np.frombuffer(skeleton.encode("utf-8"), dtype=np.uint8)
    step = np.zeros(len(data), dtype=np.int32)
    step[(data == ord("[")) | (data == ord("{"))] = 1
    step[(data == ord("]")) | (data == ord("}"))] = -1
    walk = np.cumsum(step, dtype=np.int32)
    depth = walk - np.minimum(np.minimum.accumulate(walk), 0)  # the walk reflected at 0
    over = np.flatnonzero(depth > MAX_NESTING)
    if not over.size:
        return None
    return int(np.count_nonzero(data[: over[0]] == ord("\n"))) + 1


def clip(message: str, limit: int = MESSAGE_CHARS) -> str:
    """A message of at most ``limit`` characters (the middle elided)."""
    if len(message) <= limit:
        return message
    half = (limit - 5) // 2
    return f"{message[:half]} ... {message[-half:]}"


def shown_path(path: str) -> str:
    """A path for a message: as it is, or elided when long, or repr'd when unprintable."""
    return clip(path, 160) if path.isprintable() else shown(path)[1:-1]
