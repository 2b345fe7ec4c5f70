"""A certified lower bound on the capture time, and the constant-velocity escape attaining it.

:func:`capture_time_bound` answers: *how long can the evader surely survive, whatever the
pursuers do?* It returns the largest ``T`` such that one fixed evader input ``w* in W``,
played at every step, is not captured before step ``T`` by **any** pursuit strategy, even
one that knows ``w*``. It is the discrete-time analogue of the evader's dominance region
(Apollonius regions in the disk norm, their box-norm analogues otherwise; Von Moll,
Casbeer, Garcia, Milutinovic, Pachter, "The Multi-Pursuer Single-Evader Game"; Pachter et
al., "Cooperative Pursuit by Multiple Pursuers of a Single Evader", 2020).

Setting (the paper's): unit time step, eq. (1) ``p(t+1) = p(t) + u_p`` with
``u_p in U = {||u|| <= u_{p,max}}`` and ``e(t+1) = e(t) + u_e`` with ``u_e in W``, both in
the scenario's norm; capture (Definition 2) at the first integer ``t`` with
``min_i ||p_i(t) - e(t)||_2 <= r_c``.

Input noise (:class:`encircle.game.Noise`): the pursuers' *applied* input is the command
(in ``U``) plus an error of norm at most ``input_noise``, so it lies in
``U (+) input_noise B = (u_p + input_noise) B`` (same norm), and a pursuer can move that far
per step. Everywhere below ``U`` and ``u_p`` stand for these true reach sets:
:func:`capture_time_bound` and :func:`capture_time_bound_at` use
``u_p + input_noise`` (:func:`pursuer_reach`). Position noise only changes what the
pursuers *see*, not where anyone is, so it does not enter (the bound holds against any
information). With input noise statement (c) is about pursuers able to choose their
errors; (a), the lower bound, holds whatever the noise does.

Theorem
-------
Let ``d_i = p_i(0) - e(0)``, ``W' = {w in W : ||w|| <= u_p}`` (so ``W' = W`` when
``u_e <= u_p``, the paper's assumption, needed by eq. (TMPCOp)) and, for ``w in W'``,

    c_i(w, s) = dist_2(s w - d_i, s U) - r_c,     tau(w) = min{s >= 1 : min_i c_i(w, s) <= 0},

the first step at which *some* pursuer could be within ``r_c`` of ``e(0) + s w``. Let
``T* = max_{w in W'} tau(w)`` (``T* = 0`` if the game starts captured). Then

(a) **Lower bound.** Against every pursuit strategy (any information, even ``w*``
    itself), the evader playing ``w*`` (a maximiser) every step is not captured before
    ``T*``: ``capture_step >= T*``.
(b) **Nested level sets.** For ``w in U`` and every ``i``, ``s -> c_i(w, s)`` is
    nonincreasing, so ``tau(w) > t`` iff ``w`` lies outside every
    ``C_{i,t} = {w : c_i(w, t) <= 0} = ((d_i + t U) (+) r_c B_2) / t`` (rounded boxes in
    the box norm, disks in the disk norm), and
    ``T* = min{t >= 1 : W' is covered by union_i C_{i,t}}``.
(c) **Open-loop optimality** (``u_e <= u_p``). No open-loop input sequence of the evader
    guarantees more than ``T*``: for each one there is a pursuit strategy (knowing it) that
    captures by step ``T*``. So ``T*`` is the open-loop value of the game, and constant
    velocity is an optimal open-loop escape.

Proof. (a) By eq. (1) and the convexity of ``U`` (with ``0 in U``),
``p_i(s) in p_i(0) + s U`` for every strategy, so
``||p_i(s) - e(s)||_2 >= dist_2(e(0) + s w*, p_i(0) + s U) = c_i(w*, s) + r_c > r_c`` for
``1 <= s < T*``. (b) ``dist_2(s w - d, s U) = dist_2(-d, s (U - w))`` and ``U - w`` is
convex and contains 0 (as ``w in U``), so ``s (U - w)`` grows with ``s`` and the distance
does not increase. (c) For any sequence, ``e(T*) - e(0) in T* W`` (convexity of ``W``), so
``w = (e(T*) - e(0)) / T* in W = W'`` and ``tau(w) <= T*``; by (b) some pursuer ``i`` has a
point ``y in p_i(0) + T* U`` within ``r_c`` of ``e(T*)``, which it reaches at step ``T*`` by
the constant input ``(y - p_i(0)) / T* in U``. QED.

What it does **not** prove: that the pursuers can capture by ``T*`` (they would need to
know the evader's future inputs; in Problem 1 they do not, so real strategies are slower,
and a strategy that must also keep encirclement can only be slower still); the closed-loop
game value, which is at least ``T*`` (a re-planning evader, :class:`~encircle.evaders.
dominance.DominanceEvader`, can only do better); anything about ``u_e > u_p``
beyond (a): there ``W'`` caps the evader's speed at ``u_p`` (statement (c) fails, and the
true evader may even escape forever).

Computation (exact, with a one-sided floating-point error)
-----------------------------------------------------------
1. *Continuous reach times.* For ``w in U``, ``{s >= 0 : c_i(w, s) <= 0} = [a_i(w), inf)``
   with ``a_i`` in closed form (a quadratic root in the disk norm, a piecewise quadratic
   in the box norm, see :func:`reach_times`), so ``tau(w) = max(1, ceil(min_i a_i(w)))``.
   A fixed deterministic sample of ``W'`` refined by pattern search on
   ``phi(w) = min_i a_i(w)`` gives a first witness and a first ``T``.
2. *Exact level test.* Whether ``S_t = W' minus union_i C_{i,t}`` is empty is decided
   in position space ``x = t w`` on the arrangement of the boundaries of ``t W'`` and of
   the ``N`` capture sets (segments and circular arcs, intersected in closed form): if
   ``S_t`` is not empty, the closure of one of its components has a vertex (a crossing of
   two boundaries, a corner of ``t W'``) or is bounded by one whole boundary curve, and a
   point just outside both crossing sets along the bisector of their normals lies in
   ``S_t``. Every such candidate is checked against every set; a survivor is a witness. In
   the box norm a cheap sufficient test runs first: ``t W'`` covered by the axis-aligned
   "crosses" inside the capture sets (exact on the grid of their edges).
3. *Search.* ``S_t`` shrinks with ``t`` (b), so a galloping then bisection search over
   integer ``t``, from the sampled ``T``, finds ``T* = min{t : S_t empty}``; the witness at
   level ``T* - 1`` is improved by the same pattern search (which keeps it a witness).

Certificate: the returned ``direction`` is verified by a direct evaluation of
``min_i c_i(w*, T - 1)`` (the last survived step; (b) covers the earlier ones), which must
exceed the tolerance ``1e-9 * (r_c + max_i ||d_i||_2 + T u_p)``, far above the rounding of
that evaluation. So ``steps`` is always a valid lower bound. It equals ``T*`` unless the
surviving set at level ``steps`` is degenerate (it touches the capture sets only
tangentially, or no part of it is farther than the tolerance from them), in which case it
may be smaller: the error is one-sided, never an over-claim.
"""

from __future__ import annotations

import bisect
import functools
import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, TypeGuard

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle import kernels
from encircle._validate import as_int, as_nonnegative, as_point, as_points, as_positive
from encircle.errors import ValidationError
from encircle.scenario import Limits, Scenario
from encircle.sets import CONTAINS_RTOL, NORMS, InputSet, Norm

__all__ = [
    "CaptureTimeBound",
    "capture_time_bound",
    "capture_time_bound_at",
    "reach_times",
    "pursuer_reach",
    "DEFAULT_HORIZON",
]

#: Largest ``t`` examined when no horizon is given to :func:`capture_time_bound_at` (the
#: scenario's ``max_steps`` is the default of :func:`capture_time_bound`).
DEFAULT_HORIZON = 10_000

#: Largest accepted horizon (the search is logarithmic in it, but ``t u_p`` must stay a
#: well-scaled float).
MAX_HORIZON = 10_000_000

#: Largest speed, capture radius or noise bound :func:`capture_time_bound_at` accepts (the
#: coordinate bound :data:`encircle.geometry.MAX_COORD`): the reach times square them.
MAX_MAGNITUDE = 1e150

#: Relative size of the survival margin a witness must have, with respect to
#: ``r_c + max_i ||d_i|| + t u_p`` (the magnitude of the positions compared): rounding of
#: one distance evaluation is ~1e-16 of it, so 1e-9 is a safe certificate; any physically
#: meaningful margin is far larger.
_CLEARANCE_RTOL = 1e-9

#: Relative tolerance of the "point lies on this arc / segment" checks of the arrangement
#: (w.r.t. the same magnitude). Generous on purpose: a spurious candidate only costs a
#: check, a missed one could hide a surviving region.
_ON_CURVE_RTOL = 1e-9

#: Boundary directions of the deterministic sample of ``W'`` (every 5 degrees, so the box
#: corners at odd multiples of 45 degrees are included) and the interior rings.
_SAMPLE_BOUNDARY = 72
_SAMPLE_RINGS = ((0.6, 24), (0.3, 12))

#: Pattern search on ``phi``: initial step (fraction of the speed), the step sizes tried at
#: once (fractions of the current step) and the smallest step (fraction of the speed).
_REFINE_START = 0.05
_REFINE_SCALES = 0.25 ** np.arange(6)
_REFINE_MIN = 1e-12

_DIRS8 = np.array(
    [
        [1.0, 0.0],
        [0.0, 1.0],
        [-1.0, 0.0],
        [0.0, -1.0],
        [1.0, 1.0],
        [-1.0, 1.0],
        [-1.0, -1.0],
        [1.0, -1.0],
    ]
)
_DIRS8[4:] *= math.sqrt(0.5)

_REFINE_PATTERN = _REFINE_SCALES[:, None, None] * _DIRS8[None, :, :]

_QUADRANTS = ((1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0))
#: Offsets of the probes off a candidate vertex, as fractions of half its clearance from
#: the sets it is not on (the caller keeps whichever verifies best).
_PROBE_SCALES = (1.0, 1.0 / 16.0, 1.0 / 256.0)

#: Pattern-search iterations spent at least on a witness found by the level test (it lies
#: near the boundary of a capture set; rare, since the sample usually finds the level).
_PROBE_REFINE_ITERS = 8

_SQRT_HALF = math.sqrt(0.5)
_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, eq=False)
class CaptureTimeBound:
    """A certified lower bound on the capture step, with the escape that attains it.

    See :mod:`encircle.capture_bound` for the theorem (what it proves and what it does not).

    Attributes
    ----------
    steps : int
        No pursuit strategy captures before this step when the evader plays ``direction``
        at every step (``0``: captured at the start). The open-loop value ``T*`` of the
        game, unless ``horizon_reached`` (then ``horizon + 1``: the escape survives the whole
        horizon, and ``T*`` may be larger or infinite).
    direction : ndarray, shape (2,)
        The evader input ``w*`` (in ``W``, at most ``u_p`` in norm). Zero when
        ``steps == 0``.
    target : ndarray, shape (2,)
        ``e(0) + steps * w*``: where the escape is when capture first becomes possible
        (unless ``horizon_reached``).
    binding : tuple of int
        The pursuers that can be within ``r_c`` of ``target`` at step ``steps`` (those
        within ``r_c`` of ``e(0)`` when ``steps == 0``; empty when ``horizon_reached``).
    clearance : float
        The certificate: ``min_i dist_2(e(0) + s w*, p_i(0) + s U) - r_c`` at the last
        survived step ``s = steps - 1``; positive, above ``tolerance`` (for
        ``steps == 0``: the nearest distance minus ``r_c``, not positive).
    reach_time : float
        ``min_i a_i(w*)``: the real time at which some pursuer could first be within
        ``r_c`` of the escape (``steps == max(1, ceil(reach_time))`` up to rounding, unless
        ``horizon_reached``; may be ``inf``).
    horizon_reached : bool
        Whether the search stopped at the horizon with the escape still uncaught.
    speed : float
        The evader speed bound used, ``min(u_e, u_p)`` (``W'`` of the theorem; ``u_p`` is
        the pursuers' reach ``u_{p,max} + input_noise``).
    reduced : bool
        ``u_e > u_p``: only speeds up to ``u_p`` were considered (the bound is still valid,
        not tight).
    norm : {"inf", "2"}
        Norm of both input sets.
    tolerance : float
        The margin a witness had to exceed, ``1e-9 * (r_c + max_i ||d_i|| + T u_p)`` at
        the last survived level ``T``.
    tests : int
        Number of exact level tests run (the work done).
    method : str
        ``"captured-at-start"``, ``"arrangement"`` (the exact level search) or
        ``"stationary"`` (``W'`` is a point: speed 0).
    """

    steps: int
    direction: NDArray[np.float64]
    target: NDArray[np.float64]
    binding: tuple[int, ...]
    clearance: float
    reach_time: float
    horizon_reached: bool
    speed: float
    reduced: bool
    norm: Norm
    tolerance: float
    tests: int
    method: str

    def __post_init__(self) -> None:
        for name in ("direction", "target"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def summary(self) -> str:
        """One line: the bound, the escape direction and what binds it."""
        if self.steps == 0:
            return "captured at the start (bound 0)"
        more = " (horizon reached: survives at least this long)" if self.horizon_reached else ""
        who = ", ".join(str(i) for i in self.binding) or "none"
        w = self.direction
        return (
            f"no strategy captures before step {self.steps}{more}; escape w* = "
            f"({w[0]:.6g}, {w[1]:.6g}), binding pursuer(s) {who}, clearance {self.clearance:.3g}"
        )


# -- closed forms -------------------------------------------------------------------------
def reach_times(
    offsets: ArrayLike,
    velocities: ArrayLike,
    pursuer_speed: float,
    capture_radius: float,
    norm: Norm,
) -> NDArray[np.float64]:
    """First real time ``a_i(w)`` at which pursuer ``i`` could be within ``r_c`` of ``s w``.

    For an evader at the origin moving with constant velocity ``w`` (``||w|| <= u_p`` in
    the norm) and a pursuer at offset ``d`` with input set ``U``,
    ``a(w) = min{s >= 0 : dist_2(s w - d, s U) <= r_c}``; by statement (b) of
    :mod:`encircle.capture_bound` capture by that pursuer is possible at integer ``s`` iff
    ``s >= a(w)``.

    Disk norm: ``|s w - d| <= s u_p + r_c`` squared is
    ``A s^2 + 2 B s - C >= 0`` with ``A = u_p^2 - |w|^2``, ``B = u_p r_c + w.d``,
    ``C = |d|^2 - r_c^2``, so ``a = C / (B + sqrt(B^2 + A C))`` (``inf`` if the denominator
    is 0). Box norm: with ``alpha_k = |d_k|`` and closing speeds
    ``v_k = u_p + sign(d_k) w_k >= 0``, ``dist_2(s w - d, s U)^2 =
    sum_k max(0, alpha_k - s v_k)^2``: nonincreasing and piecewise quadratic with breakpoints
    ``z_k = alpha_k / v_k``. With ``r1_k = (alpha_k - r_c) / v_k`` (gap ``k`` alone) and
    ``r2`` the smaller root of ``sum_k (alpha_k - s v_k)^2 = r_c^2`` (both gaps open),
    ``a = max(r1_x, r1_y, min(r2, z_x, z_y))``: the root is ``r2`` when it comes before
    either gap closes, and otherwise the ``r1`` of the gap that closes last (each ``r1``
    and, before the first breakpoint, ``r2`` bound the root from the correct side).

    Parameters
    ----------
    offsets : array_like, shape (N, 2)
        ``d_i = p_i - e`` (``N >= 1``, finite, coordinates within
        ``+-MAX_MAGNITUDE``), each farther than ``r_c`` from the origin (Euclidean).
    velocities : array_like, shape (M, 2)
        Evader velocities ``w`` (``M >= 1``, finite), with ``||w|| <= u_p`` in ``norm``
        (up to a relative ``1e-9``, :data:`~encircle.sets.CONTAINS_RTOL`, for rounding).
    pursuer_speed, capture_radius : float
        ``u_p`` in ``(0, MAX_MAGNITUDE]`` and ``r_c`` in ``[0, MAX_MAGNITUDE]``.
    norm : {"inf", "2"}
        Norm of the input sets.

    Returns
    -------
    ndarray, shape (N, M)
        ``a_i(w_m)`` (``inf`` where that pursuer can never get within ``r_c``).

    Raises
    ------
    ValidationError
        Any argument outside the ranges above (the message names it and its value).

    Examples
    --------
    >>> from encircle.capture_bound import reach_times
    >>> reach_times([[10.0, 0.0]], [[0.0, 0.0]], 1.0, 2.0, "2")  # (10 - 2) / 1
    array([[8.]])
    """
    d, w, up, rc = _reach_args(offsets, velocities, pursuer_speed, capture_radius, norm)
    return _reach_times(d, w, up, rc, norm)


def _reach_args(
    offsets: ArrayLike,
    velocities: ArrayLike,
    pursuer_speed: float,
    capture_radius: float,
    norm: object,
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float]:
    """The checked arguments of :func:`reach_times` (ValidationError naming the bad one)."""
    if not (isinstance(norm, str) and norm in NORMS):
        raise ValidationError(f"norm must be one of {NORMS}, got {norm!r:.80}")
    up = as_positive(pursuer_speed, "pursuer_speed")
    rc = as_nonnegative(capture_radius, "capture_radius")
    for label, value in (("pursuer_speed", up), ("capture_radius", rc)):
        if value > MAX_MAGNITUDE:
            raise ValidationError(
                f"{label} must be at most {MAX_MAGNITUDE:g} (beyond it the reach times "
                f"overflow), got {value!r}"
            )
    d = as_points(offsets, "offsets")
    w = as_points(velocities, "velocities")
    big = np.abs(d)
    if float(big.max()) > MAX_MAGNITUDE:
        i = int(np.argmax(big.max(axis=1)))
        raise ValidationError(
            f"offsets coordinates must be within +-{MAX_MAGNITUDE:g} (beyond it the reach "
            f"times overflow), got offsets[{i}] = {d[i].tolist()}"
        )
    dist = np.hypot(d[:, 0], d[:, 1])
    near = np.flatnonzero(~(dist > rc))
    if near.size:
        i = int(near[0])
        raise ValidationError(
            f"offsets must each be farther than capture_radius {rc!r} from the origin "
            f"(Euclidean), got offsets[{i}] = {d[i].tolist()} at distance {float(dist[i])!r}"
        )
    speed = np.max(np.abs(w), axis=1) if norm == "inf" else np.hypot(w[:, 0], w[:, 1])
    fast = np.flatnonzero(speed > up * (1.0 + CONTAINS_RTOL))
    if fast.size:
        m = int(fast[0])
        raise ValidationError(
            f"velocities must each have {norm}-norm at most pursuer_speed {up!r}, got "
            f"velocities[{m}] = {w[m].tolist()} of norm {float(speed[m])!r}"
        )
    return d, w, up, rc


@np.errstate(over="ignore")
def _reach_times(
    offsets: ArrayLike,
    velocities: ArrayLike,
    pursuer_speed: float,
    capture_radius: float,
    norm: Norm,
) -> NDArray[np.float64]:
    """:func:`reach_times` without the argument checks (the callers below pass valid ones).

    A quotient that overflows (a huge gap over a closing speed or denominator that is
    tiny but positive: offsets of 1e-300 next to ones of 1e3) is ``inf``, the right limit
    (that pursuer cannot arrive within any horizon), so overflow is not warned about.
    """
    d = np.asarray(offsets, dtype=float)
    w = np.asarray(velocities, dtype=float)
    up, rc = float(pursuer_speed), float(capture_radius)
    out: NDArray[np.float64]
    if norm == "2":
        A = np.maximum(up * up - (w[:, 0] * w[:, 0] + w[:, 1] * w[:, 1]), 0.0)[None, :]
        B = up * rc + d[:, 0:1] * w[None, :, 0] + d[:, 1:2] * w[None, :, 1]  # no BLAS call
        C = (d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] - rc * rc)[:, None]
        den = B + np.sqrt(np.maximum(B * B + A * C, 0.0))
        # (the masked divisions below are only needed where a denominator is 0: when none
        # is, the plain quotient is the same array, element for element)
        if den.min() > 0.0:
            out = C / den
        else:
            pos = den > 0.0
            out = np.where(pos, C / np.where(pos, den, 1.0), np.inf)
        return out
    # component-first arrays (2, N, M): gaps alpha_k = |d_k|, closing speeds v_k >= 0
    al = np.abs(d).T[:, :, None]
    v = up + np.sign(d).T[:, :, None] * w.T[:, None, :]
    # r1_k: when gap k alone is down to r_c; z_k: when gap k closes (inf: never)
    if v.min() > 0.0:  # usual (u_e < u_p): every closing speed positive, no masking
        r1 = (al - rc) / v
        z = al / v
    else:
        v = np.maximum(v, 0.0)
        pos = v > 0.0
        vm = np.where(pos, v, 1.0)
        r1 = np.where(pos, (al - rc) / vm, np.where(al > rc, np.inf, -np.inf))
        z = np.where(pos, al / vm, np.where(al > 0.0, np.inf, 0.0))
    # r2: smaller root of sum_k (alpha_k - s v_k)^2 = r_c^2 (both gaps open)
    # (a sum over the axis of length 2 is the single addition x[0] + x[1])
    V = (v * v).sum(axis=0)
    P = (al * v).sum(axis=0)
    Q = (al * al).sum(axis=0) - rc * rc
    den = P + np.sqrt(np.maximum(P * P - V * Q, 0.0))
    if den.min() > 0.0:
        r2 = Q / den
    else:
        ok = den > 0.0
        r2 = np.where(ok, Q / np.where(ok, den, 1.0), np.inf)
    # F is nonincreasing; its root is r2 if r2 <= min_k z_k, else the later single gap's r1
    out = np.maximum(np.maximum(r1[0], r1[1]), np.minimum(r2, np.minimum(z[0], z[1])))
    return np.maximum(out, 0.0)


# -- the exact level test -----------------------------------------------------------------
# -- the exact level test (pure Python: a handful of pieces, early exits) ----------------
class _Level:
    """Position space at step ``t``: ``t W'`` (owner 0) and the capture sets (owners 1..K).

    Capture sets are ``d_k + t U (+) r_c B``: disks of radius ``t u_p + r_c`` (disk norm)
    or rounded boxes with core half-width ``h = t u_p`` and corner radius ``r_c`` (box
    norm); ``t W'`` is the disk or box of radius ``R = t u'_e``. Scalar code on purpose:
    there are a handful of pieces, and most candidates are rejected by the first set
    tested (the set that rejected the previous candidate is tried first).
    """

    def __init__(
        self,
        d: list[tuple[float, float]],
        t: int,
        up: float,
        ue: float,
        rc: float,
        norm: Norm,
        tol: float,
    ) -> None:
        self.d, self.t, self.up, self.ue, self.rc, self.norm = d, t, up, ue, rc, norm
        self.R, self.h = t * ue, t * up
        self.rho = self.h + rc if norm == "2" else rc
        self.tol = tol
        self.atol = _ON_CURVE_RTOL * tol / _CLEARANCE_RTOL
        self.order = [(k, cx, cy) for k, (cx, cy) in enumerate(d, start=1)]

    def depth(self, px: float, py: float) -> float:
        """Distance from ``(px, py)`` to the outside of ``t W'`` (negative outside)."""
        R = self.R
        if self.norm == "2":
            return R - math.hypot(px, py)
        qx, qy = abs(px) - R, abs(py) - R
        if qx > 0.0 or qy > 0.0:
            return -math.hypot(max(qx, 0.0), max(qy, 0.0))
        return -max(qx, qy)

    def survives(self, wx: float, wy: float) -> bool:
        """Direct check that velocity ``w`` (in ``W'``) is clear of every set at step ``t``."""
        t, up, rc, tol = self.t, self.up, self.rc, self.tol
        sx, sy, su = t * wx, t * wy, t * up
        disk = self.norm == "2"
        hypot = math.hypot
        for cx, cy in self.d:
            if disk:
                c = max(hypot(sx - cx, sy - cy) - su, 0.0) - rc
            else:  # hypot(max(qx, 0), max(qy, 0)) - rc, the max written out (same values)
                qx, qy = abs(sx - cx) - su, abs(sy - cy) - su
                if not (qx > 0.0 or qy > 0.0):
                    return False  # c = hypot(0, 0) - rc < 0 < tol
                c = hypot(qx if qx > 0.0 else 0.0, qy if qy > 0.0 else 0.0) - rc
            if not c > tol:
                return False
        return True

    def to_velocity(self, px: float, py: float) -> tuple[float, float]:
        """``x / t`` projected onto ``W'`` (the rounding of a probe may leave it)."""
        ue, t = self.ue, self.t
        wx, wy = px / t, py / t
        if self.norm == "2":
            n = math.hypot(wx, wy)
            if n > ue:
                wx, wy = wx * (ue / n), wy * (ue / n)
            return wx, wy
        return min(max(wx, -ue), ue), min(max(wy, -ue), ue)

    def clear(self, px: float, py: float, ka: int, kb: int) -> float | None:
        """Half-probe budget ``D`` of the vertex ``(px, py)`` of sets ``ka``, ``kb``, or None.

        None when the vertex is not strictly inside ``t W'`` (for two capture sets) or not
        strictly outside every other capture set; else ``D``, its clearance from those (at
        most ``R + h + r_c``). The answer does not depend on ``self.order``, which only
        puts the set that rejected the last vertex first.
        """
        D = self.R + self.h + self.rc
        if ka != 0 and kb != 0:
            D = min(D, self.depth(px, py))
            if not D > 0.0:
                return None
        h, rho, disk = self.h, self.rho, self.norm == "2"
        order = self.order
        for pos, (k, cx, cy) in enumerate(order):
            if k in (ka, kb):
                continue
            if disk:
                s = math.hypot(px - cx, py - cy) - rho
            else:  # (the max of the rounded-box distance written out: same values)
                qx, qy = abs(px - cx) - h, abs(py - cy) - h
                if qx > 0.0:
                    s = math.hypot(qx, qy if qy > 0.0 else 0.0) - rho
                elif qy > 0.0:
                    s = math.hypot(0.0, qy) - rho
                else:
                    s = -rho  # max(qx, qy) - rho <= -rho < 0: rejected, whatever its value
            if not s > 0.0:
                if pos:
                    order.insert(0, order.pop(pos))
                return None
            if s < D:
                D = s
        return D

    def probe(
        self, px: float, py: float, D: float, bx: float, by: float
    ) -> tuple[float, float] | None:
        """The first probe ``p + eta b`` (``eta = D f / 2``) that verifies, or None."""
        for f in _PROBE_SCALES:
            eta = 0.5 * D * f
            w = self.to_velocity(px + eta * bx, py + eta * by)
            if self.survives(*w):
                return w
        return None

    def candidate(
        self, px: float, py: float, ka: int, kb: int, bx: float, by: float
    ) -> tuple[float, float] | None:
        """A verified survivor near the vertex ``(px, py)`` of sets ``ka``, ``kb``, or None.

        The vertex must be strictly outside every other capture set and inside ``t W'``
        (:meth:`clear`); the probe ``p + eta b`` (``b`` the unit bisector of the side
        normals) with ``eta`` half its clearance ``D`` from those (tried at three scales)
        stays clear of them (distances are 1-Lipschitz) and, by the supporting lines of
        ``ka`` and ``kb``, outside those two; every probe is checked directly anyway
        (:meth:`probe`).
        """
        D = self.clear(px, py, ka, kb)
        return None if D is None else self.probe(px, py, D, bx, by)

    def search(self) -> tuple[float, float] | None:
        """A verified survivor, or None: every candidate vertex is covered."""
        R = self.R
        corners = [(R, 0.0)] if self.norm == "2" else [(R, R), (-R, R), (-R, -R), (R, -R)]
        for cx, cy in corners:  # corners of t W', as they are
            corner = self.to_velocity(cx, cy)
            if self.survives(*corner):
                return corner
        top = self.h + self.rc
        found: tuple[float, float] | None
        for k, (cx, cy) in enumerate(self.d, start=1):  # one whole capture-set boundary
            found = self.candidate(cx, cy + top, k, k, 0.0, 1.0)
            if found is not None:
                return found
        if self.norm == "2":
            return self._disk_search()
        for cand in self._box_crossings():
            found = self.candidate(*cand)
            if found is not None:
                return found
        return None

    def _disk_search(self) -> tuple[float, float] | None:
        """:meth:`candidate` on each of :meth:`_disk_crossings`, in its order, fused.

        The same vertices, bisectors and checks, but the bisector is only formed for a
        vertex that :meth:`clear` keeps (the two filters commute, so the first survivor
        is the same), and :meth:`clear` is written out for the disk norm (same operations,
        same order, same move-to-front of the rejecting set).
        """
        atol, R, rho = self.atol, self.R, self.rho
        D0 = R + self.h + self.rc
        order = self.order
        circles = [(0.0, 0.0, R, 0)] + [
            (cx, cy, rho, k) for k, (cx, cy) in enumerate(self.d, start=1)
        ]
        probe = self.probe
        for i, (x1, y1, r1, k1) in enumerate(circles):
            s1 = -1.0 if k1 == 0 else 1.0
            for x2, y2, r2, k2 in circles[i + 1 :]:  # k2 > k1 >= 0
                for px, py in _circle_circle(x1, y1, r1, x2, y2, r2, atol):
                    D = D0
                    if k1 != 0:  # two capture sets: the vertex must be inside t W'
                        dep = R - math.hypot(px, py)  # self.depth, disk norm
                        if dep < D:  # D = min(D, dep)
                            D = dep
                        if not D > 0.0:
                            continue
                    covered = False
                    for pos, (k, cx, cy) in enumerate(order):
                        if k in (k1, k2):
                            continue
                        sk = math.hypot(px - cx, py - cy) - rho
                        if not sk > 0.0:
                            if pos:
                                order.insert(0, order.pop(pos))
                            covered = True
                            break
                        if sk < D:
                            D = sk
                    if covered:
                        continue
                    bx = s1 * (px - x1) / r1 + (px - x2) / r2
                    by = s1 * (py - y1) / r1 + (py - y2) / r2
                    n = math.hypot(bx, by)
                    if n > 1e-9:
                        found = probe(px, py, D, bx / n, by / n)
                        if found is not None:
                            return found
        return None

    def _disk_crossings(self) -> Iterator[tuple[float, float, int, int, float, float]]:
        """Crossings of the circles of ``t W'`` and of the capture disks, with bisectors.

        (:meth:`search` runs the fused :meth:`_disk_search`; kept as the reference.)
        """
        atol = self.atol
        circles = [(0.0, 0.0, self.R, 0)] + [
            (cx, cy, self.rho, k) for k, (cx, cy) in enumerate(self.d, start=1)
        ]
        for i, (x1, y1, r1, k1) in enumerate(circles):
            s1 = -1.0 if k1 == 0 else 1.0
            for x2, y2, r2, k2 in circles[i + 1 :]:
                for px, py in _circle_circle(x1, y1, r1, x2, y2, r2, atol):
                    bx = s1 * (px - x1) / r1 + (px - x2) / r2
                    by = s1 * (py - y1) / r1 + (py - y2) / r2
                    n = math.hypot(bx, by)
                    if n > 1e-9:
                        yield px, py, k1, k2, bx / n, by / n

    def _box_crossings(self) -> Iterator[tuple[float, float, int, int, float, float]]:
        """Crossings of the edges and quarter arcs of ``t W'`` and of the capture sets.

        Only pieces that can meet ``t W'`` are kept, and only crossings inside it are
        yielded (a vertex of a survivor's closure lies in ``t W'``).
        """
        R, h, rc, atol = self.R, self.h, self.rc, self.atol
        lim = R + atol
        ext = h + rc
        arcs: list[tuple[float, float, float, float, int]] = []
        # edges: (fixed coordinate, lo, hi, side normal sign, owner); hs: y fixed, vs: x fixed
        hs = [(R, -R, R, -1.0, 0), (-R, -R, R, 1.0, 0)]
        vs = [(R, -R, R, -1.0, 0), (-R, -R, R, 1.0, 0)]
        rca = rc + atol
        hypot = math.hypot
        for k, (cx, cy) in enumerate(self.d, start=1):
            for sx, sy in _QUADRANTS:
                ax, ay = cx + sx * h, cy + sy * h
                # hypot(max(|ax| - R, 0), max(|ay| - R, 0)) <= rc + atol, the max written out
                qx, qy = abs(ax) - R, abs(ay) - R
                if qx > 0.0:
                    if qx > rca or hypot(qx, qy if qy > 0.0 else 0.0) > rca:
                        continue
                elif qy > 0.0 and (qy > rca or hypot(0.0, qy) > rca):
                    continue
                arcs.append((ax, ay, sx, sy, k))
            for sgn in (1.0, -1.0):
                y = cy + sgn * ext
                if abs(y) <= lim and cx - h <= lim and cx + h >= -lim:
                    hs.append((y, cx - h, cx + h, sgn, k))
                x = cx + sgn * ext
                if abs(x) <= lim and cy - h <= lim and cy + h >= -lim:
                    vs.append((x, cy - h, cy + h, sgn, k))
        # (centres farther apart than 2 r_c + atol along an axis cannot cross: _circle_circle
        # would return no point; the cut keeps a relative margin over that bound)
        cut = (rc + rc + atol) * (1.0 + 1e-9)
        for i, (x1, y1, sx1, sy1, k1) in enumerate(arcs):  # arc x arc (equal radii)
            for x2, y2, sx2, sy2, k2 in arcs[i + 1 :]:
                if k1 == k2 or abs(x2 - x1) > cut or abs(y2 - y1) > cut:
                    continue
                for px, py in _circle_circle(x1, y1, rc, x2, y2, rc, atol):
                    if (
                        abs(px) > lim
                        or abs(py) > lim
                        or (px - x1) * sx1 < -atol
                        or (py - y1) * sy1 < -atol
                        or (px - x2) * sx2 < -atol
                        or (py - y2) * sy2 < -atol
                    ):
                        continue
                    bx, by = px - x1 + px - x2, py - y1 + py - y2
                    n = math.hypot(bx, by)
                    if n > 1e-9 * rc:
                        yield px, py, k1, k2, bx / n, by / n
        for ax, ay, sx, sy, ka in arcs:  # arc x edge
            for horizontal, edges in ((True, hs), (False, vs)):
                cf, cv = (ay, ax) if horizontal else (ax, ay)
                sv = sx if horizontal else sy  # quadrant sign along the edge
                sf = sy if horizontal else sx
                for fixed, lo, hi, sgn, k in edges:
                    off = fixed - cf
                    if k == ka or off * sf < -atol:
                        continue
                    disc = rc * rc - off * off
                    if disc < -2.0 * rc * atol:
                        continue
                    root = math.sqrt(max(disc, 0.0))
                    var = cv + sv * root  # the other root is in the opposite quadrant
                    if not (lo - atol <= var <= hi + atol and abs(var) <= lim):
                        continue
                    px, py = (var, fixed) if horizontal else (fixed, var)
                    bx = (px - ax) / rc + (0.0 if horizontal else sgn)
                    by = (py - ay) / rc + (sgn if horizontal else 0.0)
                    n = math.hypot(bx, by)
                    if n > 1e-9:
                        yield px, py, ka, k, bx / n, by / n
        for y, hlo, hhi, hsg, hk in hs:  # horizontal x vertical edges
            for x, vlo, vhi, vsg, vk in vs:
                if hk != vk and hlo - atol <= x <= hhi + atol and vlo - atol <= y <= vhi + atol:
                    yield x, y, hk, vk, vsg * _SQRT_HALF, hsg * _SQRT_HALF
        for horizontal, edges in ((True, hs), (False, vs)):  # collinear overlapping edges
            for i, e1 in enumerate(edges):
                for e2 in edges[i + 1 :]:
                    if e1[4] == e2[4] or abs(e1[0] - e2[0]) > atol or e1[3] != e2[3]:
                        continue  # opposite side normals: the edges touch, no side to probe
                    for first, second in ((e1, e2), (e2, e1)):
                        for end in (first[1], first[2]):
                            if second[1] - atol <= end <= second[2] + atol:
                                if horizontal:
                                    yield end, first[0], first[4], second[4], 0.0, first[3]
                                else:
                                    yield first[0], end, first[4], second[4], first[3], 0.0


def _circle_circle(
    x1: float, y1: float, r1: float, x2: float, y2: float, r2: float, atol: float
) -> list[tuple[float, float]]:
    """Crossing points of two circles (tangent ones included, within ``atol``)."""
    dx, dy = x2 - x1, y2 - y1
    dist = math.hypot(dx, dy)
    if not (0.0 < dist <= r1 + r2 + atol and dist >= abs(r1 - r2) - atol):
        return []
    a = (r1 * r1 - r2 * r2 + dist * dist) / (2.0 * dist)
    hgt = math.sqrt(max(r1 * r1 - a * a, 0.0))
    ux, uy = dx / dist, dy / dist
    bx, by = x1 + a * ux, y1 + a * uy
    return [(bx - hgt * uy, by + hgt * ux), (bx + hgt * uy, by - hgt * ux)]


def _level_survivor(
    pts: list[tuple[float, float]], t: int, up: float, ue: float, rc: float, norm: Norm, tol: float
) -> NDArray[np.float64] | None:
    """A verified ``w`` in ``S_t`` (it survives through step ``t``), or None if ``S_t`` is empty.

    The exact test of step 2 of :mod:`encircle.capture_bound` (see :class:`_Level`):
    candidates are the corners of ``t W'``, the crossings of the boundaries of ``t W'`` and
    of the capture sets pushed off to the survivors' side, and the top point of every
    capture set (for components bounded by one whole curve); the first that verifies, by a
    direct evaluation of its clearance above ``tol``, is returned.
    """
    if ue != 0.0 and norm == "inf" and _crosses_cover(pts, t * ue, t * up, rc, True):
        return None
    level = _Level(pts, t, up, ue, rc, norm, tol)
    if ue == 0.0:
        return np.zeros(2) if level.survives(0.0, 0.0) else None
    w = level.search()
    return None if w is None else np.array(w)


def _crosses_cover(
    d: NDArray[np.float64] | list[tuple[float, float]],
    R: float,
    h: float,
    rc: float,
    rounded: bool = False,
) -> bool:
    """Whether ``[-R, R]^2`` is covered by the "crosses" inside the box-norm capture sets.

    A sufficient condition for an empty level, cheap and usually met: each capture set
    ``d_k + [-h, h]^2 (+) r_c B`` contains the two rectangles ``[-(h + r_c), h + r_c] x
    [-h, h]`` and ``[-h, h] x [-(h + r_c), h + r_c]`` around ``d_k``; on the grid of their
    edge coordinates, a cell is inside a closed rectangle or disjoint from its interior, so
    testing one point per cell decides the cover exactly (up to the rounding of the edges,
    which can only make a level look empty by an ulp: the safe side for a lower bound).

    Scalar code: the cell midpoints are the same ``0.5 (e_j + e_{j+1})`` of the sorted
    edges, and the cells a rectangle holds are the index ranges of the midpoints it holds
    (``bisect`` on the sorted midpoints), kept as bit masks of rows per column.

    ``rounded``: a cell the crosses miss still counts as covered when its four corners lie
    in one capture set (a convex set, so it holds the whole closed cell): the rounded
    corners the crosses leave out. Still sufficient, and safe for the level search: a
    witness of the exact test (:meth:`_Level.search`) lies in ``[-R, R]^2`` farther than
    its tolerance (``1e-9`` of the scale) from every capture set, while each cell counted
    here is inside one up to the rounding of four distances (``~1e-16`` of it), so the
    search finds none whenever this returns True: the two give the same level answer.
    """
    pts: list[tuple[float, float]] = (
        [(x, y) for x, y in d.tolist()] if isinstance(d, np.ndarray) else d
    )
    ext = h + rc
    nR = -R
    rects: list[tuple[float, float, float, float]] = []  # (xlo, xhi, ylo, yhi), kept ones
    for half_x, half_y in ((ext, h), (h, ext)):  # the wide rectangles, then the tall ones
        for cx, cy in pts:  # (max / min written out: the same choice, ties included)
            xlo, xhi, ylo, yhi = cx - half_x, cx + half_x, cy - half_y, cy + half_y
            if nR > xlo:
                xlo = nR
            if xhi > R:
                xhi = R
            if nR > ylo:
                ylo = nR
            if yhi > R:
                yhi = R
            if xlo < xhi and ylo < yhi:
                rects.append((xlo, xhi, ylo, yhi))
    if not rects:
        return False
    xe = sorted([nR, R] + [r[0] for r in rects] + [r[1] for r in rects])
    ye = sorted([nR, R] + [r[2] for r in rects] + [r[3] for r in rects])
    xs = [(a, b) for a, b in itertools.pairwise(xe) if b > a]  # cells of positive width
    ys = [(a, b) for a, b in itertools.pairwise(ye) if b > a]
    mx = [0.5 * (a + b) for a, b in xs]
    my = [0.5 * (a + b) for a, b in ys]
    cols = [0] * len(mx)
    for xlo, xhi, ylo, yhi in rects:
        rows = (1 << bisect.bisect_right(my, yhi)) - (1 << bisect.bisect_left(my, ylo))
        if rows > 0:
            for j in range(bisect.bisect_left(mx, xlo), bisect.bisect_right(mx, xhi)):
                cols[j] |= rows
    full = (1 << len(my)) - 1
    if not rounded:
        return all(c == full for c in cols)
    hypot = math.hypot
    for j, c in enumerate(cols):
        if c == full:
            continue
        x1, x2 = xs[j]
        for i, (y1, y2) in enumerate(ys):
            if c >> i & 1:
                continue
            for cx, cy in pts:  # the closed cell [x1, x2] x [y1, y2] inside set k?
                ax = max(abs(x1 - cx), abs(x2 - cx)) - h  # its farthest corner, per axis
                ay = max(abs(y1 - cy), abs(y2 - cy)) - h
                if ax <= rc and ay <= rc and hypot(max(ax, 0.0), max(ay, 0.0)) <= rc:
                    break
            else:
                return False
    return True


# -- the search ---------------------------------------------------------------------------
def _unit_sample(norm: Norm) -> NDArray[np.float64]:
    ang = _TWO_PI * np.arange(_SAMPLE_BOUNDARY) / _SAMPLE_BOUNDARY
    u = np.column_stack([np.cos(ang), np.sin(ang)])
    u[np.abs(u) < 1e-15] = 0.0
    boundary = InputSet(1.0, norm).full_speed(u)
    rings = [boundary[:: _SAMPLE_BOUNDARY // n] * f for f, n in _SAMPLE_RINGS]
    return np.vstack([boundary, *rings, np.zeros((1, 2))])


_SAMPLES: dict[str, NDArray[np.float64]] = {n: _unit_sample(n) for n in ("inf", "2")}

#: With a hint (the re-planning evader): every other boundary direction, the inner ring and
#: the centre, plus the pattern of :func:`_refine` around the hint at its first three sizes.
_SAMPLES_COARSE: dict[str, NDArray[np.float64]] = {
    n: np.vstack([a[:_SAMPLE_BOUNDARY:2], a[-13:]]) for n, a in _SAMPLES.items()
}
_HINT_PATTERN = (_REFINE_START * _REFINE_PATTERN[:3]).reshape(-1, 2)


@functools.lru_cache(maxsize=32)
def _scaled_hint_samples(ue: float, norm: Norm) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``ue * _HINT_PATTERN`` and ``ue * _SAMPLES_COARSE[norm]`` (read-only, cached).

    The same products as forming them at every solve: a re-planning evader keeps ``ue``.
    Only for ``ue > 0`` (the cache key does not tell ``0.0`` from ``-0.0``).
    """
    pattern = ue * _HINT_PATTERN
    coarse = ue * _SAMPLES_COARSE[norm]
    pattern.setflags(write=False)
    coarse.setflags(write=False)
    return pattern, coarse


@functools.lru_cache(maxsize=32)
def _hint_template(ue: float, norm: Norm) -> NDArray[np.float64]:
    """The hinted sample array with its fixed rows (``coarse``, after the hint block) filled.

    From the cached arrays of :func:`_scaled_hint_samples` (read-only; ``ue > 0`` only);
    the caller copies it and writes the hint and its pattern into rows
    ``0 .. len(pattern)``.
    """
    pattern, coarse = _scaled_hint_samples(ue, norm)
    out = np.zeros((1 + len(pattern) + len(coarse), 2))
    out[1 + len(pattern) :] = coarse
    out.setflags(write=False)
    return out


def _project(u: NDArray[np.float64], radius: float, norm: Norm) -> NDArray[np.float64]:
    """Euclidean projection of rows onto the ball ``W'`` (as :meth:`InputSet.project`)."""
    if norm == "inf":
        if radius > 0.0:  # the same values as np.clip, without its dispatch overhead
            return np.minimum(np.maximum(u, -radius), radius)
        return np.clip(u, -radius, radius)
    n = np.hypot(u[:, 0], u[:, 1])
    big = n > radius
    if not big.any():  # nothing to scale: the values of ``u`` (the ``where`` below keeps them)
        return u
    return np.where(big[:, None], u * (radius / np.where(big, n, 1.0))[:, None], u)


class _BoxOffsets:
    """Per-solve constants of the box-norm :func:`reach_times` of fixed offsets ``d``.

    Component-first, shape ``(2, N, 1)``: ``al = |d|``, ``sg = sign(d)`` and the stacked
    numerators ``num = (al - r_c, al)`` of ``r1`` and ``z``; ``Q = |al|^2 - r_c^2`` (shape
    ``(N, 1)``). The same values, element for element, as :func:`reach_times` forms at each
    call (scalar IEEE operations in the same order; a sum over the axis of length 2 is the
    single addition ``x[0] + x[1]``), built by one array constructor. ``d`` (the array of
    the offsets ``dl``, only needed by the fallback to :func:`reach_times`) may be None:
    :meth:`offsets` then builds it when first needed.
    """

    __slots__ = ("Q", "d", "n", "num", "positive", "pts", "sg")

    def __init__(
        self, d: NDArray[np.float64] | None, dl: list[tuple[float, float]], rc: float
    ) -> None:
        self.d, self.pts, self.n = d, dl, len(dl)
        self.positive = False  # set by the caller when every row it passes is in W'
        ax = [abs(x) for x, _ in dl]
        ay = [abs(y) for _, y in dl]
        rr = rc * rc
        # (signs as np.sign gives them; a zero sign, whatever its own sign, leaves the
        # closing speed u_p + 0 w_k = u_p)
        arr = np.array(
            [1.0 if x > 0.0 else -1.0 if x < 0.0 else 0.0 for x, _ in dl]
            + [1.0 if y > 0.0 else -1.0 if y < 0.0 else 0.0 for _, y in dl]
            + [a - rc for a in ax]
            + [a - rc for a in ay]
            + ax
            + ay
            + [x * x + y * y - rr for x, y in zip(ax, ay, strict=True)]
        ).reshape(7, -1, 1)
        self.sg, self.num, self.Q = arr[0:2], arr[2:6].reshape(2, 2, -1, 1), arr[6]

    def offsets(self) -> NDArray[np.float64]:
        """The offsets ``d`` as an ``(N, 2)`` array (built on first use if not given)."""
        if self.d is None:
            self.d = np.array(self.pts)
        return self.d


@np.errstate(over="ignore")
def _phi_box(
    pre: _BoxOffsets, w: NDArray[np.float64], up: float, rc: float, positive: bool
) -> NDArray[np.float64]:
    """``min_i a_i(w)`` in the box norm: :func:`reach_times` written out for ``pre``.

    The same elementwise operations in the same order as the unmasked branch of
    :func:`reach_times` (every closing speed and denominator positive), fused into fewer
    array calls; any other input is handed to :func:`reach_times` itself. ``positive``:
    the caller knows every ``|w_k| <= u'_e < u_p`` (rows of ``W'``), so every closing
    speed ``u_p + sign(d_k) w_k >= fl(u_p - u'_e) > 0`` and that test is skipped.
    Overflowing quotients are ``inf``, unwarned, as in :func:`reach_times`.
    """
    B = np.empty((2, 2, pre.n, len(w)))
    np.add(up, pre.sg * w.T[:, None, :], out=B[0])  # v, as in reach_times
    v = B[0]
    if not positive and not v.min() > 0.0:
        return np.asarray(_reach_times(pre.offsets(), w, up, rc, "inf").min(axis=0))
    B[1] = pre.num[1]  # al
    S = B * v  # (v * v, al * v)
    V, P = S[:, 0] + S[:, 1]
    Q = pre.Q
    den = P + np.sqrt(np.maximum(P * P - V * Q, 0.0))
    if not den.min() > 0.0:
        return np.asarray(_reach_times(pre.offsets(), w, up, rc, "inf").min(axis=0))
    r1, z = pre.num / v  # r1 = (al - r_c) / v and z = al / v at once
    out = np.maximum(np.maximum(r1[0], r1[1]), np.minimum(Q / den, np.minimum(z[0], z[1])))
    return np.asarray(np.maximum(out, 0.0).min(axis=0))


def _phi(
    d: NDArray[np.float64] | _BoxOffsets,
    w: NDArray[np.float64],
    up: float,
    rc: float,
    norm: Norm,
) -> NDArray[np.float64]:
    """``phi(w) = min_i a_i(w)`` for rows ``w`` (``d`` may be its box-norm constants)."""
    if isinstance(d, _BoxOffsets):  # (rows of W', u'_e < u_p: see _solve)
        return _phi_box(d, w, up, rc, d.positive)
    return np.asarray(_reach_times(d, w, up, rc, norm).min(axis=0))


def _refine(
    d: NDArray[np.float64] | _BoxOffsets,
    w0: NDArray[np.float64],
    f0: float,
    up: float,
    ue: float,
    norm: Norm,
    rc: float,
    iters: int,
) -> tuple[NDArray[np.float64], float]:
    """Pattern search maximising ``phi`` over ``W'`` from ``w0`` (strict improvements only).

    Each iteration evaluates 8 directions at 6 step sizes at once; it moves to the best
    point if that improves ``phi``, and otherwise shrinks the step below the smallest size
    tried. Deterministic (``argmax`` takes the first of equal values).
    """
    step = _REFINE_START * ue
    for _ in range(iters):
        if step < _REFINE_MIN * ue or not math.isfinite(f0):
            break
        cand = _project((w0[None, None, :] + step * _REFINE_PATTERN).reshape(-1, 2), ue, norm)
        f = _phi(d, cand, up, rc, norm)
        k = int(np.argmax(f))
        if f[k] > f0:
            w0, f0 = cand[k], float(f[k])
            step = min(step * _REFINE_SCALES[k // 8] * 4.0, _REFINE_START * ue)
        else:
            step *= _REFINE_SCALES[-1] / 4.0
    return w0, f0


def _tolerance(d_norm_max: float, rc: float, t: int, up: float) -> float:
    return _CLEARANCE_RTOL * (rc + d_norm_max + t * up)


def _clearance_list(
    d: list[tuple[float, float]],
    w: NDArray[np.float64],
    s: int,
    up: float,
    rc: float,
    norm: Norm,
) -> list[float]:
    """``c_i(w, s)`` for every pursuer, by direct evaluation (scalar code: one ``w``)."""
    sx, sy, su = s * float(w[0]), s * float(w[1]), s * up
    if norm == "2":
        return [max(math.hypot(sx - cx, sy - cy) - su, 0.0) - rc for cx, cy in d]
    out = []
    hypot = math.hypot
    for cx, cy in d:  # hypot(max(qx, 0), max(qy, 0)) - rc (a zero of either sign: same value)
        qx, qy = abs(sx - cx) - su, abs(sy - cy) - su
        out.append(hypot(qx if qx > 0.0 else 0.0, qy if qy > 0.0 else 0.0) - rc)
    return out


def _solve(
    e: NDArray[np.float64],
    d: NDArray[np.float64],
    up: float,
    ue_full: float,
    rc: float,
    norm: Norm,
    horizon: int,
    hint: NDArray[np.float64] | None,
    refine_iters: int,
) -> CaptureTimeBound:
    """:func:`capture_time_bound_at` with ``d = p - e`` (the evader's frame); see the module.

    With compiled kernels (:mod:`encircle.kernels`), :func:`_solve_compiled` runs instead
    (the same bits); the code below is the reference, and runs for the branches the kernel
    hands back (captured at the start, speed 0, masked box-norm reach times).
    """
    if kernels.enabled():
        out = _solve_compiled(e, d, up, ue_full, rc, norm, horizon, hint, refine_iters)
        if out is not None:
            return out
    dl = [(x, y) for x, y in d.tolist()]  # Python floats, the same values
    dist = [math.hypot(x, y) for x, y in dl]
    ue = min(ue_full, up)
    reduced = ue_full > up
    if min(dist) <= rc:
        return CaptureTimeBound(
            0,
            np.zeros(2),
            e,
            tuple(i for i, r in enumerate(dist) if r <= rc),
            min(dist) - rc,
            0.0,
            False,
            ue,
            reduced,
            norm,
            0.0,
            0,
            "captured-at-start",
        )
    dmax = max(dist)
    upts = list(dict.fromkeys(dl))  # exact duplicates once
    pre: NDArray[np.float64] | _BoxOffsets
    if norm == "inf":
        pre = _BoxOffsets(None, upts, rc)
        # every velocity phi sees is a row of W' (projected, scaled unit samples, probes):
        # |w_k| <= u'_e, so u'_e < u_p makes every closing speed positive
        pre.positive = ue < up
    else:
        pre = np.array(upts)

    def tol(t: int) -> float:
        return _tolerance(dmax, rc, t, up)

    # min_i c_i(w, t) by (w, t): the certificate below usually re-evaluates the check of
    # the sampled witness (a zero of either sign gives the same clearances)
    cmemo: dict[tuple[float, float, int], float] = {}

    def cmin(w: NDArray[np.float64], t: int) -> float:
        wx, wy = w.tolist()
        key = (wx, wy, t)
        c = cmemo.get(key)
        if c is None:
            c = cmemo[key] = min(_clearance_list(dl, w, t, up, rc, norm))
        return c

    def verified(w: NDArray[np.float64], t: int) -> bool:
        return t <= 0 or cmin(w, t) > tol(t)

    # 1. sampled witness, refined
    if hint is None:
        samples = ue * _SAMPLES[norm]
    else:  # the hint, a pattern around it, and a coarser global sample
        if ue > 0.0:  # (the cache would merge 0.0 and -0.0)
            pattern, coarse = _scaled_hint_samples(ue, norm)
        else:
            pattern, coarse = ue * _HINT_PATTERN, ue * _SAMPLES_COARSE[norm]
        m = 1 + len(pattern)
        if norm == "inf" and ue > 0.0:  # _project written out, in place (same values)
            hx, hy = hint.tolist()
            h0 = (min(max(hx, -ue), ue), min(max(hy, -ue), ue))
            samples = _hint_template(ue, norm).copy()
            samples[0] = h0
            block = samples[1:m]
            np.add(samples[:1], pattern, out=block)  # (the row h0 itself: same values)
            np.maximum(block, -ue, out=block)
            np.minimum(block, ue, out=block)
        else:
            h0a = _project(np.asarray(hint, dtype=float)[None, :], ue, norm)
            samples = np.empty((m + len(coarse), 2))
            samples[:1] = h0a
            samples[1:m] = _project(h0a + pattern, ue, norm)
            samples[m:] = coarse
    f = _phi(pre, samples, up, rc, norm)
    k = int(f.argmax())
    witness, reach = samples[k], float(f[k])
    if ue > 0.0:
        witness, reach = _refine(pre, witness, reach, up, ue, norm, rc, refine_iters)
    lo = horizon if not math.isfinite(reach) else min(horizon, max(0, math.ceil(reach) - 1))
    if not verified(witness, lo):  # rounding near an integer reach time: claim less
        good = 0  # the clearance is nonincreasing in s, (b): bisect for the last verified s
        while lo - good > 1:
            mid = (good + lo) // 2
            good, lo = (mid, lo) if verified(witness, mid) else (good, mid)
        lo = good
    # 2.-3. exact level tests: gallop up from lo + 1, then bisect
    tests = 0
    from_probe = False
    hi: int | None = None
    t, stride = lo + 1, 1
    while t <= horizon:
        tests += 1
        w = _level_survivor(upts, t, up, ue, rc, norm, tol(t))
        if w is None:
            hi = t
            break
        lo, witness, from_probe = t, w, True
        stride *= 2
        t = min(lo + stride, horizon) if lo < horizon else horizon + 1
    if hi is not None:
        while hi - lo > 1:
            mid = (lo + hi) // 2
            tests += 1
            w = _level_survivor(upts, mid, up, ue, rc, norm, tol(mid))
            if w is None:
                hi = mid
            else:
                lo, witness, from_probe = mid, w, True
    if from_probe:  # improve a probe witness by the same search, keeping it a witness
        reach = float(_phi(pre, witness[None, :], up, rc, norm)[0])
        if ue > 0.0:  # (a probe lies near a capture set: always worth a few iterations)
            iters = max(refine_iters, _PROBE_REFINE_ITERS)
            w2, r2 = _refine(pre, witness, reach, up, ue, norm, rc, iters)
            if verified(w2, lo):
                witness, reach = w2, r2
    steps = lo + 1
    reached = hi is None
    clear = cmin(witness, lo)
    if reached:
        binding: tuple[int, ...] = ()
    else:
        hit = _clearance_list(dl, witness, steps, up, rc, norm)
        binding = tuple(i for i, c in enumerate(hit) if c <= tol(steps)) or (int(np.argmin(hit)),)
    wx, wy = witness.tolist()
    ex, ey = e.tolist()  # e + steps * w, elementwise (the same two roundings)
    return CaptureTimeBound(
        steps,
        np.array([wx, wy]),
        np.array([ex + steps * wx, ey + steps * wy]),
        binding,
        clear,
        reach,
        reached,
        ue,
        reduced,
        norm,
        tol(lo),
        tests,
        "arrangement" if ue > 0.0 else "stationary",
    )


#: ``_REFINE_PATTERN`` as rows, for the compiled kernel.
_REFINE_ROWS = np.ascontiguousarray(_REFINE_PATTERN.reshape(-1, 2))


def _solve_compiled(
    e: NDArray[np.float64],
    d: NDArray[np.float64],
    up: float,
    ue_full: float,
    rc: float,
    norm: Norm,
    horizon: int,
    hint: NDArray[np.float64] | None,
    refine_iters: int,
) -> CaptureTimeBound | None:
    """:func:`_solve` by the compiled kernel ``encircle._kernels.capture.solve``, or None.

    None when the kernel meets a branch it does not port (see that module) or the scalars
    are not plain floats (the reference then runs, on the same inputs). Every field is the
    one :func:`_solve` returns, bit for bit.
    """
    if not (type(up) is float and type(ue_full) is float and type(rc) is float):
        return None
    if norm not in ("inf", "2"):
        return None
    kc = kernels.load("capture")  # (imported once; then found in sys.modules)
    hx, hy = (0.0, 0.0) if hint is None else hint.tolist()
    st, steps, wx, wy, bind, clear, reach, reached, tolv, tests = kc.solve(
        np.ascontiguousarray(d, dtype=np.float64),
        up,
        ue_full,
        rc,
        norm == "2",
        horizon,
        hint is not None,
        float(hx),
        float(hy),
        refine_iters,
        _SAMPLES[norm],
        _HINT_PATTERN,
        _SAMPLES_COARSE[norm],
        _REFINE_ROWS,
        _REFINE_SCALES,
    )
    if st:
        return None
    ex, ey = e.tolist()
    return _kernel_bound(
        ex, ey, steps, wx, wy, bind.tolist(), clear, reach, reached, up, ue_full, norm, tolv, tests
    )


def _kernel_bound(
    ex: float,
    ey: float,
    steps: int,
    wx: float,
    wy: float,
    bind: list[int],
    clear: float,
    reach: float,
    reached: bool,
    up: float,
    ue_full: float,
    norm: Norm,
    tolv: float,
    tests: int,
) -> CaptureTimeBound:
    """The :class:`CaptureTimeBound` of a kernel answer (status 0) from ``e = (ex, ey)``."""
    return CaptureTimeBound(
        steps,
        np.array([wx, wy]),
        np.array([ex + steps * wx, ey + steps * wy]),  # e + steps * w, elementwise
        tuple(i for i, b in enumerate(bind) if b),
        clear,
        reach,
        reached,
        min(ue_full, up),
        ue_full > up,
        norm,
        tolv,
        tests,
        "arrangement",
    )


def _solve_many_compiled(
    D: NDArray[np.float64],
    up: NDArray[np.float64],
    ue_full: NDArray[np.float64],
    rc: NDArray[np.float64],
    disk: NDArray[np.bool_],
    horizon: NDArray[np.int64],
    has_hint: NDArray[np.bool_],
    hint: NDArray[np.float64],
    refine_iters: NDArray[np.int64],
) -> tuple[NDArray[Any], ...]:
    """:func:`_solve_compiled` on many states at once (``encircle._kernels.capture.solve_many``).

    ``D (n, N, 2)`` holds the offsets ``p - e`` of each state; the other arguments are per
    state (``disk`` True for the Euclidean norm; ``hint (n, 2)`` read where ``has_hint``).
    The scalars must be what :func:`_solve_compiled` accepts (plain floats there: here
    float64 arrays of the same values). Returns the kernel's ``(status, steps, w,
    binding, clearance, reach_time, horizon_reached, tolerance, tests)``; a state with
    status 1 is one :func:`_solve_compiled` hands back to the reference.
    """
    kc = kernels.load("capture")  # (imported once; then found in sys.modules)
    out: tuple[NDArray[Any], ...] = kc.solve_many(
        np.ascontiguousarray(D, dtype=np.float64),
        np.ascontiguousarray(up, dtype=np.float64),
        np.ascontiguousarray(ue_full, dtype=np.float64),
        np.ascontiguousarray(rc, dtype=np.float64),
        np.ascontiguousarray(disk, dtype=np.bool_),
        np.ascontiguousarray(horizon, dtype=np.int64),
        np.ascontiguousarray(has_hint, dtype=np.bool_),
        np.ascontiguousarray(hint, dtype=np.float64),
        np.ascontiguousarray(refine_iters, dtype=np.int64),
        _SAMPLES["inf"],
        _SAMPLES["2"],
        _HINT_PATTERN,
        _SAMPLES_COARSE["inf"],
        _SAMPLES_COARSE["2"],
        _REFINE_ROWS,
        _REFINE_SCALES,
    )
    return out


# -- public entry points ------------------------------------------------------------------
def pursuer_reach(pursuer_speed: float, input_noise: float) -> float:
    """The radius of the set of a pursuer's *applied* inputs, ``u_p + input_noise``.

    The game applies the command (in ``U``, radius ``u_p``) plus an error of norm at most
    ``input_noise`` in the same norm (:class:`encircle.game.Noise`), so the applied input
    lies in ``U (+) input_noise B = (u_p + input_noise) B``: the set the bound must give the
    pursuers. Without input noise it is ``u_p`` itself (``u_p + 0.0``, the same float).
    Position noise moves nobody and does not enter.
    """
    return float(pursuer_speed) + float(input_noise)


def _is_clean(value: object, ndim: int) -> TypeGuard[NDArray[np.float64]]:
    """Whether ``value`` already is what the validator would return (up to a copy).

    A plain native-endian float64 ndarray of shape ``(2,)`` (``ndim`` 1) or ``(N, 2)``
    with ``N >= 1`` (``ndim`` 2), every entry finite: :func:`~encircle._validate.as_point`
    / :func:`~encircle._validate.as_points` would accept it and return a copy with the
    same values, which the solve only reads. Anything else goes through the validator
    (and its error messages).
    """
    if not (
        type(value) is np.ndarray
        and value.dtype == _FLOAT64
        and value.ndim == ndim
        and value.shape[-1] == 2
        and value.shape[0] >= 1
    ):
        return False
    isfinite = math.isfinite  # (scalar checks of the few entries: no array temporaries)
    if ndim == 1:
        x, y = value.tolist()
        return isfinite(x) and isfinite(y)
    return all(isfinite(x) and isfinite(y) for x, y in value.tolist())


_FLOAT64 = np.dtype(np.float64)


def capture_time_bound(scenario: Scenario, *, horizon: int | None = None) -> CaptureTimeBound:
    """The certified capture-time lower bound of a scenario and the escape attaining it.

    Parameters
    ----------
    scenario : Scenario
        Initial positions, speeds ``u_{p,max}``, ``u_{e,max}``, capture radius, norm and
        ``input_noise``: the pursuers are given their true reach ``u_{p,max} +
        input_noise`` per step (:func:`pursuer_reach`); ``position_noise`` plays no part.
    horizon : int, optional
        Largest step examined (default ``scenario.max_steps``): when the escape survives
        it, ``steps = horizon + 1`` and ``horizon_reached`` is set.

    Returns
    -------
    CaptureTimeBound
        ``steps`` is the open-loop value ``T*`` of :mod:`encircle.capture_bound`: no
        pursuit strategy captures before it against the evader playing ``direction``.

    Raises
    ------
    ValidationError
        ``scenario`` is not a :class:`~encircle.scenario.Scenario`, or ``horizon`` is not
        an integer in ``[1, 10_000_000]``.

    Examples
    --------
    >>> import encircle
    >>> from encircle.capture_bound import capture_time_bound
    >>> capture_time_bound(encircle.Scenario.paper("2")).steps >= 1
    True
    """
    if not isinstance(scenario, Scenario):
        raise ValidationError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    H = scenario.max_steps if horizon is None else horizon
    H = as_int(H, "horizon", minimum=1, maximum=MAX_HORIZON)
    d = np.asarray(scenario.pursuers - scenario.evader, dtype=float)
    return _solve(
        scenario.evader,
        d,
        pursuer_reach(scenario.pursuer_speed, scenario.input_noise),
        scenario.evader_speed,
        scenario.capture_radius,
        scenario.norm,
        H,
        None,
        refine_iters=200,
    )


def capture_time_bound_at(
    pursuers: ArrayLike,
    evader: ArrayLike,
    limits: Limits,
    *,
    horizon: int = DEFAULT_HORIZON,
    hint: ArrayLike | None = None,
    refine_iters: int = 200,
) -> CaptureTimeBound:
    """The same bound from an arbitrary state (the re-planning evader's per-step solve).

    Parameters
    ----------
    pursuers : array_like, shape (N, 2)
        Current pursuer positions.
    evader : array_like, shape (2,)
        Current evader position.
    limits : Limits
        Input sets ``U``, ``W`` (same norm), capture radius and ``input_noise`` (the
        pursuers reach ``U``'s radius plus ``input_noise`` per step, :func:`pursuer_reach`);
        every radius at most :data:`MAX_MAGNITUDE`.
    horizon : int
        Largest step examined (see :func:`capture_time_bound`).
    hint : array_like, shape (2,), optional
        A velocity tried first (the previous step's escape: from the new state it still
        survives one step less, so the search starts at most one step below the answer).
        It changes the speed of the search and possibly the tie-break, never the bound.
    refine_iters : int
        Iterations of the pattern search on the continuous reach time (quality of the
        escape direction, not of the bound).

    Returns
    -------
    CaptureTimeBound
        With ``target`` in absolute coordinates.

    Raises
    ------
    ValidationError
        Malformed positions, a ``limits`` that is not a :class:`~encircle.scenario.Limits`,
        input sets of different norms, a radius or noise bound above
        :data:`MAX_MAGNITUDE`, or ``horizon`` / ``refine_iters`` out of range.
    """
    if not isinstance(limits, Limits):
        raise ValidationError(f"limits must be a Limits, got {type(limits).__name__}")
    if limits.pursuer.norm != limits.evader.norm:
        raise ValidationError(
            f"limits.pursuer.norm and limits.evader.norm must agree, got "
            f"{limits.pursuer.norm!r} and {limits.evader.norm!r}"
        )
    if not limits.pursuer.radius > 0:
        raise ValidationError(f"limits.pursuer.radius must be > 0, got {limits.pursuer.radius!r}")
    if not limits.capture_radius > 0:
        raise ValidationError(f"limits.capture_radius must be > 0, got {limits.capture_radius!r}")
    for label, value in (
        ("limits.pursuer.radius", limits.pursuer.radius),
        ("limits.evader.radius", limits.evader.radius),
        ("limits.capture_radius", limits.capture_radius),
        ("limits.input_noise", limits.input_noise),
    ):
        if not 0 <= value <= MAX_MAGNITUDE:
            raise ValidationError(
                f"{label} must be in [0, {MAX_MAGNITUDE:g}] (beyond it the reach times "
                f"overflow), got {value!r}"
            )
    P = pursuers if _is_clean(pursuers, 2) else as_points(pursuers, "pursuers")
    e = evader if _is_clean(evader, 1) else as_point(evader, "evader")
    H = as_int(horizon, "horizon", minimum=1, maximum=MAX_HORIZON)
    it = as_int(refine_iters, "refine_iters", minimum=0, maximum=100_000)
    h = None if hint is None else (hint if _is_clean(hint, 1) else as_point(hint, "hint"))
    return _solve(
        e,
        np.asarray(P - e, dtype=float),
        pursuer_reach(limits.pursuer.radius, limits.input_noise),
        limits.evader.radius,
        limits.capture_radius,
        limits.norm,
        H,
        h,
        it,
    )
