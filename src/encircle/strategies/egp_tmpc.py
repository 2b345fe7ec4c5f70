"""Algorithm 2: EGP at t = 0, one tube-MPC guardian per sector, Direct Charge chasers.

At ``t = 0`` the team computes an encirclement guaranteed partition with ``sectors``
sectors (Algorithm 1, :func:`encircle.partition.find_egp`), which also picks one pursuer
per sector, the **guardian**. Each guardian runs the tube MPC of its sector
(:class:`encircle.tube.SectorTube`) on its own relative position ``p^i - e`` only (the
decentralised implementation of Sec. IV-C: the team communicates only at ``t = 0``). Every
other pursuer is a **chaser** and uses Direct Charge. Since each guardian stays in its
closed sector for every evader input, Theorem 1 keeps the evader in the closed hull of the
guardians, hence of all pursuers, at every step.

Guardian rule (the option guardian_rule)
----------------------------------------
Algorithm 2 picks, inside its loop (every step), "the pursuer farthest from the origin"
(the evader) of each sector ``P_i`` as the one that solves the sector's QP. Taken
literally, a switch can hand a sector to a pursuer whose tube QP is infeasible (a chaser
that has drifted next to a boundary ray near the evader, or one that sits in the sector
only by the half-open convention), and the new guardian's plan is not the shifted plan that
recursive feasibility is about. Two rules:

``"fixed"`` (the default of ``egp-tmpc`` and ``egp-tmpc-paper``)
    **The guardians of t = 0 keep their sectors for the whole game**: each sector's
    pursuer of Algorithm 1's subset (eq. (ERPQP) separates exactly those), or, when its
    tube cannot start, another pursuer of the sector (first-step formulation only). Each
    guardian's tube is recursively feasible, so the guarantee holds at every step without
    any further communication (the decentralised implementation of Sec. IV-C), and chasers
    never take over a sector.
``"farthest"`` (Algorithm 2 as written)
    At ``t = 0`` (the next farthest when a tube cannot start there, for both formulations)
    and at every step, each sector goes to the pursuer of that sector (by the
    partition's half-open convention, :meth:`~encircle.partition.AnglePartition.sector_of`)
    farthest from the evader, other sectors' guardians excluded, ties to the current
    guardian and then the lower index. A switch is **verified**: the new guardian's tube
    is built for the sector and must start from the new guardian's current state
    (:meth:`~encircle.tube.SectorTube.reset`), else the current guardian keeps the sector
    (counted in ``info()["handovers_refused"]``). An adopted tube is recursively feasible
    from its start, so every sector has, at every step, a guardian whose tube keeps it in
    its closed sector for every evader input: Theorem 1 holds as with ``"fixed"``. The old
    guardian becomes a chaser. Not combined with an online re-partition or a margin budget
    (both hand sectors over in their own way: ``"auto"`` resolves to none of them), and
    not with several evaders (:mod:`encircle.teams`).

Guided inputs (``guidance``)
----------------------------
The tube QP's cost ``||z||_Q`` makes a guardian pursue the evader's *current* position:
its bearing turns until it rides a ray of its sector, where it must match the evader's
speed along the ray (closing at ``sqrt(u_p^2 - u_e^2)`` in the disk norm, not at all at
``u_p = u_e``). The guarantee does not need that cost: *any* input of the tube's
one-step set ``F(x) = {u in U_in : A (x + u) <= b_bar}`` is the first input of a feasible
plan ``(x + u, 0, ..., 0)``, keeps ``x(t+1)`` in the closed sector for every evader input,
and leaves ``F(x(t+1))`` non-empty (it contains ``-w``): proof in
:meth:`encircle.tube.SectorTube.guided_xy` (Lemma 1 of ``docs/capture.md``: the paper has
no lemmas, and the Lemmas 1 and 2 cited in this module are that page's; it holds with the
true disk ``U`` in place of its inscribed polygon ``U_in``, which the disk norm's guided
steps use,
:attr:`~encircle.tube.SectorTube.exact_guided_disk`). So the guardians play the input of
``F(x)`` nearest to a guidance input, and the chasers the guidance input itself. Theorem 1
then holds at every step exactly as above. The laws (``guidance``):

``"blend"`` (the disk norm's default)
    the unit bisector of the Voronoi-partition input
    (:class:`~encircle.strategies.VoronoiPartition`, computed in the evader-centred frame in
    units of ``u_e``) and of parallel navigation on the evader's mean step over the last
    :data:`HEADING_WINDOW` steps (:func:`intercept_input`), at full speed: Voronoi closes
    the evader's cell, parallel navigation closes on its heading. Its length is the
    shorter of the two inputs' lengths in ``U``'s own norm (Euclidean in the disk norm;
    ``max |.|`` in the box norm, where a Euclidean length would put diagonal bisectors
    outside the box), so every blend input lies in ``U`` (:func:`_blend`);
``"voronoi"``, ``"intercept"`` (the default at ``u_p = u_e``), ``"pursuit"``
    one of the two alone, or Direct Charge;
``"intercept-voronoi"``, ``"voronoi-intercept"``
    guardians on the first, chasers on the second;
``"none"`` (the box norm's default)
    the tube QP's own input for guardians and Direct Charge for chasers.

At ``u_p = u_e`` the same argument holds with ``S = W`` (hold mode); see
``docs/capture.md`` for what is and is not guaranteed there.

Online re-partition (``repartition``)
-------------------------------------
The partition of ``t = 0`` may be replaced during the game, for the same guardians, only
after verifying Theorem 1 and that every guardian's tube starts from its current state for
its new sector (:meth:`EGPTubeMPC._handover`): each guardian is then in its closed sector of
the new partition at the next step for every evader input, and recursively feasible from
there (Lemma 2 of ``docs/capture.md``), so Theorem 1 keeps encirclement exactly as with the
partition of ``t = 0``; when the check fails the partition in force continues (recursively
feasible). The rules:

``"guidance"`` (the default wherever a guidance law is in force, :meth:`_repartition_to`)
    each step, the partition whose tightened sectors hold the guardians' guidance targets
    ``x + g`` best (:func:`encircle.partition.target_partition`, an LP over the boundary
    angles): a fixed partition makes a guardian's target cross a ray whenever the evader
    runs near it, and the projection then costs speed; a partition that follows the targets
    lets the guardians play their guidance exactly in most steps (measured: on
    near-degenerate disk starts, the share of guardian steps whose input differs from the
    guidance by more than ``0.1 u_e`` fell from 31% to 4%);
``"heading"``, ``"centred"``
    move a boundary ray off the evader's heading, or re-centre the rays between the
    guardians when one comes near a ray (:meth:`_repartition`);
``"none"`` (the box norm's default) and ``"auto"``
    keep the partition of ``t = 0``; ``"auto"`` (default) is ``"guidance"`` when a guidance
    law is in force, else ``"none"``.

Margin budget at equal speeds (``margin_budget``)
-------------------------------------------------
At ``u_p = u_e`` a tube of closed sectors may spend the whole hull margin of the start in one
step, and from a margin of 0 no strategy captures an evader that runs straight out through
the hull edge it sits on (Theorem D of ``docs/capture.md``: the two pursuers of that edge
must copy its input for ever, everybody else is behind). Trading lead for sideways progress
needs margin, and a flanking guardian that closes a sideways gap ``D`` over ``T`` steps loses
at least ``D^2 / (2 u_e T)`` of lead (Lemma D). So at ``u_p = u_e`` in the disk norm
(``"auto"``) the tubes keep a margin that shrinks on a schedule instead of at once:

    delta(t) = delta_user + beta_0 tau / (tau + t),

``beta_0`` a share (:data:`MARGIN_BUDGET_FRACTION`, or the float given) of the start's spare
hull margin (``"auto"``: only in the disk norm, and of at most :data:`MARGIN_BUDGET_CAP`
``u_e`` of it, a margin the tube could spend in one or two steps; a larger budget measurably
held the guardians back on wide starts, and in the box norm, where a runner off the box's
corners can be chased sideways without losing lead, a budget only held them back), and
``tau = D^2 / (8 beta_0)`` from the nearest guardian's distance ``D`` beyond the capture
radius (:meth:`EGPTubeMPC._start_budget`). Each step the tubes are handed the four shifted
rows of ``delta(t)`` (below) through guided-only copies (:meth:`EGPTubeMPC._spend_margin`).

*Claim.* Every step ``t + 1`` has the evader at distance at least ``delta(t) > 0`` inside the
guardians' hull, for every evader input sequence. *Proof.* ``delta`` never increases, so the
tightened set of step ``t`` contains that of step ``t - 1``; by Lemma 1 the one-step set of
the new rows contains ``-w(t-1)`` (it is checked, and if rounding empties it the tubes of
the larger margin continue), and the margin claim below holds with ``delta(t)``. A
re-partition is adopted only if every guardian's one-step set for ``delta(t)`` is non-empty
(Lemma 2). ∎ The margin never reaches 0, so the stall of Theorem D never arises; and
``sum_t sqrt(2 (delta(t) - delta(t+1)))`` diverges (like ``sqrt(2 beta_0 tau) ln(1 + t/tau)``),
so the sideways progress it pays for is unbounded. Measured on the equal-speed campaign
(``docs/capture.md`` §3): every straight and widest-gap game captured.

Encirclement margin (``limits.encirclement_margin = delta > 0``)
-----------------------------------------------------------------
*Claim.* If every guardian ``m`` satisfies ``a . x_m <= -delta`` for the four unit normals
``a`` of the rays bounding the two convex cones ``C_{m-1} = P_{m-1} u P_m`` and
``C_m = P_m u P_{m+1}`` (its own two rays, the start ray of sector ``m-1`` and the end ray
of sector ``m+1``), then the evader is at Euclidean distance at least ``delta`` from the
boundary of the guardians' hull, hence of all pursuers' hull.

*Proof.* Theorem 1 (``theta_m + theta_{m+1} <= pi``) makes each ``C_m`` a convex cone with
apex at the evader, the intersection of the two half-planes of its bounding rays. The
constraints say ``x_m`` and ``x_{m+1}`` both lie in the erosion ``C_m (-) delta B`` (the
half-planes shifted by ``delta``), a convex set, so the polygon edge ``[x_m, x_{m+1}]`` lies
in it too. Every point ``y`` of that erosion has ``y + delta B`` inside ``C_m``; the apex
(the evader) is on the boundary of ``C_m``, so ``|y| >= delta``: every edge of the polygon
``x_0 .. x_{M-1}`` is at distance ``>= delta`` from the evader. The polygon contains the
evader (Theorem 1, closed sectors), so the disk ``delta B`` around the evader is inside
the polygon, which is inside the hull of the guardians. QED.

The tube of guardian ``m`` therefore holds it in ``X^delta = {x : A x <= -delta}`` with the
four rows (:class:`~encircle.tube.controller.SectorTube` with ``offsets``); at ``t = 0``
the start must allow it (the hull margin of the guardians at least ``delta`` and each tube
able to reach its tightened set), otherwise :meth:`EGPTubeMPC.reset` refuses with the
largest margin it can certify for this start.

Noise
-----
With ``position_noise = nu_p`` and ``input_noise = nu_u`` the tubes use the enlarged sets of
:func:`encircle.tube.sets.first_step_sets` (true error ``W + D + 2N``, measured error
``W + D + 4N``); the guarantee above holds for the *true* positions.
"""

from __future__ import annotations

import itertools
import math
import warnings
from typing import Any, NoReturn

import numpy as np
from numpy.typing import NDArray

from encircle._validate import as_int
from encircle.errors import (
    GuaranteeWarning,
    InfeasibleError,
    NoEGPError,
    NotEncircledError,
    UsageError,
    ValidationError,
)
from encircle.geometry import angles, hull_margin
from encircle.observation import Observation, checked_observation
from encircle.partition import (
    EGP,
    AnglePartition,
    centred_partition,
    find_egp,
    heading_partition,
    target_partition,
)
from encircle.scenario import Limits, TubeSettings, as_tube_settings
from encircle.sets import InputSet
from encircle.strategies.base import PursuitStrategy, check_observation, check_reset
from encircle.strategies.direct_charge import direct_charge_inputs
from encircle.tube import TUBE_MARGIN, SectorTube
from encircle.tube.controller import FORMULATIONS, Formulation
from encircle.tube.sets import tube_sets

__all__ = [
    "GUARDIAN_RULES",
    "EGPTubeMPC",
    "GUIDANCES",
    "MARGIN_BUDGETS",
    "MARGIN_BUDGET_CAP",
    "MARGIN_BUDGET_FRACTION",
    "PARTITIONS",
    "REPARTITION_CLEARANCE",
    "REPARTITIONS",
    "REPARTITION_TRIGGER",
    "intercept_input",
]

#: Largest tube margin, in units of the evader's step, that the rounding of the positions may
#: force (beyond it a game is refused: double precision cannot keep the guarantee there).
MAX_RELATIVE_MARGIN = 1e-3

#: Boundary rules of the EGP: the paper's QP, or the same guardians centred (max clearance).
PARTITIONS: tuple[str, ...] = ("centred", "paper")

#: Guardian rules (see the module docstring): the guardians of ``t = 0`` for the whole game,
#: or Algorithm 2's farthest pursuer of each sector, re-picked every step (verified).
GUARDIAN_RULES: tuple[str, ...] = ("fixed", "farthest")

#: Steps over which the evader's mean velocity is its predicted step (guidance).
HEADING_WINDOW = 5

#: Guidance of the pursuers (see :class:`EGPTubeMPC`).
GUIDANCES: tuple[str, ...] = (
    "auto",
    "voronoi",
    "intercept",
    "pursuit",
    "intercept-voronoi",
    "voronoi-intercept",
    "blend",
    "none",
)

#: Margin budgets (see the module docstring): ``"auto"`` spends one at ``u_p = u_e`` only.
MARGIN_BUDGETS: tuple[str, ...] = ("auto", "none")

#: Share of the start's hull margin that ``margin_budget="auto"`` budgets (measured on the
#: equal-speed campaign, ``docs/capture.md`` §3).
MARGIN_BUDGET_FRACTION = 0.9

#: ``margin_budget="auto"`` budgets only disk-norm starts whose spare hull margin is below
#: this many ``u_e``: the tube can spend such a margin in one step (Theorem D's stall
#: follows), while a budget on a wider start only holds the guardians back (measured on the
#: ``margin_budget="auto"`` budgets a share of at most this many ``u_e`` of the start's spare
#: margin: the tube can spend that much in one or two steps (Theorem D's stall follows),
#: while a larger budget on a wide start only holds the guardians back (measured on the
#: equal-speed campaigns, ``docs/capture.md`` §3).
MARGIN_BUDGET_CAP = 1.0

#: Online re-partition rules (see the module docstring).
REPARTITIONS: tuple[str, ...] = ("auto", "none", "heading", "centred", "guidance")

#: Re-partition (``repartition="heading"``) when the evader's last step points within this angle
#: (radians) of a boundary ray of the partition in force.
REPARTITION_TRIGGER = math.pi / 12

#: Heading clearance sought by the re-partition LP (:func:`encircle.partition.
#: heading_partition`).
REPARTITION_CLEARANCE = math.pi / 6

#: Up to this many chasers, Direct Charge is evaluated on floats (:func:`_toward`, ~1 us
#: per chaser); beyond, on arrays (:func:`~encircle.strategies.direct_charge.
#: direct_charge_inputs`, ~15 us for one pursuer or a hundred).
_SCALAR_CHASERS = 16


_EMPTY = np.zeros(0)
_ORIGIN2 = np.zeros(2)
_ORIGIN2.setflags(write=False)


def tube_settings(tube: Any) -> TubeSettings:
    """The ``tube`` option of the tube strategies as :class:`~encircle.scenario.TubeSettings`.

    ``None`` gives the defaults; anything else is checked as a scenario's ``[tube]`` table
    is (:func:`encircle.scenario.as_tube_settings`, the same messages).

    Raises
    ------
    ValidationError
        (:class:`~encircle.errors.ScenarioError`) ``tube`` is not None, a TubeSettings nor
        a mapping (``tube must be a TubeSettings or a table, got 3 (int)``), or names
        unknown fields (``tube: unknown field(s) ['hz']; known fields are [...]``), or a
        field value is invalid.
    """
    return TubeSettings() if tube is None else as_tube_settings(tube)


def _toward(U: InputSet, d0: float, d1: float) -> tuple[float, float]:
    """``U.toward((d0, d1))`` on floats: the same operations, so the same bits.

    :meth:`~encircle.sets.InputSet.toward` returns the offset itself if it fits in ``U``,
    else :meth:`~encircle.sets.InputSet.full_speed` of it: the offset divided by its
    largest coordinate, then scaled by ``radius / norm`` of that unit vector. The norms
    are ``max |.|`` (box) and ``numpy.hypot`` (disk), exactly as there.
    """
    if not (math.isfinite(d0) and math.isfinite(d1)):
        t = U.toward(np.array([d0, d1]))
        return float(t[0]), float(t[1])
    r = U.radius
    a0, a1 = abs(d0), abs(d1)
    m = a0 if a0 >= a1 else a1
    box = U.norm == "inf"
    n = m if box else float(np.hypot(d0, d1))
    if n <= r:
        return d0, d1
    v0, v1 = d0 / m, d1 / m
    if box:
        b0, b1 = abs(v0), abs(v1)
        nu = b0 if b0 >= b1 else b1
    else:
        nu = float(np.hypot(v0, v1))
    f = r / nu
    return v0 * f, v1 * f


def intercept_input(
    x0: float, x1: float, w0: float, w1: float, radius: float, box: bool
) -> tuple[float, float]:
    """Parallel navigation: the input that closes fastest on a constant-velocity target.

    ``x = p - e`` is the pursuer relative to the evader and ``w`` the evader's predicted
    step. The input ``u = w - lam * x/|x|`` keeps the bearing ``x/|x|`` if the evader
    does step by ``w`` (``x(t+1) = (|x| - lam) x/|x|``), with the largest ``lam`` such
    that ``||u|| <= radius`` (disk: ``lam = c + sqrt(c^2 + r^2 - |w|^2)``, ``c = x_hat.w``;
    box: ``lam = min_j (r + sign(x_hat_j) w_j) / |x_hat_j|``), capped at ``|x|`` (aim at
    the predicted position, no overshoot). Against a straight runner this is the
    time-optimal pursuit (constant bearing: pursuer and evader meet at the point of the
    evader's ray that the pursuer reaches first), unlike Direct Charge, whose bearing
    turns until it chases from behind. With ``w = 0`` it is Direct Charge.
    Falls back to full speed at the evader when no ``lam >= 0`` exists (``|w| > radius``).
    """
    n = math.hypot(x0, x1)
    if n == 0.0:
        f = 1.0 if math.hypot(w0, w1) <= radius else radius / math.hypot(w0, w1)
        return w0 * f, w1 * f
    h0, h1 = x0 / n, x1 / n
    if box:
        lam = math.inf
        for hj, wj in ((h0, w0), (h1, w1)):
            if hj != 0.0:
                lam = min(lam, (radius + math.copysign(1.0, hj) * wj) / abs(hj))
    else:
        c = h0 * w0 + h1 * w1
        disc = c * c + radius * radius - (w0 * w0 + w1 * w1)
        lam = c + math.sqrt(disc) if disc >= 0.0 else -1.0
    if not lam >= 0.0:
        return -radius * h0, -radius * h1
    lam = min(lam, n)
    return w0 - lam * h0, w1 - lam * h1


def _blend(
    rows: list[tuple[float, float]], uv: NDArray[np.float64], box: bool = False
) -> list[tuple[float, float]]:
    """``guidance="blend"``: the unit bisector of each ``u`` and ``uv``, at the shorter length.

    Row by row ``a = u / max(|u|, 1e-300)``, ``b = uv / max(|uv|, 1e-300)``, ``d = a + b``
    (the angle bisector: ``a`` and ``b`` are Euclidean unit vectors in both norms) and,
    where ``|d| > 1e-9``, ``d`` scaled to the shorter of the two inputs' lengths *in U's
    own norm* (else ``u`` itself):

    * disk norm (``box=False``): ``d / |d| * min(|u|, |uv|)``;
    * box norm (``box=True``): ``d / ||d||_inf * min(||u||_inf, ||uv||_inf)``, so the
      result's box norm is the shorter box norm of the two and the result lies in ``U``
      whenever both inputs do (a Euclidean length can put a diagonal bisector outside the
      box). The coordinate of largest magnitude is ``+-1 * full`` exactly and the other
      rounds to at most it, so no rounding takes the result out of ``U``.

    The Euclidean norms are ``numpy.hypot`` on arrays as in the array form (``np.hypot``
    has no SIMD loop: the same libm call per element whatever the array, while
    ``math.hypot`` can differ in the last bit); every other operation is one IEEE
    operation per element on either side, in the same order, so the floats here are those
    of the array form bit for bit. The inputs are finite (``intercept_input`` and the
    Voronoi law), so ``max``/``min`` agree with ``np.maximum``/``np.minimum``.
    """
    hu = np.hypot([a for a, _ in rows], [b for _, b in rows]).tolist()
    hv = np.hypot(uv[:, 0], uv[:, 1]).tolist()
    d = []
    for (u0, u1), (v0, v1), nu, nv in zip(rows, uv.tolist(), hu, hv, strict=True):
        su, sv = max(nu, 1e-300), max(nv, 1e-300)
        d.append((u0 / su + v0 / sv, u1 / su + v1 / sv))
    nd = np.hypot([a for a, _ in d], [b for _, b in d]).tolist()
    out = []
    if box:
        for row, (d0, d1), n, (v0, v1) in zip(rows, d, nd, uv.tolist(), strict=True):
            if n > 1e-9:
                bu = max(abs(row[0]), abs(row[1]))
                bv = max(abs(v0), abs(v1))
                full = bu if bu <= bv else bv
                m = max(abs(d0), abs(d1))
                out.append((d0 / m * full, d1 / m * full))
            else:
                out.append(row)
        return out
    for row, (d0, d1), n, nu, nv in zip(rows, d, nd, hu, hv, strict=True):
        if n > 1e-9:
            full = nu if nu <= nv else nv
            out.append((d0 / n * full, d1 / n * full))
        else:
            out.append(row)
    return out


def _unwrapped_angles(rel: NDArray[np.float64], part: AnglePartition) -> NDArray[np.float64] | None:
    """The guardians' angles unwrapped by their sectors of ``part`` (None: out of order).

    Guardian ``m``'s angle is taken within ``pi`` of sector ``m``'s start ray; None when
    the result is not increasing within one turn (a guardian is not near its own sector).
    """
    # on floats: the same operations as phi + remainder(raw - phi) on arrays, without the
    # per-call overhead of numpy's small-array functions (this runs every step)
    phi = part.boundaries.tolist()
    raw = angles(rel).tolist()
    alpha = [p + math.remainder(r - p, 2.0 * math.pi) for p, r in zip(phi, raw, strict=True)]
    if any(b - a <= 0 for a, b in itertools.pairwise(alpha)):
        return None
    if alpha[-1] - alpha[0] >= 2.0 * math.pi:
        return None
    return np.array(alpha)


class EGPTubeMPC(PursuitStrategy):
    """Algorithm 2 of the paper (``"egp-tmpc"``; ``"egp-tmpc-paper"`` as written).

    ``"egp-tmpc"`` (the defaults): first-step tubes, centred EGP, guided inputs
    (``guidance="auto"``); ``"egp-tmpc-paper"``: ``formulation="paper"``,
    ``partition="paper"``, no guidance, no re-partition: the paper's eq. (ERPQP), eq.
    (TMPCOp) and control law (rtmpc_ctrl_law), with the tube's margin of
    :data:`~encircle.tube.controller.TUBE_MARGIN` (``1e-7 u_e``, against rounding) and
    Algorithm 1's guardians kept for the game (``guardian_rule="fixed"``);
    ``guardian_rule="farthest"`` re-picks them as Algorithm 2's loop does.

    Parameters
    ----------
    tube : TubeSettings or dict, optional
        Horizon and weights of eq. (TMPCOp) (default: the paper's, K = 10).
        A table names only fields of :class:`~encircle.scenario.TubeSettings`, else a
        ``ValidationError`` names the unknown ones
        (:func:`~encircle.strategies.egp_tmpc.tube_settings`).
    sectors : int
        Number of EGP sectors ``M`` (the paper uses 4, the minimum of Corollary 1).
    formulation : {"first-step", "paper"}
        The tube QP (:data:`encircle.tube.controller.FORMULATIONS`). ``"paper"`` is eq.
        (TMPCOp) as written: the first input is tightened like every other, so a guardian
        flanking an evader that runs along its ray closes in at ``u_p - u_e`` at most.
        ``"first-step"`` (default) uses that the current state is *measured*: the first
        input may be any ``u in U`` with ``x + u`` in the tightened sector, and only the
        later nominal inputs are tightened; recursive feasibility and the sector
        constraint hold as before (proof in :mod:`encircle.tube.controller`), and the
        guardian closes in at the physically available rate.
    partition : {"centred", "paper"}
        ``"paper"``: the boundaries of eq. (ERPQP) (its ``theta_bar^2`` term can leave a
        guardian ``delta`` from a ray); ``"centred"`` (default): the same guardians, with the
        boundaries that keep them farthest from the rays
        (:func:`encircle.partition.centred_partition`).
    repartition : {"auto", "none", "heading", "centred", "guidance"}, optional
        Online re-partition with a verified handover (first-step formulation only; see the
        module docstring): ``"guidance"`` follows the guardians' guidance targets
        (:meth:`_repartition_to`), ``"heading"`` moves a boundary ray off the evader's
        heading, ``"centred"`` re-centres the rays between the guardians when one comes near
        a ray (:meth:`_repartition`). ``"auto"`` (default for ``"first-step"``):
        ``"guidance"`` when a guidance law is in force, else ``"none"``. Resolved at
        :meth:`reset` into :attr:`repartition_used`.
    guidance : {"auto", "blend", "voronoi", "intercept", "pursuit", "intercept-voronoi", \
"voronoi-intercept", "none"}, optional
        What the pursuers aim for (see the module docstring); the guardians' aim goes
        through the tube's safety projection (:meth:`~encircle.tube.SectorTube.guided_xy`),
        which keeps every guarantee. ``"auto"`` (default for ``"first-step"``): ``"blend"``
        in the disk norm and ``"none"`` in the box norm, and ``"intercept"`` in both at
        ``u_p = u_e``, where the tubes have no room (the fastest in each case on the
        ``efficiency`` plan, the equal-speed campaign and the paper scenario, see
        ``docs/capture.md``). Resolved at :meth:`reset` into :attr:`guidance_used`.
    margin_budget : {"auto", "none"} or float, optional
        The hull margin kept on a shrinking schedule (see the module docstring): a share in
        ``(0, 1]`` of the start's spare margin, ``"none"``, or ``"auto"`` (default for
        ``"first-step"``): :data:`MARGIN_BUDGET_FRACTION` of the spare margin, up to
        :data:`MARGIN_BUDGET_CAP` ``u_e`` of it, at ``u_p = u_e`` in the disk norm under a
        guidance law; none elsewhere. Resolved at :meth:`reset` into
        :attr:`margin_budget_used` ``(share, beta_0, tau)``.
    guardian_rule : {"fixed", "farthest"}, optional
        Who guards each sector (see the module docstring): the guardians of ``t = 0`` for
        the whole game (``"fixed"``, default), or Algorithm 2's pursuer of each sector
        farthest from the evader, re-picked every step with a verified handover
        (``"farthest"``; no re-partition or margin budget with it).
    """

    name = "egp-tmpc"

    def __init__(
        self,
        tube: TubeSettings | dict[str, Any] | None = None,
        sectors: int = 4,
        formulation: Formulation = "first-step",
        partition: str = "centred",
        repartition: str | None = None,
        guidance: str | None = None,
        margin_budget: str | float | None = None,
        guardian_rule: str = "fixed",
    ) -> None:
        self.tube_settings = tube_settings(tube)
        if not isinstance(guardian_rule, str) or guardian_rule not in GUARDIAN_RULES:
            raise ValidationError(
                f"guardian_rule must be one of {GUARDIAN_RULES}, got {guardian_rule!r}"
            )
        #: the guardian rule (module docstring, "Guardian rule")
        self.guardian_rule = guardian_rule
        farthest = guardian_rule == "farthest"
        self.sectors = as_int(sectors, "sectors", minimum=4)
        if formulation not in FORMULATIONS:
            raise ValidationError(f"formulation must be one of {FORMULATIONS}, got {formulation!r}")
        if partition not in PARTITIONS:
            raise ValidationError(f"partition must be one of {PARTITIONS}, got {partition!r}")
        self.formulation: Formulation = formulation
        self.partition_rule = partition
        if repartition is None:
            repartition = "auto" if formulation == "first-step" else "none"
        if repartition not in REPARTITIONS:
            raise ValidationError(f"repartition must be one of {REPARTITIONS}, got {repartition!r}")
        if repartition not in ("none", "auto") and formulation != "first-step":
            raise ValidationError(
                f"repartition={repartition!r} needs formulation='first-step' (the paper's "
                "Algorithm 2 keeps the t = 0 partition)"
            )
        if farthest and repartition not in ("none", "auto"):
            raise ValidationError(
                f"guardian_rule='farthest' hands sectors to other pursuers; it cannot be combined "
                f"with repartition={repartition!r} (use repartition='none')"
            )
        self.repartition: str = repartition
        #: the re-partition rule in force after :meth:`reset` (``"auto"`` resolved)
        self.repartition_used: str = "none" if repartition == "auto" else repartition
        self._exact_disk = False
        if guidance is None:
            guidance = "auto" if formulation == "first-step" else "none"
        if guidance not in GUIDANCES:
            raise ValidationError(f"guidance must be one of {GUIDANCES}, got {guidance!r}")
        if guidance != "none" and formulation != "first-step":
            raise ValidationError(
                f"guidance={guidance!r} needs formulation='first-step' (the paper's "
                "Algorithm 2 uses the tube QP's own input)"
            )
        self.guidance = guidance
        #: the guidance in force after :meth:`reset` (``"auto"`` resolved by the norm)
        self.guidance_used = guidance
        if margin_budget is None:
            margin_budget = "auto" if formulation == "first-step" else "none"
        if isinstance(margin_budget, str):
            if margin_budget not in MARGIN_BUDGETS:
                raise ValidationError(
                    f"margin_budget must be one of {MARGIN_BUDGETS} or a share in (0, 1], "
                    f"got {margin_budget!r}"
                )
        elif isinstance(margin_budget, bool) or not isinstance(margin_budget, (int, float)):
            raise ValidationError(
                f"margin_budget must be one of {MARGIN_BUDGETS} or a share in (0, 1], "
                f"got {margin_budget!r}"
            )
        elif not (0.0 < float(margin_budget) <= 1.0):
            raise ValidationError(
                f"margin_budget must be a share of the start's hull margin in (0, 1], "
                f"got {margin_budget!r}"
            )
        if farthest and margin_budget not in ("none", "auto"):
            raise ValidationError(
                f"guardian_rule='farthest' hands sectors to other pursuers; it cannot be combined "
                f"with margin_budget={margin_budget!r} (use margin_budget='none')"
            )
        if margin_budget not in ("none", "auto") and formulation != "first-step":
            raise ValidationError(
                f"margin_budget={margin_budget!r} needs formulation='first-step' (the paper's "
                "Algorithm 2 keeps no margin)"
            )
        self.margin_budget: str | float = (
            margin_budget if isinstance(margin_budget, str) else float(margin_budget)
        )
        #: ``(share, start, tau)`` of the margin budget in force after :meth:`reset`
        #: (scenario units; share 0: none), see :meth:`_budget_margin`
        self.margin_budget_used: tuple[float, float, float] = (0.0, 0.0, 1.0)
        self._delta_now = 0.0
        self._heading: tuple[float, float] = (0.0, 0.0)
        #: ``(t, partition)``: the partition adopted at step ``t`` (it holds the guardians
        #: from ``t + 1`` on); the first entry is the one of :meth:`reset` (``t = -1``).
        self.partition_log: list[tuple[int, AnglePartition]] = []
        self._prev_evader: tuple[float, float] | None = None
        self._history: list[tuple[float, float]] = []
        #: ``(t, e0, e1)`` of the last observation acted on, and whether this episode has
        #: warned that the observations left the model (:meth:`_check_model`)
        self._seen: tuple[int, float, float] | None = None
        self._model_warned = False
        self._box = True
        self.egp: EGP | None = None
        self.partition: AnglePartition | None = None
        self.guardians: NDArray[np.intp] = np.zeros(0, dtype=np.intp)
        self.tubes: list[SectorTube] = []
        self._chasers: NDArray[np.intp] = np.zeros(0, dtype=np.intp)
        self._guardian_list: list[int] = []
        self.start_guardians: list[int] = []
        self._chaser_list: list[int] = []
        self._n_pursuers = 0
        self._limits: Limits | None = None
        self.replacements: list[str] = []
        self._unit = 1.0
        self._margin = TUBE_MARGIN
        self._tube_limits: Limits | None = None
        #: the tubes' tightening from their rays, ``max(s, 0)`` (units of ``u_e``), for the
        #: list of tubes it was computed for (:meth:`_repartition_to`)
        self._tightening: tuple[list[SectorTube] | None, NDArray[np.float64]] = (None, _EMPTY)
        self._reset_handovers()

    def _reset_handovers(self) -> None:
        """Forget the handovers of ``guardian_rule="farthest"`` (at construction and reset)."""
        #: ``(t, sector, old, new)`` of every adopted handover (``guardian_rule="farthest"``)
        self.handovers: list[tuple[int, int, int, int]] = []
        #: handovers to a farther pursuer whose tube could not start (the guardian kept it)
        self.handovers_refused = 0
        #: the counters of the tubes handed over: failures, holds, rescued, guided
        self._retired = [0, 0, 0, 0]

    def reset(self, observation: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Algorithm 1 (the EGP) and one tube QP per sector, built once.

        Guardian choice that does not fail silently: when the chosen guardian's tube cannot
        start, the other pursuers of that sector are tried (those farthest from its rays
        first), then partitions with more sectors; only when every one fails is the start
        refused, with each sector's reason.

        Raises
        ------
        ValidationError
            Fewer pursuers than sectors, ``u_p < u_e``, a margin or noise the paper's
            formulation cannot carry, or noise too large for the pursuers' speed.
        NotEncircledError
            No EGP exists (the evader is not strictly encircled, or too few pursuers at
            distinct directions).
        InfeasibleError
            No pursuer of some sector can start a tube (the message says why), or the start
            does not allow ``limits.encirclement_margin`` (the message gives the largest
            margin that would).
        """
        check_reset(observation, limits, self.name)
        self._limits = limits
        self._reset_handovers()
        delta = float(limits.encirclement_margin)
        noisy = limits.position_noise > 0 or limits.input_noise > 0
        if self.formulation == "paper" and (delta > 0 or noisy):
            raise ValidationError(
                "the paper's formulation keeps no encirclement margin and assumes no noise "
                f"(encirclement_margin={delta!r}, position_noise={limits.position_noise!r}, "
                f"input_noise={limits.input_noise!r}); use formulation='first-step' "
                "(on the command line: --strategy egp-tmpc)"
            )
        self._normalise(observation, limits)
        if noisy:
            self._check_noise(limits)
        n = observation.pursuers.shape[0]
        if n < self.sectors:
            raise ValidationError(
                f"an EGP with sectors={self.sectors} needs at least {self.sectors} pursuers, "
                f"got {n}"
            )
        self._n_pursuers = n
        rel = observation.pursuers - observation.evader
        reasons: list[str] = []
        for M in range(self.sectors, n + 1):
            egp = find_egp(observation.pursuers, observation.evader, M)
            if not egp.exists:
                if self.sectors == M:
                    raise NotEncircledError(f"{self.name} cannot start: {egp.reason}")
                continue
            picked = self._start_tubes(egp, rel, limits, reasons)
            if picked is not None:
                self.egp = egp
                self.partition, self.guardians, self.tubes = picked
                break
            if self.formulation == "paper":
                break  # the paper's rule: the EGP's guardians, as chosen
        else:
            self._refuse(observation, limits, reasons)
        if not self.tubes:
            self._refuse(observation, limits, reasons)
        self._guardian_list = [int(i) for i in self.guardians]
        #: the guardians of t = 0 (``info()["guardians"]``; :attr:`guardians` are those in
        #: force, which only ``guardian_rule="farthest"`` changes, see :attr:`handovers`)
        self.start_guardians = list(self._guardian_list)
        assert self.partition is not None
        self.partition_log = [(-1, self.partition)]
        self._prev_evader = (observation.evader.item(0), observation.evader.item(1))
        self._history = [self._prev_evader]
        self._seen = (int(observation.t), *self._prev_evader)
        self._model_warned = False
        self._box = limits.norm == "inf"
        self.guidance_used = self.guidance
        hold = any(t.mode == "hold" for t in self.tubes)
        if self.guidance == "auto":
            # measured choice (docs/capture.md): the QP's own input in the box norm; in the
            # disk norm the blend of Voronoi and parallel navigation; at u_p = u_e (hold
            # mode, no room) parallel navigation in both norms
            if hold:  # u_p = u_e in either norm: parallel navigation
                self.guidance_used = "intercept"
            else:
                self.guidance_used = "blend" if limits.norm == "2" else "none"
        self.repartition_used = self.repartition
        if self.repartition == "auto":
            # measured choice (docs/capture.md): partitions that follow the guidance targets
            # wherever there is guidance (the disk norm), none in the box norm; none when
            # the guardians are re-picked (guardian_rule="farthest" hands sectors over itself)
            guided = self.guidance_used != "none" and self.guardian_rule == "fixed"
            self.repartition_used = "guidance" if guided else "none"
        if self.repartition_used == "guidance" and self.guidance_used == "none":
            raise ValidationError(
                "repartition='guidance' follows the guidance targets, but guidance is 'none' "
                f"here (norm {limits.norm!r}); pass guidance='intercept', 'voronoi' or 'blend'"
            )
        # guided steps in the disk norm project onto the true disk (Lemma 1 holds for U)
        self._exact_disk = limits.norm == "2" and self.guidance_used != "none"
        for tube in self.tubes:
            tube.exact_guided_disk = self._exact_disk
        if self.guidance_used in ("voronoi", "intercept-voronoi", "voronoi-intercept", "blend"):
            from encircle.strategies.voronoi import DEFAULT_BOX_HALF_SIZE, VoronoiPartition

            # in the tubes' frame (relative to the evader, units of u_e): the same game at
            # every scale and translation
            self._voronoi = VoronoiPartition(DEFAULT_BOX_HALF_SIZE, warn_box=False)
            assert self._tube_limits is not None
            self._voronoi.reset(self._unit_frame(observation), self._tube_limits, rng)
        # np.setdiff1d(np.arange(n), guardians) on ints: the sorted non-guardians
        picked_set = set(self.guardians.tolist())
        self._chasers = np.array([i for i in range(n) if i not in picked_set], dtype=np.intp)
        self._chaser_list = [int(i) for i in self._chasers]
        if delta > 0:
            # the start itself must keep delta; observed through noise of at most nu_p per
            # position, the hull margin is off by at most 2 nu_p (Euclidean: sqrt(2) nu_p per
            # point in the box norm), as it is 1-Lipschitz in every point
            per_point = math.sqrt(2.0) if limits.norm == "inf" else 1.0
            slack = 2.0 * per_point * float(limits.position_noise)
            margin0 = hull_margin(observation.pursuers[self.guardians], observation.evader)
            if margin0 < delta + slack:
                self._refuse(observation, limits, reasons)
        self._delta_now = delta
        self._start_budget(observation, limits, hold)

    def _start_budget(self, observation: Observation, limits: Limits, hold: bool) -> None:
        """Resolve ``margin_budget`` and tighten the tubes by the budget's start ``beta_0``.

        The budget is a share of the guardians' hull margin at ``t = 0`` beyond
        ``limits.encirclement_margin`` (less twice the position noise, as in :meth:`reset`),
        for ``"auto"`` only in the disk norm and of at most :data:`MARGIN_BUDGET_CAP` ``u_e``
        of it;
        ``"auto"`` spends one only at ``u_p = u_e`` (hold mode) under a guidance law. The
        tubes are handed the four shifted rows of ``delta + beta_0`` through guided-only
        copies, and only if every guardian's one-step set is non-empty there (the handover
        of Lemma 2); otherwise ``beta_0`` is reduced by a fifth, up to 20 times, then no
        budget.

        ``tau`` sets the pace of :meth:`_budget_margin`: with the nearest guardian's distance
        ``D`` beyond the capture radius (units of ``u_e``), ``tau = D^2 / (8 beta_0)``: a
        flanking guardian that trades along-track ground for sideways progress closes in by
        about ``sqrt(2 beta_0 tau) ln(1 + t / tau) = (D / 2) ln(1 + t / tau)`` by step ``t``,
        which reaches ``D`` at ``t = (e^2 - 1) tau``, about ``6.4 tau`` (docs/capture.md §3).
        """
        self.margin_budget_used = (0.0, 0.0, 1.0)
        share = self.margin_budget
        if share == "none" or (share == "auto" and (not hold or self.guardian_rule == "farthest")):
            return
        if self.guidance_used == "none":
            if share == "auto":
                return
            raise ValidationError(
                f"margin_budget={share!r} is spent by the guided steps, but guidance is 'none' "
                "here; pass guidance='intercept', 'voronoi' or 'blend'"
            )
        frac = MARGIN_BUDGET_FRACTION if share == "auto" else float(share)
        per_point = math.sqrt(2.0) if limits.norm == "inf" else 1.0
        slack = 2.0 * per_point * float(limits.position_noise)
        p = observation.pursuers[self.guardians]
        spare = hull_margin(p, observation.evader) - slack - self._delta_now
        if not spare > 0.0:
            return
        L = self._unit
        rel = (p - observation.evader) / L
        if share == "auto" and limits.norm != "2":
            return
        beta = frac * (min(spare, MARGIN_BUDGET_CAP * L) if share == "auto" else spare)
        part = self.partition
        assert part is not None
        for _ in range(21):
            tubes = self._tighten(part, rel, np.zeros_like(rel), self._delta_now + beta)
            if tubes is not None:
                self.tubes = tubes
                d = float(np.min(np.hypot(rel[:, 0], rel[:, 1]))) - limits.capture_radius / L
                tau = max(1.0, max(d, 1.0) ** 2 / (8.0 * beta / L))
                self.margin_budget_used = (frac, beta, tau)
                self._delta_now += beta
                return
            beta *= 0.8

    def _tighten(
        self,
        part: AnglePartition,
        x: NDArray[np.float64],
        g: NDArray[np.float64],
        delta: float,
    ) -> list[SectorTube] | None:
        """Guided-only copies of the tubes for ``part`` with margin ``delta``, or None.

        ``x`` and ``g`` are the guardians' states and guidance inputs in the tubes' units;
        each copy is started (:meth:`~encircle.tube.SectorTube.guided_start`), so None means
        some guardian's one-step set is empty there.
        """
        L = self._unit
        tubes: list[SectorTube] = []
        for m, tube in enumerate(self.tubes):
            A, offsets = self._sector_rows(part, m, delta)
            new = tube.retargeted(A, None if offsets is None else offsets / L)
            if not new.guided_start(x.item(m, 0), x.item(m, 1), g.item(m, 0), g.item(m, 1)):
                return None
            tubes.append(new)
        return tubes

    def _budget_margin(self, t: int) -> float:
        """The margin kept at step ``t``: ``delta + beta_0 tau / (tau + t)`` (non-increasing).

        The tubes in force at step ``t`` hold every guardian in the four rows shifted by it
        at ``t + 1``; since it never increases, the tightened set of step ``t`` contains that
        of step ``t - 1``, so the one-step set of the new rows contains ``-w(t-1)`` (Lemma 1
        with nested sets) and the margin claim of the module docstring holds at every step
        with this margin.
        """
        frac, beta0, tau = self.margin_budget_used
        delta = float(self._limits.encirclement_margin) if self._limits is not None else 0.0
        if frac <= 0.0:
            return delta
        return delta + beta0 * tau / (tau + max(t, 0))

    def _refuse(self, observation: Observation, limits: Limits, reasons: list[str]) -> NoReturn:
        """Raise the one-line refusal; with a margin, name the largest margin that works."""
        delta = float(limits.encirclement_margin)
        if self.formulation == "paper":
            L = float(limits.evader.radius or limits.pursuer.radius)
            if not 1e-3 <= L <= 1e3:
                # the scenario's units: the solver's absolute tolerances (1e-10) are sized
                # for speeds of order 1; the first-step formulation normalises them
                reasons = [
                    *reasons,
                    f"the paper's formulation works in the scenario's units, and at an "
                    f"evader speed of {L:.3g} its solver tolerances may not hold (egp-tmpc, "
                    f"which works in units of the evader's step, plays this game at any scale)",
                ]
            if any("for the tube to start" in r for r in reasons):
                # the paper's tube starts only where x0 - z0 in S leaves room: its first
                # input is tightened too; the first-step formulation's is not
                reasons = [
                    *reasons,
                    "the paper's formulation tightens the first input as well (x0 - z_0 in "
                    "S), so it needs this clearance at the start; egp-tmpc (the first-step "
                    "formulation) does not (nor, often, this formulation at a larger "
                    "pursuer_speed, whose tube keeps a different clearance)",
                ]
        if delta <= 0:
            raise InfeasibleError(f"{self.name} cannot start: " + "; ".join(reasons))
        works = self._largest_margin(observation, limits)
        if works > 0:  # rounded down to 6 significant digits: the printed value does work
            exp = math.floor(math.log10(works)) - 5
            works = math.floor(works / 10.0**exp * (1 - 1e-12)) * 10.0**exp
        raise InfeasibleError(
            f"encirclement_margin={delta:g} is more than this start allows (the guardians' "
            f"hull and one step of their tubes); encirclement_margin <= {works:.6g} would work"
        )

    def _largest_margin(self, observation: Observation, limits: Limits) -> float:
        """A margin that this start allows (a lower bound on the largest one).

        With the EGP's guardians and the centred boundaries: the smaller of the guardians'
        hull margin at ``t = 0`` and, per sector, the largest ``delta`` for which some
        ``u in U`` puts ``x + u`` in the tightened ``X^delta`` (a 3-variable LP, HiGHS).
        """
        from scipy.optimize import linprog

        egp = find_egp(observation.pursuers, observation.evader, self.sectors)
        if not egp.exists:
            return 0.0
        rel = observation.pursuers - observation.evader
        alpha = angles(rel[egp.pursuers])
        try:
            part = centred_partition(alpha[0] + np.mod(alpha - alpha[0], 2.0 * math.pi))
        except NoEGPError:
            part = egp.require()
        per_point = math.sqrt(2.0) if limits.norm == "inf" else 1.0
        best = hull_margin(observation.pursuers[egp.pursuers], observation.evader) - (
            2.0 * per_point * float(limits.position_noise)
        )
        U = limits.pursuer
        M = part.n_sectors
        r_true = limits.evader.radius + limits.input_noise + 2.0 * limits.position_noise
        S = InputSet(r_true, U.norm)
        for m in range(M):
            prev, nxt = part.halfplanes((m - 1) % M)[0], part.halfplanes((m + 1) % M)[1]
            A = np.vstack([part.halfplanes(m), prev, nxt])
            h = S.support(A) + 2e-7 * max(limits.evader.radius, 1e-12) * S.dual_norm_of(A)
            x = rel[int(egp.pursuers[m])]
            rows = [np.column_stack([A, np.ones(4)])]
            rhs = [-h - A @ x]
            if U.norm == "2":
                C, d = InputSet(U.radius, "2").halfplanes_inner(self.tube_settings.disk_sides)
                rows.append(np.column_stack([C, np.zeros(len(d))]))
                rhs.append(d)
                bounds: list[tuple[float | None, float | None]] = [
                    (None, None),
                    (None, None),
                    (0.0, None),
                ]
            else:
                bounds = [(-U.radius, U.radius), (-U.radius, U.radius), (0.0, None)]
            res = linprog(
                [0.0, 0.0, -1.0],
                A_ub=np.vstack(rows),
                b_ub=np.concatenate(rhs),
                bounds=bounds,
                method="highs",
            )
            best = min(best, float(res.x[2]) if res.status == 0 else 0.0)
        return max(best, 0.0)

    def _check_noise(self, limits: Limits) -> None:
        """Refuse noise too large for the pursuers' speed, before anything else is judged.

        The tubes' condition (:func:`encircle.tube.sets.first_step_sets`: the nominal
        inputs must cancel ``r_meas = u_e + nu_u + 4 nu_p``), checked on the same tube-unit
        numbers the tubes will see, so that this cause is reported rather than a symptom
        of it (the observed positions, shifted by the noise, need not be encircled).

        Raises
        ------
        ValidationError
            ``pursuer_speed < evader_speed + input_noise + 4 * position_noise``.
        """
        tl = self._tube_limits
        if tl is None:  # pragma: no cover - _normalise set it
            return
        r_meas = tl.evader.radius + tl.input_noise + 4.0 * tl.position_noise
        if r_meas > tl.pursuer.radius * (1.0 + 1e-12):
            need = limits.evader.radius + limits.input_noise + 4.0 * limits.position_noise
            raise ValidationError(
                f"tube MPC with input_noise={limits.input_noise!r} and position_noise="
                f"{limits.position_noise!r} needs pursuer_speed >= evader_speed + input_noise "
                f"+ 4*position_noise = {need!r}, got pursuer_speed={limits.pursuer.radius!r}"
            )

    def _normalise(self, observation: Observation, limits: Limits) -> None:
        """Units and margin of the tubes: the same game at every scale.

        The first-step tubes work in units of ``L = u_e`` (``u_p`` if the evader cannot
        move): every set, tolerance and margin of the QP is then relative, so a game whose
        lengths and speeds are all multiplied by ``s`` is the same game. The paper's
        formulation keeps the scenario's units (``L = 1``, bit for bit as before).

        The tube margin ``eps`` must also exceed the rounding of the positions: the
        relative state ``p - e`` is exact to about ``ulp(|p|)``, so
        ``eps >= 16 ulp(4 max(|p|, |e|, L)) / L`` (in units of ``L``); a game whose positions
        are so far from the origin that this exceeds ``1e-3`` (a thousandth of the evader's
        step) cannot be guaranteed in double precision and is refused, naming the field.
        The paper's formulation keeps its margin ``eps = TUBE_MARGIN u_e``
        (:func:`~encircle.tube.sets.tube_sets`), so it refuses a game once
        ``16 ulp(4 max(|p|, |e|, u_e))`` exceeds that margin (at ``u_e = 1``, positions
        beyond ``2**23``, about ``8.4e6``).
        """
        self._unit = 1.0
        self._margin = TUBE_MARGIN
        self._tube_limits = limits
        if self.formulation == "paper":
            # the paper's units and margin: the same rounding rule, with the paper tube's
            # eps (a guarantee below the rounding of the positions is none: the evader
            # could leave the hull by rounding alone)
            far = 4.0 * max(
                float(np.abs(observation.pursuers).max()),
                float(np.abs(observation.evader).max()),
                float(limits.evader.radius),
            )
            # the paper tube's margin, as tube_sets computes it (an evader that cannot move
            # pushes no guardian toward a ray: no check then, as before)
            sets = tube_sets(
                limits.pursuer, limits.evader, self.tube_settings.disk_sides, self._margin
            )
            if limits.evader.radius > 0 and 16.0 * math.ulp(far) > sets.eps:
                raise ValidationError(
                    f"positions of magnitude {far / 4:.3g} are too large for the paper's "
                    f"formulation at evader_speed {float(limits.evader.radius):.3g}: double "
                    f"precision resolves {math.ulp(far):.3g} there, more than a sixteenth of "
                    f"its tube margin {sets.eps:.3g}; move the origin near the game, or use "
                    f"egp-tmpc, whose margin grows with the rounding"
                )
            return
        L = float(limits.evader.radius or limits.pursuer.radius)
        scale = 4.0 * max(
            float(np.abs(observation.pursuers).max()), float(np.abs(observation.evader).max()), L
        )
        margin = max(TUBE_MARGIN, 16.0 * math.ulp(scale) / L)
        if margin > MAX_RELATIVE_MARGIN:
            # the positions are the observed ones: with position noise, noise may be the cause
            seen = (
                ""
                if limits.position_noise == 0
                else f" (as observed, position_noise {limits.position_noise:.3g})"
            )
            raise ValidationError(
                f"positions of magnitude {scale / 4:.3g}{seen} are too large for evader_speed "
                f"{L:.3g}: double precision resolves {math.ulp(scale):.3g} there, so the tube "
                f"would need a margin of {margin:.3g} evader steps (at most "
                f"{MAX_RELATIVE_MARGIN:g}); move the origin near the game or use larger speeds"
            )
        self._unit = L
        self._margin = margin
        self._tube_limits = Limits(
            pursuer=InputSet(limits.pursuer.radius / L, limits.norm),
            evader=InputSet(limits.evader.radius / L, limits.norm),
            capture_radius=limits.capture_radius / L,
            encirclement_margin=limits.encirclement_margin / L,
            position_noise=limits.position_noise / L,
            input_noise=limits.input_noise / L,
        )

    def _start_tubes(
        self,
        egp: EGP,
        rel: NDArray[np.float64],
        limits: Limits,
        reasons: list[str],
    ) -> tuple[AnglePartition, NDArray[np.intp], list[SectorTube]] | None:
        """Tubes for every sector of ``egp`` (trying other pursuers of a sector), or None."""
        base = egp.require()
        M = base.n_sectors
        if self.partition_rule == "centred":
            alpha = angles(rel[egp.pursuers])
            a0 = alpha[0]
            unwrapped = a0 + np.mod(alpha - a0, 2.0 * math.pi)
            try:
                part = centred_partition(unwrapped)
            except NoEGPError:
                part = base
        else:
            part = base
        delta = float(limits.encirclement_margin)
        owner: NDArray[np.intp] | None = None
        guardians: list[int] = []
        tubes: list[SectorTube] = []
        self.replacements = []
        farthest = self.guardian_rule == "farthest"
        dist: list[float] = []
        if farthest:
            owner = part.sector_of(rel)
            dist = np.hypot(rel[:, 0], rel[:, 1]).tolist()
        for m in range(M):
            A, offsets = self._sector_rows(part, m, delta)
            first = int(egp.pursuers[m])
            label = f"M={M} sector {m}"
            if farthest and owner is not None:
                # Algorithm 2: the sector's pursuer farthest from the evader (ties: lower
                # index), then the next farthest when its tube cannot start
                members = [int(j) for j in np.flatnonzero(owner == m)]
                if first not in members:  # (Algorithm 1's pursuer is inside its sector)
                    members.append(first)
                order = sorted(members, key=lambda j: (-dist[j], j))
                free = [j for j in order if j not in guardians]
                started = self._first_start(A, offsets, free, rel, label, reasons)
                if started is not None and started[0] != order[0]:
                    self.replacements.append(
                        f"sector {m}: pursuer {started[0]} replaces {order[0]}"
                    )
            else:
                started = self._first_start(A, offsets, [first], rel, label, reasons)
                if started is None and self.formulation != "paper":
                    # the other pursuers of the sector, farthest from its rays first (only
                    # needed when the EGP's own guardian cannot start)
                    if owner is None:
                        owner = part.sector_of(rel)
                    others = [int(j) for j in np.flatnonzero(owner == m) if int(j) != first]
                    clearance = {j: -float(np.max(part.halfplanes(m) @ rel[j])) for j in others}
                    ranked = sorted(others, key=lambda j: (-clearance[j], j))
                    started = self._first_start(A, offsets, ranked, rel, label, reasons)
                    if started is not None:
                        self.replacements.append(
                            f"sector {m}: pursuer {started[0]} replaces {first}"
                        )
            if started is None:
                return None
            guardians.append(started[0])
            tubes.append(started[1])
        return part, np.array(guardians, dtype=np.intp), tubes

    def _first_start(
        self,
        A: NDArray[np.float64],
        offsets: NDArray[np.float64] | None,
        candidates: list[int],
        rel: NDArray[np.float64],
        label: str,
        reasons: list[str],
    ) -> tuple[int, SectorTube] | None:
        """The first of ``candidates`` whose tube for ``A x <= offsets`` starts, or None.

        Each refusal is appended to ``reasons`` (``"<label> pursuer <j>: <why>"``).
        """
        for j in candidates:
            tube = self._tube(A, offsets)
            try:
                tube.reset(rel[j] / self._unit)
            except InfeasibleError as exc:
                reasons.append(f"{label} pursuer {j}: {exc}")
                continue
            return j, tube
        return None

    def _sector_rows(
        self, part: AnglePartition, m: int, delta: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
        """The tube's state set for sector ``m``: its two rays, or the four shifted rays."""
        A = part.halfplanes(m)
        if self.formulation == "first-step" and delta > 0:
            M = part.n_sectors
            prev = part.halfplanes((m - 1) % M)[0]
            nxt = part.halfplanes((m + 1) % M)[1]
            # keep every point of the guardians' polygon delta from the evader: the
            # rays of the two convex cones P_{m-1} u P_m and P_m u P_{m+1}, shifted
            return np.vstack([A, prev, nxt]), np.full(4, -delta)
        return A, None

    def _tube(self, A: NDArray[np.float64], offsets: NDArray[np.float64] | None) -> SectorTube:
        """A (not yet reset) tube for the state set ``A x <= offsets`` in the tubes' units."""
        tube_limits = self._tube_limits
        if tube_limits is None:  # pragma: no cover - set by _normalise in reset
            raise UsageError("EGPTubeMPC tubes are built by reset")
        tube = SectorTube(
            A,
            tube_limits,
            self.tube_settings,
            formulation=self.formulation,
            offsets=None if offsets is None else offsets / self._unit,
            position_noise=tube_limits.position_noise,
            input_noise=tube_limits.input_noise,
            margin=self._margin,
        )
        tube.exact_guided_disk = self._exact_disk
        return tube

    def _handover(self, part: AnglePartition, rel: NDArray[np.float64]) -> list[SectorTube] | None:
        """The guardians' tubes for ``part``, each started at its guardian's state, or None.

        ``rel`` holds the guardians' relative positions (scenario units). A tube is
        accepted only if its QP is feasible at the current state (:meth:`SectorTube.reset`
        succeeds): then its plan keeps the guardian in its closed sector of ``part`` at the
        next step for every evader input, and recursively from there.
        """
        delta = float(self._limits.encirclement_margin) if self._limits is not None else 0.0
        tubes: list[SectorTube] = []
        for m in range(part.n_sectors):
            A, offsets = self._sector_rows(part, m, delta)
            tube = self._tube(A, offsets)
            try:
                tube.reset(rel[m] / self._unit)
            except InfeasibleError:
                return None
            tubes.append(tube)
        return tubes

    def _guardian_angles(
        self, observation: Observation
    ) -> tuple[AnglePartition, NDArray[np.float64], NDArray[np.float64]] | None:
        """The partition in force, the guardians' relative positions and unwrapped angles.

        None before :meth:`reset` or when a guardian is not near its own sector
        (:func:`_unwrapped_angles`): then no re-partition is tried.
        """
        part = self.partition
        if part is None:
            return None
        rel = observation.pursuers[self.guardians] - observation.evader
        alpha = _unwrapped_angles(rel, part)
        return None if alpha is None else (part, rel, alpha)

    def _repartition(self, observation: Observation) -> None:
        """Re-solve the partition; adopt it only if every guardian's tube starts (verified).

        ``"heading"``: the heading is the evader's last step ``e(t) - e(t-1)`` (its input is
        unknown; the last one is the prediction). If it points within
        :data:`REPARTITION_TRIGGER` of a boundary ray of the partition in force,
        :func:`encircle.partition.heading_partition` is solved for the two guardians
        nearest to the heading in angle (nearest first). ``"centred"``: if a guardian is
        within :data:`REPARTITION_TRIGGER` (in angle) of a ray of its sector,
        :func:`encircle.partition.centred_partition` of the guardians' current angles.

        A candidate is adopted only if (a) it satisfies Theorem 1 and holds each guardian
        strictly inside its own sector (verified by the partition functions), (b) it
        improves the clearance that triggered it, and (c) every guardian's tube starts from
        its current state for the candidate's sector (:meth:`_handover`). Then, by (c)
        and the tube's one-step property, every guardian is in its closed sector of the new
        partition at ``t + 1`` for every evader input, and the new tubes are recursively
        feasible from there, so Theorem 1 keeps encirclement exactly as with the ``t = 0``
        partition. Otherwise nothing changes and the tubes in force continue (recursively
        feasible). The guardians themselves never change (no sector goes uncovered).
        """
        state = self._guardian_angles(observation)
        if state is None:
            return
        part, rel, alpha = state
        e0, e1 = observation.evader.item(0), observation.evader.item(1)
        M = part.n_sectors
        phi = part.boundaries
        if self.repartition_used == "centred":
            ends = phi + part.widths
            clear = float(np.min(np.minimum(alpha - phi, ends - alpha)))
            if clear >= REPARTITION_TRIGGER:
                return
            try:
                new = centred_partition(alpha)
            except (NoEGPError, ValidationError):
                return
            nphi = new.boundaries
            nclear = float(np.min(np.minimum(alpha - nphi, nphi + new.widths - alpha)))
            if nclear <= clear:
                return
            tubes = self._handover(new, rel)
            if tubes is not None:
                self.partition, self.tubes = new, tubes
                self.partition_log.append((int(observation.t), new))
            return
        prev = self._prev_evader
        if prev is None:
            return
        d0, d1 = e0 - prev[0], e1 - prev[1]
        if math.hypot(d0, d1) <= 1e-9 * self._unit:
            return
        psi = math.atan2(d1, d0)
        edges = np.concatenate([[0.0], np.cumsum(part.widths)])
        off = float(np.mod(psi - part.start, 2.0 * math.pi))
        k = int(np.clip(np.searchsorted(edges, off, side="right") - 1, 0, M - 1))
        hclear = min(off - float(edges[k]), float(edges[k + 1]) - off)
        if hclear >= REPARTITION_TRIGGER:
            return
        gap = np.abs([math.remainder(psi - float(a), 2.0 * math.pi) for a in alpha])
        for m in [int(i) for i in np.argsort(gap, kind="stable")[:2]]:
            try:
                cand, b = heading_partition(alpha, psi, m, clearance=REPARTITION_CLEARANCE)
            except (NoEGPError, ValidationError):
                continue
            if b <= hclear:
                continue
            tubes = self._handover(cand, rel)
            if tubes is None:
                continue
            self.partition, self.tubes = cand, tubes
            self.partition_log.append((int(observation.t), cand))
            return

    def _repartition_to(self, observation: Observation, guide: NDArray[np.float64]) -> None:
        """``repartition="guidance"``: a partition whose tightened sectors hold the targets.

        The targets are the guardians' positions after their guidance inputs,
        ``p + g - e``; :func:`encircle.partition.target_partition` finds the partition
        (Theorem 1, each guardian in its own sector now) that keeps the targets farthest
        inside the tightened sectors, and it is adopted only if it improves on the
        partition in force and every guardian's one-step set ``F(x)`` for its new sector is
        not empty at its current state (Lemma 2, through a guided-only copy of its tube,
        :meth:`~encircle.tube.SectorTube.retargeted` and
        :meth:`~encircle.tube.SectorTube.guided_start`): the guarantee is then that of the
        partition at ``t = 0``. The tubes' counters carry over to the copies.
        """
        # the guardians' unwrapped angles (None: out of order, no re-partition) are needed
        # only past the exit for held targets, the usual step: computed there. Either
        # test returns without a change, so their order changes nothing (a guardian whose
        # offset overflows, where the angles would raise, makes its radius not finite and
        # the held test false, and its tube's guided step raises this step regardless).
        part = self.partition
        if part is None:
            return
        rel = observation.pursuers[self.guardians] - observation.evader
        L = self._unit
        M = part.n_sectors
        phi = part.boundaries
        y = (rel + guide[self.guardians]) / L
        radius = np.hypot(y[:, 0], y[:, 1])
        rad = radius.tolist()
        if any(r <= 0 for r in rad):
            return
        # the tightening of each tube (distance kept from its rays, units of u_e), fixed
        # for a list of tubes: computed once per list
        if self._tightening[0] is not self.tubes:
            s_new = np.array([float(np.max(-t.tightened_state_set()[1][:2])) for t in self.tubes])
            self._tightening = (self.tubes, np.maximum(s_new, 0.0))
        beta = np.arcsin(np.minimum(1.0, self._tightening[1] / radius))
        tau = np.arctan2(y[:, 1], y[:, 0])
        if self._targets_held(part, phi.tolist(), rad, beta.tolist(), tau.tolist()):
            return
        alpha = _unwrapped_angles(rel, part)
        if alpha is None:
            return
        # the clearance of the targets in the partition in force
        ends = phi + part.widths
        tt = phi + np.array(
            [math.remainder(float(tau[m]) - float(phi[m]), 2.0 * math.pi) for m in range(M)]
        )
        short = np.maximum(phi + beta - tt, 0.0) + np.maximum(tt + beta - ends, 0.0)
        now = float(np.dot(radius, short))
        if now <= 0.0:
            return
        try:
            cand, short = target_partition(alpha, tau, beta, radius)
        except (NoEGPError, ValidationError):
            return
        if short >= now - 1e-9:
            return
        # the handover of Lemma 2: each guardian's one-step set of its new sector is not
        # empty at its current state (a guided-only copy of its tube, SectorTube.retargeted),
        # with the margin in force (the user's, plus what is left of the budget)
        tubes = self._tighten(cand, rel / L, guide[self.guardians] / L, self._delta_now)
        if tubes is None:
            return
        self.partition, self.tubes = cand, tubes
        self.partition_log.append((int(observation.t), cand))

    @staticmethod
    def _targets_held(
        part: AnglePartition,
        phi: list[float],
        radius: list[float],
        beta: list[float],
        tau: list[float],
    ) -> bool:
        """Whether every target is in its tightened sector (:meth:`_repartition_to`'s exit).

        The shortfalls ``max(phi + beta - tt, 0) + max(tt + beta - ends, 0)`` on floats, with
        the operations of the array form; their weighted sum ``now`` is ``<= 0`` exactly when
        every product ``radius * short`` is 0 (the terms are not negative; a NaN makes both
        false), so this decides the early return as ``now <= 0`` does, without the arrays.
        """
        two_pi = 2.0 * math.pi
        for p, w, r, b, t in zip(phi, part.widths.tolist(), radius, beta, tau, strict=True):
            tt = p + math.remainder(t - p, two_pi)
            short = max(p + b - tt, 0.0) + max(tt + b - (p + w), 0.0)
            if r * short != 0.0:
                return False
        return True

    def _spend_margin(self, observation: Observation, guide: NDArray[np.float64]) -> None:
        """Loosen the tubes to the margin :meth:`_budget_margin` of this step, if it starts.

        The copies are adopted only if every guardian's one-step set is non-empty (always
        so, by the nesting of :meth:`_budget_margin`, up to rounding); otherwise the tubes
        in force continue, with their margin.
        """
        target = self._budget_margin(int(observation.t))
        if not target < self._delta_now or self.partition is None:
            return
        L = self._unit
        rel = (observation.pursuers[self.guardians] - observation.evader) / L
        tubes = self._tighten(self.partition, rel, guide[self.guardians] / L, target)
        if tubes is not None:
            self.tubes, self._delta_now = tubes, target

    def _check_model(self, observation: Observation) -> None:
        """Warn, once an episode, when the observed evader moved farther than the model allows.

        Between the last observation acted on (step ``t0``) and this one (``t > t0``) the
        evader can move at most ``(t - t0) u_e`` in the scenario's norm, and each observed
        position is off by at most ``position_noise``, so the observed displacement is at
        most ``(t - t0) u_e + 2 position_noise``, up to a relative 1e-9 and four ulps of the
        positions for rounding. Anything more (a teleport, a sensor glitch, observations of
        another game) voids the guarantee: a :class:`~encircle.errors.GuaranteeWarning`
        says so, and the strategy goes on answering with valid inputs. Observations with
        the same or an earlier ``t`` (asking again, or a look-ahead's branches) are not
        compared.
        """
        e0, e1 = observation.evader.item(0), observation.evader.item(1)
        seen = self._seen
        t = observation.t
        self._seen = (t, e0, e1)
        if seen is None or self._model_warned:
            return
        steps = t - seen[0]
        if steps < 1:
            return
        limits = self._limits
        assert limits is not None
        d0, d1 = abs(e0 - seen[1]), abs(e1 - seen[2])
        moved = (d0 if d0 > d1 else d1) if self._box else math.hypot(d0, d1)
        allowed = steps * limits.evader.radius + 2.0 * limits.position_noise
        if moved <= allowed:
            return
        scale = max(abs(e0), abs(e1), abs(seen[1]), abs(seen[2]))
        if moved <= allowed * (1.0 + 1e-9) + 4.0 * math.ulp(scale):
            return
        self._model_warned = True
        warnings.warn(
            f"{self.name}: the observed evader moved {moved:.6g} in {steps} step(s) "
            f"(from ({seen[1]:.6g}, {seen[2]:.6g}) at t={seen[0]} to ({e0:.6g}, {e1:.6g}) at "
            f"t={t}), more than its speed bound allows ({allowed:.6g}, position noise "
            "included): the observations left the game's model, so the encirclement "
            "guarantee no longer holds for this episode (inputs stay valid; fallbacks are "
            "counted in solver_failures)",
            GuaranteeWarning,
            stacklevel=3,
        )

    def act(self, observation: Observation) -> NDArray[np.float64]:
        """Guardians: tube MPC on their own relative position; chasers: Direct Charge.

        With a ``guidance`` law (the default), :meth:`_act_guided` instead.

        Raises
        ------
        UsageError
            Before :meth:`reset`.
        ValidationError
            If the observation's team size differs from the one at :meth:`reset`.
        """
        if self._limits is None:
            raise UsageError("EGPTubeMPC.act called before reset")
        check_observation(observation, self.name)
        p, e = observation.pursuers, observation.evader
        if p.shape[0] != self._n_pursuers:
            raise ValidationError(
                f"observation has {p.shape[0]} pursuers; egp-tmpc was reset with {self._n_pursuers}"
            )
        self._check_model(observation)
        if self.guardian_rule == "farthest":
            self._reassign(observation)
        if self.guidance_used != "none":
            return self._act_guided(observation)
        u = np.empty_like(p)
        e0, e1 = e.item(0), e.item(1)
        if self.repartition_used != "none":
            self._repartition(observation)
            self._prev_evader = (e0, e1)
        U = self._limits.pursuer
        pl = p.tolist()  # the same floats as p.item(i, k), in one call
        if len(self._chaser_list) > _SCALAR_CHASERS:
            u[self._chasers] = direct_charge_inputs(p[self._chasers], e, U)
        else:
            for i in self._chaser_list:
                p0, p1 = pl[i]
                u[i, 0], u[i, 1] = _toward(U, e0 - p0, e1 - p1)
        # the same arithmetic as ``u[i] = tube.control(p[i] - e).u``, on floats: no
        # per-guardian arrays (the team step's hot path)
        L = self._unit
        if L == 1.0:
            for tube, i in zip(self.tubes, self._guardian_list, strict=True):
                p0, p1 = pl[i]
                u0, u1, _, _ = tube.control_xy(p0 - e0, p1 - e1)
                u[i, 0] = u0
                u[i, 1] = u1
        else:  # the tubes work in units of u_e (see _normalise)
            for tube, i in zip(self.tubes, self._guardian_list, strict=True):
                p0, p1 = pl[i]
                u0, u1, _, _ = tube.control_xy((p0 - e0) / L, (p1 - e1) / L)
                u[i, 0] = u0 * L
                u[i, 1] = u1 * L
        return u

    def _reassign(self, observation: Observation) -> None:
        """``guardian_rule="farthest"``: hand each sector to its farthest pursuer, verified.

        Algorithm 2's rule (module docstring): for each sector of the partition in force,
        the pursuer in it (:meth:`~encircle.partition.AnglePartition.sector_of`, the other
        sectors' guardians excluded) farthest from the evader, if strictly farther than the
        sector's guardian (ties: the guardian, then the lower index). It takes the sector
        only if a tube of the sector starts from its current state
        (:meth:`~encircle.tube.SectorTube.reset`: then it is in its closed sector at the
        next step for every evader input, and recursively feasible from there); otherwise
        the guardian keeps the sector and the attempt is counted in
        :attr:`handovers_refused`. The old guardian becomes a chaser.
        """
        part, limits = self.partition, self._limits
        assert part is not None and limits is not None  # set by reset
        rel = observation.pursuers - observation.evader
        owner = part.sector_of(rel).tolist()
        dist = np.hypot(rel[:, 0], rel[:, 1]).tolist()
        guardians = list(self._guardian_list)
        taken = set(guardians)
        tubes: list[SectorTube] | None = None
        delta = float(limits.encirclement_margin)
        for m, g in enumerate(guardians):
            best, best_d = g, dist[g]
            for j, (o, d) in enumerate(zip(owner, dist, strict=True)):
                if o == m and d > best_d and j not in taken:
                    best, best_d = j, d
            if best == g:
                continue
            A, offsets = self._sector_rows(part, m, delta)
            started = self._first_start(A, offsets, [best], rel, f"sector {m}", [])
            if started is None:
                self.handovers_refused += 1
                continue
            tube = started[1]
            if tubes is None:
                tubes = list(self.tubes)  # a new list: the caches keyed by it start again
            old = tubes[m]
            for k, count in enumerate((old.failures, old.holds, old.rescued, old.guided)):
                self._retired[k] += int(count)
            tubes[m] = tube
            guardians[m] = best
            taken.discard(g)
            taken.add(best)
            self.handovers.append((int(observation.t), m, g, best))
        if tubes is None:
            return
        self.tubes = tubes
        self.guardians = np.array(guardians, dtype=np.intp)
        self._guardian_list = guardians
        n = self._n_pursuers
        self._chasers = np.array([i for i in range(n) if i not in taken], dtype=np.intp)
        self._chaser_list = [int(i) for i in self._chasers]

    def _unit_frame(self, observation: Observation) -> Observation:
        """The observation relative to the evader, in the tubes' units (of ``u_e``).

        Built without :meth:`Observation.make`'s validation: the positions of a validated
        observation are finite, and so are their offsets in units of ``u_e``
        (:meth:`_normalise` refuses positions too large for that); the arrays are fresh
        and made read-only as ``make`` would.
        """
        rel = (observation.pursuers - observation.evader) / self._unit
        rel.setflags(write=False)
        return checked_observation(int(observation.t), _ORIGIN2, rel)

    def _act_guided(self, observation: Observation) -> NDArray[np.float64]:
        """``guidance="intercept"``: parallel navigation, through the tubes for guardians."""
        p, e = observation.pursuers, observation.evader
        e0, e1 = e.item(0), e.item(1)
        hist = self._history
        hist.append((e0, e1))
        if len(hist) > HEADING_WINDOW + 1:
            del hist[0]
        k = len(hist) - 1
        w0 = (e0 - hist[0][0]) / k if k else 0.0
        w1 = (e1 - hist[0][1]) / k if k else 0.0
        if not (math.isfinite(w0) and math.isfinite(w1)):
            w0 = w1 = 0.0
        if self.repartition_used not in ("none", "guidance"):
            self._repartition(observation)
        self._prev_evader = (e0, e1)
        assert self._limits is not None
        U = self._limits.pursuer
        r, box = float(U.radius), U.norm == "inf"
        L = self._unit
        law = self.guidance_used
        if law == "voronoi":
            u = self._voronoi.act(self._unit_frame(observation)) * L
        elif law == "pursuit":
            u = np.array(direct_charge_inputs(p, e, U), dtype=float)
        else:
            rows = [intercept_input(p0 - e0, p1 - e1, w0, w1, r, box) for p0, p1 in p.tolist()]
            if law == "blend":
                uv = self._voronoi.act(self._unit_frame(observation)) * L
                rows = _blend(rows, uv, box)
            u = np.array(rows, dtype=float)
            if law in ("intercept-voronoi", "voronoi-intercept"):
                uv = self._voronoi.act(self._unit_frame(observation)) * L
                idx = self._chasers if law == "intercept-voronoi" else self.guardians
                u[idx] = uv[idx]
        if self.margin_budget_used[0] > 0.0:
            self._spend_margin(observation, u)
        if self.repartition_used == "guidance":
            self._repartition_to(observation, u)
        pl, ul = p.tolist(), u.tolist()  # the same floats as p.item / u.item
        for tube, i in zip(self.tubes, self._guardian_list, strict=True):
            (p0, p1), (g0, g1) = pl[i], ul[i]
            x0, x1 = (p0 - e0) / L, (p1 - e1) / L
            u0, u1, _, _ = tube.guided_xy(x0, x1, g0 / L, g1 / L)
            u[i, 0] = u0 * L
            u[i, 1] = u1 * L
        return u

    def info(self) -> dict[str, Any]:
        """The EGP, the guardians, the tube modes and the solver accounting.

        ``holds``: designed holds (hold mode, both backends report the QP empty: the
        polygon stand-in of ``U`` excludes the exact cancelling input, or rounding);
        ``rescued``: solves the primary backend missed and the second backend answered;
        ``fallbacks``: true fallbacks to the shifted or held plan (also
        :attr:`solver_failures`).
        """
        if self.egp is None:
            return {}
        start = getattr(self, "start_guardians", None) or [int(i) for i in self.guardians]
        taken = set(start)
        out: dict[str, Any] = {
            "egp": self.egp.to_dict(),
            # the roles of t = 0 (with guardian_rule="farthest", "handovers" below changes
            # them: encircle.metrics.guardians_by_frame)
            "guardians": [int(i) for i in start],
            "chasers": [i for i in range(self._n_pursuers) if i not in taken],
            "tube_mode": self.tubes[0].mode if self.tubes else None,
            "horizon": self.tube_settings.horizon,
            "holds": int(sum(t.holds for t in self.tubes)) + self._retired[1],
            "rescued": int(sum(t.rescued for t in self.tubes)) + self._retired[2],
            "fallbacks": self.solver_failures,
        }
        if self.guardian_rule == "farthest":
            out["guardian_rule"] = self.guardian_rule
            out["handovers"] = [
                {"t": t, "sector": m, "from": a, "to": b} for t, m, a, b in self.handovers
            ]
            out["handovers_refused"] = self.handovers_refused
        if self.formulation != "paper" or self.partition_rule != "paper":
            assert self.partition is not None
            out["formulation"] = self.formulation
            out["partition"] = self.partition_log[0][1].to_dict()
            out["replacements"] = list(self.replacements)
            out["repartition"] = self.repartition_used
            out["guidance"] = self.guidance_used
            out["guided"] = int(sum(t.guided for t in self.tubes)) + self._retired[3]
            frac, beta0, tau = self.margin_budget_used
            out["margin_budget"] = {"share": frac, "start": beta0, "tau": tau}
            out["partitions"] = [{"t": t, **q.to_dict()} for t, q in self.partition_log]
            out["tube"] = {
                "halfplanes": [
                    {"A": t.A.tolist(), "b": (t.tightened_state_set()[1] * self._unit).tolist()}
                    for t in self.tubes
                ]
            }
        return out

    @property
    def solver_failures(self) -> int:
        """True fallbacks (shifted or held plan after a failed solve), over the guardians.

        (With ``guardian_rule="farthest"``, the tubes handed over count too.)
        """
        return int(sum(t.failures for t in self.tubes)) + self._retired[0]
