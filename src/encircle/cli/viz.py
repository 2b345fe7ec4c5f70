"""Subcommands ``figures``, ``animate`` and ``reproduce`` of the ``encircle`` command.

::

    encircle figures   [--out DIR] [--formats png,pdf] [--evader NAME] [--seed INT] [--dpi INT]
    encircle animate   EPISODE.npz [--out PATH.gif|PATH.mp4] [--fps N] [--stride K]
                       [--dpi INT] [--view {shared,follow}]
    encircle reproduce [--out DIR] [--seeds N] [--workers N] [--evaders LIST]
                       [--erp-draws N] [--quick]

``figures`` regenerates every figure of the paper's Section V
(:func:`encircle.viz.figures.make_all_figures`); ``animate`` writes a GIF or MP4 of a
saved episode (:func:`encircle.viz.animate.animate_episode`; a multi-evader episode,
schema ``encircle.episode/2``, with :func:`encircle.viz.teams.animate_teams`); ``reproduce`` writes
``DIR/reproduction.md`` and its figures into ``DIR/figures``
(:func:`encircle.viz.reproduction.build_report`).

This module only builds parsers (it imports argparse alone); the handlers import the
plotting code when they run. Errors are :class:`~encircle.errors.EncircleError` s, which
the CLI prints as one line ``encircle: error: ...`` (exit status 2).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any, TextIO

__all__ = ["register"]

#: Must equal :data:`encircle.viz.figures.DEFAULT_EVADER` (a test checks it); spelled out
#: here so that building the parser imports no plotting code.
_FIGURE_EVADER = "straight"


def register(subparsers: Any) -> None:
    """Add the ``figures``, ``animate`` and ``reproduce`` subcommands.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The object returned by :meth:`argparse.ArgumentParser.add_subparsers`.
    """
    fig = subparsers.add_parser(
        "figures",
        help="regenerate every figure of the paper's Section V (PNG and PDF)",
        description=(
            "Simulate the paper scenario for egp-tmpc, voronoi and direct-charge, then write "
            "Fig. ERP, the three snapshot figures and the comparison figure into DIR."
        ),
    )
    fig.add_argument("--out", default="figures", metavar="DIR", help="output directory (figures/)")
    fig.add_argument(
        "--formats",
        default="png,pdf",
        metavar="LIST",
        help="comma-separated formats among png, pdf, svg (png,pdf)",
    )
    fig.add_argument(
        "--evader",
        default=_FIGURE_EVADER,
        metavar="NAME",
        help=f"evader of the episodes ({_FIGURE_EVADER}; see `encircle list`)",
    )
    fig.add_argument("--seed", type=int, default=0, metavar="INT", help="random seed (0)")
    fig.add_argument("--dpi", type=int, default=300, metavar="INT", help=_dpi_help("figures", 300))
    fig.set_defaults(handler=_cmd_figures)

    anim = subparsers.add_parser(
        "animate",
        help="write an animation (GIF or MP4) of a saved episode",
        description=(
            "Animate a saved episode (.npz or .json from `encircle run`), with one evader "
            "or several (schema encircle.episode/2: every team in its colour). MP4 needs an "
            "ffmpeg encoder (the 'anim' extra, or ffmpeg on PATH); GIF needs none."
        ),
    )
    anim.add_argument("episode", metavar="EPISODE.npz", help="episode file (.npz or .json)")
    anim.add_argument(
        "--out",
        default=None,
        metavar="PATH.gif|PATH.mp4",
        help="output file; its suffix picks the format (the episode's name with .gif)",
    )
    anim.add_argument("--fps", type=int, default=10, metavar="N", help="frames per second (10)")
    anim.add_argument("--stride", type=int, default=1, metavar="K", help="show every K-th step (1)")
    anim.add_argument("--dpi", type=int, default=100, metavar="INT", help=_dpi_help("animate", 100))
    anim.add_argument(
        "--view",
        choices=("shared", "follow"),
        default=None,
        help=(
            "one fixed view of the episode, or zoom with the agents (shared; "
            "multi-evader episodes: shared only)"
        ),
    )
    anim.set_defaults(handler=_cmd_animate)

    rep = subparsers.add_parser(
        "reproduce",
        help="write the reproduction report (reproduction.md and its figures)",
        description=(
            "Play every method against every registered evader on the paper scenario, "
            "recompute the figures and write DIR/reproduction.md with them in DIR/figures."
        ),
    )
    rep.add_argument(
        "--out",
        default="docs",
        metavar="DIR",
        help="output directory (docs/ of the current directory: the clone's report)",
    )
    rep.add_argument(
        "--seeds", type=int, default=5, metavar="N", help="seeds 0..N-1 of the evader study (5)"
    )
    rep.add_argument(
        "--workers", type=int, default=1, metavar="N", help="worker processes of the study (1)"
    )
    rep.add_argument(
        "--evaders",
        default=None,
        metavar="LIST",
        help="comma-separated evaders of the study (every registered one)",
    )
    rep.add_argument(
        "--erp-draws",
        type=int,
        default=1000,
        metavar="N",
        help="random configurations of the Fig. ERP statistics (1000)",
    )
    rep.add_argument(
        "--quick",
        action="store_true",
        help="skip the matched look-ahead games, the extra comparison figures and the GIF",
    )
    rep.set_defaults(handler=_cmd_reproduce)


#: Smallest ``--dpi`` that can draw the text of each subcommand's images: below it the
#: smallest font is under one pixel and FreeType refuses to render it.
_MIN_DPI = {"figures": 7, "animate": 5}

#: Must equal :data:`encircle.viz.animate.FRAME_INCHES` (a test checks it; the teams
#: animation draws the same 6.4 in frames); spelled out so the parser imports no plotting.
_FRAME_INCHES = 6.4

#: Largest side of an animation frame, in pixels. Every frame is drawn, quantized (GIF) or
#: piped (MP4) at full size: at 2048 px a frame is 16 MB of RGBA and a GIF takes ~0.3 GB of
#: memory and ~0.3 s a frame; at 4096 px, ~0.9 GB and ~1 s a frame (measured), too much for
#: a game of hundreds of steps.
_MAX_FRAME_PIXELS = 2048

#: Largest ``--dpi`` of each subcommand. ``figures``: 600, twice print resolution (the
#: widest figure, about 10 in, is then ~6000 px); ``animate``: the frame's side,
#: ``6.4 in * dpi``, at most :data:`_MAX_FRAME_PIXELS` (320 dpi). Above, matplotlib or the
#: encoder runs out of memory (``--dpi 100000``: std::bad_alloc).
_MAX_DPI = {"figures": 600, "animate": int(_MAX_FRAME_PIXELS / _FRAME_INCHES + 1e-9)}

#: Why each subcommand's maximum is what it is (help text and error message).
_MAX_WHY = {
    "figures": "twice print resolution",
    "animate": (
        f"frames are {_FRAME_INCHES:g} in square, so at most {_MAX_FRAME_PIXELS} pixels a side"
    ),
}


def _dpi_help(command: str, default: int) -> str:
    """The ``--dpi`` help text of ``command``: its range, why, and its default."""
    lo, hi = _MIN_DPI[command], _MAX_DPI[command]
    return f"resolution, {lo} to {hi} ({_MAX_WHY[command]}) ({default})"


def _check_dpi(dpi: int, command: str) -> None:
    """Refuse a ``--dpi`` too small to draw the text, or too large to draw at all.

    Raises
    ------
    ValidationError
        ``dpi`` is below :data:`_MIN_DPI` or above :data:`_MAX_DPI` of ``command``.
    """
    from encircle.errors import ValidationError

    minimum, maximum = _MIN_DPI[command], _MAX_DPI[command]
    if dpi < minimum:
        raise ValidationError(
            f"--dpi must be >= {minimum} for `encircle {command}` (below that its text "
            f"cannot be drawn), got {dpi}"
        )
    if dpi > maximum:
        raise ValidationError(
            f"--dpi must be <= {maximum} for `encircle {command}` ({_MAX_WHY[command]}; "
            f"allowed: {minimum} to {maximum}), got {dpi}"
        )


def _split(text: str) -> list[str]:
    return [f.strip() for f in str(text).split(",") if f.strip()]


def _cmd_figures(args: argparse.Namespace, out: TextIO) -> int:
    from encircle.progress import progress
    from encircle.viz.figures import _check_formats, compute_figure_data, write_figures

    start = time.perf_counter()
    from encircle.cli.output import check_out_dir

    _check_dpi(args.dpi, "figures")  # before simulating, as the formats
    check_out_dir(args.out)
    fmts = _check_formats(_split(args.formats))  # before simulating: a typo fails fast
    with progress(2, desc="figures (simulate, draw)") as bar:
        data = compute_figure_data(evader=args.evader, seed=args.seed)
        bar.update()
        for ep in data.episodes.values():
            print(ep.summary().split("; controller time")[0], file=out)
        written = write_figures(data, Path(args.out), fmts, dpi=args.dpi)
        bar.update()
    for path in written:
        print(f"wrote {path}", file=out)
    print(f"{len(written)} files in {time.perf_counter() - start:.1f} s", file=out)
    return 0


def _cmd_animate(args: argparse.Namespace, out: TextIO) -> int:
    from encircle.cli.view import is_team_episode_file
    from encircle.viz.animate import frame_count

    _check_dpi(args.dpi, "animate")
    target = Path(args.out) if args.out is not None else Path(args.episode).with_suffix(".gif")
    if is_team_episode_file(args.episode):
        # several evaders (schema encircle.episode/2): the teams animation
        from encircle.errors import UsageError
        from encircle.teams.episode import load_team_episode
        from encircle.viz.teams import animate_teams

        if args.view == "follow":
            raise UsageError(
                "--view follow is for one-evader episodes; a multi-evader episode is "
                "animated in one shared view (drop --view)"
            )
        teams = load_team_episode(args.episode)
        path = animate_teams(teams, target, fps=args.fps, stride=args.stride, dpi=args.dpi)
        steps = teams.steps
    else:
        from encircle.episode import load_episode
        from encircle.viz.animate import animate_episode

        episode = load_episode(args.episode)
        path = animate_episode(
            episode,
            target,
            fps=args.fps,
            stride=args.stride,
            dpi=args.dpi,
            view=args.view or "shared",
        )
        steps = episode.steps
    print(f"wrote {path} ({frame_count(steps, args.stride)} frames)", file=out)
    return 0


def _cmd_reproduce(args: argparse.Namespace, out: TextIO) -> int:
    from encircle.cli.output import check_out_dir
    from encircle.progress import progress
    from encircle.viz.reproduction import build_report

    check_out_dir(args.out)  # before the study's games
    start = time.perf_counter()
    bar = progress(1, desc="reproduce (simulate, draw, write)")
    written = build_report(
        args.out,
        seeds=args.seeds,
        workers=args.workers,
        animation=not args.quick,
        comparisons=not args.quick,
        matched_lookahead=not args.quick,
        evaders=None if args.evaders is None else _split(args.evaders),
        erp_draws=args.erp_draws,
    )
    bar.update()
    bar.close()
    for path in written:
        print(f"wrote {path}", file=out)
    where = Path(args.out).resolve()
    print(f"{len(written)} files in {time.perf_counter() - start:.1f} s, under {where}", file=out)
    return 0
