"""``encircle list``: registered strategies, evaders, built-in scenarios and experiment plans."""

from __future__ import annotations

import argparse
from typing import Any, TextIO

from encircle.cli.output import describe_scenario
from encircle.scenario import builtin_scenarios


def register(sub: Any) -> None:
    """Add the ``list`` subcommand."""
    lst = sub.add_parser(
        "list",
        help="list the registered strategies, evaders, built-in scenarios and plans",
        description="List the registered strategies, evaders, built-in scenarios and plans.",
    )
    lst.set_defaults(handler=_cmd_list)


def _cmd_list(args: argparse.Namespace, out: TextIO) -> int:
    from encircle.evaders import EVADERS
    from encircle.experiments.plan import builtin_plans, load_plan
    from encircle.strategies import STRATEGIES

    scenarios = builtin_scenarios()
    plans = builtin_plans()
    width = max(len(n) for n in [*STRATEGIES.names(), *EVADERS.names(), *scenarios, *plans]) + 2
    print("strategies:", file=out)
    for name in STRATEGIES.names():
        print(f"  {name:<{width}}{STRATEGIES.summary(name)}", file=out)
    print("evaders:", file=out)
    for name in EVADERS.names():
        print(f"  {name:<{width}}{EVADERS.summary(name)}", file=out)
    print("scenarios:", file=out)
    for name, sc in scenarios.items():
        print(f"  {name:<{width}}{describe_scenario(sc)}", file=out)
    print("plans:", file=out)
    for name in plans:
        plan = load_plan(name)
        print(f"  {name:<{width}}{plan.size:,} episodes: {plan.description}", file=out)
    return 0
