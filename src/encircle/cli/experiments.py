"""The ``sweep`` and ``report`` subcommands of ``encircle``.

::

    encircle sweep PLAN [--out RESULTS] [--executor {serial,processes,dask}]
                   [--scheduler tcp://HOST:PORT] [--local-cluster] [--workers N]
                   [--timeout SECONDS] [--resume] [--only AXIS=VALUE[,VALUE...]]
                   [--chunk-size N] [--batch | --no-batch] [--quiet]
    encircle report RESULTS [--out DIR] [--no-plot] [--quiet]

``sweep`` runs a plan (a built-in name, ``smoke`` or ``paper-claim``, or a TOML file) into
a results store (default ``runs/<plan>.sqlite``), on local processes by default; a
progress bar with rate and ETA is shown on a terminal unless ``--quiet``. It ends with one
line giving the episodes run and the episodes per second. ``--resume`` continues a store
that a previous sweep of the same plan left unfinished (killed, interrupted, or a plan
grown by seeds or axis values; a plan that lacks some of the stored episodes is refused).
Interrupted (Ctrl-C), ``sweep`` says how many episodes are stored and the command that
continues it, and exits with status 130. ``--only`` restricts an axis to some of its values
without changing any id or seed (e.g. ``--only strategy=egp-tmpc``). Episodes of the same
team size, strategy and evader are played together by the batched engine
(:mod:`encircle.batch`) unless ``--no-batch``; both store the same rows, but only
``--no-batch`` records the controller's time per step.

``report`` writes ``report.md``, ``report.html`` and the figures into ``--out`` (default:
the store's path without suffix, plus ``-report``) and prints the headline table and, for a
store with capture-time lower bounds, the per-cell table of median and worst capture steps
and their ratios to the bound.

This module is light to import (argparse only); the handlers import what they use. It is
registered in :data:`encircle.cli.COMMAND_MODULES` as ``"encircle.cli.experiments"``;
``python -m encircle.experiments`` runs the two subcommands on their own.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

__all__ = ["register", "main", "parse_only"]

_AXES = ("family", "n_pursuers", "speed_ratio", "norm", "strategy", "evader")


def register(subparsers: Any) -> None:
    """Add the ``sweep`` and ``report`` subcommands.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers`` returned.
    """
    sweep = subparsers.add_parser(
        "sweep",
        help="run an experiment plan into a results store (resumable)",
        description=(
            "Run the episodes of an experiment plan that the results store does not hold "
            "yet, and print the episodes per second."
        ),
    )
    sweep.add_argument(
        "plan", metavar="PLAN", help="a built-in plan (`encircle list` names them) or a TOML file"
    )
    sweep.add_argument(
        "--out",
        default=None,
        metavar="RESULTS",
        help="results store, an SQLite file (default: runs/<plan>.sqlite)",
    )
    sweep.add_argument(
        "--executor",
        choices=("serial", "processes", "dask"),
        default=None,
        help="where episodes run (default: processes; dask with --scheduler/--local-cluster)",
    )
    sweep.add_argument(
        "--scheduler",
        default=None,
        metavar="tcp://HOST:PORT",
        help="address of a running Dask scheduler (implies --executor dask)",
    )
    sweep.add_argument(
        "--local-cluster",
        action="store_true",
        help="start a Dask LocalCluster on this machine (implies --executor dask)",
    )
    sweep.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="worker processes, 1 to 256 (default: all cores, at most 256)",
    )
    sweep.add_argument(
        "--timeout",
        type=float,
        default=None,
        metavar="SECONDS",
        help=(
            "dask only: how long to wait for the scheduler and for a worker to join it, and "
            "for a cluster that lost its workers to get one back (default: 60)"
        ),
    )
    sweep.add_argument(
        "--resume",
        action="store_true",
        help="continue a store of the same plan: run only the episodes it lacks",
    )
    sweep.add_argument(
        "--only",
        action="append",
        default=[],
        metavar="AXIS=VALUES",
        help=f"run only these values of an axis ({', '.join(_AXES)}), comma-separated; repeatable",
    )
    sweep.add_argument(
        "--chunk-size",
        type=int,
        default=None,
        metavar="N",
        help=(
            "largest batch (with batches: a task holds one, or one per evader for egp-tmpc's "
            "groups of the same starts, at most 256 starts each) or largest task (without: "
            "tasks shrink towards the end of the sweep); default 1024 with batches, 8 without"
        ),
    )
    sweep.add_argument(
        "--batch",
        action=argparse.BooleanOptionalAction,
        default=True,
        help=(
            "play the episodes of one team size, strategy and evader together in the batched "
            "engine (default); --no-batch plays them one by one through simulate() and also "
            "records controller times"
        ),
    )
    sweep.add_argument(
        "--quiet", action="store_true", help="no progress bar; print only the final line"
    )
    sweep.set_defaults(handler=cmd_sweep)

    report = subparsers.add_parser(
        "report",
        help="write the Markdown/HTML report of a results store",
        description=(
            "Write report.md, report.html and figures from a results store, and print the "
            "headline table."
        ),
    )
    report.add_argument("results", metavar="RESULTS", help="a results store written by sweep")
    report.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="output directory (default: RESULTS without suffix + '-report')",
    )
    report.add_argument("--no-plot", action="store_true", help="tables only, no figures")
    report.add_argument(
        "--quiet", action="store_true", help="print only the paths of the files written"
    )
    report.set_defaults(handler=cmd_report)


def parse_only(items: Sequence[str]) -> dict[str, list[Any]]:
    """Parse ``--only AXIS=V1,V2`` options into ``Plan.select`` keywords.

    Raises
    ------
    PlanError
        Malformed option, unknown axis or a value of the wrong type.
    """
    from encircle.experiments.plan import PlanError

    out: dict[str, list[Any]] = {}
    for item in items:
        axis, sep, text = item.partition("=")
        axis = axis.strip().replace("-", "_")
        if not sep or not text.strip():
            raise PlanError(f"--only must look like AXIS=VALUE[,VALUE...], got {item!r}")
        if axis not in _AXES:
            raise PlanError(f"--only: unknown axis {axis!r} in {item!r}; axes are {list(_AXES)}")
        values: list[Any] = []
        for raw in text.split(","):
            v = raw.strip()
            try:
                if axis == "n_pursuers":
                    values.append(int(v))
                elif axis == "speed_ratio":
                    values.append(float(v))
                else:
                    values.append(v)
            except ValueError:
                if axis == "n_pursuers" and _is_number(v):
                    raise PlanError(
                        f"--only {axis}: {v!r} is not an integer (team sizes are whole numbers)"
                    ) from None
                raise PlanError(f"--only {axis}: {v!r} is not a number") from None
        out.setdefault(axis, []).extend(values)
    return out


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def cmd_sweep(args: argparse.Namespace, out: TextIO) -> int:
    """Handler of ``encircle sweep``."""
    from encircle.errors import ValidationError
    from encircle.experiments.executors import (
        DEFAULT_BATCH_SIZE,
        DEFAULT_CHUNK_SIZE,
        make_executor,
        run_sweep,
    )
    from encircle.experiments.plan import load_plan
    from encircle.experiments.store import ResultStore

    whole = load_plan(args.plan)
    only = parse_only(args.only)
    plan = whole.select(**only) if only else whole
    name = args.executor
    if name is None:
        name = "dask" if (args.scheduler or args.local_cluster) else "processes"
    if args.timeout is not None and not (math.isfinite(args.timeout) and args.timeout > 0):
        raise ValidationError(f"--timeout must be > 0 seconds, got {args.timeout:g}")
    executor = make_executor(
        name,
        workers=args.workers,
        scheduler=args.scheduler,
        local_cluster=args.local_cluster,
        timeout=args.timeout,
    )
    default_chunk = DEFAULT_BATCH_SIZE if args.batch else DEFAULT_CHUNK_SIZE
    chunk = default_chunk if args.chunk_size is None else args.chunk_size
    if chunk < 1:
        raise ValidationError(f"--chunk-size must be >= 1, got {chunk}")
    path = Path(args.out) if args.out else Path("runs") / f"{plan.name}.sqlite"
    plan.check_episodes()  # before the store exists: a plan that cannot play leaves nothing
    show_bar = not args.quiet and sys.stderr.isatty()
    with ResultStore(path) as store:  # first: a store that cannot be used prints nothing
        if not args.quiet:
            where = args.scheduler or ("a local Dask cluster" if name == "dask" else name)
            print(
                f"sweep {plan.name!r}: {plan.size} episodes ({plan.axes.size} combinations x "
                f"{plan.seeds} seeds) into {path} on {where}"
                + (", in batches" if args.batch else ", one by one"),
                file=out,
            )
            out.flush()
        try:
            summary = run_sweep(
                plan,
                store,
                executor,
                resume=args.resume,
                chunk_size=chunk,
                batch=args.batch,
                progress=show_bar,
                record_plan=whole,
            )
        except KeyboardInterrupt:
            from encircle.cli import EXIT_INTERRUPTED

            _interrupted(store, whole, path, args)
            return EXIT_INTERRUPTED
    print(summary.describe(), file=out)
    return 0


def _interrupted(store: Any, whole: Any, path: Path, args: argparse.Namespace) -> None:
    """Say on stderr how many episodes the interrupted sweep left stored and how to go on."""
    import shlex

    from encircle.cli import PROG
    from encircle.errors import EncircleError

    try:
        stored = f"{store.count()} of the plan's {whole.size} episodes are stored"
    except (EncircleError, KeyboardInterrupt):
        stored = "the finished episodes are stored"
    command = [PROG, "sweep", args.plan, "--out", str(path), "--resume"]
    for item in args.only:
        command += ["--only", item]
    print(
        f"{PROG}: interrupted: {stored} in {str(path)!r}; continue with `{shlex.join(command)}`",
        file=sys.stderr,
    )


def cmd_report(args: argparse.Namespace, out: TextIO) -> int:
    """Handler of ``encircle report``."""
    from encircle.experiments.analysis import write_report

    results = Path(args.results)
    from encircle.cli.output import check_out_dir

    target = Path(args.out) if args.out else results.with_name(f"{results.stem}-report")
    check_out_dir(target, "--out" if args.out else "the report directory")  # before reading
    report = write_report(results, target, figures=not args.no_plot)
    if not args.quiet:
        print(report.headline_markdown, file=out)
        print(file=out)
        if report.bound_markdown:
            print("Capture time and the lower bound (capture step / capture_time_bound):", file=out)
            print(report.bound_markdown, file=out)
            print(file=out)
    for path in report.files:
        print(path if args.quiet else f"wrote {path}", file=out)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``sweep`` or ``report`` as ``python -m encircle.experiments``.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; ``sys.argv[1:]`` when None.

    Returns
    -------
    int
        Exit status, as :func:`encircle.cli.main`: 0 on success, 2 on bad input, 130 when
        interrupted.
    """
    from encircle.cli import PROG, _Parser, run_parser

    parser = _Parser(prog=PROG, description="Experiment sweeps and reports.")
    register(parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser))
    return run_parser(parser, argv)
