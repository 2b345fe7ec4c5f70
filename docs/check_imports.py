"""Check that the modules of ``encircle`` import each other without a cycle.

Run from the root of the repository::

    python docs/check_imports.py            # exit 0: no cycle; 1: a cycle (printed)
    python docs/check_imports.py --rooms    # also print the room-to-room import table

The check reads the source with :mod:`ast` (nothing is imported, so it runs without the
optional dependencies) and builds a directed graph whose nodes are the modules under
``src/encircle`` and whose edges are the *explicit* import statements between them:

* every ``import encircle.x`` and ``from encircle.x import y`` (``y`` counts as the module
  ``encircle.x.y`` when that module exists), and their relative forms (``from . import y``,
  ``from .sets import z``);
* anywhere in a module: at module level, inside functions (deferred imports), and under
  ``if TYPE_CHECKING:``; each edge is labelled with its kind;
* not the implicit import of a parent package: importing ``encircle.tube.qp`` runs
  ``encircle/__init__.py`` and ``encircle/tube/__init__.py`` first, but no statement of
  ``qp`` asks for them, so such a parent is not an edge (were it one, every package whose
  ``__init__`` re-exports its submodules would be a "cycle").

A cycle is a strongly connected component of more than one module, or a module that
imports itself; each one found is printed with one closed path through it. The check
counts every import that runs: at module level and deferred (a deferred cycle is a
layering error waiting for the call that closes it). Type-only imports never run and are
the standard way to name a type of a module that imports you, so they are left out
(``--type-checking`` counts them too); ``--module-level`` keeps only the imports that run
at import time.
"""

from __future__ import annotations

import argparse
import ast
import sys
from collections import defaultdict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

#: The package whose modules are checked.
PACKAGE = "encircle"
#: Where the package's source lives, relative to the repository root.
SOURCE = Path("src")

#: Edge kinds, from the strongest (runs when the module is imported) to the weakest.
MODULE_LEVEL = "module"
DEFERRED = "deferred"
TYPE_ONLY = "type-checking"
#: The kinds the cycle check counts by default: every import that runs.
RUNTIME = (MODULE_LEVEL, DEFERRED)


@dataclass(frozen=True)
class Edge:
    """One import statement from module ``source`` of module ``target``.

    Attributes
    ----------
    source, target : str
        Dotted module names inside the package.
    kind : str
        :data:`MODULE_LEVEL`, :data:`DEFERRED` (inside a function or class body) or
        :data:`TYPE_ONLY` (under ``if TYPE_CHECKING:``).
    line : int
        Line of the statement in ``source``.
    """

    source: str
    target: str
    kind: str
    line: int


def module_files(root: Path, package: str = PACKAGE) -> dict[str, Path]:
    """Every module of ``package`` under ``root`` (the ``src`` folder), by dotted name.

    ``pkg/__init__.py`` is the module ``pkg``; ``pkg/mod.py`` is ``pkg.mod``.
    """
    base = root / package
    if not base.is_dir():
        raise FileNotFoundError(f"no package folder {str(base)!r}")
    found: dict[str, Path] = {}
    for path in sorted(base.rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


def _is_type_checking(test: ast.expr) -> bool:
    if isinstance(test, ast.Name):
        return test.id == "TYPE_CHECKING"
    return isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"


#: The fields of a compound statement that hold statements (imports are statements only).
_BODIES = ("body", "orelse", "finalbody", "handlers", "cases")


def _import_nodes(tree: ast.Module) -> Iterator[tuple[ast.Import | ast.ImportFrom, str]]:
    """Every import statement of ``tree`` with its kind (module level, deferred, type-only).

    Only statement lists are walked (an import is a statement), not expressions.
    """
    stack: list[tuple[ast.AST, str]] = [(node, MODULE_LEVEL) for node in tree.body]
    while stack:
        node, kind = stack.pop()
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node, kind
            continue
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            stack += [(child, TYPE_ONLY) for child in node.body]
            stack += [(child, kind) for child in node.orelse]
            continue
        inner = kind
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            inner = DEFERRED if kind == MODULE_LEVEL else kind
        for name in _BODIES:
            for child in getattr(node, name, ()):
                stack.append((child, inner))


def _resolve_from(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The absolute module named by ``from <...> import``, relative forms included."""
    if not node.level:
        return node.module or ""
    parts = module.split(".")
    if not is_package:
        parts = parts[:-1]
    if node.level > 1:
        parts = parts[: len(parts) - (node.level - 1)]
    if node.module:
        parts.append(node.module)
    return ".".join(parts)


def import_edges(root: Path, package: str = PACKAGE) -> list[Edge]:
    """All explicit import statements between the modules of ``package`` (see the module doc)."""
    modules = module_files(root, package)
    edges: list[Edge] = []
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        is_package = path.name == "__init__.py"
        for node, kind in _import_nodes(tree):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            else:
                base = _resolve_from(name, is_package, node)
                for alias in node.names:
                    sub = f"{base}.{alias.name}"
                    targets.append(sub if sub in modules else base)
            for target in targets:
                # ``import encircle.a.b`` where only ``encircle.a`` is a module file:
                # the longest prefix that is one of ours
                while target and target not in modules:
                    target = target.rpartition(".")[0]
                if target and (target == package or target.startswith(package + ".")):
                    edges.append(Edge(name, target, kind, node.lineno))
    return sorted(set(edges), key=lambda e: (e.source, e.target, e.line))


def strongly_connected(nodes: Iterable[str], succ: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of the graph ``succ`` (iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[list[str]] = []
    counter = 0
    for start in sorted(nodes):
        if start in index:
            continue
        work: list[tuple[str, Iterator[str]]] = [(start, iter(sorted(succ.get(start, ()))))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            advanced = False
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(succ.get(child, ())))))
                    advanced = True
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            if advanced:
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                component: list[str] = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                components.append(sorted(component))
    return components


def _closed_path(component: list[str], succ: dict[str, set[str]]) -> list[str]:
    """One cycle through the first module of ``component`` (breadth-first, inside it)."""
    inside = set(component)
    start = component[0]
    previous: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt: list[str] = []
        for node in frontier:
            for child in sorted(succ.get(node, ())):
                if child not in inside:
                    continue
                if child == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(previous[path[-1]])
                    return [*reversed(path), start]
                if child not in previous:
                    previous[child] = node
                    nxt.append(child)
        frontier = nxt
    return component  # pragma: no cover - a component always holds a cycle


def graph_cycles(succ: dict[str, set[str]]) -> list[list[str]]:
    """Cycles of a directed graph given by its successor sets, each as a closed path.

    Returns
    -------
    list of list of str
        For each strongly connected component of more than one node (or a node with an
        edge to itself), one path ``[m0, m1, ..., m0]`` along the edges.
    """
    nodes = set(succ) | {t for targets in succ.values() for t in targets}
    cycles = []
    for component in strongly_connected(nodes, succ):
        if len(component) > 1 or component[0] in succ.get(component[0], set()):
            cycles.append(_closed_path(component, succ))
    return cycles


def select(edges: Iterable[Edge], kinds: Iterable[str] | None = None) -> list[Edge]:
    """The edges of the given kinds (all of them for ``None``)."""
    wanted = None if kinds is None else set(kinds)
    return [e for e in edges if wanted is None or e.kind in wanted]


def find_cycles(edges: Iterable[Edge], kinds: Iterable[str] | None = RUNTIME) -> list[list[str]]:
    """Import cycles between modules among ``edges`` of the given kinds, as closed paths.

    ``kinds`` defaults to the imports that run (:data:`RUNTIME`); ``None`` counts all.
    """
    succ: dict[str, set[str]] = defaultdict(set)
    for e in select(edges, kinds):
        succ[e.source].add(e.target)
    return graph_cycles(succ)


def room(module: str, package: str = PACKAGE) -> str:
    """The room of a module: its first part below the package (``encircle.tube.qp`` -> ``tube``)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else package


def room_table(edges: Iterable[Edge], package: str = PACKAGE) -> dict[str, set[str]]:
    """Which rooms each room imports from (imports inside a room are left out)."""
    table: dict[str, set[str]] = defaultdict(set)
    for e in edges:
        a, b = room(e.source, package), room(e.target, package)
        if a != b:
            table[a].add(b)
    return dict(table)


def room_cycles(edges: Iterable[Edge], package: str = PACKAGE) -> list[list[str]]:
    """Groups of rooms that import each other (through any number of rooms), sorted.

    Each group is a strongly connected component of the room graph; a group of rooms is
    not a module cycle (the modules of these rooms may still import one way only).
    """
    table = room_table(edges, package)
    nodes = set(table) | {t for targets in table.values() for t in targets}
    return [c for c in strongly_connected(nodes, table) if len(c) > 1]


def room_layers(edges: Iterable[Edge], package: str = PACKAGE) -> dict[str, int]:
    """The layer of every room in the room graph of ``edges``.

    Rooms that reach each other (a group of :func:`room_cycles`) share one layer; a room
    (or group) that imports no other room is at layer 0, any other one layer above the
    highest room it imports. The import-direction rule then reads: *a room imports only
    from lower layers, and from the rooms of its own group*.
    """
    edges = list(edges)
    table = room_table(edges, package)
    rooms = set(table) | {t for targets in table.values() for t in targets}
    rooms |= {room(e.source, package) for e in edges}
    group_of: dict[str, int] = {}
    groups = strongly_connected(rooms, table)
    for k, group in enumerate(groups):
        for r in group:
            group_of[r] = k
    layer_of_group: dict[int, int] = {}

    def layer(k: int) -> int:
        if k not in layer_of_group:
            below = {group_of[t] for r in groups[k] for t in table.get(r, ()) if group_of[t] != k}
            layer_of_group[k] = 1 + max((layer(j) for j in below), default=-1)
        return layer_of_group[k]

    return {r: layer(group_of[r]) for r in sorted(rooms)}


def rules_markdown(root: Path, package: str = PACKAGE, edges: Iterable[Edge] | None = None) -> str:
    """The import-direction rules of the package as Markdown, computed from its source.

    A table of the rooms by layer with what each imports (plain: at import time; in
    italics: only inside functions), the imports that tie the rooms of a group together,
    and the result of the module cycle check. Type-only imports are left out (they never
    run). ``edges`` saves reading ``root`` again when they are at hand.
    """
    edges = select(import_edges(root, package) if edges is None else edges, RUNTIME)
    layers = room_layers(edges, package)
    table = room_table(edges, package)
    eager = room_table(select(edges, [MODULE_LEVEL]), package)
    groups = room_cycles(edges, package)
    in_group = {r: g for g in groups for r in g}
    out = ["| layer | room | imports from |", "| --- | --- | --- |"]
    for r in sorted(layers, key=lambda r: (layers[r], r)):
        names = [
            f"`{t}`" if t in eager.get(r, set()) else f"*`{t}`*" for t in sorted(table.get(r, ()))
        ]
        label = f"`{r}`" + (" (group)" if r in in_group else "")
        out.append(f"| {layers[r]} | {label} | {', '.join(names) or '—'} |")
    for group in groups:
        members = set(group)
        ties = [
            e
            for e in edges
            if room(e.source, package) in members
            and room(e.target, package) in members
            and room(e.source, package) != room(e.target, package)
        ]
        out += [
            "",
            "The rooms "
            + ", ".join(f"`{g}`" for g in group)
            + " reach each other (one group), through these imports only:",
            "",
        ]
        out += [f"* `{e.source}` → `{e.target}` ({e.kind}, line {e.line})" for e in ties]
    cycles = find_cycles(edges)
    n_modules = len(module_files(root, package))
    out.append("")
    if cycles:
        out.append("**Module import cycles:** " + "; ".join(" → ".join(c) for c in cycles))
    else:
        out.append(
            f"Module cycle check over the {len(edges)} import statements that run between "
            f"the {n_modules} modules (at module level and inside functions): **no cycle**."
        )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    """Print the cycles found (exit status 1) or a one-line all-clear (exit status 0)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=Path(__file__).resolve().parent.parent)
    parser.add_argument("--package", default=PACKAGE, help=f"package under src/ ({PACKAGE})")
    parser.add_argument(
        "--module-level", action="store_true", help="only the imports run at import time"
    )
    parser.add_argument("--type-checking", action="store_true", help="count type-only imports too")
    parser.add_argument("--rooms", action="store_true", help="print the room import table")
    parser.add_argument(
        "--markdown", action="store_true", help="print the rules as docs/architecture.md shows them"
    )
    args = parser.parse_args(argv)
    if args.markdown:
        print(rules_markdown(args.root / SOURCE, args.package))
    kinds: tuple[str, ...] | None = RUNTIME
    if args.module_level:
        kinds = (MODULE_LEVEL,)
    elif args.type_checking:
        kinds = None
    edges = select(import_edges(args.root / SOURCE, args.package), kinds)
    cycles = find_cycles(edges, None)
    n_modules = len(module_files(args.root / SOURCE, args.package))
    if args.rooms:
        for a, targets in sorted(room_table(edges, args.package).items()):
            print(f"{a:>13} imports {', '.join(sorted(targets))}")
        for group in room_cycles(edges, args.package):
            print("rooms that import each other: " + ", ".join(group))
    if cycles:
        for cycle in cycles:
            print("import cycle: " + " -> ".join(cycle))
        return 1
    scope = "module-level " if args.module_level else ""
    print(f"no {scope}import cycle among {n_modules} modules ({len(edges)} import edges)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
