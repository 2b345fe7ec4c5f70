"""``encircle view``: one self-contained HTML viewer of saved episodes, side by side."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, TextIO

__all__ = ["register", "is_team_episode_file"]


def register(sub: Any) -> None:
    """Add the ``view`` subcommand."""
    p = sub.add_parser(
        "view",
        help="write an interactive HTML viewer of saved episodes (side by side, in sync)",
        description=(
            "Write one self-contained HTML file (no network, no server) that plays the "
            "episodes side by side with one time slider, layer toggles and the margin plot. "
            "Episodes must be of the same scenario, with one evader (animate a multi-evader "
            "episode with `encircle animate`)."
        ),
    )
    p.add_argument("episodes", nargs="+", metavar="EPISODE", help="episode files (.npz or .json)")
    p.add_argument(
        "--out", default=None, metavar="HTML", help="output file (default: next to the first)"
    )
    p.add_argument("--title", default=None, help="page title")
    p.set_defaults(handler=_cmd_view)


def is_team_episode_file(path: str | Path) -> bool:
    """Whether ``path`` is a multi-evader episode file (schema ``encircle.episode/2``).

    Parameters
    ----------
    path : str or Path
        An episode file (``.npz`` or ``.json``).

    Returns
    -------
    bool
        True for schema ``encircle.episode/2`` (:func:`encircle.teams.load_team_episode`);
        False for anything else, including a file that cannot be read: the regular loader
        then reports what is wrong with it, in one line.
    """
    import zipfile
    import zlib

    from encircle.teams.episode import SCHEMA, _schema_of

    try:
        return bool(_schema_of(Path(path)) == SCHEMA)
    except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile, zlib.error):
        return False


def _cmd_view(args: argparse.Namespace, out: TextIO) -> int:
    from encircle.episode import load_episode
    from encircle.errors import UsageError
    from encircle.viz.viewer import write_viewer

    for path in args.episodes:
        if is_team_episode_file(path):
            raise UsageError(
                f"{path} is a multi-evader episode (schema 'encircle.episode/2'), which the "
                f"HTML viewer does not show; animate it with `encircle animate {path}`"
            )
    episodes = [load_episode(path) for path in args.episodes]
    target = Path(args.out) if args.out else Path(args.episodes[0]).with_suffix(".html")
    written = write_viewer(episodes, target, title=args.title)
    print(f"wrote {written} ({written.stat().st_size:,} bytes)", file=out)
    return 0
