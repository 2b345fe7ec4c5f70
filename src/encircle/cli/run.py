"""``encircle run``: play one game, print its summary, save the episode and a figure."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, TextIO

from encircle.cli.output import SCENARIO_HELP, check_out_dir, print_episode, safe_name
from encircle.errors import RegistryError, UsageError, ValidationError
from encircle.scenario import load_scenario


def register(sub: Any) -> None:
    """Add the ``run`` subcommand."""
    run = sub.add_parser(
        "run",
        help="play one game, print its summary, save the episode and a figure",
        description="Play one game, print its summary, save the episode and a figure of it.",
    )
    run.add_argument("--scenario", default="paper", metavar="NAME_OR_TOML", help=SCENARIO_HELP)
    run.add_argument(
        "--strategy", default="egp-tmpc", metavar="NAME", help="pursuit strategy (egp-tmpc)"
    )
    run.add_argument(
        "--evader",
        default="widest-gap",
        metavar="NAME",
        help="evader (widest-gap); with several evaders also a team policy (split, shared-gap, "
        "team-look-ahead)",
    )
    run.add_argument(
        "--strategy-option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an option of the strategy, e.g. sectors=5, partition=paper, guidance=none "
        "(repeatable; VALUE read as a TOML value, else as text)",
    )
    run.add_argument(
        "--evader-option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an option of the evader, e.g. depth=1 for lookahead (repeatable)",
    )
    run.add_argument(
        "--assignment",
        choices=("auto", "exact", "greedy"),
        default=None,
        help="with several evaders: how the pursuers are split into teams (auto)",
    )
    run.add_argument(
        "--partial",
        action="store_true",
        help="with several evaders: when no split covers every evader, guarantee as many as "
        "possible instead of refusing (an evader without a team is chased by the pursuers "
        "that captures release to it)",
    )
    run.add_argument("--seed", type=int, default=0, metavar="INT", help="random seed (0)")
    run.add_argument(
        "--norm", choices=("inf", "2"), default=None, help="override the scenario's input norm"
    )
    run.add_argument(
        "--max-steps",
        type=int,
        default=None,
        metavar="INT",
        help="override the scenario's max_steps (>= 1)",
    )
    run.add_argument("--out", default="out", metavar="DIR", help="output directory (out/)")
    run.add_argument(
        "--format", choices=("npz", "json"), default="npz", help="episode file format (npz)"
    )
    run.add_argument("--no-plot", action="store_true", help="do not write the figure")
    run.add_argument(
        "--animate",
        nargs="?",
        const="gif",
        choices=("gif", "mp4"),
        default=None,
        help="also write an animation of the episode (gif, the default, or mp4)",
    )
    run.add_argument("--fps", type=int, default=10, metavar="N", help="animation frame rate (10)")
    run.add_argument(
        "--stride", type=int, default=1, metavar="K", help="animate every K-th step (1)"
    )
    run.add_argument(
        "--view", action="store_true", help="also write the interactive HTML viewer (.html)"
    )
    run.add_argument(
        "--quiet", action="store_true", help="print only the paths of the files written"
    )
    run.set_defaults(handler=_cmd_run)


def _cmd_run(args: argparse.Namespace, out: TextIO) -> int:
    from encircle.evaders import EVADERS
    from encircle.simulate import simulate
    from encircle.strategies import STRATEGIES

    # the numbers before any game is played (not after it, with its files); --max-steps
    # >= 1 like a scenario file's or a plan's max_steps: a 0-step game is no game
    checks = [("--fps", args.fps), ("--stride", args.stride)]
    if args.max_steps is not None:
        checks.append(("--max-steps", args.max_steps))
    for flag, value in checks:
        if value < 1:
            raise ValidationError(f"{flag} must be a positive integer, got {value}")
    if args.animate:  # the format's frame-rate bound, before the game too
        from encircle.viz.animate import check_fps

        try:
            check_fps(args.fps, f".{args.animate}")
        except ValidationError as exc:
            raise ValidationError(f"--{exc}") from None
    check_out_dir(args.out)  # a file there is refused before the game, not after it
    scenario = load_scenario(args.scenario)
    if args.norm is not None and args.norm != scenario.norm:
        scenario = scenario.with_(norm=args.norm, name=f"{scenario.name}-norm{args.norm}")
    if scenario.n_evaders >= 2:
        return _run_teams(args, scenario, out)
    if args.partial:
        raise UsageError(
            "--partial applies to scenarios with several evaders; this scenario has one"
        )
    if args.assignment is not None:
        raise UsageError(
            f"--assignment applies to scenarios with several evaders; this scenario has one "
            f"(got --assignment {args.assignment})"
        )
    # resolve the names before doing any work: a typo is reported with the list of names
    STRATEGIES.get(args.strategy)
    EVADERS.get(args.evader)
    strategy: Any = args.strategy
    evader: Any = args.evader
    s_opts = parse_options(args.strategy_option, "--strategy-option")
    e_opts = parse_options(args.evader_option, "--evader-option")
    if s_opts:  # built here, checked against the strategy's signature (a typo is named)
        from encircle.strategies import make_strategy

        strategy = make_strategy(args.strategy, scenario, **s_opts)
    if e_opts:
        from encircle.evaders import make_evader

        evader = make_evader(args.evader, **e_opts)
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    # the options name the files too: a run with options does not overwrite one without
    tag = _options_tag(s_opts) + _options_tag(e_opts)
    stem = out_dir / safe_name(
        f"{scenario.name}-{args.strategy}-{args.evader}{tag}-seed{args.seed}"
    )
    episode = simulate(scenario, strategy, evader, seed=args.seed, max_steps=args.max_steps)
    if not args.quiet:
        print_episode(episode, out)
    written = [episode.save(stem.with_name(f"{stem.name}.{args.format}"))]
    if not args.no_plot:
        from encircle.viz import plot_episode, save_figure

        figure = plot_episode(episode).figure
        written += save_figure(figure, stem, formats=("png",))
    if args.animate is not None:
        from encircle.viz.animate import animate_episode

        target = stem.with_name(f"{stem.name}.{args.animate}")
        written.append(animate_episode(episode, target, fps=args.fps, stride=args.stride))
    if args.view:
        from encircle.viz.viewer import write_viewer

        written.append(write_viewer(episode, stem.with_name(f"{stem.name}.html")))
    for path in written:
        print(path if args.quiet else f"wrote {path}", file=out)
    return 0


def parse_options(items: list[str], flag: str) -> dict[str, Any]:
    """``KEY=VALUE`` items as keyword options: each VALUE a TOML value, else the text itself.

    ``sectors=5`` gives the int 5, ``margin_budget=0.5`` a float, ``exact=true`` a bool,
    ``partition=paper`` (not a TOML value) the string ``"paper"``; a key given twice, an
    item without ``=`` or with an empty key is refused, naming the flag and the item.
    """
    from encircle import _toml

    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise ValidationError(f"{flag} must be KEY=VALUE with a name as KEY, got {item!r}")
        if key in out:
            raise ValidationError(f"{flag} gives {key!r} twice")
        try:
            value = _toml.loads(f"v = {text.strip()}")["v"]
        except _toml.TOMLDecodeError:
            value = text.strip()
        out[key] = value
    return out


def _options_tag(options: dict[str, Any]) -> str:
    """``-key=value,...`` of some options for a file name ("" for none; a digest if long)."""
    if not options:
        return ""
    text = ",".join(f"{k}={options[k]!r}" for k in sorted(options)).replace("'", "")
    if len(text) > 40:
        import hashlib

        text = "options-" + hashlib.blake2b(text.encode(), digest_size=4).hexdigest()
    return f"-{text}"


def _run_teams(args: argparse.Namespace, scenario: Any, out: TextIO) -> int:
    """``run`` with ``E >= 2`` evaders: :func:`encircle.teams.simulate_teams`."""
    from encircle.evaders import EVADERS, TEAM_EVADERS
    from encircle.teams import TEAM_STRATEGIES, simulate_teams

    if args.strategy_option or args.evader_option:
        raise UsageError(
            "--strategy-option and --evader-option apply to single-evader scenarios; this "
            f"scenario has {scenario.n_evaders} evaders"
        )
    if args.strategy not in TEAM_STRATEGIES:
        raise ValidationError(
            f"--strategy {args.strategy!r} cannot play {scenario.n_evaders} evaders; use one of "
            f"{', '.join(TEAM_STRATEGIES)}"
        )
    if args.evader not in TEAM_EVADERS and args.evader not in EVADERS:
        raise RegistryError(
            f"unknown evader {args.evader!r}; with several evaders, a team policy "
            f"({', '.join(TEAM_EVADERS.names())}) or a single evader played by each "
            f"({', '.join(EVADERS.names())})"
        )
    if args.view:
        raise UsageError(
            "--view shows single-evader episodes; drop it for a scenario with several evaders"
        )
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = out_dir / safe_name(f"{scenario.name}-{args.strategy}-{args.evader}-seed{args.seed}")
    episode = simulate_teams(
        scenario,
        args.strategy,
        args.evader,
        seed=args.seed,
        max_steps=args.max_steps,
        assignment=args.assignment or "auto",
        partial=args.partial,
    )
    if not args.quiet:
        print(episode.summary(), file=out)
    written = [episode.save(stem.with_name(f"{stem.name}.{args.format}"))]
    if not args.no_plot:
        from encircle.viz import save_figure
        from encircle.viz.teams import plot_teams

        written += save_figure(plot_teams(episode), stem, formats=("png",))
    if args.animate is not None:
        from encircle.viz.teams import animate_teams

        target = stem.with_name(f"{stem.name}.{args.animate}")
        written.append(animate_teams(episode, target, fps=args.fps, stride=args.stride))
    for path in written:
        print(path if args.quiet else f"wrote {path}", file=out)
    return 0
