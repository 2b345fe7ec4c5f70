"""Everything computed from a trajectory: margins, outcomes, the polygon's boundary.

:class:`~encircle.episode.Episode` records :func:`step_metrics`; the figures, the
reproduction report and the experiments read the functions here and compute nothing of
their own.

The polygon and its bottom boundary
-----------------------------------
*The polygon* of the paper's snapshots is the hull of the guardians for an egp-tmpc
episode (the paper connects "only these 4 pursuers") and of all pursuers otherwise
(:func:`polygon_indices`); with ``guardian_rule="farthest"`` the guardians of each frame
(:func:`guardians_by_frame`: those of ``t = 0`` and the handovers). Its *bottom boundary*
is the lower chain of that hull
(:func:`lower_chain`); :func:`bottom_boundary_distance` is the evader's signed distance to
it (negative below), and :func:`bottom_boundary_escape` the first step below it by more
than the encirclement test's tolerance.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle.errors import ValidationError
from encircle.geometry import (
    convex_hull,
    geom_tols,
    hull_margin,
    segment_distance,
)

if TYPE_CHECKING:
    from encircle.episode import Episode

__all__ = [
    "step_metrics",
    "guardians_by_frame",
    "check_roles",
    "role_indices",
    "polygon_indices",
    "polygon_margins",
    "lower_chain",
    "bottom_boundary_distance",
    "bottom_boundary_escape",
]


def step_metrics(
    P: NDArray[np.float64], E: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64]]:
    """Per-step hull margin, encirclement and nearest distance, vectorised over steps.

    The same values, bit for bit, as calling :func:`~encircle.geometry.hull_margin`,
    :func:`~encircle.geometry.geom_tol` and :func:`~encircle.geometry.nearest_distance` step
    by step, the test of :meth:`encircle.game.Game.encirclement` (the same elementwise
    operations; maxima and minima are exact).
    """
    # the margins of geometry.hull_margins, found without building the hulls where that is
    # exact (encircle.batch.metrics); deferred: encircle.batch imports the simulator
    from encircle.batch.metrics import hull_margins as vector_hull_margins

    margins = vector_hull_margins(np.asarray(P, dtype=float), np.asarray(E, dtype=float))
    tols = geom_tols(P, E)
    d = P - E[:, None, :]
    nearest = np.hypot(d[..., 0], d[..., 1]).min(axis=1)
    return margins, margins >= -tols, nearest


def guardians_by_frame(episode: Episode) -> NDArray[np.intp] | None:
    """The guardian of each sector at each frame, shape ``(T+1, M)``, or None (no roles).

    ``episode.info["guardians"]`` (the guardians of ``t = 0``, in sector order) with
    ``info["handovers"]`` applied (``guardian_rule="farthest"``: ``{"t", "sector", "from",
    "to"}``, the new guardian plays from step ``t`` on, so it is the sector's guardian from
    frame ``t``). Without handovers every row is ``info["guardians"]``.

    Raises
    ------
    ValidationError
        The recorded guardians or handovers are not valid pursuer and sector indices.
    """
    info = episode.info or {}
    guardians = info.get("guardians")
    if not guardians:
        return None
    n = int(episode.pursuers.shape[1])
    idx = role_indices(guardians, n, "guardians")
    frames = np.tile(idx, (int(episode.pursuers.shape[0]), 1))
    for h in info.get("handovers") or []:
        try:
            t, m, new = int(h["t"]), int(h["sector"]), int(h["to"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValidationError(
                f"episode.info['handovers'] has a malformed entry {h!r:.80}"
            ) from exc
        if not (0 <= m < idx.size and 0 <= new < n and t >= 0):
            raise ValidationError(
                f"episode.info['handovers'] entry {h!r:.80} is not a step, a sector of the "
                f"{idx.size} and a pursuer of the {n}"
            )
        frames[t:, m] = new
    return frames


def role_indices(value: Any, n: int, field: str) -> NDArray[np.intp]:
    """``info[field]`` of an episode as distinct pursuer indices of the ``n``, or an error.

    Raises
    ------
    ValidationError
        Not a list of distinct integers (not bools) in ``[0, n)``; the message names
        ``info[field]`` and the value.
    """
    items = list(value) if isinstance(value, (list, tuple, np.ndarray)) else None
    ok = items is not None and all(
        isinstance(i, (int, np.integer)) and not isinstance(i, (bool, np.bool_)) and 0 <= i < n
        for i in items
    )
    if not ok or items is None or len(set(int(i) for i in items)) != len(items):
        raise ValidationError(
            f"episode.info[{field!r}] = {value!r:.80} is not a set of indices of the {n} pursuers"
        )
    return np.array([int(i) for i in items], dtype=np.intp)


def check_roles(episode: Episode) -> None:
    """Raise unless the roles an episode's ``info`` records are valid for its pursuers.

    ``info["guardians"]`` and ``info["chasers"]`` (distinct pursuer indices) and
    ``info["handovers"]`` (:func:`guardians_by_frame`), where present: what the figures,
    the viewer, the animation and the exporters read.

    Raises
    ------
    ValidationError
        A role that is not a valid index (the message names the field and the value).
    """
    info = episode.info or {}
    n = int(episode.pursuers.shape[1])
    for field in ("guardians", "chasers"):
        if info.get(field) is not None:
            role_indices(info[field], n, field)
    guardians_by_frame(episode)


def polygon_indices(episode: Episode, t: int = 0) -> NDArray[np.intp]:
    """Pursuers whose convex hull is *the polygon* of the paper's snapshots, at frame ``t``.

    Parameters
    ----------
    episode : Episode
        A simulated or loaded episode.
    t : int, optional
        The frame (default 0). Only ``guardian_rule="farthest"`` changes the guardians
        during a game (:func:`guardians_by_frame`).

    Returns
    -------
    ndarray of int
        The guardians at frame ``t`` when ``episode.info["guardians"]`` is present and
        non-empty (an egp-tmpc episode: the paper connects "only these 4 pursuers"), else
        all pursuers.

    Raises
    ------
    ValidationError
        The recorded guardians are not valid pursuer indices.
    """
    frames = guardians_by_frame(episode)
    if frames is not None:
        row: NDArray[np.intp] = frames[t]
        return row
    return np.arange(int(episode.pursuers.shape[1]), dtype=np.intp)


def lower_chain(points: ArrayLike) -> NDArray[np.float64]:
    """Vertices of the lower chain of the convex hull of ``points``, left to right.

    The lower chain is made of the hull edges whose outward normal has a negative ``y``
    component (in counter-clockwise order, the edges with ``dx > 0``). A hull that is a
    non-vertical segment is its own lower chain.

    Parameters
    ----------
    points : array_like, shape (N, 2)

    Returns
    -------
    ndarray, shape (K, 2)
        ``K >= 2`` vertices with strictly increasing ``x``, or ``K = 0`` when the hull has
        no non-vertical edge (a single point, or points on one vertical line).
    """
    hull = convex_hull(points)
    n = hull.shape[0]
    if n < 2:
        return np.zeros((0, 2))
    if n == 2:  # convex_hull sorts a segment's two ends by (x, y)
        return hull.copy() if hull[1, 0] > hull[0, 0] else np.zeros((0, 2))
    nxt = np.roll(hull, -1, axis=0)
    down = np.flatnonzero(nxt[:, 0] > hull[:, 0])
    # the edges with dx > 0 of a convex polygon form one run; order it left to right
    starts = hull[down]
    order = np.argsort(starts[:, 0], kind="stable")
    chain = np.vstack([starts[order], nxt[down][order][-1:]])
    return np.asarray(chain, dtype=float)


def _signed_bottom_distance(points: NDArray[np.float64], q: NDArray[np.float64]) -> float:
    chain = lower_chain(points)
    if chain.shape[0] < 2:
        return math.nan
    dist = min(segment_distance(q, chain[k], chain[k + 1]) for k in range(chain.shape[0] - 1))
    # l(x) on the chain's x range, extended along the first and last edges beyond it
    k = int(np.clip(np.searchsorted(chain[:, 0], q[0]) - 1, 0, chain.shape[0] - 2))
    a, b = chain[k], chain[k + 1]
    level = a[1] + (b[1] - a[1]) * (q[0] - a[0]) / (b[0] - a[0])
    return dist if q[1] >= level else -dist


def bottom_boundary_distance(episode: Episode) -> NDArray[np.float64]:
    """Signed distance from the evader to the polygon's bottom boundary, per step.

    The polygon is the hull of :func:`polygon_indices`; its bottom boundary its
    :func:`lower_chain` (see the module docstring for the definition and the sign).

    Parameters
    ----------
    episode : Episode
        A simulated or loaded episode.

    Returns
    -------
    ndarray, shape (T+1,)
        Positive while the evader is on or above the bottom boundary, negative once it is
        below (escaped through it); NaN where the polygon has no non-vertical edge.
    """
    P = np.asarray(episode.pursuers, dtype=float)
    E = np.asarray(episode.evader, dtype=float)
    frames = guardians_by_frame(episode)
    if frames is None:
        frames = np.tile(np.arange(P.shape[1]), (E.shape[0], 1))
    return np.array([_signed_bottom_distance(P[t, frames[t]], E[t]) for t in range(E.shape[0])])


def bottom_boundary_escape(episode: Episode) -> int | None:
    """First step at which the evader is below the polygon's bottom boundary.

    "Below" is by more than the tolerance of the encirclement test
    (:func:`~encircle.geometry.geom_tol` of the configuration), so an evader held exactly
    on the boundary, as the tube MPC may do, has not escaped.

    Parameters
    ----------
    episode : Episode
        A simulated or loaded episode.

    Returns
    -------
    int or None
        The step, or None if the evader never went below.
    """
    b = bottom_boundary_distance(episode)
    P = np.asarray(episode.pursuers, dtype=float)
    E = np.asarray(episode.evader, dtype=float)
    tols = geom_tols(P, E)
    below = np.flatnonzero(b < -tols)
    return int(below[0]) if below.size else None


def polygon_margins(episode: Episode) -> NDArray[np.float64]:
    """Signed distance from the evader to the boundary of the polygon, per step.

    The polygon of each frame: :func:`polygon_indices` at that frame.
    """
    P = np.asarray(episode.pursuers, dtype=float)
    E = np.asarray(episode.evader, dtype=float)
    frames = guardians_by_frame(episode)
    if frames is None:
        frames = np.tile(np.arange(P.shape[1]), (E.shape[0], 1))
    return np.array([hull_margin(P[t, frames[t]], E[t]) for t in range(E.shape[0])])
