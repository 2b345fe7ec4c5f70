"""Scenarios: initial positions, speed bounds, capture radius, norm and tube MPC settings.

A :class:`Scenario` is a frozen dataclass. It loads from TOML with exactly the same field
names (unknown keys are errors), and the paper's simulation is built in as
:meth:`Scenario.paper`.

TOML layout::

    name = "paper"
    pursuers = [[10, 90], [-60, 80], [-90, -90], [90, -10], [-90, 30]]
    evader = [0, 0]
    pursuer_speed = 1.1        # u_{p,max}, eq. (2)
    evader_speed = 1.0         # u_{e,max}, eq. (2)
    capture_radius = 5.0       # r_c, Definition 2
    norm = "inf"               # "inf" (the paper's box) or "2" (Euclidean disk)
    max_steps = 1000

    [tube]                     # eq. (TMPCOp)
    horizon = 10               # K
    Q = [[1, 0], [0, 1]]       # a scalar c means c * I
    R = 0
    P = 3
    disk_sides = 16

Optional fields (each omitted from a file when it has its default):

* ``encirclement_margin``, ``position_noise``, ``input_noise``, ``noise``: the margin
  ``delta`` egp-tmpc keeps and the sensing/actuation noise bounds (:class:`Scenario`).
* ``evaders = [[0, 0], [90, 0]]`` instead of ``evader``: several evaders (played by
  :func:`encircle.simulate_teams`), with ``evader_speeds = [1.0, 0.5]`` if their speed
  bounds differ (each at most ``evader_speed``).
* ``dynamics = "double-integrator"`` with ``accel_limit = 0.3`` and, optionally,
  ``pursuer_velocities = [[vx, vy], ...]``: pursuers with inertia
  (:mod:`encircle.dynamics.double_integrator`); ``pursuer_speed`` then bounds their
  velocity and must be above ``evader_speed``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from encircle import _toml
from encircle._validate import (
    as_int,
    as_matrix2,
    as_nonnegative,
    as_point,
    as_points,
    as_positive,
)
from encircle.errors import ScenarioError, ValidationError
from encircle.observation import check_observation
from encircle.sets import NORMS, InputSet, Norm

__all__ = [
    "TubeSettings",
    "Scenario",
    "Limits",
    "NOISE_MODES",
    "check_limits",
    "check_reset",
    "load_scenario",
    "builtin_scenarios",
]


def _cut(value: Any, width: int) -> str:
    """The repr of ``value`` in at most ``width`` characters, for an error message.

    A longer repr is cut to ``width - 3`` characters and ends with ``...``, so a cut value
    is never taken for a whole one (``[[0.1, 0.0], [0.0, ...``); a short one is unchanged.
    """
    text = repr(value)
    return text if len(text) <= width else text[: width - 3] + "..."


#: Coarsest rounding of a move that a scenario allows: one ulp of the farthest position
#: the game can reach, as a fraction of its slowest positive speed (or ``accel_limit``).
#: Beyond it ``p + u`` loses more than a thousandth of a move, and far enough out (``1e16``
#: with unit speeds) every move is rounded away while the inputs are still recorded. At
#: the paper's speeds this allows coordinates up to ``2**43`` (about ``8.8e12``); egp-tmpc refuses
#: earlier (about ``1.4e11``), as its tube margin must cover the rounding.
MAX_MOVE_ROUNDING = 2.0**-10

#: The horizon K of eq. (TMPCOp). The paper does not state it; K = 10 is long enough for
#: the nominal trajectory to reach the tightened sector's apex region from a pursuer within
#: ``10 * (u_p - u_e)`` of it, and keeps the condensed QP at 22 variables.
DEFAULT_HORIZON = 10

#: Largest ratio of the largest to the smallest eigenvalue of the tube weights (see
#: :class:`TubeSettings`): the condensed Hessian's condition number grows with it.
MAX_WEIGHT_RATIO = 1e8

#: Largest magnitude of every length of a scenario (coordinates of the positions and
#: velocities, speeds, capture radius, margin, noise bounds, acceleration bound). Tighter
#: than the geometry's coordinate bound :data:`encircle.geometry.MAX_COORD` (1e150, where
#: squares stay finite): some strategies multiply a squared speed by a squared distance
#: (egp-tmpc's double-integrator intercept overflows at 1e100), so fourth powers must stay
#: finite too; at 1e75 every strategy of :data:`encircle.STRATEGIES` against ``straight``
#: and ``widest-gap`` plays, or refuses with an :class:`~encircle.errors.EncircleError`,
#: without a floating-point warning (measured with the paper scenario scaled to it, and
#: each length at it alone).
MAX_LENGTH = 1e75

#: Smallest *positive* ``pursuer_speed``, ``evader_speed`` and ``capture_radius``. The
#: geometry's tolerance ``GEOM_RTOL * max(1, size)`` (``GEOM_RTOL = 1e-9``) has an
#: absolute floor of ``1e-9``, so a game measured in a tiny unit of length plays
#: differently from the same game in a larger one. Measured: the paper scenario scaled by
#: ``s`` (positions, speeds, capture radius) plays exactly as at ``s = 1`` for
#: ``s = 1e-2 ... 1e-7`` (voronoi, direct-charge, egp-tmpc against widest-gap and
#: straight); at ``s = 1e-8`` (speeds ~1e-8, ten times the absolute tolerance) voronoi
#: captures at 73 and loses encirclement at 49 instead of 61 with encirclement kept. The
#: floor keeps a factor 100 above that scale. ``evader_speed = 0`` (a standing evader)
#: stays allowed.
MIN_LENGTH = 1e-6

#: Largest accepted horizon: the condensed QP has 2K + 2 variables and its dense Hessian
#: grows as K^2. Measured (``encircle run``, egp-tmpc, paper scenario, 20 steps, wall
#: time on the development machine): K = 50: 5.3 s (box norm) / 7.6 s (disk) and
#: K = 100: 8.3 / 11.8 s (with other jobs running: upper bounds); alone, K = 200:
#: 3.7 / 12.7 s and K = 400: 17.5 / 106 s (K = 1000 took more than 120 s). 200 is the
#: largest of these whose 20-step run stays under 30 s in both norms.
MAX_HORIZON = 200


def _below_floor(key: str, value: float, *, zero_ok: bool) -> ScenarioError:
    """The error for a positive length below :data:`MIN_LENGTH`."""
    allowed = f"0 or at least {MIN_LENGTH:g}" if zero_ok else f"at least {MIN_LENGTH:g}"
    return ScenarioError(
        f"{key} must be {allowed} (the geometry's absolute tolerance is 1e-9: a game in so "
        f"small a unit of length plays differently; choose a larger unit), got {value!r}"
    )


@dataclass(frozen=True, eq=False)
class TubeSettings:
    """Settings of the tube MPC of eq. (TMPCOp).

    Parameters
    ----------
    horizon : int
        Prediction horizon ``K`` (>= 1). Unstated in the paper; default 10.
    Q, R, P : array_like or float
        Stage state weight (positive definite), stage input weight (positive
        semidefinite) and terminal weight (positive definite); a scalar ``c`` is ``c * I``.
        ``||z||_Q`` of eq. (TMPCOp) is read as the quadratic form ``z' Q z``.
        Defaults are the paper's ``Q = I, R = 0, P = 3I``. Only their ratios matter (the
        tube scales all three by one power of two when their largest entry is outside
        ``[2^-20, 2^20]``, which changes no optimum). In the first-step formulation (the
        default of ``egp-tmpc``) ``R`` weights the later nominal inputs ``v_1 .. v_{K-1}``,
        not the applied first input (:mod:`encircle.tube.controller`, "The cost").
    disk_sides : int
        For the Euclidean norm only: the disk sets are replaced, on the safe side, by
        regular polygons with this many sides (circumscribed for the disturbance set,
        inscribed for the input sets), so the QP stays a QP and the guarantee stays exact.
    """

    horizon: int = DEFAULT_HORIZON
    Q: Any = 1.0
    R: Any = 0.0
    P: Any = 3.0
    disk_sides: int = 16

    def __post_init__(self) -> None:
        err = ScenarioError
        horizon = as_int(self.horizon, "tube.horizon", minimum=1, maximum=MAX_HORIZON, error=err)
        object.__setattr__(self, "horizon", horizon)
        object.__setattr__(self, "Q", as_matrix2(self.Q, "tube.Q", definite=True, error=err))
        object.__setattr__(self, "R", as_matrix2(self.R, "tube.R", definite=False, error=err))
        object.__setattr__(self, "P", as_matrix2(self.P, "tube.P", definite=True, error=err))
        sides = as_int(self.disk_sides, "tube.disk_sides", minimum=4, maximum=1024, error=err)
        object.__setattr__(self, "disk_sides", sides)
        # conditioning: the optimum depends only on the weights' ratios, but a Hessian whose
        # eigenvalues span more than MAX_WEIGHT_RATIO cannot be factorised reliably
        ev = [np.linalg.eigvalsh(np.asarray(getattr(self, k), dtype=float)) for k in "QRP"]
        top = max(float(e.max()) for e in ev)
        low = min(float(ev[0].min()), float(ev[2].min()))
        if top / low > MAX_WEIGHT_RATIO:
            raise ScenarioError(
                f"tube weights Q, R, P span a ratio of {top / low:.3g} between their largest and "
                f"smallest eigenvalue (Q, P positive definite); at most {MAX_WEIGHT_RATIO:g} can "
                f"be solved reliably in double precision: scale them closer together (only "
                f"their ratios matter)"
            )

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form (lists), as written to TOML."""
        return {
            "horizon": self.horizon,
            "Q": np.asarray(self.Q).tolist(),
            "R": np.asarray(self.R).tolist(),
            "P": np.asarray(self.P).tolist(),
            "disk_sides": self.disk_sides,
        }

    def __eq__(self, other: object) -> bool:
        return isinstance(other, TubeSettings) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(repr(self.to_dict()))


def _limit_length(key: str, value: object, *, positive: bool) -> None:
    """Check one length of :class:`Limits` (a finite real number, > 0 or >= 0) in place.

    The value is only read, never converted. A plain float (what :class:`Scenario` and
    the strategies pass) takes the first test; other reals (ints, numpy scalars) the
    second; booleans, strings and anything else are refused, as by the scenario's
    validators.
    """
    if type(value) is float:
        x = value
    elif isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValidationError(f"{key} must be a real number, got {_cut(value, 80)}")
    else:
        x = float(value)
    if not math.isfinite(x):
        raise ValidationError(f"{key} must be finite, got {_cut(value, 80)}")
    if positive and not x > 0.0:
        raise ValidationError(f"{key} must be > 0, got {_cut(value, 80)}")
    if not x >= 0.0:
        raise ValidationError(f"{key} must be >= 0, got {_cut(value, 80)}")


@dataclass(frozen=True)
class Limits:
    """What every controller may know about the game besides the positions.

    Attributes
    ----------
    pursuer : InputSet
        The pursuers' input set ``U`` of eq. (2).
    evader : InputSet
        The evader's input set ``W`` of eq. (2).
    capture_radius : float
        ``r_c`` of Definition 2.
    encirclement_margin : float
        ``delta``: the Euclidean distance from the evader to the boundary of the pursuers'
        hull that a guaranteeing strategy must keep (0: the closed hull of Definition 1).
    position_noise : float
        Bound, in the scenario's norm, on the error of every position the pursuers observe.
    input_noise : float
        Bound, in the scenario's norm, on the additive error of each pursuer's applied input.
    accel_limit : float or None
        ``a_max`` of double-integrator pursuers (their input is an acceleration in the ball
        of this radius, the velocity stays in ``pursuer``); None for single integrators.

    Raises
    ------
    ValidationError
        ``pursuer`` or ``evader`` not an :class:`~encircle.sets.InputSet`, the two of
        different norms, ``capture_radius`` not a finite real number > 0 (as
        :class:`Scenario` requires), ``encirclement_margin``, ``position_noise`` or
        ``input_noise`` not a finite real number >= 0, or ``accel_limit`` neither None nor
        a finite real number > 0. Booleans are not numbers here. The values are stored as
        given (no conversion).
    """

    pursuer: InputSet
    evader: InputSet
    capture_radius: float
    encirclement_margin: float = 0.0
    position_noise: float = 0.0
    input_noise: float = 0.0
    accel_limit: float | None = None

    def __post_init__(self) -> None:
        for key in ("pursuer", "evader"):
            value = getattr(self, key)
            if not isinstance(value, InputSet):
                raise ValidationError(
                    f"{key} must be an InputSet, got {type(value).__name__} {_cut(value, 60)}"
                )
        if self.pursuer.norm != self.evader.norm:
            raise ValidationError(
                f"pursuer.norm and evader.norm must agree, got {self.pursuer.norm!r} and "
                f"{self.evader.norm!r}"
            )
        _limit_length("capture_radius", self.capture_radius, positive=True)
        _limit_length("encirclement_margin", self.encirclement_margin, positive=False)
        _limit_length("position_noise", self.position_noise, positive=False)
        _limit_length("input_noise", self.input_noise, positive=False)
        if self.accel_limit is not None:
            _limit_length("accel_limit", self.accel_limit, positive=True)

    @property
    def norm(self) -> Norm:
        """The norm shared by both input sets."""
        return self.pursuer.norm


def check_reset(observation: Any, limits: Any, who: str) -> None:
    """Refuse what a built-in ``reset`` cannot start from: a bad observation or limits.

    :func:`~encircle.observation.check_observation` on the observation, then
    :func:`check_limits`: a strategy or evader driven by hand (the loop of
    ``docs/extending.md``) gets a :class:`~encircle.errors.ValidationError` naming the
    field, never an ``AttributeError`` from deep inside.
    """
    check_observation(observation, who)
    check_limits(limits, who)


def check_limits(limits: Any, who: str) -> None:
    """Refuse ``limits`` that are not a :class:`Limits` (what a ``reset`` is given by hand).

    Raises
    ------
    ValidationError
        Naming ``who`` (a strategy's or an evader's name) and the value given.
    """
    if not isinstance(limits, Limits):
        raise ValidationError(
            f"{who}: limits must be an encircle.scenario.Limits (Scenario.limits), got "
            f"{type(limits).__name__} {_cut(limits, 60)}"
        )


_TOP_FIELDS = (
    "name",
    "pursuers",
    "evader",
    "evaders",
    "pursuer_speed",
    "evader_speed",
    "evader_speeds",
    "capture_radius",
    "norm",
    "max_steps",
    "encirclement_margin",
    "position_noise",
    "input_noise",
    "noise",
    "dynamics",
    "accel_limit",
    "pursuer_velocities",
    "tube",
)

#: The agent dynamics a scenario may name (the registry :data:`encircle.dynamics.DYNAMICS`).
DYNAMICS_KINDS: tuple[str, ...] = ("single-integrator", "double-integrator")

#: How :func:`encircle.simulate` draws the noise of a scenario with noise bounds:
#: ``"uniform"`` in the bound, or ``"adversarial"``, a fixed rule on the bound's boundary
#: (the observed pursuers shifted toward the evader, the observed evader away from their
#: centroid, each applied input shortened along its command; not a computed worst case:
#: see :class:`encircle.game.Noise`).
NOISE_MODES: tuple[str, ...] = ("uniform", "adversarial")


@dataclass(frozen=True, eq=False)
class Scenario:
    """One pursuit-evasion game: the data of Problem 1 plus the tube MPC settings.

    Parameters
    ----------
    pursuers : array_like, shape (N, 2)
        Initial pursuer positions ``p_0^i`` (N >= 1; egp-tmpc needs N >= 4).
    evader : array_like, shape (2,)
        Initial evader position ``e_0`` (give this or ``evaders``).
    pursuer_speed, evader_speed : float
        ``u_{p,max}`` (> 0) and ``u_{e,max}`` (>= 0) of eq. (2). With double-integrator
        pursuers ``pursuer_speed`` bounds their velocity.
    evaders : array_like, shape (E, 2), optional
        Initial positions of ``E >= 1`` evaders (the paper's future work; played by
        :func:`encircle.simulate_teams`). ``evader`` is then ``evaders[0]``, and a
        scenario with ``E >= 2`` is refused by the single-evader game.
    evader_speeds : sequence of float, optional
        Each evader's speed bound (length ``E``, each ``<= evader_speed``, which stays the
        bound ``W`` that the tubes are built for); default ``evader_speed`` for all.
    dynamics : {"single-integrator", "double-integrator"}
        The pursuers' dynamics (:data:`DYNAMICS_KINDS`): eq. (1), or position and
        velocity with a bounded acceleration (:mod:`encircle.dynamics.double_integrator`).
        The evaders stay single integrators (their input is the tube's disturbance).
    accel_limit : float, optional
        ``a_max > 0``, the acceleration bound of double-integrator pursuers (same norm);
        required with them, refused with single integrators.
    pursuer_velocities : array_like, shape (N, 2), optional
        Initial velocities of double-integrator pursuers (default at rest), each within
        ``pursuer_speed``; refused with single integrators.
    capture_radius : float
        ``r_c`` (> 0) of Definition 2; capture is ``||p^i - e||_2 <= r_c``.
    norm : {"inf", "2"}
        Norm of both input sets.
    max_steps : int
        Step limit of a simulation (>= 1).
    encirclement_margin : float
        ``delta >= 0``, a distance: the evader must stay at least this far inside the
        pursuers' hull (0: the closed hull of Definition 1). Guaranteed by egp-tmpc.
    position_noise, input_noise : float
        Bounds (>= 0, in the scenario's norm) on the error of every position the pursuers
        observe and on the additive error of each pursuer's applied input (0: none).
    noise : {"uniform", "adversarial"}
        How the simulator draws that noise (:data:`NOISE_MODES`).
    tube : TubeSettings
        Settings of eq. (TMPCOp).
    name : str
        A label.

    Notes
    -----
    Ranges of the lengths (refused with a :class:`~encircle.errors.ScenarioError` naming
    the field): every coordinate of ``pursuers``, ``evader`` / ``evaders`` and
    ``pursuer_velocities``, and every speed, ``capture_radius``, ``encirclement_margin``,
    ``position_noise``, ``input_noise`` and ``accel_limit`` must be at most
    :data:`MAX_LENGTH` (``1e75``) in magnitude, so the game's arithmetic stays finite.
    A positive ``pursuer_speed``, ``evader_speed`` or ``capture_radius`` below
    :data:`MIN_LENGTH` (``1e-6``) is refused: the geometry's absolute tolerance is
    ``1e-9``, and below the floor results would depend on the unit of length
    (``evader_speed = 0`` is allowed). A game too far from the origin for its speeds is
    refused too: where the positions can reach (the start plus ``max_steps`` moves of the
    evader), one ulp must be at most :data:`MAX_MOVE_ROUNDING` (``2**-10``) of the
    slowest positive speed, or moves would be rounded away.
    """

    pursuers: Any
    evader: Any = None
    pursuer_speed: float = 1.1
    evader_speed: float = 1.0
    capture_radius: float = 5.0
    norm: Norm = "inf"
    max_steps: int = 1000
    tube: TubeSettings = field(default_factory=TubeSettings)
    name: str = "custom"
    encirclement_margin: float = 0.0
    position_noise: float = 0.0
    input_noise: float = 0.0
    noise: str = "uniform"
    evaders: Any = None
    evader_speeds: Any = None
    dynamics: str = "single-integrator"
    accel_limit: Any = None
    pursuer_velocities: Any = None

    def __post_init__(self) -> None:
        err = ScenarioError
        set_ = object.__setattr__
        set_(self, "pursuers", as_points(self.pursuers, "pursuers", error=err))
        self._init_evaders()
        set_(self, "pursuer_speed", as_positive(self.pursuer_speed, "pursuer_speed", error=err))
        set_(self, "evader_speed", as_nonnegative(self.evader_speed, "evader_speed", error=err))
        self._init_evader_speeds()
        self._init_dynamics()
        set_(self, "capture_radius", as_positive(self.capture_radius, "capture_radius", error=err))
        if self.norm not in NORMS:
            raise ScenarioError(f"norm must be one of {NORMS}, got {self.norm!r}")
        steps = as_int(self.max_steps, "max_steps", minimum=1, maximum=10_000_000, error=err)
        set_(self, "max_steps", steps)
        for key in ("encirclement_margin", "position_noise", "input_noise"):
            set_(self, key, as_nonnegative(getattr(self, key), key, error=err))
        if self.noise not in NOISE_MODES:
            raise ScenarioError(f"noise must be one of {NOISE_MODES}, got {self.noise!r}")
        set_(self, "tube", as_tube_settings(self.tube))
        if not isinstance(self.name, str):
            raise ScenarioError(f"name must be a string, got {self.name!r}")
        self._check_ranges()

    def _check_ranges(self) -> None:
        """Refuse lengths the game cannot keep finite, or too small for its tolerance."""
        arrays: list[tuple[str, Any]] = [("pursuers", self.pursuers)]
        if self.evaders is not None:
            arrays.append(("evaders", self.evaders))
        else:
            arrays.append(("evader", self.evader))
        if self.pursuer_velocities is not None:
            arrays.append(("pursuer_velocities", self.pursuer_velocities))
        for key, arr in arrays:
            big = np.abs(np.asarray(arr, dtype=float))
            if big.size and float(big.max()) > MAX_LENGTH:
                where = np.unravel_index(int(np.argmax(big)), big.shape)
                value = float(np.asarray(arr)[where])
                raise ScenarioError(
                    f"{key} coordinates must be within +-{MAX_LENGTH:g} (beyond it the game's "
                    f"arithmetic overflows), got {value!r}"
                )
        scalars = [
            "pursuer_speed",
            "evader_speed",
            "capture_radius",
            "encirclement_margin",
            "position_noise",
            "input_noise",
        ]
        if self.accel_limit is not None:
            scalars.append("accel_limit")
        for key in scalars:
            value = float(getattr(self, key))
            if value > MAX_LENGTH:
                raise ScenarioError(
                    f"{key} must be at most {MAX_LENGTH:g} (beyond it the game's arithmetic "
                    f"overflows), got {value!r}"
                )
        for key in ("pursuer_speed", "evader_speed", "capture_radius"):
            value = float(getattr(self, key))
            if 0.0 < value < MIN_LENGTH:
                raise _below_floor(key, value, zero_ok=key == "evader_speed")
        self._check_resolution(arrays)

    def _check_resolution(self, arrays: list[tuple[str, Any]]) -> None:
        """Refuse a game so far from the origin that double precision cannot resolve a move.

        The positions can reach the largest start coordinate plus ``max_steps`` moves of
        the evader (whom the pursuers follow); there, one ulp must be at most
        :data:`MAX_MOVE_ROUNDING` of the slowest positive speed (or ``accel_limit``), or
        ``p + u`` rounds a move away (at ``1e16`` with unit speeds nothing moves at all).
        """
        far_key, far = "", 0.0
        for key, arr in arrays:
            if key == "pursuer_velocities":
                continue
            big = float(np.abs(np.asarray(arr, dtype=float)).max(initial=0.0))
            if big > far:
                far_key, far = key, big
        rates = [("pursuer_speed", float(self.pursuer_speed))]
        rates.append(("evader_speed", float(self.evader_speed)))
        if self.evader_speeds is not None:
            rates += [(f"evader_speeds[{j}]", float(v)) for j, v in enumerate(self.evader_speeds)]
        if self.accel_limit is not None:
            rates.append(("accel_limit", float(self.accel_limit)))
        slow_key, slow = min(((k, v) for k, v in rates if v > 0.0), key=lambda kv: kv[1])
        reach = far + float(self.max_steps) * float(self.evader_speed)
        ulp = math.ulp(reach)
        if ulp > MAX_MOVE_ROUNDING * slow:
            raise ScenarioError(
                f"{far_key} coordinates of magnitude {far:.3g} are too far from the origin for "
                f"{slow_key} {slow:.3g}: double precision resolves {ulp:.3g} there (with "
                f"max_steps={self.max_steps} moves of the evader), more than "
                f"1/{1 / MAX_MOVE_ROUNDING:.0f} of that move, so moves would be rounded away; "
                "move the origin near the game, or measure in a larger unit of length"
            )

    def _init_evaders(self) -> None:
        set_ = object.__setattr__
        err = ScenarioError
        if self.evaders is None:
            if self.evader is None:
                raise ScenarioError("a scenario needs 'evader' (a point) or 'evaders' (E points)")
            set_(self, "evader", as_point(self.evader, "evader", error=err))
            return
        evaders = as_points(self.evaders, "evaders", error=err)
        if self.evader is not None:
            given = as_point(self.evader, "evader", error=err)
            if not np.array_equal(given, evaders[0]):
                raise ScenarioError(
                    f"give 'evader' or 'evaders', not both: evader {given.tolist()} is not "
                    f"evaders[0] = {evaders[0].tolist()}"
                )
        set_(self, "evaders", evaders)
        first = np.array(evaders[0])
        first.setflags(write=False)
        set_(self, "evader", first)

    def _init_evader_speeds(self) -> None:
        if self.evader_speeds is None:
            return
        err = ScenarioError
        try:
            raw = [float(v) for v in np.atleast_1d(np.asarray(self.evader_speeds, dtype=float))]
        except (TypeError, ValueError):
            raise ScenarioError(
                f"evader_speeds must be a list of numbers, got {_cut(self.evader_speeds, 80)}"
            ) from None
        if np.ndim(self.evader_speeds) != 1 or len(raw) != self.n_evaders:
            raise ScenarioError(
                f"evader_speeds must list one speed per evader ({self.n_evaders}), got "
                f"{_cut(self.evader_speeds, 80)}"
            )
        speeds = tuple(
            as_nonnegative(v, f"evader_speeds[{j}]", error=err) for j, v in enumerate(raw)
        )
        object.__setattr__(self, "evader_speeds", speeds)
        for j, v in enumerate(speeds):
            if 0.0 < v < MIN_LENGTH:  # the floor of evader_speed (see _check_ranges)
                raise _below_floor(f"evader_speeds[{j}]", v, zero_ok=True)
        if max(speeds) > self.evader_speed:
            j = int(np.argmax(speeds))
            raise ScenarioError(
                f"evader_speeds[{j}] = {speeds[j]} is above evader_speed ({self.evader_speed}), "
                f"the bound W every tube is built for; set evader_speed = {max(speeds)}"
            )

    def _init_dynamics(self) -> None:
        err = ScenarioError
        set_ = object.__setattr__
        if self.dynamics not in DYNAMICS_KINDS:
            raise ScenarioError(f"dynamics must be one of {DYNAMICS_KINDS}, got {self.dynamics!r}")
        if self.dynamics == "single-integrator":
            for key in ("accel_limit", "pursuer_velocities"):
                if getattr(self, key) is not None:
                    raise ScenarioError(
                        f"{key} is only used with dynamics = 'double-integrator' (got "
                        f"{_cut(getattr(self, key), 60)} with single-integrator pursuers)"
                    )
            return
        if self.accel_limit is None:
            raise ScenarioError(
                "double-integrator pursuers need accel_limit (their acceleration bound, > 0)"
            )
        set_(self, "accel_limit", as_positive(self.accel_limit, "accel_limit", error=err))
        if not self.pursuer_speed > self.evader_speed:
            raise ScenarioError(
                f"double-integrator pursuers need pursuer_speed (their velocity bound, "
                f"{self.pursuer_speed}) above evader_speed ({self.evader_speed}): no tube "
                f"can keep a guardian in its sector otherwise"
            )
        if self.pursuer_velocities is None:
            vel = np.zeros_like(self.pursuers)
            vel.setflags(write=False)
        else:
            vel = as_points(self.pursuer_velocities, "pursuer_velocities", error=err)
            if vel.shape != self.pursuers.shape:
                raise ScenarioError(
                    f"pursuer_velocities must have the shape of pursuers {self.pursuers.shape}, "
                    f"got {vel.shape}"
                )
            speeds = InputSet(self.pursuer_speed, self.norm).norm_of(vel)
            bad = np.flatnonzero(speeds > self.pursuer_speed)
            if bad.size:
                i = int(bad[0])
                raise ScenarioError(
                    f"pursuer_velocities[{i}] = {vel[i].tolist()} is faster than pursuer_speed "
                    f"{self.pursuer_speed} ({self.norm}-norm {float(speeds[i])})"
                )
        set_(self, "pursuer_velocities", vel)

    # -- derived -------------------------------------------------------------------------
    @property
    def n_pursuers(self) -> int:
        """Number of pursuers ``N``."""
        return int(self.pursuers.shape[0])

    @property
    def n_evaders(self) -> int:
        """Number of evaders ``E`` (1 unless ``evaders`` lists more)."""
        return 1 if self.evaders is None else int(self.evaders.shape[0])

    @property
    def evader_positions(self) -> np.ndarray:
        """All evaders' initial positions, shape ``(E, 2)`` (read-only)."""
        if self.evaders is not None:
            out: np.ndarray = self.evaders
            return out
        arr = np.array(self.evader)[None, :]
        arr.setflags(write=False)
        return arr

    @property
    def evader_speed_list(self) -> tuple[float, ...]:
        """Each evader's speed bound (``evader_speeds``, or ``evader_speed`` for all)."""
        if self.evader_speeds is not None:
            return tuple(self.evader_speeds)
        return (self.evader_speed,) * self.n_evaders

    @property
    def double_integrator(self) -> bool:
        """Whether the pursuers are double integrators."""
        return self.dynamics == "double-integrator"

    @property
    def limits(self) -> Limits:
        """The input sets and capture radius, as handed to controllers."""
        return Limits(
            pursuer=InputSet(self.pursuer_speed, self.norm),
            evader=InputSet(self.evader_speed, self.norm),
            capture_radius=self.capture_radius,
            encirclement_margin=self.encirclement_margin,
            position_noise=self.position_noise,
            input_noise=self.input_noise,
            accel_limit=self.accel_limit,
        )

    def strategy_options(self, strategy: str) -> dict[str, Any]:
        """Options this scenario (file) gives for the strategy registered as ``strategy``.

        The ``[tube]`` table is the option ``tube`` of the tube-MPC strategies
        (``egp-tmpc``, ``egp-tmpc-paper``); other strategies get none.
        """
        if strategy in ("egp-tmpc", "egp-tmpc-paper"):
            return {"tube": self.tube}
        return {}

    def with_(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (validated again).

        Fields derived from a changed one follow it: new ``evaders`` replace ``evader``
        (and a new ``evader`` drops ``evaders``); new ``pursuers`` of another count drop
        velocities at rest; single-integrator ``dynamics`` drops ``accel_limit`` and
        ``pursuer_velocities``.

        Raises
        ------
        ScenarioError
            A name that is not a field (listing the fields), or a changed value that is
            not valid.
        """
        known = [f.name for f in fields(self)]
        unknown = [k for k in changes if k not in known]
        if unknown:
            raise ScenarioError(
                f"Scenario has no field{'s' if len(unknown) > 1 else ''} "
                f"{', '.join(repr(k) for k in unknown)}; its fields are {', '.join(known)}"
            )
        if "evaders" in changes and "evader" not in changes:
            changes["evader"] = None
        elif "evader" in changes and "evaders" not in changes:
            changes["evaders"] = None
            if self.evader_speeds is not None and "evader_speeds" not in changes:
                changes["evader_speeds"] = None
        new_evaders = changes.get("evaders")
        if (
            new_evaders is not None
            and "evader_speeds" not in changes
            and self.evader_speeds is not None
            and len(new_evaders) != self.n_evaders
        ):
            changes["evader_speeds"] = None
        if changes.get("dynamics") == "single-integrator":
            changes.setdefault("accel_limit", None)
            changes.setdefault("pursuer_velocities", None)
        if (
            "pursuers" in changes
            and "pursuer_velocities" not in changes
            and self.double_integrator
            and not np.any(self.pursuer_velocities)
        ):
            changes["pursuer_velocities"] = None
        return replace(self, **changes)

    # -- built-ins --------------------------------------------------------------------
    @classmethod
    def paper(cls, norm: Norm = "inf") -> Scenario:
        """The simulation of the paper's Section V-B.

        Five pursuers at (10, 90), (-60, 80), (-90, -90), (90, -10), (-90, 30), the evader at
        the origin, ``u_e = 1``, ``u_p = 1.1``, ``r_c = 5``, ``Q = I``, ``R = 0``, ``P = 3I``;
        the horizon (unstated in the paper) is :data:`DEFAULT_HORIZON`.
        """
        return cls(
            pursuers=[[10.0, 90.0], [-60.0, 80.0], [-90.0, -90.0], [90.0, -10.0], [-90.0, 30.0]],
            evader=[0.0, 0.0],
            pursuer_speed=1.1,
            evader_speed=1.0,
            capture_radius=5.0,
            norm=norm,
            max_steps=1000,
            tube=TubeSettings(),
            name="paper" if norm == "inf" else f"paper-norm{norm}",
        )

    # -- (de)serialisation ---------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form with the TOML field names."""
        out: dict[str, Any] = {"name": self.name, "pursuers": self.pursuers.tolist()}
        if self.evaders is None:
            out["evader"] = self.evader.tolist()
        else:
            out["evaders"] = self.evaders.tolist()
        out["pursuer_speed"] = self.pursuer_speed
        out["evader_speed"] = self.evader_speed
        if self.evader_speeds is not None:
            out["evader_speeds"] = list(self.evader_speeds)
        out.update(capture_radius=self.capture_radius, norm=self.norm, max_steps=self.max_steps)
        for k in ("encirclement_margin", "position_noise", "input_noise", "noise", "dynamics"):
            if getattr(self, k) != _DEFAULTS[k]:
                out[k] = getattr(self, k)
        if self.double_integrator:
            out["accel_limit"] = self.accel_limit
            out["pursuer_velocities"] = self.pursuer_velocities.tolist()
        out["tube"] = self.tube.to_dict()
        return out

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "scenario") -> Scenario:
        """Build from a mapping with the TOML field names; unknown keys are errors."""
        if not isinstance(data, dict):
            raise ScenarioError(f"{source}: expected a table of scenario fields, got {data!r}")
        unknown = sorted(set(data) - set(_TOP_FIELDS))
        if unknown:
            raise ScenarioError(
                f"{source}: unknown field(s) {unknown}; known fields are {list(_TOP_FIELDS)}"
            )
        missing = [k for k in ("pursuers",) if k not in data]
        if "evader" not in data and "evaders" not in data:
            missing.append("evader")
        if missing:
            raise ScenarioError(f"{source}: missing required field(s) {missing}")
        kwargs = dict(data)
        if "tube" in kwargs:
            kwargs["tube"] = as_tube_settings(kwargs["tube"])
        return cls(**kwargs)

    @classmethod
    def from_toml(cls, path: str | Path) -> Scenario:
        """Load a scenario from a TOML file (see the module docstring for the layout)."""
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as exc:
            raise ScenarioError(f"cannot read scenario file {str(p)!r}: {exc.strerror}") from exc
        except UnicodeDecodeError as exc:
            raise ScenarioError(f"{p}: not UTF-8 text: {exc}") from exc
        except ValueError as exc:  # e.g. a NUL byte in the path
            raise ScenarioError(f"cannot read scenario file {str(p)!r}: {exc}") from exc
        try:
            data = _toml.loads(text)
        except _toml.TOMLDecodeError as exc:
            raise ScenarioError(f"{p}: not valid TOML: {_toml.error_text(text, exc)}") from exc
        return cls.from_dict(data, source=str(p))

    def to_toml(self) -> str:
        """The scenario as TOML text that :meth:`from_toml` reads back identically."""
        d = self.to_dict()
        lines = [f"name = {_toml_value(d['name'])}"]
        for key in _TOP_FIELDS[1:-1]:
            if key in d:
                lines.append(f"{key} = {_toml_value(d[key])}")
        lines.append("")
        lines.append("[tube]")
        for key, value in d["tube"].items():
            lines.append(f"{key} = {_toml_value(value)}")
        return "\n".join(lines) + "\n"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Scenario) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(repr(self.to_dict()))


#: Defaults of the optional fields (omitted from :meth:`Scenario.to_dict` when unchanged,
#: so files of scenarios without them read the same as before).
_DEFAULTS: dict[str, Any] = {
    "encirclement_margin": 0.0,
    "position_noise": 0.0,
    "input_noise": 0.0,
    "noise": "uniform",
    "dynamics": "single-integrator",
}


def _one_line(value: Any, width: int = 80) -> str:
    """``repr(value)`` on one line, at most ``width`` characters (for error messages)."""
    text = " ".join(repr(value).split())
    return text if len(text) <= width else text[: width - 3] + "..."


def as_tube_settings(data: Any) -> TubeSettings:
    """``data`` as :class:`TubeSettings`: one as it is, or a table (any mapping) of its fields.

    The one check of a ``tube`` value, for scenario files and ``Scenario(tube=...)`` and for
    the tube strategies' ``tube`` option (:func:`encircle.strategies.egp_tmpc.tube_settings`).

    Raises
    ------
    ScenarioError
        Not a TubeSettings nor a mapping, unknown fields (named, whatever their key
        types), or a field value :class:`TubeSettings` refuses; one line each.
    """
    if isinstance(data, TubeSettings):
        return data
    if not isinstance(data, Mapping):
        raise ScenarioError(
            f"tube must be a TubeSettings or a table, got {_one_line(data)} ({type(data).__name__})"
        )
    known = [f.name for f in fields(TubeSettings)]
    unknown = sorted((k for k in data if k not in known), key=repr)
    if unknown:
        raise ScenarioError(f"tube: unknown field(s) {unknown}; known fields are {known}")
    return TubeSettings(**dict(data))


def _toml_value(value: Any) -> str:
    if isinstance(value, str):
        out = []
        for ch in value:
            if ch in ('"', "\\"):
                out.append("\\" + ch)
            elif ord(ch) < 0x20 or ord(ch) == 0x7F:
                out.append(f"\\u{ord(ch):04x}")
            else:
                out.append(ch)
        return '"' + "".join(out) + '"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def builtin_scenarios() -> dict[str, Scenario]:
    """The named built-in scenarios (``paper``, and ``paper-norm2`` with Euclidean inputs)."""
    return {"paper": Scenario.paper("inf"), "paper-norm2": Scenario.paper("2")}


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name, or a scenario TOML file by path."""
    text = str(name_or_path)
    builtins = builtin_scenarios()
    if text in builtins:
        return builtins[text]
    p = Path(text)
    try:
        is_file = p.suffix == ".toml" or p.exists()
    except (OSError, ValueError):  # e.g. a NUL byte in the name
        is_file = True
    if is_file:
        return Scenario.from_toml(p)
    raise ScenarioError(
        f"unknown scenario {text!r}: not a built-in ({sorted(builtins)}) and no such file"
    )
