"""``encircle view``: one self-contained HTML viewer of saved episodes, side by side."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, TextIO

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the ``view`` subcommand."""
    p = sub.add_parser(
        "view",
        help="write an interactive HTML viewer of saved episodes (side by side, in sync)",
        description=(
            "Write one self-contained HTML file (no network, no server) that plays the "
            "episodes side by side with one time slider, layer toggles and the margin plot. "
            "Episodes must be of the same scenario."
        ),
    )
    p.add_argument("episodes", nargs="+", metavar="EPISODE", help="episode files (.npz or .json)")
    p.add_argument(
        "--out", default=None, metavar="HTML", help="output file (default: next to the first)"
    )
    p.add_argument("--title", default=None, help="page title")
    p.set_defaults(handler=_cmd_view)


def _cmd_view(args: argparse.Namespace, out: TextIO) -> int:
    from encircle.episode import load_episode
    from encircle.viz.viewer import write_viewer

    episodes = [load_episode(path) for path in args.episodes]
    target = Path(args.out) if args.out else Path(args.episodes[0]).with_suffix(".html")
    written = write_viewer(episodes, target, title=args.title)
    print(f"wrote {written} ({written.stat().st_size:,} bytes)", file=out)
    return 0
