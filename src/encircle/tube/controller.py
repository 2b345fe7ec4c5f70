"""The tube MPC controller holding one guardian in one sector (Section IV-B).

Relative dynamics, eq. (rt_system): ``x(t+1) = x(t) + u(t) + w(t)`` with ``x = p - e``,
``u in U`` the pursuer's input and ``w = -u_e in W`` the evader's (unknown) input. The
state set is the guardian's sector, a closed cone ``X = {x : A x <= 0}``
(:meth:`encircle.partition.AnglePartition.halfplanes`).

Tube decomposition (Sec. IV-B-1): nominal ``z(t+1) = z(t) + v(t)``, control law
``u = v + z - x`` (eq. rtmpc_ctrl_law), error ``s = x - z`` with ``s(t+1) = w(t)``, so the
invariant set is ``S = W``. Tightened sets (Sec. IV-B-2), computed analytically from
support functions: ``X_bar = X (-) S = {z : a_i . z <= -h_S(a_i)}`` and
``U_bar = U (-) S``.

How the implementation keeps the guarantee *exact in floating point*
--------------------------------------------------------------------
In exact arithmetic the shifted previous plan is feasible at the next step (recursive
feasibility). When the evader plays an extreme point of ``W`` every step that candidate
is feasible only with equality, and rounding can make the QP infeasible. So the QP is
built with an explicit margin ``eps`` (:data:`TUBE_MARGIN` times ``u_e``), chosen far above
rounding (~1e-14 at positions ~100) and the solver's primal tolerance (1e-10):

* ``x - z_0 in S (+) eps*B`` (the error set is *enlarged* by ``eps``),
* ``z_k in X (-) (W (+) eps*B)`` (the state set is tightened by ``h_W + eps``),
* ``v_k in U (-) (S (+) eps*B)`` (the input set is tightened likewise).

Then ``u = v_0 + z_0 - x`` lies in ``U``, ``x(t+1) = z_1 + w`` lies in ``X`` with room
``eps``, and at ``t+1`` the shifted plan satisfies the enlarged error constraint with room
``eps`` for any ``w in W``: the QP is strictly feasible by construction, not by catching
errors. This needs ``U (-) (S (+) eps*B)`` to be non-empty, i.e. a pursuer faster than the
evader by more than ``2*eps`` ("slack" mode).

When ``u_p <= u_e + 2*eps`` (including the paper's Remark case ``u_p = u_e``) there is no
room: ``v == 0`` ("hold" mode, as the Remark says) and the QP is over ``z_0`` alone, with
the exact error set ``x - z_0 in S``. Its recursively feasible candidate is *the previous
nominal itself* (``v == 0`` means the nominal does not move), stored bit for bit; when
rounding empties the feasible set the controller keeps that nominal. This is the design,
not an error path: ``u = z_0 - x`` is then within rounding of ``-w`` and is projected onto
``U`` (a change of a few ulps, absorbed by the ``eps`` tightening of ``X_bar``).

A QP that fails for any other reason (an error status, a non-finite answer, an exception
raised by the solver, an "optimal" answer off the QP's rows, an injected failure: answers
are checked, not trusted) falls back to the same candidates (shifted
plan, or held nominal) and is counted in :attr:`SectorTube.failures`. A plan is shifted
only if time has passed since it was computed: a failure at the very state the plan was
computed (or last used) for, such as the first step after :meth:`SectorTube.reset`, keeps
the plan as it is, which is valid there.

The first-step formulation (``formulation="first-step"``)
--------------------------------------------------------
The state ``x`` is *measured*: no error set is needed at ``k = 0``. The plan is
``y = (z_1, v_1, ..., v_{K-1})`` with ``z_{k+1} = z_k + v_k``; the input is
``u = z_1 - x`` and the constraints are ``u in U_in`` (the box, or the polygon inscribed in
the disk), ``z_k in X_bar = X (-) S`` for ``k = 1..K`` and ``v_k in U_bar = U_in (-) S``
(the same condensed QP as the paper's, :func:`encircle.tube.qp.build_condensed_qp`, with
``z_1`` in the role of ``z_0`` and ``U_in`` in the role of the error set).

*Sector kept.* ``x(t+1) = x + u + w = z_1 + w`` with ``z_1 in X (-) S`` and ``w in W
subset S``, so ``x(t+1) in X``.

*Recursive feasibility.* At ``t+1`` the shifted plan ``(z_2, v_2, ..., v_{K-1}, 0)`` is
feasible: its input is ``z_2 - x(t+1) = v_1 - w``, in ``U_in`` because ``v_1 in U_in (-)
S`` and ``w in S``; ``z_2 .. z_K`` are in ``X_bar`` as before, and the repeated terminal
``z_K`` (``v = 0``) stays there. In hold mode (no room, ``u_p = u_e``) the candidate is the
held ``z_1`` itself, with input ``z_1 - x(t+1) = -w``, a valid input since ``|w| <= u_e =
u_p``. With noise the same argument runs with ``S_true`` and ``S_meas`` of
:class:`~encircle.tube.sets.FirstStepSets`.

Compared with the paper's formulation, the first input is not tightened: a guardian
flanking an evader that runs along its ray can use all of ``U`` (in the disk norm it closes
in at ``sqrt(u_p^2 - u_e^2)`` instead of ``u_p - u_e``).

*The cost.* The condensed QP over ``y = (z_1, v_1, ..., v_{K-1})`` has the cost
``sum_{k=1}^{K-1} (z_k' Q z_k + v_k' R v_k) + z_K' P z_K``: eq. (TMPCOp)'s terms from
``k = 1`` on. Its ``k = 0`` terms are dropped: ``z_0' Q z_0`` is the measured state's,
a constant, but ``v_0' R v_0`` would weight the applied input ``u = z_1 - x``, and this
formulation leaves the applied input **unweighted** (only the later nominal inputs carry
``R``). With the paper's ``R = 0`` nothing differs; with ``R > 0`` the first input is
chosen as if ``R`` were 0 for it (weighting it would make the QP's linear term depend on
``x``, which the explicit laws, affine in ``x`` through the bounds only, do not allow).

Euclidean norm
--------------
For the disk the sets are replaced on the safe side by regular polygons with
``disk_sides`` sides: ``S`` by the circumscribed polygon of ``W`` (so ``W`` is inside it),
``U_bar`` by the polygon inscribed in the disk of radius ``u_p - R_S`` (``R_S`` the
circumradius of the enlarged ``S``), and in hold mode the error set by the polygon
inscribed in ``W`` (so ``u = z_0 - x`` is a valid input).

The QP and the fast path
------------------------
The QP, eq. (TMPCOp), is condensed to the variables ``y = (z_0, v_0, ..., v_{K-1})``
(``z_k = z_0 + sum_{l<k} v_l``); ``||z||_Q`` is read as ``z' Q z``. Everything constant
(Hessian, constraint matrix, tightened bounds) is built once per sector (and shared by
tubes of identical data); each step only the bounds of the error constraint change.

Each step first tries the **explicit law** of the previous active set, then the other
active sets met so far (:class:`encircle.tube.explicit.LawCache`): on a critical region the
optimum is affine in ``x``, and a law is used only where its optimality certificate
(primal feasibility of every constraint to the solver's tolerance, right-signed active
multipliers) holds at the current ``x``, so its answer *is* the QP's optimum. Otherwise
(a miss) the persistent QP backend workspace (:mod:`encircle.tube.solvers`, DAQP by
default) is updated in place and solved warm-started from its previous active set, and
the new active set's law is cached. Laws are used for states within
:data:`~encircle.tube.explicit.DOMAIN_STEPS` pursuer steps of the evader (beyond, the
rounding of the positions themselves exceeds the solver's tolerance, and DAQP answers).

Which laws a tube holds belongs to the tube instance and is cleared by
:meth:`SectorTube.reset`, so an episode's inputs depend only on the episode (same seed,
same bits); the coefficients of a law, a pure function of the QP and the active set, are
computed once per process and shared. A certified law and DAQP agree to ~1e-12 at the
paper's distances (tested to 1e-9), not bit for bit: inputs differ from a solver-only run
(``max_laws=0``) at that level.
"""

from __future__ import annotations

import contextlib
import math
import numbers
import struct
from functools import lru_cache
from typing import Literal, NamedTuple

import daqp
import numpy as np
from numpy.typing import ArrayLike, NDArray

import encircle.tube.solvers as _solvers
from encircle.errors import InfeasibleError, UsageError, ValidationError
from encircle.scenario import MIN_LENGTH, Limits, TubeSettings
from encircle.sets import InputSet, Norm
from encircle.tube.explicit import DOMAIN_STEPS, PRIMAL_TOL, LawCache
from encircle.tube.qp import ErrorSpec, ParametricQP, build_condensed_qp, build_qp
from encircle.tube.sets import (
    TUBE_MARGIN,
    FirstStepSets,
    first_step_sets,
    input_set_polygon,
    polygon_offset,
    tightened_halfplanes,
    tube_sets,
)
from encircle.tube.solvers import DEFAULT_SOLVER, SOLVERS, QPBackend, QPResult, make_backend
from encircle.tube.solvers.base import violates_rows

#: The second backend, where its library is installed (None: DAQP alone).
FALLBACK_SOLVER: str | None = getattr(_solvers, "FALLBACK_SOLVER", None)

__all__ = [
    "MAX_LAWS",
    "MAX_MARGIN",
    "ROW_LENGTH_TOL",
    "ROW_LENGTH_RANGE",
    "FORMULATIONS",
    "Formulation",
    "TubeStep",
    "SectorTube",
]

#: ``"paper"``: eq. (TMPCOp) as written, ``y = (z_0, v_0, ...)`` with ``x - z_0 in S``.
#: ``"first-step"``: the current state is known, so the first step is not tightened:
#: ``u = z_1 - x in U``, ``z_1, ..., z_K in X_bar``, ``v_1, ... in U_bar``.
Formulation = Literal["paper", "first-step"]
FORMULATIONS: tuple[str, ...] = ("paper", "first-step")

_ZERO2 = np.zeros(2)
_ZERO2.setflags(write=False)
#: ``np.eye(2)``, read-only: tubes take writable copies (the same bits as ``np.eye(2)``)
_EYE2 = np.eye(2)
_EYE2.setflags(write=False)

#: DAQP primal feasibility tolerance for the tube QP (DAQP's default, 1e-6, is above the
#: margin and would let the solution violate the tightened sets by more than it). The
#: explicit laws' certificate uses the same tolerance.
_PRIMAL_TOL = PRIMAL_TOL

#: Largest relative margin ``eps / u_e`` a tube accepts. The margin guards the tube's
#: constraints against rounding (default :data:`TUBE_MARGIN`, 1e-7); at 1 it already
#: tightens the sector and the input set by a whole evader step, and far larger values
#: overflow ``eps`` (the tube would then be infeasible everywhere).
MAX_MARGIN = 1.0

#: Tolerance on the Euclidean length of the sector's rows (the paper's formulation):
#: ``| ||a_i||_2 - 1 | <= 1e-2``. The rows are the unit normals of the sector's two rays
#: (:meth:`encircle.partition.AnglePartition.halfplanes`, exact to rounding); the solver's
#: primal tolerance (1e-10) is absolute in the units of ``a_i . x`` while the margin scales
#: with ``||a_i||``, so rows far from unit length would change the guarantee's room (a zero
#: row is no constraint at all). 1e-2 accepts normals rounded to two decimals.
ROW_LENGTH_TOL = 1e-2

#: Range of the Euclidean row lengths of the general half-planes ``A x <= offsets`` of the
#: first-step formulation: the tightening scales exactly with each row's dual norm, so rows
#: need not be unit, but the margin ``eps ||a_i||`` (``eps = 1e-7 u_e``) must stay above the
#: solver's absolute tolerance (1e-10): ``||a_i|| >= 1e-2`` keeps it 10 times above;
#: ``<= 1e2`` keeps the rows' scale within that of the paper's unit rows.
ROW_LENGTH_RANGE = (1e-2, 1e2)

#: Default capacity of a tube's explicit-law cache. An episode of the paper scenario meets
#: 2-10 active sets per guardian; 64 bounds the memory (64 * m * 3 floats) and the cost of
#: the all-laws check on a miss of the previous law.
MAX_LAWS = 64


class TubeStep(NamedTuple):
    """One evaluation of the tube controller.

    Attributes
    ----------
    u : ndarray, shape (2,)
        The input ``mu_0(x) = v_0 - x + z_0`` (eq. rtmpc_ctrl_law), inside ``U``.
    z0, v0 : ndarray, shape (2,)
        First nominal state and input of the plan actually used.
    source : {"qp", "shifted", "held"}
        ``"qp"`` for a fresh optimum (from the solver or a certified explicit law),
        ``"shifted"``/``"held"`` for the recursively feasible candidate (see the module
        docstring): the previous plan shifted by one step, or kept as it is (hold mode,
        or a failure at the very state the plan was computed for, e.g. the first step
        after :meth:`SectorTube.reset`).
    failed : bool
        Whether the solver failed (as opposed to a designed hold).
    """

    u: NDArray[np.float64]
    z0: NDArray[np.float64]
    v0: NDArray[np.float64]
    source: str
    failed: bool


def _isotropic(M: object) -> bool:
    """Whether a 2x2 weight is a multiple of the identity."""
    m = np.asarray(M, dtype=float)
    return bool(m[0, 1] == 0.0 and m[1, 0] == 0.0 and m[0, 0] == m[1, 1])


def _readonly(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a.setflags(write=False)
    return a


@lru_cache(maxsize=512)
def _tightened_rows(
    A_bytes: bytes, off_bytes: bytes, radii: bytes, norm: Norm
) -> NDArray[np.float64]:
    """``offsets - h_{S (+) eps B}(A)`` of a first-step tube (read-only), by exact inputs.

    ``radii`` packs ``(r_true, eps)`` as two doubles (bytes, so ``-0.0`` and ``0.0`` are
    different keys). A pure function of its arguments: the constructor and
    :meth:`SectorTube.retargeted` of every tube with the same rows share one array.
    """
    r_true, eps = struct.unpack("<2d", radii)
    if norm == "inf":
        # tightened_halfplanes on floats: b_i = off_i + -(r |a_i|_1 + eps |a_i|_1) with
        # |a|_1 = |a0| + |a1|, the same IEEE operations in the same order as numpy's
        # elementwise ufuncs (each correctly rounded, no fused multiply-add), so the same bits
        A = np.frombuffer(A_bytes, dtype=float).tolist()
        off = np.frombuffer(off_bytes, dtype=float).tolist()
        out = []
        for i, o in enumerate(off):
            d = abs(A[2 * i]) + abs(A[2 * i + 1])
            out.append(o + -(r_true * d + eps * d))
        return _readonly(np.array(out, dtype=float))
    A2 = np.frombuffer(A_bytes, dtype=float).reshape(-1, 2)
    off2 = np.frombuffer(off_bytes, dtype=float)
    return _readonly(off2 + tightened_halfplanes(A2, _input_set(r_true, norm), eps))


@lru_cache(maxsize=64)
def _input_set_of(r_bytes: bytes, norm: Norm) -> InputSet:
    """``InputSet(r, norm)`` by the exact bytes of ``r`` (immutable, so shared)."""
    (r,) = struct.unpack("<d", r_bytes)
    return InputSet(r, norm)


def _input_set(r: float, norm: Norm) -> InputSet:
    """:func:`_input_set_of` of a float radius."""
    return _input_set_of(struct.pack("<d", r), norm)


def _b_bar(
    A: NDArray[np.float64], offsets: NDArray[np.float64], r_true: float, eps: float, norm: Norm
) -> NDArray[np.float64]:
    """:func:`_tightened_rows` of these arrays (float64, any layout)."""
    return _tightened_rows(
        np.ascontiguousarray(A, dtype=float).tobytes(),
        np.ascontiguousarray(offsets, dtype=float).tobytes(),
        struct.pack("<2d", r_true, eps),
        norm,
    )


@lru_cache(maxsize=512)
def _guided_rows(
    A_bytes: bytes, b_bytes: bytes, r_bytes: bytes, sides: int, disk: bool
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``(A, lower, upper)`` of the guided QP's rows (read-only; see ``_set_guided_rows``).

    ``r_bytes`` packs the pursuer's speed as a double. A pure function of its arguments.
    """
    (r,) = struct.unpack("<d", r_bytes)
    A = np.frombuffer(A_bytes, dtype=float).reshape(-1, 2)
    if disk:
        b_x = np.frombuffer(b_bytes, dtype=float)
        C_in, d_in = input_set_polygon(r, sides)
        g_A = np.ascontiguousarray(np.vstack([A, C_in]))
        g_lo = np.full(2 + g_A.shape[0], -1e30)
        g_up = np.concatenate([[1e30, 1e30], b_x, d_in])
    else:
        # the same values as np.concatenate([[-r, -r], np.full(k, -1e30)]) and
        # np.concatenate([[r, r], b_x]): floats copied, -r an exact negation
        g_A = A.copy()
        g_lo = np.array([-r, -r] + [-1e30] * A.shape[0])
        g_up = np.array([r, r, *np.frombuffer(b_bytes, dtype=float).tolist()])
    return _readonly(g_A), _readonly(g_lo), _readonly(g_up)


@lru_cache(maxsize=64)
def _first_step_sets_of(key: bytes, norm: Norm, sides: int) -> FirstStepSets:
    """:func:`~encircle.tube.sets.first_step_sets` by the exact bytes of its float arguments.

    ``key`` packs ``(u_p, u_e, margin, nu_p, nu_u)`` as five doubles. A pure function of
    them (it reads only the radii and the norm of ``U`` and ``W``), and its result is
    frozen: every tube of a sweep with the same limits shares one.
    """
    u_p, u_e, margin, nu_p, nu_u = struct.unpack("<5d", key)
    return first_step_sets(_input_set(u_p, norm), _input_set(u_e, norm), sides, margin, nu_p, nu_u)


def _first_step_sets(
    U: InputSet, W: InputSet, sides: int, margin: float, nu_p: float, nu_u: float
) -> FirstStepSets:
    """``first_step_sets(U, W, sides, margin, nu_p, nu_u)``, memoised for float arguments.

    Only when every argument is a Python float (the radii of an :class:`InputSet` and the
    noise bounds always are; ``margin`` is whatever the caller passed): another type, such
    as a numpy float32, could compute in another precision, so it is not keyed by its
    value as a double.
    """
    vals = (U.radius, W.radius, margin, nu_p, nu_u)
    if U.norm == W.norm and all(type(v) is float for v in vals):
        return _first_step_sets_of(struct.pack("<5d", *vals), U.norm, sides)
    return first_step_sets(U, W, sides, margin, nu_p, nu_u)


@lru_cache(maxsize=64)
def _polygon_spec_of(offset_set: bool, r_bytes: bytes, sides: int) -> ErrorSpec:
    """The error spec ``("poly", C bytes, d bytes)`` of a polygon, by its exact radius.

    :func:`polygon_offset` (``offset_set``) or :func:`input_set_polygon` of the radius
    packed in ``r_bytes``: a pure function of its arguments.
    """
    (r,) = struct.unpack("<d", r_bytes)
    C, d = polygon_offset(r, sides) if offset_set else input_set_polygon(r, sides)
    return ("poly", C.tobytes(), d.tobytes())


def _polygon_spec(offset_set: bool, r: float, sides: int) -> ErrorSpec:
    """:func:`_polygon_spec_of` of a radius (memoised for a Python float only, as above)."""
    if type(r) is not float:
        C, d = polygon_offset(r, sides) if offset_set else input_set_polygon(r, sides)
        return ("poly", C.tobytes(), d.tobytes())
    return _polygon_spec_of(offset_set, struct.pack("<d", r), sides)


#: The tube weights' largest entry is kept within ``[2^-WEIGHT_BAND, 2^WEIGHT_BAND]``
#: (:func:`_weights_bytes`): only the weights' ratios matter, but a QP whose Hessian is of
#: order ``1e14`` or ``1e-20`` meets the solver's absolute tolerances as a different problem
#: (a feasible start was reported infeasible at ``Q = 1e14 I``).
WEIGHT_BAND = 20


def _weights_bytes(settings: TubeSettings) -> bytes:
    """``np.stack([Q, R, P]).tobytes()`` of the tube weights (float64, C order).

    ``tobytes`` is C order for any layout, so the three 2x2 blocks joined are the stacked
    array's bytes; other shapes go through ``np.stack`` itself (and its errors). Weights
    whose largest entry ``m`` lies outside ``[2^-WEIGHT_BAND, 2^WEIGHT_BAND]`` are all
    multiplied by the power of two that brings ``m`` into ``[1, 2)``: exact in floating
    point, and the same minimiser (the cost scaled by a positive constant); weights inside
    the band (the paper's ``Q = I, R = 0, P = 3I`` among them) are used as they are.
    """
    ms = [np.asarray(m, dtype=float) for m in (settings.Q, settings.R, settings.P)]
    top = max(abs(v) for m in ms for v in m.ravel().tolist())
    if top > 0.0 and not (2.0**-WEIGHT_BAND <= top <= 2.0**WEIGHT_BAND):
        shift = 1 - math.frexp(top)[1]  # top * 2**shift in [1, 2)
        ms = [np.ldexp(m, shift) for m in ms]
    if all(m.shape == (2, 2) for m in ms):
        return b"".join([m.tobytes() for m in ms])
    return np.stack(ms).tobytes()


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _as_state(x: ArrayLike, field: str) -> NDArray[np.float64]:
    """``x`` as a finite float array of shape ``(2,)``, or a ValidationError naming it."""
    try:
        xv = np.asarray(x, dtype=float)
    except (TypeError, ValueError, OverflowError):
        xv = np.full((0,), np.nan)
    if xv.shape != (2,) or not (math.isfinite(xv.item(0)) and math.isfinite(xv.item(1))):
        raise ValidationError(f"state {field} must be 2 finite numbers, got {_short(x)}")
    return xv


def _check_margin(margin: object) -> None:
    """ValidationError unless ``margin`` is a real number in ``[0, MAX_MARGIN]`` (not a bool)."""
    if isinstance(margin, (bool, np.bool_)) or not isinstance(margin, numbers.Real):
        raise ValidationError(
            f"margin must be a real number in [0, {MAX_MARGIN:g}], got {_short(margin)}"
        )
    m = float(margin)
    if not (math.isfinite(m) and 0.0 <= m <= MAX_MARGIN):
        raise ValidationError(
            f"margin must be finite and in [0, {MAX_MARGIN:g}] (relative to evader_speed), "
            f"got {_short(margin)}"
        )


def _line_crossings(rows: list[tuple[float, float, float]]) -> list[tuple[float, float]]:
    """The crossing points of every two lines ``a0 z0 + a1 z1 = b`` of ``rows``.

    Pairs ``i < j`` in order, skipped when (nearly) parallel (``|det| <= 1e-12``): the
    vertex candidates of the exact disk projections (:meth:`SectorTube._hold_disk` and the
    guided step's), by Cramer's rule on floats.
    """
    out: list[tuple[float, float]] = []
    for i in range(len(rows)):
        a0, a1, bi = rows[i]
        for j in range(i + 1, len(rows)):
            c0, c1, bj = rows[j]
            det = a0 * c1 - a1 * c0
            if abs(det) > 1e-12:
                out.append(((bi * c1 - bj * a1) / det, (a0 * bj - c0 * bi) / det))
    return out


def _ask(
    backend: QPBackend,
    bup: NDArray[np.float64],
    blo: NDArray[np.float64],
    A: NDArray[np.float64],
) -> QPResult:
    """``backend.solve``, its answer checked, not trusted: anything else is a failed solve.

    A backend may raise, answer something that is not a :class:`QPResult`, or call an
    answer of another length, with a NaN, or off the QP's rows ``blo <= [y[:ns]; A y]
    <= bup`` "optimal" (:func:`~encircle.tube.solvers.base.violates_rows`, at the tube's
    primal tolerance): each is a failed solve here (exit flag -100, or -103 off the rows),
    so it goes to the second backend or the held plan and is counted, never a move or a
    traceback. This is the one check of the DAQP backend's answers (the HiGHS backend
    also checks its own, as a standalone solver).
    """
    try:
        res = backend.solve(bup, blo)
        if not isinstance(res, QPResult):
            raise TypeError(f"a backend answers a QPResult, got {type(res).__name__}")
        if res.optimal:
            y = np.asarray(res.y, dtype=float)
            if y.shape != (A.shape[1],) or not bool(np.isfinite(y).all()):
                raise ValueError("an optimum of another length or not finite")
            if violates_rows(y, A, bup, blo, _PRIMAL_TOL):
                backend.invalidate()
                return QPResult("failed", None, None, -103, res.backend)
            if y is not res.y:
                res = QPResult(res.status, y, res.lam, res.exitflag, res.backend)
    except Exception:  # a solver error of any kind is a failed solve
        with contextlib.suppress(Exception):
            backend.invalidate()
        return QPResult("failed", None, None, -100, getattr(backend, "name", "backend"))
    return res


class SectorTube:
    """Tube MPC for one guardian in one sector: eq. (TMPCOp) plus eq. (rtmpc_ctrl_law).

    Parameters
    ----------
    A : array_like, shape (2, 2)
        The sector as the cone ``{x : A x <= 0}``: finite, rows of unit Euclidean length
        within :data:`ROW_LENGTH_TOL` (the outward normals of its two rays, as
        :meth:`encircle.partition.AnglePartition.halfplanes` gives them). With
        ``formulation="first-step"``: shape ``(k, 2)``, ``k >= 1``, the half-planes
        ``A x <= offsets``, rows of Euclidean length in :data:`ROW_LENGTH_RANGE`.
    limits : Limits
        The input sets ``U`` (pursuer) and ``W`` (evader); both in the same norm.
    settings : TubeSettings
        Horizon and weights of eq. (TMPCOp).
    margin : float, optional
        Relative margin ``eps / u_e`` (default :data:`TUBE_MARGIN`): a real number in
        ``[0, MAX_MARGIN]``. Negative values would loosen the tube's tightening (and lose the
        guarantee), so they are refused.
    max_laws : int, optional
        Capacity of the explicit-law cache (default :data:`MAX_LAWS`); 0 solves every
        step with the QP backend (the warm-started solver path alone).
    solver : str, optional
        Registered QP backend (:data:`encircle.tube.solvers.SOLVERS`), default ``"daqp"``.
    formulation : {"paper", "first-step"}, optional
        ``"paper"`` (default): eq. (TMPCOp) as written, ``y = (z_0, v_0, ...)`` with
        ``x - z_0 in S``. ``"first-step"``: the state is measured, so the first input is
        not tightened (``u = z_1 - x in U``; module docstring, "The first-step
        formulation").
    offsets : array_like, shape (k,), optional
        With ``formulation="first-step"`` only: the right-hand sides of ``A x <=
        offsets``, finite numbers ``<= 0`` (default zeros: the cone through the evader).
    position_noise, input_noise : float, optional
        With ``formulation="first-step"`` only: bounds (in the scenario's norm, ``>= 0``,
        default 0) of the sensing error of the guardian's relative position and of the
        actuation error added to its input, which the tube's sets absorb
        (:class:`~encircle.tube.sets.FirstStepSets`). They need ``pursuer_speed >=
        evader_speed + input_noise + 4 * position_noise``.

    Raises
    ------
    ValidationError
        If ``u_p < u_e`` (then ``U (-) W`` is empty, the Remark of Sec. IV-B); if ``A``,
        ``margin`` or another argument is malformed, or ``limits`` / ``settings`` is not a
        :class:`~encircle.scenario.Limits` / :class:`~encircle.scenario.TubeSettings`; if a
        positive speed bound is below :data:`~encircle.scenario.MIN_LENGTH` (``1e-6``, the
        floor a :class:`~encircle.scenario.Scenario` keeps).
    """

    def __init__(
        self,
        A: ArrayLike,
        limits: Limits,
        settings: TubeSettings,
        margin: float = TUBE_MARGIN,
        *,
        max_laws: int = MAX_LAWS,
        solver: str = DEFAULT_SOLVER,
        formulation: Formulation = "paper",
        offsets: ArrayLike | None = None,
        position_noise: float = 0.0,
        input_noise: float = 0.0,
    ) -> None:
        if formulation not in FORMULATIONS:
            raise ValidationError(f"formulation must be one of {FORMULATIONS}, got {formulation!r}")
        if not isinstance(limits, Limits):
            raise ValidationError(
                f"limits must be an encircle.scenario.Limits, got {type(limits).__name__} "
                f"{_short(limits)}"
            )
        if not isinstance(settings, TubeSettings):
            raise ValidationError(
                f"settings must be an encircle.scenario.TubeSettings, got "
                f"{type(settings).__name__} {_short(settings)}"
            )
        _check_margin(margin)
        for label, radius in (("pursuer", limits.pursuer.radius), ("evader", limits.evader.radius)):
            if 0.0 < radius < MIN_LENGTH:  # the Scenario's floor, for tubes built directly
                raise ValidationError(
                    f"limits.{label}.radius must be 0 or at least {MIN_LENGTH:g}, got "
                    f"{radius!r}: the tube's tolerances are absolute (1e-9 and below), so its "
                    f"inputs cannot be kept inside so small a set; choose a larger unit"
                )
        self.formulation: Formulation = formulation
        first = formulation == "first-step"
        try:
            self.A = np.array(A, dtype=float)
        except (TypeError, ValueError, OverflowError):
            self.A = np.full((0,), np.nan)
        rows_ok = self.A.ndim == 2 and self.A.shape[1:] == (2,) and self.A.shape[0] >= 1
        if not (rows_ok and (first or self.A.shape == (2, 2))) or not np.isfinite(self.A).all():
            want = "(k, 2)" if first else "2x2"
            raise ValidationError(
                f"sector halfplanes A must be a finite {want} array, got {_short(A)}"
            )
        lengths = np.hypot(self.A[:, 0], self.A[:, 1])
        if first:
            lo, hi = ROW_LENGTH_RANGE
            if not np.all((lengths >= lo) & (lengths <= hi)):
                raise ValidationError(
                    f"halfplanes A must have rows of Euclidean length in [{lo:g}, {hi:g}], "
                    f"got {_short(self.A.tolist())} with row lengths {_short(lengths.tolist())}"
                )
        elif not np.all(np.abs(lengths - 1.0) <= ROW_LENGTH_TOL):
            raise ValidationError(
                f"sector halfplanes A must have rows of unit length (within "
                f"{ROW_LENGTH_TOL:g}), got {_short(self.A.tolist())} with row lengths "
                f"{_short(lengths.tolist())}"
            )
        self.offsets = np.zeros(self.A.shape[0])
        if offsets is not None:
            if not first:
                raise ValidationError("offsets need formulation='first-step'")
            b = np.asarray(offsets, dtype=float)
            if b.shape != (self.A.shape[0],) or not np.all(np.isfinite(b)) or np.any(b > 0):
                raise ValidationError(
                    f"offsets must be {self.A.shape[0]} finite numbers <= 0, got {_short(offsets)}"
                )
            self.offsets = b
        nu_p = float(position_noise)
        nu_u = float(input_noise)
        if not (math.isfinite(nu_p) and math.isfinite(nu_u) and nu_p >= 0 and nu_u >= 0):
            raise ValidationError(
                f"position_noise and input_noise must be finite and >= 0, got "
                f"{position_noise!r}, {input_noise!r}"
            )
        if (nu_p or nu_u) and not first:
            raise ValidationError("noise bounds need formulation='first-step'")
        self.position_noise, self.input_noise = nu_p, nu_u
        U, W = limits.pursuer, limits.evader
        if U.norm != W.norm:
            raise ValidationError(f"norms differ: pursuer {U.norm!r}, evader {W.norm!r}")
        if U.radius < W.radius:
            raise ValidationError(
                f"tube MPC needs pursuer_speed >= evader_speed (Remark, Sec. IV-B); got "
                f"pursuer_speed={U.radius!r} < evader_speed={W.radius!r}"
            )
        if isinstance(max_laws, bool) or not isinstance(max_laws, int) or max_laws < 0:
            raise ValidationError(f"max_laws must be an int >= 0, got {max_laws!r}")
        self.U, self.W = U, W
        self.settings = settings
        self.K = K = settings.horizon
        self.sides = sides = settings.disk_sides
        disk = U.norm == "2"
        QRP_bytes = _weights_bytes(settings)
        self.failures = 0
        self.holds = 0
        self.rescued = 0
        self._inject_failures = 0
        self._u_radius = float(U.radius)
        if first:
            fs = _first_step_sets(U, W, sides, margin, nu_p, nu_u)
            if fs.r_meas > U.radius * (1.0 + 1e-12):
                raise ValidationError(
                    f"tube MPC with input_noise={nu_u!r} and position_noise={nu_p!r} needs "
                    f"pursuer_speed >= evader_speed + input_noise + 4*position_noise = "
                    f"{fs.r_meas!r}, got pursuer_speed={U.radius!r}"
                )
            self.sets_first_step = fs
            self.eps = eps = fs.eps
            self.mode = "slack" if (fs.mode == "slack" and K >= 2) else "hold"
            self._slack = slack = self.mode == "slack"
            # X_bar = X (-) (S_true (+) eps B): exact through the support function. The
            # memos' keys are computed once: tobytes() is C order for any layout, the bytes
            # np.ascontiguousarray(...).tobytes() of _b_bar and _set_guided_rows
            A_bytes = self.A.tobytes()
            b_x = _tightened_rows(
                A_bytes,
                np.ascontiguousarray(self.offsets, dtype=float).tobytes(),
                struct.pack("<2d", fs.r_true, eps),
                U.norm,
            )
            b_bytes = b_x.tobytes()
            err: ErrorSpec
            inp: ErrorSpec | None = None
            if disk:
                err = _polygon_spec(False, float(U.radius), sides)
                if slack:
                    inp = _polygon_spec(True, fs.room, sides)
            else:
                err = ("box", float(U.radius))
                if slack:
                    inp = ("box", fs.room)
            self._qp = qp = build_condensed_qp(
                A_bytes,
                b_bytes,
                K - 1,
                QRP_bytes,
                err,
                inp,
            )
            self._b_x: NDArray[np.float64] = b_x
        else:
            # the tightened sets' scalars: margin, error-set radius, room for v, mode
            self.sets = ts = tube_sets(U, W, sides, margin)
            self.eps = eps = ts.eps
            room = ts.room
            self.mode = ts.mode
            self._slack = slack = self.mode == "slack"
            self._qp = qp = build_qp(
                self.A.tobytes(),
                float(U.radius),
                float(W.radius),
                U.norm,
                K,
                QRP_bytes,
                sides,
                eps,
                room,
                slack,
            )
            self._b_x = tightened_halfplanes(self.A, W, eps)
        # the input is z_1 - x (first-step formulation, and the paper's hold mode: z_0 - x)
        self._z_only = first or not slack
        # first-step hold mode in the disk norm with isotropic weights: solved exactly on the
        # true disk U (no polygon), see _hold_disk
        self._exact_hold = bool(
            first and not slack and disk and _isotropic(settings.Q) and _isotropic(settings.P)
        )
        self.n_vars = n = qp.n_vars
        self._disk = disk
        # writable copies for DAQP (its setup takes writable buffers; it does not modify them)
        self._H, self._f, self._Amat = qp.H.copy(), qp.f.copy(), qp.G[n:].copy()
        self._n_simple = n
        # working bound vectors, updated in place at the x-dependent entries only
        self._bup = qp.bu0.copy()
        self._blo = qp.bl0.copy()
        self._err_r = float(U.radius) if first else W.radius + (eps if slack else 0.0)
        if disk:
            dep = np.flatnonzero(np.any(qp.Eu != 0.0, axis=1))
            self._dep = dep
            self._dep_b0 = qp.bu0[dep].copy()
            self._dep_E = qp.Eu[dep].copy()
        self._max_laws = max_laws
        self._laws: LawCache | None = None
        self.solver = solver
        self._backend = make_backend(solver, _PRIMAL_TOL)
        self._backend.setup(self._H, self._f, self._Amat, n)
        # the second, exact backend that answers whenever the first does not say "optimal"
        self._backup: QPBackend | None = None
        if FALLBACK_SOLVER is not None and solver != FALLBACK_SOLVER and FALLBACK_SOLVER in SOLVERS:
            self._backup = make_backend(FALLBACK_SOLVER, _PRIMAL_TOL)
            self._backup.setup(self._H, self._f, self._Amat, n)
        # the plan as the condensed QP variable y = (z_0, v_0, ..., v_{K-1}) (slack) or z_0;
        # after a law hit it is `_pending` (law, x0, x1) and only its head y[0:4] is known
        self._y: NDArray[np.float64] | None = None
        self._pending: tuple[int, float, float] | None = None
        self._head: list[float] = []
        # the state at which the current plan was computed or last used
        self._plan_x: tuple[float, float] | None = None
        #: Half-width of the box of states on which explicit laws are used (DAQP outside).
        self.law_domain = DOMAIN_STEPS * float(U.radius) if U.radius > 0 else DOMAIN_STEPS
        self.guided = 0
        #: Guided steps (:meth:`guided_xy`) in the disk norm project onto the true disk
        #: ``|u|_2 <= u_p`` instead of its inscribed polygon ``U_in`` (exact, by enumeration of
        #: the KKT points as in hold mode). Lemma 1 (``docs/capture.md``) holds for any ``u`` of
        #: ``U``: the sector step uses only ``x + u in X_bar``, and the next step's set contains
        #: ``-w``, which is in ``U`` because ``u_e <= u_p``. Off by default (the polygon is the
        #: QP's own set).
        self.exact_guided_disk = False
        self._guided_only = False
        if first and not self._exact_hold:
            self._g_H = _EYE2.copy()
            self._set_guided_rows(b_x, A_bytes, b_bytes)

    # -- QP data ----------------------------------------------------------------------
    @property
    def parametric_qp(self) -> ParametricQP:
        """The condensed QP with its bounds as affine functions of the state ``x``."""
        return self._qp

    @property
    def law_stats(self) -> dict[str, int]:
        """Explicit-law cache counters since :meth:`reset`: laws, hits, misses, rejected."""
        c = self._laws
        if c is None:
            return {"laws": 0, "hits": 0, "misses": 0, "rejected": 0}
        return {"laws": c.n_regions, "hits": c.hits, "misses": c.misses, "rejected": c.rejected}

    def _bounds(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Bounds of the QP at state ``x``: only the error constraint ``x - z_0`` changes."""
        bup, blo = self._bup, self._blo
        if self._disk:
            bup[self._dep] = self._dep_b0 + self._dep_E @ x
        else:
            x0, x1 = x.item(0), x.item(1)
            r = self._err_r
            bup[0] = x0 + r
            bup[1] = x1 + r
            blo[0] = x0 - r
            blo[1] = x1 - r
        return bup, blo

    def qp_matrices(
        self, x: ArrayLike
    ) -> tuple[
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.float64],
        int,
    ]:
        """``(H, f, A, bupper, blower, n_simple)`` of the condensed QP at state ``x``.

        DAQP form: minimise ``0.5 y'Hy + f'y`` s.t. ``blower <= [y[:n_simple]; A y] <=
        bupper``. Exposed for tests against independent solvers.
        """
        bup, blo = self._bounds(np.asarray(x, dtype=float))
        return self._H, self._f, self._Amat, bup.copy(), blo.copy(), self._n_simple

    # -- control ----------------------------------------------------------------------
    def reset(self, x0: ArrayLike) -> TubeStep:
        """Start a new episode at relative state ``x0``: solve the first QP.

        Clears the explicit-law cache and the solver workspace.

        Raises
        ------
        InfeasibleError
            If ``x0`` is not in ``X_bar (+) S`` (the guardian is too close to its
            sector's sides or apex, the evader, for the guarantee to start; the message
            gives its distances to them and the clearance the tightening takes).
        ValidationError
            If ``x0`` is not two finite numbers.
        """
        if self._guided_only:
            raise UsageError("a retargeted tube is guided-only: reset is not available")
        self._backend.invalidate()
        self._y = None
        self._pending = None
        self._plan_x = None
        self.failures = self.holds = 0
        use_laws = self._max_laws and not self._exact_hold
        self._laws = LawCache(self._qp, self._max_laws, self.law_domain) if use_laws else None
        x = _as_state(x0, "x0")
        if not self._solve(x):
            raise InfeasibleError(
                f"tube QP infeasible at x0={x.tolist()}: the guardian is too close to its "
                f"sector's sides or apex for the tube to start ({self._clearance(x)})"
            )
        return self._step(x, "qp", False)

    def _clearance(self, x: NDArray[np.float64]) -> str:
        """Where ``x`` lies in its sector, for the message of a start that cannot be kept.

        The distances of ``x`` to the sector's sides (the halfplanes ``A x <= offsets``)
        and to the apex (the evader), and the clearance the tightening ``X_bar`` takes
        from each side (``offsets - b_x``): a start closer to a side than about that
        clearance plus the error set cannot start.
        """
        lengths = np.hypot(self.A[:, 0], self.A[:, 1])
        sides = (self.offsets - self.A @ x) / lengths
        taken = (self.offsets - np.asarray(self._b_x, dtype=float).reshape(-1)) / lengths
        return (
            f"distance to the apex {float(np.hypot(x[0], x[1])):.3g}, to the sides "
            f"{', '.join(f'{d:.3g}' for d in sides.tolist())}; the tightened set keeps "
            f"{', '.join(f'{d:.3g}' for d in taken.tolist())} from them"
        )

    def inject_failures(self, count: int) -> None:
        """Make the next ``count`` solves report failure (for testing the fallback)."""
        self._inject_failures = int(count)

    def control(self, x: ArrayLike) -> TubeStep:
        """The input for relative state ``x``: solve eq. (TMPCOp), apply eq. (rtmpc_ctrl_law).

        Never raises on a solver failure: the recursively feasible candidate is used and
        counted (see the module docstring).

        Raises
        ------
        ValidationError
            If ``x`` is not two finite numbers.
        """
        try:
            x0, x1 = np.asarray(x, dtype=float).reshape(2).tolist()  # finiteness: control_xy
        except (TypeError, ValueError, OverflowError):
            _as_state(x, "x")  # raises the ValidationError naming x
            raise  # pragma: no cover - _as_state always raises here
        if self._y is None:
            return self.reset((x0, x1))
        u0, u1, source, failed = self.control_xy(x0, x1)
        h = self._head
        v0 = np.array((h[2], h[3])) if self._slack else _ZERO2
        return TubeStep(np.array((u0, u1)), np.array((h[0], h[1])), v0, source, failed)

    def control_xy(self, x0: float, x1: float) -> tuple[float, float, str, bool]:
        """:meth:`control` on plain floats: ``(u0, u1, source, failed)``, the same values.

        The hot path of :class:`~encircle.strategies.EGPTubeMPC`: when a cached law
        certifies the state no array is built (the plan is materialised only when asked
        for, by :attr:`plan` or a fallback).

        Raises
        ------
        UsageError
            Before :meth:`reset`.
        ValidationError
            If ``x0`` or ``x1`` is not finite.
        """
        if self._guided_only:
            raise UsageError("a retargeted tube is guided-only: use guided_xy")
        if self._y is None:
            raise UsageError("SectorTube.control_xy called before reset")
        if not (math.isfinite(x0) and math.isfinite(x1)):
            raise ValidationError(f"state x must be finite, got ({x0!r}, {x1!r})")
        laws = self._laws
        if laws is not None and not self._inject_failures:
            j = laws.locate(x0, x1)
            if j >= 0:
                laws.hits += 1
                self._pending = (j, x0, x1)
                self._plan_x = (x0, x1)
                # y[0:4] of the law, as LawCache.head computes it (inlined: the hot path;
                # unrolled for the four entries of z_0 and v_0)
                hj = laws.heads[j]
                if len(hj) == 4:
                    (a0, b0, c0), (a1, b1, c1), (a2, b2, c2), (a3, b3, c3) = hj
                    h = [
                        a0 * x0 + b0 * x1 + c0,
                        a1 * x0 + b1 * x1 + c1,
                        a2 * x0 + b2 * x1 + c2,
                        a3 * x0 + b3 * x1 + c3,
                    ]
                else:
                    h = [a * x0 + b * x1 + c for a, b, c in hj]
                self._head = h
                u0, u1 = self._input(h, x0, x1)
                return u0, u1, "qp", False
        if self._solve(np.array((x0, x1))):
            u0, u1 = self._input(self._head, x0, x1)
            return u0, u1, "qp", False
        # the recursively feasible candidate: shifted plan (slack) or held nominal (hold).
        # A plan computed (or already used) at this very state is still valid here: no step
        # has passed since (the first control after reset, at the reset's state), so it
        # is kept as it is rather than shifted.
        y = self._plan_y()
        same_state = self._plan_x == (x0, x1)
        if self._slack and not same_state:
            self._set_plan(np.concatenate([y[0:2] + y[2:4], y[4:], [0.0, 0.0]]))
            self._plan_x = (x0, x1)
            u0, u1 = self._input(self._head, x0, x1)
            return u0, u1, "shifted", True
        u0, u1 = self._input(self._head, x0, x1)
        return u0, u1, "held", self._last_failed or self._slack

    def guided_xy(
        self, x0: float, x1: float, g0: float, g1: float
    ) -> tuple[float, float, str, bool]:
        """The input nearest to a guidance input ``g`` that keeps the tube's guarantee.

        First-step formulation only. The one-step constraint of the tube QP is
        ``u in U_in`` and ``z_1 = x + u in X_bar``; a plan ``(z_1, 0, ..., 0)`` (hold the
        nominal at ``z_1``) satisfies every other constraint of the QP, since ``z_k = z_1``
        is in ``X_bar`` and ``v = 0`` is in ``U_bar = U_in (-) S`` (a symmetric, non-empty
        set in slack mode; in hold mode there are no ``v``). So *any* ``u`` of

            F(x) = {u in U_in : A (x + u) <= b_bar}

        is a feasible first input of a feasible plan, and everything the module docstring
        proves for the QP's plan holds for it:

        * *Sector kept.* ``x(t+1) = z_1 + w`` with ``z_1 in X (-) S`` and ``w in S``, so
          ``x(t+1) in X`` for every evader input.
        * *Recursive feasibility.* At ``t+1``, ``u = z_1 - x(t+1) = -w`` is in ``S``, a
          subset of ``U_in`` (slack mode) or equal to ``U`` up to its polygon (hold mode),
          and ``x(t+1) + u = z_1 in X_bar``: ``F(x(t+1))`` is not empty.

        Here ``u = argmin |u - g|^2`` over ``F(x)`` (a 2-variable QP, DAQP; in the disk
        norm's hold mode the same problem on the true disk by enumeration of its KKT
        points, as :meth:`_hold_disk`). If it fails (rounding can empty ``F`` when the
        evader plays an extreme point of ``W`` at ``u_p = u_e``), the recursively feasible
        candidate is used: the plan shifted (slack) or held, as :meth:`control_xy` does.

        Returns
        -------
        (u0, u1, source, failed)
            ``source`` is ``"guided"`` for the projection, else ``"shifted"``/``"held"``.

        Raises
        ------
        UsageError
            Before :meth:`reset`, or for the paper's formulation.
        ValidationError
            If ``x`` or ``g`` is not finite.
        """
        if self._y is None:
            raise UsageError("SectorTube.guided_xy called before reset")
        if self.formulation != "first-step":
            raise UsageError("guided_xy needs formulation='first-step'")
        if not (
            math.isfinite(x0) and math.isfinite(x1) and math.isfinite(g0) and math.isfinite(g1)
        ):
            raise ValidationError(f"state and guidance must be finite, got {(x0, x1, g0, g1)!r}")
        z: tuple[float, float] | None = None
        injected = self._inject_failures > 0
        self._guided_error = False
        if not injected:
            z = self._guided_z(x0, x1, g0, g1, held=True)
        else:
            self._inject_failures -= 1
        if z is not None:
            # the plan (z_1, 0, ..., 0) and its head, as _set_plan would store them
            n = self.n_vars
            y = np.zeros(n)
            y[0], y[1] = z
            self._y = y
            self._pending = None
            self._head = y[: min(n, 4)].tolist()
            self._plan_x = (x0, x1)
            self.guided += 1
            u0, u1 = self._input(self._head, x0, x1)
            return u0, u1, "guided", False
        y = self._plan_y()
        same_state = self._plan_x == (x0, x1)
        if self._slack and not same_state:
            self._set_plan(np.concatenate([y[0:2] + y[2:4], y[4:], [0.0, 0.0]]))
            self._plan_x = (x0, x1)
            self.failures += 1
            u0, u1 = self._input(self._head, x0, x1)
            return u0, u1, "shifted", True
        u0, u1 = self._input(self._head, x0, x1)
        if injected or self._guided_error:
            # the projection did not answer (an injected failure, or the solver erred or
            # gave no finite answer): the held plan is the fallback, counted as a failure
            self.failures += 1
            return u0, u1, "held", True
        # no input found because F(x) is (numerically) empty: the designed hold of u_p = u_e
        self.holds += 1
        return u0, u1, "held", False

    #: Whether the last guided projection's solver failed (not a certified empty ``F(x)``).
    _guided_error = False

    def _set_guided_rows(
        self, b_x: NDArray[np.float64], A_bytes: bytes | None = None, b_bytes: bytes | None = None
    ) -> None:
        """The guided step's 2-variable QP data for ``self.A``: ``u in U_in``, ``A (x + u) <= b_x``.

        Disk norm: the rows of ``A`` and of the inscribed polygon ``U_in``; box norm: the
        rows of ``A`` with ``U`` as simple bounds (see :meth:`guided_xy`). ``A_bytes`` and
        ``b_bytes``, where the caller has them, are the C-order float64 bytes of ``self.A``
        and ``b_x`` (the memo's key, computed here otherwise).
        """
        if A_bytes is None:
            A_bytes = np.ascontiguousarray(self.A, dtype=float).tobytes()
        if b_bytes is None:
            b_bytes = np.ascontiguousarray(b_x, dtype=float).tobytes()
        g_A, g_lo, g_up = _guided_rows(
            A_bytes,
            b_bytes,
            struct.pack("<d", float(self.U.radius)),
            self.sides,
            self._disk,
        )
        # writable copies for DAQP (shared templates, read-only)
        self._g_A, self._g_lo, self._g_up = g_A.copy(), g_lo.copy(), g_up.copy()
        self._g_sense = np.zeros(self._g_up.size, dtype=np.int32)

    def _guided_z(
        self, x0: float, x1: float, g0: float, g1: float, held: bool
    ) -> tuple[float, float] | None:
        """The guided nominal ``z_1 = x + u``, ``u`` the input of ``F(x)`` nearest to ``g``.

        On the true disk by KKT enumeration (hold mode, or :attr:`exact_guided_disk`),
        else the 2-variable QP over ``U_in``; None if no input is found. ``held``: the held
        nominal is a candidate of the enumeration too.
        """
        if self._exact_hold or (self._disk and self.exact_guided_disk):
            return self._guided_disk(x0, x1, x0 + g0, x1 + g1, held=held)
        return self._guided_qp(x0, x1, g0, g1)

    def retargeted(self, A: ArrayLike, offsets: ArrayLike | None = None) -> SectorTube:
        """A guided-only copy of this tube for another state set ``A x <= offsets``.

        The online re-partition of :class:`~encircle.strategies.EGPTubeMPC` hands a guardian
        a new sector every few steps; building a full tube (condensed QP, explicit laws,
        solver workspaces) for each would cost milliseconds. The guided step needs only the
        one-step set ``F(x) = {u in U : A (x + u) <= b_bar}`` of the new rows (Lemma 1 of
        ``docs/capture.md``), so the copy keeps this tube's sets, mode and counters and
        replaces the rows and their tightening ``b_bar = offsets - h_{S (+) eps B}(A)`` (the
        same support function as the constructor's). Use it through :meth:`guided_start`
        and :meth:`guided_xy` only: :meth:`reset`, :meth:`control` and :meth:`control_xy` raise
        :class:`~encircle.errors.UsageError` (the QP data are this tube's).

        Raises
        ------
        UsageError
            For the paper's formulation.
        ValidationError
            If ``A`` or ``offsets`` is malformed.
        """
        import copy

        if self.formulation != "first-step":
            raise UsageError("retargeted needs formulation='first-step'")
        try:
            A2 = np.array(A, dtype=float)
        except (TypeError, ValueError, OverflowError):
            A2 = np.full((0,), np.nan)
        if not (A2.ndim == 2 and A2.shape[1:] == (2,) and A2.shape[0] >= 1) or not np.all(
            np.isfinite(A2)
        ):
            raise ValidationError(
                f"sector halfplanes A must be a finite (k, 2) array, got {_short(A)}"
            )
        off = np.zeros(A2.shape[0])
        if offsets is not None:
            off = np.asarray(offsets, dtype=float)
            if off.shape != (A2.shape[0],) or not np.all(np.isfinite(off)) or np.any(off > 0):
                raise ValidationError(
                    f"offsets must be {A2.shape[0]} finite numbers <= 0, got {_short(offsets)}"
                )
        new = copy.copy(self)
        new.A, new.offsets = A2, off
        fs = self.sets_first_step
        new._b_x = _b_bar(A2, off, fs.r_true, self.eps, self.U.norm)
        if not self._exact_hold:
            new._set_guided_rows(new._b_x)
        new._guided_only = True
        new._y, new._pending, new._plan_x, new._head = None, None, None, []
        new._laws = None
        return new

    def guided_start(self, x0: float, x1: float, g0: float, g1: float) -> bool:
        """Start a :meth:`retargeted` tube at state ``x`` if ``F(x)`` is not empty.

        Computes the guided step toward ``g`` (as :meth:`guided_xy`) and, if it exists, makes
        its nominal ``z_1 = x + u`` the plan ``(z_1, 0, ..., 0)``: the handover of Lemma 2 of
        ``docs/capture.md`` needs exactly ``F(x)`` non-empty (then ``x(t+1)`` is in the closed
        sector for every evader input, and ``F(x(t+1))`` contains ``-w``). Returns False (the
        tube unchanged) when no input is found.
        """
        if not all(math.isfinite(v) for v in (x0, x1, g0, g1)):
            raise ValidationError(f"state and guidance must be finite, got {(x0, x1, g0, g1)!r}")
        z = self._guided_z(x0, x1, g0, g1, held=False)
        if z is None:
            return False
        zz = np.array(z)
        self._set_plan(zz if self.n_vars == 2 else np.concatenate([zz, np.zeros(self.n_vars - 2)]))
        self._plan_x = (x0, x1)
        return True

    def _guided_qp(self, x0: float, x1: float, g0: float, g1: float) -> tuple[float, float] | None:
        """``x + argmin |u - g|^2`` over ``F(x)`` with DAQP (None if it does not answer)."""
        up = self._g_up.copy()
        k = self.A.shape[0]
        A = self.A
        up[2 : 2 + k] = self._b_x - (A[:, 0] * x0 + A[:, 1] * x1)
        try:
            u, _, flag, _ = daqp.solve(
                self._g_H,
                np.array((-g0, -g1)),
                self._g_A,
                up,
                self._g_lo,
                self._g_sense,
                primal_tol=_PRIMAL_TOL,
            )
        except Exception:  # any solver error is a miss: the candidate answers
            self._guided_error = True
            return None
        if flag < 1 or u is None:
            # DAQP's -1 certifies F(x) empty (the designed hold); any other flag is an error
            self._guided_error = int(flag) != -1
            return None
        u0, u1 = float(u[0]), float(u[1])
        if not (math.isfinite(u0) and math.isfinite(u1)) or violates_rows(
            np.asarray(u, dtype=float), self._g_A, up, self._g_lo, _PRIMAL_TOL
        ):
            # checked, not trusted: an answer off F(x) is an error, never a move
            self._guided_error = True
            return None
        return x0 + u0, x1 + u1

    def _guided_disk(
        self, x0: float, x1: float, c0: float, c1: float, held: bool = True
    ) -> tuple[float, float] | None:
        """``argmin |z - c|`` over ``A z <= b_bar``, ``|z - x|_2 <= u_p`` (KKT enumeration).

        As :meth:`_hold_disk` with the target ``c = x + g`` instead of the origin: the
        optimum is ``c``, the projection of ``c`` onto the circle or onto a line, a
        line-circle or a line-line crossing; the held plan is a candidate too.
        """
        r = self._u_radius
        rows, lines, vertices = self._disk_geometry()
        scale = max(1.0, math.hypot(x0, x1), r)
        tol = 1e-12 * scale
        lim = r + tol
        # the target itself is the first candidate, at distance 0 from itself: when it is
        # feasible no later candidate can replace it (a candidate wins only if strictly
        # nearer), so it is the answer and the others need not be formed. The test is the
        # candidate loop's own, with the same tolerance.
        if math.hypot(c0 - x0, c1 - x1) <= lim and all(
            not a0 * c0 + a1 * c1 > bj + tol for a0, a1, bj in rows
        ):
            return c0, c1
        cands: list[tuple[float, float]] = [(c0, c1)]
        q0, q1 = c0 - x0, c1 - x1
        nq = math.hypot(q0, q1)
        if nq > r:
            cands.append((x0 + q0 * (r / nq), x1 + q1 * (r / nq)))
        for (a0, a1, bj), (nn, p00, p01) in zip(rows, lines, strict=True):
            t = (bj - (a0 * c0 + a1 * c1)) / nn
            cands.append((c0 + t * a0, c1 + t * a1))
            d0, d1 = -a1, a0
            s0, s1 = p00 - x0, p01 - x1
            B = s0 * d0 + s1 * d1
            C = s0 * s0 + s1 * s1 - r * r
            disc = B * B - nn * C
            if disc >= -1e-12 * (B * B + abs(nn * C)):
                sq = math.sqrt(max(disc, 0.0))
                for tt in ((-B - sq) / nn, (-B + sq) / nn):
                    cands.append((p00 + tt * d0, p01 + tt * d1))
        cands.extend(vertices)
        if held:
            cands.append((float(self._head[0]), float(self._head[1])))
        best: tuple[float, float] | None = None
        best_n = math.inf
        for z0, z1 in cands:
            if math.hypot(z0 - x0, z1 - x1) > lim:
                continue
            inside = True
            for a0, a1, bj in rows:
                if a0 * z0 + a1 * z1 > bj + tol:
                    inside = False
                    break
            if not inside:
                continue
            n2 = (z0 - c0) ** 2 + (z1 - c1) ** 2
            if n2 < best_n:
                best_n, best = n2, (z0, z1)
        return best

    def _disk_geometry(
        self,
    ) -> tuple[
        list[tuple[float, float, float]],
        list[tuple[float, float, float]],
        list[tuple[float, float]],
    ]:
        """The state-independent part of :meth:`_guided_disk`, computed once per row set.

        ``rows``: ``(a0, a1, b_j)`` of ``A z <= b_bar``; ``lines``: ``(|a|^2, p0)`` with
        ``p0 = b_j a / |a|^2`` the foot of the origin on each line; ``vertices``: the
        crossings of every two lines (pairs ``i < j`` in order, non-parallel to 1e-12), the
        same floating-point operations as an evaluation per call. Kept with the arrays
        they were computed from, so a copy with other rows (:meth:`retargeted`) recomputes.
        """
        A, b = self.A, self._b_x
        cache = self._disk_cache
        if cache is not None and cache[0] is A and cache[1] is b:
            return cache[2]
        rows = [(float(A[j, 0]), float(A[j, 1]), float(b[j])) for j in range(A.shape[0])]
        lines = []
        for a0, a1, bj in rows:
            nn = a0 * a0 + a1 * a1
            lines.append((nn, bj * a0 / nn, bj * a1 / nn))
        geometry = (rows, lines, _line_crossings(rows))
        self._disk_cache = (A, b, geometry)
        return geometry

    _disk_cache: (
        tuple[
            NDArray[np.float64],
            NDArray[np.float64],
            tuple[
                list[tuple[float, float, float]],
                list[tuple[float, float, float]],
                list[tuple[float, float]],
            ],
        ]
        | None
    ) = None

    def _set_plan(self, y: NDArray[np.float64]) -> None:
        self._y = y
        self._pending = None
        self._head = y[:4].tolist()

    def _plan_y(self) -> NDArray[np.float64]:
        """The current plan ``y``, evaluating a pending law first."""
        if self._pending is not None:
            assert self._laws is not None
            self._y = self._laws.evaluate(*self._pending)
            self._pending = None
        y = self._y
        assert y is not None
        return y

    def _input(self, h: list[float], x0: float, x1: float) -> tuple[float, float]:
        """``u = v_0 + z_0 - x`` (eq. rtmpc_ctrl_law) from the plan's head, projected onto U.

        ``h`` holds ``y[0:4]`` (``z_0``, then ``v_0`` in slack mode). The projection removes
        the solver's rounding (a no-op beyond ~1e-10); scalar arithmetic is ~10x faster
        than arrays here.
        """
        if self._z_only:
            u0 = 0.0 + h[0] - x0
            u1 = 0.0 + h[1] - x1
        else:
            u0 = h[2] + h[0] - x0
            u1 = h[3] + h[1] - x1
        r = self._u_radius
        if self._disk:
            # squared norm and a correctly rounded sqrt: the batched path
            # (encircle.tube_batch.TubeBatch) does the same operations on arrays
            n2 = u0 * u0 + u1 * u1
            if n2 > r * r:
                f = r / math.sqrt(n2)
                u0, u1 = u0 * f, u1 * f
        else:
            if u0 > r:
                u0 = r
            elif u0 < -r:
                u0 = -r
            if u1 > r:
                u1 = r
            elif u1 < -r:
                u1 = -r
        return u0, u1

    def _step(self, x: NDArray[np.float64], source: str, failed: bool) -> TubeStep:
        u0, u1 = self._input(self._head, x.item(0), x.item(1))
        h = self._head
        v0 = np.array((h[2], h[3])) if self._slack else _ZERO2
        return TubeStep(np.array((u0, u1)), np.array((h[0], h[1])), v0, source, failed)

    def _hold_disk(self, x: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """The hold-mode problem on the true disk, solved exactly.

        ``argmin |z|`` over ``z = z_1 = x + u`` with ``A z <= b_bar`` and
        ``|z - x|_2 <= u_p``. With ``Q = qI`` and ``P = pI`` the hold-mode cost
        ``z'((K-1)Q + P)z`` is a multiple of ``|z|^2``, so the optimum is the point of a
        convex 2-D set nearest to the origin.
        By the KKT conditions it lies in the relative interior of a face of the set: the
        origin itself, the foot of the perpendicular on one line ``a_j z = b_j``, the point
        of the circle nearest to the origin, a vertex of two lines, or an intersection of a
        line with the circle. All candidates are enumerated and the feasible one nearest to
        the origin is returned (None if none is feasible to 1e-12 relative). Unlike the
        polygon stand-in of ``U``, this admits the exactly cancelling input ``u = -w`` of
        recursive feasibility, so at ``u_p = u_e`` the guardian is never forced to hold.
        """
        A, b = self.A, self._b_x
        r = self._u_radius
        x0, x1 = float(x[0]), float(x[1])
        cands: list[tuple[float, float]] = [(0.0, 0.0)]
        nx = math.hypot(x0, x1)
        if nx > 0:
            f = 1.0 - r / nx if nx > r else 0.0
            cands.append((x0 * f, x1 * f))
        rows = [(float(A[j, 0]), float(A[j, 1]), float(b[j])) for j in range(A.shape[0])]
        for a0, a1, bj in rows:
            nn = a0 * a0 + a1 * a1
            cands.append((bj * a0 / nn, bj * a1 / nn))
            # line a.z = bj with the circle |z - x| = r: z = p0 + t d
            p0 = (bj * a0 / nn, bj * a1 / nn)
            d0, d1 = -a1, a0
            q0, q1 = p0[0] - x0, p0[1] - x1
            B = q0 * d0 + q1 * d1
            C = q0 * q0 + q1 * q1 - r * r
            disc = B * B - nn * C
            if disc >= -1e-12 * (B * B + abs(nn * C)):  # a tangent line counts once
                sq = math.sqrt(max(disc, 0.0))
                for t in ((-B - sq) / nn, (-B + sq) / nn):
                    cands.append((p0[0] + t * d0, p0[1] + t * d1))
        cands.extend(_line_crossings(rows))
        if self._y is not None:
            # the held plan: feasible in exact arithmetic (|z_1 - x| = |w| <= u_e = u_p)
            cands.append((float(self._head[0]), float(self._head[1])))
        scale = max(1.0, nx, r)
        tol = 1e-12 * scale
        best: tuple[float, float] | None = None
        best_n = math.inf
        for z0, z1 in cands:
            if math.hypot(z0 - x0, z1 - x1) > r + tol:
                continue
            if any(a0 * z0 + a1 * z1 > bj + tol for a0, a1, bj in rows):
                continue
            n2 = z0 * z0 + z1 * z1
            if n2 < best_n:
                best_n, best = n2, (z0, z1)
        if best is None:
            return None
        return np.array(best)

    def _solve(self, x: NDArray[np.float64]) -> bool:
        """Solve at ``x`` with the QP backend; on success store the plan and return True."""
        if self._exact_hold and not self._inject_failures:
            z = self._hold_disk(x)
            if z is not None:
                self._set_plan(z)
                self._plan_x = (x.item(0), x.item(1))
                return True
        bup, blo = self._bounds(x)
        res = _ask(self._backend, bup, blo, self._Amat)
        # a certified "infeasible" is final; anything else not optimal goes to the backup
        claimed_empty = res.status == "failed" and res.exitflag == -1
        if res.status == "failed" and self._backup is not None and self._inject_failures == 0:
            second = _ask(self._backup, bup, blo, self._Amat)
            if second.optimal:
                self.rescued += 1
                res = second
            elif second.status == "infeasible" or (claimed_empty and self.mode == "hold"):
                # hold mode: DAQP called it empty, the LP found it non-empty only within the
                # primal tolerance, and HiGHS cannot solve it either: a numerically empty
                # set, i.e. the designed hold (the held plan is the recursively feasible one)
                res = QPResult("infeasible", None, None, -1, second.backend)
        injected = self._inject_failures > 0
        if injected:
            self._inject_failures -= 1
            self._backend.invalidate()
        laws = self._laws
        if res.optimal and not injected:
            y = res.y
            assert y is not None
            self._set_plan(y)
            self._plan_x = (x.item(0), x.item(1))
            if laws is not None and res.lam is not None:
                laws.misses += 1
                laws.add(res.lam, x, y)
            return True
        # a hold-mode QP that both backends report empty is the designed hold, not a failure
        designed = res.status == "infeasible" and not injected and self.mode == "hold"
        self._last_failed = not designed
        if self._y is not None:
            if designed:
                self.holds += 1
            else:
                self.failures += 1
        return False

    _last_failed = False

    # -- introspection ----------------------------------------------------------------
    @property
    def plan(self) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """The current nominal plan, or None before reset.

        ``(z_0..z_K, v_0..v_{K-1})`` for the paper's formulation and
        ``(z_1..z_K, v_1..v_{K-1})`` for ``"first-step"`` (whose plan starts at ``z_1``,
        the state after the current input); ``z_{k+1} = z_k + v_k``, and in hold mode
        (no room) every ``v`` is 0.
        """
        if self._y is None:
            return None
        y = self._plan_y()
        z_first = y[0:2]
        steps = self.K - 1 if self.formulation == "first-step" else self.K
        slack = self.mode == "slack" and y.size == 2 + 2 * steps
        v = y[2:].reshape(steps, 2) if slack else np.zeros((steps, 2))
        z = z_first + np.vstack([np.zeros((1, 2)), np.cumsum(v, axis=0)])
        return z, v.copy()

    def tightened_state_set(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(A, b)`` of ``X_bar`` as used in the QP (including the margin and offsets)."""
        return self.A.copy(), np.array(self._b_x)
