"""Figures and animations of games with several evaders (:class:`~encircle.teams.TeamEpisode`).

:func:`plot_teams` draws every evader's path in its own colour, its team's pursuers' paths
in a lighter shade of the same colour, the team's hull at ``t = 0`` (dashed) and at the
evader's capture (solid; at the last step when not captured), the guardians as filled
squares and the chasers as open ones, and a cross where each evader was caught, with a
legend of these marks below the axes. Pursuers that changed team keep the colour of their
team at ``t = 0``.

:func:`animate_teams` writes one frame per shown step (:func:`encircle.viz.animate.
frame_times`): positions, trails, each free evader's team hull in its colour and the
capture disks, to a GIF (Pillow) or an MP4 (the ffmpeg of
:func:`encircle.viz.animate.find_ffmpeg`, raw RGB frames on a pipe), like
:func:`encircle.viz.animate.animate_episode`.
"""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon
from numpy.typing import NDArray

from encircle.errors import EncoderUnavailableError, ValidationError
from encircle.geometry import convex_hull
from encircle.teams.episode import TeamEpisode
from encircle.viz.animate import check_fps, find_ffmpeg, frame_times

__all__ = ["plot_teams", "animate_teams", "TEAM_COLOURS"]

#: Colour of evader ``j`` (cycled) and of its team.
TEAM_COLOURS: tuple[str, ...] = (
    "#1f77b4",
    "#d62728",
    "#2ca02c",
    "#9467bd",
    "#ff7f0e",
    "#8c564b",
    "#e377c2",
    "#17becf",
)


def _colour(j: int) -> str:
    return TEAM_COLOURS[j % len(TEAM_COLOURS)] if j >= 0 else "#7f7f7f"


def _check(episode: Any) -> TeamEpisode:
    if not isinstance(episode, TeamEpisode):
        raise ValidationError(f"episode must be a TeamEpisode, got {type(episode).__name__}")
    return episode


def _hull(points: NDArray[np.float64], **style: Any) -> Polygon | None:
    if len(points) < 3:
        return None
    h = convex_hull(points)
    if len(h) < 3:
        return None
    return Polygon(h, closed=True, **style)


def plot_teams(episode: TeamEpisode, ax: Axes | None = None) -> Figure:
    """The whole game on one axes (module docstring); returns its figure.

    Write it with :func:`encircle.viz.save_figure` (PNG, PDF or SVG).
    """
    ep = _check(episode)
    own = ax is None
    if ax is None:
        # the axes are equal-aspect: a figure of the data's shape, not a square with bands
        pts = np.concatenate([ep.pursuers.reshape(-1, 2), ep.evaders.reshape(-1, 2)])
        span = np.ptp(pts, axis=0) if pts.size else np.ones(2)
        ratio = float(span[1] / span[0]) if span[0] > 0 and span[1] > 0 else 1.0
        fig = Figure(figsize=(7.0, min(10.0, max(4.5, 6.2 * ratio + 1.5))), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure  # type: ignore[assignment]
    T = ep.steps
    team0 = ep.team_of[0]
    for i in range(ep.n_pursuers):
        c = _colour(int(team0[i]))
        ax.plot(ep.pursuers[:, i, 0], ep.pursuers[:, i, 1], color=c, alpha=0.35, lw=1)
        filled = bool(ep.guardian[0, i])
        ax.plot(
            *ep.pursuers[0, i], marker="s", ms=6, color=c, mfc=c if filled else "none", ls="none"
        )
    for j in range(ep.n_evaders):
        c = _colour(j)
        cap = ep.capture_steps[j]
        end = T if cap is None else cap
        ax.plot(
            ep.evaders[: end + 1, j, 0],
            ep.evaders[: end + 1, j, 1],
            color=c,
            lw=2,
            label=f"evader {j}" + (f" (caught at {cap})" if cap is not None else ""),
        )
        ax.plot(*ep.evaders[0, j], marker="o", ms=7, color=c, ls="none")
        if cap is not None:
            ax.plot(*ep.evaders[cap, j], marker="x", ms=10, mew=2, color=c, ls="none")
        m0 = np.flatnonzero(ep.team_of[0] == j)
        patch = _hull(ep.pursuers[0, m0], fill=False, ec=c, ls="--", lw=1)
        if patch is not None:
            ax.add_patch(patch)
        mend = np.flatnonzero(ep.team_of[end] == j)
        patch = _hull(ep.pursuers[end, mend], fill=True, fc=c, alpha=0.12, ec=c, lw=1.5)
        if patch is not None:
            ax.add_patch(patch)
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.4)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    # what the marks mean (grey: their colour is the team's)
    grey = "#555555"
    ax.plot([], [], marker="s", ms=6, color=grey, ls="none", label="guardian at t = 0")
    ax.plot([], [], marker="s", ms=6, color=grey, mfc="none", ls="none", label="chaser at t = 0")
    ax.plot([], [], color=grey, alpha=0.35, lw=1, label="pursuer path (colour: team at t = 0)")
    ax.plot([], [], color=grey, ls="--", lw=1, label="team hull at t = 0")
    ax.add_patch(
        Polygon(
            np.zeros((3, 2)),
            closed=True,
            fc=grey,
            alpha=0.12,
            ec=grey,
            lw=1.5,
            label="team hull at its evader's capture (or the end)",
        )
    )
    if own:  # below the axes, where it covers no path
        fig.legend(loc="outside lower center", ncol=2, fontsize=7)
    else:  # a caller's axes: inside them
        ax.legend(loc="best", fontsize=7)
    if not ep.guarantees:
        # a baseline owes nothing: count the evaders that left their team's closed hull
        tail = f"no guarantee, {int(ep.outside_hull().any(axis=0).sum())} left their team's hull"
    else:
        tail = f"{len(ep.losses)} guarantees lost"
    ax.set_title(
        f"{ep.strategy} vs {ep.evader_policy}: {ep.n_captured}/{ep.n_evaders} caught, {tail}",
        fontsize=10,
    )
    return fig


def _frames(ep: TeamEpisode, stride: int, dpi: int) -> tuple[list[NDArray[np.uint8]], int, int]:
    fig = Figure(figsize=(6.4, 6.4), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    lo = np.minimum(ep.pursuers.min(axis=(0, 1)), ep.evaders.min(axis=(0, 1))) - 10
    hi = np.maximum(ep.pursuers.max(axis=(0, 1)), ep.evaders.max(axis=(0, 1))) + 10
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.4)
    r_c = float(ep.scenario.capture_radius)
    pdots = ax.scatter(ep.pursuers[0, :, 0], ep.pursuers[0, :, 1], marker="s", s=30)
    ev_lines = [ax.plot([], [], color=_colour(j), lw=2)[0] for j in range(ep.n_evaders)]
    ev_dots = [ax.plot([], [], "o", color=_colour(j))[0] for j in range(ep.n_evaders)]
    disks = [Circle((0, 0), r_c, fill=False, ls=":", ec=_colour(j)) for j in range(ep.n_evaders)]
    for d in disks:
        ax.add_patch(d)
    hulls = [
        Polygon(np.zeros((3, 2)), closed=True, fc=_colour(j), alpha=0.15, ec=_colour(j))
        for j in range(ep.n_evaders)
    ]
    for h in hulls:
        ax.add_patch(h)
    text = ax.text(0.02, 0.98, "", transform=ax.transAxes, va="top", fontsize=9)
    frames: list[NDArray[np.uint8]] = []
    for t in frame_times(ep.steps, stride):
        t = int(t)
        pdots.set_offsets(ep.pursuers[t])
        pdots.set_color([_colour(int(k)) for k in ep.team_of[t]])
        for j in range(ep.n_evaders):
            cap = ep.capture_steps[j]
            end = t if cap is None else min(t, cap)
            ev_lines[j].set_data(ep.evaders[: end + 1, j, 0], ep.evaders[: end + 1, j, 1])
            ev_dots[j].set_data([ep.evaders[t, j, 0]], [ep.evaders[t, j, 1]])
            disks[j].center = (float(ep.evaders[t, j, 0]), float(ep.evaders[t, j, 1]))
            members = np.flatnonzero(ep.team_of[t] == j)
            free = bool(ep.active[t, j])
            if free and len(members) >= 3 and len(convex_hull(ep.pursuers[t, members])) >= 3:
                hulls[j].set_xy(convex_hull(ep.pursuers[t, members]))
                hulls[j].set_visible(True)
            else:
                hulls[j].set_visible(False)
            disks[j].set_visible(free)
        caught = sum(c is not None and c <= t for c in ep.capture_steps)
        text.set_text(f"t = {t}   caught {caught}/{ep.n_evaders}")
        canvas.draw()  # type: ignore[no-untyped-call]
        rgba = np.asarray(canvas.buffer_rgba())  # type: ignore[no-untyped-call]
        frames.append(rgba[..., :3].copy())
    h, w = frames[0].shape[:2]
    return frames, w, h


def animate_teams(
    episode: TeamEpisode, path: str | Path, fps: int = 10, stride: int = 1, *, dpi: int = 80
) -> Path:
    """Write an animation of ``episode`` to ``path`` (``.gif`` or ``.mp4``).

    Raises
    ------
    ValidationError
        An unknown suffix or a bad ``fps``/``stride``/``dpi``.
    EncoderUnavailableError
        ``.mp4`` without an ffmpeg encoder, or ffmpeg failing.
    """
    ep = _check(episode)
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValidationError(f"animation path must end in .gif or .mp4, got {str(p)!r}")
    for name, v in (("fps", fps), ("stride", stride), ("dpi", dpi)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValidationError(f"{name} must be an int >= 1, got {v!r}")
    check_fps(fps, suffix)
    ffmpeg = find_ffmpeg() if suffix == ".mp4" else None
    if suffix == ".mp4" and ffmpeg is None:
        raise EncoderUnavailableError(
            "no ffmpeg encoder for .mp4: pip install 'encircle[anim]' or put ffmpeg on PATH; "
            "or write a .gif"
        )
    frames, w, h = _frames(ep, stride, dpi)
    p.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        images[0].save(p, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
        return p
    w2, h2 = w - w % 2, h - h % 2
    cmd = [
        str(ffmpeg),
        "-y",
        "-loglevel",
        "error",
        "-f",
        "rawvideo",
        "-pix_fmt",
        "rgb24",
        "-s",
        f"{w2}x{h2}",
        "-r",
        str(fps),
        "-i",
        "-",
        "-c:v",
        "libx264",
        "-pix_fmt",
        "yuv420p",
        str(p),
    ]
    data = b"".join(np.ascontiguousarray(f[:h2, :w2]).tobytes() for f in frames)
    res = subprocess.run(cmd, input=data, capture_output=True, check=False)
    if res.returncode != 0:
        p.unlink(missing_ok=True)
        last = (res.stderr.decode(errors="replace").strip().splitlines() or ["?"])[-1]
        raise EncoderUnavailableError(f"ffmpeg failed writing {str(p)!r}: {last}")
    return p
