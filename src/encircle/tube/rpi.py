r"""The error set of the double-integrator tube: an RPI outer approximation of the mRPI set.

Relative system and error dynamics
----------------------------------
A guardian is a double integrator (:mod:`encircle.dynamics.double_integrator`), the evader a
single integrator ``e(t+1) = e(t) + u_e(t)``. In the relative state ``x = (p - e, v)`` in
``R^4`` (position relative to the evader, the guardian's own velocity)

``x(t+1) = A x + B a + G w``,  ``A = [[I, I], [0, I]]``, ``B = [[I/2], [I]]``,
``G = [[-I], [0]]``,

with ``a`` the acceleration and ``w = u_e`` in ``W = {||w|| <= u_e}``. With the nominal
system ``z(t+1) = A z + B c`` and the control law ``a = c + K (x - z)`` the error
``s = x - z`` obeys ``s(t+1) = A_K s + G w``, ``A_K = A + B K``. The error set ``F`` of the
tube must be robust positively invariant (RPI): ``A_K F (+) G W`` in ``F``. The smallest
one is the minimal RPI set ``F_inf = (+)_{i >= 0} A_K^i G W``.

The ancillary feedback (a choice: pole placement, two real poles)
-----------------------------------------------------------------
``K = k (x) I`` acts on each axis alike: the per-axis system ``A_1 = [[1, 1], [0, 1]]``,
``B_1 = (1/2, 1)`` with gain ``k = (k_1, k_2)`` has the characteristic polynomial
``(z - l_1)(z - l_2)`` for ``k_1 = -(1 - l_1)(1 - l_2)``, ``k_2 = l_1 + l_2 - 2 - k_1/2``
(:func:`place_poles`). Why real poles in ``(0, 1)`` and not LQR:

* The transfer function from the disturbance to the velocity error is
  ``-k_1 / ((z - l_1)(z - l_2))`` (no zeros), whose impulse response is one-signed for
  real positive poles and sums to 1. So the velocity extent of ``F_inf`` is exactly
  ``u_e``, the least any stabilising linear feedback can achieve (for any ``K`` the
  velocity errors of one impulse sum to 1, so their absolute sum is at least 1). The
  velocity tightening ``u_p - u_e`` is the scarce resource when ``u_p`` is barely above
  ``u_e``; complex (LQR-like) poles would overshoot and spend more of it.
* The acceleration used by the feedback, ``h_F(K' d)``, falls and the position extent of
  ``F`` grows as the poles approach 1 (their product stays near 1.6 ``u_e^2``); a double
  pole is within a few per cent of the best pair for a given acceleration budget. The
  default (:func:`choose_poles`) is the fastest double pole whose feedback uses at most
  ``share`` (default :data:`FEEDBACK_SHARE`) of ``a_max``: the smallest position tube
  that leaves the rest of the acceleration to the nominal input.
* A deadbeat gain (both poles 0) gives the exact mRPI in two terms but uses ``2 u_e`` of
  acceleration, far more than a realistic ``a_max``.

Why not Raković's ``(1 - alpha)^{-1} F_s``, and what is used instead
--------------------------------------------------------------------
Raković, Kerrigan, Kouramas, Mayne (2005) scale ``F_s = (+)_{i<s} A_K^i G W`` by
``(1 - alpha)^{-1}`` under the condition ``A_K^s G W in alpha G W``. Here ``G W`` has no
interior (its velocity part is 0) while ``A_K^s G`` has a non-zero velocity block for every
non-deadbeat ``K``, so the condition never holds; by the support-function identity
``h_{A_K F (+) GW}(c) = (1 - alpha)^{-1} [h_{F_s}(c) + h_W(G' A_K^{s}{}' c) - alpha h_W(G' c)]``
the scaled set is then not RPI either. The sum is closed instead with an RPI *tail*:

``F = F_s (+) A_K^s Omega``,  ``Omega`` any RPI set.

*F is RPI*: ``A_K F (+) GW = F_s (+) A_K^s (GW (+) A_K Omega) in F_s (+) A_K^s Omega``
(using ``A_K F_s (+) GW = F_s (+) A_K^s GW`` and ``GW (+) A_K Omega in Omega``).
*F contains the mRPI*: ``F_inf = F_s (+) A_K^s F_inf`` and ``F_inf in Omega`` (every closed
RPI set containing 0 contains ``F_inf``). *Certified error*: ``F_s in F_inf``, so
``F_inf in F in F_inf (+) A_K^s Omega``; in support functions
``h_{F_inf}(c) <= h_F(c) <= h_{F_inf}(c) + h_{A_K^s Omega}(c)``, and the Hausdorff distance
is at most the radius of ``A_K^s Omega``. ``s`` is the least number of terms that brings
it below ``tol * u_e / 2`` (see the margin below for the other half).

``Omega`` (per axis, in ``R^2``): with ``A_1K = U T U'`` (``U`` orthogonal, ``T`` upper
triangular, real poles) and ``D = diag(1, delta)``, ``M = D^{-1} T D`` has
``||M||_inf = rho < 1`` for ``delta = (1 - |t_11|) / (2 |t_12|)``; the parallelogram
``Omega_1 = {y : ||D^{-1} U' y||_inf <= r}`` with ``r = 2 ||D^{-1} U' g_1||_inf / (1 - rho)``
is RPI with room: ``A_1K Omega_1 (+) g_1 [-1, 1] in (1 + rho)/2 Omega_1``.

*Strictness margin.* The set actually built is ``F_1 = F_1s (+) A_1K^s Omega_1 (+) mu
Omega_1``: RPI by the same argument (``A_1K mu Omega_1 in rho mu Omega_1``), with a slack of
at least ``(1 - rho) mu h_{Omega_1}(n)`` on every facet normal ``n``
(:attr:`ErrorSet.invariance_slack`, checked at construction), which keeps the tube QP
feasible in floating point. (The tail alone leaves a slack multiplied by ``A_1K^s``, thin
in some direction: ~1e-9 instead of ~1e-6.) Half of the tolerance goes to the tail, half
to the margin: ``F_inf in F in F_inf (+) T`` with ``T`` the tail and margin terms, whose
radius is :attr:`ErrorSet.hausdorff_bound` ``<= tol * u_e``.

Structure: one scalar set per disturbance generator
---------------------------------------------------
``W`` is written as a zonogon ``W~ = (+)_j [-1, 1] g_j`` containing it: the box itself
(``g_j = u_e e_j``) or, for the disk, the regular polygon with ``disk_sides`` sides
*circumscribed* about it (the polygon of :meth:`encircle.sets.InputSet.halfplanes_outer`).
Because ``A_K = A_1K (x) I`` and ``G = g_1 (x) I`` with ``g_1 = (-1, 0)``, an error driven
by ``w = sum_j xi_j g_j`` splits as ``s = sum_j y_j (x) g_j`` with each ``y_j`` in ``R^2``
driven by the scalar ``xi_j`` in ``[-1, 1]``. So

``F = (+)_j F_1 (x) g_j``,  ``h_F(c) = sum_j h_{F_1}((c_q . g_j, c_v . g_j))``,

where ``F_1 = (+)_i [-1, 1] gamma_i`` is the planar set of the scalar system, a zonogon
with generators ``gamma_i = A_1K^i g_1`` (``i < s``) and the four generators of
``A_1K^s Omega_1`` and ``mu Omega_1``; its facets are normal to its generators
(:attr:`ErrorSet.normals`).
``F`` is RPI for ``W~`` (hence for ``W``), and for the box ``F`` is the exact mRPI
approximation of ``W``; for the disk, ``W~`` is inside the disk of radius
``u_e / cos(pi / disk_sides)``, so ``h_F <= h_{F_inf(W)} / cos(pi/disk_sides) + h_tail``.

Tightened sets (all through support functions)
----------------------------------------------
* position in the sector ``{q : A_sec q <= 0}``: ``a_j . z_q <= -h_F((a_j, 0)) - eps``
  (:meth:`ErrorSet.sector_bounds`; exact Pontryagin difference of the product set);
* velocity: ``||z_v|| <= u_p - r_v - eps`` with ``r_v`` the radius of the velocity
  projection of ``F`` in the norm (:meth:`ErrorSet.image_radius` of ``(0, 1)``);
* input: ``||c|| <= a_max - r_a - eps`` with ``r_a`` the radius of ``K F`` (the image of
  ``k``). For the disk these radii are those of ``h_{F_1}(alpha) W~`` (its circumradius).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle.errors import SolverError, ValidationError
from encircle.sets import InputSet

__all__ = [
    "RPI_TOL",
    "MAX_TERMS",
    "POLE_RANGE",
    "FEEDBACK_SHARE",
    "ErrorSet",
    "place_poles",
    "ancillary_gain",
    "closed_loop",
    "disturbance_generators",
    "error_set",
    "choose_poles",
    "minkowski_support",
]

#: Default certified Hausdorff distance between ``F`` and the mRPI set, relative to
#: ``u_e``: the tube is within 0.01 % of the evader's step of the smallest possible one,
#: for ~50 terms (facets of ``F_1``) at the default poles of ``a_max = 0.3``, ``u_e = 1``.
RPI_TOL = 1e-4

#: Most terms ``s`` of the Minkowski sum (poles near 1 need many; beyond this the
#: construction refuses rather than build a QP with thousands of rows).
MAX_TERMS = 1500

#: The double poles :func:`choose_poles` searches: faster than 0.05 is never needed with a
#: realistic acceleration bound, and slower than 0.95 makes the position tube 40 ``u_e``.
POLE_RANGE = (0.05, 0.95)

#: Default share of ``a_max`` the ancillary feedback may use (the rest is the nominal
#: input's). Measured on a 90-degree sector with ``u_p = 1.2``, ``a_max = 0.3``,
#: ``u_e = 1`` (box): 0.8 gives a position tube of 6.7 ``u_e`` instead of 10.4 at 0.5 and
#: brings a guardian to 12.2 instead of 18.8 from a still evader; 0.9 gains only 10 % more.
#: The nominal keeps ``0.2 a_max``, enough to stop from its speed bound well within the
#: horizon.
FEEDBACK_SHARE = 0.8

#: Bisection steps of :func:`choose_poles` (the pole is found to ~1e-6 of the range).
_BISECT_STEPS = 20

_G1 = np.array([-1.0, 0.0])
_G1.setflags(write=False)


def _kron_eye(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """``a (x) I_2``: a per-axis matrix acting on both axes of ``(q, v)``."""
    res: NDArray[np.float64] = np.kron(a, np.eye(2)).astype(np.float64)
    return res


def _readonly(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a.setflags(write=False)
    return a


def _as_poles(poles: ArrayLike) -> tuple[float, float]:
    try:
        arr = np.asarray(poles, dtype=float)
    except (TypeError, ValueError):
        raise ValidationError(f"poles must be two real numbers, got {poles!r:.80}") from None
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValidationError(f"poles must be two real numbers, got {poles!r:.80}")
    if not (np.all(arr > 0.0) and np.all(arr < 1.0)):
        raise ValidationError(f"poles must lie in (0, 1), got {arr.tolist()}")
    return float(arr[0]), float(arr[1])


def place_poles(poles: ArrayLike) -> NDArray[np.float64]:
    """Per-axis gain ``k = (k_1, k_2)`` placing the eigenvalues of ``A_1 + B_1 k`` at ``poles``.

    ``A_1 = [[1, 1], [0, 1]]``, ``B_1 = (1/2, 1)'``: the closed loop's characteristic
    polynomial is ``z^2 - (2 + k_1/2 + k_2) z + (1 + k_2 - k_1/2)``, which equals
    ``(z - l_1)(z - l_2)`` for ``k_1 = -(1 - l_1)(1 - l_2)`` and ``k_2 = l_1 + l_2 - 2 - k_1/2``.

    Parameters
    ----------
    poles : array_like, shape (2,)
        Real poles ``(l_1, l_2)`` in ``(0, 1)``.

    Returns
    -------
    ndarray, shape (2,)
    """
    l1, l2 = _as_poles(poles)
    k1 = -(1.0 - l1) * (1.0 - l2)
    k2 = l1 + l2 - 2.0 - 0.5 * k1
    return np.array([k1, k2])


def closed_loop(k: ArrayLike) -> NDArray[np.float64]:
    """The per-axis closed loop ``A_1K = A_1 + B_1 k`` (2x2)."""
    k1, k2 = (float(v) for v in np.asarray(k, dtype=float))
    return np.array([[1.0 + 0.5 * k1, 1.0 + 0.5 * k2], [k1, 1.0 + k2]])


def ancillary_gain(poles: ArrayLike) -> NDArray[np.float64]:
    """``K = k (x) I`` (2x4) of the relative system ``x = (q, v)``: ``a = k_1 q + k_2 v``."""
    return _kron_eye(place_poles(poles)[None, :])


def disturbance_generators(W: InputSet, disk_sides: int = 16) -> NDArray[np.float64]:
    """Generators ``g_j`` (rows) of the zonogon ``W~ = (+)_j [-1, 1] g_j`` containing ``W``.

    The box is exact (``u_e e_1``, ``u_e e_2``). The disk gets the regular polygon with
    ``disk_sides`` sides circumscribed about it, facet normals at angles
    ``2 pi (i + 1/2) / disk_sides`` (as :meth:`InputSet.halfplanes_outer`): its edges are
    ``2 u_e tan(pi / disk_sides)`` long and the generators are the half-edges of one half
    of the polygon.
    """
    r = float(W.radius)
    if W.norm == "inf":
        return np.array([[r, 0.0], [0.0, r]])
    if isinstance(disk_sides, bool) or not isinstance(disk_sides, (int, np.integer)):
        raise ValidationError(f"disk_sides must be an even integer >= 4, got {disk_sides!r}")
    n = int(disk_sides)
    if n < 4 or n % 2:
        raise ValidationError(f"disk_sides must be an even integer >= 4, got {disk_sides!r}")
    half = r * math.tan(math.pi / n)
    ang = 2.0 * np.pi * (np.arange(n // 2) + 0.5) / n
    return half * np.column_stack([-np.sin(ang), np.cos(ang)])


def minkowski_support(
    A: ArrayLike,
    G: ArrayLike,
    support_W: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    terms: int,
    c: ArrayLike,
) -> NDArray[np.float64]:
    """``h(c) = sum_{i < terms} h_W(G' (A')^i c)``: the support function of ``(+)_i A^i G W``.

    Exact for any convex ``W`` (the support function of a Minkowski sum is the sum of the
    support functions, and ``h_{M X}(c) = h_X(M' c)``). Independent of :class:`ErrorSet`'s
    factorised representation, so tests compare the two.

    Parameters
    ----------
    A : array_like, shape (n, n)
    G : array_like, shape (n, p)
    support_W : callable
        Support function of ``W`` on rows ``(..., p)``.
    terms : int
        Number of terms ``s`` (0 gives 0).
    c : array_like, shape (..., n)
        Directions.

    Returns
    -------
    ndarray, shape (...)
    """
    Am = np.asarray(A, dtype=float)
    Gm = np.asarray(G, dtype=float)
    d = np.array(c, dtype=float)
    total = np.zeros(d.shape[:-1])
    for _ in range(int(terms)):
        total = total + support_W(d @ Gm)
        d = d @ Am
    return total


def _upper_triangular_form(
    M: NDArray[np.float64], lam: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(U, T)``: ``U`` orthogonal, ``T = U' M U``, ``U[:, 0]`` an eigenvector of ``lam``."""
    _, _, vt = np.linalg.svd(M - lam * np.eye(2))
    u1 = vt[-1] / np.linalg.norm(vt[-1])
    U = np.column_stack([u1, [-u1[1], u1[0]]])
    return U, U.T @ M @ U


def _tail_set(
    A1K: NDArray[np.float64], poles: tuple[float, float]
) -> tuple[NDArray[np.float64], float, float]:
    """``(V, r, rho)``: ``Omega_1 = {||V^{-1} y||_inf <= r}``, ``||V^{-1} A_1K V||_inf = rho``.

    See the module docstring; both orderings of the poles are tried and the one with the
    smaller contraction kept. ``rho`` is the computed infinity norm itself.
    """
    best: tuple[NDArray[np.float64], float, float] | None = None
    for lam in poles:
        U, T = _upper_triangular_form(A1K, lam)
        t = abs(float(T[0, 1]))
        delta = (1.0 - abs(float(T[0, 0]))) / (2.0 * t) if t > 0.0 else 1.0
        D = np.diag([1.0, delta])
        V = U @ D
        Vinv = np.linalg.inv(V)
        rho = float(np.abs(Vinv @ A1K @ V).sum(axis=1).max())
        if not rho < 1.0:
            continue
        r = 2.0 * float(np.abs(Vinv @ _G1).max()) / (1.0 - rho)
        if best is None or rho < best[2]:
            best = (V, r, rho)
    if best is None:
        raise SolverError(f"no contractive coordinates found for the poles {poles}")
    return best


def _normals(gens: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit normals of the edges of the zonogon ``(+)[-1, 1] gens`` (one per direction)."""
    perp = np.column_stack([-gens[:, 1], gens[:, 0]])
    perp /= np.linalg.norm(perp, axis=1)[:, None]
    # one sign per direction (the set is symmetric), then drop parallel duplicates
    flip = (perp[:, 1] < 0) | ((perp[:, 1] == 0) & (perp[:, 0] < 0))
    perp[flip] *= -1.0
    ang = np.arctan2(perp[:, 1], perp[:, 0])
    order = np.argsort(ang, kind="stable")
    keep: list[int] = []
    for i in order:
        if keep and abs(ang[i] - ang[keep[-1]]) < 1e-13:
            continue
        keep.append(int(i))
    return perp[keep]


@dataclass(frozen=True, eq=False)
class ErrorSet:
    """The error set ``F = (+)_j F_1 (x) g_j`` of the double-integrator tube (module docstring).

    Build with :func:`error_set`. Every array is read-only.

    Attributes
    ----------
    W : InputSet
        The evader's input set (the disturbance set).
    poles : tuple of float
        Poles of the per-axis closed loop.
    k : ndarray, shape (2,)
        Per-axis gain; ``K = k (x) I``.
    K : ndarray, shape (2, 4)
        Ancillary feedback ``a = c + K (x - z)``.
    A_K : ndarray, shape (4, 4)
        Closed-loop matrix ``A + B K`` of the error ``s(t+1) = A_K s + G w``.
    G : ndarray, shape (4, 2)
        ``[[-I], [0]]``.
    A1K : ndarray, shape (2, 2)
        The per-axis closed loop.
    terms : int
        ``s``: number of terms ``A_1K^i g_1`` before the tail.
    disturbance_generators : ndarray, shape (m, 2)
        Generators ``g_j`` of the zonogon ``W~`` containing ``W``.
    scalar_generators : ndarray, shape (terms + 4, 2)
        Generators of ``F_1``: ``A_1K^i g_1`` for ``i < terms``, then the four of
        :attr:`tail_generators`.
    tail_generators : ndarray, shape (4, 2)
        Generators of the tail ``A_1K^s Omega_1`` (two) and of the strictness margin
        ``mu Omega_1`` (two): everything ``F_1`` has beyond ``F_1s``.
    normals : ndarray, shape (N, 2)
        Unit facet normals of ``F_1`` (one per direction; ``F_1 = {y : |n . y| <= h}``).
    offsets : ndarray, shape (N,)
        ``h_{F_1}(n)`` for each normal.
    hausdorff_bound : float
        Certified bound on the Euclidean Hausdorff distance between ``F`` and the mRPI set
        of ``W~`` (``W`` itself for the box).
    invariance_slack : float
        ``min_n (h_{F_1}(n) - h_{F_1}(A_1K' n) - |n . g_1|)`` over the facet normals: ``> 0``
        means ``F_1`` (and so ``F``) is strictly RPI; checked at construction.
    contraction : float
        ``rho`` of the tail set's coordinates.
    disk_sides : int
        Sides of the polygon replacing the disk (unused for the box).
    """

    W: InputSet
    poles: tuple[float, float]
    k: NDArray[np.float64]
    K: NDArray[np.float64]
    A_K: NDArray[np.float64]
    G: NDArray[np.float64]
    A1K: NDArray[np.float64]
    terms: int
    disturbance_generators: NDArray[np.float64]
    scalar_generators: NDArray[np.float64]
    tail_generators: NDArray[np.float64]
    normals: NDArray[np.float64]
    offsets: NDArray[np.float64]
    hausdorff_bound: float
    invariance_slack: float
    contraction: float
    disk_sides: int
    _w_radius: float = field(repr=False)

    # -- support functions --------------------------------------------------------------
    def scalar_support(self, u: ArrayLike) -> NDArray[np.float64]:
        """``h_{F_1}(u) = sum_i |u . gamma_i|`` for rows ``u`` of shape ``(..., 2)``."""
        uv = np.asarray(u, dtype=float)
        res: NDArray[np.float64] = np.abs(uv @ self.scalar_generators.T).sum(axis=-1)
        return res

    def _split(self, c: ArrayLike) -> NDArray[np.float64]:
        cv = np.asarray(c, dtype=float)
        if cv.shape[-1:] != (4,):
            raise ValidationError(f"directions must have shape (..., 4), got shape {cv.shape}")
        g = self.disturbance_generators
        # u_j = (c_q . g_j, c_v . g_j), shape (..., m, 2)
        res: NDArray[np.float64] = np.stack([cv[..., 0:2] @ g.T, cv[..., 2:4] @ g.T], axis=-1)
        return res

    def support(self, c: ArrayLike) -> NDArray[np.float64]:
        """Support function ``h_F(c) = max_{s in F} c . s`` for rows ``c`` of shape ``(..., 4)``.

        Exact: ``sum_j h_{F_1}((c_q . g_j, c_v . g_j))``.
        """
        u = self._split(c)
        res: NDArray[np.float64] = self.scalar_support(u).sum(axis=-1)
        return res

    def tail_support(self, c: ArrayLike) -> NDArray[np.float64]:
        """``h_T(c)`` of ``T = (+)_j T_1 (x) g_j``, ``T_1`` the tail and the margin.

        ``h_F - h_T <= h_mRPI <= h_F``, with ``h_mRPI`` the support function of the mRPI
        set of ``W~`` (``W`` for the box).
        """
        u = self._split(c)
        res: NDArray[np.float64] = np.abs(u @ self.tail_generators.T).sum(axis=(-1, -2))
        return res

    def image_radius(self, alpha: ArrayLike) -> float:
        """Radius (in ``W``'s norm) of ``{alpha_q s_q + alpha_v s_v : s in F}``.

        That set is ``h_{F_1}(alpha) W~``: radius ``h_{F_1}(alpha) u_e`` for the box (exact)
        and ``h_{F_1}(alpha) u_e / cos(pi / disk_sides)`` for the disk (the circumradius
        of the polygon). ``alpha = (0, 1)`` is the velocity extent, ``alpha = k`` the
        acceleration used by the feedback.
        """
        return float(self.scalar_support(np.asarray(alpha, dtype=float))) * self._w_radius

    # -- tightened sets -----------------------------------------------------------------
    def sector_bounds(self, A_sec: ArrayLike, eps: float = 0.0) -> NDArray[np.float64]:
        """``b`` with ``{z_q : A_sec z_q <= b} = {q : A_sec q <= 0} (-) proj_q(F)``, less ``eps``.

        ``b_j = -h_F((a_j, 0)) - eps ||a_j||_2``: the exact Pontryagin difference of the
        polyhedral sector and the position projection of ``F``, tightened by a margin.
        """
        A = np.asarray(A_sec, dtype=float)
        if A.ndim != 2 or A.shape[1] != 2:
            raise ValidationError(f"sector rows must have shape (r, 2), got shape {A.shape}")
        lifted = np.hstack([A, np.zeros_like(A)])
        res: NDArray[np.float64] = -(self.support(lifted) + eps * np.linalg.norm(A, axis=1))
        return res

    def velocity_room(self, pursuer_speed: float, eps: float = 0.0) -> float:
        """Radius ``u_p - r_v - eps`` of the tightened velocity set (``r_v``: velocity extent)."""
        return float(pursuer_speed) - self.image_radius((0.0, 1.0)) - eps

    def input_room(self, accel_limit: float, eps: float = 0.0) -> float:
        """Radius ``a_max - r_a - eps`` of the tightened input set (``r_a``: radius of ``K F``)."""
        return float(accel_limit) - self.feedback_accel - eps

    @property
    def feedback_accel(self) -> float:
        """Radius ``r_a`` of ``K F``: the most acceleration the feedback ``K s`` uses."""
        return self.image_radius(self.k)

    @property
    def velocity_extent(self) -> float:
        """Radius ``r_v`` of the velocity projection of ``F`` (``u_e`` up to the tail, box)."""
        return self.image_radius((0.0, 1.0))

    @property
    def position_extent(self) -> float:
        """Radius of the position projection of ``F`` in ``W``'s norm."""
        return self.image_radius((1.0, 0.0))

    # -- membership ---------------------------------------------------------------------
    @cached_property
    def lift_matrix(self) -> NDArray[np.float64]:
        """``M`` (4 x 2m) with ``s = M y`` for ``y = (y_1, ..., y_m)``, ``y_j = (y_jq, y_jv)``."""
        g = self.disturbance_generators
        m = g.shape[0]
        M = np.zeros((4, 2 * m))
        for j in range(m):
            M[0:2, 2 * j] = g[j]
            M[2:4, 2 * j + 1] = g[j]
        return _readonly(M)

    def certificate_violation(self, s: ArrayLike, y: ArrayLike) -> float:
        """How far ``y`` is from proving ``s in F``: 0 (or below) when it proves it.

        ``y`` (shape ``(m, 2)``) proves membership if ``s = sum_j y_j (x) g_j`` and every
        ``y_j`` is in ``F_1``. Returns the largest of the relative facet violation
        ``max (|n . y_j| - h) / h`` and the reconstruction error ``||M y - s||_inf``
        relative to ``u_e``.
        """
        sv = np.asarray(s, dtype=float)
        yv = np.asarray(y, dtype=float)
        m = self.disturbance_generators.shape[0]
        if sv.shape != (4,) or yv.shape != (m, 2):
            raise ValidationError(f"need s of shape (4,) and y of shape ({m}, 2)")
        rec = float(np.abs(self.lift_matrix @ yv.reshape(-1) - sv).max()) / self._w_radius
        facet = float(((np.abs(yv @ self.normals.T) - self.offsets) / self.offsets).max())
        return max(rec, facet)

    def contains(self, s: ArrayLike, rtol: float = 1e-9) -> NDArray[np.bool_]:
        """Whether each row of ``s`` (shape ``(..., 4)``) lies in ``F``, up to ``rtol``.

        Box: exact, from the facets of ``F_1`` on each axis (``F`` is the product of the
        two axes' copies of ``u_e F_1``). Disk: a linear program (HiGHS through SciPy)
        looks for ``y`` with ``s = M y`` and the least relative facet violation ``t``;
        ``s`` is in ``F`` iff ``t <= rtol`` (HiGHS's own tolerance, ~1e-9, applies).
        """
        sv = np.asarray(s, dtype=float)
        if sv.shape[-1:] != (4,):
            raise ValidationError(f"errors must have shape (..., 4), got shape {sv.shape}")
        h = self.offsets
        if self.W.norm == "inf":
            r = self._w_radius
            ok = np.ones(sv.shape[:-1], dtype=bool)
            for axis in (0, 1):
                y = np.stack([sv[..., axis], sv[..., 2 + axis]], axis=-1) / r
                ok &= np.all(np.abs(y @ self.normals.T) <= h * (1.0 + rtol), axis=-1)
            return ok
        flat = sv.reshape(-1, 4)
        out = np.array([self._lp_violation(row) <= rtol for row in flat], dtype=bool)
        return out.reshape(sv.shape[:-1])

    def disturbance_coordinates(self, w: ArrayLike) -> NDArray[np.float64] | None:
        """``xi`` (shape ``(m,)``, ``|xi_j| <= 1``) with ``w = sum_j xi_j g_j``, or None.

        The least-norm coordinates of ``w`` in the zonogon ``W~`` (a persistent DAQP
        workspace with ``m`` variables; for the box ``xi = w / u_e``). None when the solver
        finds none (``w`` outside ``W~``).
        """
        wv = np.asarray(w, dtype=float)
        if wv.shape != (2,) or not np.all(np.isfinite(wv)):
            raise ValidationError(f"need w of shape (2,) and finite, got {wv!r:.80}")
        backend, bup, blo = self._xi_workspace
        bup[-2:] = wv
        blo[-2:] = wv
        res = backend.solve(bup, blo)
        if not res.optimal or res.y is None:
            return None
        out: NDArray[np.float64] = np.asarray(res.y, dtype=float)
        return out

    @cached_property
    def _xi_workspace(self) -> tuple[Any, NDArray[np.float64], NDArray[np.float64]]:
        from encircle.tube.solvers import make_backend

        g = self.disturbance_generators
        m = g.shape[0]
        backend = make_backend("daqp", 1e-12)
        backend.setup(np.eye(m), np.zeros(m), np.ascontiguousarray(g.T), m)
        bup = np.concatenate([np.ones(m), np.zeros(2)])
        blo = np.concatenate([-np.ones(m), np.zeros(2)])
        return backend, bup, blo

    def propagate_certificate(self, y: ArrayLike, w: ArrayLike) -> NDArray[np.float64] | None:
        """The certificate of ``A_K s + G w`` from one ``y`` of ``s``: the RPI step itself.

        With ``s = sum_j y_j (x) g_j`` and ``w = sum_j xi_j g_j``
        (:meth:`disturbance_coordinates`), ``A_K s + G w = sum_j (A_1K y_j + xi_j g_1) (x)
        g_j`` (``A_K = A_1K (x) I``, ``G = g_1 (x) I``), so ``y_j' = A_1K y_j + xi_j g_1``
        is a candidate certificate; whether every ``y_j'`` is in ``F_1`` is exactly the
        invariance of ``F_1`` along this error, checked by
        :meth:`certificate_violation`. None when ``w`` has no coordinates in ``W~``.
        """
        yv = np.asarray(y, dtype=float)
        m = self.disturbance_generators.shape[0]
        if yv.shape != (m, 2):
            raise ValidationError(f"need y of shape ({m}, 2), got {yv.shape}")
        xi = self.disturbance_coordinates(w)
        if xi is None:
            return None
        out: NDArray[np.float64] = yv @ self.A1K.T + xi[:, None] * _G1[None, :]
        return out

    def _lp_violation(self, s: NDArray[np.float64]) -> float:
        from scipy.optimize import linprog

        m = self.disturbance_generators.shape[0]
        N = self.normals.shape[0]
        n_y = 2 * m
        # variables (y, t): minimise t s.t. +-n.y_j - h t <= h, M y = s
        rows = []
        for j in range(m):
            blk = np.zeros((N, n_y))
            blk[:, 2 * j : 2 * j + 2] = self.normals
            rows.append(blk)
        Ny = np.vstack(rows)
        hh = np.tile(self.offsets, m)
        A_ub = np.vstack([np.hstack([Ny, -hh[:, None]]), np.hstack([-Ny, -hh[:, None]])])
        b_ub = np.concatenate([hh, hh])
        A_eq = np.hstack([self.lift_matrix, np.zeros((4, 1))])
        cost = np.zeros(n_y + 1)
        cost[-1] = 1.0
        res = linprog(
            cost,
            A_ub=A_ub,
            b_ub=b_ub,
            A_eq=A_eq,
            b_eq=s,
            bounds=[(None, None)] * n_y + [(-1.0, None)],
            method="highs",
        )
        if res.status != 0:
            raise SolverError(f"membership LP failed: {res.message}")
        return float(res.x[-1])


def _scalar_generators(
    W: InputSet, poles: tuple[float, float], terms: int | None, tol: float, disk_sides: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float, int]:
    """``(generators of F_1, generators of tail and margin, hausdorff bound, rho, s)``.

    ``F_1 = F_1s (+) A_1K^s Omega_1 (+) mu Omega_1``: the last term is the strictness
    margin (see :func:`_build`). Half of ``tol`` goes to each of the two last terms.
    """
    A1K = closed_loop(place_poles(poles))
    V, r, rho = _tail_set(A1K, poles)
    sum_g = float(np.linalg.norm(disturbance_generators(W, disk_sides), axis=1).sum())
    half = 0.5 * tol * float(W.radius)
    omega = r * V  # columns: generators of Omega_1
    omega_radius = float(np.linalg.norm(omega, axis=0).sum())
    mu = half / (omega_radius * sum_g)
    # plain floats: ~50x faster than 2x2 numpy products in this loop
    (a11, a12), (a21, a22) = A1K.tolist()
    (p11, p12), (p21, p22) = omega.tolist()
    g0, g1 = float(_G1[0]), float(_G1[1])
    rows: list[tuple[float, float]] = []
    s = 0
    while True:
        tail_bound = (math.hypot(p11, p21) + math.hypot(p12, p22)) * sum_g
        if (terms is None and tail_bound <= half) or (terms is not None and s == terms):
            break
        if s >= MAX_TERMS:
            raise ValidationError(
                f"the error set needs more than {MAX_TERMS} terms for rpi tol={tol!r} with "
                f"poles {poles}: use faster poles or a larger tolerance"
            )
        rows.append((g0, g1))
        g0, g1 = a11 * g0 + a12 * g1, a21 * g0 + a22 * g1
        p11, p21 = a11 * p11 + a12 * p21, a21 * p11 + a22 * p21
        p12, p22 = a11 * p12 + a12 * p22, a21 * p12 + a22 * p22
        s += 1
    P = np.array([[p11, p12], [p21, p22]])
    extra = np.vstack([P.T, mu * omega.T])
    gens = np.vstack([np.array(rows).reshape(-1, 2), extra])
    return gens, extra, tail_bound + half, rho, s


def _build(
    W: InputSet, poles: tuple[float, float], terms: int | None, tol: float, disk_sides: int
) -> ErrorSet:
    """Build :class:`ErrorSet` (see the module docstring for the construction).

    Strictness margin: ``F_1 = F_1s (+) A_1K^s Omega_1 (+) mu Omega_1`` with ``mu`` such
    that the margin term adds at most ``tol * u_e / 2`` to the Hausdorff distance. It is RPI
    with a slack *in every direction*: ``A_1K F_1 (+) g_1 [-1, 1] = F_1s (+) A_1K^s (g_1
    [-1, 1] (+) A_1K Omega_1) (+) mu A_1K Omega_1``, inside ``F_1s (+) (1 + rho)/2
    A_1K^s Omega_1 (+) rho mu Omega_1``, which leaves ``(1 - rho) mu h_{Omega_1}(n)`` on
    every facet normal ``n``. (The tail alone leaves a slack multiplied by ``A_1K^s``,
    which is thin in some direction: ~1e-9 instead of ~1e-6 with the defaults.)
    """
    k = place_poles(poles)
    A1K = closed_loop(k)
    scal, extra, bound, rho, s = _scalar_generators(W, poles, terms, tol, disk_sides)
    gens_w = disturbance_generators(W, disk_sides)
    u_e = float(W.radius)
    normals = _normals(scal)
    offsets = np.abs(normals @ scal.T).sum(axis=1)
    # strict invariance of F_1 on its facets (sufficient for a polygon)
    lhs = np.abs((normals @ A1K) @ scal.T).sum(axis=1) + np.abs(normals @ _G1)
    slack = float((offsets - lhs).min())
    if not slack > 0.0:
        raise SolverError(f"error set is not strictly invariant (slack {slack!r})")
    w_radius = u_e if W.norm == "inf" else u_e / math.cos(math.pi / disk_sides)
    A_K = _kron_eye(A1K)
    G = _kron_eye(_G1[:, None])
    K = _kron_eye(k[None, :])
    for a in (k, K, A_K, G, A1K, gens_w, scal, extra, normals, offsets):
        _readonly(a)
    return ErrorSet(
        W=W,
        poles=poles,
        k=k,
        K=K,
        A_K=A_K,
        G=G,
        A1K=A1K,
        terms=s,
        disturbance_generators=gens_w,
        scalar_generators=scal,
        tail_generators=extra,
        normals=normals,
        offsets=offsets,
        hausdorff_bound=bound,
        invariance_slack=slack,
        contraction=rho,
        disk_sides=int(disk_sides),
        _w_radius=w_radius,
    )


@lru_cache(maxsize=128)
def _cached(
    radius: float, norm: str, poles: tuple[float, float], terms: int | None, tol: float, sides: int
) -> ErrorSet:
    return _build(InputSet(radius, norm), poles, terms, tol, sides)  # type: ignore[arg-type]


def error_set(
    W: InputSet,
    poles: ArrayLike,
    *,
    terms: int | None = None,
    tol: float = RPI_TOL,
    disk_sides: int = 16,
) -> ErrorSet:
    """The RPI error set ``F`` for the evader's set ``W`` and the ancillary poles.

    Parameters
    ----------
    W : InputSet
        The evader's input set (radius ``u_e > 0``).
    poles : array_like, shape (2,)
        Real poles in ``(0, 1)`` of the per-axis closed loop (:func:`place_poles`).
    terms : int, optional
        Use exactly this many terms ``s`` (tests); default: the least ``s`` with
        :attr:`ErrorSet.hausdorff_bound` ``<= tol * u_e``.
    tol : float, optional
        Certified Hausdorff distance to the mRPI set, relative to ``u_e``.
    disk_sides : int, optional
        Sides of the polygon circumscribed about a disk ``W`` (even, >= 4).

    Returns
    -------
    ErrorSet
        Cached: equal arguments give the same (read-only) object.

    Raises
    ------
    ValidationError
        For non-real poles or poles outside ``(0, 1)``, ``u_e <= 0``, a bad tolerance or
        ``disk_sides``, or when more than :data:`MAX_TERMS` terms would be needed.
    """
    if not isinstance(W, InputSet):
        raise ValidationError(f"W must be an InputSet, got {W!r:.80}")
    if not W.radius > 0:
        raise ValidationError(f"evader_speed must be > 0 for a tube, got {W.radius!r}")
    p = _as_poles(poles)
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not 0 < tol < 1:
        raise ValidationError(f"rpi tol must be in (0, 1), got {tol!r}")
    if terms is not None and (
        isinstance(terms, bool) or not isinstance(terms, (int, np.integer)) or terms < 0
    ):
        raise ValidationError(f"terms must be an integer >= 0, got {terms!r}")
    sides = int(disk_sides) if W.norm == "2" else 16
    disturbance_generators(W, disk_sides)  # validates disk_sides
    return _cached(
        float(W.radius), W.norm, p, None if terms is None else int(terms), float(tol), sides
    )


def choose_poles(
    W: InputSet,
    accel_limit: float,
    *,
    share: float = FEEDBACK_SHARE,
    tol: float = RPI_TOL,
    disk_sides: int = 16,
) -> tuple[float, float]:
    """The fastest double pole ``(l, l)`` whose feedback uses at most ``share * a_max``.

    Bisection over ``l`` in :data:`POLE_RANGE` on the feedback's acceleration
    ``ErrorSet.feedback_accel``, which falls as ``l`` grows. The returned pole is on the
    admissible side of the bracket. Cached.

    Raises
    ------
    ValidationError
        If even the slowest pole of the range needs more than ``share * a_max`` (the
        message gives the least ``accel_limit`` that works), or for a bad ``share``.
    """
    if isinstance(share, bool) or not isinstance(share, (int, float)) or not 0 < share < 1:
        raise ValidationError(f"feedback_share must be in (0, 1), got {share!r}")
    a = float(accel_limit)
    if not (math.isfinite(a) and a > 0):
        raise ValidationError(f"accel_limit must be > 0, got {accel_limit!r}")
    if not isinstance(W, InputSet) or not W.radius > 0:
        raise ValidationError(f"W must be an InputSet with evader_speed > 0, got {W!r:.80}")
    disturbance_generators(W, disk_sides)  # validates disk_sides
    sides = int(disk_sides) if W.norm == "2" else 16
    return _choose(float(W.radius), W.norm, a, float(share), float(tol), sides)


@lru_cache(maxsize=256)
def _choose(
    radius: float, norm: str, accel_limit: float, share: float, tol: float, sides: int
) -> tuple[float, float]:
    W = InputSet(radius, norm)  # type: ignore[arg-type]
    w_radius = radius if norm == "inf" else radius / math.cos(math.pi / sides)
    budget = share * accel_limit
    lo, hi = POLE_RANGE

    def used(lam: float) -> float:
        # ErrorSet.feedback_accel without the facets: h_{F_1}(k) times W~'s radius
        scal = _scalar_generators(W, (lam, lam), None, tol, sides)[0]
        return float(np.abs(scal @ place_poles((lam, lam))).sum()) * w_radius

    if used(hi) > budget:
        need = used(hi) / share
        raise ValidationError(
            f"accel_limit must be >= {need:.6g} for evader_speed={radius!r} (the slowest "
            f"ancillary poles {hi} use {used(hi):.6g}, feedback share {share!r}); got "
            f"accel_limit={accel_limit!r}"
        )
    if used(lo) <= budget:
        return (lo, lo)
    for _ in range(_BISECT_STEPS):
        mid = 0.5 * (lo + hi)
        if used(mid) <= budget:
            hi = mid
        else:
            lo = mid
    return (hi, hi)
