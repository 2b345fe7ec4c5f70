"""Angle-based partitions and the encirclement guaranteed partition (Section IV-A).

Frame and conventions
---------------------
Everything is in the evader-centred frame. A partition (Definition 3) is the start angle
``theta_bar`` and the widths ``theta_0 .. theta_{M-1}`` (positive, summing to ``2*pi``).
Sector ``m`` spans the angles ``[phi_m, phi_{m+1})`` with ``phi_m = theta_bar + sum_{l<m}
theta_l``: **a boundary ray belongs to the sector that starts there** (half-open sectors, so
the sectors are disjoint, as the paper's definition of a partition, just before
Definition 3, requires). The evader's own position (the origin)
has no direction and belongs to no sector.

Theorem 1 holds for the closed sectors too: if ``theta_m + theta_{m+1} <= pi`` for all
``m``, any points picked one from each *closed* sector contain the origin in their *closed*
hull. (If the origin were outside, a line through it would leave all points strictly on one
side, in an open half-plane; the closed half-plane on the other side, an arc of width
``pi``, then holds at least two consecutive boundary rays and so a whole closed sector,
which must contain a point: contradiction.) This is what lets the tube MPC of
:mod:`encircle.tube` hold each guardian in its *closed* sector.

The EGP QP, eq. (ERPQP)
------------------------
The paper's statement mixes 1-based (``alpha_1 .. alpha_M``) and 0-based
(``j in N_{M-1}``) indices. Here, 0-based throughout: the chosen pursuers' angles are sorted
``alpha_0 < ... < alpha_{M-1}`` in ``[0, 2*pi)``, sector ``m`` is to contain ``alpha_m``,
and the constraints read

* (part_q1)   ``alpha_{M-1} - 2*pi + delta <= theta_bar <= alpha_0 - delta``
* (part_q5)   ``alpha_j + delta <= theta_bar + sum_{m=0..j} theta_m <= alpha_{j+1} - delta``,
  ``j = 0 .. M-2``
* (part_q6)   ``theta_m >= delta``
* ``theta_m + theta_{m+1} <= pi`` (cyclically) and ``sum theta_m = 2*pi``.

The strict inequalities of the paper become non-strict with the explicit angular margin
``delta`` (:data:`ANGLE_MARGIN` by default): every chosen pursuer is at least ``delta``
away from its sector's boundary rays, so its sector is unambiguous and the strictness can
be verified in floating point after solving.

Feasibility is known in closed form: the QP is feasible iff every cyclic gap between
consecutive chosen angles lies in ``[2*delta, pi - 2*delta]`` (for ``M >= 4``; shown by
the difference-constraint structure of the constraints, whose only possibly negative
cycles are ``alpha_{a+2j-1} - alpha_a <= j*pi - 2*delta``, which for ``M >= 4`` reduce to
the single-gap condition). The solver is called only on feasible problems, and
infeasibility is reported as a result (:class:`EGP` with ``exists=False``), never as an
exception from inside a solver.

Subset choice (Algorithm 1, step 2 and its Remark)
--------------------------------------------------
Pick ``M`` of the ``N`` pursuers whose directions strictly encircle the evader (the
requirement of the Remark, equivalent to feasibility above) and are close to evenly
spaced (the preference of the Remark; a heuristic, not the optimum), scored by
``sum (gap_m - 2*pi/M)**2``. Without
enumerating the ``C(N, M)`` subsets: for every pursuer as an anchor, the pursuers nearest
to the ``M - 1`` ideal directions ``anchor + 2*pi*m/M`` are taken (one vectorised
``searchsorted``, ``O(N M log N)``); the best valid candidate wins. If no anchored
candidate is valid, a constructive fallback finds a valid subset whenever one exists: a
minimal covering chain (greedy longest jumps ``< pi``, tried from every anchor), then the
largest gaps are split until there are ``M`` pursuers.
"""

from __future__ import annotations

import bisect
import math
import os
import threading
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import daqp
import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle._validate import _numeric_array, _short, as_int, as_nonnegative, as_point, as_points
from encircle.errors import NoEGPError, ValidationError
from encircle.geometry import TWO_PI, angles, geom_tol, wrap_angle

__all__ = [
    "ANGLE_MARGIN",
    "centred_partition",
    "heading_partition",
    "target_partition",
    "TARGET_CLEARANCE",
    "TARGET_CLEARANCE_BONUS",
    "AnglePartition",
    "EGP",
    "theorem1_holds",
    "egp_feasible",
    "solve_egp_qp",
    "choose_subset",
    "find_egp",
]

#: Angular margin (radians) that replaces the strict inequalities of eq. (ERPQP). It is far
#: above the QP solver's accuracy (~1e-12 rad here) so strictness can be checked after
#: solving, and far below any angle that matters geometrically (1e-6 rad is 0.1 mm at
#: 100 m).
ANGLE_MARGIN = 1e-6

#: Tolerance for the Theorem 1 test and for ``sum theta = 2*pi`` on partitions built from
#: floating-point data.
ANGLE_TOL = 1e-9

#: Clearance (radians) beyond the tightening that :func:`target_partition` seeks for the
#: targets once every target is held (robustness to the next step's change of targets).
TARGET_CLEARANCE = 0.05

#: Weight of that clearance against the targets' weighted shortfall: the partition's
#: shortfall is within ``TARGET_CLEARANCE_BONUS * TARGET_CLEARANCE * sum(weights)`` of the least.
TARGET_CLEARANCE_BONUS = 1e-3

#: DAQP primal feasibility tolerance for the EGP QP (its default 1e-6 equals the margin).
_EGP_PRIMAL_TOL = 1e-12


@dataclass(frozen=True, eq=False)
class AnglePartition:
    """An angle-based partition of the plane around the evader (Definition 3).

    Parameters
    ----------
    start : float
        ``theta_bar``, the angle of the first boundary ray (radians).
    widths : array_like, shape (M,)
        ``theta_0 .. theta_{M-1}``: positive, summing to ``2*pi`` (within ``ANGLE_TOL``).
    """

    start: float
    widths: NDArray[np.float64]
    _phi: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            start = float(self.start)
        except (TypeError, ValueError, OverflowError) as exc:
            raise ValidationError(f"partition start must be a number, got {self.start!r}") from exc
        if not math.isfinite(start):
            raise ValidationError(f"partition start must be finite, got {self.start!r}")
        try:
            w = np.array(self.widths, dtype=float).reshape(-1)
        except (TypeError, ValueError, OverflowError) as exc:
            raise ValidationError(f"partition widths must be numbers, got {self.widths!r}") from exc
        wl = w.tolist()
        if w.size < 1 or not all(math.isfinite(v) for v in wl):
            raise ValidationError(f"partition widths must be finite, got {self.widths!r}")
        if any(v <= 0 for v in wl):
            raise ValidationError(f"partition widths must be > 0, got {wl}")
        if abs(float(w.sum()) - TWO_PI) > ANGLE_TOL:
            raise ValidationError(f"partition widths must sum to 2*pi, got sum {w.sum()!r}")
        w.setflags(write=False)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "widths", w)
        # the boundaries, computed once (a partition is immutable); see `boundaries`:
        # start + [0, cumsum(w[:-1])] on floats, the same additions (np.cumsum is the
        # running sum w_0, w_0 + w_1, ...; each element then one addition to start)
        phi_l = [start + 0.0]
        acc = 0.0
        for i, v in enumerate(wl[:-1]):
            acc = v if i == 0 else acc + v
            phi_l.append(start + acc)
        phi = np.array(phi_l, dtype=float)
        phi.setflags(write=False)
        object.__setattr__(self, "_phi", phi)

    @property
    def n_sectors(self) -> int:
        """Number of sectors ``M``."""
        return int(self.widths.size)

    @property
    def boundaries(self) -> NDArray[np.float64]:
        """Boundary angles ``phi_0 .. phi_{M-1}`` (unwrapped: ``phi_0 = start``).

        A new array each time (the values are computed once, at construction).
        """
        phi: NDArray[np.float64] = np.array(self._phi)
        return phi

    def is_encirclement_guaranteed(self, tol: float = ANGLE_TOL) -> bool:
        """Theorem 1: ``theta_m + theta_{m+1} <= pi`` for every consecutive pair.

        Raises
        ------
        ValidationError
            ``tol`` not a finite number ``>= 0``.
        """
        return _theorem1(self.widths.tolist(), _as_angle_tol(tol))  # (widths: validated)

    def sector_of(self, points: ArrayLike, origin: ArrayLike = (0.0, 0.0)) -> NDArray[np.intp]:
        """Index of the sector holding each point (``-1`` for a point at the origin).

        Half-open convention: a point on boundary ray ``phi_m`` is in sector ``m``.
        """
        try:
            pts = np.asarray(points, dtype=float).reshape(-1, 2)
            o = np.asarray(origin, dtype=float)
        except (TypeError, ValueError, OverflowError) as exc:
            raise ValidationError(f"points must be (N, 2) coordinates, got {points!r:.80}") from exc
        if not (np.all(np.isfinite(pts)) and o.shape == (2,) and np.all(np.isfinite(o))):
            raise ValidationError("points and origin must be finite coordinates")
        return np.array(self._sectors(pts - o), dtype=np.intp)

    def _sectors(self, d: NDArray[np.float64]) -> list[int]:
        """:meth:`sector_of` of the finite offsets ``d`` (shape ``(k, 2)``) from the origin.

        The angles are numpy's (:func:`~encircle.geometry.angles`: its ``arctan2`` on the
        columns of ``d``, whose last bits a scalar ``atan2`` need not share); the rest on
        floats, the same operations: ``numpy.mod`` is Python's ``%`` on floats (``fmod``,
        then ``+ 2 pi`` where the signs differ, ``+0.0`` for a zero remainder), the
        boundaries are the sequential sums ``numpy.cumsum`` forms, and ``searchsorted``
        (right) minus one, clipped to ``[0, M - 1]``, is ``bisect_right`` minus one.
        """
        start = self.start
        M = self.widths.size
        edges = [0.0]
        acc = 0.0
        for i, w in enumerate(self.widths.tolist()):
            acc = w if i == 0 else acc + w  # np.cumsum: w_0, w_0 + w_1, ...
            edges.append(acc)
        out: list[int] = []
        for a, (x, y) in zip(angles(d).tolist(), d.tolist(), strict=True):
            if x == 0.0 and y == 0.0:
                out.append(-1)
                continue
            r = (a - start) % TWO_PI
            if r >= TWO_PI:  # wrap_angle: a remainder rounded up to 2 pi is 0
                r = 0.0
            k = bisect.bisect_right(edges, r) - 1
            out.append(0 if k < 0 else M - 1 if k > M - 1 else k)
        return out

    def halfplanes(self, m: int) -> NDArray[np.float64]:
        """Sector ``m`` as a closed cone ``{x : A x <= 0}``; returns ``A`` (2x2, unit rows).

        Row 0 bounds the start ray ``phi_m`` and row 1 the end ray ``phi_{m+1}``. Only
        sectors of width ``<= pi`` are convex; wider ones raise :class:`ValidationError`.
        """
        m = as_int(m, "sector index", minimum=0)
        if not 0 <= m < self.n_sectors:
            raise ValidationError(f"sector index must be in [0, {self.n_sectors}), got {m}")
        if self.widths[m] > math.pi + ANGLE_TOL:
            raise ValidationError(f"sector {m} has width {self.widths[m]!r} > pi and is not convex")
        phi_s = self._phi.item(m)  # float(self.boundaries[m]), without the copy
        phi_e = phi_s + self.widths.item(m)
        return np.array(
            [
                [math.sin(phi_s), -math.cos(phi_s)],
                [-math.sin(phi_e), math.cos(phi_e)],
            ]
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form."""
        return {"start": self.start, "widths": self.widths.tolist()}


def _as_angle_tol(tol: Any) -> float:
    """``tol`` of Theorem 1's test as a float: a finite number ``>= 0`` (else ValidationError)."""
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.integer, np.floating)):
        raise ValidationError(f"tol must be a finite number >= 0, got {tol!r:.80}")
    t = float(tol)
    if not (math.isfinite(t) and t >= 0.0):
        raise ValidationError(f"tol must be a finite number >= 0, got {tol!r}")
    return t


def theorem1_holds(widths: ArrayLike, tol: float = ANGLE_TOL) -> bool:
    """Theorem 1, eq. (angle_part_thm): consecutive widths sum to at most ``pi``.

    Checked cyclically, with ``theta_{M-1} + theta_0`` included, up to ``tol``.

    Parameters
    ----------
    widths : array_like, shape (M,)
        ``theta_0 .. theta_{M-1}`` of an angle-based partition (Definition 3): finite,
        positive (``theta_m > 0``: a zero width is no sector) and summing to ``2*pi``
        within ``ANGLE_TOL`` (the widths :class:`AnglePartition` accepts).
    tol : float
        Slack on each pair sum, ``theta_m + theta_{m+1} <= pi + tol``; finite, ``>= 0``.

    Returns
    -------
    bool
        Whether the partition guarantees encirclement (False when ``M < 2``; with
        ``M < 4`` it cannot hold, Corollary 1).

    Raises
    ------
    ValidationError
        ``widths`` not a 1-D array of finite numbers ``> 0`` summing to ``2*pi``, or
        ``tol`` not a finite number ``>= 0``.
    """
    t = _as_angle_tol(tol)
    try:
        raw = np.asarray(widths)
        w = np.asarray(raw, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValidationError(f"widths must be numbers, got {widths!r:.80}") from exc
    if raw.dtype.kind not in "iuf":
        raise ValidationError(f"widths must be numbers, got {widths!r:.80}")
    if w.ndim != 1:
        raise ValidationError(f"widths must be a 1-D array (M,), got shape {w.shape}")
    wl = w.tolist()
    if not all(math.isfinite(v) for v in wl):
        raise ValidationError(f"widths must be finite, got {wl!r:.80}")
    if any(v <= 0 for v in wl):
        raise ValidationError(f"widths must be > 0 (Definition 3), got {wl!r:.80}")
    with np.errstate(over="ignore"):  # huge widths: the sum is inf, refused below
        total = float(w.sum())  # AnglePartition's test, the same sum
    if abs(total - TWO_PI) > ANGLE_TOL:
        raise ValidationError(f"widths must sum to 2*pi (within {ANGLE_TOL:g}), got sum {total!r}")
    return _theorem1(wl, t)


def _theorem1(w: list[float], tol: float) -> bool:
    """:func:`theorem1_holds` on finite floats: ``w_m + w_{m+1} <= pi + tol``, cyclically.

    The sums of ``w + numpy.roll(w, -1)`` (the same operands, in the same order); a sum
    that overflows is ``inf`` and fails, as there.
    """
    if len(w) < 2:
        return False
    bound = math.pi + tol
    nxt = w[1:] + w[:1]
    return all(a + b <= bound for a, b in zip(w, nxt, strict=True))


def _cyclic_gaps(sorted_angles: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.diff(np.concatenate([sorted_angles, sorted_angles[:1] + TWO_PI]))


def _as_alphas(alphas: ArrayLike) -> NDArray[np.float64]:
    """``alphas`` as a 1-D float array of finite angles (else ValidationError).

    The same values as ``np.asarray(alphas, dtype=float)``; any length is accepted (fewer
    than 4 angles is an answer, not an error, for :func:`egp_feasible` and
    :func:`solve_egp_qp`).
    """
    a = _numeric_array(alphas, "alphas", "a 1-D array of numbers (angles)", ValidationError)
    if a.ndim != 1:
        raise ValidationError(f"alphas must be a 1-D array (M,), got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValidationError(f"alphas must be finite angles, got {_short(a.tolist())}")
    return a


def egp_feasible(alphas: ArrayLike, margin: float = ANGLE_MARGIN) -> bool:
    """Whether eq. (ERPQP) is feasible for these pursuer angles (closed form, see module).

    True iff there are at least 4 angles and every cyclic gap between consecutive sorted
    angles is in ``[2*margin, pi - 2*margin]``.

    Parameters
    ----------
    alphas : array_like, shape (M,)
        Pursuer angles (radians, any order, any branch): finite numbers. Fewer than 4
        give False.
    margin : float
        The angular margin ``>= 0`` (finite; 0 gives the non-strict closed form).

    Returns
    -------
    bool
        Whether eq. (ERPQP) is feasible.

    Raises
    ------
    ValidationError
        ``alphas`` not a 1-D array of finite numbers, or ``margin`` not a finite number
        ``>= 0``.
    """
    as_nonnegative(margin, "margin")  # checked; the value is used as given
    a = np.sort(wrap_angle(_as_alphas(alphas)))
    if a.size < 4:
        return False
    g = _cyclic_gaps(a)
    return bool(np.all(g >= 2 * margin) and np.all(g <= math.pi - 2 * margin))


@dataclass(frozen=True)
class EGPQPResult:
    """Outcome of eq. (ERPQP) for one ordered set of angles."""

    status: str  # "optimal", "infeasible" or "solver-failure"
    partition: AnglePartition | None
    message: str = ""


def solve_egp_qp(alphas: ArrayLike, margin: float = ANGLE_MARGIN) -> EGPQPResult:
    """Solve eq. (ERPQP) for the given pursuer angles (any order; sorted internally).

    Sector ``m`` of the returned partition holds the ``m``-th smallest angle in
    ``[0, 2*pi)``. Infeasibility is a result (``status="infeasible"``), not an exception.

    Parameters
    ----------
    alphas : array_like, shape (M,)
        Pursuer angles (radians): finite numbers. Fewer than 4 (or gaps outside
        ``[2*margin, pi - 2*margin]``) give ``status="infeasible"``.
    margin : float
        The angular margin ``>= 0`` (finite) replacing the strict inequalities.

    Returns
    -------
    EGPQPResult
        ``"optimal"`` with the partition, ``"infeasible"`` or ``"solver-failure"``.

    Raises
    ------
    ValidationError
        ``alphas`` not a 1-D array of finite numbers, or ``margin`` not a finite number
        ``>= 0``.
    """
    as_nonnegative(margin, "margin")  # checked; the value is used as given
    a = np.sort(wrap_angle(_as_alphas(alphas)))
    return _egp_qp(a, margin)


#: ``M -> (H, f, A, sense)`` of eq. (ERPQP): they depend on ``M`` alone. Private templates:
#: every solve gets copies (DAQP's bindings need writable buffers).
_EGP_QP_DATA: dict[int, tuple[NDArray[Any], ...]] = {}


def _egp_qp_data(M: int) -> tuple[NDArray[Any], ...]:
    """Copies of the angle-independent data ``(H, f, A, sense)`` of eq. (ERPQP) for ``M``."""
    data = _EGP_QP_DATA.get(M)
    if data is None:
        n = M + 1  # y = (theta_bar, theta_0, ..., theta_{M-1})
        H = 2.0 * np.eye(n)
        f = np.concatenate([[0.0], np.full(M, -2.0 * TWO_PI / M)])
        A = np.zeros((2 * M, n))
        # (part_q5): boundaries phi_{j+1} = theta_bar + sum_{m<=j} theta_m, j = 0 .. M-2
        A[: M - 1, 0] = 1.0
        A[: M - 1, 1:] = np.tri(M - 1, M)
        # theta_m + theta_{m+1} <= pi, cyclically
        m = np.arange(M)
        A[M - 1 + m, 1 + m] = 1.0
        A[M - 1 + m, 1 + (m + 1) % M] = 1.0
        # sum theta = 2 pi (equality)
        A[2 * M - 1, 1:] = 1.0
        sense = np.zeros(1 + M + 2 * M, dtype=np.int32)
        sense[-1] = 5  # equality
        data = _EGP_QP_DATA.setdefault(M, (H, f, A, sense))  # (a race stores equal data)
    return tuple(x.copy() for x in data)


def _egp_qp(a: NDArray[np.float64], margin: float) -> EGPQPResult:
    """:func:`solve_egp_qp` of angles already wrapped to ``[0, 2 pi)`` and sorted.

    The bounds are formed on floats (the same subtractions and additions as the array
    expressions), the angle-independent data come from :func:`_egp_qp_data`, and the
    answer is verified as before: Theorem 1 and each angle in its own sector (the unit
    vectors of the angles, by numpy's ``cos`` and ``sin`` on the array of angles).
    """
    M = int(a.size)
    if M < 4:
        return EGPQPResult("infeasible", None, f"an EGP needs at least 4 sectors, got {M}")
    al = a.tolist()
    # _cyclic_gaps(a): a_1 - a_0, ..., (a_0 + 2 pi) - a_{M-1}
    g = [y - x for x, y in zip(al, [*al[1:], al[0] + TWO_PI], strict=True)]
    # egp_feasible(a, margin), on the angles already wrapped and sorted
    # (each gap tested, as np.all does: a NaN gap fails both tests)
    lo_ok = all(x >= 2 * margin for x in g)
    if not (lo_ok and all(x <= math.pi - 2 * margin for x in g)):
        ga = np.array(g)
        return EGPQPResult(
            "infeasible",
            None,
            f"angular gaps must be in [2*margin, pi - 2*margin]; smallest {ga.min():.6g}, "
            f"largest {ga.max():.6g} rad",
        )
    H, f, A, sense = _egp_qp_data(M)
    inf, pi = math.inf, math.pi
    # simple bounds first: (part_q1) on theta_bar, (part_q6) on theta_m; then the rows
    # (part_q5), the pairs theta_m + theta_{m+1} <= pi and the sum (equality)
    b_lo = np.array(
        [al[-1] - TWO_PI + margin]
        + [margin] * M
        + [x + margin for x in al[:-1]]
        + [-inf] * M
        + [TWO_PI]
    )
    b_hi = np.array(
        [al[0] - margin] + [pi] * M + [x - margin for x in al[1:]] + [pi] * M + [TWO_PI]
    )
    x, _, exitflag, _ = daqp.solve(H, f, A, b_hi, b_lo, sense, primal_tol=_EGP_PRIMAL_TOL)
    if exitflag < 1:
        return EGPQPResult("solver-failure", None, f"DAQP exit flag {exitflag}")
    widths = np.asarray(x[1:], dtype=float)
    widths = widths * (TWO_PI / widths.sum())  # remove the solver's rounding of the sum
    part = AnglePartition(float(x[0]), widths)
    ok = part.is_encirclement_guaranteed() and part._sectors(
        np.column_stack([np.cos(a), np.sin(a)])
    ) == list(range(M))
    if not ok:
        return EGPQPResult("solver-failure", None, "solution failed verification")
    return EGPQPResult("optimal", part)


@dataclass(frozen=True, eq=False)
class EGP:
    """Result of Algorithm 1: an encirclement guaranteed partition, or why there is none.

    Attributes
    ----------
    exists : bool
        Whether an EGP with the requested number of sectors was found.
    start : float
        ``theta_bar`` (radians); NaN when ``exists`` is False.
    widths : ndarray, shape (M,)
        ``theta_0 .. theta_{M-1}``; empty when ``exists`` is False.
    pursuers : ndarray of int, shape (M,)
        Index of the pursuer chosen for each sector (``pursuers[m]`` lies in sector ``m``);
        empty when ``exists`` is False.
    evader : ndarray, shape (2,)
        The evader position the angles were measured from.
    reason : str
        Why no EGP exists (empty when one does).
    """

    exists: bool
    start: float
    widths: NDArray[np.float64]
    pursuers: NDArray[np.intp]
    evader: NDArray[np.float64]
    reason: str = ""
    partition: AnglePartition | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        """Make ``widths``, ``pursuers`` and ``evader`` read-only (views: no copy).

        The arrays given are not changed; the EGP's own views of them refuse writes
        (``ValueError: assignment destination is read-only``), as a frozen result should.
        """
        for name in ("widths", "pursuers", "evader"):
            view = np.asarray(getattr(self, name)).view()
            view.setflags(write=False)
            object.__setattr__(self, name, view)

    @classmethod
    def none(cls, evader: ArrayLike, reason: str) -> EGP:
        """The answer "no EGP exists", for the evader at ``evader``, with its ``reason``."""
        return cls(
            False,
            math.nan,
            np.zeros(0),
            np.zeros(0, dtype=np.intp),
            np.asarray(evader, float),
            reason,
            None,
        )

    @property
    def n_sectors(self) -> int:
        """Number of sectors (0 when no EGP exists)."""
        return int(self.widths.size)

    def require(self) -> AnglePartition:
        """The partition, or :class:`~encircle.errors.NoEGPError` with the reason."""
        if not self.exists or self.partition is None:
            raise NoEGPError(f"no encirclement guaranteed partition: {self.reason}")
        return self.partition

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form."""
        return {
            "exists": self.exists,
            "start": self.start if self.exists else None,
            "widths": self.widths.tolist(),
            "pursuers": [int(i) for i in self.pursuers],
            "evader": self.evader.tolist(),
            "reason": self.reason,
        }


def _no_egp(evader: NDArray[np.float64], reason: str) -> EGP:
    return EGP.none(evader, reason)


def _score(sorted_sel: NDArray[np.float64], M: int) -> NDArray[np.float64]:
    """Even-spacing score of candidate subsets (rows sorted, unwrapped)."""
    gaps = np.diff(np.concatenate([sorted_sel, sorted_sel[:, :1] + TWO_PI], axis=1), axis=1)
    return np.asarray(np.sum((gaps - TWO_PI / M) ** 2, axis=1), dtype=float)


def _valid(sorted_sel: NDArray[np.float64], margin: float) -> NDArray[np.bool_]:
    gaps = np.diff(np.concatenate([sorted_sel, sorted_sel[:, :1] + TWO_PI], axis=1), axis=1)
    return np.asarray(np.all((gaps >= 2 * margin) & (gaps <= math.pi - 2 * margin), axis=1))


def choose_subset(
    alphas: ArrayLike, sectors: int, margin: float = ANGLE_MARGIN
) -> NDArray[np.intp] | None:
    """Indices of ``sectors`` pursuers admitting an EGP, chosen to be close to evenly spaced.

    Returns ``None`` exactly when no such subset exists. The spacing is a heuristic (the
    module docstring): a subset found is always valid, but another valid subset may be
    more evenly spaced. Never enumerates all subsets: cost is
    ``O(N * sectors * log N)`` (see the module docstring).
    """
    raw = np.asarray(alphas, dtype=float).reshape(-1)
    if not np.isfinite(raw).all():
        raise ValidationError(f"alphas must be finite angles, got {raw.tolist()!r:.80}")
    a_all = wrap_angle(raw)
    M = int(sectors)
    n = a_all.size
    if n < M or M < 4:
        return None
    order = np.argsort(a_all, kind="stable")
    a = a_all[order]
    ext = np.concatenate([a - TWO_PI, a, a + TWO_PI])
    ext_idx = np.concatenate([np.arange(n)] * 3)

    # 1) anchored even-spacing candidates, all anchors at once
    targets = a[:, None] + (TWO_PI / M) * np.arange(M)[None, :]  # (n, M)
    pos = np.searchsorted(ext, targets)
    pos = np.clip(pos, 1, ext.size - 1)
    left, right = ext[pos - 1], ext[pos]
    pick = np.where(targets - left <= right - targets, pos - 1, pos)
    pick[:, 0] = n + np.arange(n)  # the anchor itself
    sel = ext_idx[pick]  # indices into sorted array
    sel_sorted = np.sort(sel, axis=1)
    distinct = np.all(np.diff(sel_sorted, axis=1) > 0, axis=1)
    sel_ang = a[sel_sorted]
    ok = distinct & _valid(sel_ang, margin)
    if np.any(ok):
        scores = np.where(ok, _score(sel_ang, M), np.inf)
        best = int(np.argmin(scores))
        return np.asarray(order[sel_sorted[best]], dtype=np.intp)

    # 2) constructive fallback: minimal covering chain, then split the largest gaps
    chain = _min_chain(a, margin)
    if chain is None or len(chain) > M:
        return None
    chosen = sorted(chain)
    while len(chosen) < M:
        ang = a[chosen]
        gaps = _cyclic_gaps(ang)
        best_k, best_val = -1, math.inf
        for g_i in np.argsort(-gaps, kind="stable"):
            lo_a = ang[g_i]
            hi_a = lo_a + gaps[g_i]
            mid = 0.5 * (lo_a + hi_a)
            for k in range(n):
                if k in chosen:
                    continue
                ak = a[k] if a[k] >= lo_a else a[k] + TWO_PI
                if ak - lo_a >= 2 * margin and hi_a - ak >= 2 * margin:
                    val = abs(ak - mid)
                    if val < best_val:
                        best_k, best_val = k, val
            if best_k >= 0:
                break
        if best_k < 0:
            return None
        chosen = sorted([*chosen, best_k])
    return np.asarray(order[np.array(chosen)], dtype=np.intp)


def _min_chain(a: NDArray[np.float64], margin: float) -> list[int] | None:
    """Smallest set of sorted-angle indices with all cyclic gaps in the valid range.

    From every anchor, jump greedily to the farthest angle within ``pi - 2*margin`` until
    the anchor can be reached again; the shortest valid chain over all anchors is
    returned (``None`` if there is none).
    """
    n = a.size
    ext = np.concatenate([a, a + TWO_PI])
    limit = math.pi - 2 * margin
    reach = np.searchsorted(ext, ext + limit, side="right") - 1
    best: list[int] | None = None
    for s in range(n):
        chain, cur = [s], s
        while ext[s] + TWO_PI - ext[cur] > limit:
            nxt = int(reach[cur])
            if nxt <= cur or nxt >= s + n or ext[nxt] - ext[cur] < 2 * margin:
                chain = []
                break
            cur = nxt
            chain.append(cur % n)
            if best is not None and len(chain) >= len(best):
                break
        if not chain or (best is not None and len(chain) >= len(best)):
            continue
        gaps = _cyclic_gaps(np.sort(a[chain]))
        if np.all(gaps >= 2 * margin) and np.all(gaps <= limit):
            best = chain
    return best


#: Results of :func:`find_egp` and :func:`centred_partition` by their exact inputs (the
#: bytes of the float64 arrays and every other argument): both are pure, deterministic
#: functions of these (DAQP and HiGHS from a cold start), so a repeated start (another
#: evader or seed on the same scenario) reuses the answer bit for bit. Bounded, least
#: recently used out.
_MEMO_SIZE = 256
_EGP_MEMO: OrderedDict[tuple[Any, ...], EGP] = OrderedDict()
_CENTRED_MEMO: OrderedDict[tuple[Any, ...], AnglePartition] = OrderedDict()
_MEMO_LOCK = threading.Lock()


def _memo_get(memo: OrderedDict[tuple[Any, ...], Any], key: tuple[Any, ...]) -> Any:
    """The entry of ``key`` (marked recently used), or None."""
    with _MEMO_LOCK:
        hit = memo.get(key)
        if hit is not None:
            memo.move_to_end(key)
        return hit


def _memo_put(memo: OrderedDict[tuple[Any, ...], Any], key: tuple[Any, ...], value: Any) -> None:
    """Store ``value`` under ``key``, dropping the least recently used beyond the bound."""
    with _MEMO_LOCK:
        memo[key] = value
        memo.move_to_end(key)
        while len(memo) > _MEMO_SIZE:
            memo.popitem(last=False)


def _fresh_egp(egp: EGP) -> EGP:
    """A copy of a stored :class:`EGP`: its own (writable) ``pursuers`` array.

    The read-only arrays (``widths``, ``evader``) and the partition (immutable) are shared.
    """
    return EGP(
        egp.exists,
        egp.start,
        egp.widths,
        np.array(egp.pursuers),
        egp.evader,
        egp.reason,
        egp.partition,
    )


def find_egp(
    pursuers: ArrayLike,
    evader: ArrayLike,
    sectors: int = 4,
    *,
    margin: float = ANGLE_MARGIN,
) -> EGP:
    """Algorithm 1: an encirclement guaranteed partition with ``sectors`` sectors.

    Parameters
    ----------
    pursuers : array_like, shape (N, 2)
        Pursuer positions.
    evader : array_like, shape (2,)
        Evader position (the origin of the partition's frame).
    sectors : int
        ``M``, with ``4 <= M <= N`` (Corollary 1 rules out fewer than 4).
    margin : float
        Angular margin replacing the strict inequalities of eq. (ERPQP).

    Returns
    -------
    EGP
        ``exists=True`` with the partition, its start and widths, and the chosen pursuer
        of each sector; or ``exists=False`` with the reason (evader not strictly
        encircled, too few pursuers at distinct directions, ...). Bad arguments (shapes,
        NaN, ``sectors < 4``) raise :class:`~encircle.errors.ValidationError`.
    """
    p = as_points(pursuers, "pursuers")
    e = as_point(evader, "evader")
    M = as_int(sectors, "sectors", minimum=4)
    if not (isinstance(margin, (int, float)) and 0 < margin < math.pi / 8):
        raise ValidationError(f"margin must be in (0, pi/8), got {margin!r}")
    if p.shape[0] < M:
        raise ValidationError(
            f"an EGP with sectors={M} needs at least {M} pursuers, got {p.shape[0]}"
        )
    key = (p.shape, p.dtype.str, p.tobytes(), e.dtype.str, e.tobytes(), M, margin, type(margin))
    hit = _memo_get(_EGP_MEMO, key)
    if hit is not None:
        return _fresh_egp(hit)
    egp = _find_egp(p, e, M, margin)
    _memo_put(_EGP_MEMO, key, _fresh_egp(egp))
    return egp


def _apart(a: float, b: float, digits: int = 6) -> tuple[str, str]:
    """``a`` and ``b`` with ``digits`` significant digits, or more until they read apart."""
    while digits < 17 and f"{a:.{digits}g}" == f"{b:.{digits}g}":
        digits += 1
    return f"{a:.{digits}g}", f"{b:.{digits}g}"


def _find_egp(p: NDArray[np.float64], e: NDArray[np.float64], M: int, margin: float) -> EGP:
    """:func:`find_egp` on validated arguments, without the memo (Algorithm 1 itself)."""
    d = p - e
    tol = geom_tol(p, e)
    usable = np.flatnonzero(np.hypot(d[:, 0], d[:, 1]) > tol)
    if usable.size < M:
        return _no_egp(
            e,
            f"only {usable.size} pursuers are away from the evader (farther than the "
            f"geometry's tolerance {tol:.3g}), fewer than the {M} sectors",
        )
    alpha = angles(d[usable])
    sub = choose_subset(alpha, M, margin)
    if sub is None:
        a = np.sort(alpha)
        gap = float(_cyclic_gaps(a).max()) if a.size else TWO_PI
        if gap > math.pi - 2 * margin:
            limit = math.pi - 2 * margin
            g_rad, l_rad = _apart(gap, limit)
            g_deg, l_deg = _apart(math.degrees(gap), math.degrees(limit), 4)
            reason = (
                f"the evader is not strictly encircled: largest angular gap between "
                f"pursuers is {g_rad} rad = {g_deg}° (needs <= pi - 2*margin = {l_rad} rad "
                f"= {l_deg}°)"
            )
        else:
            reason = f"no {M} pursuers at distinct directions (margin {margin}) encircle it"
        return _no_egp(e, reason)
    # solve_egp_qp(alpha[sub], margin): the angles are wrapped already (wrap_angle leaves
    # an angle in [0, 2 pi) as it is), so only sorted
    res = _egp_qp(np.sort(alpha[sub]), margin)
    if res.partition is None:
        return _no_egp(e, f"EGP QP {res.status}: {res.message}")
    chosen = usable[sub]
    # sector_of(p[chosen], e) on the validated positions: the same offsets p - e
    sec = res.partition._sectors(p[chosen] - e)
    ordered = np.empty(M, dtype=np.intp)
    ordered[sec] = chosen
    part = res.partition
    return EGP(True, part.start, part.widths, ordered, e, "", part)


def _theorem1_row(n: int, M: int, m: int) -> tuple[NDArray[np.float64], float]:
    """The Theorem 1 row ``phi_{m+2} - phi_m <= pi`` (``theta_m + theta_{m+1} <= pi``).

    Over ``n`` variables whose first ``M`` are the boundaries, with the wrap-around of
    ``2 pi``.
    """
    r = np.zeros(n)
    j = m + 2
    r[j % M] += 1.0
    r[m] -= 1.0
    return r, math.pi - TWO_PI * (j // M)


def _boundary_rows(a: NDArray[np.float64], n: int) -> tuple[list[NDArray[np.float64]], list[float]]:
    """The boundary LPs' shared rows over ``n`` variables ``(phi_0..phi_{M-1}, c, ...)``.

    For guardian angles ``a`` (increasing, one turn): every boundary ``phi_m`` at least ``c``
    from both guardians it separates (``alpha_{m-1} + c <= phi_m <= alpha_m - c``) and every
    sector at most ``pi`` wide (``phi_{m+2} - phi_m <= pi`` with the wrap-around, Theorem 1).
    """
    M = a.size
    prev = np.concatenate([[a[-1] - TWO_PI], a[:-1]])  # alpha_{m-1}
    rows: list[NDArray[np.float64]] = []
    rhs: list[float] = []
    for m in range(M):
        r = np.zeros(n)
        r[m], r[M] = -1.0, 1.0  # alpha_{m-1} + c - phi_m <= 0
        rows.append(r)
        rhs.append(-float(prev[m]))
        r = np.zeros(n)
        r[m], r[M] = 1.0, 1.0  # phi_m + c <= alpha_m
        rows.append(r)
        rhs.append(float(a[m]))
        r, b = _theorem1_row(n, M, m)
        rows.append(r)
        rhs.append(b)
    return rows, rhs


#: scipy's linprog turns its ``tol`` (default 1e-9) into this feasibility check of the answer
#: (``sqrt(tol) * 10``, ``scipy.optimize._linprog_util._check_result``).
_LINPROG_CHECK_TOL = math.sqrt(1e-9) * 10

#: HiGHS option sets of :func:`_highs_lp`, by primal tolerance (None: HiGHS's default).
_HIGHS_OPTIONS: dict[float | None, Any] = {}


def _highs_lp(
    cost: NDArray[np.float64],
    A_ub: NDArray[np.float64],
    b_ub: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    primal_tol: float | None = None,
) -> tuple[int, NDArray[np.float64] | None, float | None]:
    """``min cost.x  s.t.  A_ub x <= b_ub, lower <= x <= upper`` with HiGHS, as ``linprog``.

    The same model, options and answer check as
    ``scipy.optimize.linprog(method="highs")`` (the matrix in compressed columns without
    its zeros, infinite bounds at ``kHighsInf``, presolve on, dual simplex, silent; the
    answer refused unless HiGHS reports optimal and it satisfies the bounds and rows to
    ``sqrt(1e-9) * 10``), without the wrapper's input parsing and result objects (about
    5x its cost on these few-variable LPs). The solver sees the same data, so the answer
    is the same to the bit.

    Parameters
    ----------
    cost : ndarray, shape (n,)
        The objective.
    A_ub : ndarray, shape (m, n)
        Dense inequality rows.
    b_ub : ndarray, shape (m,)
        Their right-hand sides.
    lower, upper : ndarray, shape (n,)
        Variable bounds (``-inf``/``inf`` for none).
    primal_tol : float, optional
        HiGHS's ``primal_feasibility_tolerance`` (default: HiGHS's own).

    Returns
    -------
    (status, x, fun)
        ``status`` 0 (optimal and checked; ``x`` and ``fun`` the solution and objective) or
        not 0 (``x`` and ``fun`` then None), as ``linprog``'s ``status``.
    """
    global _HIGHS_DIRECT
    if _HIGHS_DIRECT:
        try:
            return _highs_direct(cost, A_ub, b_ub, lower, upper, primal_tol)
        except (ImportError, AttributeError, TypeError):  # pragma: no cover - scipy layout
            # another scipy's private HiGHS bindings: the public wrapper from now on (the
            # same solver; the answer is then linprog's own)
            _HIGHS_DIRECT = False
    return _linprog_lp(cost, A_ub, b_ub, lower, upper, primal_tol)


#: Whether :func:`_highs_lp` calls scipy's HiGHS bindings directly (False once they fail).
_HIGHS_DIRECT = True


def _highs_direct(
    cost: NDArray[np.float64],
    A_ub: NDArray[np.float64],
    b_ub: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    primal_tol: float | None,
) -> tuple[int, NDArray[np.float64] | None, float | None]:
    """:func:`_highs_lp` through scipy's (private) HiGHS bindings."""
    from scipy.optimize._highspy import _core as hc

    c = np.ascontiguousarray(cost, dtype=float)
    A = np.asarray(A_ub, dtype=float)
    m, n = A.shape
    # compressed columns without explicit zeros, row indices increasing within a column
    if m * n <= _FLOAT_LP_ENTRIES:
        # the entries np.nonzero(A.T != 0.0) selects, in its order, gathered on floats (the
        # same doubles; a NaN is kept, as `!= 0.0` keeps it): cheaper for these small LPs
        rows_l = A.tolist()
        start: Any = [0]
        index: Any = []
        value: Any = []
        for j in range(n):
            for i in range(m):
                v = rows_l[i][j]
                if v != 0.0:
                    index.append(i)
                    value.append(v)
            start.append(len(index))
    else:  # a large LP (many sectors): the same entries by array operations
        At = A.T
        nz = At != 0.0
        cols, rws = np.nonzero(nz)
        start = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(np.count_nonzero(nz, axis=1), out=start[1:])
        index = rws.astype(np.int32)
        value = At[cols, rws]
    inf = hc.kHighsInf
    lo_l = np.asarray(lower, dtype=float).tolist()
    up_l = np.asarray(upper, dtype=float).tolist()
    rhs = _highs_inf(b_ub, inf)
    lp = hc.HighsLp()
    lp.num_col_ = n
    lp.num_row_ = m
    lp.a_matrix_.num_col_ = n
    lp.a_matrix_.num_row_ = m
    lp.a_matrix_.format_ = hc.MatrixFormat.kColwise
    lp.col_cost_ = c
    lp.col_lower_ = _highs_inf_list(lo_l, inf)
    lp.col_upper_ = _highs_inf_list(up_l, inf)
    lp.row_lower_ = [-inf] * m
    lp.row_upper_ = rhs
    lp.a_matrix_.start_ = start
    lp.a_matrix_.index_ = index
    lp.a_matrix_.value_ = value
    highs = _highs_solver(hc)
    opts = _HIGHS_OPTIONS.get(primal_tol)
    if opts is None:  # built once per tolerance (passOptions copies them into the solver)
        opts = hc.HighsOptions()
        opts.presolve = "on"
        opts.highs_debug_level = hc.HighsDebugLevel.kHighsDebugLevelNone
        opts.log_to_console = False
        opts.output_flag = False
        if primal_tol is not None:
            opts.primal_feasibility_tolerance = primal_tol
        opts.simplex_strategy = hc.simplex_constants.SimplexStrategy.kSimplexStrategyDual
        _HIGHS_OPTIONS[primal_tol] = opts
    if highs.passOptions(opts) == hc.HighsStatus.kError:
        return 4, None, None
    if highs.passModel(lp) == hc.HighsStatus.kError:
        return 4, None, None
    if highs.run() == hc.HighsStatus.kError:
        return 4, None, None
    if highs.getModelStatus() != hc.HighsModelStatus.kOptimal:
        return 2, None, None
    fun = float(highs.getInfo().objective_function_value)
    sol = highs.getSolution()
    x = np.array(sol.col_value)
    tol = _LINPROG_CHECK_TOL
    # linprog's check on floats: the same subtractions and comparisons, element by element
    # (x - bounds and rhs - row values, each one IEEE operation as numpy's)
    xl = x.tolist()
    slack = [r - v for r, v in zip(rhs.tolist(), sol.row_value, strict=True)]
    if (
        any(v != v for v in xl)
        or math.isnan(fun)
        or any(s != s for s in slack)
        or not all(
            v >= lo - tol and v <= hi + tol for v, lo, hi in zip(xl, lo_l, up_l, strict=True)
        )
        or any(s < -tol for s in slack)
    ):
        return 4, None, None
    return 0, x, fun


#: Each thread's HiGHS instance (and the process it was made in): creating one costs
#: about as much as solving these LPs, so an instance is kept and its model cleared.
_HIGHS_LOCAL = threading.local()


def _highs_solver(hc: Any) -> Any:
    """The calling thread's HiGHS instance, its model and solver data cleared.

    ``clearModel`` leaves an instance as a new one holding no model (the options are
    passed again by the caller before every solve), so each LP is solved from the same
    state as on a fresh instance; ``tests/test_partition_lp.py`` checks the answers are
    the same, bit for bit, in any order. A forked child makes its own instance.
    """
    pid = os.getpid()
    local = _HIGHS_LOCAL
    highs = getattr(local, "highs", None)
    if highs is None or local.pid != pid:
        highs = hc._Highs()
        local.highs, local.pid = highs, pid
    else:
        highs.clearModel()
    return highs


#: Up to this many matrix entries (``m * n``) the centred and re-partition LPs are handed
#: to HiGHS from Python lists (the few-sector LPs of every start); larger ones from arrays.
_FLOAT_LP_ENTRIES = 4096


def _highs_inf_list(v: list[float], inf: float) -> list[float]:
    """:func:`_highs_inf` on floats: infinities at ``+-inf`` (``np.sign(v) * inf``, exact)."""
    return [inf if w == math.inf else -inf if w == -math.inf else w for w in v]


def _highs_inf(v: NDArray[np.float64], inf: float) -> NDArray[np.float64]:
    """A float copy of ``v`` with its infinities at HiGHS's infinity (as ``linprog``)."""
    out = np.array(v, dtype=float)
    big = np.isinf(out)
    out[big] = np.sign(out[big]) * inf
    return out


def _linprog_lp(
    cost: NDArray[np.float64],
    A_ub: NDArray[np.float64],
    b_ub: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    primal_tol: float | None = None,
) -> tuple[int, NDArray[np.float64] | None, float | None]:
    """:func:`_highs_lp` through ``scipy.optimize.linprog`` (the reference path)."""
    from scipy.optimize import linprog

    bounds = [
        (None if math.isinf(lo) else float(lo), None if math.isinf(hi) else float(hi))
        for lo, hi in zip(lower.tolist(), upper.tolist(), strict=True)
    ]
    options = {} if primal_tol is None else {"primal_feasibility_tolerance": primal_tol}
    res = linprog(cost, A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs", options=options)
    if res.status != 0 or res.x is None:
        return int(res.status) or 4, None, None
    return 0, np.asarray(res.x, dtype=float), float(res.fun)


def centred_partition(
    guardian_angles: ArrayLike, *, margin: float = ANGLE_MARGIN
) -> AnglePartition:
    """The EGP for these guardians whose guardians are farthest (in angle) from every ray.

    The paper's QP, eq. (ERPQP), pulls the start ray toward angle 0 (its ``theta_bar^2``
    term) and can leave a guardian ``margin`` from a ray; a guardian on a ray must spend
    its tube's room keeping out of the neighbouring sector. This LP keeps one guardian per
    sector and Theorem 1, and maximises the smallest angular clearance ``c`` between a
    guardian and its sector's rays:

        max c  s.t.  alpha_{m-1} + c <= phi_m <= alpha_m - c,
                     phi_{m+2} - phi_m <= pi  (theta_m + theta_{m+1} <= pi), cyclically,

    over the boundary angles ``phi_m`` (sector ``m`` is ``[phi_m, phi_{m+1})`` and holds
    ``alpha_m``, with ``phi_M = phi_0 + 2 pi``), solved with HiGHS
    (:func:`scipy.optimize.linprog`), deterministic.

    Parameters
    ----------
    guardian_angles : array_like, shape (M,)
        The guardians' angles around the evader, ``M >= 4``, sorted increasingly in
        ``[alpha_0, alpha_0 + 2 pi)``; sector ``m`` will hold ``alpha_m``.
    margin : float
        Smallest clearance accepted (the strict inequalities of eq. (ERPQP)).

    Returns
    -------
    AnglePartition

    Raises
    ------
    NoEGPError
        The guardians admit no EGP with clearance ``margin`` (a gap wider than pi).
    """
    a = np.asarray(guardian_angles, dtype=float).reshape(-1)
    M = a.size
    if M < 4 or not np.all(np.isfinite(a)) or np.any(np.diff(a) <= 0) or a[-1] - a[0] >= TWO_PI:
        raise ValidationError(
            f"guardian_angles must be >= 4 increasing angles within one turn, got {a.tolist()}"
        )
    key = (a.dtype.str, a.tobytes(), margin, type(margin))
    hit = _memo_get(_CENTRED_MEMO, key)
    if hit is None:
        hit = _centred_partition(a, margin)
        _memo_put(_CENTRED_MEMO, key, hit)
    part: AnglePartition = hit
    return part


def _centred_partition(a: NDArray[np.float64], margin: float) -> AnglePartition:
    """:func:`centred_partition` on validated angles, without the memo (the LP itself)."""
    M = a.size
    # variables: phi_0..phi_{M-1}, c ; minimise -c
    n = M + 1
    rows, rhs = _boundary_rows(a, n)
    cost = np.zeros(n)
    cost[M] = -1.0
    lower = np.full(n, -math.inf)
    upper = np.full(n, math.inf)
    lower[M], upper[M] = 0.0, math.pi
    status, x, fun = _highs_lp(cost, np.array(rows), np.array(rhs), lower, upper)
    if status != 0 or x is None or fun is None or -fun < margin:
        raise NoEGPError(
            f"the guardians at {np.degrees(a).round(3).tolist()} degrees admit no EGP with "
            f"clearance {margin} rad"
        )
    phi = np.asarray(x[:M], dtype=float)
    widths = np.diff(np.concatenate([phi, [phi[0] + TWO_PI]]))
    widths = widths * (TWO_PI / widths.sum())  # remove the LP's rounding of the sum
    return AnglePartition(float(phi[0]), widths)


def heading_partition(
    guardian_angles: ArrayLike,
    heading: float,
    toward: int,
    *,
    clearance: float = math.pi / 6,
    margin: float = ANGLE_MARGIN,
) -> tuple[AnglePartition, float]:
    """An EGP for these guardians whose sector ``toward`` holds the ray ``heading`` inside.

    The online re-partition of :class:`~encircle.strategies.EGPTubeMPC`: an evader that
    runs along a boundary ray forces both flanking guardians to match its speed along the
    ray (each must stay in its closed sector), so they close in at ``sqrt(u_p^2 - u_e^2)``
    at best in the disk norm, and not at all at ``u_p = u_e``. With the heading *inside*
    a sector, the relative drift ``-u_e`` of that sector's guardian points into the cone
    towards its apex (the evader), and the guardian closes in at up to ``u_p + u_e``.

    The LP, over the boundary angles ``phi_m`` (sector ``m`` is ``[phi_m, phi_{m+1}]``,
    ``phi_M = phi_0 + 2 pi``), the guardians' clearance ``c`` and the heading's clearance
    ``b``::

        max 2 b + c  s.t.  alpha_{m-1} + c <= phi_m <= alpha_m - c        (every m)
                         phi_{m+2} - phi_m <= pi                        (Theorem 1)
                         phi_k + b <= psi <= phi_{k+1} - b              (k = toward)
                         margin <= c,  0 <= b <= clearance

    where ``psi`` is ``heading`` unwrapped to within ``pi`` of ``alpha_k`` (the heading's
    clearance first, up to ``clearance``, then the guardians'). The LP is solved to 1e-10
    and the answer is verified (Theorem 1 to :data:`ANGLE_TOL`, as every partition here;
    each guardian in its own sector). Deterministic
    (HiGHS, :func:`scipy.optimize.linprog`).

    Parameters
    ----------
    guardian_angles : array_like, shape (M,)
        The guardians' angles, ``M >= 4``, increasing within one turn; sector ``m`` holds
        ``alpha_m`` (as for :func:`centred_partition`).
    heading : float
        The direction (radians) to be kept inside sector ``toward``.
    toward : int
        The sector (guardian) that is to hold the heading.
    clearance : float
        Largest heading clearance ``b`` sought (radians, in ``(0, pi/2]``).
    margin : float
        Smallest guardian clearance ``c`` accepted.

    Returns
    -------
    (AnglePartition, float)
        The partition (Theorem 1 holds, sector ``m`` holds ``alpha_m`` at clearance
        ``>= margin``) and the heading clearance ``b`` it achieves (``b >= 0``).

    Raises
    ------
    NoEGPError
        No such partition (the guardians admit no EGP with clearance ``margin`` while
        sector ``toward`` holds the heading).
    ValidationError
        Bad angles, heading, sector index or clearance.
    """
    a = np.asarray(guardian_angles, dtype=float).reshape(-1)
    M = a.size
    if M < 4 or not np.all(np.isfinite(a)) or np.any(np.diff(a) <= 0) or a[-1] - a[0] >= TWO_PI:
        raise ValidationError(
            f"guardian_angles must be >= 4 increasing angles within one turn, got {a.tolist()}"
        )
    psi_raw = float(heading)
    if not math.isfinite(psi_raw):
        raise ValidationError(f"heading must be a finite angle, got {heading!r}")
    k = as_int(toward, "toward", minimum=0)
    if k >= M:
        raise ValidationError(f"toward must be a sector index in [0, {M}), got {k}")
    b_max = float(clearance)
    if not (0.0 < b_max <= math.pi / 2):
        raise ValidationError(f"clearance must be in (0, pi/2], got {clearance!r}")
    psi = float(a[k]) + (math.remainder(psi_raw - float(a[k]), TWO_PI))
    # variables: phi_0..phi_{M-1}, c, b ; minimise -(b + c)
    n = M + 2
    rows, rhs = _boundary_rows(a, n)
    r = np.zeros(n)
    r[k], r[M + 1] = 1.0, 1.0  # phi_k + b <= psi
    rows.append(r)
    rhs.append(psi)
    r = np.zeros(n)  # psi + b <= phi_{k+1} (+ 2 pi if k + 1 wraps)
    r[(k + 1) % M], r[M + 1] = -1.0, 1.0
    rows.append(r)
    rhs.append(-psi + (TWO_PI if k + 1 == M else 0.0))
    cost = np.zeros(n)
    cost[M], cost[M + 1] = -1.0, -2.0
    bounds = [(None, None)] * M + [(margin, math.pi), (0.0, b_max)]
    part, x = _solve_boundary_lp(
        cost,
        rows,
        rhs,
        bounds,
        a,
        f"the guardians at {np.degrees(a).round(3).tolist()} degrees admit no EGP with "
        f"clearance {margin} rad whose sector {k} holds the heading {psi_raw:.6g} rad",
    )
    return part, max(float(x[M + 1]), 0.0)


def _solve_boundary_lp(
    cost: NDArray[np.float64],
    rows: list[NDArray[np.float64]],
    rhs: list[float],
    bounds: Sequence[tuple[float | None, float | None]],
    a: NDArray[np.float64],
    infeasible: str,
) -> tuple[AnglePartition, NDArray[np.float64]]:
    """Solve a re-partition LP (variables ``phi_0..phi_{M-1}`` first) and verify its answer.

    HiGHS to 1e-10; the partition is built from the boundaries (the widths rescaled to sum
    to ``2 pi``) and *verified*, not trusted: Theorem 1 and guardian ``m`` (angle ``a_m``)
    in sector ``m``, in floating point. Raises :class:`NoEGPError` with ``infeasible`` if
    the LP has no solution, or a rounding note if the verification fails.
    """
    M = a.size
    lower = np.array([-math.inf if lo is None else float(lo) for lo, _ in bounds])
    upper = np.array([math.inf if hi is None else float(hi) for _, hi in bounds])
    status, x, _ = _highs_lp(
        np.asarray(cost, dtype=float), np.array(rows), np.array(rhs), lower, upper, 1e-10
    )
    if status != 0 or x is None:
        raise NoEGPError(infeasible)
    phi = np.asarray(x[:M], dtype=float)
    widths = np.diff(np.concatenate([phi, [phi[0] + TWO_PI]]))
    widths = widths * (TWO_PI / widths.sum())  # remove the LP's rounding of the sum
    part = AnglePartition(float(phi[0]), widths)
    unit = np.column_stack([np.cos(a), np.sin(a)])
    if not (
        part.is_encirclement_guaranteed() and np.array_equal(part.sector_of(unit), np.arange(M))
    ):
        raise NoEGPError("the re-partition LP's answer failed verification (rounding)")
    return part, np.asarray(x, dtype=float)


def target_partition(
    guardian_angles: ArrayLike,
    target_angles: ArrayLike,
    target_clearances: ArrayLike,
    weights: ArrayLike | None = None,
    *,
    margin: float = ANGLE_MARGIN,
) -> tuple[AnglePartition, float]:
    """An EGP for these guardians whose sectors hold the guardians' *next* positions best.

    The online re-partition ``repartition="guidance"`` of
    :class:`~encircle.strategies.EGPTubeMPC`: guardian ``m`` wants to move to a point at
    angle ``tau_m`` around the evader, which its tube accepts only if the point is at least
    the tube's tightening ``s`` from both rays of its sector, that is (for a point at
    distance ``r_m``) at least ``beta_m = asin(min(1, s / r_m))`` from them in angle. The
    LP, over the boundary angles ``phi_m``, the targets' shortfalls from the lower and the
    upper ray of their sectors, ``l_m >= 0`` and ``h_m >= 0``, and a common clearance
    ``0 <= c <= TARGET_CLEARANCE``::

        min sum_m w_m (l_m + h_m) - TARGET_CLEARANCE_BONUS * c * sum_m w_m
        s.t. tau_{m-1} + beta_{m-1} + c - h_{m-1} <= phi_m <= tau_m - beta_m - c + l_m
             alpha_{m-1} + margin <= phi_m <= alpha_m - margin
             phi_{m+2} - phi_m <= pi                         (Theorem 1)

    with ``tau`` unwrapped to within ``pi`` of ``alpha`` (the guardians' current angles),
    so that sector ``m`` still holds guardian ``m`` now. With weights ``w_m = r_m`` the
    shortfall is roughly the distance by which the targets miss their tightened sectors.
    The two rays have their own shortfalls so that a sector too thin for its target on one
    side (a ray pinned by Theorem 1) is still widened on the other;
    the small clearance term keeps targets that fit away from the rays, and costs at most
    ``TARGET_CLEARANCE_BONUS * TARGET_CLEARANCE * sum(w)`` of shortfall. With ``M = 4``
    Theorem 1 makes opposite boundaries exactly ``pi`` apart. Deterministic (HiGHS,
    :func:`scipy.optimize.linprog`); the answer is verified as every partition here.

    Parameters
    ----------
    guardian_angles : array_like, shape (M,)
        The guardians' current angles, increasing within one turn (as for
        :func:`centred_partition`).
    target_angles : array_like, shape (M,)
        The angles of the points the guardians want to reach.
    target_clearances : array_like, shape (M,)
        The angular clearances ``beta_m >= 0`` the targets need from their rays.
    weights : array_like, shape (M,), optional
        Positive weights of the shortfalls (default: all 1).
    margin : float
        Smallest clearance of the current angles.

    Returns
    -------
    (AnglePartition, float)
        The partition and its weighted shortfall ``sum_m w_m (l_m + h_m)``, each the
        target's shortfall from one ray computed from the partition itself (0: every
        target is in its tightened sector).

    Raises
    ------
    NoEGPError
        No partition holds the guardians at clearance ``margin``.
    ValidationError
        Bad angles, clearances or weights.
    """
    a = np.asarray(guardian_angles, dtype=float).reshape(-1)
    tau = np.asarray(target_angles, dtype=float).reshape(-1)
    beta = np.asarray(target_clearances, dtype=float).reshape(-1)
    w = np.ones_like(a) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
    M = a.size
    if M < 4 or not np.all(np.isfinite(a)) or np.any(np.diff(a) <= 0) or a[-1] - a[0] >= TWO_PI:
        raise ValidationError(
            f"guardian_angles must be >= 4 increasing angles within one turn, got {a.tolist()}"
        )
    if (
        tau.shape != (M,)
        or beta.shape != (M,)
        or w.shape != (M,)
        or not (
            np.all(np.isfinite(tau))
            and np.all(np.isfinite(beta))
            and np.all(beta >= 0)
            and np.all(np.isfinite(w))
            and np.all(w > 0)
        )
    ):
        raise ValidationError(
            f"target_angles, target_clearances and weights must be {M} finite values "
            "(clearances >= 0, weights > 0)"
        )
    t = a + np.array([math.remainder(float(tau[m] - a[m]), TWO_PI) for m in range(M)])
    # variables: phi_0..phi_{M-1}, l_0..l_{M-1}, h_0..h_{M-1}, c ; min sum w (l + h) - bonus c
    n = 3 * M + 1
    H = 2 * M
    C = 3 * M
    rows: list[NDArray[np.float64]] = []
    rhs: list[float] = []
    prev_a = np.concatenate([[a[-1] - TWO_PI], a[:-1]])
    prev_t = np.concatenate([[t[-1] - TWO_PI], t[:-1]])
    prev_b = np.concatenate([[beta[-1]], beta[:-1]])
    for m in range(M):
        r = np.zeros(n)
        r[m] = -1.0  # alpha_{m-1} + margin <= phi_m
        rows.append(r)
        rhs.append(-float(prev_a[m]) - margin)
        r = np.zeros(n)
        r[m] = 1.0  # phi_m <= alpha_m - margin
        rows.append(r)
        rhs.append(float(a[m]) - margin)
        r = np.zeros(n)
        # tau_{m-1} + beta_{m-1} + c - h_{m-1} <= phi_m
        r[m], r[H + (m - 1) % M], r[C] = -1.0, -1.0, 1.0
        rows.append(r)
        rhs.append(-float(prev_t[m] + prev_b[m]))
        r = np.zeros(n)
        r[m], r[M + m], r[C] = 1.0, -1.0, 1.0  # phi_m + c - l_m <= tau_m - beta_m
        rows.append(r)
        rhs.append(float(t[m] - beta[m]))
        r, b = _theorem1_row(n, M, m)
        rows.append(r)
        rhs.append(b)
    cost = np.zeros(n)
    cost[M:H] = w
    cost[H:C] = w
    cost[C] = -TARGET_CLEARANCE_BONUS * float(np.sum(w))
    bounds = [(None, None)] * M + [(0.0, None)] * (2 * M) + [(0.0, TARGET_CLEARANCE)]
    part, _ = _solve_boundary_lp(
        cost,
        rows,
        rhs,
        bounds,
        a,
        f"the guardians at {np.degrees(a).round(3).tolist()} degrees admit no EGP with "
        f"clearance {margin} rad",
    )
    # the shortfall of the partition itself (the LP's l and h also carry the clearance c)
    phi_u = a - np.mod(a - part.boundaries, TWO_PI)  # phi_m in (alpha_{m-1}, alpha_m]
    ends = np.concatenate([phi_u[1:], [phi_u[0] + TWO_PI]])
    short = np.maximum(0.0, phi_u + beta - t) + np.maximum(0.0, t + beta - ends)
    return part, float(np.dot(w, short))
