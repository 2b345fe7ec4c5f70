"""The figures of the paper's Section V, recomputed: Fig. "ERP", the snapshots, the comparison.

Everything here follows *simulate first, plot after*: :func:`compute_figure_data` plays the
games (:func:`encircle.simulate.simulate`) and draws the random EGP configurations, and the
``fig_*`` functions read only the recorded :class:`~encircle.simulate.Episode` objects and
:class:`ERPCase` data. So a figure of an episode loaded from disk looks exactly like one of
a fresh episode. :func:`make_all_figures` does both steps and writes every figure
(``encircle figures --out DIR``).

The figures
-----------
``fig-erp``
    Fig. "ERP": 7 pursuers uniform in ``[-5, 5]^2`` (the paper prints the box as
    ``[-5,-5] x [-5,-5]``, read here as ``[-5, 5]^2``), the evader at the origin, and the
    EGP (Algorithm 1) with 4, 5 and 6 sectors in columns (a)-(c), three random draws each;
    column (d) shows draws for which no EGP exists (with any number of sectors from 4 to
    7). Pursuers red circles (each sector's chosen pursuer filled), evader a blue star,
    sector boundary rays coloured (:func:`encircle.viz.plot_partition`).
``fig-snapshots-<method>``
    Figs. "RMPC_sim", "vor_sim", "DC_sim": the paper scenario at several time instants
    (default ``t = 0, T/3, 2T/3, T``) for egp-tmpc, Voronoi and Direct Charge. Pursuers red
    squares, the evader a blue circle, *the polygon* (see below) in brown, green arrows for
    the pursuers' moves (and a blue one for the evader's), faint trails of the past.
``fig-comparison``
    Fig. "comparison": (a) the signed distance from the evader to the polygon's bottom
    boundary over time, one line per method, zero dashed; (b) the distance from the evader
    to the nearest pursuer, the capture radius dashed.

The polygon and its bottom boundary
-----------------------------------
The paper connects "the pursuers ... to form a polygon", and for its own method "only
these 4 pursuers" that keep the encirclement. Here **the polygon** at step ``t`` is the
convex hull of the guardians in force at ``t`` (``episode.info["guardians"]``, the EGP's
pursuer of each sector, changed only by the handovers of ``guardian_rule="farthest"``) for
an egp-tmpc episode, and of all pursuers otherwise (:func:`polygon_indices`).

The paper does not define "the polygon's bottom boundary". Here it is the polygon's
**lower chain**: the edges whose outward normal points downward (negative ``y``
component; in counter-clockwise order, the edges running in the ``+x`` direction). It is
the graph of a convex piecewise-linear function ``l_t(x)`` on the polygon's ``x`` range,
extended beyond it along its first and last edges. The plotted distance
(:func:`bottom_boundary_distance`) is the Euclidean distance from the evader to the lower
chain, **positive while the evader is on or above it** (``e_y >= l_t(e_x)``, the polygon's
side) **and negative once it is below** (it has escaped through the bottom boundary), as
the paper's caption asks. While the evader is inside the polygon, the downward ray from it
leaves the polygon through this chain. The distance is computed from Episode data only;
it is NaN for a polygon without a non-vertical edge (fewer than two distinct pursuers, or
all on one vertical line).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon
from matplotlib.text import Text
from numpy.typing import NDArray

from encircle.errors import ValidationError
from encircle.geometry import convex_hull
from encircle.metrics import (
    bottom_boundary_distance,
    bottom_boundary_escape,
    polygon_indices,
)
from encircle.viz.plots import (
    CHASER_COLOR,
    EVADER_COLOR,
    HULL_COLOR,
    PURSUER_COLOR,
    SAVE_FORMATS,
    PlotArtists,
    _figure_of,
    displayable,
    plot_partition,
    save_figure,
)

if TYPE_CHECKING:
    from encircle.episode import Episode
    from encircle.partition import EGP
    from encircle.scenario import Scenario

__all__ = [
    "METHODS",
    "METHOD_LABELS",
    "DEFAULT_EVADER",
    "DEFAULT_SEED",
    "ERPCase",
    "ERPGrid",
    "FigureData",
    "snapshot_times",
    "erp_cases",
    "fig_erp_grid",
    "fig_snapshots",
    "fig_comparison",
    "compute_figure_data",
    "figure_stems",
    "write_figures",
    "make_all_figures",
]

#: The three methods the paper compares, by registry name, in the paper's order.
METHODS: tuple[str, ...] = ("egp-tmpc", "voronoi", "direct-charge")

#: Display names of the methods (unknown names are shown as they are). ``egp-tmpc`` is
#: this library's form of Algorithm 2 (the first-step tube and the centred partition of
#: :class:`~encircle.strategies.EGPTubeMPC`); the paper's formulation (its QPs as written) is
#: ``egp-tmpc-paper``.
METHOD_LABELS: dict[str, str] = {
    "egp-tmpc": "EGP + tube MPC (Alg. 2, egp-tmpc)",
    "egp-tmpc-paper": "EGP + tube MPC (Alg. 2, egp-tmpc-paper)",
    "voronoi": "Voronoi partition",
    "direct-charge": "Direct Charge",
}

#: Line colours of the methods in Fig. "comparison" (colour-blind safe, and none of them
#: the agents' red and blue).
METHOD_COLORS: dict[str, str] = {
    "egp-tmpc": "#1b9e77",
    "voronoi": "#7570b3",
    "direct-charge": "#d95f02",
}
_OTHER_COLORS = ("#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666")

#: Evader of the figures. The paper does not state its evader. ``straight`` (full speed
#: straight down) runs at the bottom edge of the paper scenario's polygon, the boundary
#: whose distance the paper plots in Fig. "comparison" (a); the reproduction report
#: (:mod:`encircle.viz.reproduction`) runs every registered evader and says, from the
#: episodes, under which ones the paper's claim holds.
DEFAULT_EVADER = "straight"

#: Seed of the figures' episodes and of Fig. "ERP"'s random draws.
DEFAULT_SEED = 0

#: Colour of the pursuers' move arrows (the paper: "green arrows").
ARROW_COLOR = "#2ca02c"

#: Raster resolution of :func:`make_all_figures` (print quality).
PRINT_DPI = 300


# the polygon and its bottom boundary live in encircle.metrics


def snapshot_times(steps: int, count: int = 4) -> tuple[int, ...]:
    """Evenly spread time instants ``round(k * steps / (count - 1))``, ``k = 0 .. count-1``.

    Parameters
    ----------
    steps : int
        Steps played, ``T`` (the last state is at ``t = T``).
    count : int
        Number of instants (>= 2); fewer are returned when ``steps + 1 < count``.

    Returns
    -------
    tuple of int
        Increasing, distinct, from 0 to ``steps``.
    """
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
        raise ValidationError(f"steps must be an int >= 0, got {steps!r}")
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 2:
        raise ValidationError(f"count must be an int >= 2, got {count!r}")
    times = sorted({round(k * int(steps) / (count - 1)) for k in range(count)})
    return tuple(int(t) for t in times)


def _method_label(name: str) -> str:
    return METHOD_LABELS.get(name, name)


def _method_color(name: str, k: int) -> str:
    return METHOD_COLORS.get(name, _OTHER_COLORS[k % len(_OTHER_COLORS)])


# -- Fig. "ERP" ------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ERPCase:
    """One panel of Fig. "ERP": a random configuration and Algorithm 1's answer.

    Attributes
    ----------
    pursuers : ndarray, shape (N, 2)
        The drawn pursuer positions.
    evader : ndarray, shape (2,)
        The evader (the origin).
    sectors : int
        The number of sectors asked of Algorithm 1 (4 for the no-EGP column).
    egp : EGP
        Result of :func:`encircle.partition.find_egp` with ``sectors``.
    draw : int
        Index of the draw in the seeded stream (0-based): draws before it did not fit
        this column, or went to an earlier one.
    """

    pursuers: NDArray[np.float64]
    evader: NDArray[np.float64]
    sectors: int
    egp: EGP
    draw: int


@dataclass(frozen=True, eq=False)
class ERPGrid:
    """The panels of Fig. "ERP", column by column, and how they were drawn.

    Attributes
    ----------
    columns : tuple of tuple of ERPCase
        ``columns[c][r]``: column ``c`` ((a) 4, (b) 5, (c) 6 sectors, (d) no EGP), row
        ``r`` (the draw).
    sectors : tuple of int
        The sector counts of the EGP columns.
    seed : int
        Seed of the draws.
    draws : int
        Configurations drawn in total to fill the grid.
    half_width : float
        Pursuers were uniform in ``[-half_width, half_width]^2``.
    """

    columns: tuple[tuple[ERPCase, ...], ...]
    sectors: tuple[int, ...]
    seed: int
    draws: int
    half_width: float


def erp_cases(
    seed: int = DEFAULT_SEED,
    *,
    n_pursuers: int = 7,
    half_width: float = 5.0,
    sectors: Sequence[int] = (4, 5, 6),
    per_column: int = 3,
    max_draws: int = 100_000,
) -> ERPGrid:
    """Draw the configurations of Fig. "ERP" (the simulate-first half of the figure).

    Configurations of ``n_pursuers`` pursuers uniform in ``[-half_width, half_width]^2``
    with the evader at the origin are drawn one after another from
    ``numpy.random.default_rng(seed)``. Each draw goes to the first column that still
    needs one and fits it: an EGP column with ``M`` sectors takes a draw for which
    :func:`~encircle.partition.find_egp` with ``M`` finds an EGP; the last column takes a
    draw for which no EGP exists with any number of sectors from 4 to ``n_pursuers``.

    Parameters
    ----------
    seed : int
        Seed of the draws.
    n_pursuers : int
        Pursuers per configuration (the paper: 7).
    half_width : float
        Half the side of the box (the paper: 5).
    sectors : sequence of int
        Sector counts of the EGP columns (the paper: 4, 5, 6), each in ``[4, n_pursuers]``.
    per_column : int
        Draws per column (rows of the figure).
    max_draws : int
        Give up (``ValidationError``) after this many draws.

    Returns
    -------
    ERPGrid
    """
    from encircle.experiments.families import uniform_positions
    from encircle.partition import find_egp

    for name, value, low in (
        ("seed", seed, 0),
        ("n_pursuers", n_pursuers, 4),
        ("per_column", per_column, 1),
        ("max_draws", max_draws, 1),
    ):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValidationError(f"{name} must be an int >= {low}, got {value!r}")
    if not (isinstance(half_width, (int, float)) and math.isfinite(half_width) and half_width > 0):
        raise ValidationError(f"half_width must be a positive number, got {half_width!r}")
    ms = tuple(int(m) for m in sectors)
    if not ms or any(m < 4 or m > n_pursuers for m in ms):
        raise ValidationError(
            f"sectors must be counts in [4, n_pursuers={n_pursuers}], got {list(sectors)!r}"
        )
    rng = np.random.default_rng(int(seed))
    origin = np.zeros(2)
    columns: list[list[ERPCase]] = [[] for _ in range(len(ms) + 1)]
    draw = 0
    while any(len(c) < per_column for c in columns):
        if draw >= max_draws:
            raise ValidationError(
                f"max_draws={max_draws} draws did not fill the grid "
                f"({[len(c) for c in columns]} of {per_column} per column)"
            )
        P = uniform_positions(rng, int(n_pursuers), half_width)
        for c, m in enumerate(ms):
            if len(columns[c]) < per_column:
                egp = find_egp(P, origin, m)
                if egp.exists:
                    columns[c].append(ERPCase(P, origin, m, egp, draw))
                    break
        else:
            if len(columns[-1]) < per_column:
                attempts = [find_egp(P, origin, m) for m in range(4, int(n_pursuers) + 1)]
                if not any(a.exists for a in attempts):
                    columns[-1].append(ERPCase(P, origin, 4, attempts[0], draw))
        draw += 1
    return ERPGrid(tuple(tuple(c) for c in columns), ms, int(seed), draw, float(half_width))


def _axes_grid(
    axes: Any,
    rows: int,
    cols: int,
    figsize: tuple[float, float],
    what: str,
    *,
    share: bool = False,
) -> tuple[Figure, list[list[Axes]]]:
    if axes is None:
        fig = Figure(figsize=figsize, layout="constrained")
        grid = fig.subplots(rows, cols, squeeze=False, sharex=share, sharey=share)
        return fig, [list(r) for r in grid]
    arr = np.asarray(axes, dtype=object)
    if arr.ndim == 1 and rows == 1:
        arr = arr.reshape(1, -1)
    if arr.shape != (rows, cols) or not all(isinstance(a, Axes) for a in arr.flat):
        raise ValidationError(f"{what} must be a {rows} x {cols} grid of Axes, got {axes!r}")
    return _figure_of(arr.flat[0]), [list(r) for r in arr]


def fig_erp_grid(grid: ERPGrid, axes: Any = None) -> PlotArtists:
    """Draw Fig. "ERP": EGPs of random configurations, and configurations without one.

    Parameters
    ----------
    grid : ERPGrid
        From :func:`erp_cases`.
    axes : 2-D array of matplotlib.axes.Axes, optional
        ``rows x columns`` axes to draw into; a new figure is created when None.

    Returns
    -------
    PlotArtists
        Roles ``"pursuers"``, ``"chosen"``, ``"evader"``, ``"sectors"``, ``"gap"``,
        ``"labels"`` (of :func:`~encircle.viz.plot_partition`, over all panels) and
        ``"titles"``.
    """
    if not isinstance(grid, ERPGrid):
        raise ValidationError(f"grid must be an ERPGrid (see erp_cases), got {grid!r}")
    cols = len(grid.columns)
    rows = max(len(c) for c in grid.columns)
    # new axes share their (equal) limits, so only the outer ones carry tick labels
    fig, ax_grid = _axes_grid(
        axes, rows, cols, (2.6 * cols, 2.75 * rows + 0.5), "axes", share=axes is None
    )
    out: dict[str, list[Artist]] = {}
    letters = "abcdefghijklmnopqrstuvwxyz"
    lim = 1.45 * grid.half_width
    for c, column in enumerate(grid.columns):
        for r in range(rows):
            ax = ax_grid[r][c]
            if r >= len(column):
                ax.set_axis_off()
                continue
            case = column[r]
            drawn = plot_partition(case.pursuers, case.evader, case.egp, ax=ax)
            for role, artists in drawn.artists.items():
                out.setdefault(role, []).extend(artists)
            if drawn.legend is not None:
                drawn.legend.remove()
            # P0..P6 and the in-panel width labels clutter a 12-panel grid (the widths
            # are in the panel's title)
            for text in (*drawn.artists.get("labels", []), *drawn.artists.get("sectors", [])):
                if isinstance(text, Text):
                    text.set_visible(False)
            ax.set_xlim(-lim, lim)
            ax.set_ylim(-lim, lim)
            ax.set_aspect("equal", adjustable="box")
            ax.tick_params(labelsize=7)
            if axes is None:
                ax.label_outer()
            ax.set_xlabel("x" if r == rows - 1 else "")
            ax.set_ylabel("y" if c == 0 else "")
            if case.egp.exists:
                widths = ", ".join(f"{math.degrees(w):.0f}" for w in case.egp.widths)
                title = f"draw {case.draw}: widths ({widths})°"
            else:
                gap = _largest_gap_deg(case.pursuers, case.evader)
                title = f"draw {case.draw}: largest gap {gap:.0f}° > 180°"
            if r == 0:
                head = (
                    f"({letters[c]}) EGP, {case.sectors} sectors"
                    if c < len(grid.sectors)
                    else f"({letters[c]}) no EGP exists"
                )
                title = f"{head}\n{title}"
            out.setdefault("titles", []).append(ax.set_title(title, fontsize=8))
    handles = [
        Line2D([], [], ls="none", marker="o", mfc="white", mec=PURSUER_COLOR, mew=1.5, ms=7),
        Line2D([], [], ls="none", marker="o", color=PURSUER_COLOR, ms=7),
        Line2D([], [], ls="none", marker="*", color=EVADER_COLOR, ms=11),
        Line2D([], [], color="#2ca02c", lw=1.6),
        Line2D([], [], color="0.6", lw=0.8, ls=":"),
    ]
    labels = [
        "pursuer",
        "chosen pursuer of a sector",
        "evader",
        "EGP sector boundary (one colour per sector)",
        "pursuer direction (no-EGP column; grey: largest gap)",
    ]
    legend = fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize=8)
    fig.suptitle(
        f"Fig. ERP: Algorithm 1 on {grid.columns[0][0].pursuers.shape[0]} pursuers uniform in "
        f"[-{grid.half_width:g}, {grid.half_width:g}]², evader at the origin "
        f"(seed {grid.seed}, {grid.draws} draws)",
        fontsize=10,
    )
    axes_flat = tuple(a for row in ax_grid for a in row)
    return PlotArtists(fig, axes_flat, out, legend)


def _largest_gap_deg(pursuers: NDArray[np.float64], evader: NDArray[np.float64]) -> float:
    from encircle.geometry import max_angular_gap

    return math.degrees(max_angular_gap(pursuers, evader))


# -- snapshots -------------------------------------------------------------------------------


def _square_view(
    points: NDArray[np.float64], pad: float = 0.08, min_span: float = 1.0
) -> tuple[float, float, float, float]:
    """A square view ``(x0, x1, y0, y1)`` around ``points`` with ``pad`` of its side."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = float(max(hi[0] - lo[0], hi[1] - lo[1], min_span))
    mid = 0.5 * (lo + hi)
    half = 0.5 * span * (1.0 + 2.0 * pad)
    return (
        float(mid[0] - half),
        float(mid[0] + half),
        float(mid[1] - half),
        float(mid[1] + half),
    )


def _episode_points(episode: Episode, t: int | None = None) -> NDArray[np.float64]:
    """All positions of the episode (``t`` None), or the positions at step ``t``."""
    P = np.asarray(episode.pursuers, dtype=float)
    E = np.asarray(episode.evader, dtype=float)
    if t is None:
        return np.concatenate([P.reshape(-1, 2), E])
    return np.concatenate([P[t], E[t : t + 1]])


def fig_snapshots(
    episode: Episode,
    times: Sequence[int] | None = None,
    axes: Sequence[Axes] | None = None,
    *,
    arrow_length: float = 0.07,
    trails: bool = True,
    view: str = "each",
) -> PlotArtists:
    """Draw snapshots of one episode at several instants (Figs. "RMPC_sim" ... "DC_sim").

    Each panel shows the state at one ``t``: pursuers as red squares (for egp-tmpc the
    guardians red, the chasers light red), the evader a blue circle, the polygon
    (:func:`polygon_indices`) in brown, and the moves made from this state as arrows
    (pursuers green, evader blue; none at the final state). Arrows are scaled so the
    fastest possible move, ``u_p`` along a box diagonal, is ``arrow_length`` of the
    panel's width; each panel states its scale in its corner. Panels have ``x`` and ``y``
    axis labels; the figure's legend names every mark, the trails ("pursuer trail",
    "evader trail") included when drawn.

    Parameters
    ----------
    episode : Episode
        A simulated or loaded episode.
    times : sequence of int, optional
        Instants in ``[0, T]``. Default: :func:`snapshot_times` of the episode (``0, T/3,
        2T/3, T``), except that the step at which encirclement is first lost, if it is,
        replaces the nearer of the two inner instants (the escape is the moment to see).
    axes : sequence of matplotlib.axes.Axes, optional
        One axes per instant; a new figure (one row) is created when None.
    arrow_length : float
        Length of the longest possible arrow as a fraction of the panel width, in (0, 1).
    trails : bool
        Draw the paths travelled up to ``t`` faintly.
    view : {"each", "shared"}
        ``"each"``: every panel frames the state at its instant (square, at least
        ``6 r_c`` wide), so the endgame stays readable; ``"shared"``: all panels show the
        whole episode's extent.

    Returns
    -------
    PlotArtists
        Roles ``"pursuers"``, ``"evader"``, ``"polygon"``, ``"moves"``, ``"trails"``,
        ``"capture"``, ``"titles"``.
    """
    T = episode.steps
    ts = _default_times(episode) if times is None else [int(t) for t in times]
    if not ts:
        raise ValidationError("times must name at least one instant")
    bad = [t for t in ts if not 0 <= t <= T]
    if bad:
        raise ValidationError(f"times {bad} outside [0, {T}] (the episode has {T} steps)")
    if not (isinstance(arrow_length, (int, float)) and 0.0 < arrow_length < 1.0):
        raise ValidationError(f"arrow_length must be in (0, 1), got {arrow_length!r}")
    if view not in ("each", "shared"):
        raise ValidationError(f"view must be 'each' or 'shared', got {view!r}")
    fig, grid = _axes_grid(
        None if axes is None else [list(axes)], 1, len(ts), (2.75 * len(ts), 3.55), "axes"
    )
    panels = grid[0]
    P = np.asarray(episode.pursuers, dtype=float)
    E = np.asarray(episode.evader, dtype=float)
    UP = np.asarray(episode.pursuer_inputs, dtype=float)
    UE = np.asarray(episode.evader_inputs, dtype=float)
    info = episode.info or {}
    guardians = {int(i) for i in info.get("guardians", [])}
    chasers: list[int] = []
    sc = episode.scenario
    fastest = sc.pursuer_speed * (math.sqrt(2.0) if sc.norm == "inf" else 1.0)
    min_span = 6.0 * float(sc.capture_radius)
    shared = _square_view(_episode_points(episode), min_span=min_span)
    out: dict[str, list[Artist]] = {
        k: [] for k in ("trails", "polygon", "pursuers", "evader", "moves", "capture", "titles")
    }
    for ax, t in zip(panels, ts, strict=True):
        x0, x1, y0, y1 = (
            shared
            if view == "shared"
            else _square_view(_episode_points(episode, t), pad=0.12, min_span=min_span)
        )
        scale = float(arrow_length) * (x1 - x0) / max(fastest, 1e-12)
        if trails and t > 0:
            for i in range(P.shape[1]):
                (line,) = ax.plot(
                    P[: t + 1, i, 0], P[: t + 1, i, 1], color=PURSUER_COLOR, lw=0.7, alpha=0.35
                )
                out["trails"].append(line)
            (line,) = ax.plot(E[: t + 1, 0], E[: t + 1, 1], color=EVADER_COLOR, lw=0.9, alpha=0.5)
            out["trails"].append(line)
        poly_idx = polygon_indices(episode, t)  # the guardians in force at frame t
        hull = convex_hull(P[t, poly_idx])
        if hull.shape[0] >= 2:
            patch = Polygon(hull, closed=True, fill=False, edgecolor=HULL_COLOR, lw=1.6, zorder=2)
            ax.add_patch(patch)
            out["polygon"].append(patch)
        chasers = sorted(set(range(P.shape[1])) - set(poly_idx.tolist())) if guardians else []
        lead = [i for i in range(P.shape[1]) if i not in chasers]
        (sq,) = ax.plot(
            P[t, lead, 0], P[t, lead, 1], "s", color=PURSUER_COLOR, ms=5.5, ls="none", zorder=4
        )
        out["pursuers"].append(sq)
        if chasers:
            (ch,) = ax.plot(
                P[t, chasers, 0],
                P[t, chasers, 1],
                "s",
                color=CHASER_COLOR,
                mec=PURSUER_COLOR,
                ms=5.5,
                ls="none",
                zorder=4,
            )
            out["pursuers"].append(ch)
        (dot,) = ax.plot(E[t, 0], E[t, 1], "o", color=EVADER_COLOR, ms=6, ls="none", zorder=5)
        out["evader"].append(dot)
        if t < T:
            q = ax.quiver(
                P[t, :, 0],
                P[t, :, 1],
                UP[t, :, 0] * scale,
                UP[t, :, 1] * scale,
                angles="xy",
                scale_units="xy",
                scale=1.0,
                color=ARROW_COLOR,
                width=0.012,
                zorder=6,
            )
            qe = ax.quiver(
                E[t, 0],
                E[t, 1],
                UE[t, 0] * scale,
                UE[t, 1] * scale,
                angles="xy",
                scale_units="xy",
                scale=1.0,
                color=EVADER_COLOR,
                width=0.012,
                zorder=6,
            )
            out["moves"] += [q, qe]
        if episode.captured and episode.capture_step == t:
            disk = Circle(
                (float(E[t, 0]), float(E[t, 1])),
                float(sc.capture_radius),
                fill=False,
                ls="--",
                lw=1.0,
                edgecolor="black",
                zorder=3,
            )
            ax.add_patch(disk)
            out["capture"].append(disk)
        margin = float(episode.hull_margin[t])
        state = "inside" if episode.encircled[t] else "OUTSIDE"
        if episode.captured and episode.capture_step == t:
            state += ", captured"
        out["titles"].append(
            ax.set_title(f"t = {t}\n{state} (hull margin {margin:.1f})", fontsize=8)
        )
        if t < T:
            out["titles"].append(
                ax.text(
                    0.98,
                    0.02,
                    f"arrows x{scale:.3g}",
                    transform=ax.transAxes,
                    ha="right",
                    va="bottom",
                    fontsize=6.5,
                    color=ARROW_COLOR,
                )
            )
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal", adjustable="box")
        ax.tick_params(labelsize=7)
        ax.set_xlabel("x", fontsize=8, labelpad=1)
        ax.set_ylabel("y", fontsize=8, labelpad=1)
        ax.grid(True, lw=0.3, alpha=0.5)
    handles: list[Artist] = [
        Line2D([], [], ls="none", marker="s", color=PURSUER_COLOR, ms=6),
        Line2D([], [], ls="none", marker="o", color=EVADER_COLOR, ms=6),
        Line2D([], [], color=HULL_COLOR, lw=1.6),
        Line2D([], [], color=ARROW_COLOR, lw=1.6, marker=">", ms=5),
    ]
    labels = [
        "guardian (holds a sector)" if guardians else "pursuer",
        "evader",
        "polygon of the guardians" if guardians else "polygon of the pursuers (hull)",
        "move of the step (scaled)",
    ]
    if chasers:
        handles.insert(1, Line2D([], [], ls="none", marker="s", color=CHASER_COLOR, ms=6))
        labels.insert(1, "chaser (Direct Charge)")
    if out["trails"]:  # the faint paths travelled so far (the same style as drawn)
        handles += [
            Line2D([], [], color=PURSUER_COLOR, lw=1.2, alpha=0.35),
            Line2D([], [], color=EVADER_COLOR, lw=1.2, alpha=0.5),
        ]
        labels += ["pursuer trail", "evader trail"]
    ncol = len(labels) if len(labels) <= 4 else (len(labels) + 1) // 2
    legend = fig.legend(handles, labels, loc="outside lower center", ncol=ncol, fontsize=8)
    fig.suptitle(_snapshot_title(episode), fontsize=10)
    return PlotArtists(fig, tuple(panels), out, legend)


def _default_times(episode: Episode) -> list[int]:
    """:func:`snapshot_times` (4), with the first violation replacing the nearest inner one."""
    ts = list(snapshot_times(episode.steps))
    fv = episode.first_violation
    if fv is not None and fv not in ts and len(ts) > 2:
        inner = range(1, len(ts) - 1)
        k = min(inner, key=lambda j: abs(ts[j] - fv))
        ts[k] = fv
        ts = sorted(set(ts))
    return ts


def _outcome(episode: Episode) -> str:
    cap = (
        f"captured at t = {episode.capture_step}"
        if episode.captured
        else f"not captured in {episode.steps} steps"
    )
    enc = (
        "encirclement kept"
        if episode.encirclement_kept
        else f"encirclement lost at t = {episode.first_violation}"
    )
    return f"{cap}; {enc}"


def _snapshot_title(episode: Episode) -> str:
    return (
        f"{_method_label(episode.strategy)} vs evader '{episode.evader_policy}' "
        f"(seed {episode.seed}): {_outcome(episode)}"
    )


# -- comparison --------------------------------------------------------------------------------


def _episodes_list(episodes: Sequence[Episode] | Mapping[str, Episode]) -> list[Episode]:
    eps = list(episodes.values()) if isinstance(episodes, Mapping) else list(episodes)
    if not eps:
        raise ValidationError("episodes must hold at least one Episode")
    from encircle.episode import Episode as _Episode

    for ep in eps:
        if not isinstance(ep, _Episode):
            raise ValidationError(f"episodes must be Episode objects, got {ep!r}")
    return eps


#: Line styles of the methods in Fig. "comparison", in drawing order.
_METHOD_DASHES = ("-", "--", "-.", ":")


def fig_comparison(
    episodes: Sequence[Episode] | Mapping[str, Episode],
    axes: Sequence[Axes] | None = None,
) -> PlotArtists:
    """Draw Fig. "comparison" for several methods on the same game.

    (a) :func:`bottom_boundary_distance` over time, one line per episode (method), the
    zero line black dashed; where a line first goes below zero (:func:`bottom_boundary_escape`)
    it is marked with a circle (legend: "first below zero (escape)").
    (b) The distance from the evader to the nearest pursuer over time, the capture radius
    ``r_c`` black dashed; capture is marked with a cross (legend: "capture").

    Methods are drawn in order, each later one thinner, in the next dash pattern of
    ``-``, ``--``, ``-.``, ``:``, and above the ones before, so curves that coincide (two
    methods capturing at the same step) both stay visible.

    Parameters
    ----------
    episodes : sequence or mapping of Episode
        One episode per method (a mapping's keys are ignored; labels come from
        ``episode.strategy``).
    axes : sequence of two matplotlib.axes.Axes, optional
        Axes for (a) and (b); a new figure (side by side) is created when None.

    Returns
    -------
    PlotArtists
        Roles ``"bottom_distance"``, ``"nearest_distance"``, ``"references"``, ``"events"``.
    """
    eps = _episodes_list(episodes)
    if axes is None:
        fig = Figure(figsize=(9.0, 3.6), layout="constrained")
        ax_a, ax_b = fig.subplots(1, 2)
    else:
        axs = list(axes)
        if len(axs) != 2 or not all(isinstance(a, Axes) for a in axs):
            raise ValidationError(f"axes must be two matplotlib Axes, got {axes!r}")
        ax_a, ax_b = axs
        fig = _figure_of(ax_a)
    out: dict[str, list[Artist]] = {
        k: [] for k in ("bottom_distance", "nearest_distance", "references", "events")
    }
    radii = set()
    escaped = captured = False
    for k, ep in enumerate(eps):
        color = _method_color(ep.strategy, k)
        label = _method_label(ep.strategy)
        # curves that coincide (e.g. two methods capturing at the same step) stay visible:
        # each later method thinner, in another dash pattern, and drawn on top
        style: dict[str, Any] = {
            "ls": _METHOD_DASHES[k % len(_METHOD_DASHES)],
            "lw": max(2.6 - 0.5 * k, 1.1),
            "zorder": 2.0 + 0.1 * k,
        }
        t = np.arange(ep.steps + 1)
        b = bottom_boundary_distance(ep)
        (line,) = ax_a.plot(t, b, color=color, label=label, **style)
        out["bottom_distance"].append(line)
        escape = bottom_boundary_escape(ep)
        if escape is not None:
            (mark,) = ax_a.plot(
                t[escape], b[escape], "o", mfc="white", mec=color, mew=1.5, ms=6, zorder=3
            )
            out["events"].append(mark)
            escaped = True
        (near,) = ax_b.plot(t, ep.nearest_distance, color=color, label=label, **style)
        out["nearest_distance"].append(near)
        if ep.captured and ep.capture_step is not None:
            c = int(ep.capture_step)
            (cap,) = ax_b.plot(c, ep.nearest_distance[c], "x", color=color, ms=7, mew=2, zorder=3)
            out["events"].append(cap)
            captured = True
        radii.add(float(ep.scenario.capture_radius))
    out["references"].append(ax_a.axhline(0.0, color="black", ls="--", lw=1.0, label="zero"))
    for r in sorted(radii):
        out["references"].append(
            ax_b.axhline(r, color="black", ls="--", lw=1.0, label=f"capture radius $r_c$ = {r:g}")
        )
    ax_a.set_title(
        "(a) evader to the polygon's bottom boundary\n(< 0: escaped through it)", fontsize=9
    )
    ax_a.set_ylabel("signed distance")
    ax_b.set_title("(b) evader to the nearest pursuer\n(x: capture)", fontsize=9)
    ax_b.set_ylabel("distance")
    # the event markers in the legends (proxies, black: the curve's colour tells the method)
    extra: dict[Axes, list[Artist]] = {ax_a: [], ax_b: []}
    if escaped:
        extra[ax_a].append(
            Line2D(
                [],
                [],
                ls="none",
                marker="o",
                mfc="white",
                mec="black",
                mew=1.5,
                ms=6,
                label="first below zero (escape)",
            )
        )
    if captured:
        extra[ax_b].append(
            Line2D([], [], ls="none", marker="x", color="black", ms=7, mew=2, label="capture")
        )
    for ax in (ax_a, ax_b):
        ax.set_xlabel("time step t")
        ax.grid(True, lw=0.4, alpha=0.5)
        handles, _ = ax.get_legend_handles_labels()
        ax.legend(handles=handles + extra[ax], fontsize=7.5, loc="best")
    evaders = sorted({ep.evader_policy for ep in eps})
    name = displayable(eps[0].scenario.name)
    fig.suptitle(
        f"Fig. comparison: {name} scenario, evader {', '.join(evaders)}",
        fontsize=10,
    )
    return PlotArtists(fig, (ax_a, ax_b), out, ax_a.get_legend())


# -- all figures ------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class FigureData:
    """What the figures are drawn from: the episodes and the ERP draws.

    Attributes
    ----------
    scenario : Scenario
        The game of the snapshots and the comparison (the paper scenario by default).
    evader : str
        The evader of those episodes.
    seed : int
        Their seed (also the seed of the ERP draws).
    episodes : dict of str to Episode
        One episode per method, in :data:`METHODS` order.
    erp : ERPGrid
        The draws of Fig. "ERP".
    """

    scenario: Scenario
    evader: str
    seed: int
    episodes: dict[str, Episode] = field(default_factory=dict)
    erp: ERPGrid | None = None


def compute_figure_data(
    scenario: Scenario | None = None,
    *,
    evader: str = DEFAULT_EVADER,
    seed: int = DEFAULT_SEED,
    methods: Sequence[str] = METHODS,
) -> FigureData:
    """Simulate the episodes and draw the configurations the figures need.

    Parameters
    ----------
    scenario : Scenario, optional
        Default :meth:`Scenario.paper() <encircle.scenario.Scenario.paper>`.
    evader : str
        A registered evader name (default :data:`DEFAULT_EVADER`).
    seed : int
        Seed of every episode and of the ERP draws.
    methods : sequence of str
        Registered strategy names (default :data:`METHODS`).

    Returns
    -------
    FigureData

    Raises
    ------
    RegistryError
        A method or the evader is not registered (the message lists what is).
    """
    from encircle.evaders import EVADERS
    from encircle.scenario import Scenario
    from encircle.simulate import simulate
    from encircle.strategies import STRATEGIES

    sc = Scenario.paper() if scenario is None else scenario
    if not isinstance(sc, Scenario):
        raise ValidationError(f"scenario must be a Scenario, got {scenario!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValidationError(f"seed must be an int >= 0, got {seed!r}")
    names = list(methods)
    if not names:
        raise ValidationError("methods must name at least one strategy")
    for name in names:  # resolve every name before simulating anything
        STRATEGIES.get(name)
    EVADERS.get(evader)
    episodes = {name: simulate(sc, name, evader, seed=int(seed)) for name in names}
    return FigureData(sc, evader, int(seed), episodes, erp_cases(int(seed)))


def figure_stems(data: FigureData) -> dict[str, str]:
    """File names (without suffix) of the figures of ``data``, by figure key.

    Keys: ``"erp"``, ``"snapshots-<method>"`` per method, ``"comparison"``.
    """
    stems = {"erp": "fig-erp"}
    for name in data.episodes:
        stems[f"snapshots-{name}"] = f"fig-snapshots-{name}"
    stems["comparison"] = "fig-comparison"
    return stems


def write_figures(
    data: FigureData,
    out_dir: str | Path,
    formats: str | Sequence[str] = ("png", "pdf"),
    *,
    dpi: int = PRINT_DPI,
) -> list[Path]:
    """Draw and save every figure of ``data`` into ``out_dir``.

    Parameters
    ----------
    data : FigureData
        From :func:`compute_figure_data`.
    out_dir : str or Path
        Created if missing.
    formats : str or sequence of str
        Any of :data:`~encircle.viz.plots.SAVE_FORMATS`.
    dpi : int
        Raster resolution.

    Returns
    -------
    list of Path
        Files written: per figure (in :func:`figure_stems` order), one per format.
    """
    fmts = _check_formats(formats)
    out = Path(out_dir)
    stems = figure_stems(data)
    written: list[Path] = []
    if data.erp is not None:
        fig = fig_erp_grid(data.erp).figure
        written += save_figure(fig, out / stems["erp"], fmts, dpi=dpi)
    for name, ep in data.episodes.items():
        fig = fig_snapshots(ep).figure
        written += save_figure(fig, out / stems[f"snapshots-{name}"], fmts, dpi=dpi)
    if data.episodes:
        fig = fig_comparison(data.episodes).figure
        written += save_figure(fig, out / stems["comparison"], fmts, dpi=dpi)
    return written


def _check_formats(formats: str | Sequence[str]) -> list[str]:
    fmts = [formats] if isinstance(formats, str) else list(formats)
    fmts = [str(f).strip().lower().lstrip(".") for f in fmts]
    if not fmts or any(f not in SAVE_FORMATS for f in fmts):
        raise ValidationError(
            f"formats must be a non-empty selection of {list(SAVE_FORMATS)}, got {formats!r}"
        )
    return fmts


def make_all_figures(
    out_dir: str | Path,
    formats: str | Sequence[str] = ("png", "pdf"),
    *,
    evader: str = DEFAULT_EVADER,
    seed: int = DEFAULT_SEED,
    scenario: Scenario | None = None,
    methods: Sequence[str] = METHODS,
    dpi: int = PRINT_DPI,
) -> list[Path]:
    """Regenerate every figure of the paper's Section V into ``out_dir``.

    Simulates first (:func:`compute_figure_data`), then plots (:func:`write_figures`):
    ``fig-erp``, ``fig-snapshots-<method>`` for each method, ``fig-comparison``, once per
    format.

    Parameters
    ----------
    out_dir : str or Path
        Output directory (created if missing).
    formats : str or sequence of str
        Figure formats (default PNG and PDF).
    evader : str
        Evader of the episodes (default :data:`DEFAULT_EVADER`).
    seed : int
        Seed of the episodes and of the ERP draws.
    scenario : Scenario, optional
        Default: the paper scenario.
    methods : sequence of str
        Strategies compared (default :data:`METHODS`).
    dpi : int
        Raster resolution (default :data:`PRINT_DPI`).

    Returns
    -------
    list of Path
        The files written.
    """
    fmts = _check_formats(formats)
    data = compute_figure_data(scenario, evader=evader, seed=seed, methods=methods)
    return write_figures(data, out_dir, fmts, dpi=dpi)
