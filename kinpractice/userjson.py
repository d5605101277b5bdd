"""Strict JSON for files users share or edit by hand (query lists, exports, model metadata, database columns).

Python's ``json`` accepts ``NaN`` and ``Infinity``, keeps the last of duplicate
keys, and raises ``RecursionError`` (not ``ValueError``) on input nested a few
thousand levels deep. The readers here turn all of that into one
``ValueError`` whose message names the file (or column) and what was
expected, and cap the nesting at :data:`MAX_DEPTH`, so that code walking the
result recursively never runs out of stack.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

__all__ = ["MAX_DEPTH", "parse_json", "read_json_file", "one_line"]

#: Deepest nesting of lists and objects accepted. The project's own files nest
#: at most 4 levels (an export's movement -> extra -> dict -> list); 64 leaves
#: room for users' extra data and stays far below Python's recursion limit.
MAX_DEPTH = 64


def one_line(text: object, limit: int = 300) -> str:
    """``text`` as one line of at most ``limit`` characters (for messages quoting foreign text)."""
    s = " ".join(str(text).split())
    return s if len(s) <= limit else s[: limit - 3] + "..."


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number (JSON has no NaN or infinity)")


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict:
    out: dict = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"the key {key!r} appears twice in one object")
        out[key] = value
    return out


def _depth_exceeds(value: Any, limit: int) -> bool:
    # Iterative, so that checking a deep value cannot itself exhaust the stack.
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, (list, dict)):
            if depth > limit:
                return True
            children = item.values() if isinstance(item, dict) else item
            stack.extend((child, depth + 1) for child in children if isinstance(child, (list, dict)))
    return False


def parse_json(text: str | bytes, what: str, *, max_depth: int = MAX_DEPTH) -> Any:
    """Parse ``text`` as strict JSON, or raise ValueError starting with ``what`` (e.g. "queries file q.json").

    Refused: invalid JSON, NaN/Infinity, duplicate keys in an object, and
    nesting deeper than ``max_depth`` lists/objects.
    """
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ValueError(f"{what} is not UTF-8 text ({exc}); expected JSON") from None
    if not isinstance(text, str):
        raise ValueError(f"{what} holds a {type(text).__name__}, expected JSON text")
    too_deep = ValueError(f"{what} nests lists or objects more than {max_depth} levels deep; expected at most "
                          f"{max_depth}")
    try:
        value = json.loads(text, parse_constant=_reject_constant, object_pairs_hook=_no_duplicates)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{what} is not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    except RecursionError:
        raise too_deep from None
    except ValueError as exc:
        raise ValueError(f"{what} is not valid JSON: {exc}") from None
    # Only a document with many brackets can be too deep: the walk is skipped for the others.
    if text.count("[") + text.count("{") > max_depth and _depth_exceeds(value, max_depth):
        raise too_deep
    return value


def read_json_file(path: str | os.PathLike, what: str) -> Any:
    """Read the file ``path`` as strict JSON (see :func:`parse_json`); ``what`` names it in messages.

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    ValueError
        It is a directory, unreadable, not UTF-8, or not strict JSON.
    """
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{what} {p} is a directory, expected a JSON file")
    if not p.exists():
        raise FileNotFoundError(f"{what} {p} does not exist")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ValueError(f"{what} {p} cannot be read: {exc.strerror or exc}") from None
    return parse_json(data, f"{what} {p}")
