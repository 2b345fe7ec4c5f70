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
raised by the solver, an injected failure) falls back to the same candidates (shifted
plan, or held nominal) and is counted in :attr:`SectorTube.failures`. A plan is shifted
only if time has passed since it was computed: a failure at the very state the plan was
computed (or last used) for, such as the first step after :meth:`SectorTube.reset`, keeps
the plan as it is, which is valid there.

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

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle.errors import InfeasibleError, UsageError, ValidationError
from encircle.scenario import Limits, TubeSettings
from encircle.tube.explicit import DOMAIN_STEPS, PRIMAL_TOL, LawCache
from encircle.tube.qp import ParametricQP, build_qp
from encircle.tube.sets import TUBE_MARGIN, Mode, tightened_halfplanes, tube_sets
from encircle.tube.solvers import DEFAULT_SOLVER, make_backend

__all__ = ["MAX_LAWS", "TubeStep", "SectorTube"]

_ZERO2 = np.zeros(2)
_ZERO2.setflags(write=False)

#: DAQP primal feasibility tolerance for the tube QP (DAQP's default, 1e-6, is above the
#: margin and would let the solution violate the tightened sets by more than it). The
#: explicit laws' certificate uses the same tolerance.
_PRIMAL_TOL = PRIMAL_TOL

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


def _readonly(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a.setflags(write=False)
    return a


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


class SectorTube:
    """Tube MPC for one guardian in one sector: eq. (TMPCOp) plus eq. (rtmpc_ctrl_law).

    Parameters
    ----------
    A : array_like, shape (2, 2)
        The sector as the cone ``{x : A x <= 0}`` (unit rows).
    limits : Limits
        The input sets ``U`` (pursuer) and ``W`` (evader); both in the same norm.
    settings : TubeSettings
        Horizon and weights of eq. (TMPCOp).
    margin : float, optional
        Relative margin ``eps / u_e`` (default :data:`TUBE_MARGIN`).
    max_laws : int, optional
        Capacity of the explicit-law cache (default :data:`MAX_LAWS`); 0 solves every
        step with the QP backend (the warm-started solver path alone).
    solver : str, optional
        Registered QP backend (:data:`encircle.tube.solvers.SOLVERS`), default ``"daqp"``.

    Raises
    ------
    ValidationError
        If ``u_p < u_e`` (then ``U (-) W`` is empty, the Remark of Sec. IV-B).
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
    ) -> None:
        try:
            self.A = np.array(A, dtype=float)
        except (TypeError, ValueError, OverflowError):
            self.A = np.full((0,), np.nan)
        if self.A.shape != (2, 2) or not np.all(np.isfinite(self.A)):
            raise ValidationError(
                f"sector halfplanes A must be a finite 2x2 array, got {_short(A)}"
            )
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
        # the tightened sets' scalars: margin, error-set radius, room for v, mode
        self.sets = ts = tube_sets(U, W, sides, margin)
        self.eps = eps = ts.eps
        disk = U.norm == "2"
        room = ts.room
        self.mode: Mode = ts.mode
        self.failures = 0
        self.holds = 0
        self._inject_failures = 0
        self._slack = slack = self.mode == "slack"
        self._u_radius = float(U.radius)
        QRP = np.stack([np.asarray(m, dtype=float) for m in (settings.Q, settings.R, settings.P)])
        self._qp = qp = build_qp(
            self.A.tobytes(),
            float(U.radius),
            float(W.radius),
            U.norm,
            K,
            QRP.tobytes(),
            sides,
            eps,
            room,
            slack,
        )
        self.n_vars = n = qp.n_vars
        self._disk = disk
        # writable copies for DAQP (its setup takes writable buffers; it does not modify them)
        self._H, self._f, self._Amat = qp.H.copy(), qp.f.copy(), qp.G[n:].copy()
        self._n_simple = n
        # working bound vectors, updated in place at the x-dependent entries only
        self._bup = qp.bu0.copy()
        self._blo = qp.bl0.copy()
        self._err_r = W.radius + (eps if slack else 0.0)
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
        # the plan as the condensed QP variable y = (z_0, v_0, ..., v_{K-1}) (slack) or z_0;
        # after a law hit it is `_pending` (law, x0, x1) and only its head y[0:4] is known
        self._y: NDArray[np.float64] | None = None
        self._pending: tuple[int, float, float] | None = None
        self._head: list[float] = []
        # the state at which the current plan was computed or last used
        self._plan_x: tuple[float, float] | None = None
        #: Half-width of the box of states on which explicit laws are used (DAQP outside).
        self.law_domain = DOMAIN_STEPS * float(U.radius) if U.radius > 0 else DOMAIN_STEPS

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
            sector's apex, i.e. to the evader, for the guarantee to start).
        ValidationError
            If ``x0`` is not two finite numbers.
        """
        self._backend.invalidate()
        self._y = None
        self._pending = None
        self._plan_x = None
        self.failures = self.holds = 0
        self._laws = LawCache(self._qp, self._max_laws, self.law_domain) if self._max_laws else None
        x = _as_state(x0, "x0")
        if not self._solve(x):
            raise InfeasibleError(
                f"tube QP infeasible at x0={x.tolist()}: the guardian is too "
                f"close to the apex of its sector (the evader) for the tube to start"
            )
        return self._step(x, "qp", False)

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
                # y[0:4] of the law, as LawCache.head computes it (inlined: the hot path)
                self._head = h = [a * x0 + b * x1 + c for a, b, c in laws.heads[j]]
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
        if self._slack:
            u0 = h[2] + h[0] - x0
            u1 = h[3] + h[1] - x1
        else:
            u0 = 0.0 + h[0] - x0
            u1 = 0.0 + h[1] - x1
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

    def _solve(self, x: NDArray[np.float64]) -> bool:
        """Solve at ``x`` with the QP backend; on success store the plan and return True."""
        bup, blo = self._bounds(x)
        res = self._backend.solve(bup, blo)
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
        # a hold-mode QP reported empty is the designed hold, not a failure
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
        """The current nominal plan ``(z_0..z_K, v_0..v_{K-1})``, or None before reset."""
        if self._y is None:
            return None
        y = self._plan_y()
        z0 = y[0:2]
        slack = self.mode == "slack"
        v = y[2:].reshape(self.K, 2) if slack else np.zeros((self.K, 2))
        z = z0 + np.vstack([np.zeros((1, 2)), np.cumsum(v, axis=0)])
        return z, v.copy()

    def tightened_state_set(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(A, b)`` of ``X_bar`` as used in the QP (including the margin)."""
        return self.A.copy(), tightened_halfplanes(self.A, self.W, self.eps)
