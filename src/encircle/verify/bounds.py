"""A proven upper bound on the capture step (Lemmas 1-3 of docs/verification.md).

Capture-time bound (:func:`capture_bound`)
------------------------------------------
See ``docs/verification.md`` for the statements and proofs; its Lemmas 1 to 3 are cited here
(the paper has no lemmas, and ``docs/capture.md`` numbers other ones). Lemma 1: a Direct-Charge
pursuer (a chaser of egp-tmpc-paper, or of egp-tmpc where no guidance law is in force, or
any pursuer of direct-charge) closes in by
``Delta = u_p - u_e`` (Euclidean norm) or ``Delta = u_p - sqrt(2) u_e`` (box norm) per step,
so if ``Delta > 0`` and the landing residual (``u_e``, resp. ``sqrt(2) u_e``) is at most
``r_c`` the capture step is at most ``ceil((||p^c_0 - e_0|| - r_c) / Delta)``. Lemma 2: a
guardian in sector ``m`` is never closer to the evader than ``dist(0, X_bar_m) - R_S``
(``R_S`` the Euclidean radius of the tube's error set), so with no chasers and every such
floor above ``r_c`` capture is impossible. Lemma 3: with ``Q = qI``, ``P = pI``,
``lambda_max(R) < p``, slack mode, and the guardian's QP never falling back, its TMPC cost
minus ``(Kq + p) d^2`` is a Lyapunov function that decreases by a computable amount per
step until the capture level; summing over levels gives a step bound. The smallest
applicable bound is reported; when none applies, the falsifier's longest survival is the
(empirical) worst case. Default egp-tmpc in the disk norm, and at ``u_p = u_e`` in either
norm, follows a guidance law (its chasers are not Direct Charge) and re-partitions (its
sectors change): no lemma applies there, and none is claimed.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle._validate import as_int
from encircle.episode import Episode
from encircle.errors import EncircleError, InfeasibleError, ValidationError
from encircle.partition import find_egp
from encircle.scenario import Limits, Scenario, TubeSettings
from encircle.tube import SectorTube

__all__ = ["CaptureBound", "capture_bound"]

#: Relative slack subtracted from proven distance floors and added to proven step bounds,
#: for the rounding of positions (a few ulps of their magnitude per step) and of the
#: projection of the tube's input onto ``U`` (see :mod:`encircle.tube`).
_BOUND_RTOL = 1e-9


@dataclass(frozen=True)
class CaptureBound:
    """An upper bound on the capture step of a game, or why none is proven.

    Attributes
    ----------
    steps : int or None
        Proven upper bound on the capture step (``Episode.capture_step``), or None: the
        smaller of ``chaser_steps`` and the guardians' bounds.
    proven : bool
        Whether something was proven: a bound (``steps``), or that capture is impossible.
    method : str
        Which argument gives ``steps``: ``"captured-at-start"``, ``"chaser"`` (Lemma 1 of
        ``docs/verification.md``), ``"guardian"`` (Lemma 3); or ``"impossible"``
        (capture proven impossible, Lemma 2), ``"unavailable"`` (the strategy cannot
        start) or ``"none"``.
    rate : float
        Guaranteed decrease per step of a chaser's distance, ``Delta`` (NaN if unused).
    pursuer : int or None
        The pursuer whose argument gives ``steps``.
    capture_possible : bool or None
        False when capture is proven impossible; None when unknown.
    guardian_floor : tuple of float
        For egp-tmpc, per sector: a proven lower bound on the guardian's distance from the
        evader at every step, ``dist(0, X_bar_m) - R_S`` (Lemma 2).
    chaser_steps : int or None
        Lemma 1's bound (the best chaser), if it applies.
    guardian_steps : tuple of (int or None)
        For egp-tmpc, per sector: Lemma 3's bound, valid for an episode in which that
        guardian's QP never fell back (``Episode.solver_failures == 0`` is sufficient).
    reason : str
        One sentence: what was proven, or what is missing.
    """

    steps: int | None
    proven: bool
    method: str
    rate: float = math.nan
    pursuer: int | None = None
    capture_possible: bool | None = None
    guardian_floor: tuple[float, ...] = ()
    chaser_steps: int | None = None
    guardian_steps: tuple[int | None, ...] = ()
    reason: str = ""

    def applicable_steps(self, episode: Episode) -> int | None:
        """The proven bound that applies to ``episode`` (guardian bounds need no failures)."""
        if self.method == "captured-at-start":
            return self.steps
        found = [] if self.chaser_steps is None else [self.chaser_steps]
        if episode.solver_failures == 0:
            found += [g for g in self.guardian_steps if g is not None]
        return min(found) if found else None

    def exceeded_by(self, episode: Episode) -> bool:
        """Whether ``episode`` went on uncaptured past the bound that applies to it."""
        bound = self.applicable_steps(episode)
        if bound is None:
            return False
        if episode.captured and episode.capture_step is not None:
            return episode.capture_step > bound
        return episode.steps > bound

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form."""
        d = asdict(self)
        d["guardian_floor"] = list(self.guardian_floor)
        d["guardian_steps"] = list(self.guardian_steps)
        d["rate"] = None if math.isnan(self.rate) else self.rate
        return d


def _chaser_rate(limits: Limits) -> tuple[float, float]:
    """``(Delta, landing)`` of the chaser argument (docs/verification.md, Lemma 1)."""
    u_p, u_e = limits.pursuer.radius, limits.evader.radius
    if limits.pursuer.norm == "2":
        return u_p - u_e, u_e
    return u_p - math.sqrt(2.0) * u_e, math.sqrt(2.0) * u_e


def _nearest_point(A: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """The point of ``{z : A z <= b}`` (two rows, non-empty) nearest to the origin."""
    if np.all(b >= 0):
        return np.zeros(2)
    tol = 1e-12 * max(1.0, float(np.max(np.abs(b))))
    best: NDArray[np.float64] = np.zeros(2)
    best_d = math.inf
    for i in range(2):
        a = A[i]
        z = a * (b[i] / float(a @ a))
        if np.all(A @ z <= b + tol) and float(np.hypot(*z)) < best_d:
            best, best_d = z, float(np.hypot(*z))
    if abs(float(np.linalg.det(A))) > 1e-12:
        apex = np.asarray(np.linalg.solve(A, b), dtype=float)
        if float(np.hypot(*apex)) < best_d:
            best = apex
    return best


@dataclass(frozen=True)
class _TubeGeometry:
    """The sets of one guardian's QP, as Euclidean numbers (docs/verification.md)."""

    tube: SectorTube
    c: NDArray[np.float64]  # nearest point of X_bar to the evader
    d: float  # |c|
    r_s: float  # Euclidean radius of the error set S (+) eps B (its polygon for the disk)
    rho: float  # radius of a Euclidean ball inside U_bar (0 in hold mode)


def _tube_geometry(A: NDArray[np.float64], limits: Limits, settings: TubeSettings) -> _TubeGeometry:
    # the sets of encircle.tube (see its module docstring): S (+) eps B is the box of
    # half-width u_e + eps, or the polygon circumscribed about the disk of radius u_e + eps;
    # U_bar is the box of half-width room, or the polygon inscribed in the disk of radius room
    tube = SectorTube(A, limits, settings)
    A_bar, b_bar = tube.tightened_state_set()
    c = _nearest_point(A_bar, b_bar)
    u_e, u_p, eps = limits.evader.radius, limits.pursuer.radius, tube.eps
    if limits.norm == "2":
        cos = math.cos(math.pi / settings.disk_sides)
        r_s = (u_e + eps) / cos
        rho = (u_p - r_s) * cos
    else:
        r_s = math.sqrt(2.0) * (u_e + eps)
        rho = u_p - (u_e + eps)
    if tube.mode != "slack":
        rho = 0.0
    return _TubeGeometry(tube, c, float(np.hypot(*c)), r_s, max(rho, 0.0))


def _guardian_floor(geo: _TubeGeometry, scale: float) -> float:
    """``dist(0, X_bar) - R_S`` for one sector (docs/verification.md, Lemma 2)."""
    return geo.d - geo.r_s - _BOUND_RTOL * scale


#: Ratio of consecutive levels of the Lyapunov function in Lemma 3's step count.
_LEVEL_RATIO = 0.95


def _guardian_steps(
    geo: _TubeGeometry, x0: NDArray[np.float64], settings: TubeSettings, r_c: float
) -> tuple[int | None, str]:
    """Lemma 3 of docs/verification.md: the TMPC cost as a Lyapunov function."""
    Q, R, P = (np.asarray(m, dtype=float) for m in (settings.Q, settings.R, settings.P))
    if not (Q[0, 1] == 0 and Q[0, 0] == Q[1, 1] and P[0, 1] == 0 and P[0, 0] == P[1, 1]):
        return None, "Lemma 3 needs Q and P to be multiples of the identity"
    q, p = float(Q[0, 0]), float(P[0, 0])
    r_bar = max(float(np.linalg.eigvalsh(R)[-1]), 0.0)
    if not r_bar < p:
        return None, "Lemma 3 needs lambda_max(R) < P"
    rho, d, K = geo.rho, geo.d, settings.horizon
    if rho <= 0:
        return None, "hold mode: the nominal cannot move (u_p too close to u_e)"
    if d + geo.r_s >= r_c:
        return None, (
            f"the tightened apex ({d:.4g}) plus the error radius ({geo.r_s:.4g}) is not "
            f"inside r_c = {r_c:g}: this guardian alone cannot force capture"
        )
    tube = geo.tube
    try:
        tube.reset(x0)
    except InfeasibleError:
        return None, "the tube cannot start"
    plan = tube.plan
    if plan is None:  # pragma: no cover - reset succeeded
        return None, "no plan"
    z, v = plan
    J = float(np.einsum("ki,ij,kj->", z[:K], Q, z[:K]) + np.einsum("ki,ij,kj->", v, R, v))
    J += float(z[K] @ P @ z[K])
    weight = K * q + p
    V = max(J - weight * d * d, 0.0)
    V_cap = q * ((r_c - geo.r_s) ** 2 - d * d)
    ks = np.arange(K + 1, dtype=float)
    w = np.concatenate([np.full(K, q), [p]]) / weight
    tail = r_bar * K * rho * rho

    weights = [q] * K + [p]

    def e_min(level: float) -> float:
        # the E with U(sqrt E) = level, a little below (U is increasing): on
        # [j rho, (j+1) rho) U = A delta^2 - B rho delta + tail, with A, B summed over k <= j
        if level <= tail:
            return 0.0
        A = B = 0.0
        for j in range(K + 1):
            A += weights[j]
            B += j * weights[j]
            root = (B * rho + math.sqrt((B * rho) ** 2 + 4.0 * A * (level - tail))) / (2.0 * A)
            if j == K or root < (j + 1) * rho:
                return (root * (1.0 - 1e-12)) ** 2
        raise AssertionError("unreachable")  # pragma: no cover

    def decrease(E: float) -> float:  # D(E) <= V(t) - V(t+1) whenever E(t) >= E
        delta = math.sqrt(E)
        f = float(np.sum(w * np.minimum(E, ks * rho * delta))) - tail / weight
        a = math.sqrt(d * d + E)
        half = 0.5 * (a - d)
        d2 = min((p - r_bar) * min(rho, half) * half, q * (a * a - (0.5 * (a + d)) ** 2))
        return max(q * max(f, 0.0), d2)

    steps, level = 0, V
    while level > V_cap:
        nxt = max(V_cap, level * _LEVEL_RATIO)
        D = decrease(e_min(nxt))
        if not D > 0:
            return None, "no guaranteed decrease near the apex"
        steps += math.floor((level - nxt) / D) + 1
        level = nxt
    return steps, "TMPC cost decreases to the capture level"


def capture_bound(
    scenario: Scenario, strategy: str = "egp-tmpc", *, sectors: int = 4
) -> CaptureBound:
    """A proven upper bound on the capture step, or the reason there is none.

    The bound is for the strategy's other options at their defaults (for egp-tmpc: the
    guardians of ``t = 0`` kept, ``guardian_rule="fixed"``; with ``"farthest"`` a chaser
    may take over a sector, which Lemma 1's argument does not cover).

    Parameters
    ----------
    scenario : Scenario
        The game (initial state, speeds, norm, capture radius, tube settings).
    strategy : str
        ``"egp-tmpc"`` or ``"direct-charge"``; for any other name no bound is derived.
    sectors : int
        The EGP's number of sectors (egp-tmpc's ``sectors`` option).

    Returns
    -------
    CaptureBound
        See ``docs/verification.md`` for the statements and proofs: Lemma 1 (a
        Direct-Charge chaser), Lemma 2 (a guardian's distance floor), Lemma 3 (a guardian's
        TMPC cost as a Lyapunov function; valid while its QP does not fall back).
    """
    if not isinstance(scenario, Scenario):
        raise ValidationError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    if not isinstance(strategy, str):
        raise ValidationError(f"strategy must be a registered name, got {strategy!r}")
    P0, e0 = scenario.pursuers, scenario.evader
    r_c = scenario.capture_radius
    dist = np.hypot(*(P0 - e0).T)
    if float(dist.min()) <= r_c:
        return CaptureBound(
            0,
            True,
            "captured-at-start",
            pursuer=int(np.argmin(dist)),
            capture_possible=True,
            reason="a pursuer is within the capture radius at t = 0",
        )
    if strategy in ("egp-tmpc", "egp-tmpc-paper"):
        as_int(sectors, "sectors", minimum=4)  # checked whatever follows
    elif strategy != "direct-charge":
        return CaptureBound(
            None, False, "none", reason=f"no capture bound is derived for strategy {strategy!r}"
        )
    if scenario.double_integrator:
        return CaptureBound(
            None,
            False,
            "none",
            reason="no capture bound is proven for double-integrator pursuers (the lemmas "
            "of docs/verification.md are for single integrators)",
        )
    if scenario.position_noise > 0 or scenario.input_noise > 0:
        return CaptureBound(
            None,
            False,
            "none",
            reason=(
                f"no capture bound is proven under sensing or actuation noise "
                f"(position_noise={scenario.position_noise:g}, input_noise="
                f"{scenario.input_noise:g}): the lemmas of docs/verification.md are for "
                "exact positions and inputs (a Direct-Charge chaser aiming at a sensed "
                "evader, or moving by a perturbed input, closes in by less than their rate)"
            ),
        )
    limits = scenario.limits
    floors: tuple[float, ...] = ()
    g_steps: tuple[int | None, ...] = ()
    g_notes: list[str] = []
    guardians = np.zeros(0, dtype=np.intp)
    if strategy == "direct-charge":
        chasers = np.arange(scenario.n_pursuers)
    elif strategy in ("egp-tmpc", "egp-tmpc-paper"):
        M = as_int(sectors, "sectors", minimum=4)
        if scenario.n_pursuers < M:
            return CaptureBound(
                None,
                False,
                "unavailable",
                reason=f"egp-tmpc needs at least {M} pursuers, got {scenario.n_pursuers}",
            )
        egp = find_egp(P0, e0, M)
        if not egp.exists or egp.partition is None:
            return CaptureBound(
                None, False, "unavailable", reason=f"egp-tmpc cannot start: {egp.reason}"
            )
        if limits.pursuer.radius < limits.evader.radius:
            return CaptureBound(None, False, "unavailable", reason="egp-tmpc needs u_p >= u_e")
        # the strategy's own start: its guardians and sectors (a guardian whose tube cannot
        # start is replaced by another pursuer of its sector, or more sectors are taken,
        # so they need not be the EGP's), or why it cannot start
        try:
            started = _started(scenario, strategy, M)
        except EncircleError as exc:
            return CaptureBound(
                None, False, "unavailable", reason=f"{strategy} cannot start: {exc}"
            )
        if strategy == "egp-tmpc":
            guided = None if started.guidance_used == "none" else str(started.guidance_used)
            if guided is not None:
                who = (
                    f"egp-tmpc's chasers follow its guidance law ({guided!r}), not Direct "
                    "Charge, and its partition follows the guidance targets"
                    if scenario.n_pursuers > M
                    else f"egp-tmpc's guardians follow its guidance law ({guided!r}) and its "
                    "partition follows the guidance targets"
                )
                return CaptureBound(
                    None,
                    False,
                    "none",
                    reason=(
                        f"{who}: Lemmas 1 and 2 do not apply (they do to egp-tmpc-paper, and to "
                        "egp-tmpc in the box norm at u_p > u_e, where no guidance is in force)"
                    ),
                )
        guardians = np.asarray(started.guardians, dtype=np.intp)
        chasers = np.setdiff1d(np.arange(scenario.n_pursuers), guardians)
        scale = max(1.0, float(np.max(np.abs(P0))), float(np.max(np.abs(e0))))
        part = started.partition
        assert part is not None
        geos = [
            _tube_geometry(part.halfplanes(m), limits, scenario.tube) for m in range(guardians.size)
        ]
        # Lemma 2 holds for both formulations (x(t+1) = z + w with z in X_bar either way)
        floors = tuple(_guardian_floor(g, scale) for g in geos)
        if strategy == "egp-tmpc-paper":
            found = [
                _guardian_steps(g, P0[i] - e0, scenario.tube, r_c)
                for g, i in zip(geos, guardians, strict=True)
            ]
        else:  # Lemma 3 is a statement about the paper's tube QP
            found = [(None, "Lemma 3 is proved for egp-tmpc-paper's formulation") for _ in geos]
        g_steps = tuple(n for n, _ in found)
        g_notes = [note for n, note in found if n is None]
    else:
        return CaptureBound(
            None, False, "none", reason=f"no capture bound is derived for strategy {strategy!r}"
        )
    delta, landing = _chaser_rate(limits)
    norm_text = "u_p - u_e" if limits.norm == "2" else "u_p - sqrt(2) u_e"
    c_steps: int | None = None
    c_best: int | None = None
    if chasers.size == 0:
        c_note = "no chaser"
    elif not delta > 0:
        c_note = f"the chaser rate {norm_text} = {delta:.6g} is not positive ({limits.norm} norm)"
    elif landing > r_c:
        c_note = f"the landing residual {landing:.6g} exceeds r_c = {r_c:g}"
    else:
        per = [
            math.ceil((float(dist[c]) - r_c) / delta * (1.0 + _BOUND_RTOL) + _BOUND_RTOL)
            for c in chasers
        ]
        k = int(np.argmin(per))
        c_steps, c_best = int(per[k]), int(chasers[k])
        c_note = ""
    proven_g = [(n, m) for m, n in enumerate(g_steps) if n is not None]
    best_g = min(proven_g) if proven_g else None
    base = CaptureBound(
        None,
        False,
        "none",
        rate=delta,
        guardian_floor=floors,
        chaser_steps=c_steps,
        guardian_steps=g_steps,
    )
    if c_steps is not None and c_best is not None and (best_g is None or c_steps <= best_g[0]):
        return replace(
            base,
            steps=c_steps,
            proven=True,
            method="chaser",
            pursuer=c_best,
            capture_possible=True,
            reason=(
                f"Direct-Charge pursuer {c_best} closes in by at least {norm_text} = "
                f"{delta:.6g} per step from distance {float(dist[c_best]):.6g}"
            ),
        )
    if best_g is not None:
        n, m = best_g
        return replace(
            base,
            steps=n,
            proven=True,
            method="guardian",
            pursuer=int(guardians[m]),
            capture_possible=True,
            reason=(
                f"the TMPC cost of guardian {int(guardians[m])} (sector {m}) decreases to the "
                f"capture level; valid while its QP does not fall back"
            ),
        )
    if chasers.size == 0 and floors and min(floors) > r_c:
        return replace(
            base,
            proven=True,
            method="impossible",
            capture_possible=False,
            reason=(
                f"no chaser, and every guardian stays farther than {min(floors):.6g} > "
                f"r_c = {r_c:g} from the evader (the apex of its tightened sector)"
            ),
        )
    notes = [c_note, *sorted(set(g_notes))]
    return replace(base, reason="; ".join(n for n in notes if n))


def _started(scenario: Scenario, strategy: str, sectors: int) -> Any:
    """The strategy (egp-tmpc or egp-tmpc-paper) reset on the start, as a game resets it.

    Its :attr:`guardians`, :attr:`partition` and :attr:`guidance_used` are those of
    ``t = 0``. Raises the strategy's error when it cannot start.
    """
    from encircle.observation import Observation
    from encircle.strategies import make_strategy

    started = make_strategy(strategy, scenario, sectors=sectors)
    obs = Observation.make(0, scenario.evader, scenario.pursuers)
    started.reset(obs, scenario.limits, np.random.default_rng(0))
    return started


# -- results -------------------------------------------------------------------------------
