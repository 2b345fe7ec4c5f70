"""Tightened sets of the tube (Sec. IV-B-2): the only place where safe-side choices live.

Relative dynamics, eq. (rt_system): ``x(t+1) = x(t) + u(t) + w(t)``, ``u in U``,
``w = -u_e in W``. With the control law ``u = v + z - x`` (eq. rtmpc_ctrl_law) the error
``s = x - z`` obeys ``s(t+1) = w(t)``, so the invariant set is ``S = W`` (Sec. IV-B-1), and
the nominal system ``z(t+1) = z(t) + v(t)`` must satisfy

* ``z in X_bar = X (-) S`` with ``X = {x : A x <= 0}`` the guardian's sector, and
* ``v in U_bar = U (-) S``.

Safe-side choices made here (each keeps the guarantee, at a stated cost):

* **Margin** ``eps = TUBE_MARGIN * u_e``: the error set is enlarged by ``eps`` and the state
  and input sets are tightened by ``eps`` (see :mod:`encircle.tube.controller` for why this
  makes the shifted plan *strictly* feasible in floating point).
* **Mode.** With ``room = u_p - R_S > eps`` (``R_S`` the radius of the enlarged ``S`` in
  the game's norm: ``u_e + eps`` in the box norm, the circumradius of its polygon in the
  disk norm) the nominal input has room ("slack" mode); otherwise ``v == 0`` ("hold" mode,
  the Remark of Sec. IV-B with ``u_p = u_e``) and the exact error set is used.
* **Euclidean norm.** Disks are replaced by regular polygons with ``sides`` sides on the
  safe side: ``S (+) eps*B`` by the polygon *circumscribed* about its disk (so the true set
  is inside), ``U_bar`` by the polygon *inscribed* in the disk of radius ``room``, and in
  hold mode the error set by the polygon inscribed in ``W`` (so ``u = z_0 - x`` is a valid
  input). ``X_bar`` needs no polygon: it is exact through the support function of ``W``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from encircle.sets import InputSet

__all__ = [
    "TUBE_MARGIN",
    "Mode",
    "TubeSets",
    "tube_sets",
    "tightened_halfplanes",
    "error_set_polygon",
    "input_set_polygon",
    "FirstStepSets",
    "first_step_sets",
    "polygon_offset",
]

#: Margin of the tube constraints, relative to the evader's speed bound: 1e-7 * u_e.
#: Rounding at positions of size 1e3 * u_e is ~1e-13 * u_e and the solver's primal
#: tolerance is 1e-10, both far below it; it costs the pursuer 1e-7 of the evader's step.
TUBE_MARGIN = 1e-7

Mode = Literal["slack", "hold"]


@dataclass(frozen=True)
class TubeSets:
    """The scalar data of the tightened sets of one tube.

    Attributes
    ----------
    eps : float
        The absolute margin ``TUBE_MARGIN * u_e`` (see the module docstring).
    error_radius : float
        Radius ``R_S`` of the enlarged error set ``S (+) eps*B`` in the game's norm: the
        half-width ``u_e + eps`` of the box in the box norm, the circumradius
        ``(u_e + eps) / cos(pi / sides)`` of its polygon in the disk norm.
    room : float
        ``u_p - R_S``: radius of the room left for the nominal input ``v``.
    mode : {"slack", "hold"}
        "slack" when ``room > eps``, else "hold" (``v == 0``).
    """

    eps: float
    error_radius: float
    room: float
    mode: Mode


def tube_sets(U: InputSet, W: InputSet, sides: int, margin: float = TUBE_MARGIN) -> TubeSets:
    """The margin, the error set's radius, the input room and the mode of a tube."""
    eps = margin * max(W.radius, 1e-12 * max(U.radius, 1.0))
    disk = U.norm == "2"
    r_s = (W.radius + eps) / math.cos(math.pi / sides) if disk else W.radius + eps
    room = U.radius - r_s
    return TubeSets(eps=eps, error_radius=r_s, room=room, mode="slack" if room > eps else "hold")


def tightened_halfplanes(
    A: NDArray[np.float64], W: InputSet, extra: float = 0.0
) -> NDArray[np.float64]:
    """Right-hand sides ``b`` with ``{z : A z <= b} = {x : A x <= 0} (-) (W (+) extra*B)``.

    Exact Pontryagin difference of a polyhedral cone and a symmetric convex set through the
    support function: ``b_i = -(h_W(a_i) + extra * ||a_i||_*)``, ``B`` the unit ball of
    ``W``'s norm. This is ``X_bar`` of Sec. IV-B-2 (with ``extra = 0``); it needs only the
    true ``W`` (not its polygonal stand-in) because the state guarantee is
    ``x(t+1) = z_1 + w`` with ``w in W``.
    """
    return -(W.support(A) + extra * W.dual_norm_of(A))


def error_set_polygon(
    W: InputSet, sides: int, eps: float, slack: bool
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(C, d)`` with the error constraint ``C (x - z_0) <= d`` of the disk norm.

    Slack mode: the polygon circumscribed about the disk of radius ``u_e + eps`` (contains
    ``S (+) eps*B``). Hold mode: the polygon inscribed in ``W`` (inside ``W``, so the input
    ``z_0 - x`` is valid).
    """
    if slack:
        C, _ = W.halfplanes_outer(sides)
        return C, np.full(sides, W.radius + eps)
    C, d = W.halfplanes_inner(sides)
    return C, d


def input_set_polygon(room: float, sides: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(C, d)`` of ``U_bar`` in the disk norm: the polygon inscribed in radius ``room``."""
    C, d = InputSet(room, "2").halfplanes_inner(sides)
    return C, d


# -- the first-step formulation, with margins and bounded noise -----------------------------


@dataclass(frozen=True)
class FirstStepSets:
    """The scalar data of a first-step tube (:mod:`encircle.tube.controller`).

    With a guardian's measured relative state ``x_hat = x + n`` (``n`` in ``N``, the sum of
    the errors on its own and on the evader's observed position, so ``N = 2 nu_p B``), the
    applied input ``u + d`` (``d`` in ``D = nu_u B``) and the evader's ``w`` in ``W``:

    * ``x(t+1) = x_hat + u - n + d + w``; with ``u = z_1 - x_hat`` the *true* error
      ``x(t+1) - z_1 = d + w - n`` lies in ``S_true = W (+) D (+) N`` (radius
      ``r_true = u_e + nu_u + 2 nu_p``), so ``z_1 in X (-) S_true`` keeps ``x(t+1)`` in ``X``;
    * the *measured* error ``x_hat(t+1) - z_1`` lies in ``S_meas = S_true (+) N`` (radius
      ``r_meas = u_e + nu_u + 4 nu_p``), which the nominal inputs must be able to cancel:
      ``U_bar = U_in (-) S_meas``.

    Attributes
    ----------
    eps : float
        Margin against rounding (enlarges ``S_true``, tightens ``U_bar``).
    r_true, r_meas : float
        Radii of ``S_true`` and ``S_meas`` in the scenario's norm, without ``eps``.
    room : float
        Offset of ``U_bar``'s faces (box: its radius): ``u_in - r_meas - eps`` with
        ``u_in`` the inradius of ``U_in`` (``u_p`` for the box, ``u_p cos(pi/sides)`` for
        the inscribed polygon of the disk).
    mode : {"slack", "hold"}
        "slack" when ``room > eps``: the plan has nominal inputs; else "hold".
    """

    eps: float
    r_true: float
    r_meas: float
    room: float
    mode: Mode


def first_step_sets(
    U: InputSet,
    W: InputSet,
    sides: int,
    margin: float = TUBE_MARGIN,
    position_noise: float = 0.0,
    input_noise: float = 0.0,
) -> FirstStepSets:
    """The margin, disturbance radii, input room and mode of a first-step tube."""
    eps = margin * max(W.radius, 1e-12 * max(U.radius, 1.0))
    r_true = W.radius + input_noise + 2.0 * position_noise
    r_meas = W.radius + input_noise + 4.0 * position_noise
    u_in = U.radius * math.cos(math.pi / sides) if U.norm == "2" else U.radius
    room = u_in - r_meas - eps
    return FirstStepSets(eps, r_true, r_meas, room, "slack" if room > eps else "hold")


def polygon_offset(offset: float, sides: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(C, d)`` of the regular polygon with the normals of :func:`input_set_polygon`.

    ``{v : C v <= offset}``: the Pontryagin difference of two polygons with the same
    normals subtracts their offsets, so ``U_in (-) (circumscribed polygon of S_meas)`` is
    this polygon with ``offset = u_in - r_meas``.
    """
    C, _ = InputSet(1.0, "2").halfplanes_inner(sides)
    return C, np.full(sides, offset)
