"""Scenario families: random initial states that satisfy the problem's precondition.

Problem 1 starts from "an initialization of the pursuers and the evader satisfying the
encirclement condition". :func:`sample_scenario` draws such initial states from one of four
families, at the scale of the paper's simulation (Sec. V-B: pursuers within about 100 of an
evader at the origin):

``"uniform"``
    Pursuers and evader independently uniform in the box ``[-ARENA, ARENA]^2``.
``"ring"``
    Pursuers on a noisy ring around the evader: bearing ``phi0 + 2*pi*i/N`` plus a jitter
    uniform in ``+-RING_JITTER`` of the spacing ``2*pi/N``, distance ``RING_RADIUS`` times a
    factor uniform in ``1 +- RING_RADIAL_NOISE``; the evader at the origin.
``"clustered"``
    Pursuers on one side of the evader: bearings uniform in an arc of width
    ``CLUSTER_ARC`` (225 degrees) centred on a random direction, distances uniform in
    ``CLUSTER_DISTANCE``. Accepted only when the pursuers still surround the evader (their
    bearings span more than a half-turn), so the evader sits near the long hull edge that
    closes the open side.
``"teams"``
    Several evaders (:func:`sample_teams_start`, ``E = (N - 2) // 4``: 2 for ``N = 10``,
    3 for ``N = 14``), played by :func:`encircle.teams.simulate_teams`.
``"near-degenerate"``
    Pursuers as in ``"uniform"``; the evader is put close to a hull edge: at a point
    uniform in the middle ``NEAR_EDGE_SPAN`` of a random edge (chosen with probability
    proportional to its length), moved inward by a distance uniform in ``(0, u_e]``, so
    that one evader step could take it out of the hull.
``"moving"``
    Double-integrator pursuers (:data:`MOVING_FAMILIES`, needs ``dynamics =
    "double-integrator"`` in the base scenario): the positions of
    :func:`sample_encircled_start` (strictly encircled, an EGP exists, the
    single-integrator tubes start), then initial velocities uniform in the ball of radius
    ``velocity_scale * u_p`` of the scenario's norm (:func:`uniform_ball`; default
    :data:`MOVING_VELOCITY_SCALE`). Velocities are *not* filtered by the
    double-integrator tube's feasibility region: a start where egp-tmpc's tube cannot
    start is played by every strategy, and egp-tmpc's refusal (its
    :class:`~encircle.errors.InfeasibleError`) is recorded as status ``"infeasible"``
    (:mod:`encircle.experiments.executors`), counted in the report's ``not_started``.

Precondition and rejection sampling
-----------------------------------
Every returned scenario has the evader **strictly inside** the pursuers' convex hull
(:func:`~encircle.geometry.hull_margin` greater than :func:`~encircle.geometry.geom_tol`)
and **not yet captured** (every pursuer farther than ``r_c`` from the evader: a game that
is over at ``t = 0`` measures nothing; this second condition is this module's choice, not
the paper's). A draw that misses either condition is discarded and the family draws again,
at most :data:`MAX_TRIES` times; if none is accepted a :class:`~encircle.errors.ScenarioError`
names the family and its parameters. The acceptance rates of the built-in families at
``N >= 4`` are far above ``1 / MAX_TRIES`` (roughly 0.3 to 1), so the bound is reached only
for settings that cannot be satisfied (e.g. a capture radius as large as the arena).

Whether an *encirclement guaranteed partition* exists is not part of the precondition:
egp-tmpc may find none for a valid initial state (most often in ``"near-degenerate"``),
and an experiment records that as an outcome (:mod:`encircle.experiments.executors`).

Random starts for the guarantee (:func:`sample_encircled_start`)
----------------------------------------------------------------
Pursuers uniform in ``[-arena, arena]^2``; the evader either uniform in the same box, or
(with probability ``near_edge``) at a uniform point of the middle half of a random hull
edge moved inward by a distance uniform in ``(0, 2 u_e]`` -- one or two evader steps from
escaping. A draw is rejected unless it satisfies the precondition above, an EGP with
``sectors`` sectors exists and every guardian's tube QP is feasible at ``t = 0``
(egp-tmpc's ``reset`` succeeds): the preconditions of the guarantee.

Random starts with several evaders (:func:`sample_teams_start`)
---------------------------------------------------------------
Pursuers uniform in ``[-arena, arena]^2``; each of the ``E`` evaders drawn like the single
evader above (uniform in the box, or with probability ``near_edge`` within ``2 u_e`` inside
a random edge of the pursuers' hull). A draw is rejected unless every evader satisfies the
precondition w.r.t. all pursuers, the split of :func:`encircle.teams.split_pursuers`
covers every evader (a valid split exists), and every team's egp-tmpc starts (each tube
feasible at ``t = 0``): the preconditions of the per-evader guarantee.

All samplers of the package live here: the figures' configurations
(:func:`encircle.viz.figures.erp_cases`) draw through :func:`uniform_positions` too.

The draws depend only on the generator, the family and ``n_pursuers`` (and on ``u_e`` and
``r_c`` of ``base``): the same generator state gives the same positions for every speed
ratio and norm, so those axes are compared on identical initial states.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from encircle._validate import as_int, as_positive
from encircle.errors import InfeasibleError, NotEncircledError, ScenarioError, ValidationError
from encircle.geometry import convex_hull, geom_tol, hull_margin, nearest_distance
from encircle.observation import Observation
from encircle.scenario import Scenario, TubeSettings
from encircle.sets import NORMS
from encircle.strategies.egp_tmpc import EGPTubeMPC

__all__ = [
    "FAMILIES",
    "TEAM_FAMILIES",
    "MOVING_FAMILIES",
    "MOVING_VELOCITY_SCALE",
    "uniform_ball",
    "team_evaders",
    "ARENA",
    "RING_RADIUS",
    "RING_JITTER",
    "RING_RADIAL_NOISE",
    "CLUSTER_ARC",
    "CLUSTER_DISTANCE",
    "NEAR_EDGE_SPAN",
    "MAX_TRIES",
    "sample_scenario",
    "sample_encircled_start",
    "sample_teams_start",
    "uniform_positions",
    "satisfies_precondition",
]

#: The scenario families, in the order reports list them.
FAMILIES: tuple[str, ...] = ("uniform", "ring", "clustered", "near-degenerate")

#: Families with several evaders (:func:`sample_teams_start`), played by
#: :func:`encircle.teams.simulate_teams`: ``"teams"`` has ``E = team_evaders(N)``.
TEAM_FAMILIES: tuple[str, ...] = ("teams",)


#: Families of double-integrator pursuers with random initial velocities (module
#: docstring); their base scenario must have ``dynamics = "double-integrator"``.
MOVING_FAMILIES: tuple[str, ...] = ("moving",)

#: Default radius of the ``"moving"`` family's initial velocities, as a fraction of
#: ``u_p`` (0.5: the double-integrator campaign's 0.6 at ``u_p = 1.2``).
MOVING_VELOCITY_SCALE = 0.5


def team_evaders(n_pursuers: int) -> int:
    """Evaders of the ``"teams"`` family with ``N`` pursuers: ``E = (N - 2) // 4`` (>= 1).

    ``N = 10`` gives 2 evaders and ``N = 14`` gives 3: four guardians per evader and two
    pursuers to spare, so that a valid split exists for most draws.
    """
    return max(1, (int(n_pursuers) - 2) // 4)


#: Half-width of the box of the ``"uniform"`` and ``"near-degenerate"`` families: the
#: paper's pursuers lie within 90 of the origin on each axis.
ARENA = 100.0

#: Mean distance of the ``"ring"`` pursuers from the evader (the paper's pursuers are 64 to
#: 127 away from it; 80 is a typical value).
RING_RADIUS = 80.0

#: Bearing jitter of the ``"ring"`` family, as a fraction of the spacing ``2*pi/N`` (each
#: pursuer is displaced by up to this fraction either way).
RING_JITTER = 0.35

#: Relative radial noise of the ``"ring"`` family.
RING_RADIAL_NOISE = 0.25

#: Width (radians) of the arc that holds the ``"clustered"`` pursuers' bearings: 225
#: degrees, so the pursuers leave an open side of at least 135 degrees.
CLUSTER_ARC = 1.25 * math.pi

#: Range of the ``"clustered"`` pursuers' distances from the evader.
CLUSTER_DISTANCE = (30.0, 100.0)

#: Fraction of a hull edge, centred on its midpoint, where the ``"near-degenerate"`` evader
#: is placed (keeps it away from the edge's pursuers).
NEAR_EDGE_SPAN = 0.5

#: Upper bound on the draws of :func:`sample_scenario` before it gives up.
MAX_TRIES = 1000


def satisfies_precondition(
    pursuers: NDArray[np.float64], evader: NDArray[np.float64], capture_radius: float
) -> bool:
    """Whether an initial state satisfies the precondition used by the families.

    Parameters
    ----------
    pursuers : ndarray, shape (N, 2)
        Pursuer positions.
    evader : ndarray, shape (2,)
        Evader position.
    capture_radius : float
        ``r_c`` of Definition 2.

    Returns
    -------
    bool
        True iff the evader is strictly inside the convex hull (margin above
        :func:`~encircle.geometry.geom_tol`) and no pursuer is within ``r_c`` of it.
    """
    if hull_margin(pursuers, evader) <= geom_tol(pursuers, evader):
        return False
    return nearest_distance(pursuers, evader) > capture_radius


def uniform_positions(
    rng: np.random.Generator, n: int, half_width: float = ARENA
) -> NDArray[np.float64]:
    """``n`` points uniform in ``[-half_width, half_width]^2`` (one ``rng.uniform`` call)."""
    out: NDArray[np.float64] = rng.uniform(-half_width, half_width, size=(n, 2))
    return out


def uniform_ball(rng: np.random.Generator, n: int, radius: float, norm: str) -> NDArray[np.float64]:
    """``n`` points uniform in the closed ball ``{v : ||v|| <= radius}`` of ``norm``.

    ``"inf"``: the box ``[-radius, radius]^2`` (one ``rng.uniform`` call). ``"2"``: the
    disk, radius ``radius * sqrt(U)`` and bearing ``2 pi U'`` (two calls); a point that
    rounding put outside the disk is scaled back onto it, so every point has
    ``||v||_2 <= radius`` exactly.

    Raises
    ------
    ValidationError
        A bad ``n``, a negative or non-finite ``radius``, an unknown ``norm``.
    """
    k = as_int(n, "n", minimum=0)
    r = float(radius)
    if not (math.isfinite(r) and r >= 0.0):
        raise ValidationError(f"radius must be a finite number >= 0, got {radius!r}")
    if norm not in NORMS:
        raise ValidationError(f"norm must be one of {list(NORMS)}, got {norm!r}")
    if norm == "inf":
        box: NDArray[np.float64] = rng.uniform(-r, r, size=(k, 2))
        return box
    rho = r * np.sqrt(rng.uniform(size=k))
    phi = rng.uniform(0.0, 2.0 * math.pi, size=k)
    out = np.column_stack([rho * np.cos(phi), rho * np.sin(phi)])
    length = np.hypot(out[:, 0], out[:, 1])
    over = length > r
    out[over] *= (r / length[over])[:, None]
    # a scaled-back point may still round above r: pull it in by ulps until it does not
    while np.any(np.hypot(out[:, 0], out[:, 1]) > r):
        bad = np.hypot(out[:, 0], out[:, 1]) > r
        out[bad] = np.nextafter(out[bad], 0.0)
    return out


def _uniform_box(rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    return uniform_positions(rng, n, ARENA)


def _pick_edge(
    hull: NDArray[np.float64], pick: float, side: Literal["left", "right"]
) -> tuple[int, NDArray[np.float64], NDArray[np.float64]]:
    """An edge of a CCW hull chosen with probability proportional to its length.

    Returns the index ``k`` of its first vertex, the edge vector and its inward unit
    normal. ``pick`` is uniform in ``[0, 1)``; ``side`` is the ``searchsorted`` side (the
    two samplers were written with different ones; both are kept for reproducibility).
    """
    edges = np.roll(hull, -1, axis=0) - hull
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    cumulative = np.cumsum(lengths) / lengths.sum()
    k = min(int(np.searchsorted(cumulative, pick, side=side)), len(hull) - 1)
    normal = np.array([-edges[k, 1], edges[k, 0]]) / lengths[k]  # inward: hull is CCW
    return k, edges[k], normal


def _draw_uniform(rng: np.random.Generator, n: int, u_e: float) -> tuple[NDArray, NDArray]:
    pursuers = _uniform_box(rng, n)
    evader = rng.uniform(-ARENA, ARENA, size=2)
    return pursuers, evader


def _polar(bearing: NDArray[np.float64], distance: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.column_stack([distance * np.cos(bearing), distance * np.sin(bearing)])


def _draw_ring(rng: np.random.Generator, n: int, u_e: float) -> tuple[NDArray, NDArray]:
    spacing = 2.0 * math.pi / n
    phi0 = rng.uniform(0.0, 2.0 * math.pi)
    jitter = rng.uniform(-RING_JITTER, RING_JITTER, size=n) * spacing
    bearing = phi0 + spacing * np.arange(n) + jitter
    radius = RING_RADIUS * rng.uniform(1.0 - RING_RADIAL_NOISE, 1.0 + RING_RADIAL_NOISE, size=n)
    return _polar(bearing, radius), np.zeros(2)


def _draw_clustered(rng: np.random.Generator, n: int, u_e: float) -> tuple[NDArray, NDArray]:
    centre = rng.uniform(0.0, 2.0 * math.pi)
    bearing = centre + rng.uniform(-0.5 * CLUSTER_ARC, 0.5 * CLUSTER_ARC, size=n)
    distance = rng.uniform(*CLUSTER_DISTANCE, size=n)
    return _polar(bearing, distance), np.zeros(2)


def _draw_near_degenerate(rng: np.random.Generator, n: int, u_e: float) -> tuple[NDArray, NDArray]:
    pursuers = _uniform_box(rng, n)
    hull = convex_hull(pursuers)
    # the draws below are made whatever the hull, so the stream advances by a fixed amount
    pick, along, inward = rng.uniform(size=3)
    if len(hull) < 3:  # collinear draw: no interior; rejected by the precondition
        return pursuers, hull[0].copy()
    k, edge, normal = _pick_edge(hull, pick, side="right")
    s = 0.5 + NEAR_EDGE_SPAN * (along - 0.5)
    point = hull[k] + s * edge
    depth = u_e * (1.0 - inward)  # in (0, u_e]
    return pursuers, point + depth * normal


_DRAW = {
    "uniform": _draw_uniform,
    "ring": _draw_ring,
    "clustered": _draw_clustered,
    "near-degenerate": _draw_near_degenerate,
}


def sample_scenario(
    family: str,
    rng: np.random.Generator,
    *,
    n_pursuers: int = 5,
    speed_ratio: float = 1.1,
    norm: str = "inf",
    base: Scenario | None = None,
    velocity_scale: float = MOVING_VELOCITY_SCALE,
) -> Scenario:
    """Draw a random scenario of a family that satisfies the precondition.

    Parameters
    ----------
    family : str
        One of :data:`FAMILIES` (see the module docstring for each).
    rng : numpy.random.Generator
        The source of randomness; the result is a function of its state.
    n_pursuers : int
        ``N`` (>= 3, so that the hull can have an interior).
    speed_ratio : float
        ``u_p / u_e`` (> 0; 1 is the paper's Remark case). The pursuers' speed bound is
        ``speed_ratio * base.evader_speed``.
    norm : {"inf", "2"}
        Norm of both input sets.
    base : Scenario, optional
        Supplies ``u_e``, ``r_c``, ``max_steps`` and the tube settings (default: the
        paper's scenario, :meth:`Scenario.paper`: ``u_e = 1``, ``r_c = 5``, ``Q = I``,
        ``R = 0``, ``P = 3I``, ``max_steps = 1000``). Its positions, speed bound of the
        pursuers and norm are replaced. Its ``dynamics`` and ``accel_limit`` are kept: a
        double-integrator base gives pursuers at rest in the position families, and is
        required by :data:`MOVING_FAMILIES`.
    velocity_scale : float
        Only for :data:`MOVING_FAMILIES`: the initial velocities are uniform in the ball of
        radius ``velocity_scale * u_p`` (in ``[0, 1]``).

    Returns
    -------
    Scenario
        Evader strictly inside the pursuers' hull and not captured; named
        ``"<family>-n<N>"``.

    Raises
    ------
    ValidationError
        An unknown family, a generator that is not a :class:`numpy.random.Generator`, a
        bad ``n_pursuers``, ``speed_ratio`` or ``norm``.
    ScenarioError
        ``base`` has ``evader_speed = 0`` (a speed ratio is then undefined), or no draw in
        :data:`MAX_TRIES` satisfied the precondition; a moving family on a
        single-integrator base.
    """
    if family in MOVING_FAMILIES:
        return _sample_moving(
            family,
            rng,
            n_pursuers=n_pursuers,
            speed_ratio=speed_ratio,
            norm=norm,
            base=base,
            velocity_scale=velocity_scale,
        )
    if family in TEAM_FAMILIES:
        if base is None:
            base = Scenario.paper()
        if not isinstance(base, Scenario):
            raise ValidationError(f"base must be a Scenario or None, got {type(base).__name__}")
        return sample_teams_start(
            rng,
            n_evaders=team_evaders(as_int(n_pursuers, "n_pursuers", minimum=6)),
            n_pursuers=n_pursuers,
            norm=norm,
            speed_ratio=speed_ratio,
            evader_speed=base.evader_speed,
            capture_radius=base.capture_radius,
            max_steps=base.max_steps,
            tube=base.tube,
        )
    if family not in _DRAW:
        raise ValidationError(
            f"family must be one of {list(FAMILIES + TEAM_FAMILIES + MOVING_FAMILIES)}, "
            f"got {family!r}"
        )
    if not isinstance(rng, np.random.Generator):
        raise ValidationError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    n = as_int(n_pursuers, "n_pursuers", minimum=3)
    ratio = as_positive(speed_ratio, "speed_ratio")
    if norm not in NORMS:
        raise ValidationError(f"norm must be one of {list(NORMS)}, got {norm!r}")
    if base is None:
        base = Scenario.paper()
    elif not isinstance(base, Scenario):
        raise ValidationError(f"base must be a Scenario or None, got {type(base).__name__}")
    u_e = base.evader_speed
    if u_e <= 0:
        raise ScenarioError(
            f"evader_speed of the base scenario must be > 0 for a speed ratio, got {u_e!r}"
        )
    draw = _DRAW[family]
    r_c = base.capture_radius
    for _ in range(MAX_TRIES):
        pursuers, evader = draw(rng, n, u_e)
        if satisfies_precondition(pursuers, evader, r_c):
            return base.with_(
                pursuers=pursuers,
                evader=evader,
                pursuer_speed=ratio * u_e,
                norm=norm,
                name=f"{family}-n{n}",
            )
    raise ScenarioError(
        f"family {family!r} with n_pursuers={n}, capture_radius={r_c!r}: no draw in "
        f"{MAX_TRIES} tries put the evader strictly inside the hull and outside the "
        "capture radius"
    )


def _sample_moving(
    family: str,
    rng: np.random.Generator,
    *,
    n_pursuers: int,
    speed_ratio: float,
    norm: str,
    base: Scenario | None,
    velocity_scale: float,
) -> Scenario:
    """The ``"moving"`` family (module docstring): encircled positions, random velocities."""
    if base is None or not isinstance(base, Scenario) or not base.double_integrator:
        got = "None" if base is None else getattr(base, "dynamics", type(base).__name__)
        raise ScenarioError(
            f"family {family!r} needs a base scenario with dynamics = 'double-integrator' "
            f"and an accel_limit (got {got!r}); set them in the plan's [scenario] table"
        )
    scale = float(velocity_scale)
    if isinstance(velocity_scale, bool) or not (0.0 <= scale <= 1.0):
        raise ValidationError(f"velocity_scale must be a number in [0, 1], got {velocity_scale!r}")
    if norm not in NORMS:
        raise ValidationError(f"norm must be one of {list(NORMS)}, got {norm!r}")
    start = sample_encircled_start(
        rng,
        norm=norm,
        n_pursuers=n_pursuers,
        speed_ratio=speed_ratio,
        evader_speed=base.evader_speed,
        capture_radius=base.capture_radius,
        max_steps=base.max_steps,
        tube=base.tube,
    )
    u_p = start.pursuer_speed
    velocities = uniform_ball(rng, start.n_pursuers, scale * u_p, norm)
    return base.with_(
        pursuers=start.pursuers,
        evader=start.evader,
        pursuer_speed=u_p,
        norm=norm,
        pursuer_velocities=velocities,
        name=f"{family}-n{start.n_pursuers}",
    )


def sample_encircled_start(
    rng: np.random.Generator,
    *,
    norm: str = "inf",
    n_pursuers: int = 5,
    speed_ratio: float = 1.1,
    evader_speed: float = 1.0,
    capture_radius: float = 5.0,
    arena: float = 100.0,
    near_edge: float = 0.5,
    sectors: int = 4,
    max_steps: int = 1000,
    tube: TubeSettings | None = None,
    max_tries: int = 1000,
    rejections: Counter[str] | None = None,
) -> Scenario:
    """A random initial state from which egp-tmpc's guarantee applies (module docstring).

    Rejected draws are not dropped silently: with ``rejections`` (a
    :class:`collections.Counter`) each one is counted under its reason (``"not strictly
    encircled or captured"``, ``"no EGP"``, ``"tube cannot start"``).

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness; the result is a function of its state.
    norm : {"inf", "2"}
        Norm of both input sets.
    n_pursuers : int
        ``N >= sectors``.
    speed_ratio : float
        ``u_p / u_e >= 1``.
    evader_speed, capture_radius : float
        ``u_e > 0`` and ``r_c > 0``.
    arena : float
        Half-width of the box the pursuers (and a free evader) are drawn in.
    near_edge : float
        Probability of putting the evader within ``2 u_e`` inside a hull edge.
    sectors : int
        EGP sectors egp-tmpc will use.
    max_steps : int
        Step limit of the returned scenario.
    tube : TubeSettings, optional
        Tube settings (default: the paper's).
    max_tries : int
        Draws before giving up.

    Returns
    -------
    Scenario
        Named ``"random-<norm>"``.

    Raises
    ------
    ValidationError
        A bad argument, or no acceptable draw in ``max_tries`` tries.
    """
    if not isinstance(rng, np.random.Generator):
        raise ValidationError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    n = as_int(n_pursuers, "n_pursuers", minimum=4)
    M = as_int(sectors, "sectors", minimum=4)
    if n < M:
        raise ValidationError(f"n_pursuers must be >= sectors={M}, got {n}")
    ratio = as_positive(speed_ratio, "speed_ratio")
    if ratio < 1:
        raise ValidationError(f"speed_ratio must be >= 1 for egp-tmpc, got {speed_ratio!r}")
    u_e = as_positive(evader_speed, "evader_speed")
    half = as_positive(arena, "arena")
    p_edge = float(near_edge)
    if not 0.0 <= p_edge <= 1.0:
        raise ValidationError(f"near_edge must be in [0, 1], got {near_edge!r}")
    tries = as_int(max_tries, "max_tries", minimum=1)
    base = Scenario(
        pursuers=np.zeros((n, 2)),
        evader=np.zeros(2),
        pursuer_speed=ratio * u_e,
        evader_speed=u_e,
        capture_radius=capture_radius,
        norm=norm,  # type: ignore[arg-type]
        max_steps=max_steps,
        tube=tube if tube is not None else TubeSettings(),
        name=f"random-{norm}",
    )
    limits = base.limits
    for _ in range(tries):
        P = uniform_positions(rng, n, half)
        free = rng.uniform(-half, half, size=2)
        pick, along, inward, which = rng.uniform(size=4)
        e = free
        hull = convex_hull(P)
        if which < p_edge and len(hull) >= 3:
            k, edge, normal = _pick_edge(hull, pick, side="left")
            e = hull[k] + (0.25 + 0.5 * along) * edge + 2.0 * u_e * (1.0 - inward) * normal
        if not satisfies_precondition(P, e, base.capture_radius):
            if rejections is not None:
                rejections["not strictly encircled or captured"] += 1
            continue
        obs = Observation(0, e, P)
        try:
            EGPTubeMPC(base.tube, sectors=M).reset(obs, limits, np.random.default_rng(0))
        except NotEncircledError:
            if rejections is not None:
                rejections["no EGP"] += 1
            continue
        except InfeasibleError:
            if rejections is not None:
                rejections["tube cannot start"] += 1
            continue
        return base.with_(pursuers=P, evader=e)
    raise ValidationError(
        f"no acceptable start in max_tries={tries} draws (norm {norm!r}, n_pursuers={n}, "
        f"capture_radius={capture_radius!r}, arena={arena!r})"
    )


def sample_teams_start(
    rng: np.random.Generator,
    *,
    n_evaders: int = 2,
    n_pursuers: int = 10,
    norm: str = "inf",
    speed_ratio: float = 1.1,
    evader_speed: float = 1.0,
    capture_radius: float = 5.0,
    arena: float = 100.0,
    near_edge: float = 0.5,
    sectors: int = 4,
    max_steps: int = 1000,
    assignment: str = "auto",
    tube: TubeSettings | None = None,
    max_tries: int = 1000,
    rejections: Counter[str] | None = None,
) -> Scenario:
    """A random start with ``E`` evaders from which every evader's guarantee applies.

    See the module docstring; rejected draws are counted in ``rejections`` under
    ``"not strictly encircled or captured"``, ``"no valid split"`` and
    ``"tube cannot start"``.

    Returns
    -------
    Scenario
        Named ``"teams-<E>x<N>-<norm>"``, with ``evaders`` of shape ``(E, 2)``.

    Raises
    ------
    ValidationError
        A bad argument, or no acceptable draw in ``max_tries`` tries.
    """
    from encircle.teams.play import split_pursuers, sub_scenario

    if not isinstance(rng, np.random.Generator):
        raise ValidationError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    E = as_int(n_evaders, "n_evaders", minimum=1)
    n = as_int(n_pursuers, "n_pursuers", minimum=4)
    M = as_int(sectors, "sectors", minimum=4)
    if n < M * E:
        raise ValidationError(
            f"n_pursuers must be >= sectors * n_evaders = {M * E} (one EGP per evader), got {n}"
        )
    ratio = as_positive(speed_ratio, "speed_ratio")
    if ratio <= 1:
        raise ValidationError(f"speed_ratio must be > 1, got {speed_ratio!r}")
    u_e = as_positive(evader_speed, "evader_speed")
    half = as_positive(arena, "arena")
    p_edge = float(near_edge)
    if not 0.0 <= p_edge <= 1.0:
        raise ValidationError(f"near_edge must be in [0, 1], got {near_edge!r}")
    tries = as_int(max_tries, "max_tries", minimum=1)
    base = Scenario(
        pursuers=np.zeros((n, 2)),
        evaders=np.zeros((E, 2)),
        pursuer_speed=ratio * u_e,
        evader_speed=u_e,
        capture_radius=capture_radius,
        norm=norm,  # type: ignore[arg-type]
        max_steps=max_steps,
        tube=tube if tube is not None else TubeSettings(),
        name=f"teams-{E}x{n}-{norm}",
    )
    for _ in range(tries):
        P = uniform_positions(rng, n, half)
        hull = convex_hull(P)
        ev = np.empty((E, 2))
        for j in range(E):
            free = rng.uniform(-half, half, size=2)
            pick, along, inward, which = rng.uniform(size=4)
            ev[j] = free
            if which < p_edge and len(hull) >= 3:
                k, edge, normal = _pick_edge(hull, pick, side="left")
                ev[j] = hull[k] + (0.25 + 0.5 * along) * edge + 2.0 * u_e * (1.0 - inward) * normal
        if not all(satisfies_precondition(P, ev[j], base.capture_radius) for j in range(E)):
            if rejections is not None:
                rejections["not strictly encircled or captured"] += 1
            continue
        sc = base.with_(pursuers=P, evaders=ev)
        split = split_pursuers(sc, method=assignment, sectors=M)
        if not split.complete:
            if rejections is not None:
                rejections["no valid split"] += 1
            continue
        ok = True
        for j in range(E):
            members = list(split.teams[j])
            sub = sub_scenario(sc, members, P, ev[j], u_e)
            try:
                EGPTubeMPC(sub.tube, sectors=M).reset(
                    Observation(0, ev[j], P[members]), sub.limits, np.random.default_rng(0)
                )
            except (NotEncircledError, InfeasibleError):
                ok = False
                break
        if not ok:
            if rejections is not None:
                rejections["tube cannot start"] += 1
            continue
        return sc
    raise ValidationError(
        f"no acceptable start with n_evaders={E} in max_tries={tries} draws (norm {norm!r}, "
        f"n_pursuers={n}, capture_radius={capture_radius!r}, arena={arena!r})"
    )
