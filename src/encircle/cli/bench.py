"""``encircle bench``: run the benchmark suite of a source checkout.

The suite is not part of the installed package: it lives in ``benchmarks/`` at the root of
the repository (``python -m benchmarks`` there). This command finds that folder next to the
package's source (an editable install of a clone) or in the current directory, loads
``benchmarks/suite.py`` from it and runs it; anywhere else it says, in one line, where the
suite is.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Any, TextIO

from encircle.errors import UsageError

__all__ = ["register", "find_suite"]

#: The groups of the suite (``--only``), as ``benchmarks/suite.py`` defines them.
GROUPS = ("tube-qp", "team-step", "episode", "batch", "egp", "horizon", "memory")


def find_suite() -> Path | None:
    """``benchmarks/suite.py`` of the source tree this package comes from, or of the cwd."""
    here = Path(__file__).resolve()
    for root in (here.parents[3], Path.cwd()):
        candidate = root / "benchmarks" / "suite.py"
        if candidate.is_file():
            return candidate
    return None


def _load_suite() -> ModuleType:
    path = find_suite()
    if path is None:
        raise UsageError(
            "the benchmark suite ships with the source tree, not the installed package: "
            "run `encircle bench` or `python -m benchmarks` from a clone of the repository"
        )
    loaded = sys.modules.get("benchmarks.suite")
    if loaded is not None:
        return loaded
    spec = importlib.util.spec_from_file_location("benchmarks.suite", path)
    if spec is None or spec.loader is None:  # pragma: no cover - a file that exists loads
        raise UsageError(f"cannot load the benchmark suite from {str(path)!r}")
    module = importlib.util.module_from_spec(spec)
    sys.modules["benchmarks.suite"] = module
    spec.loader.exec_module(module)
    return module


def register(sub: Any) -> None:
    """Add the ``bench`` subcommand."""
    p = sub.add_parser(
        "bench",
        help="run the benchmark suite of a source checkout and print its table",
        description=(
            "Run the benchmark suite (benchmarks/ of a clone): tube QP paths side by side "
            "(encircle, cvxpy, the bare solver call), team steps, a whole episode, the "
            "batched path, EGP at scale, horizon scaling and sweep memory. Prints one "
            "table; --json saves it."
        ),
    )
    p.add_argument("--quick", action="store_true", help="fewer repetitions (about a minute)")
    p.add_argument("--json", metavar="PATH", default=None, help="also write the results as JSON")
    p.add_argument(
        "--only",
        metavar="GROUP",
        action="append",
        choices=GROUPS,
        default=None,
        help=f"run only this group (repeatable): {', '.join(GROUPS)}",
    )
    p.add_argument("--no-cvxpy", action="store_true", help="skip the cvxpy row")
    p.set_defaults(handler=_cmd_bench)


def _cmd_bench(args: argparse.Namespace, out: TextIO) -> int:
    status: int = _load_suite().run_command(args, out)
    return status
