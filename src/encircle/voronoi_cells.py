r"""The evader's Voronoi cell, bounded by a virtual box (the Voronoi baseline of Sec. V).

The Voronoi partition method the paper compares against (Huang et al. 2011; Zhou et al.
2016) needs only one cell of the Voronoi diagram of ``{e, p^0, ..., p^{N-1}}``: the
evader's,

.. math::

    V_e = \{x : \|x - e\|_2 \le \|x - p^i\|_2 \ \forall i\}
        = \bigcap_i \{x : (p^i - e) \cdot (x - e) \le \|p^i - e\|_2^2 / 2\},

the intersection of the half-planes bounded by the perpendicular bisectors of ``e`` and each
``p^i``. Its edge on the bisector of ``e`` and ``p^i`` (if the cell has one) is the boundary
the two *share*; the pursuers owning an edge are the evader's Voronoi neighbours.

Virtual boundary
----------------
``V_e`` is unbounded exactly when the evader is not strictly inside the pursuers' convex
hull. The paper's remedy is a virtual boundary; here it is the axis-aligned square of
half-side ``box_half_size`` **centred on the evader**, bounded the classical way, by
mirroring the generators across its sides: the mirror image of ``e`` across a side has that
side as its bisector with ``e``, so the evader's cell in the mirrored diagram is ``V_e``
intersected with the box. That is what :func:`evader_cell` computes, exactly: it starts from
the box and clips it by each pursuer's bisector half-plane (Sutherland-Hodgman on a convex
polygon, done in the evader-centred frame). The box clips **always**, not only once the cell
is unbounded: a bounded cell that fits in the box is returned unchanged (it is the exact
Voronoi cell), and the cell does not jump when the evader crosses the hull boundary (a cell
that becomes unbounded is first very long and thin). Edges on the box are owned by
:data:`BOUNDARY`.

Degenerate input (convention: never an error)
---------------------------------------------
* Tolerance: ``tol`` = :data:`~encircle.geometry.GEOM_RTOL` times the scale of the
  evader-centred picture (``max(1, box_half_size, max_i ||p^i - e||_inf)``), where the cell is
  computed, plus :data:`SUBTRACTION_ULPS` ulps of the absolute coordinates, the rounding of
  ``p^i - e``. As :func:`~encircle.geometry.geom_tol` (whose local scale has no box), it
  grows with the distance of the game from the origin only by that rounding: a pursuer 1
  away from an evader at ``1e12`` is resolved.
* A pursuer within ``4 * tol`` of the evader is *on the evader*: it has no bisector and owns
  no edge. (4 tolerances keep the evader at least ``2 * tol`` inside every bisector, so the
  cell always has a non-empty interior around it.)
* Coincident pursuers have the same bisector; the edge on it is shared with all of them
  (:attr:`EvaderCell.owners` names the lowest index).
* Collinear points give parallel bisectors: the cell is a strip (or half-plane) cut by the
  box, a bounded polygon all the same.
* A bisector that touches the cell in a single vertex gives an edge of zero length: edges
  not longer than ``tol`` are removed, so such a pursuer is *not* a neighbour.
* A bisector that coincides with a box side (a pursuer exactly at the evader's mirror image)
  makes that side the shared edge of the pursuer.

Why hand-written: measured against the libraries
------------------------------------------------
``python benchmarks/bench_voronoi_cell.py`` computes the same clipped cell with SciPy's
:class:`~scipy.spatial.HalfspaceIntersection` (Qhull; bisector and box half-planes, the
evader as interior point), SciPy's :class:`~scipy.spatial.Voronoi` (Qhull; the evader, the
pursuers and the evader's four mirror images) and Shapely 2.2's ``voronoi_polygons`` (GEOS;
the evader's polygon cut by the box), and checks each against an exact reference (every
pairwise intersection of the constraint lines in rational arithmetic, kept if it satisfies
every constraint exactly). Over 300 random scenes (N = 5, 10, 20, evader inside and outside
the hull), 500 small-lattice scenes (coincident, collinear, cocircular points, pursuers on
the evader), the 62 states of the paper scenario's Voronoi episode and seven hand-made
degenerate scenes, all four are exact to a few ulps (largest vertex error 4.1e-16 of the
scene's scale here, 7.6e-16 for Qhull's half-spaces), with two exceptions: the mirrored
Qhull Voronoi diagram returns a wrong cell for a cell 1e-6 across in the default box
(Qhull's precision at the box's scale), and this clipping, which interpolates along the
box's edges, is exact to 2.3e-16 of the box's scale there, i.e. 2.4e-8 relative to that
tiny cell's own area (within :data:`~encircle.geometry.GEOM_RTOL` of the scale, as stated
above). CPU time per call on the development machine (2 shared cores, best of 7 runs of 200
scenes), for the part a library would replace (the clipped vertices):

=====  ==================  =======================  ===============  ================
N      this clipping       Qhull half-spaces        Qhull Voronoi    Shapely/GEOS
=====  ==================  =======================  ===============  ================
5      86 us               304 us                   249 us           543 us
10     219 us              464 us                   483 us           779 us
20     318 us              465 us                   727 us           1072 us
=====  ==================  =======================  ===============  ================

(the whole :func:`evader_cell`, with validation, owners and shared edges, which any
version needs: 437, 745 and 891 us). No library is faster on these sizes, and none gives
the edge owners, the tolerance conventions above or the "on the evader" rule without the
same post-processing, so the hand-written clipping stays; the Voronoi strategy's results
are unchanged, bit for bit.

Since then the whole function runs on Python floats (validation of the usual float arrays,
the tolerance, the owners and shared edges, the canonical start; only the result's arrays
are numpy), with the same IEEE operations in the same order as the array formulation it
replaced, so every cell is the same, bit for bit (``tests/test_speed_voronoi_cells.py``
compares the two): about 89, 143 and 233 us for the whole :func:`evader_cell` at N = 5,
10 and 20 in a ``--quick`` run of the benchmark on a loaded machine, against 284-297 us
for Qhull's half-spaces there.

The Voronoi strategy reads the shared edges from :func:`_cell_parts` and builds the
:class:`EvaderCell` only when it is asked for; the cells are the same, bit for bit.
The clipping then takes an exact shortcut for the common cut (one run of vertices outside,
see :func:`_cell_parts_flat`), and the shared edges skip the edge-length tests the
clipping already made; the cells are the same, bit for bit
(``tests/test_voronoi_fast.py`` compares them with a textbook clipping).

With the compiled kernels enabled (:func:`encircle.kernels.enabled`: the ``numba``
backend, or ``auto`` inside a batched run) the cell of one state is computed by the
kernel ``encircle._kernels.voronoi.cell_parts``, a port of this code (see
:func:`_kernel_parts`); the cells are the same, bit for bit
(``tests/batch/test_cells_kernel.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle import kernels
from encircle._validate import as_point, as_points, as_positive
from encircle.geometry import GEOM_RTOL, SUBTRACTION_ULPS, TWO_PI, angles

__all__ = [
    "BOUNDARY",
    "DEFAULT_BOX_HALF_SIZE",
    "ON_EVADER_TOLS",
    "SUBTRACTION_ULPS",
    "EvaderCell",
    "evader_cell",
]

#: Owner label of a cell edge on the virtual boundary (no pursuer's bisector).
BOUNDARY = -1

#: Default half-side of the virtual box. The paper does not give its size. 150 exceeds the
#: distance from the evader to the farthest vertex of its initial cell in the paper scenario
#: (about 126, the vertex (32, -122)), so there the box is inactive until the cell grows
#: past it, i.e. the baseline is the exact Voronoi method while the evader is well encircled;
#: it is of the order of the initial pursuer spread (pursuers within 128 of the evader).
DEFAULT_BOX_HALF_SIZE = 150.0

# SUBTRACTION_ULPS (the rounding allowance of ``p^i - e`` in ulps of the largest absolute
# coordinate) is the geometry's, the same in every containment test

#: A pursuer closer to the evader than this many tolerances is "on the evader" (see the
#: module docstring).
ON_EVADER_TOLS = 4.0

_Vertex = tuple[float, float, int]  # (x, y, owner of the edge that starts here)

_EPS = float(np.finfo(float).eps)

#: :func:`_cell_parts` takes its clipping shortcut (see :func:`_cell_parts_flat`) only
#: when the evader-centred picture is smaller than this: every value of the clipping is then
#: finite (no inf, no NaN), so ``v > tol`` and ``not v <= tol`` agree.
_NO_OVERFLOW = 1e150
_F64 = np.dtype(np.float64)


@dataclass(frozen=True, eq=False)
class EvaderCell:
    """The evader's Voronoi cell intersected with the virtual box.

    Attributes
    ----------
    evader : ndarray, shape (2,)
        The evader's position ``e``.
    vertices : ndarray, shape (K, 2)
        Vertices of the convex cell, counter-clockwise, starting from the vertex of smallest
        angle in ``[0, 2*pi)`` as seen from the evader (``K >= 3``).
    owners : ndarray of int, shape (K,)
        ``owners[k]`` owns the edge from ``vertices[k]`` to ``vertices[(k + 1) % K]``: the
        (lowest) index of the pursuer on whose bisector the edge lies, or :data:`BOUNDARY`.
    shared_edges : ndarray, shape (N, 2, 2)
        For each pursuer, the endpoints (in counter-clockwise order) of the part of the cell's
        boundary on its bisector with the evader; NaN for a pursuer that is not a neighbour.
    box_half_size : float
        Half-side of the virtual box centred on the evader.
    """

    evader: NDArray[np.float64]
    vertices: NDArray[np.float64]
    owners: NDArray[np.intp]
    shared_edges: NDArray[np.float64]
    box_half_size: float

    @property
    def neighbours(self) -> NDArray[np.bool_]:
        """Whether each pursuer shares an edge (of positive length) with the evader's cell."""
        return np.asarray(~np.isnan(self.shared_edges[:, 0, 0]))

    @property
    def midpoints(self) -> NDArray[np.float64]:
        """Midpoint of each pursuer's shared edge, shape ``(N, 2)``; NaN for non-neighbours."""
        mid: NDArray[np.float64] = 0.5 * (self.shared_edges[:, 0] + self.shared_edges[:, 1])
        return mid

    @property
    def clipped(self) -> bool:
        """Whether the virtual box cuts the cell (some edge is owned by :data:`BOUNDARY`).

        Always true when the true Voronoi cell is unbounded (the evader not strictly inside
        the pursuers' hull); also true for a bounded cell larger than the box.
        """
        return bool(np.any(self.owners == BOUNDARY))

    @property
    def area(self) -> float:
        """Area of the cell (shoelace formula)."""
        rel = self.vertices - self.evader
        x, y = rel[:, 0], rel[:, 1]
        return float(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))

    @property
    def centroid(self) -> NDArray[np.float64]:
        """Area centroid of the cell (computed in the evader-centred frame)."""
        rel = self.vertices - self.evader
        x, y = rel[:, 0], rel[:, 1]
        xn, yn = np.roll(x, -1), np.roll(y, -1)
        cross = x * yn - xn * y
        a6 = 3.0 * float(np.sum(cross))  # 6 * area
        c = np.array([float(np.sum((x + xn) * cross)), float(np.sum((y + yn) * cross))]) / a6
        out: NDArray[np.float64] = self.evader + c
        return out

    def farthest_vertex(self) -> NDArray[np.float64]:
        """The vertex farthest from the evader (Euclidean); ties go to the first in order."""
        rel = self.vertices - self.evader
        k = int(np.argmax(np.hypot(rel[:, 0], rel[:, 1])))
        v: NDArray[np.float64] = self.vertices[k].copy()
        return v

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form (lists; NaN edges as None)."""
        edges: list[Any] = [
            None if np.isnan(edge[0, 0]) else edge.tolist() for edge in self.shared_edges
        ]
        return {
            "evader": self.evader.tolist(),
            "vertices": self.vertices.tolist(),
            "owners": [int(o) for o in self.owners],
            "shared_edges": edges,
            "box_half_size": self.box_half_size,
        }


def _clip(
    poly: list[_Vertex], a0: float, a1: float, b: float, label: int, tol: float
) -> list[_Vertex]:
    """Clip a convex polygon by ``a0 x + a1 y <= b``; the new edge is owned by ``label``.

    Vertices within ``tol`` (a distance) of the line count as on it: they are kept, and no
    sliver edge is created next to them. The result is :func:`_dedupe` of the emitted
    vertices, computed as they are emitted (the same comparisons, in the same order).
    """
    tol_s = tol * math.hypot(a0, a1)
    s = [a0 * x + a1 * y - b for x, y, _ in poly]
    if max(s) <= tol_s:
        return poly
    neg_tol_s = -tol_s
    hypot = math.hypot
    out: list[_Vertex] = []
    append = out.append
    # vertex k and its successor (the last one's is the first), with their values
    nxt = poly[1:]
    nxt.append(poly[0])
    s_nxt = s[1:]
    s_nxt.append(s[0])
    # (px, py): the last vertex kept, which a vertex within tol of it merges into
    px = py = math.nan
    for (x0, y0, owner), (x1, y1, _), sc, sn in zip(poly, nxt, s, s_nxt, strict=True):
        if sc <= tol_s:
            if sn <= tol_s:
                v = (x0, y0, owner)
            elif sc >= neg_tol_s:  # on the line, next outside: the clip edge starts here
                v = (x0, y0, label)
            else:  # inside, next outside: keep it, and leave through edge k
                if out and hypot(x0 - px, y0 - py) <= tol:
                    out[-1] = (px, py, owner)
                else:
                    append((x0, y0, owner))
                    px, py = x0, y0
                t = sc / (sc - sn)
                v = (x0 + t * (x1 - x0), y0 + t * (y1 - y0), label)
        elif sn < neg_tol_s:  # outside -> strictly inside: enter through edge k
            t = sc / (sc - sn)
            v = (x0 + t * (x1 - x0), y0 + t * (y1 - y0), owner)
        else:  # outside -> outside or on the line: nothing (an on-line vertex comes next)
            continue
        x, y, o = v
        if out and hypot(x - px, y - py) <= tol:
            # zero-length edge from the last vertex to this one: the merged vertex starts
            # this one's edge
            out[-1] = (px, py, o)
        else:
            append(v)
            px, py = x, y
    while len(out) > 3 and hypot(out[-1][0] - out[0][0], out[-1][1] - out[0][1]) <= tol:
        out.pop()
    return out


def _dedupe(poly: list[_Vertex], tol: float) -> list[_Vertex]:
    """Remove edges not longer than ``tol`` (merging their endpoints).

    The rule :func:`_clip` applies to the vertices it emits, as it emits them.
    """
    hypot = math.hypot
    out: list[_Vertex] = []
    for x, y, owner in poly:
        if out:
            px, py, _ = out[-1]
            if hypot(x - px, y - py) <= tol:
                # zero-length edge from out[-1] to here: the merged vertex starts this one's
                # edge
                out[-1] = (px, py, owner)
                continue
        out.append((x, y, owner))
    while len(out) > 3 and hypot(out[-1][0] - out[0][0], out[-1][1] - out[0][1]) <= tol:
        out.pop()
    return out


#: The canonical start is found with :func:`math.atan2` when the smallest angle is this far
#: (radians) from every other and from the wrap at 0: there numpy's arctan2, whose last
#: bits may differ, picks the same vertex; otherwise by numpy's angles themselves.
_ANGLE_MARGIN = 1e-9


def _start_vertex(poly: list[_Vertex]) -> int:
    """Index of the vertex of smallest angle in ``[0, 2 pi)`` seen from the origin.

    The vertex :func:`numpy.argmin` picks from :func:`~encircle.geometry.angles` of the
    vertices (numpy's arctan2 and mod, the wrap of ``2 pi`` to 0; the first minimum).
    Those angles are within a few ulps of :func:`math.atan2`'s, so when the smallest of
    the latter is more than :data:`_ANGLE_MARGIN` below every other and above 0 (no
    vertex near the wrap either) the two pick the same vertex; otherwise (and for
    non-finite vertices, which ``angles`` reports) numpy decides.
    """
    isfinite = math.isfinite
    if len(poly) >= 2 and all(isfinite(x) and isfinite(y) for x, y, _ in poly):
        atan2 = math.atan2
        w = [atan2(y, x) for x, y, _ in poly]
        if min(map(abs, w)) > _ANGLE_MARGIN:
            wrapped = [a if a > 0.0 else a + TWO_PI for a in w]
            low = min(wrapped)
            if sorted(wrapped)[1] > low + _ANGLE_MARGIN:
                return wrapped.index(low)
    return int(np.argmin(angles(np.array([(x, y) for x, y, _ in poly]))))


def _as_cell_input(
    evader: ArrayLike, pursuers: ArrayLike
) -> tuple[NDArray[np.float64], float, float, list[float]]:
    """``(e, e_x, e_y, pursuers' coordinates flat)``, validated as ``as_point``/``as_points``.

    The common input (float arrays of the right shapes, as an observation holds) is checked
    on floats; anything else goes through the validators, which copy, check and report it.
    """
    if (
        type(evader) is np.ndarray
        and type(pursuers) is np.ndarray
        and (evader.dtype is _F64 or evader.dtype == _F64)
        and (pursuers.dtype is _F64 or pursuers.dtype == _F64)
        and evader.shape == (2,)
        and pursuers.ndim == 2
        and pursuers.shape[1] == 2
        and pursuers.shape[0] >= 1
    ):
        ex, ey = evader.tolist()
        flat: list[float] = pursuers.ravel().tolist()
        isfinite = math.isfinite
        if isfinite(ex) and isfinite(ey) and all(map(isfinite, flat)):
            e = evader.copy()
            e.setflags(write=False)
            return e, ex, ey, flat
    e = as_point(evader, "evader")
    P = as_points(pursuers, "pursuers")
    ex, ey = e.tolist()
    return e, ex, ey, P.ravel().tolist()


def evader_cell(
    evader: ArrayLike,
    pursuers: ArrayLike,
    box_half_size: float = DEFAULT_BOX_HALF_SIZE,
) -> EvaderCell:
    """The evader's Voronoi cell among the pursuers, intersected with the virtual box.

    Parameters
    ----------
    evader : array_like, shape (2,)
        The evader's position ``e``.
    pursuers : array_like, shape (N, 2)
        The pursuers' positions (N >= 1; any configuration, see the module docstring).
    box_half_size : float
        Half-side (> 0) of the square virtual boundary centred on the evader
        (default :data:`DEFAULT_BOX_HALF_SIZE`).

    Returns
    -------
    EvaderCell
        Vertices, edge owners and each pursuer's shared edge.

    Raises
    ------
    ValidationError
        Malformed or non-finite positions, or a box size that is not a finite number > 0.

    Notes
    -----
    Computed on Python floats (a few pursuers: cheaper than arrays); every coordinate is
    the result of the same IEEE operations in the same order as the array formulation
    (``p - e``, the clipping in the evader-centred frame, ``+ e`` at the end), and the
    maxima and the canonical start are the same, so the cell does not depend on the
    formulation, bit for bit (``tests/test_speed_voronoi_cells.py`` checks it against the
    array formulation).
    """
    return _evader_cell(evader, pursuers, box_half_size)[0]


#: The shared edges of :func:`_cell_parts`: per pursuer ``(x0, y0, x1, y1)`` in the
#: evader-centred frame, or None for a pursuer that is not a neighbour.
_Shared = list[tuple[float, float, float, float] | None]

#: What :func:`_cell_parts` returns.
_Parts = tuple[NDArray[np.float64], float, float, float, list[_Vertex], list[int], _Shared]


def _evader_cell(
    evader: ArrayLike, pursuers: ArrayLike, box_half_size: float
) -> tuple[EvaderCell, list[float], list[int]]:
    """:func:`evader_cell`, with its shared edges (flat) and owners as Python lists too."""
    return _cell_from_parts(_cell_parts(evader, pursuers, box_half_size))


def _cell_from_parts(parts: _Parts) -> tuple[EvaderCell, list[float], list[int]]:
    """:func:`_evader_cell` from what :func:`_cell_parts` returned."""
    e, ex, ey, b, poly, owners, shared = parts
    n = len(shared)
    K = len(poly)
    start = _start_vertex(poly)
    out: list[float] = []
    for x, y, _ in poly[start:] + poly[:start]:
        out += (x + ex, y + ey)
    owners = owners[start:] + owners[:start]
    owner_arr = np.array(owners, dtype=np.intp)
    owner_arr.setflags(write=False)
    nan = math.nan
    edge_xy: list[float] = []
    for edge in shared:
        if edge is None:
            edge_xy += (nan, nan, nan, nan)
        else:
            x0, y0, x1, y1 = edge
            edge_xy += (x0 + ex, y0 + ey, x1 + ex, y1 + ey)
    # the vertices and the shared edges: read-only views of one read-only buffer
    buffer = np.array(out + edge_xy)
    buffer.setflags(write=False)
    vertices = buffer[: 2 * K].reshape(K, 2)
    shared_arr = buffer[2 * K :].reshape(n, 2, 2)
    cell = EvaderCell(e, vertices, owner_arr, shared_arr, b)
    return cell, edge_xy, owners


def _edge_along(v: _Vertex, w: _Vertex, ax: float, ay: float) -> tuple[float, float, float, float]:
    """The edge ``v -> w`` of a bisector with unit normal ``(ax, ay)``, ordered along it.

    The two-end case of the shared-edge rule of :func:`_cell_parts_flat`: the end of the
    first minimum of ``ay * -x + ax * y`` (the tangent ``(-ay, ax)``, counter-clockwise)
    then that of the first maximum, so ``v`` twice when the two are tied (or NaN).
    """
    x0, y0, _ = v
    x1, y1, _ = w
    a0 = ay * -x0 + ax * y0
    a1 = ay * -x1 + ax * y1
    if a1 < a0:
        return (x1, y1, x0, y0)
    if a1 > a0:
        return (x0, y0, x1, y1)
    return (x0, y0, x0, y0)


def _cell_parts(evader: ArrayLike, pursuers: ArrayLike, box_half_size: float) -> _Parts:
    """The cell in the evader-centred frame, before the canonical rotation.

    Returns ``(e, e_x, e_y, box_half_size, vertices, owners, shared)``: the validated
    evader and box size, the vertices in clipping order (evader-centred), the owners of
    their edges after the shared-edge relabelling, and each pursuer's shared edge
    (evader-centred, see :data:`_Shared`). :func:`_evader_cell` turns them into the
    :class:`EvaderCell`; the batched cells (:mod:`encircle.batch.cells`) store them as
    they are.
    """
    return _cell_parts_flat(evader, pursuers, box_half_size)[0]


def _kernel_parts(
    e: NDArray[np.float64], ex: float, ey: float, b: float, flat: list[float]
) -> _Parts | None:
    """:func:`_cell_parts` by the compiled kernel, or None where it must run itself.

    The kernel (:mod:`encircle._kernels.voronoi`, ``centred``) is this module's code for
    one state, the same IEEE operations in the same order
    (``tests/batch/test_cells_kernel.py`` checks the two against each other), and returns
    the vertices, both owner lists and the evader-centred shared edges packed in one
    array. Its shared edges are NaN for a pursuer that is not a neighbour, where
    :func:`_cell_parts` has None; a real edge's ends are vertices of the cell, so when
    every vertex is finite NaN means None. With a non-finite vertex (coordinates near
    overflow) None is returned and the Python code runs: it keeps such an edge's NaN
    apart from a missing one. So it does when the kernel fails inside Numba (a version
    that cannot compile it): the kernels are switched off for the process
    (:func:`encircle.kernels.disable`, which warns) and None is returned.
    """
    try:
        packed: list[float] = (
            kernels.load("voronoi")
            .cell_parts(
                np.array([ex, ey, b, *flat]), GEOM_RTOL, SUBTRACTION_ULPS * _EPS, ON_EVADER_TOLS
            )
            .tolist()
        )
    except Exception as exc:
        if not kernels.is_kernel_error(exc):  # (only kernels raise Numba's errors)
            raise
        kernels.disable(exc)  # a kernel Numba cannot compile: the reference from now on
        return None
    K = int(packed[0])
    xs = packed[1 : 1 + K]
    ys = packed[1 + K : 1 + 2 * K]
    isfinite = math.isfinite
    if not (all(map(isfinite, xs)) and all(map(isfinite, ys))):
        return None
    owners = [int(o) for o in packed[1 + 2 * K : 1 + 3 * K]]
    poly: list[_Vertex] = list(zip(xs, ys, map(int, packed[1 + 3 * K : 1 + 4 * K]), strict=True))
    it = iter(packed[1 + 4 * K :])
    edges: _Shared = [
        None if x0 != x0 else (x0, y0, x1, y1)
        for x0, y0, x1, y1 in zip(it, it, it, it, strict=True)
    ]
    return e, ex, ey, b, poly, owners, edges


def _cell_parts_flat(
    evader: ArrayLike, pursuers: ArrayLike, box_half_size: float
) -> tuple[_Parts, list[float]]:
    """:func:`_cell_parts`, and the validated pursuers' coordinates flat (``x0, y0, ...``).

    Notes
    -----
    The clipping takes a shortcut that returns what :func:`_clip` returns, the same tuples
    of the same floats, whenever the picture is finite (:data:`_NO_OVERFLOW`) and the box's
    consecutive corners are more than ``tol`` apart; otherwise, and whenever a condition
    below fails, :func:`_clip` runs. Why it is exact:

    * Every polygon of the chain (the box, and every output of :func:`_clip`) has
      ``not hypot(x[k+1] - x[k], y[k+1] - y[k]) <= tol`` for each ``k < K - 1``:
      :func:`_clip` appends a vertex only after that very test against the last kept vertex,
      whose coordinates a merge keeps, and its final pops only shorten the list.
    * In the common case the vertices outside (``s = a0 x + a1 y - c > tol_s``) form one
      cyclic run ``f..l`` whose neighbours ``p = f - 1`` and ``m = l + 1`` are strictly
      inside (``s < -tol_s``). :func:`_clip`'s loop then emits, in index order, every other
      vertex as it is (owner kept), the exit point ``X_p`` on edge ``p`` right after ``v_p``
      (owned by the new label) and the entry point ``X_l`` on edge ``l`` (owner of ``l``),
      by the expressions used here (``s`` recomputed by the same expression is the same
      float). Its merge test between two emitted input vertices ``v_{k-1}, v_k`` is the test
      the polygon already passed, so it cannot merge; only the tests next to ``X_p`` and
      ``X_l`` are made, and if one of them would merge :func:`_clip` runs instead. The
      final pops are :func:`_clip`'s own loop.
    * Emission order: if vertex 0 is outside, :func:`_clip`'s list starts with ``X_l`` (from
      ``k = l``) and ends with ``X_p``; otherwise it is ``v_0 .. v_p, X_p, X_l, v_m ..``.
    """
    e, ex, ey, flat = _as_cell_input(evader, pursuers)
    if type(box_half_size) is float and 0.0 < box_half_size < math.inf:
        b = box_half_size  # what as_positive returns for it
    else:
        b = as_positive(box_half_size, "box_half_size")
    if kernels.enabled():
        parts = _kernel_parts(e, ex, ey, b, flat)
        if parts is not None:
            return parts, flat
    hypot = math.hypot
    rx = [x - ex for x in flat[0::2]]
    ry = [y - ey for y in flat[1::2]]
    # maxima of absolute values are exact, in any order
    absolute = max(abs(ex), abs(ey), max(map(abs, flat)))
    local = max(1.0, b, max(map(abs, rx)), max(map(abs, ry)))
    tol = GEOM_RTOL * local + SUBTRACTION_ULPS * _EPS * absolute
    on_evader = ON_EVADER_TOLS * tol
    n = len(rx)
    poly: list[_Vertex] = [
        (b, -b, BOUNDARY),
        (b, b, BOUNDARY),
        (-b, b, BOUNDARY),
        (-b, -b, BOUNDARY),
    ]
    # the box's consecutive vertices more than tol apart: what the shortcut needs
    box_apart = hypot(0.0, b + b) > tol and hypot(-b - b, 0.0) > tol and hypot(0.0, -b - b) > tol
    # (and coordinates far from overflow: no inf or NaN in the clipping values)
    fast = box_apart and local < _NO_OVERFLOW
    # each pursuer's bisector n . x = c in the evader-centred frame (unit n), or None; the
    # polygon is clipped by each in turn (by _clip, or by the shortcut: the same values)
    lines: list[tuple[float, float, float] | None] = []
    for i, (dx, dy) in enumerate(zip(rx, ry, strict=True)):
        d = hypot(dx, dy)
        if d <= on_evader:
            lines.append(None)
            continue
        a0, a1, c = dx / d, dy / d, 0.5 * d
        lines.append((a0, a1, c))
        if not fast:
            poly = _clip(poly, a0, a1, c, i, tol)
            continue
        # -- _clip(poly, a0, a1, c, i, tol) by the shortcut (see the docstring)
        tol_s = tol * hypot(a0, a1)
        outs = [k for k, (x, y, _) in enumerate(poly) if a0 * x + a1 * y - c > tol_s]
        if not outs:  # max(s) <= tol_s: _clip returns the polygon itself
            continue
        K = len(poly)
        run = len(outs)
        f = outs[0]
        h = outs[-1]
        if h - f + 1 != run:
            # not the one run f..h: one run through the wrap, or several (-> _clip)
            if f != 0 or h != K - 1:
                poly = _clip(poly, a0, a1, c, i, tol)
                continue
            g = 0
            while outs[g + 1] == outs[g] + 1:
                g += 1
            m = outs[g] + 1
            p = outs[g + 1] - 1
            if p - m + 1 != K - run:
                poly = _clip(poly, a0, a1, c, i, tol)
                continue
            h = m - 1
            f = p + 1
        else:
            if run >= K:
                poly = _clip(poly, a0, a1, c, i, tol)
                continue
            p = f - 1 if f else K - 1
            m = h + 1 if h + 1 < K else 0
        neg_tol_s = -tol_s
        x0, y0, _ = poly[p]
        sp = a0 * x0 + a1 * y0 - c
        mx, my, _ = poly[m]
        sm = a0 * mx + a1 * my - c
        if not (sp < neg_tol_s and sm < neg_tol_s):
            poly = _clip(poly, a0, a1, c, i, tol)
            continue
        x1, y1, _ = poly[f]
        t = sp / (sp - (a0 * x1 + a1 * y1 - c))
        xp, yp = x0 + t * (x1 - x0), y0 + t * (y1 - y0)  # X_p: leaving through edge p
        vx, vy, ol = poly[h]
        sc = a0 * vx + a1 * vy - c
        t = sc / (sc - sm)
        xl, yl = vx + t * (mx - vx), vy + t * (my - vy)  # X_l: entering through edge h
        # _clip's merge tests next to X_p and X_l, in its order and operand order
        if hypot(xp - x0, yp - y0) <= tol:  # X_p after v_p
            poly = _clip(poly, a0, a1, c, i, tol)
            continue
        if f > h or f == 0:  # vertex 0 outside: X_l, v_m .. v_p, X_p
            if hypot(mx - xl, my - yl) <= tol:  # v_m after X_l
                poly = _clip(poly, a0, a1, c, i, tol)
                continue
            out = [(xl, yl, ol)]
            out += poly[m : p + 1]
            out.append((xp, yp, i))
        else:  # v_0 .. v_p, X_p, X_l, v_m .. v_{K-1}
            if hypot(xl - xp, yl - yp) <= tol:  # X_l after X_p
                poly = _clip(poly, a0, a1, c, i, tol)
                continue
            out = poly[: p + 1]
            out.append((xp, yp, i))
            out.append((xl, yl, ol))
            if m != 0:
                if hypot(mx - xl, my - yl) <= tol:  # v_m after X_l
                    poly = _clip(poly, a0, a1, c, i, tol)
                    continue
                out += poly[m:]
                if K > 3:
                    # the last and the first vertex are the input's: the polygon of more
                    # than 3 vertices passed the final test below for them (the box: the
                    # box_apart test of that pair), so _clip would pop nothing
                    poly = out
                    continue
        while len(out) > 3 and hypot(out[-1][0] - out[0][0], out[-1][1] - out[0][1]) <= tol:
            out.pop()
        poly = out

    K = len(poly)
    owners = [o for _, _, o in poly]
    last = K - 1
    # whether each edge is longer than tol (`long`, computed when first needed, edge by
    # edge in the common case). With `fast`, every edge but the last (K-1 -> 0) is: the
    # clipping appended each vertex after testing exactly that (see the docstring), and no
    # NaN can make `> tol` differ from `not <= tol`.
    long: list[bool] | None = None
    ks = range(K)
    # shared edges in the evader-centred frame, flat (x0, y0, x1, y1); None: no neighbour
    shared: _Shared = [None] * n
    for i, line in enumerate(lines):
        if line is None:
            continue
        ax, ay, c = line
        # the edges on this bisector: by construction (owners) or geometrically (a
        # coincident pursuer, or a bisector that coincides with a box side)
        on = [abs(ax * x + ay * y - c) <= tol for x, y, _ in poly]
        n_on = on.count(True)
        n_own = owners.count(i)
        if n_on == 2 and n_own == 1 and K > 2:
            own = owners.index(i)
            nxt_own = own + 1 if own < last else 0
            if on[own] and on[nxt_own]:
                # the common case: the two vertices on the line are the ends of the one
                # edge the pursuer owns, so the rule below finds that edge as `geo` (long
                # or not, the edges are [own]); the shared edge is that edge, in the
                # order the two-end rule gives, and no BOUNDARY edge is relabelled
                shared[i] = _edge_along(poly[own], poly[nxt_own], ax, ay)
                continue
        if n_on <= 2 and K > 2:
            # at most one edge has both ends on the line (the general rule below, by
            # cases): the one between the two vertices on it, if they are consecutive
            geo = -1
            if n_on == 2:
                p = on.index(True)
                q = on.index(True, p + 1)
                if q == p + 1:
                    geo = p
                elif p == 0 and q == last:
                    geo = q
                if geo >= 0 and (geo == last or not fast):
                    x0, y0, _ = poly[geo]
                    x1, y1, _ = poly[geo + 1 if geo < last else 0]
                    if not hypot(x1 - x0, y1 - y0) > tol:  # long[geo]
                        geo = -1
            if n_own == 0:
                if geo < 0:
                    continue
                edges = [geo]
            elif n_own == 1:
                own = owners.index(i)
                edges = [own] if geo < 0 or geo == own else sorted((own, geo))
            else:
                edges = [k for k, o in zip(ks, owners, strict=True) if o == i or k == geo]
        else:
            if long is None:
                if fast:
                    x0, y0, _ = poly[last]
                    x1, y1, _ = poly[0]
                    long = [True] * last
                    long.append(hypot(x1 - x0, y1 - y0) > tol)
                else:
                    long = [
                        hypot(q[0] - v[0], q[1] - v[1]) > tol
                        for v, q in zip(poly, poly[1:] + poly[:1], strict=True)
                    ]
            on_nxt = on[1:] + on[:1]
            edges = [
                k
                for k, o, here, there, lg in zip(ks, owners, on, on_nxt, long, strict=True)
                if o == i or (here and there and lg)
            ]
            if not edges:
                continue
        if len(edges) == 1:
            # the general rule below for two ends: first minimum, first maximum
            k = edges[0]
            shared[i] = _edge_along(poly[k], poly[k + 1 if k < last else 0], ax, ay)
        else:
            nxt = poly[1:] + poly[:1]
            ends = [poly[k][:2] for k in edges] + [nxt[k][:2] for k in edges]
            along = [ay * -x + ax * y for x, y in ends]  # tangent (-ay, ax): counter-clockwise
            lo = ends[min(range(len(ends)), key=along.__getitem__)]
            hi = ends[max(range(len(ends)), key=along.__getitem__)]
            shared[i] = (lo[0], lo[1], hi[0], hi[1])
        for k in edges:
            if owners[k] == BOUNDARY:
                owners[k] = i
    return (e, ex, ey, b, poly, owners, shared), flat
