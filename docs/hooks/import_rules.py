"""MkDocs hook: the import-direction rules of ``docs/architecture.md``, computed at build time.

The marker ``<!-- encircle-import-rules -->`` is replaced by the layer table and the result
of the cycle check of ``docs/check_imports.py`` over ``src/encircle``, so the page states the
rules as they are in the code (a cycle, if any, is shown there in bold and logged; the test
suite is what fails on it: ``tests/test_docs.py``).
"""

from __future__ import annotations

import importlib.util
import logging
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

MARKER = "<!-- encircle-import-rules -->"
log = logging.getLogger("mkdocs.hooks.import_rules")


def _checker(docs_dir: Path) -> ModuleType:
    path = docs_dir / "check_imports.py"
    spec = importlib.util.spec_from_file_location("encircle_docs_check_imports", path)
    if spec is None or spec.loader is None:  # pragma: no cover - the file is in the repo
        raise FileNotFoundError(f"cannot load {str(path)!r}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """MkDocs event: expand the marker (and log an import cycle)."""
    if MARKER not in markdown:
        return markdown
    docs_dir = Path(config["docs_dir"])
    checker = _checker(docs_dir)
    source = docs_dir.parent / checker.SOURCE
    cycles = checker.find_cycles(checker.import_edges(source))
    for cycle in cycles:
        log.info("import cycle: %s", " -> ".join(cycle))
    rules: str = checker.rules_markdown(source)
    return markdown.replace(MARKER, rules)
