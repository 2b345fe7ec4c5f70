"""The ``encircle verify`` subcommand: the falsifier of :mod:`encircle.verify` on the command line.

Usage::

    encircle verify [--scenario NAME_OR_TOML] [--strategy NAME] [--budget INT] [--seed INT]
                    [--time-limit SECONDS] [--method {cem,random}] [--horizon-exhaustive INT]
                    [--exhaustive-segment INT] [--segment-length INT] [--tail NAME]
                    [--seed-evaders NAMES] [--max-steps INT] [--norm {inf,2}] [--stop-on-violation]
                    [--out DIR] [--format {npz,json}] [--no-plot] [--quiet]

It prints the falsifier's summary and writes, under ``--out``, the worst episode found
(``<scenario>-<strategy>-verify-seed<k>.npz`` or ``.json``, loadable with
:func:`encircle.load_episode` and animatable), the JSON report next to it
(``...-report.json``) and, unless ``--no-plot``, a figure of the episode (``.png``).

Exit status: 0 when no violation was found, **1 when the falsifier found a loss of
encirclement, or a game captured later than its proven capture bound** (so scripts and CI
can use it like a test), 2 on bad input. A scenario with
several evaders is refused in one line that points to :func:`encircle.verify.falsify_teams`
(the falsifier of the team game, which has no command-line form).

This module only imports :mod:`argparse` at import time (the CLI builds every command's
parser on each call); the handler imports the library.
"""

from __future__ import annotations

import argparse
from typing import TextIO

__all__ = ["register", "EXIT_VIOLATION"]

#: Exit status of ``encircle verify`` when a violation was found.
EXIT_VIOLATION = 1


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``verify`` subcommand to the ``encircle`` parser.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers`` returned.
    """
    p = subparsers.add_parser(
        "verify",
        help="search the evader's inputs for a loss of encirclement (falsifier)",
        description=(
            "Search the evader's input sequences for a loss of encirclement before capture "
            "(seeds from the registered evaders, exhaustive over the extreme points of W, "
            "then cross-entropy or random shooting), report the worst case and save its "
            "episode. Exit 1 if a violation (or a game past its proven capture bound) was found."
        ),
    )
    p.add_argument(
        "--scenario",
        default="paper",
        metavar="NAME_OR_TOML",
        help="a built-in scenario name (see `encircle list`) or a TOML file (default: paper)",
    )
    p.add_argument("--strategy", default="egp-tmpc", metavar="NAME", help="strategy (egp-tmpc)")
    p.add_argument("--budget", type=int, default=200, metavar="INT", help="rollouts (200)")
    p.add_argument("--seed", type=int, default=0, metavar="INT", help="random seed (0)")
    p.add_argument(
        "--time-limit", type=float, default=None, metavar="SECONDS", help="stop after this long"
    )
    p.add_argument(
        "--method", choices=("cem", "random"), default="cem", help="stochastic phase (cem)"
    )
    p.add_argument(
        "--horizon-exhaustive",
        type=int,
        default=None,
        metavar="INT",
        help="segments of the exhaustive phase (default: as many as half the budget allows)",
    )
    p.add_argument(
        "--exhaustive-segment",
        type=int,
        default=1,
        metavar="INT",
        help="steps per exhaustive segment (1)",
    )
    p.add_argument(
        "--segment-length", type=int, default=10, metavar="INT", help="steps per heading (10)"
    )
    p.add_argument(
        "--tail",
        default="repeat",
        metavar="NAME",
        help="after a sequence: 'repeat' its last input or play this evader (repeat)",
    )
    p.add_argument(
        "--seed-evaders",
        default=None,
        metavar="NAMES",
        help="comma-separated evaders played closed loop first, or 'none' (default: all)",
    )
    p.add_argument(
        "--max-steps", type=int, default=None, metavar="INT", help="override max_steps (>= 1)"
    )
    p.add_argument(
        "--norm", choices=("inf", "2"), default=None, help="override the scenario's input norm"
    )
    p.add_argument(
        "--stop-on-violation", action="store_true", help="stop at the first violation found"
    )
    p.add_argument("--out", default="out", metavar="DIR", help="output directory (out/)")
    p.add_argument(
        "--format", choices=("npz", "json"), default="npz", help="episode file format (npz)"
    )
    p.add_argument("--no-plot", action="store_true", help="do not write the figure")
    p.add_argument("--quiet", action="store_true", help="print only the paths of the files written")
    p.set_defaults(handler=_cmd_verify)


def _cmd_verify(args: argparse.Namespace, out: TextIO) -> int:
    import re
    from pathlib import Path

    from encircle.errors import ScenarioError, ValidationError
    from encircle.scenario import load_scenario
    from encircle.strategies import STRATEGIES
    from encircle.verify import FalsifierConfig, falsify

    if args.max_steps is not None and args.max_steps < 1:
        raise ValidationError(f"--max-steps must be a positive integer, got {args.max_steps}")
    from encircle.cli.output import check_out_dir

    check_out_dir(args.out)  # before the search, not after it
    scenario = load_scenario(args.scenario)
    if scenario.n_evaders != 1:
        raise ScenarioError(
            f"--scenario {args.scenario!r} has {scenario.n_evaders} evaders; encircle verify "
            f"searches the single-evader game: for several, use the Python falsifier "
            f"encircle.verify.falsify_teams(scenario, strategy, budget=..., seed=...) "
            f"(no command-line form; `encircle run --scenario {args.scenario}` plays one game)"
        )
    if args.norm is not None and args.norm != scenario.norm:
        scenario = scenario.with_(norm=args.norm, name=f"{scenario.name}-norm{args.norm}")
    STRATEGIES.get(args.strategy)
    seeds: tuple[str, ...] | None = None
    if args.seed_evaders is not None:
        text = args.seed_evaders.strip()
        seeds = () if text == "none" else tuple(n.strip() for n in text.split(",") if n.strip())
        if not seeds and text != "none":
            raise ValidationError(
                f"--seed-evaders must be comma-separated evader names or 'none', got "
                f"{args.seed_evaders!r}"
            )
    config = FalsifierConfig(
        seed_evaders=seeds,
        budget=args.budget,
        time_limit=args.time_limit,
        method=args.method,
        horizon_exhaustive=args.horizon_exhaustive,
        exhaustive_segment=args.exhaustive_segment,
        segment_length=args.segment_length,
        tail=args.tail,
        max_steps=args.max_steps,
        stop_on_violation=args.stop_on_violation,
    )
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = re.sub(r"[^A-Za-z0-9._-]+", "_", f"{scenario.name}-{args.strategy}-verify-seed")
    stem = out_dir / f"{name}{args.seed}"
    result = falsify(
        scenario,
        args.strategy,
        seed=args.seed,
        config=config,
        progress=None if not args.quiet else False,
    )
    if not args.quiet:
        print(result.summary(), file=out)
    written = result.save(stem, format=args.format)
    if not args.no_plot:
        from encircle.viz import plot_episode, save_figure

        figure = plot_episode(result.episode).figure
        written += save_figure(figure, stem, formats=("png",))
    for path in written:
        print(path if args.quiet else f"wrote {path}", file=out)
    # a broken proven bound is a broken claim too
    return EXIT_VIOLATION if result.violation_found or result.bound_exceeded > 0 else 0
