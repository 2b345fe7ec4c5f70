"""TOML reading of scenario and plan files: one parser, one wording of its errors.

``tomllib`` (Python 3.11+) or its backport ``tomli``, with two conveniences for files
written by hand: a leading UTF-8 byte-order mark (as Windows Notepad saves) is dropped, and
when the parser refuses a key or table given twice (its message names neither) the first
such key and its two lines are added to the message.
"""

from __future__ import annotations

import re
import sys
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = ["TOMLDecodeError", "error_text", "loads"]

TOMLDecodeError = tomllib.TOMLDecodeError

_BOM = "\ufeff"
_HEADER = re.compile(r"^\[(\[)?\s*([^\[\]]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"^(\"[^\"]*\"|'[^']*'|[A-Za-z0-9_.\-]+(?:\s*\.\s*[A-Za-z0-9_\-]+)*)\s*=")


def loads(text: str) -> dict[str, Any]:
    """``tomllib.loads(text)``, a leading byte-order mark dropped."""
    if text.startswith(_BOM):
        text = text[len(_BOM) :]
    data: dict[str, Any] = tomllib.loads(text)
    return data


def error_text(text: str, exc: Exception) -> str:
    """The parser's message for ``text``, with the key or table set twice where that is why."""
    message = str(exc)
    if "overwrite" in message or "declare" in message or "twice" in message:
        twice = _set_twice(text[len(_BOM) :] if text.startswith(_BOM) else text)
        if twice:
            message = f"{message}: {twice}"
    return message


def _set_twice(text: str) -> str | None:
    """The first key (or table header) set twice in one table, with its lines; else None.

    A line scan, not a parser (multi-line strings and inline tables are not followed): it
    only adds a hint to a message the parser has already given.
    """
    table: str | None = ""
    keys: dict[tuple[str, str], int] = {}
    headers: dict[str, int] = {}
    for n, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        header = _HEADER.match(s)
        if header:
            name = re.sub(r"\s*\.\s*", ".", header.group(2))
            if header.group(1):  # [[array of tables]]: a new element, with new sub-tables
                table = None
                inner = name + "."
                for old in [h for h in headers if h.startswith(inner)]:
                    del headers[old]
                for pair in [k for k in keys if k[0].startswith(inner)]:
                    del keys[pair]
                continue
            if name in headers:
                return f"table [{name}] is declared twice (lines {headers[name]} and {n})"
            headers[name] = n
            table = name
            continue
        key = _KEY.match(s)
        if key and table is not None:
            k = re.sub(r"\s*\.\s*", ".", key.group(1))
            where = f" in [{table}]" if table else ""
            if (table, k) in keys:
                return f"key {k}{where} is set twice (lines {keys[(table, k)]} and {n})"
            keys[(table, k)] = n
    return None
