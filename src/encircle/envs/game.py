"""The game the environments share: action mapping, scenarios, policies, one step, rewards.

Every environment of :mod:`encircle.envs` is a thin adapter over :class:`GameDriver`, so
the Gymnasium and PettingZoo environments play exactly the same game as
:func:`encircle.simulate` (simultaneous moves by eq. (1), capture by Definition 2,
encirclement by Definition 1 with the closed hull and :func:`~encircle.geometry.geom_tol`).

Double-integrator pursuers (``scenario.double_integrator``) carry over: the driver keeps
their velocities (:attr:`GameDriver.velocities`), the built-in side sees them in its
:class:`~encircle.observation.Observation`, a pursuer's action is an **acceleration**
(mapped into the acceleration set ``A``, radius ``accel_limit``, by
:func:`action_to_input`, then saturated by :func:`saturate_accels` so that ``v + a`` stays
in ``V``), and every step goes through :meth:`encircle.game.Game.pursuer_accels` and
:meth:`encircle.game.Game.move_di`, the step of :func:`encircle.simulate`.

Sensing and actuation noise (``position_noise``, ``input_noise``, ``noise``) is the noise
of :func:`encircle.simulate` (:class:`encircle.game.Noise`): the pursuers sense the
positions with position noise (the built-in strategy, and the observations of pursuer
agents), the evader senses them exactly, and every pursuer's applied input carries the
input noise, the agents' included. The noise has its own stream, seeded from the
environment's generator at each reset of a noisy scenario, and draws in the order
``simulate`` draws (the strategy's reset observation, then each step's observation and
inputs), so an adversarial-noise episode replays ``simulate``'s bit for bit.
"""

from __future__ import annotations

import inspect
import numbers
import threading
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle._validate import as_int, as_nonnegative, as_positive
from encircle.errors import (
    EncircleError,
    InfeasibleError,
    NoEGPError,
    NotEncircledError,
    StartsCapturedError,
    UsageError,
    ValidationError,
)
from encircle.evaders import make_evader
from encircle.game import Game, Noise
from encircle.geometry import hull_margin, nearest_distance
from encircle.observation import Observation
from encircle.registry import as_options
from encircle.scenario import Scenario, load_scenario
from encircle.sets import InputSet
from encircle.strategies import PursuitStrategy, make_strategy

__all__ = [
    "ACTION_BOUND",
    "MAX_DRAWS",
    "Rewards",
    "Transition",
    "GameDriver",
    "GameViews",
    "StartsCapturedError",
    "action_to_input",
    "check_action",
    "holds_bool",
    "real_array",
    "check_keywords",
    "input_to_action",
    "resolve_scenario",
    "saturate_accels",
]

#: Actions are boxes ``[-ACTION_BOUND, ACTION_BOUND]^2`` per agent.
ACTION_BOUND = 1.0

#: The largest float32: observations are float32 and must stay below it in magnitude.
_F32_MAX = float(np.finfo(np.float32).max)
#: The smallest normal float32: below it a value keeps fewer than 24 bits (subnormal).
_F32_TINY = float(np.finfo(np.float32).tiny)

#: How many scenarios a reset draws from a family before giving up, when drawn scenarios
#: start captured or are rejected by the driving strategy (no EGP, infeasible tube).
#: Families are meant to produce valid games; 100 rejections in a row mean the family and
#: the strategy do not fit, which is reported instead of looping forever.
MAX_DRAWS = 100

#: Errors of a strategy's ``reset`` that mean "this initial state does not suit me"
#: (a family draw is then rejected and redrawn).
_REJECTIONS: tuple[type[EncircleError], ...] = (NotEncircledError, NoEGPError, InfeasibleError)

#: The attribute in which a policy object records the token of the environment that reset
#: it last (:meth:`GameDriver.claim`): on the object itself, so that a deep copy or a pickle
#: of it carries the claim with the game state it holds. Objects without a ``__dict__``
#: are recorded in :data:`_CLAIMS` by id instead (the driver holds them, so the id is
#: theirs while it steps).
_OWNER_ATTR = "_encircle_env_owner"
_CLAIMS: dict[int, str] = {}
_CLAIMS_LOCK = threading.Lock()


def _owner_of(obj: Any) -> str | None:
    state = getattr(obj, "__dict__", None)
    if isinstance(state, dict):
        owner = state.get(_OWNER_ATTR)
        return owner if isinstance(owner, str) else None
    return _CLAIMS.get(id(obj))


def _set_owner(obj: Any, token: str) -> None:
    state = getattr(obj, "__dict__", None)
    if isinstance(state, dict):
        state[_OWNER_ATTR] = token
    else:
        with _CLAIMS_LOCK:
            _CLAIMS[id(obj)] = token


def check_keywords(owner: str, init: Callable[..., Any], unknown: Mapping[str, Any]) -> None:
    """Refuse keywords that an environment's ``__init__`` does not take.

    The environments collect stray keywords in ``**unknown`` (instead of Python's
    ``TypeError``) so that a misspelt keyword, given directly or through
    ``gymnasium.make`` / ``make_vec`` / ``parallel_env``, is an
    :class:`~encircle.errors.ValidationError` like every other bad argument.

    Parameters
    ----------
    owner : str
        The environment's class name, for the message.
    init : callable
        Its ``__init__``: the accepted keywords are its named parameters.
    unknown : mapping
        The keywords ``__init__`` did not name.

    Raises
    ------
    ValidationError
        ``unknown`` is not empty; the message names the unknown keywords and lists the
        accepted ones.
    """
    if not unknown:
        return
    accepted = [
        name
        for name, param in inspect.signature(init).parameters.items()
        if name != "self"
        and param.kind not in (inspect.Parameter.VAR_KEYWORD, inspect.Parameter.VAR_POSITIONAL)
    ]
    names = ", ".join(repr(k) for k in sorted(unknown))
    plural = "s" if len(unknown) > 1 else ""
    raise ValidationError(
        f"unknown keyword{plural} {names} for {owner}; accepted keywords: {', '.join(accepted)}"
    )


def action_to_input(action: ArrayLike, input_set: InputSet) -> NDArray[np.float64]:
    """Map box actions in ``[-1, 1]^2`` onto an input set (row-wise, shape ``(..., 2)``).

    The map is a bijection from the square onto the set that preserves direction:

    * infinity norm (the paper's box): ``u = r * a``;
    * Euclidean norm (the disk): ``u = r * a * ||a||_inf / ||a||_2`` (and ``u = 0`` for
      ``a = 0``), so ``||u||_2 = r * ||a||_inf``: each square ``||a||_inf = c`` maps onto the
      circle of radius ``r * c``, and the whole boundary of the action box is full speed.

    Components outside ``[-1, 1]`` are clipped first (the usual treatment of the Gaussian
    actions of policy-gradient methods).

    Parameters
    ----------
    action : array_like, shape (..., 2)
        Finite actions.
    input_set : InputSet
        ``U`` (pursuers) or ``W`` (evader), radius ``r``.

    Returns
    -------
    ndarray, shape (..., 2)
        Inputs inside ``input_set``.

    Raises
    ------
    ValidationError
        The action is not numeric, has the wrong shape, or is not finite.
    """
    a = _finite_vectors(action, "action")
    a = np.clip(a, -ACTION_BOUND, ACTION_BOUND)
    r = input_set.radius
    if input_set.norm == "inf":
        out: NDArray[np.float64] = r * a
        return out
    m = np.max(np.abs(a), axis=-1)
    n = np.hypot(a[..., 0], a[..., 1])
    scale = np.where(n > 0, m / np.where(n > 0, n, 1.0), 0.0)
    res: NDArray[np.float64] = r * a * scale[..., None]
    return res


def input_to_action(u: ArrayLike, input_set: InputSet) -> NDArray[np.float64]:
    """Inverse of :func:`action_to_input`: the box action that produces input ``u``.

    Inputs outside the set are first projected onto it (so a strategy's output always has
    an action). A zero-radius set maps everything to the zero action.

    The round trip ``action_to_input(input_to_action(u, S), S)`` gives back ``u`` (inside
    ``S``) only up to rounding:

    * box norm (``"inf"``): **exactly**, bit for bit, when the radius ``r`` is a power of
      two (the paper's ``u_e = 1`` included): ``r * (u / r)`` is then exact. For other
      radii the round trip is within one ulp of each component,
      ``|u'_i - u_i| <= numpy.spacing(u_i)`` (about 15% of random inputs differ);
    * Euclidean norm (``"2"``): never guaranteed exact (the square-to-disk map and its
      inverse round several times): ``|u'_i - u_i| <= 1e-15 * r`` (typically ~4e-16 r;
      about 60% of random inputs differ).

    So driving an environment with the actions of a policy's inputs replays that policy's
    trajectory bit for bit only in the first case; otherwise the trajectories agree to
    rounding at first and may drift apart over an episode.

    Parameters
    ----------
    u : array_like, shape (..., 2)
        Inputs.
    input_set : InputSet
        The set they belong to.

    Returns
    -------
    ndarray, shape (..., 2)
        Actions in ``[-1, 1]^2``.
    """
    v = np.asarray(input_set.project(_finite_vectors(u, "input")), dtype=float)
    r = input_set.radius
    if r == 0.0:
        return np.zeros_like(v)
    a = v / r
    if input_set.norm == "2":
        m = np.max(np.abs(v), axis=-1)
        n = np.hypot(v[..., 0], v[..., 1])
        a = a * np.where(m > 0, n / np.where(m > 0, m, 1.0), 0.0)[..., None]
    out: NDArray[np.float64] = np.clip(a, -ACTION_BOUND, ACTION_BOUND)
    return out


def saturate_accels(
    a: NDArray[np.float64], velocities: NDArray[np.float64], V: InputSet
) -> NDArray[np.float64]:
    """Accelerations ``a`` of an agent, saturated so that the new velocity stays in ``V``.

    ``a' = proj_V(v + a) - v``: ``a`` itself when ``v + a`` is in ``V`` (bit for bit), else
    the acceleration to the nearest velocity of ``V``. The projection onto the ball ``V``
    (disk, or box: a component-wise clip) is non-expansive in ``V``'s own norm and fixes
    ``v`` (``v`` is in ``V``), so ``||a'|| <= ||a||``: a saturated action stays in the
    acceleration set ``A`` of the same norm. This is the environment's treatment of an
    agent's command, like the clip of out-of-range action components; the result still
    goes through :meth:`encircle.game.Game.pursuer_accels` (the rule of the game).

    Parameters
    ----------
    a : ndarray, shape (N, 2)
        Accelerations (already inside ``A``).
    velocities : ndarray, shape (N, 2)
        Current velocities, inside ``V``.
    V : InputSet
        The velocity set (``U``: radius ``pursuer_speed``, the scenario's norm).

    Returns
    -------
    ndarray, shape (N, 2)
    """
    new_v = velocities + a
    inside = V.norm_of(new_v) <= V.radius
    if np.all(inside):
        return a
    out: NDArray[np.float64] = np.array(a, dtype=float)
    out[~inside] = np.asarray(V.project(new_v[~inside])) - velocities[~inside]
    return out


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def real_array(value: Any, field: str) -> NDArray[np.float64]:
    """``value`` as a float array if every entry is a real number (no bool, complex, text).

    Ragged input, strings, bytes, booleans, complex numbers and objects that are not real
    numbers (``None`` included) are refused as non-numeric instead of being coerced
    (numpy would drop an imaginary part, or turn ``None`` into NaN).
    """
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"{field} must be numeric, got {_short(value)}") from exc
    if not isinstance(value, np.ndarray) and raw.dtype.kind in "iuf" and holds_bool(value):
        # a list mixing booleans with numbers: numpy has promoted them to numbers
        raise ValidationError(
            f"{field} must be numeric (real numbers), got {_short(value)} (booleans)"
        )
    kind = raw.dtype.kind
    if kind == "O":
        ok = all(
            isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_)) for x in raw.flat
        )
    else:
        ok = kind in "iuf"
    if not ok:
        raise ValidationError(
            f"{field} must be numeric (real numbers), got {_short(value)} of dtype {raw.dtype}"
        )
    try:
        return np.asarray(raw, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValidationError(f"{field} must be numeric, got {_short(value)}") from exc


def holds_bool(value: Any) -> bool:
    """Whether nested lists or tuples ``value`` hold a bool anywhere."""
    if isinstance(value, (bool, np.bool_)):
        return True
    if isinstance(value, (list, tuple)):
        return any(holds_bool(v) for v in value)
    return False


def _finite_vectors(value: ArrayLike, field: str) -> NDArray[np.float64]:
    arr = real_array(value, field)
    if arr.ndim == 0 or arr.shape[-1] != 2:
        raise ValidationError(f"{field} must have shape (..., 2), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValidationError(f"{field} must be finite, got {arr.tolist()}")
    return arr


def check_action(value: Any, field: str) -> NDArray[np.float64]:
    """One agent's action as a float array of shape ``(2,)``, or a ValidationError naming it.

    Entries must be real numbers (not bool, complex, text or None) and finite; components
    outside ``[-1, 1]`` are accepted (:func:`action_to_input` clips them). The environments
    check every action with it before anything of the game is changed.
    """
    a = real_array(value, field)
    if a.shape != (2,):
        raise ValidationError(f"{field} must have shape (2,), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValidationError(f"{field} must be finite, got {a.tolist()}")
    return a


@dataclass(frozen=True)
class Rewards:
    """Reward weights, from the evader's side; the pursuers get the negative (zero-sum).

    At each step the evader receives

    * ``-capture`` if the step ends in capture (Definition 2), and nothing else;
    * otherwise ``survive``, plus ``escape`` if this is the first step of the episode at
      which the evader is outside the closed hull of the pursuers after having been inside
      it at the previous step (the encirclement is *broken*; paid once per episode).

    Every pursuer receives minus the evader's reward (a shared team reward).

    Parameters
    ----------
    survive : float
        Per step the evader is not captured (>= 0).
    capture : float
        Penalty to the evader on capture (>= 0).
    escape : float
        Bonus to the evader when it first breaks the encirclement (>= 0).
    """

    survive: float = 0.01
    capture: float = 1.0
    escape: float = 1.0

    def __post_init__(self) -> None:
        for name in ("survive", "capture", "escape"):
            value = as_nonnegative(getattr(self, name), f"rewards.{name}")
            object.__setattr__(self, name, value)

    def evader_reward(self, *, captured: bool, escaped_now: bool) -> float:
        """The evader's reward for one step with these events."""
        if captured:
            return -self.capture
        return self.survive + (self.escape if escaped_now else 0.0)


@dataclass(frozen=True)
class Transition:
    """What one step of the game produced.

    Attributes
    ----------
    t : int
        Step index after the move.
    captured : bool
        Capture condition at ``t``.
    encircled : bool
        Encirclement condition at ``t`` (closed hull, tolerance ``geom_tol``).
    escaped_now : bool
        This step broke the encirclement for the first time in the episode.
    escaped : bool
        The encirclement has been broken at some step of the episode so far.
    hull_margin : float
        Signed distance from the evader to the hull boundary (negative outside).
    nearest_distance : float
        Distance from the evader to the nearest pursuer.
    evader_reward : float
        The evader's reward (see :class:`Rewards`); the pursuers get its negative.
    terminated : bool
        Captured, or escaped with ``terminate_on_escape``.
    truncated : bool
        Not terminated and ``t`` reached the step limit.
    """

    t: int
    captured: bool
    encircled: bool
    escaped_now: bool
    escaped: bool
    hull_margin: float
    nearest_distance: float
    evader_reward: float
    terminated: bool
    truncated: bool

    def info(self) -> dict[str, Any]:
        """A fresh info dictionary (plain Python scalars)."""
        return {
            "t": self.t,
            "captured": self.captured,
            "encircled": self.encircled,
            "escaped": self.escaped,
            "hull_margin": self.hull_margin,
            "nearest_distance": self.nearest_distance,
        }


def resolve_scenario(scenario: Scenario | str | None) -> Scenario:
    """``None`` is the paper's scenario; a string is a built-in name or a TOML path."""
    if scenario is None:
        return Scenario.paper()
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, str):
        return load_scenario(scenario)
    raise ValidationError(
        f"scenario must be a Scenario, a built-in name or a TOML path, got {scenario!r}"
    )


def _family_sampler(family: str) -> Any:
    try:
        from encircle.experiments.families import FAMILIES, sample_scenario
    except ImportError as exc:  # the experiments package is optional at run time
        raise ValidationError(
            f"family={family!r} needs encircle.experiments.families, which cannot be "
            f"imported: {exc}"
        ) from exc
    if family not in FAMILIES:
        raise ValidationError(f"family must be one of {tuple(FAMILIES)}, got {family!r}")
    return sample_scenario


class GameDriver:
    """One pursuit-evasion game with some agents driven by built-in policies.

    Parameters
    ----------
    scenario : Scenario, str or None
        The fixed scenario, or the base of a family (``None``: the paper's scenario).
    family : str, optional
        A scenario family of :mod:`encircle.experiments.families`: every reset draws a new
        scenario with the base's number of pursuers, speed ratio and norm.
    strategy : str or PursuitStrategy, optional
        Drives the pursuers listed in ``scripted``.
    strategy_options : mapping, optional
        Keyword options of a registered strategy.
    scripted : sequence of int, optional
        Indices of the pursuers whose inputs come from ``strategy`` (None: all of them
        when there is a strategy, none otherwise).
    evader : str or callable, optional
        Drives the evader (a registered name or any callable ``observation -> (2,)``).
    evader_options : mapping, optional
        Keyword options of a registered evader.
    rewards : Rewards
    max_steps : int, optional
        Step limit (default: the scenario's ``max_steps``).
    terminate_on_escape : bool
        End the episode (terminated) when the encirclement is first broken.
    length_scale : float, optional
        Positions in observations are divided by it (default: the largest initial
        distance from the evader to a pursuer in the base scenario).
    """

    def __init__(
        self,
        scenario: Scenario | str | None,
        *,
        family: str | None,
        strategy: str | PursuitStrategy | None,
        strategy_options: Mapping[str, Any] | None,
        scripted: Sequence[int] | None,
        evader: Any,
        evader_options: Mapping[str, Any] | None,
        rewards: Rewards | None,
        max_steps: int | None,
        terminate_on_escape: bool,
        length_scale: float | None,
    ) -> None:
        self.base = resolve_scenario(scenario)
        n = self.base.n_pursuers
        self.family = family
        self._sample = None if family is None else _family_sampler(family)
        if family is not None and self.base.evader_speed == 0.0:
            raise ValidationError(
                "family needs a base scenario with evader_speed > 0 (for the speed ratio), "
                "got evader_speed 0.0"
            )
        if scripted is None:
            scripted = range(n) if strategy is not None else ()
        scripted = [_index(i, n) for i in scripted]
        repeated = sorted({i for i in scripted if scripted.count(i) > 1})
        if repeated:
            raise ValidationError(
                f"scripted_pursuers must list each pursuer once, got {scripted} (repeated: "
                f"{repeated})"
            )
        if strategy is None and scripted:
            raise ValidationError(f"scripted pursuers {list(scripted)} need a strategy")
        if strategy is not None and not scripted:
            raise ValidationError(
                f"strategy {strategy!r} is given but scripted is empty: it would drive no pursuer"
            )
        if strategy is not None and not isinstance(strategy, (str, PursuitStrategy)):
            raise ValidationError(
                f"strategy must be a registered name or a PursuitStrategy, got {strategy!r}"
            )
        self.scripted = tuple(sorted(set(scripted)))
        self.strategy_spec = strategy
        self.strategy_options = as_options(strategy_options, "strategy_options")
        if strategy_options and not isinstance(strategy, str):
            raise ValidationError("strategy_options apply only to a registered strategy name")
        if isinstance(strategy, str):
            # unknown names and options fail now (names with the list of registered ones)
            make_strategy(strategy, self.base, **self.strategy_options)
        self.evader_spec = evader
        self.evader_options = as_options(evader_options, "evader_options")
        if evader is not None:
            make_evader(evader, **self.evader_options)  # validate the name and options now
        elif self.evader_options:
            raise ValidationError(
                f"evader_options apply only to a scripted evader (evader=<registered name>); "
                f"the evader is an agent here, got evader_options {self.evader_options!r}"
            )
        self.rewards = rewards if rewards is not None else Rewards()
        if not isinstance(self.rewards, Rewards):
            raise ValidationError(f"rewards must be a Rewards, got {rewards!r}")
        self.max_steps = None if max_steps is None else as_int(max_steps, "max_steps", minimum=1)
        if not isinstance(terminate_on_escape, bool):
            raise ValidationError(
                f"terminate_on_escape must be a bool, got {terminate_on_escape!r}"
            )
        self.terminate_on_escape = terminate_on_escape
        if length_scale is None:
            d = self.base.pursuers - self.base.evader
            length_scale = float(np.max(np.hypot(d[:, 0], d[:, 1])))
            if length_scale == 0.0:
                length_scale = 1.0
        self.length_scale = as_positive(length_scale, "length_scale")
        if family is None:
            self._check_length_scale(self.base)
        self.n_pursuers = n
        #: This driver's mark on the policy objects it resets (:meth:`claim`): random, so
        #: that drivers of different processes (a pickled environment) never share one.
        self._token = uuid.uuid4().hex
        self.scenario: Scenario = self.base
        self.game = Game(self.base)
        self.strategy: PursuitStrategy | None = None
        self.evader_policy: Any = None
        self.t = 0
        self.limit = self.base.max_steps
        self.pursuers: NDArray[np.float64] = np.array(self.base.pursuers, dtype=float)
        self.evader: NDArray[np.float64] = np.array(self.base.evader, dtype=float)
        #: Whether the pursuers are double integrators (fixed by the base scenario).
        self.double_integrator = bool(self.base.double_integrator)
        #: The pursuers' velocities ``(N, 2)`` with double integrators, else None.
        self.velocities: NDArray[np.float64] | None = self._initial_velocities(self.base)
        self.encircled = True
        self.escaped = False
        self.done = True
        self.started = False
        self.last: Transition | None = None
        #: The sensing and actuation noise of the current episode's scenario.
        self.noise = Noise(self.base)
        #: ``(evader, pursuers)`` as the pursuers sense them at the current step (None: the
        #: true positions, a scenario without position noise).
        self.sensed: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None

    # -- episode --------------------------------------------------------------------------
    @staticmethod
    def _keeps_state(field: str, obj: Any) -> bool:
        """Whether ``obj`` holds an episode's state: a strategy, or an evader with a ``reset``."""
        if obj is None or isinstance(obj, (str, type)):
            return False
        return field == "strategy" or callable(getattr(obj, "reset", None))

    def _stateful(self) -> list[tuple[str, Any]]:
        """The policy objects that play this environment's episode and keep its state.

        The objects given as instances, and those built from a name for the episode in
        progress (public as :attr:`strategy` and :attr:`evader_policy`, so they can be
        handed to another environment too); a plain function keeps nothing.
        """
        out: list[tuple[str, Any]] = []
        for field, obj in (
            ("strategy", self.strategy_spec),
            ("strategy", self.strategy),
            ("evader", self.evader_spec),
            ("evader", self.evader_policy),
        ):
            if self._keeps_state(field, obj) and all(o is not obj for _, o in out):
                out.append((field, obj))
        return out

    def claim(self, *objects: tuple[str, Any]) -> None:
        """Make this driver the owner of its policy objects (at each reset, before theirs).

        An object holds one episode's state and is reset at every episode, so the
        environment that reset it last is the one whose game it now holds. :meth:`step`
        checks that this driver is still that owner (:meth:`check_owner`). It claims the
        objects given as instances, and ``objects``: ``(field, object)`` pairs, the ones
        just built from a name for the episode that starts.
        """
        given = (("strategy", self.strategy_spec), ("evader", self.evader_spec))
        for field, obj in (*given, *objects):
            if self._keeps_state(field, obj):
                _set_owner(obj, self._token)

    def check_owner(self) -> None:
        """Refuse a step when another environment has reset one of this one's instances.

        Two environments sharing one instance (the same strategy object passed to each,
        e.g. to every sub-environment of ``gymnasium.make_vec(..., vectorization_mode=
        "sync")``) reset each other's game: the guardians and tubes of one scenario would
        steer the pursuers of another, and the encirclement would break for no fault of
        the method. So the step of an environment whose instance another one reset since
        is refused, before anything moves.

        Raises
        ------
        ValidationError
            A strategy or evader instance of this environment was reset by another one
            after this environment's reset.
        """
        for field, obj in self._stateful():
            owner = _owner_of(obj)
            if owner is None or owner == self._token:
                continue
            name = getattr(obj, "name", None)
            hint = (
                f"the registered name ({field}={name!r}) with {field}_options"
                if isinstance(name, str) and name
                else "a registered name"
            )
            raise ValidationError(
                f"{field}: this {type(obj).__name__} instance was reset by another "
                "environment after this one's reset, so it now plays that game (an instance "
                "keeps one episode's state); give every environment its own instance, or "
                f"{hint}"
            )

    def check_options(self, options: Mapping[str, Any] | None) -> Scenario | None:
        """Validate a reset's ``options``; returns the scenario of ``options["scenario"]``.

        Touches no state (and draws nothing): the environments call it, with the seed's
        check, before anything of a reset happens, so that a reset refused for its
        arguments leaves the environment exactly as it was (its episode still running).

        Parameters
        ----------
        options : mapping or None
            The reset's options; only ``"scenario"`` is read.

        Returns
        -------
        Scenario or None
            The scenario to play instead of the base one, or None.

        Raises
        ------
        ValidationError
            ``options`` is not a mapping, or ``options["scenario"]`` is not a scenario this
            environment can play (its dynamics or number of pursuers differ, the evader
            starts captured, or ``length_scale`` is too small for it).
        """
        if options is None:
            return None
        if not isinstance(options, Mapping):
            raise ValidationError(f"options must be a dict or None, got {options!r}")
        override = options.get("scenario")
        if override is None:
            return None
        sc = resolve_scenario(override)
        self._check_dynamics(sc, "options['scenario']")
        if sc.n_pursuers != self.n_pursuers:
            raise ValidationError(
                f"options['scenario'] must have {self.n_pursuers} pursuers (the "
                f"observation space is fixed), got {sc.n_pursuers}"
            )
        self._check_start(sc)
        return sc

    def reset(self, rng: np.random.Generator, options: Mapping[str, Any] | None) -> None:
        """Start an episode; ``options["scenario"]`` replaces the scenario for this one.

        ``options`` is checked first (:meth:`check_options`): a refused one changes
        nothing. A reset that fails later (the strategy rejects the scenario, no usable
        family draw) leaves no episode in progress: ``step`` then raises until a reset
        succeeds.
        """
        self.restart(rng, self.check_options(options))

    def restart(self, rng: np.random.Generator, override: Scenario | None) -> None:
        """:meth:`reset` with options already checked: ``override`` from :meth:`check_options`."""
        self.done = True
        if override is not None:
            self._start(override, rng, checked=True)
            return
        if self._sample is None:
            self._start(self.base, rng)
            return
        last: Exception | None = None
        for _ in range(MAX_DRAWS):
            sc = self._sample(
                self.family,
                rng,
                n_pursuers=self.n_pursuers,
                speed_ratio=self.base.pursuer_speed / self.base.evader_speed,
                norm=self.base.norm,
                base=self.base,
            )
            try:
                self._start(sc, rng)
                return
            except EncircleError as exc:
                if not isinstance(exc, (*_REJECTIONS, StartsCapturedError)):
                    raise
                last = exc
        raise ValidationError(
            f"family {self.family!r}: no usable scenario in {MAX_DRAWS} draws for strategy "
            f"{self._strategy_name()!r}; last rejection: {last}"
        )

    def _strategy_name(self) -> str:
        spec = self.strategy_spec
        return spec if isinstance(spec, str) else getattr(spec, "name", "none")

    def _check_dynamics(self, sc: Scenario, field: str) -> None:
        if bool(sc.double_integrator) != self.double_integrator:
            raise ValidationError(
                f"{field} must have the dynamics of the environment's scenario "
                f"({self.base.dynamics!r}: the action and observation spaces are fixed), got "
                f"{sc.dynamics!r}"
            )

    @staticmethod
    def _initial_velocities(sc: Scenario) -> NDArray[np.float64] | None:
        if not sc.double_integrator:
            return None
        return np.array(sc.pursuer_velocities, dtype=float)

    def _check_length_scale(self, sc: Scenario) -> None:
        """ValidationError unless every observation of an episode of ``sc`` is finite in float32.

        In an episode ``|p^i - e|_inf <= |p_0^i - e_0|_inf + t (u_p + u_e)`` and the
        velocities of double integrators are within ``u_p``; divided by ``length_scale``,
        the bound at the step limit must not exceed the largest float32 (beyond it the
        observation would be ``inf``, outside the observation space).
        """
        limit = sc.max_steps if self.max_steps is None else self.max_steps
        d0 = float(np.max(np.abs(np.asarray(sc.pursuers) - np.asarray(sc.evader))))
        reach = max(d0 + limit * (sc.pursuer_speed + sc.evader_speed), sc.pursuer_speed)
        with np.errstate(over="ignore"):
            bound = reach / self.length_scale
        if not bound <= _F32_MAX:
            need = reach / _F32_MAX
            raise ValidationError(
                f"length_scale must be >= {need:.3g} for scenario {sc.name!r} (|p - e| can "
                f"reach {reach:.3g} within {limit} steps, and the observations "
                f"(p - e) / length_scale must stay finite in float32), got "
                f"{self.length_scale!r}"
            )
        # the other end: one move of the slowest agent, divided by length_scale, must stay a
        # normal float32 (below, observations lose their digits, and far below become 0)
        move = min(v for v in (float(sc.evader_speed), float(sc.pursuer_speed)) if v > 0.0)
        if not move / self.length_scale >= _F32_TINY:
            most = move / _F32_TINY
            raise ValidationError(
                f"length_scale must be <= {most:.3g} for scenario {sc.name!r} (a move of "
                f"{move:.3g} divided by length_scale must stay a normal float32, at least "
                f"{_F32_TINY:.3g}, or the observations lose their digits), got "
                f"{self.length_scale!r}"
            )

    def _check_playable(self, sc: Scenario) -> None:
        """The checks of a scenario to start that need no generator and no strategy."""
        self._check_dynamics(sc, f"scenario {sc.name!r}")
        if sc.n_pursuers != self.n_pursuers:
            raise ValidationError(
                f"scenario {sc.name!r} has {sc.n_pursuers} pursuers, the environment "
                f"{self.n_pursuers}"
            )
        self._check_start(sc)

    def _check_start(self, sc: Scenario) -> None:
        """The start's checks once its dynamics and team size fit: not captured, in scale."""
        nearest = nearest_distance(sc.pursuers, sc.evader)
        if nearest <= sc.capture_radius:
            raise StartsCapturedError(
                f"scenario {sc.name!r}: the evader starts captured (nearest pursuer at "
                f"{nearest:.6g} <= capture_radius {sc.capture_radius:g})"
            )
        self._check_length_scale(sc)

    def _start(self, sc: Scenario, rng: np.random.Generator, *, checked: bool = False) -> None:
        """Start ``sc`` (``checked``: :meth:`check_options` has checked it already)."""
        if not checked:
            self._check_playable(sc)
        noise = Noise(sc)
        # a third seed, the noise stream's, only for a noisy scenario (as simulate spawns one)
        seeds = rng.integers(0, 2**63, size=3 if noise.active else 2)
        if noise.active:
            noise.rng = np.random.default_rng(int(seeds[2]))
        velocities = self._initial_velocities(sc)
        obs = Game.observe(0, sc.evader, sc.pursuers, velocities)
        # the strategy's reset sees the sensed start (simulate's first noise draw)
        seen = Game.observe(0, *noise.observe(obs.evader, obs.pursuers)) if noise.active else obs
        strategy: PursuitStrategy | None = None
        # from here the instances hold this environment's game (even if their reset fails
        # half-way, they no longer hold another environment's): claimed before they reset
        self.claim()
        if self.strategy_spec is not None:
            strategy = make_strategy(self.strategy_spec, sc, **self.strategy_options)
            self.claim(("strategy", strategy))
            strategy.reset(seen, sc.limits, np.random.default_rng(int(seeds[0])))
        policy: Any = None
        if self.evader_spec is not None:
            policy = make_evader(self.evader_spec, **self.evader_options)
            self.claim(("evader", policy))
            reset = getattr(policy, "reset", None)
            if callable(reset):
                reset(obs, sc.limits, np.random.default_rng(int(seeds[1])))
        self.scenario = sc
        self.game = Game(sc)
        self.strategy = strategy
        self.evader_policy = policy
        self.limit = sc.max_steps if self.max_steps is None else self.max_steps
        self.pursuers = np.array(sc.pursuers, dtype=float)
        self.evader = np.array(sc.evader, dtype=float)
        self.velocities = velocities
        self.noise = noise
        self.t = 0
        self._sense()
        self.encircled = self._encircled()
        self.escaped = False
        self.done = False
        self.started = True
        self.last = None

    # -- observations ---------------------------------------------------------------------
    def _sense(self) -> None:
        """Draw the pursuers' sensing of the current step (:attr:`sensed`)."""
        self.sensed = (
            self.noise.observe(self.evader, self.pursuers) if self.noise.position > 0 else None
        )

    def sensed_observation(self) -> Observation:
        """The state at the current step as the pursuers sense it (with position noise)."""
        if self.sensed is None:
            return self.observation()
        return Game.observe(self.t, *self.sensed)

    def observation(self) -> Observation:
        """The state at the current step, as the built-in policies see it (read-only copies).

        With double-integrator pursuers it carries their velocities.
        """
        return Game.observe(self.t, self.evader, self.pursuers, self.velocities)

    @property
    def obs_size(self) -> int:
        """Length of :meth:`relative`: ``2N``, or ``4N`` with double-integrator pursuers."""
        return (4 if self.double_integrator else 2) * self.n_pursuers

    def relative(self, first: int = 0, *, sensed: bool = False) -> NDArray[np.float32]:
        """The observation vector, shape ``(2N,)`` (``(4N,)`` for double integrators), float32.

        ``sensed``: the positions as the pursuers sense them (:attr:`sensed`, with position
        noise), for a pursuer agent's observation; the evader's is exact.

        ``(x_j, y_j) = (p^j - e) / length_scale`` for ``j = first, first+1, ..., N-1, 0, ...,
        first-1``, flattened as ``[x_j0, y_j0, x_j1, y_j1, ...]``. With double-integrator
        pursuers the velocities follow in the same order and scale,
        ``(vx_j, vy_j) = v^j / length_scale``: the first ``2N`` entries are the
        single-integrator observation, the last ``2N`` the velocities.
        """
        evader, pursuers = self.evader, self.pursuers
        if sensed and self.sensed is not None:
            evader, pursuers = self.sensed
        rel = (pursuers - evader) / self.length_scale
        if self.velocities is not None:
            rel = np.concatenate([rel, self.velocities / self.length_scale])
            if first:
                n = self.n_pursuers
                rel = np.concatenate(
                    [np.roll(rel[:n], -first, axis=0), np.roll(rel[n:], -first, axis=0)]
                )
        elif first:
            rel = np.roll(rel, -first, axis=0)
        out: NDArray[np.float32] = rel.astype(np.float32).reshape(-1)
        return out

    def margin(self) -> float:
        """Current signed hull margin of the evader."""
        return float(hull_margin(self.pursuers, self.evader))

    def _encircled(self) -> bool:
        return Game.encirclement(self.pursuers, self.evader)[1]

    def info(self) -> dict[str, Any]:
        """Info dictionary of the current state (fresh objects)."""
        if self.last is not None:
            return self.last.info()
        return {
            "t": self.t,
            "captured": False,
            "encircled": self.encircled,
            "escaped": self.escaped,
            "hull_margin": self.margin(),
            "nearest_distance": nearest_distance(self.pursuers, self.evader),
        }

    def status(self) -> str:
        """One line for a rendered frame: scenario, step and state."""
        state = ""
        if self.last is not None and self.last.captured:
            state = "captured"
        elif not self.encircled:
            state = "not encircled"
        return f"{self.scenario.name}  t = {self.t}  {state}".rstrip()

    def check_running(self) -> None:
        """Raise :class:`~encircle.errors.UsageError` unless an episode is in progress."""
        if not self.started:
            raise UsageError("step() called before reset()")
        if self.done:
            raise UsageError("step() called after the episode ended; call reset() first")

    # -- one step ---------------------------------------------------------------------------
    def step(
        self, pursuer_actions: ArrayLike | None, evader_action: ArrayLike | None
    ) -> Transition:
        """Advance one step.

        Parameters
        ----------
        pursuer_actions : ndarray, shape (N, 2), optional
            Box actions of the pursuers; rows of scripted pursuers are ignored (their
            inputs come from the strategy). ``None`` when every pursuer is scripted. With
            double-integrator pursuers they are accelerations: mapped into ``A`` and
            saturated by :func:`saturate_accels`.
        evader_action : array_like, shape (2,), optional
            The evader's box action; ``None`` when the evader is scripted.
        """
        self.check_running()
        self.check_owner()
        game = self.game
        limits = game.limits
        # every action is checked before anything of the game (the built-in policies
        # included) moves: a refused step leaves the state as it was
        ue_agent: NDArray[np.float64] | None = None
        if self.evader_policy is None:
            if evader_action is None:
                raise ValidationError("the evader's action is missing")
            ue_agent = action_to_input(check_action(evader_action, "evader action"), limits.evader)
        obs = self.observation()
        seen = self.sensed_observation()
        n = self.n_pursuers
        up = np.zeros((n, 2))
        if pursuer_actions is not None:
            # double integrators: the agent's action is an acceleration, mapped into A
            pset = game.A if self.velocities is not None and game.A is not None else limits.pursuer
            up = action_to_input(pursuer_actions, pset)
            if up.shape != (n, 2):
                raise ValidationError(f"pursuer actions must have shape ({n}, 2), got {up.shape}")
            if self.velocities is not None:
                up = saturate_accels(up, self.velocities, limits.pursuer)
        if self.scripted:
            if self.strategy is None:  # cannot happen after reset; keeps mypy and readers sure
                raise UsageError("scripted pursuers without a strategy")
            idx = list(self.scripted)
            if self.velocities is not None:
                # only the scripted rows are the strategy's commands: the legality of an
                # acceleration depends on the velocity, which an agent drives for the others
                a = np.asarray(self.strategy.act(seen), dtype=float)
                if a.shape != (n, 2):
                    raise ValidationError(
                        f"strategy {self.strategy.name!r} returned accelerations of shape "
                        f"{a.shape}, need ({n}, 2)"
                    )
                up[idx] = game.pursuer_accels(a[idx], self.velocities[idx], self.strategy.name)
            else:
                u = game.pursuer_inputs(self.strategy.act(seen), self.strategy.name)
                up[idx] = u[idx]
        if ue_agent is None:
            ue = game.evader_input(self.evader_policy(obs), _policy_name(self.evader_policy))
        else:
            ue = ue_agent
        if self.velocities is not None:
            if pursuer_actions is not None:
                # the agents' (saturated) rows through the game's check too
                up = game.pursuer_accels(up, self.velocities, "agent")
            state = np.concatenate([self.pursuers, self.velocities], axis=1)
            new, self.evader = game.move_di(state, self.evader, up, ue)
            self.pursuers = np.ascontiguousarray(new[:, 0:2])
            self.velocities = np.ascontiguousarray(new[:, 2:4])
        else:
            # every pursuer's applied input carries the input noise (simulate's order: the
            # commands are checked, then perturbed)
            up = self.noise.apply(up)
            self.pursuers, self.evader = game.move(self.pursuers, self.evader, up, ue)
        self.t += 1
        near = game.nearest(self.pursuers, self.evader)
        captured = game.captured(self.pursuers, self.evader)
        margin, encircled = game.encirclement(self.pursuers, self.evader)
        # the rule of encircle.game: leaving the hull on the capture step is an escape too
        escaped_now = self.encircled and not encircled and not self.escaped
        self.escaped = self.escaped or escaped_now
        self.encircled = encircled
        terminated = bool(captured or (escaped_now and self.terminate_on_escape))
        truncated = (not terminated) and self.t >= self.limit
        self.done = terminated or truncated
        # the next step's sensing (simulate draws it at that step's start), and the sensing
        # of the last observation when the episode ends (a draw simulate has no use for,
        # after every draw of the game: the noise stream is reseeded at each reset)
        self._sense()
        tr = Transition(
            t=self.t,
            captured=bool(captured),
            encircled=encircled,
            escaped_now=escaped_now,
            escaped=self.escaped,
            hull_margin=margin,
            nearest_distance=near,
            evader_reward=self.rewards.evader_reward(captured=captured, escaped_now=escaped_now),
            terminated=terminated,
            truncated=truncated,
        )
        self.last = tr
        return tr


def _policy_name(policy: Any) -> str:
    name = getattr(policy, "name", None)
    if isinstance(name, str):
        return name
    return str(getattr(policy, "__name__", type(policy).__name__))


def _index(i: Any, n: int) -> int:
    if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < n:
        raise ValidationError(f"scripted pursuer index must be an integer in [0, {n}), got {i!r}")
    return int(i)


def _readonly(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a.setflags(write=False)
    return a


class GameViews:
    """Read-only views of a :class:`GameDriver`, shared by the Gymnasium and PettingZoo envs.

    The class using it stores its driver as ``self._driver``.
    """

    _driver: GameDriver

    @property
    def scenario(self) -> Scenario:
        """The scenario of the current episode."""
        return self._driver.scenario

    @property
    def t(self) -> int:
        """Steps played in the current episode."""
        return self._driver.t

    @property
    def pursuers(self) -> NDArray[np.float64]:
        """Current pursuer positions ``(N, 2)`` (a copy)."""
        return np.array(self._driver.pursuers)

    @property
    def evader(self) -> NDArray[np.float64]:
        """Current evader position ``(2,)`` (a copy)."""
        return np.array(self._driver.evader)

    @property
    def pursuer_velocities(self) -> NDArray[np.float64] | None:
        """Current pursuer velocities ``(N, 2)`` (a copy) for double integrators, else None."""
        v = self._driver.velocities
        return None if v is None else np.array(v)

    @property
    def length_scale(self) -> float:
        """Positions in observations are divided by this length."""
        return self._driver.length_scale

    @property
    def strategy(self) -> PursuitStrategy | None:
        """The built-in pursuit strategy of the current episode (None if there is none)."""
        return self._driver.strategy
