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
    from encircle.evaders import EVADERS, TEAM_EVADERS
    from encircle.experiments.plan import builtin_plans, load_plan
    from encircle.strategies import STRATEGIES

    scenarios = builtin_scenarios()
    plans = builtin_plans()
    names = [*STRATEGIES.names(), *EVADERS.names(), *TEAM_EVADERS.names(), *scenarios, *plans]
    width = max(len(n) for n in names) + 2
    print("strategies:", file=out)
    for name in STRATEGIES.names():
        print(f"  {name:<{width}}{STRATEGIES.summary(name)}", file=out)
    print("evaders:", file=out)
    for name in EVADERS.names():
        print(f"  {name:<{width}}{EVADERS.summary(name)}", file=out)
    print("team evaders (scenarios with several evaders):", file=out)
    for name in TEAM_EVADERS.names():
        print(f"  {name:<{width}}{TEAM_EVADERS.summary(name)}", file=out)
    print("scenarios:", file=out)
    for name, sc in scenarios.items():
        print(f"  {name:<{width}}{describe_scenario(sc)}", file=out)
    print("plans:", file=out)
    for name in plans:
        plan = load_plan(name)
        print(f"  {name:<{width}}{plan.size:,} episodes: {plan.description}", file=out)
    return 0
