"""MkDocs hook: an API block of a package shows what the package defines, not its re-exports.

``::: encircle.tube`` would render every name of ``encircle.tube.__all__``, and most of
them are re-exported from submodules that have pages of their own (the same class twice,
under two anchors). For a bare directive line (no indented options under it) of a module
that re-exports public names, this hook adds::

    ::: encircle.tube
        options:
          members: [...]      # the public objects defined in the module itself

(``members: false`` when it defines none: the block shows the module's docstring). A page
that gives its own options is left as it is. What a module defines is read statically with
Griffe from the ``paths`` of the mkdocstrings Python handler, so the lists follow the code.
"""

from __future__ import annotations

import json
import re
from functools import lru_cache
from pathlib import Path
from typing import Any

import griffe

#: A bare mkdocstrings directive line.
DIRECTIVE = re.compile(r"^::: (?P<path>[\w.]+)[ \t]*$")
#: The package whose modules the hook knows.
PACKAGE = "encircle"
#: Where its source lives, relative to ``mkdocs.yml``.
SOURCE = "src"


@lru_cache(maxsize=4)
def _package(search_path: str) -> griffe.Module:
    loaded = griffe.load(PACKAGE, search_paths=[search_path], resolve_aliases=False)
    if not isinstance(loaded, griffe.Module):  # pragma: no cover - a package is a module
        raise TypeError(f"{PACKAGE!r} did not load as a module")
    return loaded


def own_members(path: str, search_path: str) -> list[str] | None:
    """Public names defined in module ``path``, in source order; None if it re-exports none.

    Parameters
    ----------
    path : str
        Dotted module path (``"encircle.tube"``).
    search_path : str
        Folder that holds the package.

    Returns
    -------
    list of str or None
        None when the module has no public alias (the default rendering is right), else
        the public members that are not aliases and not submodules.
    """
    if path != PACKAGE and not path.startswith(PACKAGE + "."):
        return None
    obj: griffe.Object | griffe.Alias = _package(search_path)
    for part in path.split(".")[1:]:
        member = obj.members.get(part)
        if member is None or member.is_alias:
            return None
        obj = member
    if not obj.is_module:
        return None
    members = list(obj.members.values())
    if not any(m.is_alias and m.is_public for m in members):
        return None
    own = [m for m in members if not m.is_alias and not m.is_module and m.is_public]
    own.sort(key=lambda m: m.lineno or 0)
    return [m.name for m in own]


def expand(markdown: str, search_path: str) -> str:
    """``markdown`` with a ``members`` option under every bare directive that needs one."""
    lines = markdown.split("\n")
    out: list[str] = []
    for i, line in enumerate(lines):
        out.append(line)
        match = DIRECTIVE.match(line)
        if not match:
            continue
        following = lines[i + 1] if i + 1 < len(lines) else ""
        if following.strip() and following[:1] in (" ", "\t"):
            continue  # the page gives its own options
        members = own_members(match["path"], search_path)
        if members is None:
            continue
        out += ["    options:", f"      members: {json.dumps(members) if members else 'false'}"]
    return "\n".join(out)


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """MkDocs event: expand the bare directives of a page."""
    if "::: " not in markdown:
        return markdown
    root = Path(config["config_file_path"]).resolve().parent
    return expand(markdown, str(root / SOURCE))
