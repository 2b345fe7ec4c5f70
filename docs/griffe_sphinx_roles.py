"""Griffe extension: the reST/Sphinx markup of ``encircle``'s docstrings, made Markdown.

The docstrings are numpydoc, written for Sphinx; mkdocstrings renders them as Markdown.
This extension rewrites, once the package is loaded (Griffe's ``on_package`` event), the
reST constructs that Markdown would show as literal text:

=================================  ======================================================
reST                               Markdown written here
=================================  ======================================================
``:func:`x```, ``:class:`~a.B```,  an autorefs cross-reference to the object's full path,
``:meth:``, ``:attr:``, ``:mod:``,  marked optional (``<autoref identifier="a.B" optional>``):
``:data:``, ``:exc:``, ``:obj:``,   a link where the object is rendered on some page, else
``:const:`` (``py:`` forms too)    the title as code (never an error). Unresolvable names
                                   (numpy, the standard library) become code directly.
``:math:`x```, ``.. math::``       ``$x$`` and a ``$$`` block (``pymdownx.arithmatex``)
simple tables (``===  ===``)       a pipe table
``text::`` + indented block        ``text:`` + a fenced code block
```text <url>`_``                  ``[text](url)``
``#:`` comments on an attribute    the attribute's docstring (Sphinx autodoc's form)
=================================  ======================================================

Role titles follow Sphinx: ``~a.b.c`` shows ``c``, ``title <target>`` shows ``title``,
``.a.b`` shows ``a.b``, ``:func:``/``:meth:`` titles get ``()``; ``!x`` is never a link.
A target is looked up as Sphinx's Python domain does: in the scope of the docstring's
object, then in each enclosing class, module and package, then as a full path, then as
the unique object whose path ends with the target (the one nearest the docstring when
several do); an alias is followed to the object it names, so an identifier is always the
path where the object is defined (the anchor mkdocstrings gives it on its module's page).

Nothing in ``src/`` is changed: only the in-memory docstrings that mkdocstrings renders.
Load it from ``mkdocs.yml``::

    plugins:
      - mkdocstrings:
          handlers:
            python:
              options:
                extensions:
                  - docs/griffe_sphinx_roles.py:SphinxRoles
"""

from __future__ import annotations

import html
import re
import textwrap
from collections.abc import Callable, Iterator
from typing import Any

import griffe

__all__ = [
    "OBJECT_ROLES",
    "Resolver",
    "SphinxRoles",
    "convert_docstring",
    "convert_inline",
    "convert_blocks",
    "comment_docstring",
]

#: Sphinx Python-domain roles and the Griffe kinds each one names first ("" for any kind).
OBJECT_ROLES: dict[str, tuple[str, ...]] = {
    "func": ("function",),
    "meth": ("function",),
    "class": ("class", "type alias"),
    "exc": ("class",),
    "mod": ("module",),
    "attr": ("attribute", "function"),
    "data": ("attribute", "type alias"),
    "const": ("attribute",),
    "obj": (),
    "any": (),
}
#: Roles whose implicit title gets ``()`` (Sphinx's ``add_function_parentheses``).
CALLABLE_ROLES = frozenset({"func", "meth"})

#: A role: ``:name:`body``` or ``:py:name:`body```, not glued to a word or a backtick.
_ROLE = r"(?<![\w`:]):(?:py:)?(?P<role>[a-z]+):`(?P<body>[^`]+)`"
#: A reST hyperlink: ```text <url>`_`` (or ``__``).
_LINK = r"`(?P<text>[^`<>]+?)\s*<(?P<url>[^`<>\s]+)>`__?"
#: A Markdown/reST inline literal (code span): a run of backticks up to the same run.
_CODE = r"(?P<ticks>`+)(?P<code>.+?)(?<!`)(?P=ticks)(?!`)"
_INLINE = re.compile(f"{_ROLE}|{_LINK}|{_CODE}", re.DOTALL)
_EXPLICIT_TITLE = re.compile(r"^(?P<title>.+?)\s*<(?P<target>[^<>]+)>$", re.DOTALL)

_FENCE = re.compile(r"^\s*(```|~~~)")
#: numpydoc sections whose unindented lines are item headers (``name : type``), not prose.
ITEM_SECTIONS = frozenset(
    {
        "parameters",
        "other parameters",
        "returns",
        "yields",
        "receives",
        "raises",
        "warns",
        "attributes",
        "functions",
        "methods",
        "classes",
        "modules",
        "type aliases",
        "type parameters",
    }
)
_MATH_DIRECTIVE = re.compile(r"^(?P<indent>\s*)\.\. math::\s*(?P<arg>.*)$")
_DIRECTIVE = re.compile(r"^\s*\.\. [\w:-]+::")
_TABLE_BORDER = re.compile(r"^(?P<indent>\s*)=+(?: +=+)+\s*$")

#: A function ``(role, target) -> identifier or None`` that resolves a role's target.
ResolveFn = Callable[[str, str], "str | None"]


# ---------------------------------------------------------------------------- inline


def _code_span(text: str) -> str:
    """``text`` as a Markdown code span (with a longer fence if it holds backticks)."""
    runs = [len(m) for m in re.findall(r"`+", text)]
    fence = "`" * (max(runs, default=0) + 1)
    pad = " " if text.startswith("`") or text.endswith("`") else ""
    return f"{fence}{pad}{text}{pad}{fence}"


def _role_title(role: str, body: str) -> tuple[str, str, bool]:
    """``(title, target, explicit)`` of a role's body, Sphinx's rules."""
    body = " ".join(body.split())
    match = _EXPLICIT_TITLE.match(body)
    if match:
        return match["title"], match["target"].strip(), True
    target = body.lstrip("!")
    if target.startswith("~"):
        target = target[1:]
        title = target.rpartition(".")[2]
    else:
        title = target.lstrip(".")  # a leading dot only tells where to search
    if role in CALLABLE_ROLES and not title.endswith(")"):
        title += "()"
    return title, target, False


def _role(role: str, body: str, resolve: ResolveFn) -> str:
    if role == "math":
        return f"${body.strip()}$"
    if role not in OBJECT_ROLES:
        return _code_span(" ".join(body.split()))
    title, target, _ = _role_title(role, body)
    identifier = None if body.lstrip().startswith("!") else resolve(role, target)
    if identifier is None:
        return _code_span(title)
    return (
        f'<autoref identifier="{html.escape(identifier, quote=True)}" optional>'
        f"<code>{html.escape(title, quote=False)}</code></autoref>"
    )


def convert_inline(text: str, resolve: ResolveFn) -> str:
    """Rewrite the roles and reST links of ``text``; code spans are left as they are.

    Parameters
    ----------
    text : str
        Markdown text without fenced code blocks (roles may span line breaks).
    resolve : callable
        ``resolve(role, target)`` returns the full path to link to, or None (the title is
        then shown as code).

    Returns
    -------
    str
        The text with each role replaced by an optional autorefs reference (or a code
        span, or ``$...$`` for ``:math:``) and each reST link by a Markdown link.
    """

    def replace(match: re.Match[str]) -> str:
        if match["role"] is not None:
            return _role(match["role"], match["body"], resolve)
        if match["url"] is not None:
            return f"[{match['text']}]({match['url']})"
        return match.group(0)

    return _INLINE.sub(replace, text)


# ----------------------------------------------------------------------------- blocks


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _block_end(lines: list[str], start: int, indent: int) -> int:
    """First index at or after ``start`` of a non-blank line indented ``<= indent``."""
    end = start
    while end < len(lines) and (not lines[end].strip() or _indent(lines[end]) > indent):
        end += 1
    return end


def _strip_blank_ends(block: list[str]) -> list[str]:
    while block and not block[0].strip():
        block = block[1:]
    while block and not block[-1].strip():
        block = block[:-1]
    return block


def _table(lines: list[str], start: int) -> tuple[list[str], int] | None:
    """A reST simple table starting at ``lines[start]`` as a pipe table, and its end."""
    border = lines[start]
    indent = _indent(border)
    spans = [(m.start(), m.end()) for m in re.finditer(r"=+", border)]
    borders = [start]
    i = start + 1
    while i < len(lines) and len(borders) < 3:
        line = lines[i]
        if _TABLE_BORDER.match(line) and _indent(line) == indent:
            borders.append(i)
        elif line.strip() and _indent(line) < indent:
            break
        i += 1
    if len(borders) < 2:
        return None
    if len(borders) == 2:
        # no header rows: a table of body rows only
        head_lines: list[str] = []
        body_lines = lines[borders[0] + 1 : borders[1]]
    else:
        head_lines = lines[borders[0] + 1 : borders[1]]
        body_lines = lines[borders[1] + 1 : borders[2]]

    def rows(block: list[str]) -> list[list[str]]:
        out: list[list[str]] = []
        for line in block:
            if not line.strip():
                continue
            cells = []
            for k, (a, b) in enumerate(spans):
                stop = len(line) if k == len(spans) - 1 else b
                cells.append(line[a:stop].strip())
            if out and not cells[0]:
                out[-1] = [f"{old} {new}".strip() for old, new in zip(out[-1], cells, strict=True)]
            else:
                out.append(cells)
        return out

    head, body = rows(head_lines), rows(body_lines)
    if not head:
        head = [[""] * len(spans)]
    pad = " " * indent

    def fmt(cells: list[str]) -> str:
        return pad + "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    header = [" ".join(col).strip() for col in zip(*head, strict=True)]
    table = ["", fmt(header), pad + "|" + " --- |" * len(spans)]
    table += [fmt(r) for r in body]
    return [*table, ""], borders[-1] + 1


def _literal_language(intro: str, block: list[str]) -> str:
    """A highlighting language for a literal block: a guess from its first words."""
    first = block[0].lstrip() if block else ""
    if "toml" in intro.lower() or first.startswith("["):
        return "toml"
    if first.startswith(("import ", "from ", ">>>", "ep = ", "env = ")):
        return "python"
    if first.startswith(("encircle", "python ", "pip ", "$ ")):
        return "bash"
    return "text"


def convert_blocks(text: str) -> str:
    """Rewrite reST block constructs: ``.. math::``, simple tables, ``::`` literal blocks.

    Fenced code blocks and doctest lines are copied unchanged.
    """
    lines = text.split("\n")
    out: list[str] = []
    i = 0
    fence: str | None = None
    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        fence_match = _FENCE.match(line)
        if fence is not None:
            out.append(line)
            if fence_match and fence_match.group(1) == fence:
                fence = None
            i += 1
            continue
        if fence_match:
            fence = fence_match.group(1)
            out.append(line)
            i += 1
            continue
        indent = _indent(line)
        pad = " " * indent
        math = _MATH_DIRECTIVE.match(line)
        if math:
            end = _block_end(lines, i + 1, indent)
            body = textwrap.dedent("\n".join(lines[i + 1 : end])).split("\n")
            body = _strip_blank_ends(([math["arg"]] if math["arg"] else []) + body)
            out += ["", pad + "$$", *(pad + b if b else b for b in body), pad + "$$", ""]
            i = end
            continue
        if _TABLE_BORDER.match(line):
            table = _table(lines, i)
            if table is not None:
                out += table[0]
                i = table[1]
                continue
        literal = stripped.endswith("::") and not stripped.startswith(">>>")
        if literal and not _DIRECTIVE.match(line):
            nxt = i + 1
            while nxt < len(lines) and not lines[nxt].strip():
                nxt += 1
            if nxt > i + 1 and nxt < len(lines) and _indent(lines[nxt]) > indent:
                end = _block_end(lines, nxt, indent)
                block = _strip_blank_ends(textwrap.dedent("\n".join(lines[nxt:end])).split("\n"))
                intro = stripped[:-2]
                if intro.endswith(" ") or not intro:
                    intro = intro.rstrip()  # "text ::" -> "text"; "::" alone -> nothing
                else:
                    intro += ":"  # "text::" -> "text:"
                if intro:
                    out.append(pad + intro)
                language = _literal_language(intro, block)
                out += ["", pad + "```" + language, *(pad + b if b else b for b in block)]
                out += [pad + "```", ""]
                i = end
                continue
        out.append(line)
        i += 1
    return "\n".join(out)


def _segments(text: str) -> Iterator[tuple[bool, str]]:
    """``text`` cut into ``(is_code_or_math, chunk)``: fenced blocks and ``$$`` blocks apart."""
    chunk: list[str] = []
    fence: str | None = None
    in_math = False
    for line in text.split("\n"):
        fence_match = _FENCE.match(line)
        if fence is None and not in_math and (fence_match or line.strip() == "$$"):
            if chunk:
                yield False, "\n".join(chunk)
            chunk = [line]
            if fence_match:
                fence = fence_match.group(1)
            else:
                in_math = True
            continue
        if fence is not None or in_math:
            chunk.append(line)
            closes = (fence_match and fence_match.group(1) == fence) or (
                in_math and line.strip() == "$$"
            )
            if closes:
                yield True, "\n".join(chunk)
                chunk, fence, in_math = [], None, False
            continue
        chunk.append(line)
    if chunk:
        yield fence is not None or in_math, "\n".join(chunk)


def _item_header_lines(lines: list[str]) -> set[int]:
    """Indices of the item header lines (``name : type``) of the numpydoc item sections."""
    headers: set[int] = set()
    section: str | None = None
    for i, line in enumerate(lines):
        underline = lines[i + 1] if i + 1 < len(lines) else ""
        if line.strip() and re.fullmatch(r"\s*-{3,}\s*", underline):
            section = line.strip().lower()
            continue
        if re.fullmatch(r"\s*-{3,}\s*", line):
            continue
        if section in ITEM_SECTIONS and line.strip() and _indent(line) == 0:
            headers.add(i)
    return headers


def convert_docstring(text: str, resolve: ResolveFn) -> str:
    """The whole rewrite of one docstring: blocks first, then inline markup outside code.

    Parameters
    ----------
    text : str
        A docstring (numpydoc with reST markup).
    resolve : callable
        ``resolve(role, target) -> identifier or None``, see :func:`convert_inline`.

    Returns
    -------
    str
        Markdown that mkdocstrings renders with links, math, tables and code blocks. In
        the item header lines of numpydoc sections (``name : type``, which Griffe reads as
        names and annotations, not Markdown) roles become plain code.
    """
    lines = convert_blocks(text).split("\n")
    for i in _item_header_lines(lines):
        lines[i] = convert_inline(lines[i], lambda role, target: None)
    parts = [
        chunk if is_code else convert_inline(chunk, resolve)
        for is_code, chunk in _segments("\n".join(lines))
    ]
    return "\n".join(parts)


# -------------------------------------------------------------------------- resolution


def _final(obj: griffe.Object | griffe.Alias) -> griffe.Object | None:
    """The object an alias finally names (None when it leaves the loaded packages)."""
    if not isinstance(obj, griffe.Alias):
        return obj
    try:
        target = obj.final_target
    except (griffe.AliasResolutionError, griffe.CyclicAliasError):
        return None
    return target if isinstance(target, griffe.Object) else None


def iter_objects(root: griffe.Object) -> Iterator[griffe.Object]:
    """``root`` and every object defined under it (aliases are not followed)."""
    stack = [root]
    while stack:
        obj = stack.pop()
        yield obj
        stack += [m for m in reversed(list(obj.members.values())) if not m.is_alias]  # type: ignore[misc]


class Resolver:
    """Look up a role's target in the object tree of one package, as Sphinx would.

    Parameters
    ----------
    root : griffe.Module
        The loaded top-level package.
    """

    def __init__(self, root: griffe.Module) -> None:
        self.root = root
        self._by_name: dict[str, list[griffe.Object]] = {}
        for obj in iter_objects(root):
            self._by_name.setdefault(obj.name, []).append(obj)

    def lookup(self, path: str) -> griffe.Object | None:
        """The object at the dotted ``path`` (aliases followed), or None."""
        parts = path.split(".")
        if not parts or parts[0] != self.root.name:
            return None
        obj: griffe.Object | None = self.root
        for part in parts[1:]:
            if obj is None:
                return None
            member = obj.members.get(part)
            if member is None:
                return None
            obj = _final(member)
        return obj

    @staticmethod
    def _fits(obj: griffe.Object, kinds: tuple[str, ...]) -> bool:
        return not kinds or obj.kind.value in kinds

    def _adjust(self, obj: griffe.Object, kinds: tuple[str, ...]) -> griffe.Object:
        """A module asked for as a function or class: its same-named member, if any.

        ``encircle.simulate`` is both the module and, in the package namespace, the
        function re-exported from it; Griffe's tree holds the module.
        """
        if obj.is_module and kinds and "module" not in kinds:
            member = obj.members.get(obj.name)
            inner = _final(member) if member is not None else None
            if inner is not None and self._fits(inner, kinds):
                return inner
        return obj

    def resolve(self, role: str, target: str, scope: griffe.Object) -> str | None:
        """The full path of the object ``target`` names from the docstring of ``scope``.

        Parameters
        ----------
        role : str
            The role's name (``"func"``, ``"class"``, ...; see :data:`OBJECT_ROLES`).
        target : str
            The role's target, without ``~``; may start with dots (relative).
        scope : griffe.Object
            The object whose docstring holds the role.

        Returns
        -------
        str or None
            The path where the object is defined, or None if no object of the package
            answers to ``target`` (an external name such as ``numpy.ndarray``).
        """
        kinds = OBJECT_ROLES.get(role, ())
        # a target wrapped at a dot ("a.\n    b") reads as "a.b"
        name = re.sub(r"\.\s+", ".", target.lstrip(".").strip())
        if not name or not re.fullmatch(r"[\w.]+", name):
            return None
        candidates: list[str] = []
        node: griffe.Object | None = scope
        while node is not None:
            candidates.append(f"{node.path}.{name}")
            node = node.parent
        if not target.startswith("."):
            candidates.append(name)
        found = [o for o in (self.lookup(c) for c in candidates) if o is not None]
        found = [self._adjust(o, kinds) for o in found]
        for strict in (True, False):
            for obj in found:
                if not strict or self._fits(obj, kinds):
                    return obj.path
        return self._in_package(name, kinds) or self._by_suffix(name, kinds, scope)

    def _in_package(self, name: str, kinds: tuple[str, ...]) -> str | None:
        """A full path through a lazy re-export: the one object of that name in the package.

        ``encircle.viz.plot_episode`` is served by the module ``__getattr__`` of
        ``encircle.viz`` (invisible to static analysis); it names the only object called
        ``plot_episode`` under ``encircle.viz``.
        """
        head, _, last = name.rpartition(".")
        package = self.lookup(head) if head else None
        if package is None or not package.is_module:
            return None
        inside = [
            o
            for o in self._by_name.get(last, [])
            if o.path.startswith(package.path + ".") and self._fits(o, kinds)
        ]
        return inside[0].path if len(inside) == 1 else None

    def _by_suffix(self, name: str, kinds: tuple[str, ...], scope: griffe.Object) -> str | None:
        """The object whose path ends with ``name``: the only one, or the nearest one."""
        last = name.rpartition(".")[2]
        matches = [
            o for o in self._by_name.get(last, []) if o.path == name or o.path.endswith("." + name)
        ]
        fitting = [o for o in matches if self._fits(o, kinds)] or matches
        if not fitting:
            return None
        if len(fitting) == 1:
            return fitting[0].path

        def shared(obj: griffe.Object) -> int:
            a, b = obj.path.split("."), scope.path.split(".")
            n = 0
            while n < min(len(a), len(b)) and a[n] == b[n]:
                n += 1
            return n

        best = max(shared(o) for o in fitting)
        nearest = [o for o in fitting if shared(o) == best]
        return nearest[0].path if len(nearest) == 1 else None


# ------------------------------------------------------------------ attribute comments


def comment_docstring(lines: list[str], lineno: int) -> str | None:
    """The Sphinx ``#:`` documentation of the assignment on line ``lineno`` (1-based).

    Either the block of ``#:`` comment lines right above it (same indentation), or a
    trailing ``#: text`` on the line itself; None when there is neither.
    """
    if not 1 <= lineno <= len(lines):
        return None
    line = lines[lineno - 1]
    indent = _indent(line)
    above: list[str] = []
    k = lineno - 2
    while k >= 0:
        prev = lines[k]
        if _indent(prev) == indent and prev.lstrip().startswith("#:"):
            above.append(prev.lstrip()[2:])
            k -= 1
        else:
            break
    if above:
        return textwrap.dedent("\n".join(reversed(above))).strip()
    trailing = re.search(r"\s#:\s?(?P<text>[^'\"]*)$", line)
    if trailing and trailing["text"].strip():
        return trailing["text"].strip()
    return None


# ---------------------------------------------------------------------------- extension


class SphinxRoles(griffe.Extension):
    """Rewrite the reST markup of every docstring of a loaded package (see the module doc).

    Parameters
    ----------
    attribute_comments : bool
        Also turn ``#:`` comments into the docstrings of the attributes they document.
    """

    def __init__(self, *, attribute_comments: bool = True) -> None:
        super().__init__()
        self.attribute_comments = attribute_comments

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs: Any) -> None:
        """Griffe event: the whole package is loaded; rewrite its docstrings in place."""
        resolver = Resolver(pkg)
        for obj in list(iter_objects(pkg)):
            if self.attribute_comments and obj.is_attribute and obj.docstring is None:
                self._attach_comment(obj, loader)
            if obj.docstring is None:
                continue

            def resolve(role: str, target: str, scope: griffe.Object = obj) -> str | None:
                return resolver.resolve(role, target, scope)

            obj.docstring.value = convert_docstring(obj.docstring.value, resolve)

    @staticmethod
    def _attach_comment(obj: griffe.Object, loader: griffe.GriffeLoader) -> None:
        if obj.lineno is None or isinstance(obj.filepath, list):
            return
        try:
            lines = obj.lines_collection[obj.filepath]
        except (KeyError, ValueError):
            return
        text = comment_docstring(lines, obj.lineno)
        if text:
            obj.docstring = griffe.Docstring(
                text,
                lineno=obj.lineno,
                endlineno=obj.lineno,
                parent=obj,
                parser=loader.docstring_parser,
                parser_options=loader.docstring_options,
            )
