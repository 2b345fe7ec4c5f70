"""``encircle egp``: Algorithm 1 on a scenario's initial state, printed and plotted."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, TextIO

from encircle.cli.output import SCENARIO_HELP, print_partition, print_scenario, safe_name
from encircle.errors import ScenarioError, ValidationError
from encircle.scenario import load_scenario


def register(sub: Any) -> None:
    """Add the ``egp`` subcommand."""
    egp = sub.add_parser(
        "egp",
        help="find an encirclement guaranteed partition (Algorithm 1) for a scenario",
        description=(
            "Find an encirclement guaranteed partition (Algorithm 1) of the scenario's "
            "initial state and plot it. Finding that none exists is an answer (exit 0)."
        ),
    )
    egp.add_argument("--scenario", default="paper", metavar="NAME_OR_TOML", help=SCENARIO_HELP)
    egp.add_argument(
        "--sectors", type=int, default=4, metavar="M", help="number of sectors, >= 4 (4)"
    )
    egp.add_argument("--out", default="out", metavar="DIR", help="output directory (out/)")
    egp.add_argument("--no-plot", action="store_true", help="do not write the figure")
    egp.set_defaults(handler=_cmd_egp)


def _cmd_egp(args: argparse.Namespace, out: TextIO) -> int:
    from encircle.partition import find_egp

    if not args.no_plot:
        from encircle.cli.output import check_out_dir

        check_out_dir(args.out)  # before any work
    scenario = load_scenario(args.scenario)
    if scenario.n_evaders != 1:
        raise ScenarioError(
            f"scenario {scenario.name!r} has {scenario.n_evaders} evaders; `encircle egp` "
            f"partitions around one (`encircle run` plays several: each team finds its own)"
        )
    if args.sectors < 4:
        raise ValidationError(f"--sectors must be >= 4, got {args.sectors}")
    if scenario.n_pursuers < args.sectors:
        # as certain a "no EGP" as any other: each sector needs a pursuer of its own
        from encircle.partition import EGP

        egp = EGP.none(
            scenario.evader,
            f"only {scenario.n_pursuers} pursuers, fewer than the {args.sectors} sectors "
            "(each sector holds a pursuer of its own)",
        )
    else:
        egp = find_egp(scenario.pursuers, scenario.evader, args.sectors)
    print_scenario(scenario, out)
    print_partition(egp, scenario, args.sectors, out)
    if not args.no_plot:
        from encircle.viz import plot_partition, save_figure

        out_dir = Path(args.out)
        out_dir.mkdir(parents=True, exist_ok=True)
        drawn = plot_partition(scenario.pursuers, scenario.evader, egp)
        stem = out_dir / safe_name(f"{scenario.name}-egp{args.sectors}")
        for path in save_figure(drawn.figure, stem, formats=("png",)):
            print(f"wrote {path}", file=out)
    return 0
