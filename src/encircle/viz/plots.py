"""Static plots of episodes and partitions.

Every function here reads recorded data only: an :class:`~encircle.simulate.Episode`, or
an :class:`~encircle.partition.EGP` (or its ``to_dict()`` form, as stored in an egp-tmpc
episode's ``info["egp"]``) with the positions it was computed from. None of them touches a
controller, so an episode loaded from disk plots exactly like a fresh one.

Conventions (python-control style):

* each function takes ``ax=`` (or ``axes=`` / ``fig=``) and draws into it; when it is
  ``None`` a new :class:`matplotlib.figure.Figure` is created. That figure is *not*
  registered with :mod:`matplotlib.pyplot` (no global state, no backend is selected, no
  window opens; it is saved through the non-interactive Agg canvas). To draw into a pyplot
  figure, pass ``ax=plt.gca()``.
* each function returns a :class:`PlotArtists`: the figure, the axes and the artists
  drawn, grouped by role (``"pursuers"``, ``"hull"``, ``"sectors"``, ...).

Colours follow the paper's figures: pursuers red, the evader blue, the pursuers' polygon
brown, the EGP's sector boundaries in distinct colours (Fig. "ERP").

Double-integrator episodes (``episode.pursuer_velocities`` not None) also get velocity
arrows at a few time stamps and, for egp-tmpc, the tube: the position extent of the RPI
error set ``F`` of eq. (TMPCOp) (``info["tube"]["position_extent"]``, a radius in the
input sets' norm) drawn around each guardian's nominal position ``z_0`` where the episode
records it (``info["tube"]["nominal"]``, shape ``(T', G, 2)``, one row per step and
guardian), else around the guardian's real position, which the legend then says.
"""

from __future__ import annotations

import functools
import math
import textwrap
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib import font_manager
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.ft2font import FT2Font
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon, Rectangle, Wedge
from matplotlib.quiver import Quiver
from numpy.typing import ArrayLike, NDArray

from encircle.errors import ValidationError
from encircle.geometry import convex_hull
from encircle.viz.partitions import same_partition

if TYPE_CHECKING:
    from encircle.episode import Episode
    from encircle.partition import EGP

__all__ = [
    "PlotArtists",
    "plot_trajectories",
    "plot_partition",
    "plot_metrics",
    "plot_episode",
    "save_figure",
]

PURSUER_COLOR = "#d62728"
CHASER_COLOR = "#ff9896"
EVADER_COLOR = "#1f77b4"
HULL_COLOR = "#8c4a1a"
#: Sector colours: qualitative, and none of them red, blue or brown (taken by the agents
#: and the hull).
SECTOR_COLORS = (
    "#2ca02c",
    "#ff7f0e",
    "#9467bd",
    "#17becf",
    "#e377c2",
    "#bcbd22",
    "#7f7f7f",
    "#006d5b",
)

#: Formats :func:`save_figure` writes (vector or raster, all through non-interactive
#: canvases).
SAVE_FORMATS = ("png", "pdf", "svg")

#: Up to this many pursuers, :func:`plot_trajectories` draws one line per pursuer and
#: labels each ``P<i>``; above it, one :class:`~matplotlib.collections.LineCollection` per
#: role (legend ``"pursuers (N)"``) and no per-pursuer labels, so 1e5 pursuers plot in
#: seconds.
LABEL_LIMIT = 30


@dataclass(frozen=True, eq=False)
class PlotArtists:
    """What a plot function drew.

    Iterating yields every artist drawn (all roles, in drawing order); ``len`` counts
    them.

    Attributes
    ----------
    figure : matplotlib.figure.Figure
        The figure holding the axes (use it with :func:`save_figure`).
    axes : tuple of matplotlib.axes.Axes
        The axes drawn into.
    artists : dict of str to list of matplotlib.artist.Artist
        The artists by role, e.g. ``"pursuers"``, ``"evader"``, ``"hull"``, ``"sectors"``.
    legend : matplotlib.legend.Legend or None
        The legend (of the first axes) if one was drawn.
    """

    figure: Figure
    axes: tuple[Axes, ...]
    artists: dict[str, list[Artist]] = field(default_factory=dict)
    legend: Legend | None = None

    def __iter__(self) -> Iterator[Artist]:
        for group in self.artists.values():
            yield from group

    def __len__(self) -> int:
        return sum(len(group) for group in self.artists.values())


# -- helpers -------------------------------------------------------------------------------


def _new_figure(figsize: tuple[float, float]) -> Figure:
    """Create a figure outside pyplot (no backend selection, nothing to close)."""
    return Figure(figsize=figsize, layout="constrained")


def _axes_or_new(ax: Axes | None, figsize: tuple[float, float]) -> Axes:
    if ax is None:
        return _new_figure(figsize).add_subplot()
    if not isinstance(ax, Axes):
        raise ValidationError(f"ax must be a matplotlib Axes or None, got {ax!r}")
    return ax


def _figure_of(ax: Axes) -> Figure:
    """Return the top-level figure of ``ax`` (through any subfigures)."""
    fig: Any = ax.figure
    while fig is not None and not isinstance(fig, Figure):
        fig = getattr(fig, "figure", None)
    if fig is None:  # pragma: no cover - an Axes in use always has a figure
        raise ValidationError("the axes do not belong to a figure")
    return fig


def _sector_color(m: int) -> str:
    return SECTOR_COLORS[m % len(SECTOR_COLORS)]


@dataclass(frozen=True)
class _EGPData:
    exists: bool
    start: float
    widths: NDArray[np.float64]
    pursuers: NDArray[np.intp]
    reason: str

    @property
    def boundaries(self) -> NDArray[np.float64]:
        return self.start + np.concatenate([[0.0], np.cumsum(self.widths[:-1])])


def _egp_data(egp: EGP | Mapping[str, Any]) -> _EGPData:
    """Read and check the fields of an :class:`EGP` or of its ``to_dict()`` form."""
    if isinstance(egp, Mapping):
        get = egp.get
    else:

        def get(key: str, default: Any = None) -> Any:
            return getattr(egp, key, default)

    exists = bool(get("exists", False))
    reason = str(get("reason", "") or "")
    if not exists:
        return _EGPData(False, math.nan, np.zeros(0), np.zeros(0, dtype=np.intp), reason)
    try:
        start = float(get("start", math.nan))
        widths = np.asarray(get("widths"), dtype=float).reshape(-1)
        pursuers = np.asarray(get("pursuers"), dtype=np.intp).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"egp: malformed partition {egp!r}: {exc}") from exc
    if not math.isfinite(start) or widths.size == 0 or not np.all(np.isfinite(widths)):
        raise ValidationError(f"egp: start and widths must be finite, got {egp!r}")
    if pursuers.size != widths.size:
        raise ValidationError(
            f"egp: {widths.size} widths but {pursuers.size} chosen pursuers in {egp!r}"
        )
    return _EGPData(True, start, widths, pursuers, reason)


def _partition_at_start(
    info: Mapping[str, Any], egp_info: Mapping[str, Any]
) -> tuple[_EGPData, str]:
    """The partition the guardians hold at ``t = 0``, and its legend label.

    egp-tmpc records the partition it holds its guardians in as ``info["partition"]``
    (``start``, ``widths``; the centred boundaries of
    :func:`~encircle.partition.centred_partition` by default, the one in force at
    ``t = 0`` even when it re-partitions later), next to the EGP of Algorithm 1
    (``info["egp"]``), whose boundaries may differ. That partition is the one returned
    when present, else the EGP's.

    Parameters
    ----------
    info : mapping
        The episode's ``info``.
    egp_info : mapping
        ``info["egp"]``, an EGP that exists.

    Returns
    -------
    _EGPData
        The partition (guardians: ``info["guardians"]``, else the EGP's pursuers).
    str
        ``"EGP sector boundaries (t = 0)"`` when the partition drawn is the EGP's,
        ``"partition held (centred EGP, t = 0)"`` when its boundaries differ.

    Raises
    ------
    ValidationError
        If the EGP or the recorded partition is malformed.
    """
    egp = _egp_data(egp_info)
    held = info.get("partition")
    if not isinstance(held, Mapping):
        return egp, "EGP sector boundaries (t = 0)"
    guardians = info.get("guardians", egp_info.get("pursuers"))
    part = _egp_data(
        {
            "exists": True,
            "start": held.get("start"),
            "widths": held.get("widths"),
            "pursuers": guardians,
        }
    )
    if same_partition(held, egp_info):
        return part, "EGP sector boundaries (t = 0)"
    return part, "partition held (centred EGP, t = 0)"


def _shorten_reason(reason: str, width: int = 60) -> str:
    """Cut a no-EGP reason to its gist (the part before the details), in two lines."""
    head = reason.split(":", 1)[0].strip() or "no reason given"
    return "\n".join(textwrap.wrap(textwrap.shorten(head, width=2 * width), width=width))


def _draw_sectors(
    ax: Axes,
    origin: NDArray[np.float64],
    egp: _EGPData,
    radius: float,
    *,
    autoscale: bool,
    label: str,
    width_labels_avoid: NDArray[np.float64] | None = None,
) -> list[Artist]:
    """Draw boundary rays (colour of the sector they start) and faint sector wedges.

    With ``width_labels_avoid`` (points, e.g. the pursuers), each sector is labelled with
    its width, at ``0.9 * radius``, at the most central angle inside the sector that keeps
    clear of those points.
    """
    drawn: list[Artist] = []
    bounds = egp.boundaries
    for m, (phi, width) in enumerate(zip(bounds, egp.widths, strict=True)):
        color = _sector_color(m)
        theta1 = math.degrees(float(phi))
        wedge = Wedge(
            (float(origin[0]), float(origin[1])),
            radius,
            theta1,
            theta1 + math.degrees(float(width)),
            facecolor=color,
            edgecolor="none",
            alpha=0.07,
            zorder=0.5,
        )
        if autoscale:
            ax.add_patch(wedge)
        else:  # add_artist: drawn and clipped like a patch, but left out of autoscaling
            ax.add_artist(wedge)
        drawn.append(wedge)
        end = origin + radius * np.array([math.cos(phi), math.sin(phi)])
        ray = Line2D(
            [origin[0], end[0]],
            [origin[1], end[1]],
            color=color,
            lw=1.6,
            zorder=1,
            label=label if m == 0 else "_nolegend_",
        )
        if autoscale:
            ax.add_line(ray)
        else:
            ax.add_artist(ray)
        drawn.append(ray)
        if width_labels_avoid is not None:
            cand = float(phi) + float(width) * np.linspace(0.2, 0.8, 13)
            spots = origin + 0.9 * radius * np.column_stack([np.cos(cand), np.sin(cand)])
            if width_labels_avoid.size:
                gap = np.linalg.norm(spots[:, None, :] - width_labels_avoid[None], axis=2)
                # clearance beyond 0.3 * radius is enough; among enough, the most central
                clear = np.minimum(gap.min(axis=1), 0.3 * radius)
                ok = clear >= clear.max() * (1.0 - 1e-9)
                pos = spots[int(np.argmin(np.where(ok, np.abs(cand - cand[6]), np.inf)))]
            else:
                pos = spots[6]
            text = ax.text(
                float(pos[0]),
                float(pos[1]),
                f"$\\theta_{m}$ = {math.degrees(float(width)):.1f}°",
                color=color,
                ha="center",
                va="center",
                fontsize=8,
                fontweight="bold",
                zorder=4,
            )
            drawn.append(text)
    return drawn


def _outward(direction: NDArray[np.float64], points: float = 8.0) -> dict[str, Any]:
    """Annotation placement ``points`` away from a marker, along ``direction``."""
    n = float(np.hypot(direction[0], direction[1]))
    ux, uy = (direction / n) if n > 0 else (math.sqrt(0.5), math.sqrt(0.5))
    return {
        "xytext": (points * ux, points * uy),
        "textcoords": "offset points",
        "ha": "left" if ux > 0.3 else ("right" if ux < -0.3 else "center"),
        "va": "bottom" if uy > 0.3 else ("top" if uy < -0.3 else "center"),
    }


def _in_legend(artist: Artist) -> bool:
    label = str(artist.get_label() or "")
    return bool(label) and not label.startswith("_")


def _pursuer_style(
    i: int, roles: set[int], guardians: set[int], chasers: set[int]
) -> tuple[str, str, str]:
    """Legend group, colour and line style of pursuer ``i``'s path."""
    if roles and i in chasers:
        return "chasers", CHASER_COLOR, "--"
    if roles and i in guardians:
        return "guardians", PURSUER_COLOR, "-"
    return "pursuers", PURSUER_COLOR, "-"


@functools.lru_cache(maxsize=8)
def _font_charmap(paths: tuple[str, ...]) -> frozenset[int]:
    """The code points that at least one of the font files ``paths`` has a glyph for."""
    points: set[int] = set()
    for path in paths:
        try:
            points.update(FT2Font(path).get_charmap())
        except (OSError, RuntimeError):  # pragma: no cover - an unreadable font file
            continue
    return frozenset(points)


def displayable(text: str, replacement: str = "?") -> str:
    """Replace the characters the default font cannot draw (e.g. emoji) by ``replacement``.

    Matplotlib warns (``UserWarning: Glyph ... missing from font(s)``) for every such
    character it draws; titles built from free text (a scenario's name) pass through
    here so a figure of a scenario named ``"snö☃ 🐍"`` draws ``"snö☃ ?"`` (with DejaVu Sans,
    matplotlib's own font; which glyphs exist depends on the font) and warns not.

    Parameters
    ----------
    text : str
        The text to draw.
    replacement : str
        What a missing glyph becomes.

    Returns
    -------
    str
        ``text`` with every character that none of the fonts matplotlib would use for the
        default font properties has, except whitespace, replaced.
    """
    prop = FontProperties()
    finder = getattr(font_manager.fontManager, "_find_fonts_by_props", None)
    paths = (
        tuple(str(p) for p in finder(prop))
        if finder is not None
        else (font_manager.findfont(prop),)
    )
    have = _font_charmap(paths)
    return "".join(c if c.isspace() or ord(c) in have else replacement for c in text)


def _hull_patch(points: NDArray[np.float64], **style: Any) -> Polygon | None:
    hull = convex_hull(points)
    if hull.shape[0] < 2:
        return None
    return Polygon(hull, closed=True, fill=False, **style)


# -- public plots --------------------------------------------------------------------------


def plot_trajectories(
    episode: Episode,
    ax: Axes | None = None,
    *,
    show_hull_every: int | None = None,
    show_sectors: bool = True,
    velocity_stamps: int = 5,
) -> PlotArtists:
    """Plot the paths of an episode, in the style of the paper's simulation snapshots.

    Pursuer paths are red (starts marked with hollow squares, final positions with filled
    ones, each start labelled ``P<i>``), the evader's path blue (hollow circle at the start,
    filled at the end), the convex hull of the pursuers' final positions a brown polygon,
    and the capture disk (radius ``r_c`` around the evader at capture) dashed black. For an
    egp-tmpc episode (``episode.info["egp"]`` with ``exists``), the sector boundary rays
    of the partition the guardians are held in at ``t = 0`` are drawn from the evader's
    initial position (coloured as in Fig. "ERP"): ``info["partition"]`` when the episode
    records it (egp-tmpc's centred boundaries, which the run summary prints and the HTML
    viewer draws; labelled "partition held (centred EGP, t = 0)" when they differ from the
    EGP's), else the EGP's own (labelled "EGP sector boundaries (t = 0)"). Guardians
    (solid) are told apart from chasers (dashed) in the legend.

    Up to :data:`LABEL_LIMIT` (30) pursuers, each path is its own line and each start is
    labelled ``P<i>``. Above it the paths of each role are one
    :class:`~matplotlib.collections.LineCollection` (thinner lines, smaller markers, no
    ``P<i>`` labels), in the legend as ``"pursuers (N)"`` (or ``"guardians (G)"`` and
    ``"chasers (C)"``), so 100,000 pursuers plot in seconds. Title text the font cannot
    draw (e.g. an emoji in the scenario's name) is replaced by ``?`` (:func:`displayable`).

    Parameters
    ----------
    episode : Episode
        A simulated or loaded episode.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into; a new figure is created when None.
    show_hull_every : int, optional
        Also draw the pursuers' hull every this many steps (faded, from ``t = 0``), like
        the paper's snapshots.
    show_sectors : bool
        Draw the sectors (the partition held at ``t = 0``) when the episode has an EGP.
    velocity_stamps : int
        Double-integrator episodes only (``episode.pursuer_velocities`` not None): the
        number of time stamps, evenly spaced from ``t = 0`` to the last step, at which
        every pursuer's velocity is drawn as an arrow (one
        :class:`~matplotlib.quiver.Quiver` per stamp; lengths scaled by a common gain
        named in the legend) and, for an egp-tmpc episode with tube facts
        (``info["tube"]["position_extent"]``), the tube around each guardian (module
        docstring). 0 draws neither.

    Returns
    -------
    PlotArtists
        Roles ``"pursuers"`` (one line per pursuer, or one collection per role above
        :data:`LABEL_LIMIT`, then the start and final markers), ``"evader"``, ``"hull"``,
        ``"hull_history"``, ``"capture"``, ``"sectors"``, ``"labels"`` (empty above
        :data:`LABEL_LIMIT` pursuers); a double-integrator episode adds ``"velocities"``
        (the quivers) and ``"tube"`` (the extent patches, empty without tube facts).
    """
    if show_hull_every is not None and (
        isinstance(show_hull_every, bool)
        or not isinstance(show_hull_every, (int, np.integer))
        or show_hull_every < 1
    ):
        raise ValidationError(f"show_hull_every must be a positive int, got {show_hull_every!r}")
    if (
        isinstance(velocity_stamps, bool)
        or not isinstance(velocity_stamps, (int, np.integer))
        or velocity_stamps < 0
    ):
        raise ValidationError(f"velocity_stamps must be an int >= 0, got {velocity_stamps!r}")
    ax = _axes_or_new(ax, (7.0, 7.0))
    P = np.asarray(episode.pursuers, dtype=float)
    E = np.asarray(episode.evader, dtype=float)
    N = P.shape[1]
    info = episode.info or {}
    guardians = {int(i) for i in info.get("guardians", [])}
    chasers = {int(i) for i in info.get("chasers", [])}
    roles = guardians or chasers
    out: dict[str, list[Artist]] = {
        k: [] for k in ("sectors", "hull_history", "hull", "pursuers", "evader", "capture")
    }
    out["labels"] = []

    # sectors first, below everything; they do not take part in autoscaling
    egp_info = info.get("egp")
    if show_sectors and isinstance(egp_info, Mapping) and egp_info.get("exists"):
        egp, sectors_label = _partition_at_start(info, egp_info)
        origin = np.asarray(egp_info.get("evader", E[0]), dtype=float).reshape(2)
        extent = float(np.max(np.abs(np.concatenate([P.reshape(-1, 2), E]) - origin)))
        out["sectors"] = _draw_sectors(
            ax,
            origin,
            egp,
            3.0 * max(extent, 1.0),
            autoscale=False,
            label=sectors_label,
        )

    if show_hull_every is not None:
        steps = range(0, P.shape[0] - 1, int(show_hull_every))
        for k, t in enumerate(steps):
            patch = _hull_patch(
                P[t],
                edgecolor=HULL_COLOR,
                lw=0.8,
                alpha=0.25 + 0.35 * k / max(len(steps) - 1, 1),
                ls="-",
                zorder=1.5,
                label=f"hull every {show_hull_every} steps" if k == 0 else "_nolegend_",
            )
            if patch is not None:
                ax.add_patch(patch)
                out["hull_history"].append(patch)

    final = _hull_patch(
        P[-1], edgecolor=HULL_COLOR, lw=2.0, zorder=2, label="pursuers' hull (final)"
    )
    if final is not None:
        ax.add_patch(final)
        out["hull"].append(final)

    if N <= LABEL_LIMIT:
        labelled: set[str] = set()
        for i in range(N):
            name, color, ls = _pursuer_style(i, roles, guardians, chasers)
            label = name if name not in labelled else "_nolegend_"
            labelled.add(name)
            (path,) = ax.plot(
                P[:, i, 0], P[:, i, 1], color=color, ls=ls, lw=1.4, zorder=3, label=label
            )
            out["pursuers"].append(path)
            out["labels"].append(
                ax.annotate(
                    f"P{i}",
                    (float(P[0, i, 0]), float(P[0, i, 1])),
                    **_outward(P[0, i] - E[0]),
                    fontsize=9,
                    color=PURSUER_COLOR,
                    zorder=5,
                )
            )
    else:
        # many pursuers: one collection per role, no per-pursuer labels (scales to 1e5+)
        groups: dict[str, list[int]] = {}
        for i in range(N):
            groups.setdefault(_pursuer_style(i, roles, guardians, chasers)[0], []).append(i)
        for name in ("guardians", "chasers", "pursuers"):
            idx = groups.get(name)
            if not idx:
                continue
            _, color, ls = _pursuer_style(idx[0], roles, guardians, chasers)
            # one path, the pursuers' paths separated by NaN rows (a break in the line):
            # one Path object instead of one per pursuer
            T1 = P.shape[0]
            joined = np.full((len(idx), T1 + 1, 2), np.nan)
            joined[:, :T1] = np.transpose(P[:, idx, :], (1, 0, 2))
            coll = LineCollection(
                [joined.reshape(-1, 2)[:-1]],
                colors=color,
                linestyles=ls,
                linewidths=0.8,
                zorder=3.2 if name == "guardians" else 3,  # the few guardians on top
                label=f"{name} ({len(idx)})",
            )
            ax.add_collection(coll, autolim=True)
            out["pursuers"].append(coll)
    marker_size = 7.0 if N <= LABEL_LIMIT else 3.0
    (p_start,) = ax.plot(
        P[0, :, 0],
        P[0, :, 1],
        "s",
        mfc="white",
        mec=PURSUER_COLOR,
        mew=1.5 if N <= LABEL_LIMIT else 0.8,
        ms=marker_size,
        zorder=4,
        ls="none",
        label="pursuer start",
    )
    (p_end,) = ax.plot(
        P[-1, :, 0],
        P[-1, :, 1],
        "s",
        color=PURSUER_COLOR,
        ms=marker_size,
        zorder=4,
        ls="none",
        label="pursuer final",
    )
    out["pursuers"] += [p_start, p_end]

    (e_path,) = ax.plot(E[:, 0], E[:, 1], color=EVADER_COLOR, lw=1.8, zorder=3, label="evader")
    (e_start,) = ax.plot(
        E[0, 0],
        E[0, 1],
        "o",
        mfc="white",
        mec=EVADER_COLOR,
        mew=1.5,
        ms=8,
        zorder=4,
        ls="none",
        label="evader start",
    )
    (e_end,) = ax.plot(
        E[-1, 0],
        E[-1, 1],
        "o",
        color=EVADER_COLOR,
        ms=8,
        zorder=4,
        ls="none",
        label="evader final",
    )
    out["evader"] += [e_path, e_start, e_end]

    if episode.captured and episode.capture_step is not None:
        t = int(episode.capture_step)
        disk = Circle(
            (float(E[t, 0]), float(E[t, 1])),
            float(episode.scenario.capture_radius),
            fill=False,
            ls="--",
            lw=1.2,
            edgecolor="black",
            zorder=4,
            label=f"capture (t = {t})",
        )
        ax.add_patch(disk)
        out["capture"].append(disk)

    order: tuple[str, ...] = ("pursuers", "evader", "hull", "hull_history", "sectors", "capture")
    V = episode.pursuer_velocities
    proxies: list[Artist] = []
    if V is not None and velocity_stamps > 0:
        out["velocities"], out["tube"], proxies = _draw_double_integrator(
            ax, episode, P, np.asarray(V, dtype=float), int(velocity_stamps), guardians
        )
        order = (*order, "tube")

    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.margins(0.06)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.set_title(_episode_title(episode), fontsize=10)
    handles = [a for role in order for a in out[role] if _in_legend(a)] + proxies
    legend = ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.09),
        ncol=3,
        fontsize=8,
        frameon=False,
    )
    return PlotArtists(_figure_of(ax), (ax,), out, legend)


def _stamps(T: int, count: int) -> list[int]:
    """``count`` steps evenly spaced in ``[0, T]`` (distinct, increasing)."""
    return sorted({round(float(x)) for x in np.linspace(0.0, float(T), max(int(count), 1))})


def _extent_patch(centre: NDArray[np.float64], radius: float, norm: str, **style: Any) -> Patch:
    """The ball of ``radius`` around ``centre`` in ``norm``: a square or a disk."""
    c = (float(centre[0]), float(centre[1]))
    if norm == "inf":
        return Rectangle((c[0] - radius, c[1] - radius), 2.0 * radius, 2.0 * radius, **style)
    return Circle(c, radius, **style)


def _draw_double_integrator(
    ax: Axes,
    episode: Episode,
    P: NDArray[np.float64],
    V: NDArray[np.float64],
    count: int,
    guardians: set[int],
) -> tuple[list[Artist], list[Artist], list[Artist]]:
    """Velocity arrows at ``count`` stamps and egp-tmpc's tube (module docstring)."""
    T = P.shape[0] - 1
    stamps = _stamps(min(T, V.shape[0] - 1), count)
    extent = float(np.max(np.ptp(P.reshape(-1, 2), axis=0))) if P.size else 1.0
    fastest = float(np.max(np.hypot(V[..., 0], V[..., 1]))) if V.size else 0.0
    # a common gain: the fastest arrow is 8% of the plot's extent
    gain = 0.08 * max(extent, 1.0) / fastest if fastest > 0 else 1.0
    arrows: list[Artist] = []
    for t in stamps:
        q: Quiver = ax.quiver(
            P[t, :, 0],
            P[t, :, 1],
            gain * V[t, :, 0],
            gain * V[t, :, 1],
            angles="xy",
            scale_units="xy",
            scale=1.0,
            width=0.004,
            color="#444444",
            zorder=4.5,
            label=f"_velocity at t = {t}",  # the legend shows a proxy (quivers have no handler)
        )
        arrows.append(q)
    proxies: list[Artist] = [
        Line2D(
            [],
            [],
            color="#444444",
            marker=r"$\rightarrow$",
            ms=10,
            ls="none",
            label=f"velocity x {gain:.3g} at t = {', '.join(str(s) for s in stamps)}",
        )
    ]
    tubes: list[Artist] = []
    tube = (episode.info or {}).get("tube")
    if not (isinstance(tube, Mapping) and "position_extent" in tube and guardians):
        return arrows, tubes, proxies
    radius = float(tube["position_extent"])
    norm = str(episode.scenario.norm)
    order = sorted(guardians)
    nominal = tube.get("nominal")
    Z: NDArray[np.float64] | None = None
    if nominal is not None:
        Z = np.asarray(nominal, dtype=float)
        if Z.ndim != 3 or Z.shape[1] != len(order) or Z.shape[2] != 2:
            Z = None  # not the recorded layout: fall back to the real positions
    if Z is not None:
        label = f"tube: RPI position extent {radius:.3g} around the nominal z_0"
    else:
        label = (
            f"tube: RPI position extent {radius:.3g} around the real position "
            "(nominal not recorded)"
        )
    first = True
    for t in stamps:
        for j, i in enumerate(order):
            if Z is not None:
                if t >= Z.shape[0]:
                    continue
                centre = Z[t, j]
            else:
                centre = P[t, i]
            patch = _extent_patch(
                centre,
                radius,
                norm,
                facecolor=PURSUER_COLOR,
                edgecolor=PURSUER_COLOR,
                alpha=0.18,
                lw=0.8,
                zorder=2.5,
                label=label if first else "_nolegend_",
            )
            first = False
            ax.add_patch(patch)
            tubes.append(patch)
    return arrows, tubes, proxies


def _episode_title(episode: Episode) -> str:
    cap = (
        f"captured at step {episode.capture_step}"
        if episode.captured
        else f"not captured in {episode.steps} steps"
    )
    enc = (
        "encirclement kept"
        if episode.encirclement_kept
        else f"encirclement lost at step {episode.first_violation}"
    )
    return (
        f"{displayable(episode.scenario.name)}: {episode.strategy} vs {episode.evader_policy} "
        f"(seed {episode.seed})\n{cap}; {enc}"
    )


def plot_partition(
    pursuers: ArrayLike,
    evader: ArrayLike,
    egp: EGP | Mapping[str, Any],
    ax: Axes | None = None,
) -> PlotArtists:
    """Plot an angle-based partition around the evader, as in the paper's Fig. "ERP".

    Pursuers are red circles (the chosen one of each sector filled and ringed in its
    sector's colour), the evader a blue star, and each sector's start ray and a faint wedge
    are drawn in the sector's colour with its width. Each pursuer is labelled ``P<i>`` up to
    :data:`LABEL_LIMIT` pursuers, only the chosen ones above it. When ``egp.exists`` is False the
    configuration is shown with the largest angular gap between pursuers shaded, and the
    (shortened) reason is the title.

    Parameters
    ----------
    pursuers : array_like, shape (N, 2)
        Pursuer positions the EGP was computed from.
    evader : array_like, shape (2,)
        Evader position.
    egp : EGP or mapping
        Result of :func:`~encircle.partition.find_egp`, or its ``to_dict()`` form (as
        stored in an egp-tmpc episode's ``info["egp"]``).
    ax : matplotlib.axes.Axes, optional
        Axes to draw into; a new figure is created when None.

    Returns
    -------
    PlotArtists
        Roles ``"pursuers"``, ``"chosen"``, ``"evader"``, ``"sectors"``, ``"gap"``,
        ``"labels"``.
    """
    P = np.asarray(pursuers, dtype=float)
    e = np.asarray(evader, dtype=float)
    if P.ndim != 2 or P.shape[1] != 2 or P.shape[0] == 0:
        raise ValidationError(f"pursuers must have shape (N, 2), got {P.shape}")
    if e.shape != (2,):
        raise ValidationError(f"evader must have shape (2,), got {e.shape}")
    data = _egp_data(egp)
    if data.exists and (np.any(data.pursuers < 0) or np.any(data.pursuers >= P.shape[0])):
        raise ValidationError(
            f"egp chooses pursuers {data.pursuers.tolist()} but only {P.shape[0]} are given"
        )
    ax = _axes_or_new(ax, (6.0, 6.0))
    out: dict[str, list[Artist]] = {
        k: [] for k in ("sectors", "gap", "pursuers", "chosen", "evader", "labels")
    }
    d = P - e
    dist = np.hypot(d[:, 0], d[:, 1])
    radius = 1.2 * float(dist.max()) if float(dist.max()) > 0 else 1.0

    if data.exists:
        out["sectors"] = _draw_sectors(
            ax, e, data, radius, autoscale=True, label="sector boundaries", width_labels_avoid=P
        )
        M = data.widths.size
        title = (
            f"EGP: {M} sectors, start {math.degrees(data.start) % 360:.1f}°\n"
            "widths " + ", ".join(f"{math.degrees(w):.1f}°" for w in data.widths)
        )
    else:
        away = dist > 0
        if np.count_nonzero(away) >= 1:
            a = np.sort(np.mod(np.arctan2(d[away, 1], d[away, 0]), 2 * math.pi))
            gaps = np.diff(np.concatenate([a, a[:1] + 2 * math.pi]))
            k = int(np.argmax(gaps))
            wedge = Wedge(
                (float(e[0]), float(e[1])),
                radius,
                math.degrees(float(a[k])),
                math.degrees(float(a[k] + gaps[k])),
                facecolor="0.5",
                edgecolor="none",
                alpha=0.18,
                zorder=0.5,
                label=f"largest angular gap ({math.degrees(float(gaps[k])):.1f}°)",
            )
            ax.add_patch(wedge)
            out["gap"].append(wedge)
        for j in np.flatnonzero(away):
            end = e + radius * d[j] / dist[j]
            (ray,) = ax.plot([e[0], end[0]], [e[1], end[1]], color="0.6", lw=0.8, ls=":", zorder=1)
            out["gap"].append(ray)
        title = "no EGP: " + _shorten_reason(data.reason)

    chosen = set(int(i) for i in data.pursuers)
    (pts,) = ax.plot(
        P[:, 0],
        P[:, 1],
        "o",
        mfc="white",
        mec=PURSUER_COLOR,
        mew=1.5,
        ms=8,
        ls="none",
        zorder=3,
        label="pursuers",
    )
    out["pursuers"].append(pts)
    for m, chosen_i in enumerate(data.pursuers):
        (ring,) = ax.plot(
            P[chosen_i, 0],
            P[chosen_i, 1],
            "o",
            color=PURSUER_COLOR,
            ms=8,
            mec=_sector_color(m),
            mew=2.5,
            ls="none",
            zorder=4,
            label="chosen pursuer of a sector" if m == 0 else "_nolegend_",
        )
        out["chosen"].append(ring)
    # every pursuer labelled up to LABEL_LIMIT; above it only the chosen ones
    named = range(P.shape[0]) if P.shape[0] <= LABEL_LIMIT else sorted(chosen)
    for i in named:
        out["labels"].append(
            ax.annotate(
                f"P{i}",
                (float(P[i, 0]), float(P[i, 1])),
                **_outward(d[i]),
                fontsize=9,
                color=PURSUER_COLOR,
                fontweight="bold" if i in chosen else "normal",
                zorder=5,
            )
        )
    (star,) = ax.plot(
        e[0], e[1], "*", color=EVADER_COLOR, ms=15, ls="none", zorder=5, label="evader"
    )
    out["evader"].append(star)

    ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.05)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.set_title(title, fontsize=10)
    legend = ax.legend(
        loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, fontsize=8, frameon=False
    )
    return PlotArtists(_figure_of(ax), (ax,), out, legend)


def plot_metrics(episode: Episode, axes: Sequence[Axes] | None = None) -> PlotArtists:
    """Plot the encirclement and capture metrics over time (the paper's Fig. "comparison").

    Top panel: the hull margin (signed distance from the evader to the boundary of the
    pursuers' convex hull, negative outside; Definition 1) with a dashed zero line and the
    first violation marked. Bottom panel: the distance to the nearest pursuer with the
    capture radius ``r_c`` dashed (Definition 2) and the capture step marked.

    Parameters
    ----------
    episode : Episode
        A simulated or loaded episode.
    axes : sequence of two matplotlib.axes.Axes, optional
        Axes for the two panels; a new figure is created when None.

    Returns
    -------
    PlotArtists
        Roles ``"hull_margin"``, ``"nearest_distance"``, ``"references"``, ``"events"``.
    """
    if axes is None:
        fig = _new_figure((7.0, 5.0))
        top = fig.add_subplot(2, 1, 1)
        bottom = fig.add_subplot(2, 1, 2, sharex=top)
    else:
        axs = list(axes)
        if len(axs) != 2 or not all(isinstance(a, Axes) for a in axs):
            raise ValidationError(f"axes must be two matplotlib Axes, got {axes!r}")
        top, bottom = axs
    t = np.arange(episode.hull_margin.shape[0])
    out: dict[str, list[Artist]] = {
        k: [] for k in ("hull_margin", "nearest_distance", "references", "events")
    }

    # a one-frame episode (captured at step 0) has a point, not a line: mark it
    single: dict[str, Any] = {"marker": "o", "ms": 5} if t.size == 1 else {}
    (margin,) = top.plot(
        t, episode.hull_margin, color=HULL_COLOR, lw=1.6, label="hull margin", **single
    )
    out["hull_margin"].append(margin)
    outside = np.asarray(episode.hull_margin) < 0
    if np.any(outside):
        out["hull_margin"].append(
            top.fill_between(
                t,
                episode.hull_margin,
                0.0,
                where=outside,
                color=PURSUER_COLOR,
                alpha=0.15,
                lw=0,
                label="evader outside the hull",
            )
        )
    out["references"].append(top.axhline(0.0, color="black", ls="--", lw=1.0, label="zero"))
    fv = episode.first_violation
    if fv is not None:
        out["events"].append(
            top.axvline(
                fv, color=PURSUER_COLOR, ls=":", lw=1.2, label=f"encirclement lost (t = {fv})"
            )
        )
    top.set_ylabel("hull margin")
    top.set_title("encirclement: distance from evader to hull boundary (< 0: outside)", fontsize=9)

    (near,) = bottom.plot(
        t, episode.nearest_distance, color=EVADER_COLOR, lw=1.6, label="nearest pursuer", **single
    )
    out["nearest_distance"].append(near)
    r_c = float(episode.scenario.capture_radius)
    out["references"].append(
        bottom.axhline(r_c, color="black", ls="--", lw=1.0, label=f"capture radius $r_c$ = {r_c:g}")
    )
    if episode.captured and episode.capture_step is not None:
        k = int(episode.capture_step)
        (cap,) = bottom.plot(
            k,
            episode.nearest_distance[k],
            "x",
            color="black",
            ms=8,
            mew=2,
            ls="none",
            label=f"captured (t = {k})",
        )
        out["events"].append(cap)
    bottom.set_ylabel("distance")
    bottom.set_xlabel("step t")
    if t.size == 1:  # whole steps around the only frame, not fractional ticks
        bottom.set_xlim(-1.0, 1.0)
        bottom.set_xticks([-1, 0, 1])
    bottom.set_title("capture: distance from evader to nearest pursuer", fontsize=9)
    for a in (top, bottom):
        a.grid(True, lw=0.4, alpha=0.5)
        a.legend(loc="best", fontsize=8)
    return PlotArtists(_figure_of(top), (top, bottom), out, top.get_legend())


def plot_episode(
    episode: Episode,
    fig: Figure | None = None,
    *,
    show_hull_every: int | None = None,
) -> PlotArtists:
    """Trajectories (left) and metrics (right, two panels) of one episode in one figure.

    Parameters
    ----------
    episode : Episode
        A simulated or loaded episode.
    fig : matplotlib.figure.Figure, optional
        An empty figure to draw into; a new one is created when None.
    show_hull_every : int, optional
        Passed to :func:`plot_trajectories`.

    Returns
    -------
    PlotArtists
        Three axes (trajectories, hull margin, nearest distance) and the roles of
        :func:`plot_trajectories` and :func:`plot_metrics`.
    """
    if fig is None:
        fig = _new_figure((13.0, 7.0))
    elif not isinstance(fig, Figure):
        raise ValidationError(f"fig must be a matplotlib Figure or None, got {fig!r}")
    grid = fig.add_gridspec(2, 2, width_ratios=(1.15, 1.0))
    ax_traj = fig.add_subplot(grid[:, 0])
    ax_top = fig.add_subplot(grid[0, 1])
    ax_bottom = fig.add_subplot(grid[1, 1], sharex=ax_top)
    traj = plot_trajectories(episode, ax_traj, show_hull_every=show_hull_every)
    metrics = plot_metrics(episode, (ax_top, ax_bottom))
    return PlotArtists(
        fig,
        (ax_traj, ax_top, ax_bottom),
        {**traj.artists, **metrics.artists},
        traj.legend,
    )


def save_figure(
    fig: Figure,
    path_stem: str | Path,
    formats: str | Sequence[str] = ("png",),
    dpi: int = 200,
) -> list[Path]:
    """Write a figure once per format, as ``<path_stem>.<format>``.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (e.g. ``plot_trajectories(ep).figure``).
    path_stem : str or Path
        Output path without suffix; a suffix that is one of :data:`SAVE_FORMATS` is
        dropped (``"a/b.png"`` and ``"a/b"`` both write ``a/b.png``). Missing parent
        directories are created.
    formats : str or sequence of str
        Any of ``"png"``, ``"pdf"``, ``"svg"``.
    dpi : int
        Resolution of raster output.

    Returns
    -------
    list of Path
        The files written, in the order of ``formats``.

    Raises
    ------
    ValidationError
        An unknown format, no formats, or a non-positive ``dpi``.
    OSError
        A file cannot be written.
    """
    if not isinstance(fig, Figure):
        raise ValidationError(f"fig must be a matplotlib Figure, got {fig!r}")
    fmts = [formats] if isinstance(formats, str) else list(formats)
    fmts = [str(f).lower().lstrip(".") for f in fmts]
    if not fmts:
        raise ValidationError("formats must name at least one format")
    unknown = [f for f in fmts if f not in SAVE_FORMATS]
    if unknown:
        raise ValidationError(
            f"unknown figure format(s) {unknown}; supported: {list(SAVE_FORMATS)}"
        )
    if isinstance(dpi, bool) or not isinstance(dpi, (int, np.integer)) or dpi <= 0:
        raise ValidationError(f"dpi must be a positive int, got {dpi!r}")
    stem = Path(path_stem)
    if stem.suffix.lower().lstrip(".") in SAVE_FORMATS:
        stem = stem.with_suffix("")
    stem.parent.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for fmt in fmts:
        path = stem.parent / f"{stem.name}.{fmt}"
        # No creation dates in vector output and a fixed salt for the SVG's element ids
        # (matplotlib draws them at random otherwise), so the same episode gives the same
        # bytes.
        metadata: dict[str, Any] = {"pdf": {"CreationDate": None}, "svg": {"Date": None}}.get(
            fmt, {}
        )
        import matplotlib as mpl

        with mpl.rc_context({"svg.hashsalt": "encircle"}):
            fig.savefig(path, format=fmt, dpi=int(dpi), metadata=metadata)
        written.append(path)
    return written
