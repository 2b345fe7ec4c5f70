r"""Tube MPC for a double-integrator guardian in one sector (Sec. IV-B with inertia).

The paper's guardian is a single integrator, whose tube error collapses in one step
(``S = W``). A double integrator cannot change its velocity at once, and the tube is the
RPI set ``F`` of the error dynamics (:mod:`encircle.tube.rpi`). Relative state
``x = (p - e, v)`` in ``R^4``, ``x(t+1) = A x + B a + G w`` (exact zero-order-hold
discretisation, :mod:`encircle.dynamics.double_integrator`), evader input ``w`` in ``W``.

Problem (the analogue of eq. TMPCOp), solved at every step for the current ``x``::

    min   sum_{k<K} (z_k' Q z_k + c_k' R c_k) + z_K' P z_K
    s.t.  z_{k+1} = A z_k + B c_k,                          k < K
          z_k in X_bar = (X_sec (-) F_q) x (V (-) F_v),     k <= K
          c_k in C_bar = A_set (-) K F,                     k < K
          x - z_0 in F                        (z_0 a decision variable)
          z_K has zero velocity                (terminal constraint)

and the applied input is ``a = c_0 + K (x - z_0)`` (the analogue of eq. rtmpc_ctrl_law).
``X_sec = {q : A_sec q <= 0}`` is the guardian's sector, ``V`` the velocity set
``||v|| <= u_p``, ``A_set`` the acceleration set ``||a|| <= a_max`` (box or disk, the same
norm as ``W``).

Recursive feasibility (proof)
-----------------------------
Let ``(z_0*, c_0*, ..., c_{K-1}*)`` be feasible at ``x`` and ``z_k*`` its nominal states.

1. *The terminal state is an equilibrium.* ``z_K* = (q, 0)``; with ``c = 0``,
   ``A (q, 0) + B 0 = (q + 0, 0) = (q, 0)``: a nominal at rest stays where it is, and
   ``c = 0`` is in ``C_bar`` (which is a centred ball). So the terminal set
   ``{z in X_bar : z_v = 0}`` is invariant for the nominal system with ``c = 0``.
2. *Shifted candidate.* At ``x+ = A x + B a + G w`` take ``z_0' = z_1*`` and
   ``c' = (c_1*, ..., c_{K-1}*, 0)``. Then ``z_k' = z_{k+1}*`` for ``k < K`` and
   ``z_K' = A z_K* = z_K*``: every state constraint and the terminal constraint hold, and
   every ``c_k'`` is in ``C_bar``.
3. *Error constraint.* ``x+ - z_1* = A (x - z_0*) + B (c_0* + K (x - z_0*)) + G w - A z_0*
   - B c_0* = A_K (x - z_0*) + G w``, in ``A_K F (+) G W``, which is in ``F`` because ``F``
   is RPI. In the lifted form used by the QP (``x - z_0 = sum_j y_j (x) g_j``,
   ``y_j in F_1``, see below) the candidate is ``y_j' = A_1K y_j + g_1 xi_j`` with
   ``w = sum_j xi_j g_j`` (``|xi_j| <= 1``, ``W`` in ``W~``), in ``F_1`` by the invariance of
   ``F_1``.

So the problem feasible once is feasible forever, for every evader.

Constraint satisfaction: ``x = z_0 + s`` with ``z_0 in X_bar`` and ``s in F`` gives
``x in X`` (position in the sector, velocity bounded), and
``a = c_0 + K s in C_bar (+) K F`` is in ``A_set``.

Floating point
--------------
``F`` is *strictly* invariant (:attr:`ErrorSet.invariance_slack`, ~1e-6 ``u_e`` with the
defaults, far above the solver's primal tolerance 1e-10), and the QP imposes the error
constraint on ``(1 - ERROR_SHRINK) F`` (:data:`ERROR_SHRINK` = 1e-8), which is still RPI
(each facet keeps ``(1 - eta) slack - eta |n . g_1| > 0``). So the solver's tolerance
cannot take the real error outside ``F``, and the shifted candidate is strictly feasible:
the QP does not become empty by rounding. The sector, velocity and input sets are
tightened by a further ``eps = TUBE_MARGIN * u_e`` (1e-7 ``u_e``) so that the solver's
tolerance cannot take the real state or input outside ``X`` or ``A_set``. Every answer is
verified against the QP's rows (:data:`ROW_TOL`); a rejected one is re-solved cold, at the
tolerances :data:`RESCUE_TOLS`, by HiGHS, and last by the Goldfarb-Idnani dual method
(:data:`GI_RESCUE`; issue 15's three disk steps where DAQP cycles and HiGHS errs). A
verified answer from any of them is a feasible point of the same QP, so steps 1-3 and the
constraint-satisfaction argument hold for it unchanged. A QP that still fails (no verified
answer, an injected failure) falls back to the shifted plan of step 2, counted in
:attr:`DITube.failures` (the shifted plan is feasible by step 2: the fallback is safe, and
it is counted, never hidden).

The condensed QP
----------------
The disk is handled on the safe side as in the single-integrator tube: ``W`` by the
polygon circumscribed about it (inside ``F``'s construction), ``V (-) F_v`` and
``A_set (-) K F`` by polygons inscribed in their discs. The error constraint is lifted:
``x - z_0 = sum_j y_j (x) g_j`` with ``y_j`` in the planar polygon ``F_1``
(``F = (+)_j F_1 (x) g_j``, :class:`~encircle.tube.rpi.ErrorSet`), and two of the ``y_j``
(those of the two most orthogonal generators) are eliminated through ``x - z_0``, so no
equality constraint remains and only the bounds of those rows depend on ``x``
(affinely). The terminal constraint eliminates the last input,
``c_{K-1} = -(z_{0,v} + sum_{k<K-1} c_k)``. Variables: ``z_0`` (4), the other ``y_j``
(``2 (m - 2)``, none for the box), ``c_0..c_{K-2}``;
``y`` carries a tiny cost (:data:`Y_WEIGHT`) so that the Hessian is positive definite.
The QP is built once per tube and solved with a persistent, warm-started backend
(:func:`encircle.tube.solvers.make_backend`, DAQP by default, primal tolerance 1e-10).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle.dynamics.double_integrator import di_matrices as _di_matrices
from encircle.errors import InfeasibleError, SolverError, UsageError, ValidationError
from encircle.sets import InputSet, Norm
from encircle.tube import solvers as _solvers
from encircle.tube.rpi import (
    FEEDBACK_SHARE,
    RPI_TOL,
    ErrorSet,
    choose_poles,
    error_set,
)
from encircle.tube.sets import TUBE_MARGIN
from encircle.tube.solvers import DEFAULT_SOLVER, QPBackend, make_backend

try:  # the last rescuer (GI_RESCUE); the tube works without it, counting more fallbacks
    import quadprog as _quadprog
except ImportError:  # pragma: no cover - installed with the test extra
    _quadprog = None

__all__ = [
    "DEFAULT_HORIZON",
    "ERROR_SHRINK",
    "PRIMAL_TOL",
    "Y_WEIGHT",
    "ROW_TOL",
    "RESCUE_TOLS",
    "GI_RESCUE",
    "DIStep",
    "StartCheck",
    "DITube",
]

#: Prediction horizon ``K`` unless told otherwise (as the single-integrator tube's).
DEFAULT_HORIZON = 10

#: Primal feasibility tolerance of the QP backend: far below the margin ``eps`` and the
#: error set's invariance slack (DAQP's default 1e-6 is above both).
PRIMAL_TOL = 1e-10

#: Weight of the lifted error coordinates ``y_j`` in the cost (they carry none in the
#: problem; this makes the Hessian positive definite and picks the least-norm lifting).
Y_WEIGHT = 1e-6

#: The QP's error constraint is ``y_j in (1 - ERROR_SHRINK) F_1``. DAQP's primal tolerance
#: (1e-10) applies to rows it normalises in the variables' space (norms ~10 here), which
#: can leave ``y_j`` ~1e-9 outside its constraint; the shrink (>= 5e-9 on every facet of
#: ``F_1``) keeps the real error inside ``F`` regardless. It costs the invariance slack
#: (~1e-6) at most ``ERROR_SHRINK``: the shifted plan stays strictly feasible.
ERROR_SHRINK = 1e-8

#: Share of each QP row's room that a backend's "optimal" answer may use up (0.9: the
#: answers DAQP gives on the hardest disk steps use 0.56 of it): an answer is
#: accepted when it violates no row by more than ``ROW_TOL`` times that row's room, the
#: room being ``ERROR_SHRINK * h`` on the error rows (``y_j`` then stays in ``F_1`` itself,
#: whose invariance slack the QP's shrink does not touch) and the margin ``eps`` on the
#: sector, velocity and input rows (the real state and input then stay in ``X`` and the
#: acceleration set). DAQP's answers are ~1e-11 off; on rare, ill-conditioned steps (the
#: disk's lifted error rows) it has reported "optimal" 2e-5 outside an error row, which
#: would put the real error outside ``F``. Such an answer is rejected: the QP is solved
#: again on a cold DAQP workspace, then on workspaces with the tolerances
#: :data:`RESCUE_TOLS`, then by the fallback backend (HiGHS), each answer checked
#: the same way (:attr:`DITube.rescued`); only when none verifies is it a failure.
ROW_TOL = 0.9

#: Primal tolerances of the extra workspaces of the default backend that try a rejected
#: QP after the cold solve (before the fallback backend). DAQP at 1e-10 can stop with exit
#: flag 4 a few 1e-9 outside a row where a solve at 1e-9 lands well inside (measured on
#: the disk's lifted error rows).
RESCUE_TOLS = (1e-9, 1e-8)

#: Whether the last rescuer, the Goldfarb-Idnani dual method (``quadprog``), is available.
#: It answers after the fallback backend: on the three disk-campaign steps where no DAQP
#: workspace and no HiGHS solve returned a verified answer (issue 15: ``--norm 2 --seed 1``
#: games 126 and 142, ``--seed 2`` game 87), DAQP stops with exit flag -2 (cycling) at
#: every tolerance and setting tried (``cycle_tol``, ``progress_tol``, ``pivot_tol``,
#: ``eps_prox``; also centred at the shifted candidate) and HiGHS's active-set method
#: with a solve error, while Goldfarb-Idnani, a different active-set path on the same QP
#: (its rows taken one-sided), returns an answer inside every row with a worst use of
#: ``2e-5`` of the room :data:`ROW_TOL` allows. Its answer is verified exactly as the
#: others' (:meth:`DITube._rows_ok`), so the guarantee is unchanged: an accepted answer
#: is a feasible point of the QP, whose error, state and input then satisfy the module
#: docstring's constraint-satisfaction argument; when it fails too, the step is a true
#: fallback, counted in :attr:`DITube.failures`.
GI_RESCUE: bool = _quadprog is not None


class DIStep(NamedTuple):
    """One evaluation of the double-integrator tube.

    Attributes
    ----------
    a : ndarray, shape (2,)
        The acceleration ``c_0 + K (x - z_0)``, inside the acceleration set.
    z0 : ndarray, shape (4,)
        The nominal state of the plan used (``x - z0`` is the error, in ``F``).
    c0 : ndarray, shape (2,)
        The nominal input.
    y : ndarray or None, shape (m, 2)
        The lifted error (``x - z0 = sum_j y_j (x) g_j``, ``y_j in F_1``): a membership
        certificate for :meth:`encircle.tube.rpi.ErrorSet.certificate_violation`. None for a
        shifted plan.
    source : {"qp", "shifted", "kept"}
        A fresh optimum, the shifted previous plan, or the previous plan kept as it is
        (a failure at the very state it was computed for).
    failed : bool
        Whether the solver failed at this step.
    """

    a: NDArray[np.float64]
    z0: NDArray[np.float64]
    c0: NDArray[np.float64]
    y: NDArray[np.float64] | None
    source: str
    failed: bool


class StartCheck(NamedTuple):
    """Whether a guardian can start its tube, and if not, why.

    Attributes
    ----------
    ok : bool
    reason : str
        Empty when ``ok``; otherwise one line naming the failed condition and its numbers.
    kind : str
        ``"ok"``, ``"outside"`` (not in the sector), ``"speed"`` (faster than
        ``pursuer_speed``, or too close to it for the tube), ``"boundary"`` (too close
        to the apex or a ray for the tube at this velocity) or ``"braking"`` (too fast
        toward the boundary: the nominal cannot stop inside the tightened sector within
        the horizon).
    """

    ok: bool
    reason: str
    kind: str


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _positive(value: Any, field: str) -> float:
    if isinstance(value, (bool, str, bytes)):
        raise ValidationError(f"{field} must be a number, got {_short(value)}")
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValidationError(f"{field} must be a number, got {_short(value)}") from None
    if not (math.isfinite(x) and x > 0):
        raise ValidationError(f"{field} must be finite and > 0, got {_short(value)}")
    return x


def _weight(value: Any, size: int, field: str, definite: bool) -> NDArray[np.float64]:
    """A symmetric weight: a scalar ``c`` is ``c I``; PSD (PD if ``definite``)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ValidationError(f"{field} must be a number or a matrix, got {_short(value)}") from (
            None
        )
    if arr.ndim == 0:
        arr = float(arr) * np.eye(size)
    if arr.shape != (size, size) or not np.all(np.isfinite(arr)):
        raise ValidationError(
            f"{field} must be a finite scalar or {size}x{size} matrix, got {_short(value)}"
        )
    if not np.allclose(arr, arr.T, rtol=0.0, atol=1e-12 * max(1.0, float(np.abs(arr).max()))):
        raise ValidationError(f"{field} must be symmetric, got {_short(arr.tolist())}")
    arr = 0.5 * (arr + arr.T)
    lo = float(np.linalg.eigvalsh(arr)[0])
    scale = max(1.0, float(np.abs(arr).max()))
    if definite and lo <= 1e-12 * scale:
        raise ValidationError(f"{field} must be positive definite, got {_short(arr.tolist())}")
    if lo < -1e-12 * scale:
        raise ValidationError(f"{field} must be positive semidefinite, got {_short(arr.tolist())}")
    res: NDArray[np.float64] = np.asarray(arr, dtype=np.float64)
    return res


def _state(x: ArrayLike, field: str, size: int) -> NDArray[np.float64]:
    try:
        xv = np.array(x, dtype=float)
    except (TypeError, ValueError, OverflowError):
        xv = np.full((0,), np.nan)
    if xv.shape != (size,) or not np.all(np.isfinite(xv)):
        raise ValidationError(f"{field} must be {size} finite numbers, got {_short(x)}")
    return xv


def _polygon_rows(sides: int) -> NDArray[np.float64]:
    """One normal of each opposite pair of a regular ``sides``-gon (two-sided rows)."""
    ang = 2.0 * np.pi * (np.arange(sides // 2) + 0.5) / sides
    return np.column_stack([np.cos(ang), np.sin(ang)])


class DITube:
    """Tube MPC holding one double-integrator guardian in one sector (module docstring).

    Parameters
    ----------
    A_sec : array_like, shape (r, 2)
        The sector as the cone ``{q : A_sec q <= 0}`` (for instance
        :meth:`encircle.partition.AnglePartition.halfplanes`, unit rows).
    pursuer_speed : float
        Velocity bound ``u_p`` of the guardian (``||v|| <= u_p``).
    accel_limit : float
        Acceleration bound ``a_max`` (``||a|| <= a_max``).
    evader_speed : float
        The evader's speed bound ``u_e``.
    norm : {"inf", "2"}, optional
        Norm of all three bounds: the paper's box (default) or the Euclidean disk.
    horizon : int, optional
        ``K`` (default :data:`DEFAULT_HORIZON`).
    Q, P : float or array_like (4, 4), optional
        Stage and terminal state weights (a scalar is ``c I``); default ``I`` and ``3 I``.
    R : float or array_like (2, 2), optional
        Stage input weight, default ``I``.
    poles : tuple of float, optional
        Poles of the ancillary feedback (:func:`~encircle.tube.rpi.place_poles`); default
        :func:`~encircle.tube.rpi.choose_poles` with ``feedback_share``.
    feedback_share : float, optional
        Share of ``a_max`` the default feedback may use.
    disk_sides : int, optional
        Sides of the polygons replacing discs (even, >= 4).
    rpi_tol : float, optional
        Certified distance of ``F`` to the mRPI set, relative to ``u_e``.
    margin : float, optional
        ``eps / u_e`` of the extra tightening (default :data:`TUBE_MARGIN`).
    solver : str, optional
        Registered QP backend, default ``"daqp"``.

    Notes
    -----
    The QP backends' tolerances (:data:`PRIMAL_TOL`, :data:`RESCUE_TOLS`) are absolute
    while the room of the rows (``eps = margin u_e``) scales with ``u_e``: far from
    ``u_e = 1`` (below ~1e-4 or above ~1e3) answers get rejected and rescued, or the start
    check refuses. Give the tube its game in units with ``u_e`` near 1: the
    double-integrator egp-tmpc does so by a power of two
    (:func:`encircle.strategies.egp_tmpc_di.tube_scale`), which is exact.

    Raises
    ------
    ValidationError
        For a velocity bound not above the tube's velocity extent (``u_e`` for the box,
        ``u_e / cos(pi / disk_sides)`` for the disk, plus the certified error), an
        acceleration bound that leaves an empty tightened input set, or any malformed
        argument; the message says what value would work.
    """

    def __init__(
        self,
        A_sec: ArrayLike,
        *,
        pursuer_speed: float,
        accel_limit: float,
        evader_speed: float,
        norm: Norm = "inf",
        horizon: int = DEFAULT_HORIZON,
        Q: Any = 1.0,
        R: Any = 1.0,
        P: Any = 3.0,
        poles: ArrayLike | None = None,
        feedback_share: float = FEEDBACK_SHARE,
        disk_sides: int = 16,
        rpi_tol: float = RPI_TOL,
        margin: float = TUBE_MARGIN,
        solver: str = DEFAULT_SOLVER,
    ) -> None:
        try:
            self.A_sec = np.array(A_sec, dtype=float)
        except (TypeError, ValueError, OverflowError):
            self.A_sec = np.full((0,), np.nan)
        if self.A_sec.ndim != 2 or self.A_sec.shape[1] != 2 or self.A_sec.shape[0] < 1:
            raise ValidationError(f"sector rows A_sec must have shape (r, 2), got {_short(A_sec)}")
        if not np.all(np.isfinite(self.A_sec)) or np.any(np.linalg.norm(self.A_sec, axis=1) == 0):
            raise ValidationError(
                f"sector rows A_sec must be finite and non-zero, got {_short(A_sec)}"
            )
        if norm not in ("inf", "2"):
            raise ValidationError(f"norm must be 'inf' or '2', got {norm!r}")
        self.norm: Norm = norm
        u_p = _positive(pursuer_speed, "pursuer_speed")
        a_max = _positive(accel_limit, "accel_limit")
        try:
            u_e = _positive(evader_speed, "evader_speed")
        except ValidationError as exc:
            # a scenario may have a still evader (u_e = 0); this tube may not
            raise ValidationError(
                f"{exc}: the double-integrator tube (egp-tmpc with dynamics="
                f"'double-integrator') needs a moving evader, its disturbance set W is the "
                f"evader's step"
            ) from None
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
            raise ValidationError(f"horizon must be an integer >= 1, got {horizon!r}")
        self.K = int(horizon)
        self.W = W = InputSet(u_e, norm)
        self.speed_set = InputSet(u_p, norm)
        self.accel_set = InputSet(a_max, norm)
        if not isinstance(margin, (int, float)) or isinstance(margin, bool) or not margin >= 0:
            raise ValidationError(f"margin must be a number >= 0, got {margin!r}")
        self.eps = eps = float(margin) * u_e
        if poles is None:
            poles = choose_poles(W, a_max, share=feedback_share, tol=rpi_tol, disk_sides=disk_sides)
        #: The RPI error set ``F`` and the ancillary gain.
        F = error_set(W, poles, tol=rpi_tol, disk_sides=disk_sides)
        self.error_set: ErrorSet = F
        self.gain = F.K
        self._k = (float(F.k[0]), float(F.k[1]))
        self._a_max = a_max
        self.velocity_room = v_room = F.velocity_room(u_p, eps)
        if not v_room > eps:
            need = F.velocity_extent + 2.0 * eps
            raise ValidationError(
                f"pursuer_speed must be > {need:.9g} (the tube's velocity extent for "
                f"evader_speed={u_e!r}, norm {norm!r}); got pursuer_speed={u_p!r}"
            )
        self.input_room = a_room = F.input_room(a_max, eps)
        if not a_room > eps:
            need = F.feedback_accel + 2.0 * eps
            raise ValidationError(
                f"accel_limit must be > {need:.9g} for the ancillary poles {F.poles} (their "
                f"feedback uses {F.feedback_accel:.6g}); got accel_limit={a_max!r}"
            )
        self.sector_bounds = F.sector_bounds(self.A_sec, eps)
        self.Q = _weight(Q, 4, "Q", definite=False)
        self.R = _weight(R, 2, "R", definite=False)
        self.P = _weight(P, 4, "P", definite=False)
        self.disk_sides = int(disk_sides)
        self._build_qp()
        self.failures = 0
        #: Backend answers not accepted: not optimal, or outside a row's room (:data:`ROW_TOL`).
        self.rejected = 0
        #: Rejected answers replaced by a verified one (cold DAQP, then the fallback).
        self.rescued = 0
        self._rescuers: list[QPBackend] | None = None
        #: Rescues answered by the last resort, Goldfarb-Idnani (:data:`GI_RESCUE`).
        self.rescued_gi = 0
        self._gi_rows: NDArray[np.float64] | None = None
        self._inject = 0
        self.solver = solver
        self._backend = make_backend(solver, PRIMAL_TOL)
        self._backend.setup(self._H, self._f, self._G, self._n)
        self._plan_z0: NDArray[np.float64] | None = None
        self._plan_c: NDArray[np.float64] | None = None
        self._plan_x: NDArray[np.float64] | None = None
        # workspaces of can_start (built at its first call; the running tube's is not used)
        self._checkers: dict[str, tuple[QPBackend, NDArray[np.intp]]] = {}

    # -- QP construction ----------------------------------------------------------------
    def _build_qp(self) -> None:
        F = self.error_set
        K = self.K
        m = F.disturbance_generators.shape[0]
        ny = 2 * (m - 2)
        nc = 2 * (K - 1)
        n = 4 + ny + nc
        self._n: int = n
        self._ny: int = ny
        self._m: int = int(m)
        A, B = _di_matrices()
        S_z0 = np.zeros((4, n))
        S_z0[:, 0:4] = np.eye(4)
        S_yr = np.zeros((ny, n))
        S_yr[:, 4 : 4 + ny] = np.eye(ny)
        C = []
        for l_ in range(K - 1):
            S = np.zeros((2, n))
            S[:, 4 + ny + 2 * l_ : 6 + ny + 2 * l_] = np.eye(2)
            C.append(S)
        C.append(-(S_z0[2:4] + sum(C, np.zeros((2, n)))))  # terminal: z_K velocity 0
        Z = [S_z0]
        for k in range(K):
            Z.append(A @ Z[k] + B @ C[k])
        self._C_maps = np.stack(C)  # (K, 2, n)
        # lifted error: y_12 = M12^{-1} (x - z_0 - M_rest y_rest)
        # eliminate the two most orthogonal generators (0 and m/2: 90 degrees apart for the
        # disk's polygon, the two axes for the box): the best-conditioned elimination
        pair = [0, m // 2] if m > 2 else [0, 1]
        rest = [j for j in range(m) if j not in pair]
        order = pair + rest
        cols = [2 * j + d for j in order for d in (0, 1)]
        M = F.lift_matrix[:, cols]
        M12inv = np.linalg.inv(M[:, 0:4])
        Y12x = M12inv
        Y12v = -M12inv @ (S_z0 + M[:, 4:] @ S_yr)
        self._Y12x, self._Y12v = Y12x, Y12v
        self._y_order = np.argsort(np.array(order))  # QP order -> generator order
        N, h = F.normals, (1.0 - ERROR_SHRINK) * F.offsets
        # (1 - eta) F_1 is still RPI iff (1 - eta) slack_n >= eta |n . g_1| on every facet
        if not F.invariance_slack > 2.0 * ERROR_SHRINK:
            raise SolverError(
                f"the error set's invariance slack {F.invariance_slack!r} is too small for "
                f"the QP's shrink {ERROR_SHRINK}: use a larger rpi_tol"
            )
        inf = math.inf
        rows: list[NDArray[np.float64]] = []
        bu: list[NDArray[np.float64]] = []
        bl: list[NDArray[np.float64]] = []
        ex: list[NDArray[np.float64]] = []
        groups: dict[str, list[int]] = {}
        count = 0

        def add(
            name: str,
            R_: NDArray[np.float64],
            up: NDArray[np.float64],
            lo: NDArray[np.float64],
            E: NDArray[np.float64] | None = None,
        ) -> None:
            nonlocal count
            rows.append(R_)
            bu.append(up)
            bl.append(lo)
            ex.append(np.zeros((R_.shape[0], 4)) if E is None else E)
            groups.setdefault(name, []).extend(range(count, count + R_.shape[0]))
            count += R_.shape[0]

        for j in range(2):
            E = -(N @ Y12x[2 * j : 2 * j + 2])  # row . var + (N Y12x) x in [-h, h]
            add("error", N @ Y12v[2 * j : 2 * j + 2], h.copy(), -h, E)
        for j in range(m - 2):
            add("error", N @ S_yr[2 * j : 2 * j + 2], h.copy(), -h)
        b_sec = self.sector_bounds
        for k in range(K + 1):
            add(
                "sector0" if k == 0 else "sector",
                self.A_sec @ Z[k][0:2],
                b_sec.copy(),
                np.full(b_sec.size, -inf),
            )
        disk = self.norm == "2"
        if disk:
            Cp = _polygon_rows(self.disk_sides)
            cos = math.cos(math.pi / self.disk_sides)
            vb = np.full(Cp.shape[0], self.velocity_room * cos)
            ab = np.full(Cp.shape[0], self.input_room * cos)
        else:
            Cp = np.eye(2)
            vb = np.full(2, self.velocity_room)
            ab = np.full(2, self.input_room)
        for k in range(K):  # z_K has velocity 0 by construction
            add("velocity0" if k == 0 else "velocity", Cp @ Z[k][2:4], vb.copy(), -vb)
        simple_up = np.full(n, inf)
        simple_lo = np.full(n, -inf)
        for l_ in range(K):
            if not disk and l_ < K - 1:
                sl = slice(4 + ny + 2 * l_, 6 + ny + 2 * l_)
                simple_up[sl] = ab
                simple_lo[sl] = -ab
            else:
                add("input", Cp @ C[l_], ab.copy(), -ab)
        G = np.vstack(rows)
        self._G = G
        self._bu0 = np.concatenate([simple_up, *bu])
        self._bl0 = np.concatenate([simple_lo, *bl])
        self._E = np.vstack([np.zeros((n, 4)), *ex])
        self._dep = np.flatnonzero(np.any(self._E != 0.0, axis=1))
        self._E_dep = self._E[self._dep]
        self._groups = {k: np.array(v) for k, v in groups.items()}
        # the room of each row (simple bounds first), of which ROW_TOL may be used up
        room = np.full(n + G.shape[0], self.eps)
        err = n + self._groups["error"]
        room[err] = ERROR_SHRINK * np.abs(self._bu0[err]) / (1.0 - ERROR_SHRINK)
        self._row_tol = ROW_TOL * np.maximum(room, 1e-300)
        # cost
        H = np.zeros((n, n))
        for k in range(K):
            H += Z[k].T @ self.Q @ Z[k] + C[k].T @ self.R @ C[k]
        H += Z[K].T @ self.P @ Z[K]
        scale = max(1.0, float(np.abs(H).max()))
        H += Y_WEIGHT * scale * (S_yr.T @ S_yr)
        H = 2.0 * H
        try:
            np.linalg.cholesky(H)
        except np.linalg.LinAlgError:
            raise ValidationError(
                "the weights Q, R, P leave the QP Hessian singular: use R positive definite "
                "or Q with a positive position and velocity weight"
            ) from None
        self._H = H
        self._f = np.zeros(n)
        self._bup = self._bu0.copy()
        self._blo = self._bl0.copy()

    # -- introspection ------------------------------------------------------------------
    @property
    def n_vars(self) -> int:
        """Number of QP variables."""
        return self._n

    @property
    def n_constraints(self) -> int:
        """Number of general (non-simple-bound) QP rows."""
        return int(self._G.shape[0])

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
        """``(H, f, A, bupper, blower, n_simple)`` of the QP at relative state ``x`` (DAQP form)."""
        bup, blo = self._bounds(_state(x, "relative state x", 4))
        return self._H.copy(), self._f.copy(), self._G.copy(), bup.copy(), blo.copy(), self._n

    def _bounds(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        shift = self._E_dep @ x
        self._bup[self._dep] = self._bu0[self._dep] + shift
        self._blo[self._dep] = self._bl0[self._dep] + shift
        return self._bup, self._blo

    @property
    def plan(self) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """The nominal plan ``(z_0..z_K (K+1, 4), c_0..c_{K-1} (K, 2))``, or None."""
        if self._plan_z0 is None or self._plan_c is None:
            return None
        A, B = _di_matrices()
        z = [self._plan_z0.copy()]
        for c in self._plan_c:
            z.append(A @ z[-1] + B @ c)
        return np.array(z), self._plan_c.copy()

    def tightened_state_set(self) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
        """``(A_sec, b, v_room)``: ``X_bar`` as used in the QP (including the margin)."""
        return self.A_sec.copy(), self.sector_bounds.copy(), self.velocity_room

    # -- solving --------------------------------------------------------------------------
    def _decode(
        self, var: NDArray[np.float64], x: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(z_0, c (K, 2), y (m, 2))`` from the QP variables at state ``x``."""
        z0 = var[0:4].copy()
        c = self._C_maps @ var
        y12 = self._Y12x @ x + self._Y12v @ var
        y = np.concatenate([y12, var[4 : 4 + self._ny]]).reshape(self._m, 2)
        return z0, c, y[self._y_order]

    def _rows_ok(
        self, var: NDArray[np.float64], bup: NDArray[np.float64], blo: NDArray[np.float64]
    ) -> bool:
        """Whether ``var`` keeps every bound and row within its share of room (``ROW_TOL``)."""
        n = self._n
        tol = self._row_tol
        if not (np.all(var <= bup[:n] + tol[:n]) and np.all(var >= blo[:n] - tol[:n])):
            return False
        r = self._G @ var
        return bool(np.all(r <= bup[n:] + tol[n:]) and np.all(r >= blo[n:] - tol[n:]))

    def _solve_with(self, backend: QPBackend, x: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """A verified solution of the QP at ``x``, or None (see :data:`ROW_TOL`)."""
        bup, blo = self._bounds(x)
        res = backend.solve(bup, blo)
        if res.optimal and res.y is not None and self._rows_ok(res.y, bup, blo):
            return res.y
        if backend is not self._backend:
            return None  # can_start's own workspaces: the QP's answer as it is
        self.rejected += 1
        backend.invalidate()  # the warm start may be what went wrong
        res = backend.solve(bup, blo)
        if res.optimal and res.y is not None and self._rows_ok(res.y, bup, blo):
            self.rescued += 1
            return res.y
        if self._rescuers is None:
            self._rescuers = []
            names = [(self.solver, tol) for tol in RESCUE_TOLS]
            if _solvers.FALLBACK_SOLVER is not None:
                names.append((_solvers.FALLBACK_SOLVER, PRIMAL_TOL))
            for name, tol in names:
                other = make_backend(name, tol)
                other.setup(self._H, self._f, self._G, self._n)
                self._rescuers.append(other)
        for other in self._rescuers:
            res = other.solve(bup, blo)
            if res.optimal and res.y is not None and self._rows_ok(res.y, bup, blo):
                self.rescued += 1
                return res.y
        var = self._solve_goldfarb_idnani(bup, blo)
        if var is not None and self._rows_ok(var, bup, blo):
            self.rescued += 1
            self.rescued_gi += 1
            return var
        return None

    def _solve_goldfarb_idnani(
        self, bup: NDArray[np.float64], blo: NDArray[np.float64]
    ) -> NDArray[np.float64] | None:
        """The QP's optimum by Goldfarb-Idnani (``quadprog``), or None (see :data:`GI_RESCUE`).

        Every finite bound becomes one row ``C' v >= b``; the answer is checked by the
        caller exactly as the other backends' are.
        """
        if _quadprog is None:
            return None
        n = self._n
        if self._gi_rows is None:
            self._gi_rows = np.vstack([np.eye(n), self._G])
        A = self._gi_rows
        up = np.isfinite(bup)
        lo = np.isfinite(blo)
        C = np.vstack([-A[up], A[lo]])
        b = np.concatenate([-bup[up], blo[lo]])
        try:
            sol = _quadprog.solve_qp(self._H, -self._f, C.T, b, 0)
        except ValueError:  # "constraints are inconsistent" or a singular step
            return None
        var = np.asarray(sol[0], dtype=np.float64)
        return var if var.shape == (n,) and bool(np.isfinite(var).all()) else None

    def _input(
        self, c0: NDArray[np.float64], z0: NDArray[np.float64], x: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """``a = c_0 + K (x - z_0)``, projected onto the acceleration set.

        The projection only removes the solver's rounding (``a`` is inside by
        construction, with room ``eps``); scalar arithmetic, as in the single-integrator
        tube, is much faster than array calls here.
        """
        k1, k2 = self._k
        s = (x - z0).tolist()
        a0 = float(c0[0]) + k1 * s[0] + k2 * s[2]
        a1 = float(c0[1]) + k1 * s[1] + k2 * s[3]
        r = self._a_max
        if self.norm == "2":
            n2 = a0 * a0 + a1 * a1
            if n2 > r * r:
                f = r / math.sqrt(n2)
                a0, a1 = a0 * f, a1 * f
        else:
            a0 = min(max(a0, -r), r)
            a1 = min(max(a1, -r), r)
        return np.array((a0, a1))

    def reset(self, x0: ArrayLike) -> DIStep:
        """Start at relative state ``x0 = (p - e, v)``: solve the first QP.

        Raises
        ------
        InfeasibleError
            If the tube cannot start at ``x0`` (the message is :meth:`can_start`'s reason).
        ValidationError
            If ``x0`` is not 4 finite numbers.
        """
        x = _state(x0, "relative state x0", 4)
        self._backend.invalidate()
        self._plan_z0 = self._plan_c = self._plan_x = None
        self.failures = 0
        var = self._solve_with(self._backend, x)
        if var is None:
            check = self.can_start(x[0:2], x[2:4])
            reason = check.reason or "the tube QP has no solution at this state"
            raise InfeasibleError(f"double-integrator tube cannot start: {reason}")
        return self._accept(var, x)

    def _accept(self, var: NDArray[np.float64], x: NDArray[np.float64]) -> DIStep:
        z0, c, y = self._decode(var, x)
        self._plan_z0, self._plan_c, self._plan_x = z0, c, x.copy()
        return DIStep(self._input(c[0], z0, x), z0, c[0].copy(), y, "qp", False)

    def inject_failures(self, count: int) -> None:
        """Make the next ``count`` solves fail (tests of the fallback)."""
        self._inject = int(count)

    def control(self, x: ArrayLike) -> DIStep:
        """The tube's acceleration at relative state ``x = (p - e, v)``.

        Raises
        ------
        UsageError
            Before :meth:`reset`.
        """
        if self._plan_z0 is None or self._plan_c is None or self._plan_x is None:
            raise UsageError("DITube.control called before reset")
        xv = _state(x, "relative state x", 4)
        var = self._solve_with(self._backend, xv)
        if self._inject > 0:
            self._inject -= 1
            self._backend.invalidate()
            var = None
        if var is not None:
            return self._accept(var, xv)
        self.failures += 1
        if np.array_equal(xv, self._plan_x):
            # no step has passed since the plan was made: it is valid here as it is
            z0, c = self._plan_z0, self._plan_c
            return DIStep(self._input(c[0], z0, xv), z0.copy(), c[0].copy(), None, "kept", True)
        A, B = _di_matrices()
        z0 = A @ self._plan_z0 + B @ self._plan_c[0]
        c = np.vstack([self._plan_c[1:], np.zeros((1, 2))])
        self._plan_z0, self._plan_c, self._plan_x = z0, c, xv.copy()
        return DIStep(self._input(c[0], z0, xv), z0.copy(), c[0].copy(), None, "shifted", True)

    # -- feasibility region -----------------------------------------------------------------
    def can_start(self, position: ArrayLike, velocity: ArrayLike = (0.0, 0.0)) -> StartCheck:
        """Whether a guardian at ``position`` (relative to the evader) can start, and why not.

        ``velocity`` is the guardian's own velocity.

        The test is exact: the tube QP has a feasible point at ``x = (position, velocity)``
        (solved on a fresh workspace, so the running tube is not disturbed). The reasons,
        checked in this order: not in the sector; faster than ``pursuer_speed``; too close
        to the apex or a ray for the tube *at this velocity* (no nominal ``z_0`` in
        ``X_bar`` with ``x - z_0`` in ``F``; reported as "speed" when the velocity alone
        rules it out, the guardian moving too close to ``pursuer_speed``); too fast toward
        the boundary (such a ``z_0``
        exists, but the nominal cannot stop inside ``X_bar`` within the horizon).
        """
        q = _state(position, "position", 2)
        v = _state(velocity, "velocity", 2)
        x = np.concatenate([q, v])
        side = self.A_sec @ q
        if np.any(side > 0.0):
            j = int(np.argmax(side))
            return StartCheck(
                False,
                f"position {q.tolist()} is outside the sector (row {j}: a.q = {side[j]:.6g} > 0)",
                "outside",
            )
        speed = float(self.speed_set.norm_of(v))
        if speed > self.speed_set.radius:
            return StartCheck(
                False,
                f"velocity {v.tolist()} has norm {speed:.6g} > pursuer_speed="
                f"{self.speed_set.radius!r}",
                "speed",
            )
        if "full" not in self._checkers:
            backend = make_backend(self.solver, PRIMAL_TOL)
            backend.setup(self._H, self._f, self._G, self._n)
            self._checkers["full"] = (backend, np.arange(0))
        if self._solve_with(self._checkers["full"][0], x) is not None:
            return StartCheck(True, "", "ok")
        dist = -side
        reach = -self.sector_bounds
        if not self._static_feasible(x, sector=False):
            return StartCheck(
                False,
                f"velocity {v.tolist()} (norm {speed:.6g}) is too close to pursuer_speed="
                f"{self.speed_set.radius!r} for the tube: the nominal velocity must stay "
                f"within {self.velocity_room:.6g} and the error within "
                f"{self.error_set.velocity_extent:.6g}",
                "speed",
            )
        if not self._static_feasible(x, sector=True):
            return StartCheck(
                False,
                f"too close to the sector's boundary for the tube at velocity "
                f"{v.tolist()}: distances to the boundary lines {np.round(dist, 6).tolist()}, "
                f"distance to the apex {float(np.linalg.norm(q)):.6g}; the tube reaches "
                f"{np.round(reach, 6).tolist()} beyond its nominal position",
                "boundary",
            )
        moving = bool(np.any(v != 0.0))
        return StartCheck(
            False,
            (
                f"too fast toward the boundary: with velocity {v.tolist()} the nominal "
                f"cannot stop inside the tightened sector within the horizon K={self.K}"
                if moving
                else f"at rest, the nominal cannot reach the tightened sector and stop there "
                f"within the horizon K={self.K} (too little acceleration for the distance)"
            )
            + f" (distances to the boundary lines {np.round(dist, 6).tolist()})",
            "braking",
        )

    def _static_feasible(self, x: NDArray[np.float64], sector: bool) -> bool:
        """Whether some ``z_0`` in ``X_bar`` has ``x - z_0`` in ``F`` (no dynamics).

        With ``sector=False`` only the velocity part of ``X_bar`` is imposed.
        """
        name = "static-sector" if sector else "static-velocity"
        nv = 4 + self._ny
        if name not in self._checkers:
            groups = ["error", "velocity0", *(["sector0"] if sector else [])]
            rows = np.concatenate([self._groups[g] for g in groups])
            backend = make_backend(self.solver, PRIMAL_TOL)
            backend.setup(np.eye(nv), np.zeros(nv), self._G[rows][:, 0:nv].copy(), nv)
            self._checkers[name] = (backend, rows)
        backend, rows = self._checkers[name]
        bup, blo = self._bounds(x)
        res = backend.solve(
            np.concatenate([np.full(nv, math.inf), bup[self._n + rows]]),
            np.concatenate([np.full(nv, -math.inf), blo[self._n + rows]]),
        )
        return bool(res.optimal)
