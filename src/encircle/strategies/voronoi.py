"""The Voronoi partition baseline of Sec. V (Huang et al. 2011; Zhou et al. 2016).

The paper describes it as: build the Voronoi partition of all pursuers and the evader, then
move each pursuer toward the centroid of the boundary it shares with the evader's cell; once
the evader is outside the encirclement its cell is unbounded, and a virtual boundary is used.
Here, at every step:

1. the evader's cell ``V_e`` is computed exactly, as the intersection of the bisector
   half-planes with a square virtual box of half-side ``box_half_size`` centred on the
   evader (:func:`encircle.voronoi_cells.evader_cell`, which documents the box and every
   degenerate case);
2. each pursuer whose bisector carries an edge of ``V_e`` of positive length (a Voronoi
   neighbour) heads for the **midpoint** of that shared edge (the centroid of a segment);
3. every other pursuer (including one exactly on the evader) heads straight for the evader.

"Heads for" is full speed in the scenario's norm, the same as for every strategy: the input
is :meth:`~encircle.sets.InputSet.toward` the target, i.e. on the boundary of ``U`` along
the straight line to the target, without overshoot (a target closer than one step is
reached exactly; with the paper's ``r_c = 5`` capture happens first in practice).

With double-integrator pursuers (``limits.accel_limit`` set) the same desired velocity is
tracked under the acceleration bound, ``a = sat_A(u - v)``
(:mod:`encircle.strategies._di_tracking`, which proves that the velocity bound is kept).

The strategy is memoryless: :meth:`reset` stores only the input set (and zeroes the
counters reported by :meth:`~VoronoiPartition.info`), so each step depends on that step's
observation alone, whatever its number of pursuers.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle._validate import as_positive
from encircle.errors import UsageError, ValidationError
from encircle.observation import Observation
from encircle.scenario import Limits
from encircle.sets import InputSet
from encircle.strategies._di_tracking import accel_set, di_velocities, track_velocity
from encircle.strategies.base import PursuitStrategy, check_observation, check_reset
from encircle.voronoi_cells import (
    BOUNDARY,
    DEFAULT_BOX_HALF_SIZE,
    EvaderCell,
    _cell_from_parts,
    _cell_parts_flat,
    _Parts,
    _Shared,
)

__all__ = [
    "DEFAULT_BOX_HALF_SIZE",
    "VoronoiBoxWarning",
    "VoronoiPartition",
    "voronoi_targets",
    "box_unreached",
]


class VoronoiBoxWarning(UserWarning):
    """The Voronoi baseline's virtual box misses a pursuer's bisector at the start."""


def box_unreached(
    evader: NDArray[np.float64], pursuers: NDArray[np.float64], box_half_size: float
) -> NDArray[np.bool_]:
    """Pursuers whose bisector with the evader misses the virtual box, shape ``(..., N)``.

    The bisector of ``p - e = d`` is the line ``{x : d . (x - e) = |d|^2 / 2}``; the box of
    half-side ``b`` centred on ``e`` reaches ``max d . (x - e) = b (|d_0| + |d_1|)`` along
    ``d``, so the bisector misses it iff ``|d|^2 > 2 b (|d_0| + |d_1|)`` (a pursuer on the
    evader, ``d = 0``, has no bisector and does not count). A pursuer whose
    bisector misses the box is never a neighbour of the (box-clipped) cell: it charges
    the evader. The box is in the scenario's length unit, so a game whose distances are
    much larger than :data:`DEFAULT_BOX_HALF_SIZE` (say, in centimetres) plays Direct
    Charge unless its box is scaled with it.
    """
    d = np.asarray(pursuers, dtype=float) - np.asarray(evader, dtype=float)[..., None, :]
    ad = np.abs(d)
    out: NDArray[np.bool_] = (d[..., 0] ** 2 + d[..., 1] ** 2) > 2.0 * box_half_size * (
        ad[..., 0] + ad[..., 1]
    )
    return out


def warn_box_unreached(
    evader: NDArray[np.float64], pursuers: NDArray[np.float64], box_half_size: float
) -> None:
    """Warn (:class:`VoronoiBoxWarning`) if the box misses a bisector in a stack of starts.

    ``evader (T, 2)`` and ``pursuers (T, N, 2)``; the first start with a pursuer that
    :func:`box_unreached` names is the one described (one warning per call).
    """
    far = box_unreached(evader, pursuers, box_half_size)
    hit = np.flatnonzero(far.any(axis=1))
    if hit.size == 0:
        return
    s = int(hit[0])
    unreached, n = int(far[s].sum()), far.shape[1]
    spread = float(np.abs(pursuers[s] - evader[s]).max())
    warnings.warn(
        f"voronoi: the virtual box (box_half_size={box_half_size:g}) misses the bisectors of "
        f"{unreached} of the {n} pursuers at the start, which then charge the evader (Direct "
        f"Charge); the box is in the scenario's length unit: pass a box_half_size of the "
        f"order of the pursuers' spread ({spread:.3g})",
        VoronoiBoxWarning,
        stacklevel=4,
    )


def voronoi_targets(cell: EvaderCell) -> NDArray[np.float64]:
    """Target of each pursuer: its shared-edge midpoint, or the evader if it has none.

    Parameters
    ----------
    cell : EvaderCell
        The evader's (box-bounded) Voronoi cell.

    Returns
    -------
    ndarray, shape (N, 2)
    """
    mid = cell.midpoints
    targets: NDArray[np.float64] = np.where(cell.neighbours[:, None], mid, cell.evader)
    return targets


def _offsets(ex: float, ey: float, shared: _Shared, flat: list[float]) -> list[float]:
    """``voronoi_targets(cell) - pursuers``, flat, on floats (the same IEEE operations).

    ``(ex, ey)`` is the evader and ``shared`` the shared edges in the evader-centred frame,
    as :func:`~encircle.voronoi_cells._cell_parts_flat` returns them, with ``flat`` the
    validated pursuers' coordinates (``x0, y0, x1, ...``) it returns too. The cell's
    absolute endpoints are ``x + ex`` (the additions :class:`EvaderCell` makes); a shared
    edge's midpoint is ``0.5 * (a + b)`` coordinate by coordinate, as
    :attr:`EvaderCell.midpoints` computes it; a pursuer without one targets the evader.
    """
    out: list[float] = []
    it = iter(flat)
    for edge, px, py in zip(shared, it, it, strict=True):
        if edge is not None:
            x0, y0, x1, y1 = edge
            ax = x0 + ex
            if ax == ax:  # (NaN, from overflowing coordinates: as for no neighbour)
                out += (0.5 * (ax + (x1 + ex)) - px, 0.5 * ((y0 + ey) + (y1 + ey)) - py)
                continue
        out += (ex - px, ey - py)  # not a neighbour: the evader
    return out


class VoronoiPartition(PursuitStrategy):
    """Voronoi partition pursuit (``"voronoi"``), the paper's first baseline.

    Parameters
    ----------
    box_half_size : float
        Half-side (> 0) of the square virtual boundary centred on the evader that bounds
        its Voronoi cell (default
        :data:`~encircle.voronoi_cells.DEFAULT_BOX_HALF_SIZE` = 150, larger than the
        initial cell of the paper scenario). A larger box sends the neighbours of an
        escaped evader to farther midpoints, i.e. more sideways. It is a length in the
        scenario's unit: :meth:`reset` warns when it misses a pursuer's bisector
        (:func:`box_unreached`).
    warn_box : bool, optional
        Whether :meth:`reset` warns about such a box (default True; egp-tmpc's Voronoi
        guidance, which plays in units of the evader's step, turns it off).

    Raises
    ------
    ValidationError
        If ``box_half_size`` is not a finite number > 0, or ``warn_box`` not a bool.
    """

    name = "voronoi"

    def __init__(
        self, box_half_size: float = DEFAULT_BOX_HALF_SIZE, *, warn_box: bool = True
    ) -> None:
        self.box_half_size = as_positive(box_half_size, "box_half_size")
        if not isinstance(warn_box, (bool, np.bool_)):
            raise ValidationError(f"warn_box must be True or False, got {warn_box!r}")
        self.warn_box = bool(warn_box)
        self._U: InputSet | None = None
        self._A: InputSet | None = None
        self._steps = 0
        self._clipped_steps = 0
        self._parts: _Parts | None = None
        self._cell: EvaderCell | None = None

    @property
    def cell(self) -> EvaderCell | None:
        """The evader's cell of the last :meth:`act` (None before the first).

        Built from the step's cell parts when first read (the inputs need only the shared
        edges).
        """
        if self._cell is None and self._parts is not None:
            self._cell = _cell_from_parts(self._parts)[0]
        return self._cell

    def reset(self, observation: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Store the pursuers' input set and clear the counters.

        Warns (:class:`VoronoiBoxWarning`, a ``UserWarning``) when the virtual box misses
        the bisector of a pursuer at the start (:func:`box_unreached`: a box too small for
        the scenario's unit of length).
        """
        check_reset(observation, limits, self.name)
        if self.warn_box:
            E, P = observation.evader[None], observation.pursuers[None]
            warn_box_unreached(E, P, self.box_half_size)
        self._U = limits.pursuer
        self._A = accel_set(limits)
        self._steps = 0
        self._clipped_steps = 0
        self._parts = None
        self._cell = None

    def act(self, observation: Observation) -> NDArray[np.float64]:
        """Inputs of all pursuers, shape ``(N, 2)``: full speed toward their targets.

        For double integrators: the accelerations tracking those velocities.
        """
        if self._U is None:
            raise UsageError("VoronoiPartition.act called before reset")
        check_observation(observation, self.name)
        parts, flat = _cell_parts_flat(observation.evader, observation.pursuers, self.box_half_size)
        self._parts = parts
        self._cell = None
        _, ex, ey, _, _, owners, shared = parts
        self._steps += 1
        self._clipped_steps += int(BOUNDARY in owners)  # cell.clipped
        offsets = _offsets(ex, ey, shared, flat)
        if all(map(math.isfinite, offsets)):
            u = np.array(self._U.toward_flat(offsets)).reshape(-1, 2)
        else:  # (overflowing coordinates) the array path, which handles them
            u = self._U.toward(np.array(offsets).reshape(-1, 2))
        if self._A is None:
            return u
        return track_velocity(u, di_velocities(observation, self.name), self._A)

    def info(self) -> dict[str, Any]:
        """The box size, and on how many steps the virtual boundary cut the cell."""
        return {
            "box_half_size": self.box_half_size,
            "steps": self._steps,
            "virtual_boundary_steps": self._clipped_steps,
        }
