"""``encircle list``: registered strategies, evaders and built-in scenarios."""

from __future__ import annotations

import argparse
from typing import Any, TextIO

from encircle.cli.output import describe_scenario
from encircle.scenario import builtin_scenarios


def register(sub: Any) -> None:
    """Add the ``list`` subcommand."""
    lst = sub.add_parser(
        "list",
        help="list the registered strategies, evaders and built-in scenarios",
        description="List the registered strategies, evaders and built-in scenarios.",
    )
    lst.set_defaults(handler=_cmd_list)


def _cmd_list(args: argparse.Namespace, out: TextIO) -> int:
    from encircle.evaders import EVADERS
    from encircle.strategies import STRATEGIES

    scenarios = builtin_scenarios()
    width = max(len(n) for n in [*STRATEGIES.names(), *EVADERS.names(), *scenarios]) + 2
    print("strategies:", file=out)
    for name in STRATEGIES.names():
        print(f"  {name:<{width}}{STRATEGIES.summary(name)}", file=out)
    print("evaders:", file=out)
    for name in EVADERS.names():
        print(f"  {name:<{width}}{EVADERS.summary(name)}", file=out)
    print("scenarios:", file=out)
    for name, sc in scenarios.items():
        print(f"  {name:<{width}}{describe_scenario(sc)}", file=out)
    return 0
