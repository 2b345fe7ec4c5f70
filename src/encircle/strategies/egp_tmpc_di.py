r"""Algorithm 2 with double-integrator pursuers: EGP, one RPI tube per guardian, chasers.

The same plan as :mod:`encircle.strategies.egp_tmpc` (the paper's Algorithm 2), with
pursuers whose state is ``(p, v)`` and whose input is an acceleration
(:mod:`encircle.dynamics.double_integrator`; acceleration in the box or disk of radius
``accel_limit``, velocity in that of radius ``pursuer_speed``):

1. At ``t = 0`` the team computes an encirclement guaranteed partition (Algorithm 1,
   :func:`encircle.partition.find_egp`, with the centred boundaries of
   :func:`encircle.partition.centred_partition`), which picks one **guardian** per sector.
2. Each guardian runs the double-integrator tube MPC of its sector
   (:class:`encircle.tube.double_integrator.DITube`: RPI error set ``F``, ancillary gain
   ``K``, tightened sector, velocity and input sets, terminal constraint at rest) on its
   own relative state ``x = (p - e, v)``, in the tube's units: the game's own when
   ``2**-10 <= u_e <= 2**10``, else lengths times the power of two :func:`tube_scale`
   (exact; the tube's tolerances are absolute, so it needs ``u_e`` near 1).
3. Every other pursuer is a **chaser**: it tracks full speed toward an intercept point of
   the evader under the acceleration bound (:func:`intercept_velocity`,
   :func:`~encircle.strategies._di_tracking.track_velocity`).

The start: feasibility region
-----------------------------
A double integrator cannot stop at once: a guardian that starts fast toward a ray of its
sector may not be able to keep the nominal state in the tightened sector, and the tube
cannot start. :meth:`EGPTubeMPCDI.reset` therefore checks, for every sector, that the
guardian's tube QP is feasible at its current relative position *and velocity*
(:meth:`DITube.can_start`, exact: the QP's feasibility at that state). A sector whose EGP
guardian cannot start tries the sector's other pursuers (farthest from its rays first),
then partitions with more sectors (every ``M`` from ``sectors`` to ``N``); when every
choice fails the start is refused with an :class:`~encircle.errors.InfeasibleError` whose
one line names each sector's guardian, the reason (outside the sector, too fast, too close
to the boundary for the tube, or too fast toward the boundary to brake) and what would work
(starting that guardian at rest, or a larger ``accel_limit``, each verified before it is
suggested).

The guarantee (proof outline)
-----------------------------
*Claim.* If :meth:`EGPTubeMPCDI.reset` succeeds, the evader is in the closed convex hull of
the pursuers at every step, for every evader input in ``W``, up to capture.

*Proof.* Each guardian's tube is recursively feasible (the shifted plan, proof in
:mod:`encircle.tube.double_integrator`: terminal state at rest is an equilibrium of the
nominal system, the error ``x - z_0`` stays in the RPI set ``F`` under every ``w`` in
``W``), and a feasible plan keeps the true relative position in the closed sector
``{q : A_sec q <= 0}`` (``x = z_0 + s`` with ``z_0`` in the sector tightened by the
position projection of ``F``). A failed solve uses the shifted plan, which is feasible by
the same argument. So every guardian stays in its closed sector at every step, and
Theorem 1 (the EGP's sectors each at most ``pi``, adjacent ones together at most ``pi``)
puts the evader in the closed hull of the guardians, hence of all pursuers. The chasers
play no part in the guarantee; the velocity bound is kept by every pursuer (guardians: the
tightened velocity set; chasers: the convexity argument of
:mod:`~encircle.strategies._di_tracking`). QED.

Checked at every step
---------------------
Two checks per guardian and step, each with a membership *certificate*: lifted errors
``y_j`` in the planar set ``F_1`` with ``x - z = sum_j y_j (x) g_j``, verified facet by
facet by :meth:`~encircle.tube.rpi.ErrorSet.certificate_violation` (at most
:data:`CERT_TOL`; when no certificate verifies, :meth:`~encircle.tube.rpi.ErrorSet.contains`
decides: exact facets for the box, a linear program for the disk).

* *The invariance itself*: the previous plan shifted one step, ``z = A z_0(t-1) + B
  c_0(t-1)``, against the state the evader actually produced. Its certificate is the
  previous one propagated, ``y_j' = A_1K y_j + xi_j g_1`` with ``w = e(t) - e(t-1) =
  sum_j xi_j g_j`` (:meth:`~encircle.tube.rpi.ErrorSet.propagate_certificate`): that every
  ``y_j'`` stays in ``F_1`` is the RPI property along the played trajectory, not a
  restatement of a QP constraint. Violations: ``shift_violations``.
* *The plan used*: ``x - z_0`` with the QP's own lifting as certificate (the shifted
  plan's propagated one after a fallback). Violations: ``rpi_violations``.

Both must be 0, as must ``state_violations`` (a guardian outside its closed sector or
faster than ``pursuer_speed``), all reported by :meth:`EGPTubeMPCDI.info`.

Choices (where the paper and the issue leave room)
--------------------------------------------------
* Noise and an encirclement margin are refused (:class:`~encircle.errors.
  ValidationError`): the double-integrator tube is built for the evader's input alone and
  for the closed sectors.
* The tube weights: ``Q = I_4``, ``R = I_2``, ``P = 3 I_4`` of
  :class:`~encircle.tube.double_integrator.DITube` (the scenario's ``[tube]`` table gives
  ``horizon`` and ``disk_sides``; its ``Q, R, P`` are for the single integrators' position
  state and are not used). ``Q``, ``R``, ``P`` may be passed as options.
* Guardians keep their sectors for the whole game (as in :mod:`~encircle.strategies.
  egp_tmpc`): a switch would not come with a shifted plan.
* Chasers (``chaser="intercept"``, default): the desired velocity is full speed toward the
  point where a pursuer at full speed meets the evader if the evader keeps the velocity it
  showed at the last step (Euclidean intercept; pure pursuit when there is none), tracked
  as ``sat_A(v_des - v)``. This is a lead-pursuit heuristic, not a time-optimal control;
  ``chaser="direct"`` tracks full speed at the evader's current position (Direct Charge
  under the same dynamics).
"""

from __future__ import annotations

import math
from typing import Any, NoReturn

import numpy as np
from numpy.typing import NDArray

from encircle._validate import as_int
from encircle.errors import (
    InfeasibleError,
    NoEGPError,
    NotEncircledError,
    UsageError,
    ValidationError,
)
from encircle.geometry import angles
from encircle.observation import Observation
from encircle.partition import EGP, AnglePartition, centred_partition, find_egp
from encircle.scenario import Limits, TubeSettings
from encircle.sets import InputSet
from encircle.strategies._di_tracking import di_velocities, track_velocity
from encircle.strategies.base import PursuitStrategy, check_observation, check_reset
from encircle.strategies.egp_tmpc import tube_settings
from encircle.tube.double_integrator import DIStep, DITube
from encircle.tube.rpi import FEEDBACK_SHARE

__all__ = [
    "EGPTubeMPCDI",
    "CHASERS",
    "CERT_TOL",
    "TUBE_SCALE_BAND",
    "intercept_velocity",
    "tube_scale",
]

#: Chaser rules: lead pursuit of the evader's last velocity, or Direct Charge.
CHASERS: tuple[str, ...] = ("intercept", "direct")

#: Largest certificate violation accepted as membership of ``F`` (relative; the QP keeps the
#: error in ``(1 - 1e-8) F``, so a solved plan certifies with room ~1e-8; this is
#: :meth:`~encircle.tube.rpi.ErrorSet.contains`'s default tolerance).
CERT_TOL = 1e-9

#: The tubes work in the game's own units while ``2**-TUBE_SCALE_BAND <= u_e <=
#: 2**TUBE_SCALE_BAND`` (``1/8 .. 8``); outside it they work in units scaled by the power
#: of two ``2**k`` that brings ``u_e`` nearest 1 (:func:`tube_scale`). The tube's
#: tolerances (the QP backends' primal tolerance 1e-10, the margin ``eps = 1e-7 u_e``)
#: are absolute, so a game at ``u_e = 1e-6`` would otherwise have DAQP's answers rejected
#: and every step rescued, and one at ``u_e = 1e6`` refused at the start. In the disk norm
#: the rescues start already at ``u_e = 16`` (37 in the paper's episode at 100, a thousand
#: at 500) and from about 650 the start is refused: the band was ``2**±10`` and is ``2**±3``
#: since. Scaling by a power of two is exact: the scaled game is the same game, in another
#: unit of length (outside the band, ``|k| > TUBE_SCALE_BAND``, a game at ``u_e = 2**k`` is
#: the ``u_e = 1`` game times ``2**k``, bit for bit; inside it the tubes' absolute
#: tolerances act in the game's own units, and the trajectories differ at their level).
TUBE_SCALE_BAND = 3


def tube_scale(evader_speed: float) -> float:
    """The power of two the tubes scale lengths by for this ``u_e`` (see :data:`TUBE_SCALE_BAND`).

    1 when ``u_e`` is 0, not finite or within ``2**-TUBE_SCALE_BAND .. 2**TUBE_SCALE_BAND``;
    otherwise ``2**-round(log2(u_e))``.
    """
    u = float(evader_speed)
    if not (math.isfinite(u) and u > 0.0):
        return 1.0
    k = math.log2(u)
    if -TUBE_SCALE_BAND <= k <= TUBE_SCALE_BAND:
        return 1.0
    return math.ldexp(1.0, -round(k))


def intercept_velocity(
    d: NDArray[np.float64], w: NDArray[np.float64], U: InputSet
) -> NDArray[np.float64]:
    """Full speed (in ``U``) toward where the evader at offset ``d`` moving at ``w`` is met.

    Solves ``||d + w tau||_2 = u_p tau`` for the least ``tau >= 0`` (``u_p`` the radius of
    ``U``); with no solution (the evader faster than ``u_p`` and moving away) the aim is
    the evader itself. Returns ``U.full_speed`` of the aim offset (0 for a zero offset).
    """
    r = U.radius
    a = r * r - float(w @ w)
    b = float(d @ w)
    c = float(d @ d)
    aim = d
    if a > 1e-12 * r * r:
        disc = b * b + a * c
        tau = (b + math.sqrt(disc)) / a
        aim = d + w * tau
    res: NDArray[np.float64] = np.asarray(U.full_speed(aim))
    return res


class EGPTubeMPCDI(PursuitStrategy):
    """Algorithm 2 for double-integrator pursuers (``"egp-tmpc"`` on such a scenario).

    Parameters
    ----------
    tube : TubeSettings or dict, optional
        Its ``horizon`` and ``disk_sides`` are used (module docstring, Choices).
        A table names only fields of :class:`~encircle.scenario.TubeSettings`, else a
        ``ValidationError`` names the unknown ones
        (:func:`~encircle.strategies.egp_tmpc.tube_settings`).
    sectors : int
        Number of EGP sectors ``M`` to try first (at least 4).
    chaser : {"intercept", "direct"}
        The chasers' rule (module docstring).
    feedback_share : float
        Share of ``accel_limit`` the ancillary feedback may use
        (:func:`~encircle.tube.rpi.choose_poles`).
    Q, R, P : float or array_like, optional
        Tube weights (``DITube``'s defaults ``1, 1, 3``).
    solver : str
        QP backend of the tubes.
    hints : bool
        Whether a refused start says what would work (starting at rest, a larger
        ``accel_limit``; each verified, which builds more tubes). Off for samplers that
        only need to know whether a start is feasible.
    """

    name = "egp-tmpc"

    def __init__(
        self,
        tube: TubeSettings | dict[str, Any] | None = None,
        sectors: int = 4,
        chaser: str = "intercept",
        feedback_share: float = FEEDBACK_SHARE,
        Q: Any = 1.0,
        R: Any = 1.0,
        P: Any = 3.0,
        solver: str = "daqp",
        hints: bool = True,
    ) -> None:
        self.tube_settings = tube_settings(tube)
        self.sectors = as_int(sectors, "sectors", minimum=4)
        if chaser not in CHASERS:
            raise ValidationError(f"chaser must be one of {CHASERS}, got {chaser!r}")
        self.chaser = chaser
        self.feedback_share = float(feedback_share)
        self._weights = {"Q": Q, "R": R, "P": P}
        self.solver = solver
        self.hints = bool(hints)
        self.egp: EGP | None = None
        self.partition: AnglePartition | None = None
        self.guardians: NDArray[np.intp] = np.zeros(0, dtype=np.intp)
        self.tubes: list[DITube] = []
        self._chasers: list[int] = []
        self._limits: Limits | None = None
        self._A: InputSet | None = None
        self._n = 0
        #: Lengths in the tubes are the world's times this power of two (:func:`tube_scale`).
        self._scale = 1.0
        self.replacements: list[str] = []
        self._reset_counters()

    def _reset_counters(self) -> None:
        self.rpi_violations = 0
        self.shift_violations = 0
        self.state_violations = 0
        self.shift_checks = 0
        self.max_certificate = -math.inf
        self._steps = 0
        self._nominal: list[list[list[float]]] = []
        self._prev_plan: list[
            tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None] | None
        ] = []
        self._prev_evader: NDArray[np.float64] | None = None

    # -- construction of the tubes -------------------------------------------------------------
    def _make_tube(self, A_sec: NDArray[np.float64], limits: Limits, a_max: float) -> DITube:
        """The tube of one sector, in the tubes' units (world lengths times ``_scale``)."""
        ts = self.tube_settings
        c = self._scale
        return DITube(
            A_sec,
            pursuer_speed=limits.pursuer.radius * c,
            accel_limit=a_max * c,
            evader_speed=limits.evader.radius * c,
            norm=limits.norm,
            horizon=ts.horizon,
            disk_sides=ts.disk_sides,
            feedback_share=self.feedback_share,
            solver=self.solver,
            **self._weights,
        )

    def reset(self, observation: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """The EGP, the feasibility check of every guardian's tube, and the tubes.

        Raises
        ------
        ValidationError
            Single-integrator limits (no ``accel_limit``), no velocities in the observation,
            noise or an encirclement margin, fewer pursuers than sectors, or bounds no tube
            can work with (the message says what would).
        NotEncircledError
            No EGP exists (the evader is not strictly encircled).
        InfeasibleError
            No choice of guardians can start its tubes (module docstring).
        """
        check_reset(observation, limits, self.name)
        if limits.accel_limit is None:
            raise ValidationError(
                "the double-integrator egp-tmpc needs limits.accel_limit (double-integrator "
                "pursuers); use the single-integrator egp-tmpc for these limits"
            )
        if limits.position_noise > 0 or limits.input_noise > 0:
            raise ValidationError(
                f"noise (position_noise={limits.position_noise}, input_noise="
                f"{limits.input_noise}) is not supported with double-integrator pursuers; "
                f"set both to 0"
            )
        if limits.encirclement_margin > 0:
            raise ValidationError(
                f"encirclement_margin={limits.encirclement_margin} is not supported with "
                f"double-integrator pursuers (the tube keeps the closed sectors); set it to 0"
            )
        V = di_velocities(observation, "egp-tmpc (double integrator)")
        P, e = observation.pursuers, observation.evader
        n = P.shape[0]
        if n < self.sectors:
            raise ValidationError(
                f"an EGP with sectors={self.sectors} needs at least {self.sectors} pursuers, "
                f"got {n}"
            )
        self._limits = limits
        self._scale = tube_scale(limits.evader.radius)
        self._A = InputSet(float(limits.accel_limit), limits.norm)
        self._n = n
        self._reset_counters()
        self._hint_tubes: dict[tuple[bytes, float], DITube] = {}
        rel = np.asarray(P - e, dtype=float)
        reasons: list[str] = []
        hints: list[str] = []
        picked = None
        for M in range(self.sectors, n + 1):
            egp = find_egp(P, e, M)
            if not egp.exists:
                if self.sectors == M:
                    raise NotEncircledError(f"egp-tmpc cannot start: {egp.reason}")
                continue
            picked = self._start_tubes(egp, rel, V, limits, reasons, hints)
            if picked is not None:
                self.egp = egp
                break
        if picked is None:
            if self._scale != 1.0:
                reasons.append(
                    f"(lengths and speeds above are in the tube's units: the world's times "
                    f"{self._scale:g})"
                )
            self._refuse(reasons, hints)
        self.partition, self.guardians, self.tubes, steps = picked
        self._chasers = [i for i in range(n) if i not in set(self.guardians.tolist())]
        self._first = steps
        self._prev_plan = [None] * len(self.tubes)
        self._prev_evader = np.array(e, dtype=float)

    @staticmethod
    def _refuse(reasons: list[str], hints: list[str]) -> NoReturn:
        works = ("; what would work: " + "; ".join(dict.fromkeys(hints))) if hints else ""
        raise InfeasibleError(
            "egp-tmpc (double integrator) cannot start: " + "; ".join(reasons) + works
        )

    def _start_tubes(
        self,
        egp: EGP,
        rel: NDArray[np.float64],
        V: NDArray[np.float64],
        limits: Limits,
        reasons: list[str],
        hints: list[str],
    ) -> tuple[AnglePartition, NDArray[np.intp], list[DITube], list[DIStep]] | None:
        """Tubes for every sector of ``egp`` (trying other pursuers of a sector), or None."""
        base = egp.require()
        alpha = angles(rel[egp.pursuers])
        a0 = alpha[0]
        try:
            part = centred_partition(a0 + np.mod(alpha - a0, 2.0 * math.pi))
        except NoEGPError:
            part = base
        M = part.n_sectors
        owner = part.sector_of(rel)
        a_max = float(limits.accel_limit)  # type: ignore[arg-type]
        c = self._scale
        guardians: list[int] = []
        tubes: list[DITube] = []
        steps: list[DIStep] = []
        replacements: list[str] = []
        for m in range(M):
            A_sec = part.halfplanes(m)
            tube = self._make_tube(A_sec, limits, a_max)
            first = int(egp.pursuers[m])
            others = [int(j) for j in np.flatnonzero(owner == m) if int(j) != first]
            clearance = {j: -float(np.max(A_sec @ rel[j])) for j in others}
            candidates = [first, *sorted(others, key=lambda j: (-clearance[j], j))]
            started = None
            for j in candidates:
                q, v = rel[j] * c, V[j] * c
                check = tube.can_start(q, v)
                if not check.ok:
                    reasons.append(f"M={M} sector {m} guardian {j}: {check.reason}")
                    if self.hints:
                        hints.extend(self._hints(tube, q, v, limits, a_max, j))
                    continue
                x0 = np.concatenate([q, v])
                try:
                    step = tube.reset(x0)
                except InfeasibleError as exc:  # can_start said yes: only rounding
                    reasons.append(f"M={M} sector {m} guardian {j}: {exc}")
                    continue
                started = (j, step)
                if j != first:
                    replacements.append(f"sector {m}: pursuer {j} replaces {first}")
                break
            if started is None:
                return None
            guardians.append(started[0])
            tubes.append(tube)
            steps.append(started[1])
        self.replacements = replacements
        return part, np.array(guardians, dtype=np.intp), tubes, steps

    def _hints(
        self,
        tube: DITube,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        limits: Limits,
        a_max: float,
        j: int,
    ) -> list[str]:
        """What would let pursuer ``j`` start in ``tube``'s sector, each verified by can_start.

        ``q`` and ``v`` are in the tube's units; ``a_max`` in the world's.
        """
        out: list[str] = []
        if np.any(tube.A_sec @ q > 0):
            return out
        if np.any(v != 0) and tube.can_start(q, np.zeros(2)).ok:
            out.append(f"pursuer {j} starting at rest")
        for factor in (2.0, 4.0):
            key = (tube.A_sec.tobytes(), factor)
            bigger = self._hint_tubes.get(key)
            if bigger is None:
                try:
                    bigger = self._make_tube(tube.A_sec, limits, a_max * factor)
                except ValidationError:
                    continue
                self._hint_tubes[key] = bigger
            if bigger.can_start(q, v).ok:
                out.append(f"accel_limit >= {a_max * factor:g}")
                break
        return out

    # -- the step --------------------------------------------------------------------------------
    def act(self, observation: Observation) -> NDArray[np.float64]:
        """Guardians: their tube's acceleration; chasers: tracked intercept velocity.

        Raises
        ------
        UsageError
            Before :meth:`reset`.
        ValidationError
            If the observation's team size differs from the one at :meth:`reset`, or it
            carries no velocities.
        """
        if self._limits is None or self._A is None:
            raise UsageError("EGPTubeMPCDI.act called before reset")
        check_observation(observation, self.name)
        P, e = observation.pursuers, observation.evader
        if P.shape[0] != self._n:
            raise ValidationError(
                f"observation has {P.shape[0]} pursuers; egp-tmpc was reset with {self._n}"
            )
        V = di_velocities(observation, self.name)
        U = self._limits.pursuer
        out = np.empty((self._n, 2))
        first = self._steps == 0
        w_seen = None if first or self._prev_evader is None else e - self._prev_evader
        nominal: dict[int, list[float]] = {}
        # the tube's units: a power of two times the world's, exact both ways (at c = 1 the
        # products and quotients below return their operands, bit for bit)
        c = self._scale
        w_tube = None if w_seen is None else w_seen * c
        for g, (tube, i) in enumerate(zip(self.tubes, self.guardians.tolist(), strict=True)):
            x = np.concatenate([P[i] - e, V[i]]) * c
            step = self._first[g] if first else tube.control(x)
            out[i] = step.a / c
            self._check(tube, g, x, step, w_tube)
            nominal[i] = (e + step.z0[0:2] / c).tolist()  # z_0's position, world frame
        self._nominal.append([nominal[i] for i in sorted(nominal)])
        w = np.zeros(2) if w_seen is None else np.asarray(self._limits.evader.project(w_seen))
        for i in self._chasers:
            d = e - P[i]
            if self.chaser == "intercept":
                v_des = intercept_velocity(d, w, U)
            else:
                v_des = np.asarray(U.toward(d))
            out[i] = track_velocity(v_des, V[i], self._A)
        self._prev_evader = np.array(e, dtype=float)
        self._steps += 1
        return out

    def _check(
        self,
        tube: DITube,
        g: int,
        x: NDArray[np.float64],
        step: DIStep,
        w: NDArray[np.float64] | None,
    ) -> None:
        """The per-step checks of the module docstring (counted, never raised).

        ``w`` is the evader's last input, ``e(t) - e(t-1)`` (None at ``t = 0``); it, ``x``
        and ``step`` are in the tube's units.
        """
        F = tube.error_set
        prev = self._prev_plan[g]
        shifted_y: NDArray[np.float64] | None = None
        if w is not None and prev is not None:
            z_pred = _nominal_step(prev[0], prev[1])
            s_pred = x - z_pred
            self.shift_checks += 1
            if prev[2] is not None:
                shifted_y = F.propagate_certificate(prev[2], w)
            if shifted_y is None or F.certificate_violation(s_pred, shifted_y) > CERT_TOL:
                shifted_y = None
                if not bool(F.contains(s_pred)):
                    self.shift_violations += 1
        s = x - step.z0
        y = step.y if step.y is not None else shifted_y
        if y is not None and (viol := F.certificate_violation(s, y)) <= CERT_TOL:
            self.max_certificate = max(self.max_certificate, viol)
        elif not bool(F.contains(s)):
            self.rpi_violations += 1
        self._prev_plan[g] = (step.z0, step.c0, y)
        lim = self._limits
        assert lim is not None  # act checked
        if np.any(tube.A_sec @ x[0:2] > 0.0) or not bool(
            lim.pursuer.norm_of(x[2:4]) <= lim.pursuer.radius * self._scale
        ):
            self.state_violations += 1

    def info(self) -> dict[str, Any]:
        """The EGP, guardians, chasers, tube sizes and the per-step checks' counts.

        ``fallbacks`` (also :attr:`solver_failures`): steps on which a guardian's QP failed
        and the shifted plan was used. ``rejected``: backend answers not accepted (not
        optimal, or outside a row's room, :data:`~encircle.tube.double_integrator.ROW_TOL`);
        ``rescued``: those replaced by a verified answer (a cold solve, other tolerances,
        HiGHS).
        ``rpi_violations``: guardian-steps whose error ``x - z_0`` was not certified in
        ``F``; ``shift_violations``: guardian-steps whose shifted previous plan's error was
        not in ``F`` (the invariance); ``state_violations``: a guardian outside its closed
        sector or faster than ``pursuer_speed``. All three
        must be 0.
        """
        if self.egp is None or self.partition is None:
            return {}
        F = self.tubes[0].error_set
        t0 = self.tubes[0]
        c = self._scale  # the tube's sizes below are given in the world's units
        return {
            "dynamics": "double-integrator",
            "egp": self.egp.to_dict(),
            "partition": self.partition.to_dict(),
            "guardians": [int(i) for i in self.guardians],
            "chasers": list(self._chasers),
            "chaser": self.chaser,
            "replacements": list(self.replacements),
            "horizon": t0.K,
            "tube": {
                "poles": list(F.poles),
                "gain": F.k.tolist(),
                "terms": int(F.terms),
                "hausdorff_bound": float(F.hausdorff_bound) / c,
                "position_extent": float(F.position_extent) / c,
                "velocity_extent": float(F.velocity_extent) / c,
                "feedback_accel": float(F.feedback_accel) / c,
                "velocity_room": float(t0.velocity_room) / c,
                "input_room": float(t0.input_room) / c,
                "sector_tightening": [(-t.sector_bounds / c).tolist() for t in self.tubes],
                # the nominal position z_0 of each guardian (columns in increasing pursuer
                # index) at every step played, world frame: the tube is z_0 + F
                "nominal": [list(row) for row in self._nominal],
            },
            "steps": self._steps,
            "fallbacks": self.solver_failures,
            "holds": 0,
            "rescued": int(sum(t.rescued for t in self.tubes)),
            "rejected": int(sum(t.rejected for t in self.tubes)),
            "rpi_violations": self.rpi_violations,
            "shift_violations": self.shift_violations,
            "shift_checks": self.shift_checks,
            "state_violations": self.state_violations,
            "max_certificate_violation": (
                None if self.max_certificate == -math.inf else float(self.max_certificate)
            ),
        }

    @property
    def solver_failures(self) -> int:
        """True fallbacks (the shifted plan after a failed solve), over the guardians."""
        return int(sum(t.failures for t in self.tubes))


def _nominal_step(z0: NDArray[np.float64], c0: NDArray[np.float64]) -> NDArray[np.float64]:
    """``A z_0 + B c_0`` of the nominal double integrator, as the tube computes it."""
    q = (z0[0:2] + z0[2:4]) + 0.5 * c0
    v = z0[2:4] + c0
    return np.concatenate([q, v])
