"""The documentation's machinery: import rules, API page coverage, the docstring rewriter.

Fast tests: the import-cycle check of ``docs/check_imports.py`` on the real source and on
small packages written here (against a brute-force reachability check), that every public
module of ``encircle`` has an API block on some page, and the reST-to-Markdown rewrite of
``docs/griffe_sphinx_roles.py`` (these need Griffe, from the ``docs`` extra, and are
skipped without it). The full ``mkdocs build --strict`` carries the ``slow`` marker; the
Python of ``docs/extending.md`` runs in ``tests/test_docs_extending.py``.
"""

from __future__ import annotations

import importlib
import itertools
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from docs import check_imports

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / "src"
DOCS = ROOT / "docs"
DIRECTIVE = re.compile(r"^::: (?P<path>[\w.]+)\s*$", re.MULTILINE)


@pytest.fixture(scope="module")
def griffe() -> Any:
    """Griffe (the docs extra); the tests that need it are skipped without it."""
    return pytest.importorskip("griffe")


@pytest.fixture(scope="module")
def roles(griffe: Any) -> Any:
    """``docs/griffe_sphinx_roles.py``."""
    return importlib.import_module("docs.griffe_sphinx_roles")


@pytest.fixture(scope="module")
def api_pages(griffe: Any) -> Any:
    """``docs/hooks/api_pages.py``."""
    return importlib.import_module("docs.hooks.api_pages")


def write_package(root: Path, files: dict[str, str]) -> Path:
    """Write ``{relative path: source}`` under ``root`` and return ``root``."""
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text), encoding="utf-8")
    return root


# ------------------------------------------------------------------------- import rules


@pytest.fixture(scope="module")
def edges() -> list[Any]:
    """The import statements between the modules of ``src/encircle`` (read once)."""
    return check_imports.import_edges(SRC)


def test_the_package_has_no_import_cycle(edges: list[Any]) -> None:
    assert len(edges) > 100  # the check really read the package
    assert check_imports.find_cycles(edges) == []


def test_a_cycle_is_found_with_its_path_and_kinds(tmp_path: Path) -> None:
    src = write_package(
        tmp_path,
        {
            "pkg/__init__.py": "from pkg.a import f\n",
            "pkg/a.py": "from .b import g\ndef f():\n    return g()\n",
            "pkg/b.py": "def g():\n    from pkg import a\n    return a\n",
            "pkg/c.py": (
                "from typing import TYPE_CHECKING\n"
                "if TYPE_CHECKING:\n    from pkg.d import X\n"
                "import pkg.b\n"
            ),
            "pkg/d.py": "import numpy\nfrom pkg.c import Y\nX = 1\n",
        },
    )
    edges = check_imports.import_edges(src, "pkg")
    kinds = {(e.source, e.target): e.kind for e in edges}
    assert kinds[("pkg.a", "pkg.b")] == check_imports.MODULE_LEVEL
    assert kinds[("pkg.b", "pkg.a")] == check_imports.DEFERRED
    assert kinds[("pkg.c", "pkg.d")] == check_imports.TYPE_ONLY
    assert kinds[("pkg.c", "pkg.b")] == check_imports.MODULE_LEVEL
    # the implicit import of the parent package is no edge, and numpy is not ours
    assert ("pkg.a", "pkg") not in kinds and all(e.target.startswith("pkg") for e in edges)
    cycles = check_imports.find_cycles(edges)  # the imports that run
    assert len(cycles) == 1
    path = cycles[0]
    assert path[0] == path[-1] and set(path) == {"pkg.a", "pkg.b"}
    assert all((a, b) in kinds for a, b in itertools.pairwise(path))
    # at import time alone there is none; counting type-only imports there is c <-> d too
    assert check_imports.find_cycles(edges, [check_imports.MODULE_LEVEL]) == []
    assert len(check_imports.find_cycles(edges, None)) == 2
    # the script's exit status: 1 with a cycle, 0 without (at import time)
    (tmp_path / "src").mkdir()
    (tmp_path / "pkg").rename(tmp_path / "src" / "pkg")
    args = ["--root", str(tmp_path), "--package", "pkg"]
    assert check_imports.main(args) == 1
    assert check_imports.main([*args, "--module-level"]) == 0


def _reaches(succ: dict[str, set[str]], a: str) -> set[str]:
    seen: set[str] = set()
    stack = [a]
    while stack:
        for nxt in succ.get(stack.pop(), ()):
            if nxt not in seen:
                seen.add(nxt)
                stack.append(nxt)
    return seen


@pytest.mark.parametrize("seed", range(20))
def test_strongly_connected_components_match_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 12))
    nodes = [f"m{i}" for i in range(n)]
    p = float(rng.uniform(0.05, 0.4))
    succ = {a: {b for b in nodes if rng.random() < p} for a in nodes}
    got = {frozenset(c) for c in check_imports.strongly_connected(nodes, succ)}
    reach = {a: _reaches(succ, a) for a in nodes}
    want = {
        frozenset({b for b in nodes if b == a or (b in reach[a] and a in reach[b])}) for a in nodes
    }
    assert got == want
    cyclic = {c for c in want if len(c) > 1 or next(iter(c)) in succ[next(iter(c))]}
    cycles = check_imports.graph_cycles(succ)
    holding = []
    for cycle in cycles:
        assert cycle[0] == cycle[-1]  # closed
        assert all(b in succ[a] for a, b in itertools.pairwise(cycle))  # along real edges
        holding += [c for c in cyclic if set(cycle) <= c]
    assert sorted(holding, key=sorted) == sorted(cyclic, key=sorted)  # one per component


def test_room_layers_put_every_import_below_or_inside_its_group(edges: list[Any]) -> None:
    table = check_imports.rules_markdown(SRC, edges=edges)
    edges = check_imports.select(edges, check_imports.RUNTIME)
    layers = check_imports.room_layers(edges)
    groups = {r: frozenset(g) for g in check_imports.room_cycles(edges) for r in g}
    for e in edges:
        a, b = check_imports.room(e.source), check_imports.room(e.target)
        if a == b:
            continue
        if b in groups.get(a, frozenset()):
            assert layers[a] == layers[b]
        else:
            assert layers[b] < layers[a], (e, layers[a], layers[b])
    assert table.startswith("| layer | room | imports from |")
    assert all(f"`{r}`" in table for r in layers)


# -------------------------------------------------------------------- API page coverage


def _public_modules() -> set[str]:
    names = check_imports.module_files(SRC)
    return {n for n in names if not any(part.startswith("_") for part in n.split("."))}


def _documented() -> dict[str, list[Path]]:
    found: dict[str, list[Path]] = {}
    for page in DOCS.rglob("*.md"):
        for match in DIRECTIVE.finditer(page.read_text(encoding="utf-8")):
            found.setdefault(match["path"], []).append(page)
    return found


def test_every_public_module_has_an_api_block() -> None:
    missing = sorted(_public_modules() - set(_documented()))
    assert missing == [], f"modules without a '::: name' block in docs/: {missing}"


def test_every_api_block_names_an_existing_module_once() -> None:
    modules = set(check_imports.module_files(SRC))
    documented = _documented()
    assert sorted(set(documented) - modules) == []
    twice = {k: v for k, v in documented.items() if len(v) > 1}
    assert twice == {}, f"modules rendered on several pages (duplicate anchors): {twice}"


def test_api_pages_hook_lists_own_members_of_reexporting_modules(
    tmp_path: Path, api_pages: Any
) -> None:
    write_package(
        tmp_path,
        {
            "encircle/__init__.py": "from encircle.sub import Thing\n__all__ = ['Thing']\n",
            "encircle/sub.py": (
                "__all__ = ['Thing', 'helper', 'LIMIT']\n"
                "class Thing:\n    '''A thing.'''\n"
                "def helper():\n    '''Help.'''\n"
                "LIMIT = 3\n"
                "def _private():\n    pass\n"
            ),
            "encircle/pkg/__init__.py": (
                "from encircle.sub import helper\n__all__ = ['helper', 'REGISTRY', 'make']\n"
                "REGISTRY = {}\n"
                "def make():\n    '''Make.'''\n"
            ),
        },
    )
    api_pages._package.cache_clear()
    try:
        search = str(tmp_path)
        assert api_pages.own_members("encircle.sub", search) is None  # no re-export
        assert api_pages.own_members("encircle", search) == []
        assert api_pages.own_members("encircle.pkg", search) == ["REGISTRY", "make"]
        page = "# T\n\n::: encircle.pkg\n\n::: encircle\n\n"
        page += "::: encircle.sub\n    options:\n      a: 1\n"
        out = api_pages.expand(page, search)
        assert '::: encircle.pkg\n    options:\n      members: ["REGISTRY", "make"]\n' in out
        assert "::: encircle\n    options:\n      members: false\n" in out
        assert out.endswith("::: encircle.sub\n    options:\n      a: 1\n")  # left alone
    finally:
        api_pages._package.cache_clear()


def test_the_site_loads_nothing_from_the_network() -> None:
    config = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    assert "highlightjs: false" in config  # the theme's highlight.js comes from a CDN
    scripts = re.search(r"^extra_javascript:\n((?:  - .*\n)+)", config, re.MULTILINE)
    styles = re.search(r"^extra_css:\n((?:  - .*\n)+)", config, re.MULTILINE)
    assert scripts is not None and styles is not None
    assets = re.findall(r"  - (\S+)", scripts.group(1) + styles.group(1))
    assert assets and all((DOCS / a).is_file() for a in assets), assets
    for page in DOCS.glob("*.md"):
        text = page.read_text(encoding="utf-8")
        assert not re.search(r"<(script|link)[^>]+(src|href)=\"https?:", text), page


# ------------------------------------------------------------------ the docstring rewrite


@pytest.mark.parametrize(
    ("role", "body", "title", "target"),
    [
        ("func", "encircle.simulate", "encircle.simulate()", "encircle.simulate"),
        ("func", "~encircle.geometry.geom_tol", "geom_tol()", "encircle.geometry.geom_tol"),
        ("class", "~a.b.C", "C", "a.b.C"),
        (
            "meth",
            "Scenario.paper() <encircle.scenario.Scenario.paper>",
            "Scenario.paper()",
            "encircle.scenario.Scenario.paper",
        ),
        ("mod", ".sets", "sets", ".sets"),
        ("data", "METHODS", "METHODS", "METHODS"),
        ("attr", "Plan.\n    fingerprint", "Plan. fingerprint", "Plan. fingerprint"),
    ],
)
def test_role_titles_follow_sphinx(
    roles: Any, role: str, body: str, title: str, target: str
) -> None:
    got_title, got_target, _ = roles._role_title(role, body)
    assert (got_title, got_target) == (title, target)


def test_roles_become_optional_autorefs_or_code(roles: Any) -> None:
    calls: list[tuple[str, str]] = []

    def resolve(role: str, target: str) -> str | None:
        calls.append((role, target))
        return "pkg.mod.f" if target == "pkg.mod.f" else None

    text = (
        "See :func:`~pkg.mod.f` and :class:`numpy.ndarray`, not ``:func:`f` `` nor\n"
        ":func:`!f`; :math:`x^2`, `docs <https://example.org/d>`_ and :unknown:`a b`."
    )
    want = (
        'See <autoref identifier="pkg.mod.f" optional><code>f()</code></autoref> and '
        "`numpy.ndarray`, not ``:func:`f` `` nor\n"
        "`f()`; $x^2$, [docs](https://example.org/d) and `a b`."
    )
    assert roles.convert_inline(text, resolve) == want
    # neither the role inside the code span nor the "!" role asked to be resolved
    assert calls == [("func", "pkg.mod.f"), ("class", "numpy.ndarray")]


def test_an_identifier_and_a_title_are_escaped(roles: Any) -> None:
    out = roles.convert_inline(":class:`a<b> <x>`", lambda role, target: 'x"y')
    assert out == '<autoref identifier="x&quot;y" optional><code>a&lt;b&gt;</code></autoref>'


def _rst_simple_table(header: list[str], rows: list[list[str]]) -> str:
    """A reST simple table of ``rows``, the last column of each row wrapped on two lines."""
    widths = [max(len(c) for c in col) + 2 for col in zip(header, *rows, strict=True)]
    border = "  ".join("=" * w for w in widths)
    lines = [border, "  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)), border]
    for row in rows:
        first, _, rest = row[-1].partition(" ")
        cells = [*row[:-1], first]
        lines.append("  ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True)))
        if rest:  # a continuation line: the first column is blank
            lines.append(" " * (sum(widths[:-1]) + 2 * (len(widths) - 1)) + rest)
    lines.append(border)
    return "\n".join(lines)


def _pipe_cells(markdown: str) -> list[list[str]]:
    rows = [line.strip() for line in markdown.splitlines() if line.strip().startswith("|")]
    return [[c.strip() for c in row.strip("|").split(" | ")] for row in rows]


@pytest.mark.parametrize("seed", range(5))
def test_simple_tables_become_pipe_tables_with_the_same_cells(roles: Any, seed: int) -> None:
    rng = np.random.default_rng(seed)
    words = ["sets", "qp", "``X_bar``", "margin", "eq. (TMPCOp)", ":class:`Tube`", "a b"]
    ncols = int(rng.integers(2, 5))
    header = [f"col{k}" for k in range(ncols)]
    rows = [
        [str(rng.choice(words)).replace(" ", "_") for _ in range(ncols - 1)]
        + [" ".join(str(w) for w in rng.choice(words, size=3))]
        for _ in range(int(rng.integers(1, 5)))
    ]
    out = roles.convert_blocks(f"Intro.\n\n{_rst_simple_table(header, rows)}\n\nAfter.")
    parsed = _pipe_cells(out)
    assert parsed[0] == header
    assert parsed[1] == ["---"] * ncols
    assert parsed[2:] == rows
    assert out.startswith("Intro.") and out.rstrip().endswith("After.")


def test_literal_blocks_math_and_fences(roles: Any) -> None:
    text = (
        "Quick start::\n\n    import encircle\n    ep = 1\n\nThen\n\n"
        ".. math::\n\n    V = \\{x\\}\n\nUsage ::\n\n    encircle run\n\n"
        "```python\n:func:`kept`\n```\n"
    )
    out = roles.convert_docstring(text, lambda role, target: None)
    assert "Quick start:\n\n```python\nimport encircle\nep = 1\n```" in out
    assert "\n$$\nV = \\{x\\}\n$$\n" in out
    assert "Usage\n\n```bash\nencircle run\n```" in out
    assert "```python\n:func:`kept`\n```" in out  # fenced code is never rewritten


def test_item_headers_of_numpydoc_sections_get_code_not_links(roles: Any) -> None:
    text = (
        "Summary with :func:`f`.\n\nParameters\n----------\n"
        "x : :class:`Thing`\n    The :class:`Thing` to use.\n\n"
        "Notes\n-----\n:func:`f` is prose here.\n"
    )
    out = roles.convert_docstring(text, lambda role, target: f"pkg.{target}")
    link = '<autoref identifier="pkg.{0}" optional><code>{1}</code></autoref>'
    assert out.splitlines() == [
        f"Summary with {link.format('f', 'f()')}.",
        "",
        "Parameters",
        "----------",
        "x : `Thing`",  # a header line: Griffe reads it as name and annotation
        f"    The {link.format('Thing', 'Thing')} to use.",
        "",
        "Notes",
        "-----",
        f"{link.format('f', 'f()')} is prose here.",
    ]


def test_attribute_comments_become_docstrings(roles: Any) -> None:
    lines = [
        "#: First line",
        "#: second line.",
        "LIMIT = 3",
        "",
        "#: not mine",
        "x = 1",
        "OTHER = 2  #: trailing doc",
        "PLAIN = 4  # an ordinary comment",
    ]
    assert roles.comment_docstring(lines, 3) == "First line\nsecond line."
    assert roles.comment_docstring(lines, 7) == "trailing doc"
    assert roles.comment_docstring(lines, 8) is None
    assert roles.comment_docstring(lines, 99) is None


def test_targets_resolve_in_scope_then_up_then_by_suffix(
    tmp_path: Path, griffe: Any, roles: Any
) -> None:
    doc = "    '''{}.'''\n"
    write_package(
        tmp_path,
        {
            "encircle/__init__.py": (
                "from encircle.core import Engine, run\n"
                "from encircle.runner import runner\n"
                "__all__ = ['Engine', 'run', 'runner']\n"
            ),
            "encircle/core.py": (
                "import numpy\nLIMIT = 1\nclass Engine:\n"
                + doc.format("An engine")
                + "    def start(self):\n    "
                + doc.format("Start")
                + "    def stop(self):\n    "
                + doc.format("Stop")
                + "def run():\n"
                + doc.format("Run")
            ),
            "encircle/runner.py": "def runner():\n" + doc.format("Named like its module"),
            "encircle/other/__init__.py": "",
            "encircle/other/core.py": "def run():\n" + doc.format("Another run"),
            "encircle/other/tools.py": "def tool():\n" + doc.format("A tool"),
            "encircle/a/__init__.py": "",
            "encircle/a/x.py": "def helper():\n" + doc.format("In a"),
            "encircle/a/q.py": "def r():\n" + doc.format("Also in a"),
            "encircle/b/__init__.py": "",
            "encircle/b/x.py": "def helper():\n" + doc.format("In b"),
            "encircle/c.py": "def z():\n" + doc.format("Elsewhere"),
        },
    )
    pkg = griffe.load("encircle", search_paths=[str(tmp_path)], resolve_aliases=False)
    resolver = roles.Resolver(pkg)
    start, tool = pkg["core.Engine.start"], pkg["other.tools.tool"]
    # the scope chain: a sibling method, a module-level name, a relative module, and up
    assert resolver.resolve("meth", "stop", start) == "encircle.core.Engine.stop"
    assert resolver.resolve("data", "LIMIT", start) == "encircle.core.LIMIT"
    assert resolver.resolve("mod", ".core", tool) == "encircle.other.core"
    assert resolver.resolve("func", "core.run", tool) == "encircle.other.core.run"
    assert resolver.resolve("func", "core.run", start) == "encircle.core.run"
    # an alias is followed to where the object is defined
    assert resolver.resolve("class", "encircle.Engine", tool) == "encircle.core.Engine"
    assert resolver.resolve("func", "run", tool) == "encircle.core.run"  # via encircle.run
    # a module shadowed by the function it re-exports, asked for as a function or module
    assert resolver.resolve("func", "encircle.runner", tool) == "encircle.runner.runner"
    assert resolver.resolve("mod", "encircle.runner", tool) == "encircle.runner"
    # a full path through a lazy re-export: the one object of that name in the package
    assert resolver.resolve("func", "encircle.other.tool", start) == "encircle.other.tools.tool"
    # by suffix: the only match, the nearest of several, or nothing on a tie
    assert resolver.resolve("func", "tools.tool", start) == "encircle.other.tools.tool"
    assert resolver.resolve("func", "helper", pkg["a.q.r"]) == "encircle.a.x.helper"
    assert resolver.resolve("func", "helper", pkg["c.z"]) is None
    # external names and non-names resolve to nothing
    assert resolver.resolve("mod", "numpy", start) is None
    assert resolver.resolve("class", "numpy.random.Generator", start) is None
    assert resolver.resolve("func", "not a name", start) is None


def test_the_extension_rewrites_loaded_docstrings(tmp_path: Path, griffe: Any, roles: Any) -> None:
    write_package(
        tmp_path,
        {
            "encircle/__init__.py": '"""Root; see :func:`~encircle.mod.f`."""\n',
            "encircle/mod.py": (
                '"""Module with :class:`numpy.ndarray`."""\n'
                "#: The limit of :func:`f`.\n"
                "LIMIT = 3\n"
                "def f():\n    '''Uses :data:`LIMIT`.'''\n"
            ),
        },
    )
    pkg = griffe.load(
        "encircle",
        search_paths=[str(tmp_path)],
        extensions=griffe.load_extensions(roles.SphinxRoles()),
        docstring_parser="numpy",
    )
    assert pkg.docstring.value == (
        'Root; see <autoref identifier="encircle.mod.f" optional><code>f()</code></autoref>.'
    )
    assert pkg["mod"].docstring.value == "Module with `numpy.ndarray`."
    assert pkg["mod.f"].docstring.value == (
        'Uses <autoref identifier="encircle.mod.LIMIT" optional><code>LIMIT</code></autoref>.'
    )
    limit_doc = pkg["mod.LIMIT"].docstring
    assert limit_doc is not None
    assert limit_doc.value == (
        'The limit of <autoref identifier="encircle.mod.f" optional><code>f()</code></autoref>.'
    )


def test_the_dot_source_and_its_svg_agree() -> None:
    dot_text = (DOCS / "architecture.dot").read_text(encoding="utf-8")
    svg = (DOCS / "figures" / "architecture.svg").read_text(encoding="utf-8")
    labels = re.findall(r'^\s*\w+\s+\[label="([^"\\]+)', dot_text, re.MULTILINE)
    assert len(labels) > 20
    for label in labels:  # the first line of every node's label is in the picture
        assert f">{label}<" in svg, label
    dot = shutil.which("dot")
    if dot is None:
        return  # graphviz is not needed to build the site: the SVG is committed
    version = subprocess.run([dot, "-V"], capture_output=True, text=True, check=True).stderr
    made_by = re.search(r"Generated by graphviz version (\S+)", svg)
    if made_by is None or made_by.group(1) not in version:
        return  # another Graphviz lays out differently: nothing to compare
    fresh = subprocess.run(
        [dot, "-Tsvg", str(DOCS / "architecture.dot")],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    ).stdout
    assert fresh == svg, "docs/figures/architecture.svg is stale: re-render it with dot"


# ---------------------------------------------------------------------------------- slow


@pytest.mark.slow
def test_the_site_builds_strictly(tmp_path: Path) -> None:
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings_handlers.python")
    pytest.importorskip("pymdownx")
    site = tmp_path / "site"
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert result.returncode == 0, result.stderr[-4000:]
    html = "\n".join(p.read_text(encoding="utf-8") for p in site.rglob("*.html"))
    # no Sphinx role is left as text, formulas are marked up, cross-references are links
    assert not re.search(r":(func|class|meth|mod|attr|data|exc):`", html)
    assert html.count('class="arithmatex"') > 20
    assert len(re.findall(r'<a class="autorefs autorefs-internal"[^>]*><code>', html)) > 300
    assert (site / "figures" / "architecture.svg").is_file()
    assert (site / "js" / "katex" / "katex.min.js").is_file()
