"""Experiment plans: the product of axes, times a number of seeds.

A :class:`Plan` is a frozen dataclass that loads from TOML with the same field names
(unknown keys are errors). Its episodes are the Cartesian product of the :class:`Axes`
(scenario family, ``N``, speed ratio ``u_p / u_e``, norm, pursuit strategy, evader) times
``seeds`` replicates, each an :class:`EpisodeSpec` with a stable id and seeds derived from
the plan alone, so an episode's result does not depend on what runs it, in which order or
in which process.

TOML layout::

    name = "smoke"
    description = "a few episodes of every family"
    seeds = 3                  # replicates per (family, N, ratio, norm, strategy, evader)
    seed = 0                   # root of every derived seed

    [axes]                     # each a list (a single value is a one-element list)
    family = ["uniform", "ring", "clustered", "near-degenerate"]
    n_pursuers = [5]
    speed_ratio = [1.1]        # u_p / u_e; 1 is the paper's Remark case
    norm = ["inf"]
    strategy = ["egp-tmpc", "direct-charge"]
    evader = ["widest-gap", "random"]

    [scenario]                 # optional: what the families do not draw (default: the paper's)
    evader_speed = 1.0
    capture_radius = 5.0
    max_steps = 1000
    dynamics = "single-integrator"   # or "double-integrator", with accel_limit
    accel_limit = 0.3                # only with dynamics = "double-integrator"
    [scenario.tube]
    horizon = 10

    [strategy_options.egp-tmpc]    # optional keyword options of a strategy of the axes
    sectors = 4
    [evader_options.straight]      # optional keyword options of an evader of the axes
    heading = -1.5707963267948966

Ids and seeds
-------------
An episode's id is ``family/n<N>/r<ratio>/<norm>/<strategy>/<evader>/<replicate>`` (the
ratio as Python's shortest round-trip ``repr``), e.g. ``uniform/n5/r1.1/inf/egp-tmpc/
widest-gap/17``. Its seeds are 63-bit integers taken from the SHA-256 of the plan's
``seed`` and axis values (:func:`derive_seed`), never from Python's ``hash``:

* the **scenario seed** depends on ``(seed, family, N, replicate)`` only, so every
  strategy, evader, speed ratio and norm is played from the same initial states (common
  random numbers: comparisons are paired);
* the **episode seed** given to :func:`~encircle.simulate.simulate` depends on
  ``(seed, family, N, ratio, norm, evader, replicate)``, not on the strategy, so a random
  evader makes the same draws against every strategy.

Double-integrator plans
-----------------------
``dynamics = "double-integrator"`` and ``accel_limit`` in ``[scenario]`` give every
family double-integrator pursuers (at rest in the position families); the ``"moving"``
family (:data:`~encircle.experiments.families.MOVING_FAMILIES`) needs them and draws
initial velocities uniform in the ball of radius ``velocity_scale * u_p`` (top-level
``velocity_scale``, default
:data:`~encircle.experiments.families.MOVING_VELOCITY_SCALE`). Every speed ratio must
then exceed 1 (the scenario's requirement for double-integrator pursuers). Both fields
enter the fingerprint only when set, so the single-integrator plans keep theirs.

Changing the plan's name, its number of seeds or its axes changes no existing episode;
changing ``seed``, ``[scenario]`` or the options changes them all (the plan's
:attr:`Plan.fingerprint`), which the results store checks before resuming.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import pickle
import re
import threading
import weakref
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

from encircle import _toml as toml_io
from encircle._lru import MISSING, LRUMemo
from encircle.errors import EncircleError, PlanError, ScenarioError
from encircle.experiments.families import (
    FAMILIES,
    MOVING_FAMILIES,
    MOVING_VELOCITY_SCALE,
    TEAM_FAMILIES,
    sample_scenario,
)
from encircle.registry import NAME_PATTERN
from encircle.scenario import Scenario
from encircle.sets import NORMS

__all__ = [
    "PLAN_SCHEMA",
    "SAMPLER_VERSION",
    "MAX_PURSUERS",
    "MAX_SEEDS",
    "MAX_EPISODES",
    "PlanError",
    "Axes",
    "EpisodeSpec",
    "Plan",
    "derive_seed",
    "episode_id",
    "builtin_plans",
    "load_plan",
]

#: Version of the plan format and of the id/seed derivation; part of the fingerprint.
PLAN_SCHEMA = "encircle.plan/1"

#: Version of the scenario samplers of :mod:`encircle.experiments.families`; bumped when a
#: family draws differently, so that a results store refuses to mix the two.
SAMPLER_VERSION = 1

#: Largest team size of a plan's ``axes.n_pursuers``. Measured on a 2-core Xeon @ 2.0 GHz
#: (ring starts, one step, reset included): every strategy (egp-tmpc in both norms,
#: egp-tmpc-paper, voronoi, direct-charge) takes at most 0.06 s at N = 1000 (0.25 s at
#: 3000), and every evader but ``lookahead`` at most 0.94 s (``dominance``; 44 s at
#: N = 3000), so :meth:`Plan.check_episodes` stays within a few seconds per configuration.
#: (``lookahead`` grows much faster: 0.45 s at N = 30, 11 s at N = 100.)
MAX_PURSUERS = 1000

#: Largest ``seeds`` of a plan. A million replicates of a cell give a Wilson 95% interval
#: of a rate at most +-0.1 points wide (the built-in ``paper-claim`` has 400); a larger
#: count is a typo, and is refused before any store is created.
MAX_SEEDS = 10**6

#: Largest number of episodes of a plan (:attr:`Plan.size`, ``seeds`` times the axes'
#: combinations). A sweep builds the spec of every episode of its plan before it runs the
#: first (about 350 bytes each, measured: some 3.5 GB at this size), and at a few hundred
#: episodes a second (the batched engine on a few cores) ten million episodes take hours
#: to days; the largest built-in plan, ``paper-claim``, has 52,800. Checked when the plan
#: is built, so such a plan fails in one line and leaves no store.
MAX_EPISODES = 10**7

_TOP_FIELDS = (
    "name",
    "description",
    "seeds",
    "seed",
    "axes",
    "scenario",
    "strategy_options",
    "evader_options",
    "velocity_scale",
)
_SCENARIO_FIELDS = (
    "evader_speed",
    "capture_radius",
    "max_steps",
    "tube",
    "dynamics",
    "accel_limit",
    # robustness (written, and so fingerprinted, only when set: a plan without them keeps
    # its fingerprint and its stores)
    "position_noise",
    "input_noise",
    "noise",
    "encirclement_margin",
)
_NAME_RE = re.compile(NAME_PATTERN)  # the registered names' rule (fullmatch)


def derive_seed(*parts: object) -> int:
    """A 63-bit seed from the SHA-256 of the parts' text, joined by a unit separator.

    Parameters
    ----------
    *parts : object
        Values whose ``str`` identifies what is seeded (floats as ``repr``).

    Returns
    -------
    int
        In ``[0, 2**63)``: fits a signed 64-bit SQLite integer and seeds
        :class:`numpy.random.SeedSequence`. Stable across processes, machines and Python
        versions.
    """
    text = "\x1f".join(repr(p) if isinstance(p, float) else str(p) for p in parts)
    digest = hashlib.sha256(text.encode("utf-8")).digest()
    return int.from_bytes(digest[:8], "big") >> 1


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _as_tuple(value: Any, field_name: str) -> tuple[Any, ...]:
    if isinstance(value, (list, tuple)):
        items = tuple(value)
    elif isinstance(value, (str, int, float)) and not isinstance(value, bool):
        items = (value,)
    else:
        raise PlanError(f"{field_name} must be a list of values, got {_short(value)}")
    if not items:
        raise PlanError(f"{field_name} must not be empty")
    for v in items:
        if isinstance(v, bool) or not isinstance(v, (str, int, float)):
            raise PlanError(f"{field_name}: each value must be a string or a number, got {v!r}")
    if len(set(items)) != len(items):
        dupes = sorted({str(v) for v in items if items.count(v) > 1})
        raise PlanError(f"{field_name} lists {dupes} more than once")
    return items


def _one_team_step(spec: EpisodeSpec, scenario: Scenario) -> None:
    """One step of a team family's episode, for :meth:`Plan.check_episodes`.

    What :func:`~encircle.experiments.executors.play_teams` plays, with ``max_steps = 1``.
    """
    from encircle.evaders import TEAM_EVADERS, make_evader, make_team_evader
    from encircle.teams import simulate_teams

    if spec.strategy_options:
        raise PlanError("strategy_options are not used by the team families")
    opts = dict(spec.evader_options)
    policy: Any
    if spec.evader in TEAM_EVADERS:
        policy = make_team_evader(spec.evader, **opts)
    else:
        policy = [make_evader(spec.evader, **opts) for _ in range(scenario.n_evaders)]
    simulate_teams(scenario, spec.strategy, policy, seed=spec.seed, max_steps=1)


def _registered(kind: str) -> list[str]:
    if kind == "strategy":
        from encircle.strategies import STRATEGIES

        return STRATEGIES.names()
    from encircle.evaders import EVADERS, TEAM_EVADERS

    return EVADERS.names() + TEAM_EVADERS.names()


@dataclass(frozen=True)
class Axes:
    """The axes of a plan; the episodes are their Cartesian product.

    Parameters
    ----------
    family : tuple of str
        Scenario families (:data:`~encircle.experiments.families.FAMILIES`, or
        :data:`~encircle.experiments.families.TEAM_FAMILIES` for several evaders,
        :data:`~encircle.experiments.families.MOVING_FAMILIES` for double-integrator
        pursuers with random initial velocities); default the single-evader ones.
    n_pursuers : tuple of int
        Team sizes ``N`` (3 to :data:`MAX_PURSUERS`, 1000); default ``(5,)``, the paper's.
    speed_ratio : tuple of float
        ``u_p / u_e`` (> 0); default ``(1.1,)``, the paper's.
    norm : tuple of str
        Input-set norms, ``"inf"`` (the paper's) or ``"2"``; default ``("inf",)``.
    strategy : tuple of str
        Registered pursuit strategies; default ``("egp-tmpc", "direct-charge")``.
    evader : tuple of str
        Registered evaders (team policies of
        :data:`~encircle.evaders.coordinated.TEAM_EVADERS` too, for the team families);
        default ``("widest-gap",)``.
    """

    family: tuple[str, ...] = FAMILIES
    n_pursuers: tuple[int, ...] = (5,)
    speed_ratio: tuple[float, ...] = (1.1,)
    norm: tuple[str, ...] = ("inf",)
    strategy: tuple[str, ...] = ("egp-tmpc", "direct-charge")
    evader: tuple[str, ...] = ("widest-gap",)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        families = _as_tuple(self.family, "axes.family")
        known_families = FAMILIES + TEAM_FAMILIES + MOVING_FAMILIES
        for f in families:
            if f not in known_families:
                raise PlanError(f"axes.family: unknown family {f!r}; known: {list(known_families)}")
        set_(self, "family", families)
        ns = _as_tuple(self.n_pursuers, "axes.n_pursuers")
        for n in ns:
            if isinstance(n, bool) or not isinstance(n, int) or n < 3:
                raise PlanError(f"axes.n_pursuers: each must be an integer >= 3, got {n!r}")
            if n > MAX_PURSUERS:
                raise PlanError(
                    f"axes.n_pursuers: each must be at most {MAX_PURSUERS} (MAX_PURSUERS), "
                    f"got {n!r}"
                )
        set_(self, "n_pursuers", ns)
        ratios = []
        for r in _as_tuple(self.speed_ratio, "axes.speed_ratio"):
            if isinstance(r, (bool, str)) or not (math.isfinite(float(r)) and float(r) > 0):
                raise PlanError(f"axes.speed_ratio: each must be a number > 0, got {r!r}")
            ratios.append(float(r))
        if len(set(ratios)) != len(ratios):
            raise PlanError(f"axes.speed_ratio lists a value more than once: {ratios}")
        set_(self, "speed_ratio", tuple(ratios))
        norms = _as_tuple(self.norm, "axes.norm")
        for nm in norms:
            if nm not in NORMS:
                raise PlanError(f"axes.norm: each must be one of {list(NORMS)}, got {nm!r}")
        set_(self, "norm", norms)
        for kind in ("strategy", "evader"):
            names = _as_tuple(getattr(self, kind), f"axes.{kind}")
            known = _registered(kind)
            for nm in names:
                if nm not in known:
                    raise PlanError(
                        f"axes.{kind}: unknown {kind} {nm!r}; registered: {', '.join(known)}"
                    )
            set_(self, kind, names)

    @property
    def size(self) -> int:
        """Number of combinations (episodes per replicate)."""
        return math.prod(len(getattr(self, f.name)) for f in fields(self))

    def to_dict(self) -> dict[str, list[Any]]:
        """Plain-Python form, as written to TOML."""
        return {f.name: list(getattr(self, f.name)) for f in fields(self)}


@dataclass(frozen=True, eq=False)
class EpisodeSpec:
    """Everything a worker needs to play one episode of a plan (picklable).

    Attributes
    ----------
    id : str
        Stable episode id (see the module docstring).
    plan : str
        Name of the plan.
    family, n_pursuers, speed_ratio, norm, strategy, evader : str, int, float, str, str, str
        The episode's axis values.
    replicate : int
        Replicate index in ``[0, seeds)``.
    scenario_seed : int
        Seeds the generator handed to
        :func:`~encircle.experiments.families.sample_scenario`.
    seed : int
        The ``seed`` of :func:`~encircle.simulate.simulate`.
    base : Scenario
        What the family does not draw (``u_e``, ``r_c``, ``max_steps``, tube settings).
    strategy_options, evader_options : tuple of (str, object) pairs
        Keyword options of the strategy and of the evader.
    velocity_scale : float
        Radius of the ``"moving"`` family's initial velocities, as a fraction of ``u_p``.
    """

    id: str
    plan: str
    family: str
    n_pursuers: int
    speed_ratio: float
    norm: str
    strategy: str
    evader: str
    replicate: int
    scenario_seed: int
    seed: int
    base: Scenario
    strategy_options: tuple[tuple[str, Any], ...] = ()
    evader_options: tuple[tuple[str, Any], ...] = ()
    velocity_scale: float = MOVING_VELOCITY_SCALE

    def start_key(self) -> tuple[Any, ...]:
        """What the spec's initial state is drawn from, as a hashable key.

        Equal keys, equal starts (the episodes of every strategy and evader of a plan
        share one). The fields' reprs (so ``-0.0`` and ``0.0`` are two starts, as they may sample
        differently) and the base scenario's pickle (:func:`_base_key`).
        """
        return (
            repr(self.family),
            repr(self.scenario_seed),
            repr(self.n_pursuers),
            repr(self.speed_ratio),
            repr(self.norm),
            repr(self.velocity_scale),
            None if self.base is None else _base_key(self.base),
        )

    def scenario(self) -> Scenario:
        """The episode's initial state: the same for every call, in every process.

        A pure function of the spec's start (family, team size, speed ratio, norm,
        scenario seed, base scenario and velocity scale), which the episodes of every
        strategy and evader of a plan share: sampled once per process and start (a
        family's rejection sampling checks its precondition with the hull margin, about
        3 ms a start; :data:`STARTS_KEPT` starts are kept, least recently used out). The
        scenario is immutable (a frozen dataclass whose arrays are built on bytes, so no
        one can make them writable again), so sharing it changes nothing.
        """
        key = self.start_key()
        hit = _STARTS.get(key)
        if hit is not MISSING:
            return hit  # type: ignore[return-value]
        import numpy as np

        sc = _unwritable(
            sample_scenario(
                self.family,
                np.random.default_rng(self.scenario_seed),
                n_pursuers=self.n_pursuers,
                speed_ratio=self.speed_ratio,
                norm=self.norm,
                base=self.base,
                velocity_scale=self.velocity_scale,
            )
        )
        _STARTS.put(key, sc)
        return sc


#: Starts a process keeps sampled (:meth:`EpisodeSpec.scenario`): a paper-claim sweep
#: has 1,600 starts a team size; a scenario is about 2 KB.
STARTS_KEPT = 4096

_STARTS: LRUMemo[tuple[Any, ...], Scenario] = LRUMemo(STARTS_KEPT)
_BASE_KEYS_LOCK = threading.Lock()


#: ``id(base) -> (weak reference, pickle)``: the key of a base scenario, computed once per
#: object (the specs of a plan, or of a chunk, share one).
_BASE_KEYS: dict[int, tuple[weakref.ref[Scenario], bytes]] = {}


def _base_key(base: Scenario) -> bytes:
    """The pickle of ``base``: every field, floats and arrays exactly.

    Equal pickles are equal scenarios; equal scenarios that pickle differently only miss.
    """
    with _BASE_KEYS_LOCK:
        known = _BASE_KEYS.get(id(base))
    if known is not None and known[0]() is base:
        return known[1]
    key = pickle.dumps(base, protocol=5)
    with _BASE_KEYS_LOCK:
        if len(_BASE_KEYS) > 64:
            for k in [k for k, (ref, _) in _BASE_KEYS.items() if ref() is None]:
                del _BASE_KEYS[k]
        _BASE_KEYS[id(base)] = (weakref.ref(base), key)
    return key


def _unwritable(sc: Scenario) -> Scenario:
    """``sc`` with its arrays on immutable bytes (the same values).

    A shared start's arrays cannot be made writable again
    (:func:`encircle.game.read_only_copy`).
    """
    from dataclasses import fields as dataclass_fields

    import numpy as np

    from encircle.game import read_only_copy

    for f in dataclass_fields(sc):
        value = getattr(sc, f.name)
        if isinstance(value, np.ndarray) and value.dtype == np.float64:
            object.__setattr__(sc, f.name, read_only_copy(value))
    return sc


#: Plurals of the axes' names in messages (not every one is the name plus "s").
_PLURALS = {"strategy": "strategies", "family": "families"}


def _freeze_options(value: Any, field_name: str, kind: str, allowed: tuple[str, ...]) -> Any:
    if not isinstance(value, Mapping):
        raise PlanError(f"{field_name} must be a table of tables, got {_short(value)}")
    out: dict[str, Any] = {}
    for name, opts in value.items():
        if name not in allowed:
            raise PlanError(
                f"{field_name}: {name!r} is not in axes.{kind} {list(allowed)}; options "
                f"apply to the {_PLURALS.get(kind, kind + 's')} the plan plays"
            )
        if not isinstance(opts, Mapping):
            raise PlanError(f"{field_name}.{name} must be a table, got {_short(opts)}")
        for key in opts:
            if not isinstance(key, str):
                raise PlanError(f"{field_name}.{name}: option names must be strings")
        out[str(name)] = MappingProxyType(copy.deepcopy(dict(opts)))
    return MappingProxyType(out)


@dataclass(frozen=True, eq=False)
class Plan:
    """An experiment plan: axes times ``seeds`` replicates.

    Parameters
    ----------
    name : str
        Identifies the plan in stores and reports (letters, digits, ``.-_``).
    seeds : int
        Replicates per combination of the axes (1 to :data:`MAX_SEEDS`, a million); with
        the axes at most :data:`MAX_EPISODES` (ten million) episodes in all.
    axes : Axes
        The axes (see :class:`Axes` for the defaults).
    seed : int
        Root of every derived seed (>= 0).
    description : str
        Free text, shown in reports.
    base : Scenario
        Supplies ``u_e``, ``r_c``, ``max_steps`` and the tube settings (default: the
        paper's scenario); the families draw the positions, the axes give ``u_p`` and norm.
    strategy_options, evader_options : mapping of str to mapping
        Keyword options per strategy / evader name; each name must be in the axes.
    velocity_scale : float
        Radius of the ``"moving"`` family's initial velocities as a fraction of ``u_p``,
        in ``[0, 1]`` (default
        :data:`~encircle.experiments.families.MOVING_VELOCITY_SCALE`).

    Raises
    ------
    PlanError
        A field is invalid, a name is not registered (the message lists what is), or an
        option is not accepted by its strategy or evader.
    """

    name: str
    seeds: int
    axes: Axes = field(default_factory=Axes)
    seed: int = 0
    description: str = ""
    base: Scenario = field(default_factory=Scenario.paper)
    strategy_options: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    evader_options: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    velocity_scale: float = MOVING_VELOCITY_SCALE

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if not isinstance(self.name, str) or not _NAME_RE.fullmatch(self.name):
            raise PlanError(
                f"name must be letters, digits and '.-_' (not starting with '.-_'), "
                f"got {self.name!r}"
            )
        for key in ("seeds", "seed"):
            v = getattr(self, key)
            lo = 1 if key == "seeds" else 0
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise PlanError(f"{key} must be an integer >= {lo}, got {_short(v)}")
        if self.seeds > MAX_SEEDS:
            raise PlanError(f"seeds must be at most {MAX_SEEDS} (MAX_SEEDS), got {self.seeds!r}")
        if not isinstance(self.axes, Axes):
            raise PlanError(f"axes must be an Axes, got {type(self.axes).__name__}")
        if self.seeds * self.axes.size > MAX_EPISODES:
            raise PlanError(
                f"seeds x axes: {self.seeds} seeds x {self.axes.size} combinations of the axes "
                f"= {self.seeds * self.axes.size} episodes, more than {MAX_EPISODES} "
                "(MAX_EPISODES); use fewer seeds or axis values, or split the plan"
            )
        if not isinstance(self.description, str):
            raise PlanError(f"description must be a string, got {_short(self.description)}")
        if not isinstance(self.base, Scenario):
            raise PlanError(f"base must be a Scenario, got {type(self.base).__name__}")
        if self.base.evader_speed <= 0:
            raise PlanError(
                f"scenario.evader_speed must be > 0 (speed ratios are relative to it), "
                f"got {self.base.evader_speed!r}"
            )
        self._check_dynamics()
        set_(
            self,
            "strategy_options",
            _freeze_options(
                self.strategy_options, "strategy_options", "strategy", self.axes.strategy
            ),
        )
        set_(
            self,
            "evader_options",
            _freeze_options(self.evader_options, "evader_options", "evader", self.axes.evader),
        )
        self._check_options()

    def _check_dynamics(self) -> None:
        """The double-integrator fields: ``velocity_scale``, moving families, speed ratios."""
        v = self.velocity_scale
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0.0 <= float(v) <= 1.0):
            raise PlanError(
                f"velocity_scale must be a number in [0, 1] (a fraction of u_p), got {_short(v)}"
            )
        object.__setattr__(self, "velocity_scale", float(v))
        moving = [f for f in self.axes.family if f in MOVING_FAMILIES]
        if moving and not self.base.double_integrator:
            raise PlanError(
                f"axes.family {moving} needs scenario.dynamics = 'double-integrator' and "
                "scenario.accel_limit (e.g. 0.3)"
            )
        if self.base.double_integrator:
            slow = [r for r in self.axes.speed_ratio if not r > 1.0]
            if slow:
                raise PlanError(
                    f"axes.speed_ratio {slow}: double-integrator pursuers need u_p > u_e, so "
                    "every speed ratio must be > 1 (e.g. 1.2)"
                )

    def _check_options(self) -> None:
        """Build every strategy and evader once, so a bad option fails now, not mid-sweep."""
        from encircle.evaders import make_evader
        from encircle.strategies import make_strategy

        for name in self.axes.strategy:
            opts = dict(self.strategy_options.get(name, {}))
            try:
                make_strategy(name, self.base, **opts)
            except (TypeError, EncircleError) as exc:
                raise PlanError(f"strategy_options.{name}: {exc}") from None
        from encircle.evaders import TEAM_EVADERS, make_team_evader

        for name in self.axes.evader:
            opts = dict(self.evader_options.get(name, {}))
            try:
                if name in TEAM_EVADERS:
                    make_team_evader(name, **opts)
                else:
                    make_evader(name, **opts)
            except (TypeError, EncircleError) as exc:
                raise PlanError(f"evader_options.{name}: {exc}") from None

    def check_episodes(self) -> None:
        """Play one step of every configuration of the plan, before any store exists.

        A plan that cannot play then fails now, not as the sweep's first chunk.

        Construction (:meth:`_check_options`) only builds each strategy and evader for the
        base scenario; some options fail only with a given team (e.g. ``sectors = 9`` for
        egp-tmpc with ``N = 5``) or norm. This plays ``max_steps = 1`` of
        :func:`encircle.simulate` for every (strategy, N, norm) with the first evader, and
        every (evader, N, norm) with the first strategy, from the scenario of replicate 0
        at the first speed ratio, in the ``"ring"`` family when the plan has it (its draws
        almost always admit an EGP), else in the first family. An outcome that a sweep
        records (no EGP, an infeasible tube, a solver error) passes. The result is cached:
        a second call plays nothing.

        Raises
        ------
        PlanError
            In one line, naming the plan field (``strategy_options.<name>`` or
            ``axes.strategy``, ``evader_options.<name>`` or ``axes.evader``) and the N and
            norm it could not play with, then the reason.
        """
        if self.__dict__.get("_episodes_checked"):
            return
        import encircle
        from encircle.errors import InfeasibleError, NoEGPError, NotEncircledError, SolverError
        from encircle.evaders import make_evader
        from encircle.strategies import make_strategy

        outcomes = (NotEncircledError, NoEGPError, InfeasibleError, SolverError)
        ax = self.axes
        family = "ring" if "ring" in ax.family else ax.family[0]
        first_s, first_e = ax.strategy[0], ax.evader[0]
        wanted = [(s, first_e) for s in ax.strategy]
        wanted += [(first_s, e) for e in ax.evader if e != first_e]
        chosen: dict[tuple[str, int, str, str], EpisodeSpec] = {}
        for spec in self.episodes():
            if spec.replicate > 0:
                break
            key = (spec.strategy, spec.n_pursuers, spec.norm, spec.evader)
            if (
                spec.family == family
                and spec.speed_ratio == ax.speed_ratio[0]
                and (spec.strategy, spec.evader) in wanted
            ):
                chosen.setdefault(key, spec)
        for (strategy, n, norm, evader), spec in chosen.items():
            # the strategy's check plays the first evader; an evader's, the first strategy
            kind, name = ("strategy", strategy) if evader == first_e else ("evader", evader)
            options = self.strategy_options if kind == "strategy" else self.evader_options
            where = f"{kind}_options.{name}" if name in options else f"axes.{kind} {name!r}"
            context = (
                f"{where} cannot play with axes.n_pursuers = {n}, axes.norm = {norm!r} (one "
                f"step of replicate 0 of family {family!r})"
            )
            try:
                scenario = spec.scenario()
                if spec.family in TEAM_FAMILIES:
                    _one_team_step(spec, scenario)
                    continue
                pursuit = make_strategy(strategy, scenario, **dict(spec.strategy_options))
                policy = make_evader(evader, **dict(spec.evader_options))
                encircle.simulate(scenario, pursuit, policy, seed=spec.seed, max_steps=1)
            except outcomes:
                continue
            except Exception as exc:
                reason = " ".join(str(exc).split()) or type(exc).__name__
                raise PlanError(f"{context}: {type(exc).__name__}: {reason}") from exc
        self.__dict__["_episodes_checked"] = True

    # -- episodes ------------------------------------------------------------------------
    @property
    def size(self) -> int:
        """Number of episodes: ``seeds`` times the number of axis combinations."""
        return self.seeds * self.axes.size

    def episodes(self) -> Iterator[EpisodeSpec]:
        """All episodes, replicate by replicate (a partial sweep is balanced over cells).

        Within a replicate the order is family, N, speed ratio, norm, strategy, evader.
        """
        ax = self.axes
        sopts = {k: tuple(sorted(v.items())) for k, v in self.strategy_options.items()}
        eopts = {k: tuple(sorted(v.items())) for k, v in self.evader_options.items()}
        for rep in range(self.seeds):
            for family in ax.family:
                for n in ax.n_pursuers:
                    scenario_seed = derive_seed("scenario", self.seed, family, n, rep)
                    for ratio in ax.speed_ratio:
                        for norm in ax.norm:
                            for strategy in ax.strategy:
                                for evader in ax.evader:
                                    yield EpisodeSpec(
                                        id=episode_id(
                                            family, n, ratio, norm, strategy, evader, rep
                                        ),
                                        plan=self.name,
                                        family=family,
                                        n_pursuers=n,
                                        speed_ratio=ratio,
                                        norm=norm,
                                        strategy=strategy,
                                        evader=evader,
                                        replicate=rep,
                                        scenario_seed=scenario_seed,
                                        seed=derive_seed(
                                            "episode",
                                            self.seed,
                                            family,
                                            n,
                                            ratio,
                                            norm,
                                            evader,
                                            rep,
                                        ),
                                        base=self.base,
                                        strategy_options=sopts.get(strategy, ()),
                                        evader_options=eopts.get(evader, ()),
                                        velocity_scale=self.velocity_scale,
                                    )

    def select(self, **values: Any) -> Plan:
        """The same plan restricted to some values of some axes (ids and seeds unchanged).

        Parameters
        ----------
        **values
            Axis name to a value or a list of values, each already on that axis.

        Returns
        -------
        Plan
            Same name, seed, base and fingerprint; fewer episodes.
        """
        current = self.axes.to_dict()
        changes: dict[str, tuple[Any, ...]] = {}
        for axis, wanted in values.items():
            if axis not in current:
                raise PlanError(f"cannot select on {axis!r}: axes are {list(current)}")
            items = _as_tuple(wanted, f"select {axis}")
            if axis == "speed_ratio":
                items = tuple(float(v) for v in items)
            if axis == "n_pursuers":
                items = tuple(int(v) for v in items)
            missing = [v for v in items if v not in current[axis]]
            if missing:
                raise PlanError(
                    f"select {axis}: {missing} not in the plan's axes.{axis} {current[axis]}"
                )
            changes[axis] = tuple(v for v in current[axis] if v in items)
        axes = Axes(**{**{k: tuple(v) for k, v in current.items()}, **changes})
        kept_s = {k: v for k, v in self.strategy_options.items() if k in axes.strategy}
        kept_e = {k: v for k, v in self.evader_options.items() if k in axes.evader}
        return Plan(
            name=self.name,
            seeds=self.seeds,
            axes=axes,
            seed=self.seed,
            description=self.description,
            base=self.base,
            strategy_options={k: dict(v) for k, v in kept_s.items()},
            evader_options={k: dict(v) for k, v in kept_e.items()},
            velocity_scale=self.velocity_scale,
        )

    @property
    def fingerprint(self) -> str:
        """SHA-256 of everything that fixes the result of a given episode id.

        That is the seed, the base scenario, the options and the format versions; not the
        name, the number of seeds or the axes (which only say *which* ids exist).
        """
        text = json.dumps(self._settings(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    def _settings(self) -> dict[str, Any]:
        """What :attr:`fingerprint` hashes: the seed, base scenario, options and versions."""
        data: dict[str, Any] = {
            "schema": PLAN_SCHEMA,
            "sampler": SAMPLER_VERSION,
            "seed": self.seed,
            "scenario": self._scenario_dict(),
            "strategy_options": {k: dict(v) for k, v in self.strategy_options.items()},
            "evader_options": {k: dict(v) for k, v in self.evader_options.items()},
        }
        if self.velocity_scale != MOVING_VELOCITY_SCALE:
            data["velocity_scale"] = self.velocity_scale
        return data

    def settings_difference(self, other: Plan) -> list[str]:
        """The settings of :attr:`fingerprint` that differ from ``other``'s, one text each.

        Each reads ``"FIELD: VALUE here, VALUE in other"`` with dotted field names
        (``"scenario.capture_radius: 5.0 here, 4.0 in other"``); empty when the
        fingerprints agree.
        """
        out: list[str] = []

        def walk(a: Any, b: Any, path: str) -> None:
            if isinstance(a, dict) and isinstance(b, dict):
                for key in sorted(set(a) | set(b), key=str):
                    walk(
                        a.get(key, "(unset)"),
                        b.get(key, "(unset)"),
                        f"{path}.{key}" if path else str(key),
                    )
            elif a != b:
                out.append(f"{path}: {a!r} here, {b!r} in other")

        walk(self._settings(), other._settings(), "")
        return out

    # -- (de)serialisation ---------------------------------------------------------------
    def _scenario_dict(self) -> dict[str, Any]:
        d = self.base.to_dict()
        # dynamics and accel_limit are written only for double-integrator pursuers
        return {k: d[k] for k in _SCENARIO_FIELDS if k in d}

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form with the TOML field names."""
        return {
            "name": self.name,
            "description": self.description,
            "seeds": self.seeds,
            "seed": self.seed,
            "axes": self.axes.to_dict(),
            "scenario": self._scenario_dict(),
            "strategy_options": {k: dict(v) for k, v in self.strategy_options.items()},
            "evader_options": {k: dict(v) for k, v in self.evader_options.items()},
            "velocity_scale": self.velocity_scale,
        }

    def to_toml(self) -> str:
        """The plan as TOML text that :meth:`from_toml` reads back to an equal plan."""
        d = self.to_dict()
        lines = [
            f"name = {_toml(d['name'])}",
            f"description = {_toml(d['description'])}",
            f"seeds = {d['seeds']}",
            f"seed = {d['seed']}",
            f"velocity_scale = {_toml(d['velocity_scale'])}",
            "",
            "[axes]",
        ]
        lines += [f"{k} = {_toml(v)}" for k, v in d["axes"].items()]
        scen = dict(d["scenario"])
        tube = scen.pop("tube")
        lines += ["", "[scenario]"]
        lines += [f"{k} = {_toml(v)}" for k, v in scen.items()]
        lines += ["", "[scenario.tube]"]
        lines += [f"{k} = {_toml(v)}" for k, v in tube.items()]
        for table in ("strategy_options", "evader_options"):
            for name, opts in d[table].items():
                lines += ["", f"[{table}.{_toml_key(name)}]"]
                lines += [f"{_toml_key(k)} = {_toml(v)}" for k, v in opts.items()]
        return "\n".join(lines) + "\n"

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "plan") -> Plan:
        """Build from a mapping with the TOML field names; unknown keys are errors."""
        if not isinstance(data, Mapping):
            raise PlanError(f"{source}: expected a table of plan fields, got {_short(data)}")
        unknown = sorted(set(data) - set(_TOP_FIELDS))
        if unknown:
            raise PlanError(
                f"{source}: unknown field(s) {unknown}; known fields are {list(_TOP_FIELDS)}"
            )
        missing = [k for k in ("name", "seeds") if k not in data]
        if missing:
            raise PlanError(f"{source}: missing required field(s) {missing}")
        scalars = ("name", "seeds", "seed", "description", "velocity_scale")
        kwargs: dict[str, Any] = {k: data[k] for k in scalars if k in data}
        try:
            if "axes" in data:
                axes = data["axes"]
                if not isinstance(axes, Mapping):
                    raise PlanError(f"axes must be a table, got {_short(axes)}")
                known = [f.name for f in fields(Axes)]
                bad = sorted(set(axes) - set(known))
                if bad:
                    raise PlanError(f"axes: unknown field(s) {bad}; known fields are {known}")
                kwargs["axes"] = Axes(**dict(axes))
            if "scenario" in data:
                kwargs["base"] = _base_scenario(data["scenario"])
            for table in ("strategy_options", "evader_options"):
                if table in data:
                    kwargs[table] = data[table]
            return cls(**kwargs)
        except PlanError as exc:
            raise PlanError(f"{source}: {exc}") from None

    @classmethod
    def from_toml(cls, path: str | Path) -> Plan:
        """Load a plan from a TOML file (see the module docstring for the layout)."""
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as exc:
            raise PlanError(f"cannot read plan file {str(p)!r}: {exc.strerror}") from exc
        except UnicodeDecodeError as exc:
            raise PlanError(f"{p}: not UTF-8 text: {exc}") from exc
        return cls.from_toml_text(text, source=str(p))

    @classmethod
    def from_toml_text(cls, text: str, *, source: str = "plan") -> Plan:
        """Load a plan from TOML text."""
        try:
            data = toml_io.loads(text)
        except toml_io.TOMLDecodeError as exc:
            raise PlanError(f"{source}: not valid TOML: {toml_io.error_text(text, exc)}") from exc
        return cls.from_dict(data, source=source)


def episode_id(
    family: str, n: int, ratio: float, norm: str, strategy: str, evader: str, replicate: int
) -> str:
    """The stable id of one episode (see the module docstring)."""
    return f"{family}/n{n}/r{ratio!r}/{norm}/{strategy}/{evader}/{replicate}"


def _base_scenario(data: Any) -> Scenario:
    if not isinstance(data, Mapping):
        raise PlanError(f"scenario must be a table, got {_short(data)}")
    bad = sorted(set(data) - set(_SCENARIO_FIELDS))
    if bad:
        raise PlanError(
            f"scenario: unknown field(s) {bad}; known fields are {list(_SCENARIO_FIELDS)} "
            "(positions come from the family, u_p from axes.speed_ratio, the norm from "
            "axes.norm)"
        )
    paper = Scenario.paper().to_dict()
    merged = {**paper, **dict(data)}
    if "tube" in data and isinstance(data["tube"], Mapping):
        merged["tube"] = {**paper["tube"], **dict(data["tube"])}
    try:
        return Scenario.from_dict(merged, source="scenario").with_(name="base")
    except ScenarioError as exc:
        raise PlanError(str(exc)) from None


def _toml_key(key: str) -> str:
    return key if re.match(r"^[A-Za-z0-9_-]+$", key) else _toml(key)


def _toml(value: Any) -> str:
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml(v)}" for k, v in value.items()) + "}"
    raise PlanError(f"cannot write {_short(value)} to TOML")


def builtin_plans() -> list[str]:
    """Names of the built-in plans (``src/encircle/data/plans/*.toml``), sorted."""
    root = resources.files("encircle").joinpath("data").joinpath("plans")
    if not root.is_dir():
        return []
    return sorted(p.name[: -len(".toml")] for p in root.iterdir() if p.name.endswith(".toml"))


def load_plan(name_or_path: str | Path) -> Plan:
    """A built-in plan by name (``smoke``, ``paper-claim``) or a plan TOML file by path.

    Raises
    ------
    PlanError
        Neither a built-in name nor a readable file, or an invalid plan.
    """
    text = str(name_or_path)
    names = builtin_plans()
    if text in names:
        res = (
            resources.files("encircle").joinpath("data").joinpath("plans").joinpath(f"{text}.toml")
        )
        return Plan.from_toml_text(res.read_text(encoding="utf-8"), source=f"built-in {text}")
    p = Path(text)
    if p.suffix == ".toml" or p.exists():
        return Plan.from_toml(p)
    raise PlanError(f"unknown plan {text!r}: not a built-in ({names}) and no such file")
