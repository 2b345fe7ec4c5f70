"""The one game step: input checks, projection, state update, capture, encirclement.

Every player of the game, :func:`encircle.simulate`, the environments of
:mod:`encircle.envs` and the falsifier of :mod:`encircle.verify` (which plays through
``simulate``), steps through :class:`Game`, so they cannot disagree on a rule.

The rules
---------
* **Simultaneous moves** (the information structure of Problem 1): at step ``t`` the
  pursuers' strategy and the evader both see the state at ``t`` (an
  :class:`~encircle.observation.Observation` of read-only *copies*: a policy that writes
  to what it sees changes nothing in the game); neither sees the other's input.
* **Pursuer inputs** must be ``(N, 2)``, finite and inside ``U``; inputs outside ``U`` by
  no more than the rounding tolerance (:data:`~encircle.sets.CONTAINS_RTOL`) are
  projected onto it, anything further out is an error that names the strategy.
* **The evader's input** is checked for shape and finiteness, then projected onto ``W``
  (so a user callable may return a direction of any length).
* **State update** by the agents' :class:`~encircle.dynamics.Dynamics` (eq. 1 for the
  paper's single integrators).
* **Double-integrator pursuers** (``scenario.double_integrator``): the pursuers' state is
  ``(p, v)``, rows of shape ``(N, 4)``, moved by the exact zero-order hold
  ``p + v + a/2, v + a`` (:mod:`encircle.dynamics.double_integrator`); the evader stays a
  single integrator. A strategy's command is an **acceleration** ``a`` (:meth:`Game.
  pursuer_accels`): it must be ``(N, 2)``, finite and inside the acceleration set ``A``
  (the scenario's norm, radius ``accel_limit``; rounding projected as for ``U``), and the
  velocity it produces, ``v + a``, must be inside ``V = {||v|| <= pursuer_speed}``: beyond
  the rounding tolerance that is an error naming the strategy; within it the new velocity
  is projected onto ``V`` after the move (:meth:`Game.move_di`; the position is not
  touched). The observation carries the velocities
  (:attr:`~encircle.observation.Observation.pursuer_velocities`). Noise is refused with
  double integrators (a :class:`~encircle.errors.ScenarioError`): their tube
  (:mod:`encircle.tube.double_integrator`) is built for the evader's input alone.
* **Noise** (:class:`Noise`, when the scenario bounds it): the pursuers' strategy sees
  every position with an error of at most ``position_noise`` (in the scenario's norm; the
  evader sees the truth), and each pursuer's applied input is its command plus an error of
  at most ``input_noise``; the commanded input is checked against ``U``, the applied one
  moves the pursuer and is recorded.
* **Capture** (Definition 2): some pursuer within ``r_c`` (Euclidean) of the evader.
* **Encirclement** (Definition 1): the evader in the closed convex hull of the pursuers,
  judged with the signed hull margin and the tolerance
  :func:`~encircle.geometry.geom_tol`. An evader outside the hull at the step it is
  captured has escaped (the capture does not undo it).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle._validate import _short
from encircle.dynamics import DOUBLE_INTEGRATOR, SINGLE_INTEGRATOR, Dynamics
from encircle.errors import ScenarioError, UsageError, ValidationError
from encircle.geometry import geom_tol, hull_margin
from encircle.observation import Observation, checked_observation
from encircle.scenario import Scenario
from encircle.sets import CONTAINS_RTOL, InputSet

__all__ = [
    "Game",
    "Noise",
    "check_pursuer_inputs",
    "check_single_evader_game",
    "check_pursuer_accels",
    "check_evader_input",
    "numeric_array",
    "project_input",
    "read_only_copy",
]


#: Relative margin of the quick "far from capture" test of :meth:`Game.captured`: the
#: squared distance on floats is within a few ulps of the exact one, and numpy's hypot
#: within one ulp of the exact distance, so a squared distance above ``(r_c (1 + 1e-9))^2``
#: is a distance numpy also finds above ``r_c``.
_FAR_RTOL = 1e-9


def read_only_copy(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """A read-only copy of ``a`` whose flag cannot be set back.

    A float array's copy is built on an immutable ``bytes`` of its values (``tobytes``, in C
    order: the same numbers, bit for bit, in the layout of ``a.copy()``): numpy refuses to
    make an array on a read-only buffer writeable, and one call does what a copy, a flag
    and a view did. Anything else is converted by :func:`numpy.array` first.
    """
    if not (type(a) is np.ndarray and a.dtype == np.float64):
        a = np.array(a, dtype=float)
    c: NDArray[np.float64] = np.ndarray(a.shape, np.float64, a.tobytes())
    return c


#: The kinds of numpy arrays a player's input may be given as (float, signed and unsigned
#: integer, bool; object arrays are converted element by element): complex, string, byte
#: and date arrays are refused rather than converted (numpy would drop an imaginary part
#: with a warning, or parse strings).
_NUMERIC_KINDS = frozenset("fiubO")


def numeric_array(u: Any, what: str) -> NDArray[np.float64]:
    """``np.asarray(u, dtype=float)``, or a :class:`ValidationError` for a non-numeric ``u``.

    ``what`` starts the message, e.g. ``"strategy 'mine' returned"``: the error reads
    ``"<what> non-numeric inputs <u>"``. A float64 array is returned as it is (the same
    object, as ``np.asarray`` does).

    Raises
    ------
    ValidationError
        ``u`` is (or holds) something that is not a real number: complex numbers,
        strings (even numeric ones), ragged nesting, or an array of such a kind (None
        entries become NaN, which the callers refuse as non-finite).
    """
    if type(u) is np.ndarray and u.dtype == np.float64:
        return u
    try:
        raw = np.asarray(u)
        if raw.dtype.kind not in _NUMERIC_KINDS:
            raise ValidationError(f"{what} non-numeric inputs {_short(u, 200)} (dtype {raw.dtype})")
        arr = np.asarray(raw, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        if isinstance(exc, ValidationError):
            raise
        raise ValidationError(f"{what} non-numeric inputs {_short(u, 200)}") from exc
    return arr


def check_pursuer_inputs(u: Any, U: InputSet, n: int, who: str) -> NDArray[np.float64]:
    """The strategy's inputs, checked and (within rounding) projected onto ``U``.

    Raises
    ------
    ValidationError
        Non-numeric values (complex numbers, strings, ...), wrong shape, non-finite
        values, or an input outside ``U`` by more than rounding; the message names the
        strategy ``who``.
    """
    arr = numeric_array(u, f"strategy {who!r} returned")
    if arr.shape != (n, 2):
        raise ValidationError(
            f"strategy {who!r} returned inputs of shape {arr.shape}, need ({n}, 2)"
        )
    flat = arr.ravel().tolist()
    if not all(map(math.isfinite, flat)):
        raise ValidationError(f"strategy {who!r} returned non-finite inputs {arr.tolist()}")
    # U.norm_of(arr).max(), inlined on floats (few pursuers: cheaper than array reductions):
    # the box norm is max |u_k|, the disk's np.hypot
    if U.norm == "inf":
        norm = max(map(abs, flat), default=0.0)
    else:
        norm = max(np.hypot(arr[:, 0], arr[:, 1]).tolist(), default=0.0)
    if norm <= U.radius:
        # inside U: contained, and the projection would return it unchanged, bit for bit
        return arr
    if not np.all(U.contains(arr, rtol=CONTAINS_RTOL)):
        bad = int(np.argmax(U.norm_of(arr)))
        raise ValidationError(
            f"strategy {who!r} returned input {arr[bad].tolist()} for pursuer {bad}, outside "
            f"U (speed bound {U.radius}, norm {U.norm})"
        )
    return np.asarray(U.project(arr))


def check_pursuer_accels(
    a: Any, velocities: NDArray[np.float64], A: InputSet, V: InputSet, who: str
) -> NDArray[np.float64]:
    """A double-integrator strategy's accelerations, checked against ``A`` and ``V``.

    ``a`` must be ``(N, 2)``, finite and inside the acceleration set ``A`` (within
    rounding it is projected onto it, as inputs are onto ``U``), and every new velocity
    ``v + a`` inside the velocity set ``V`` up to the rounding tolerance
    (:data:`~encircle.sets.CONTAINS_RTOL`); the velocity's own rounding is removed after
    the move (:meth:`Game.move_di`).

    Raises
    ------
    ValidationError
        Wrong shape, non-finite values, an acceleration outside ``A`` or a velocity
        outside ``V`` by more than rounding; the message names the strategy ``who``.
    """
    n = velocities.shape[0]
    arr = numeric_array(a, f"strategy {who!r} returned")
    if arr.shape != (n, 2):
        raise ValidationError(
            f"strategy {who!r} returned accelerations of shape {arr.shape}, need ({n}, 2)"
        )
    if not np.isfinite(arr).all():
        raise ValidationError(f"strategy {who!r} returned non-finite accelerations {arr.tolist()}")
    if not np.all(A.norm_of(arr) <= A.radius):
        if not np.all(A.contains(arr, rtol=CONTAINS_RTOL)):
            bad = int(np.argmax(A.norm_of(arr)))
            raise ValidationError(
                f"strategy {who!r} returned acceleration {arr[bad].tolist()} for pursuer "
                f"{bad}, outside the acceleration set (accel_limit {A.radius}, norm {A.norm})"
            )
        arr = np.asarray(A.project(arr))
    new_v = velocities + arr
    if not np.all(V.contains(new_v, rtol=CONTAINS_RTOL)):
        bad = int(np.argmax(V.norm_of(new_v)))
        raise ValidationError(
            f"strategy {who!r} returned acceleration {arr[bad].tolist()} for pursuer {bad} "
            f"at velocity {velocities[bad].tolist()}: the new velocity {new_v[bad].tolist()} "
            f"is faster than pursuer_speed {V.radius} (norm {V.norm}); keep v + a inside it"
        )
    return arr


def project_input(W: InputSet, arr: NDArray[np.float64]) -> NDArray[np.float64]:
    """``W.project(arr)`` for one input, skipping the work when it is already inside."""
    a0, a1 = arr.item(0), arr.item(1)
    # W.norm_of(arr), inlined: max |u_k| for the box, np.hypot for the disk
    norm = max(abs(a0), abs(a1)) if W.norm == "inf" else float(np.hypot(a0, a1))
    if norm <= W.radius:
        return arr  # the projection of a point inside is the point itself, bit for bit
    return np.asarray(W.project(arr))


def check_evader_input(u: Any, who: str) -> NDArray[np.float64]:
    """The evader's input as a finite ``(2,)`` array, or an error naming the evader."""
    if type(u) is np.ndarray and u.dtype.kind not in _NUMERIC_KINDS:
        raise ValidationError(f"evader {who!r} returned a non-numeric input {_short(u, 200)}")
    try:
        arr = np.asarray(u, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValidationError(
            f"evader {who!r} returned a non-numeric input {_short(u, 200)}"
        ) from exc
    if arr.shape != (2,):
        raise ValidationError(
            f"evader {who!r} returned an input of shape {arr.shape}, need (2,): {_short(u, 200)}"
        )
    if not (math.isfinite(arr.item(0)) and math.isfinite(arr.item(1))):
        raise ValidationError(f"evader {who!r} returned a non-finite input {arr.tolist()}")
    return arr


def check_single_evader_game(scenario: Scenario) -> None:
    """Raise unless the single-evader game can play ``scenario`` (what :class:`Game` checks).

    One rule for :func:`encircle.simulate`, the environments and the batched engine
    (:func:`encircle.batch.simulate_batch`, which builds no :class:`Game`).

    Raises
    ------
    ValidationError
        ``scenario`` is not a :class:`~encircle.scenario.Scenario`.
    ScenarioError
        Several evaders (:func:`encircle.simulate_teams` plays them); an evader speed of
        its own (``evader_speeds``) below ``evader_speed``, which this game would not
        play (its evader moves within ``W``, the bound ``evader_speed``); noise with
        double-integrator pursuers.
    """
    if not isinstance(scenario, Scenario):
        raise ValidationError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    if scenario.n_evaders != 1:
        raise ScenarioError(
            f"scenario {scenario.name!r} has {scenario.n_evaders} evaders; the single-evader "
            f"game plays one (use encircle.simulate_teams to play several, and "
            f"encircle.verify.falsify_teams to search their inputs)"
        )
    speeds = scenario.evader_speeds
    if speeds is not None and speeds[0] != scenario.evader_speed:
        raise ScenarioError(
            f"scenario {scenario.name!r}: evader_speeds = {list(speeds)} differs from "
            f"evader_speed = {scenario.evader_speed}; the single-evader game moves its evader "
            f"within evader_speed (the bound W of the tubes): set evader_speed = {speeds[0]} "
            f"(and drop evader_speeds), or play it with encircle.simulate_teams"
        )
    if scenario.double_integrator and (scenario.position_noise > 0 or scenario.input_noise > 0):
        raise ScenarioError(
            f"scenario {scenario.name!r}: noise (position_noise="
            f"{scenario.position_noise}, input_noise={scenario.input_noise}) is not "
            f"supported with double-integrator pursuers (their tube is built for the "
            f"evader's input alone); set both to 0 or use single-integrator pursuers"
        )


class Game:
    """The rules of one scenario's game (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        Limits (``U``, ``W``), capture radius and number of pursuers.
    dynamics : Dynamics, optional
        The pursuers' and the evader's dynamics (default: eq. 1). With
        ``scenario.double_integrator`` the pursuers are double integrators regardless
        (:attr:`pursuer_dynamics`), and the evader a single integrator.

    Raises
    ------
    ScenarioError
        Several evaders, or noise with double-integrator pursuers.
    """

    def __init__(self, scenario: Scenario, dynamics: Dynamics = SINGLE_INTEGRATOR) -> None:
        check_single_evader_game(scenario)
        self.scenario = scenario
        self.limits = scenario.limits
        self.U: InputSet = self.limits.pursuer
        self.W: InputSet = self.limits.evader
        self.capture_radius = float(scenario.capture_radius)
        # squared distances above this are certainly beyond the capture radius
        self._far2 = (self.capture_radius * (1.0 + _FAR_RTOL)) ** 2
        self.n_pursuers = scenario.n_pursuers
        self.dynamics = dynamics
        #: Whether the pursuers are double integrators (state ``(N, 4)``, input acceleration).
        self.double_integrator = bool(scenario.double_integrator)
        #: The pursuers' model (:data:`~encircle.dynamics.DOUBLE_INTEGRATOR` or ``dynamics``).
        self.pursuer_dynamics: Dynamics = dynamics
        #: The acceleration set of double-integrator pursuers (None for single integrators).
        self.A: InputSet | None = None
        if self.double_integrator:
            self.pursuer_dynamics = DOUBLE_INTEGRATOR
            self.A = InputSet(float(scenario.accel_limit), scenario.norm)

    @staticmethod
    def observe(
        t: int,
        evader: NDArray[np.float64],
        pursuers: NDArray[np.float64],
        velocities: NDArray[np.float64] | None = None,
    ) -> Observation:
        """What the players see at step ``t``: read-only copies of the positions.

        With double-integrator pursuers, ``velocities`` (N, 2) are passed on too.
        """
        if velocities is None:
            return checked_observation(t, read_only_copy(evader), read_only_copy(pursuers))
        return checked_observation(
            t, read_only_copy(evader), read_only_copy(pursuers), read_only_copy(velocities)
        )

    def initial_pursuer_state(self) -> NDArray[np.float64]:
        """The pursuers' initial state: positions ``(N, 2)``, or ``(p, v)`` rows ``(N, 4)``."""
        p = np.array(self.scenario.pursuers, dtype=float)
        if not self.double_integrator:
            return p
        return np.concatenate([p, np.array(self.scenario.pursuer_velocities, dtype=float)], 1)

    def pursuer_accels(
        self, a: Any, velocities: NDArray[np.float64], who: str
    ) -> NDArray[np.float64]:
        """:func:`check_pursuer_accels` against this game's ``A`` and ``V = U``.

        Raises
        ------
        UsageError
            With single-integrator pursuers (whose inputs are velocities).
        """
        if self.A is None:
            raise UsageError("Game.pursuer_accels is for double-integrator pursuers")
        return check_pursuer_accels(a, velocities, self.A, self.U, who)

    def move_di(
        self,
        state: NDArray[np.float64],
        evader: NDArray[np.float64],
        a: NDArray[np.float64],
        ue: NDArray[np.float64],
        out_state: NDArray[np.float64] | None = None,
        out_evader: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Double-integrator pursuers (state ``(N, 4)``) and the evader move, simultaneously.

        ``a`` must come from :meth:`pursuer_accels`, so ``v + a`` is in ``V`` up to
        rounding; a velocity that rounding left outside ``V`` is projected onto it.
        """
        new = DOUBLE_INTEGRATOR.step(state, a, out_state)
        v = new[:, 2:4]
        if not np.all(self.U.norm_of(v) <= self.U.radius):
            new[:, 2:4] = self.U.project(v)
        return new, SINGLE_INTEGRATOR.step(evader, ue, out_evader)

    def pursuer_inputs(self, u: Any, who: str) -> NDArray[np.float64]:
        """:func:`check_pursuer_inputs` against this game's ``U``."""
        return check_pursuer_inputs(u, self.U, self.n_pursuers, who)

    def evader_input(self, u: Any, who: str) -> NDArray[np.float64]:
        """The evader's input, checked and projected onto ``W``."""
        return project_input(self.W, check_evader_input(u, who))

    def move(
        self,
        pursuers: NDArray[np.float64],
        evader: NDArray[np.float64],
        up: NDArray[np.float64],
        ue: NDArray[np.float64],
        out_pursuers: NDArray[np.float64] | None = None,
        out_evader: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Both sides move by their dynamics (eq. 1), simultaneously."""
        step = self.dynamics.step
        return step(pursuers, up, out_pursuers), step(evader, ue, out_evader)

    def captured(self, pursuers: NDArray[np.float64], evader: NDArray[np.float64]) -> bool:
        """Definition 2: the nearest pursuer within ``r_c`` (Euclidean).

        Far from capture (every squared distance, on floats, above ``r_c^2`` by a relative
        :data:`_FAR_RTOL`, which rounding cannot bridge) the answer is False without the
        exact distances; otherwise it is decided by them (:func:`numpy.hypot`).
        """
        if (
            type(pursuers) is np.ndarray
            and type(evader) is np.ndarray
            and evader.shape == (2,)
            and pursuers.ndim == 2
            and pursuers.shape[1] == 2
        ):
            ex, ey = evader.tolist()
            flat = pursuers.ravel().tolist()
            far = self._far2
            for px, py in zip(flat[0::2], flat[1::2], strict=True):
                dx, dy = px - ex, py - ey
                if not dx * dx + dy * dy > far:  # (NaN: not far)
                    break
            else:
                if flat:
                    return False
        d = pursuers - evader
        # min on floats: the same value as ndarray.min() (no NaN: positions are finite)
        nearest: float = min(np.hypot(d[:, 0], d[:, 1]).tolist())
        return nearest <= self.capture_radius

    def nearest(self, pursuers: NDArray[np.float64], evader: NDArray[np.float64]) -> float:
        """Distance from the evader to the nearest pursuer."""
        d = pursuers - evader
        return float(np.hypot(d[:, 0], d[:, 1]).min())

    @staticmethod
    def encirclement(
        pursuers: NDArray[np.float64], evader: NDArray[np.float64]
    ) -> tuple[float, bool]:
        """``(signed hull margin, encircled)`` by Definition 1 with the closed hull."""
        margin = float(hull_margin(pursuers, evader))
        return margin, bool(margin >= -geom_tol(pursuers, evader))


def _ball_uniform(
    rng: np.random.Generator, radius: float, norm: str, n: int
) -> NDArray[np.float64]:
    """``n`` points uniform in the ball of ``radius`` (box for "inf", disk for "2")."""
    if norm == "inf":
        out: NDArray[np.float64] = rng.uniform(-radius, radius, size=(n, 2))
        return out
    r = radius * np.sqrt(rng.uniform(size=n))
    phi = rng.uniform(0.0, 2.0 * np.pi, size=n)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi)])


def _extreme_toward(v: NDArray[np.float64], radius: float, norm: str) -> NDArray[np.float64]:
    """The point of the ball's boundary in the direction of each row of ``v`` (0 for 0)."""
    n = np.abs(v).max(axis=-1) if norm == "inf" else np.hypot(v[..., 0], v[..., 1])
    safe = np.where(n > 0, n, 1.0)
    out: NDArray[np.float64] = np.where((n > 0)[..., None], v * (radius / safe)[..., None], 0.0)
    return out


class Noise:
    """Bounded sensing and actuation noise of a scenario, drawn from one generator.

    ``"uniform"``: uniform in the bound (the box or the disk of the scenario's norm), drawn
    independently for every position and input.

    ``"adversarial"``: a fixed deterministic rule, no draw. Each error is the point where
    the ray along a chosen direction ``v`` leaves the bound's ball, ``nu v / ||v||`` in the
    scenario's norm (in the box norm that is on an edge of the box, a corner only for a
    diagonal ``v``; zero for ``v = 0``):

    * observed pursuer ``i``: ``v = e - p_i`` (shifted toward the true evader);
    * observed evader: ``v = e - mean_i p_i`` (shifted away from the pursuers' centroid);
    * applied input: the command ``u_i`` minus ``input_noise u_i / ||u_i||`` (shortened
      along itself by ``input_noise``; a command shorter than that is reversed, a zero
      command is applied unchanged).

    It is *not* the worst case of any criterion: no maximisation is done (over the
    bound's extreme points, over time, or against the tube's error set or the capture
    time), and other errors in the bound can hurt a strategy more; it is a reproducible
    stress that makes the team believe itself closer and the evader farther out than
    they are, and move slower than commanded.

    ``rng`` may be left out (None) while nothing is drawn: :func:`encircle.simulate` seeds
    the noise's stream only for a scenario with noise (:attr:`active`).
    """

    def __init__(self, scenario: Scenario, rng: np.random.Generator | None = None) -> None:
        self.position = float(scenario.position_noise)
        self.input = float(scenario.input_noise)
        self.norm = scenario.norm
        self.adversarial = scenario.noise == "adversarial"
        #: The generator of the draws; may be None (set later) while nothing is drawn.
        self.rng = rng

    def _generator(self) -> np.random.Generator:
        if self.rng is None:
            raise UsageError("Noise draws need a generator: pass rng or set Noise.rng")
        return self.rng

    @property
    def active(self) -> bool:
        """Whether there is any noise to draw."""
        return self.position > 0 or self.input > 0

    def observe(
        self, evader: NDArray[np.float64], pursuers: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The positions as the pursuers observe them: ``(evader, pursuers)``."""
        if self.position == 0:
            return evader, pursuers
        nu = self.position
        if self.adversarial:
            dp = _extreme_toward(evader - pursuers, nu, self.norm)
            de = _extreme_toward((evader - pursuers.mean(axis=0))[None, :], nu, self.norm)[0]
        else:
            d = _ball_uniform(self._generator(), nu, self.norm, pursuers.shape[0] + 1)
            dp, de = d[1:], d[0]
        return evader + de, pursuers + dp

    def apply(self, up: NDArray[np.float64]) -> NDArray[np.float64]:
        """The applied inputs: the commands plus their errors."""
        if self.input == 0:
            return up
        if self.adversarial:
            return up - _extreme_toward(up, self.input, self.norm)
        return up + _ball_uniform(self._generator(), self.input, self.norm, up.shape[0])
