"""The falsifier: a search for evader input sequences that break encirclement.

Falsifier (:func:`falsify`)
---------------------------
A *rollout* replays the strategy from the scenario's initial state (through
:func:`encircle.simulate.simulate`, same seed every time, so the strategy is the same
deterministic function of the evader's inputs) against one candidate evader input
sequence, played open loop by :class:`SequenceEvader`. After the sequence ends the evader
follows a *tail*: ``"repeat"`` (keep playing the last input; the default) or any
registered evader name (e.g. ``"widest-gap"``), which then plays closed loop.

Objective. Each rollout is scored by its hull margin (:func:`~encircle.geometry.hull_margin`,
the evader's signed distance to the hull boundary) minimised over the steps up to and
including capture, the same window as :attr:`~encircle.simulate.Episode.encirclement_kept`.
A step whose ``encircled`` flag is False (margin below minus
:func:`~encircle.geometry.geom_tol`) is a **violation**; with a scenario
``encirclement_margin = delta > 0``, a step with hull margin below ``delta`` is (no
tolerance). With noise bounds, every rollout draws its noise from the scenario's noise
mode (``uniform`` or ``adversarial``), so the search runs over the noise too. Candidates are ranked
lexicographically by

1. the minimum margin, rounded down to a multiple of ``margin_resolution`` (so margins that
   differ only by rounding tie; against egp-tmpc every good candidate drives the margin to
   the tube's ``eps``, about 1e-7),
2. not captured within ``max_steps`` before captured,
3. longer survival (the capture step, or ``max_steps``) first.

Search, within a budget of rollouts (and optionally of seconds):

* **seeds** -- every registered evader (``EVADERS.names()`` when ``seed_evaders`` is None,
  so adversaries added later, e.g. a look-ahead evader, are used when present) is played
  closed loop once; its recorded inputs are a candidate sequence (replaying them open loop
  gives the same episode bit for bit).
* **exhaustive** -- every sequence of ``horizon_exhaustive`` segments of
  ``exhaustive_segment`` steps whose inputs are extreme points of ``W``: the 4 corners of
  the box, or for the disk ``n_disk`` evenly spaced points of the circle starting on the
  +x axis (a multiple of 4, so the axes are included); ``k ** H`` rollouts, in
  lexicographic order. When ``horizon_exhaustive`` is None it is the largest ``H`` with
  ``k ** H`` at most half the rollouts left after the seeds (0 skips the phase).
  ``exhaustive_complete`` says whether all of them were played.
* **stochastic** -- sequences of ``horizon`` steps made of segments of ``segment_length``
  steps, each segment at full speed (on the boundary of ``W``, corners included) along
  one heading. ``method="random"`` draws the headings uniformly (random shooting);
  ``method="cem"`` (cross-entropy) draws them from a wrapped normal per segment whose
  mean starts at the best candidate found so far and is refitted to the
  ``elite_fraction`` best of each population of ``population`` rollouts (the best
  candidate so far is always among the elites).

Double-integrator pursuers (``scenario.dynamics = "double-integrator"``) need nothing
special: every rollout plays through :func:`~encircle.simulate.simulate`, whose game step
checks their accelerations and velocities. The capture bounds of
:mod:`encircle.verify.bounds` are single-integrator lemmas and are not claimed for them
(``capture_bound.method == "none"``); the tube's own per-step checks (the error in the RPI
set, the guardian in its sector; ``rpi_violations``, ``shift_violations`` and
``state_violations`` in the episode's info) are summed over the rollouts in
:attr:`FalsifierResult.tube_violations` (must be 0).

Everything random comes from ``numpy.random.default_rng(seed)``; with a rollout budget
only, the same seed gives the same result bit for bit. ``time_limit`` stops the search
after that many seconds, which makes the number of rollouts (not their content)
machine-dependent. The best candidate is replayed once more at the end and returned as an
:class:`~encircle.simulate.Episode` (``replay_matches`` records that the replay equals the
rollout bit for bit), ready for :meth:`~encircle.simulate.Episode.save` and animation.
"""

from __future__ import annotations

import itertools
import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle._validate import as_int, as_positive
from encircle.episode import Episode
from encircle.errors import ValidationError
from encircle.evaders import EVADERS, make_evader
from encircle.evaders.base import Evader
from encircle.observation import Observation
from encircle.scenario import Limits, Scenario
from encircle.sets import InputSet
from encircle.simulate import simulate
from encircle.strategies import PursuitStrategy, make_strategy
from encircle.verify.bounds import CaptureBound, capture_bound

__all__ = [
    "METHODS",
    "DEFAULT_BUDGET",
    "DEFAULT_HORIZON",
    "StrategySpec",
    "extreme_inputs",
    "SequenceEvader",
    "FalsifierConfig",
    "FalsifierResult",
    "falsify",
]

#: Stochastic search methods of :func:`falsify`.
METHODS: tuple[str, ...] = ("cem", "random")

Method = Literal["cem", "random"]

#: Default rollout budget of :func:`falsify`.
DEFAULT_BUDGET = 200

#: Default sequence length of the stochastic phase is ``min(max_steps, DEFAULT_HORIZON)``:
#: egp-tmpc captures the paper's evader in under 100 steps; 300 leaves room for the
#: baselines, whose games last longer.
DEFAULT_HORIZON = 300

StrategySpec = str | PursuitStrategy | Callable[[], PursuitStrategy]


def extreme_inputs(W: InputSet, n_disk: int = 8) -> NDArray[np.float64]:
    """The extreme points of ``W`` the exhaustive phase enumerates.

    Parameters
    ----------
    W : InputSet
        The evader's input set.
    n_disk : int
        For the disk: this many evenly spaced points of the circle, the first on the +x
        axis (a multiple of 4, so the 4 axis directions are included).

    Returns
    -------
    ndarray, shape (k, 2)
        The 4 corners of the box, or the ``n_disk`` points of the circle; components
        within 1e-15 of zero are exactly zero (``cos(pi/2)`` is not).
    """
    pts = np.array(W.extreme_points(n_disk), dtype=float)
    pts[np.abs(pts) < 1e-15 * max(W.radius, 1.0)] = 0.0
    return pts


class SequenceEvader(Evader):
    """An open-loop evader: plays a given input sequence, then a tail policy.

    Parameters
    ----------
    inputs : array_like, shape (L, 2)
        ``inputs[t]`` is played at step ``t < L`` (projected onto ``W`` by the simulator,
        like every evader input).
    tail : str or callable
        What to do from step ``L`` on: ``"repeat"`` keeps playing ``inputs[L-1]`` (the
        zero input if ``L = 0``); any other value is an evader specification for
        :func:`~encircle.evaders.make_evader` (a registered name such as ``"widest-gap"``
        or a callable), reset with the episode's limits and generator and played closed
        loop.

    Raises
    ------
    ValidationError
        ``inputs`` is not a finite ``(L, 2)`` array, or ``tail`` is not a registered name.
    """

    name = "sequence"

    def __init__(self, inputs: ArrayLike, tail: Any = "repeat") -> None:
        super().__init__()
        try:
            arr = np.array(inputs, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValidationError(f"inputs must be an (L, 2) array, got {inputs!r}") from exc
        if arr.size == 0:
            arr = arr.reshape(0, 2)
        if arr.ndim != 2 or arr.shape[1] != 2:
            raise ValidationError(f"inputs must have shape (L, 2), got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValidationError("inputs must be finite")
        arr.setflags(write=False)
        self.inputs: NDArray[np.float64] = arr
        self.tail = tail
        self._tail_policy: Any = None if _is_repeat(tail) else make_evader(tail)
        if self._tail_policy is not None:
            self.name = f"sequence-then-{_spec_name(tail)}"

    def reset(self, observation: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Store the limits; reset the tail policy if it has a ``reset``."""
        super().reset(observation, limits, rng)
        reset = getattr(self._tail_policy, "reset", None)
        if callable(reset):
            reset(observation, limits, rng)

    def __call__(self, observation: Observation) -> NDArray[np.float64]:
        """``inputs[t]`` for ``t < L``, then the tail."""
        t = int(observation.t)
        n = self.inputs.shape[0]
        out: NDArray[np.float64]
        if t < n:
            out = self.inputs[t].copy()
        elif self._tail_policy is not None:
            out = np.asarray(self._tail_policy(observation), dtype=float)
        else:
            out = self.inputs[-1].copy() if n else np.zeros(2)
        return out

    def __repr__(self) -> str:
        return f"SequenceEvader(<{self.inputs.shape[0]} inputs>, tail={_spec_name(self.tail)!r})"


def _is_repeat(tail: Any) -> bool:
    return isinstance(tail, str) and tail == "repeat"


def _spec_name(spec: Any) -> str:
    if isinstance(spec, str):
        return spec
    name = getattr(spec, "name", None)
    return name if isinstance(name, str) else type(spec).__name__


# -- configuration -------------------------------------------------------------------------


@dataclass(frozen=True)
class FalsifierConfig:
    """Settings of :func:`falsify` (see the module docstring for what each does).

    Parameters
    ----------
    budget : int
        Maximum number of rollouts (>= 1), all phases together.
    time_limit : float or None
        Stop after this many seconds (checked between rollouts); None for no limit.
    horizon_exhaustive : int or None
        Number of segments ``H`` of the exhaustive phase (>= 0; 0 skips it); None picks
        the largest ``H`` with ``k ** H`` at most half the budget left after the seeds.
    exhaustive_segment : int
        Steps per segment in the exhaustive phase (>= 1; 1 enumerates per step).
    n_disk : int
        Extreme points sampled on the circle for the Euclidean norm (a multiple of 4).
    method : {"cem", "random"}
        Stochastic phase: cross-entropy or random shooting.
    horizon : int or None
        Length of the stochastic sequences; None means ``min(max_steps, 300)``.
    segment_length : int
        Steps per constant-heading segment in the stochastic phase.
    population : int
        Rollouts per cross-entropy generation (>= 2).
    elite_fraction : float
        Fraction of a generation refitted to, in ``(0, 1]``.
    min_std : float
        Floor of the per-segment heading standard deviation (radians, in ``(0, pi]``).
    smoothing : float
        Weight of the new fit in the update of mean and spread, in ``(0, 1]``.
    tail : str
        ``"repeat"`` or a registered evader name (see :class:`SequenceEvader`).
    seed_evaders : tuple of str or None
        Evaders played closed loop first; None means every registered evader.
    max_steps : int or None
        Step limit of each rollout; None means the scenario's.
    stop_on_violation : bool
        Stop at the first violation (to measure how fast one is found).
    margin_resolution : float
        Margins are compared after rounding down to a multiple of this (> 0).
    """

    budget: int = DEFAULT_BUDGET
    time_limit: float | None = None
    horizon_exhaustive: int | None = None
    exhaustive_segment: int = 1
    n_disk: int = 8
    method: Method = "cem"
    horizon: int | None = None
    segment_length: int = 10
    population: int = 20
    elite_fraction: float = 0.2
    min_std: float = 0.05
    smoothing: float = 0.7
    tail: str = "repeat"
    seed_evaders: tuple[str, ...] | None = None
    max_steps: int | None = None
    stop_on_violation: bool = False
    margin_resolution: float = 1e-6

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "budget", as_int(self.budget, "budget", minimum=1))
        if self.time_limit is not None:
            set_(self, "time_limit", as_positive(self.time_limit, "time_limit"))
        if self.horizon_exhaustive is not None:
            h = as_int(self.horizon_exhaustive, "horizon_exhaustive", minimum=0)
            set_(self, "horizon_exhaustive", h)
        set_(
            self,
            "exhaustive_segment",
            as_int(self.exhaustive_segment, "exhaustive_segment", minimum=1),
        )
        n_disk = as_int(self.n_disk, "n_disk", minimum=4)
        if n_disk % 4:
            raise ValidationError(
                f"n_disk must be a multiple of 4 (to include the axes), got {n_disk}"
            )
        set_(self, "n_disk", n_disk)
        if self.method not in METHODS:
            raise ValidationError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.horizon is not None:
            set_(self, "horizon", as_int(self.horizon, "horizon", minimum=1))
        set_(self, "segment_length", as_int(self.segment_length, "segment_length", minimum=1))
        set_(self, "population", as_int(self.population, "population", minimum=2))
        frac = as_positive(self.elite_fraction, "elite_fraction")
        if frac > 1:
            raise ValidationError(f"elite_fraction must be in (0, 1], got {self.elite_fraction!r}")
        set_(self, "elite_fraction", frac)
        std = as_positive(self.min_std, "min_std")
        if std > math.pi:
            raise ValidationError(f"min_std must be in (0, pi], got {self.min_std!r}")
        set_(self, "min_std", std)
        smooth = as_positive(self.smoothing, "smoothing")
        if smooth > 1:
            raise ValidationError(f"smoothing must be in (0, 1], got {self.smoothing!r}")
        set_(self, "smoothing", smooth)
        if not isinstance(self.tail, str):
            raise ValidationError(f"tail must be 'repeat' or an evader name, got {self.tail!r}")
        if not _is_repeat(self.tail):
            EVADERS.get(self.tail)
        given: Any = self.seed_evaders
        if given is not None:
            if isinstance(given, str) or not isinstance(given, (tuple, list)):
                raise ValidationError(
                    f"seed_evaders must be a tuple of evader names or None, got {given!r}"
                )
            names = tuple(given)
            for name in names:
                if not isinstance(name, str):
                    raise ValidationError(f"seed_evaders must hold names, got {name!r}")
                EVADERS.get(name)
            set_(self, "seed_evaders", names)
        if self.max_steps is not None:
            set_(self, "max_steps", as_int(self.max_steps, "max_steps", minimum=1))
        if not isinstance(self.stop_on_violation, bool):
            raise ValidationError(
                f"stop_on_violation must be a bool, got {self.stop_on_violation!r}"
            )
        set_(self, "margin_resolution", as_positive(self.margin_resolution, "margin_resolution"))

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form."""
        d = asdict(self)
        if d["seed_evaders"] is not None:
            d["seed_evaders"] = list(d["seed_evaders"])
        return d


# -- capture bound -------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class FalsifierResult:
    """What :func:`falsify` found.

    Attributes
    ----------
    scenario : Scenario
    strategy : str
        Name of the strategy attacked.
    seed : int
    config : FalsifierConfig
    violation_found : bool
        Whether any rollout lost encirclement before capture.
    worst_margin : float
        The smallest hull margin (up to capture) over all rollouts.
    first_violation : int or None
        Step at which the returned episode first lost encirclement.
    evader_inputs : ndarray, shape (T, 2)
        The evader's inputs of the returned episode (they reproduce it).
    episode : Episode
        The best candidate's episode (the worst for the pursuers).
    rollouts : int
        Rollouts played (the final replay not counted).
    seconds : float
        Wall time of the search.
    violations : int
        Rollouts with a violation.
    first_violation_rollout : int or None
        1-based index of the first rollout with a violation.
    first_violation_seconds : float or None
        Wall time until that rollout finished.
    longest_survival : int
        Largest capture step (or ``max_steps`` when uncaptured) over the rollouts.
    never_captured : int
        Rollouts not captured within ``max_steps``.
    solver_failures : int
        QP failures summed over the rollouts.
    exhaustive_points, exhaustive_horizon : int
        ``k`` and ``H`` of the exhaustive phase.
    exhaustive_complete : bool
        Whether all ``k ** H`` exhaustive sequences were played.
    phase_rollouts : dict
        Rollouts per phase (``seeds``, ``exhaustive``, ``stochastic``).
    margins, survivals : ndarray, shape (rollouts,)
        Per-rollout minimum margin and survival.
    capture_bound : CaptureBound
    bound_exceeded : int
        Rollouts that went on uncaptured past a proven bound (must be 0).
    replay_matches : bool
        Whether the final replay reproduced the best rollout bit for bit.
    tube_violations : int
        Double-integrator egp-tmpc: guardian-steps, summed over the rollouts, at which the
        strategy's own check found an error outside the RPI set or a guardian outside its
        sector or speed bound (must be 0; always 0 for other strategies).
    """

    scenario: Scenario
    strategy: str
    seed: int
    config: FalsifierConfig
    violation_found: bool
    worst_margin: float
    first_violation: int | None
    evader_inputs: NDArray[np.float64]
    episode: Episode
    rollouts: int
    seconds: float
    violations: int
    first_violation_rollout: int | None
    first_violation_seconds: float | None
    longest_survival: int
    never_captured: int
    solver_failures: int
    exhaustive_points: int
    exhaustive_horizon: int
    exhaustive_complete: bool
    phase_rollouts: dict[str, int]
    margins: NDArray[np.float64]
    survivals: NDArray[np.int64]
    capture_bound: CaptureBound
    bound_exceeded: int
    replay_matches: bool
    tube_violations: int = 0

    @property
    def step_limit(self) -> int:
        """The step limit of the rollouts: ``config.max_steps``, else the scenario's."""
        if self.config.max_steps is not None:
            return int(self.config.max_steps)
        return int(self.scenario.max_steps)

    def summary(self) -> str:
        """A few human-readable lines.

        When some rollouts were cut off at :attr:`step_limit` uncaptured, the longest
        survival is only a lower bound of the true one, and the survival / lower-bound
        ratio is printed as "at least" (saying how many rollouts were cut off).
        """
        sc = self.scenario
        lines = [
            f"falsifier: {self.strategy} on {sc.name} ({sc.norm} norm), seed {self.seed}: "
            f"{self.rollouts} rollouts in {self.seconds:.2f} s "
            f"(seeds {self.phase_rollouts.get('seeds', 0)}, exhaustive "
            f"{self.phase_rollouts.get('exhaustive', 0)} of {self.exhaustive_points}^"
            f"{self.exhaustive_horizon}"
            f"{' complete' if self.exhaustive_complete else ''}, "
            f"{self.config.method} {self.phase_rollouts.get('stochastic', 0)})",
        ]
        if self.violation_found:
            assert self.first_violation_rollout is not None
            lines.append(
                f"  VIOLATION: encirclement lost at step {self.first_violation} "
                f"(worst margin {self.worst_margin:.4g}); {self.violations} of "
                f"{self.rollouts} rollouts violate; first found at rollout "
                f"{self.first_violation_rollout} after {self.first_violation_seconds:.2f} s"
            )
        else:
            lines.append(
                f"  no violation found: worst hull margin {self.worst_margin:.4g} "
                f"(encirclement kept in all {self.rollouts} rollouts)"
            )
        lines.append(
            f"  longest survival {self.longest_survival} steps of the {self.step_limit}-step "
            "limit"
            + (
                f" ({self.never_captured} rollouts not captured in {self.step_limit} steps)"
                if self.never_captured
                else ""
            )
            + f"; solver failures {self.solver_failures}"
            + (
                f"; tube check violations {self.tube_violations}"
                if self.scenario.double_integrator
                else ""
            )
        )
        b = self.capture_bound
        if b.proven and b.steps is not None:
            lines.append(
                f"  capture bound (proven, {b.method}): {b.steps} steps; exceeded in "
                f"{self.bound_exceeded} rollouts"
            )
        elif b.proven:
            lines.append(f"  capture bound: {b.reason}")
        else:
            lines.append(
                f"  capture bound: none proven ({b.reason}); empirical worst case "
                f"{'at least ' if self.never_captured else ''}{self.longest_survival} steps"
            )
        from encircle.capture_bound import capture_time_bound

        sc = self.episode.scenario
        # the bound's theorem is for one evader, single integrators and inputs in U
        applies = sc.n_evaders == 1 and not sc.double_integrator and sc.input_noise == 0
        low = capture_time_bound(sc).steps if applies else 0
        if low > 0:
            ratio = f"{self.longest_survival / low:.2f}"
            if self.never_captured:  # cut off uncaptured: the true survival is longer
                who = (
                    "every rollout was"
                    if self.never_captured >= self.rollouts
                    else f"{self.never_captured} rollouts were"
                )
                ratio = (
                    f"at least {ratio} ({who} cut off uncaptured at the {self.step_limit}-step "
                    "limit: no capture time measured)"
                )
            else:
                ratio = f"= {ratio}"
            lines.append(
                f"  capture-time lower bound (no strategy beats it): {low} steps; longest "
                f"survival / lower bound {ratio}"
            )
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable report (the episode itself is saved separately)."""
        return {
            "schema": "encircle.falsifier/1",
            "scenario": self.scenario.to_dict(),
            "strategy": self.strategy,
            "seed": self.seed,
            "config": self.config.to_dict(),
            "violation_found": self.violation_found,
            "worst_margin": self.worst_margin,
            "first_violation": self.first_violation,
            "rollouts": self.rollouts,
            "seconds": self.seconds,
            "violations": self.violations,
            "first_violation_rollout": self.first_violation_rollout,
            "first_violation_seconds": self.first_violation_seconds,
            "longest_survival": self.longest_survival,
            "never_captured": self.never_captured,
            "solver_failures": self.solver_failures,
            "exhaustive_points": self.exhaustive_points,
            "exhaustive_horizon": self.exhaustive_horizon,
            "exhaustive_complete": self.exhaustive_complete,
            "phase_rollouts": dict(self.phase_rollouts),
            "capture_bound": self.capture_bound.to_dict(),
            "bound_exceeded": self.bound_exceeded,
            "replay_matches": self.replay_matches,
            "tube_violations": self.tube_violations,
            "episode": {
                "captured": self.episode.captured,
                "capture_step": self.episode.capture_step,
                "steps": self.episode.steps,
                "min_hull_margin": self.episode.min_hull_margin,
            },
            "evader_inputs": self.evader_inputs.tolist(),
            "margins": self.margins.tolist(),
            "survivals": self.survivals.tolist(),
        }

    def save(self, stem: str | Path, *, format: str = "npz") -> list[Path]:
        """Write the episode (``<stem>.npz`` or ``.json``) and the report (``<stem>-report.json``).

        Returns
        -------
        list of Path
            The files written.
        """
        if format not in ("npz", "json"):
            raise ValidationError(f"format must be 'npz' or 'json', got {format!r}")
        p = Path(stem)
        episode_path = self.episode.save(p.with_name(f"{p.name}.{format}"))
        report = p.with_name(f"{p.name}-report.json")
        report.write_text(json.dumps(self.to_dict(), indent=1), encoding="utf-8")
        return [episode_path, report]


# -- the search ----------------------------------------------------------------------------


@dataclass(frozen=True)
class _Record:
    margin: float
    violation: int | None
    survival: int
    captured: bool
    key: tuple[int, int, int]


@dataclass
class _Search:
    """Mutable bookkeeping of one :func:`falsify` call."""

    scenario: Scenario
    strategy: StrategySpec
    options: dict[str, Any]
    config: FalsifierConfig
    seed: int
    max_steps: int
    bound: CaptureBound
    start: float = field(default_factory=time.perf_counter)
    bar: Any = None
    rollouts: int = 0
    margins: list[float] = field(default_factory=list)
    survivals: list[int] = field(default_factory=list)
    phases: dict[str, int] = field(
        default_factory=lambda: {"seeds": 0, "exhaustive": 0, "stochastic": 0}
    )
    best: tuple[tuple[int, int, int], NDArray[np.float64], Episode] | None = None
    violations: int = 0
    first_violation_rollout: int | None = None
    first_violation_seconds: float | None = None
    never_captured: int = 0
    solver_failures: int = 0
    bound_exceeded: int = 0
    tube_violations: int = 0
    strategy_name: str = ""

    def exhausted(self) -> bool:
        cfg = self.config
        if self.rollouts == 0:  # at least one rollout, whatever the time limit
            return False
        if self.rollouts >= cfg.budget:
            return True
        if cfg.time_limit is not None and time.perf_counter() - self.start >= cfg.time_limit:
            return True
        return cfg.stop_on_violation and self.violations > 0

    def make_strategy(self) -> PursuitStrategy:
        spec = self.strategy
        if isinstance(spec, (str, PursuitStrategy)):
            return make_strategy(spec, self.scenario, **self.options)
        made = spec()
        if not isinstance(made, PursuitStrategy):
            raise ValidationError(
                f"strategy factory returned {type(made).__name__}, not a PursuitStrategy"
            )
        return made

    def record(self, episode: Episode) -> _Record:
        end = episode.capture_step if episode.capture_step is not None else episode.steps
        window = episode.hull_margin[: end + 1]
        margin = float(window.min())
        delta = episode.scenario.encirclement_margin
        if delta > 0:  # the requirement is the margin itself, compared with no tolerance
            bad = np.flatnonzero(window < delta)
        else:
            bad = np.flatnonzero(~episode.encircled[: end + 1])
        violation = int(bad[0]) if bad.size else None
        survival = int(end)
        res = self.config.margin_resolution
        key = (math.floor(margin / res), 1 if episode.captured else 0, -survival)
        return _Record(margin, violation, survival, episode.captured, key)

    def play(self, evader: Any, phase: str) -> tuple[_Record, Episode]:
        episode = simulate(
            self.scenario, self.make_strategy(), evader, seed=self.seed, max_steps=self.max_steps
        )
        self.strategy_name = episode.strategy
        rec = self.record(episode)
        self.rollouts += 1
        if self.bar is not None:
            self.bar.update()
        self.phases[phase] += 1
        self.margins.append(rec.margin)
        self.survivals.append(rec.survival)
        self.solver_failures += episode.solver_failures
        info = episode.info
        for key in ("rpi_violations", "shift_violations", "state_violations"):
            self.tube_violations += int(info.get(key, 0))
        if not rec.captured:
            self.never_captured += 1
        if self.bound.exceeded_by(episode):
            self.bound_exceeded += 1
        if rec.violation is not None:
            self.violations += 1
            if self.first_violation_rollout is None:
                self.first_violation_rollout = self.rollouts
                self.first_violation_seconds = time.perf_counter() - self.start
        inputs = np.array(episode.evader_inputs, dtype=float)
        if self.best is None or rec.key < self.best[0]:
            self.best = (rec.key, inputs, episode)
        return rec, episode

    def play_sequence(self, inputs: NDArray[np.float64], phase: str) -> _Record:
        rec, _ = self.play(SequenceEvader(inputs, self.config.tail), phase)
        return rec


def falsify(
    scenario: Scenario,
    strategy: StrategySpec = "egp-tmpc",
    *,
    seed: int = 0,
    config: FalsifierConfig | None = None,
    strategy_options: dict[str, Any] | None = None,
    progress: bool | None = False,
    **settings: Any,
) -> FalsifierResult:
    """Search the evader's input sequences for a loss of encirclement before capture.

    Parameters
    ----------
    scenario : Scenario
        The game; every rollout starts from its initial state.
    strategy : str, PursuitStrategy or callable
        A registered name (built for ``scenario`` with ``strategy_options``), a strategy
        instance (reset by the simulator at every rollout, so its ``reset`` must clear all
        per-episode state) or a zero-argument factory returning a fresh strategy.
    seed : int
        Seeds the search and every rollout (>= 0).
    config : FalsifierConfig, optional
        The settings; alternatively give its fields as keyword arguments (``budget=...``).
    strategy_options : dict, optional
        Options of a registered strategy (e.g. ``{"sectors": 5}``).
    progress : bool or None
        A progress bar over the rollout budget (:func:`encircle.progress.progress`): None
        shows it on a terminal only; False (the default, for library use) never.
    **settings
        Fields of :class:`FalsifierConfig`, when ``config`` is not given.

    Returns
    -------
    FalsifierResult

    Raises
    ------
    ValidationError
        A bad or unknown setting (the message names it), both ``config`` and settings,
        ``strategy_options`` with a strategy that is not a name, or a bad
        scenario/strategy.
    NotEncircledError, InfeasibleError
        The strategy cannot start from the scenario (egp-tmpc without an EGP, ...).
    """
    if config is not None and settings:
        raise ValidationError("give either config or keyword settings, not both")
    if config is None:
        known = set(FalsifierConfig.__dataclass_fields__)
        unknown = sorted(set(settings) - known)
        if unknown:
            raise ValidationError(f"unknown falsifier setting(s) {unknown}; known: {sorted(known)}")
        config = FalsifierConfig(**settings)
    elif not isinstance(config, FalsifierConfig):
        raise ValidationError(f"config must be a FalsifierConfig, got {type(config).__name__}")
    if not isinstance(scenario, Scenario):
        raise ValidationError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    seed = as_int(seed, "seed", minimum=0)
    options = dict(strategy_options or {})
    if options and not isinstance(strategy, str):
        raise ValidationError("strategy_options apply only to a registered strategy name")
    if not (isinstance(strategy, (str, PursuitStrategy)) or callable(strategy)):
        raise ValidationError(
            f"strategy must be a registered name, a PursuitStrategy or a factory, got {strategy!r}"
        )
    max_steps = config.max_steps if config.max_steps is not None else scenario.max_steps
    sectors: Any = options.get("sectors", 4)
    rule: Any = options.get("guardian_rule", "fixed")
    if isinstance(strategy, str):
        name = strategy
    elif isinstance(strategy, PursuitStrategy):
        name, sectors = strategy.name, getattr(strategy, "sectors", 4)
        rule = getattr(strategy, "guardian_rule", "fixed")
    else:
        name = ""  # a factory: nothing is known before it is called
    if rule == "farthest":
        bound = CaptureBound(
            steps=None,
            proven=False,
            method="none",
            reason="guardian_rule='farthest' hands sectors to chasers during the game; the "
            "lemmas of docs/verification.md are for the guardians of t = 0 kept",
        )
    else:  # (double integrators and noise: no bound, capture_bound says why)
        bound = capture_bound(scenario, name, sectors=sectors)
    search = _Search(scenario, strategy, options, config, seed, max_steps, bound)
    from encircle.progress import progress as _progress

    search.bar = _progress(config.budget, desc="verify", enabled=progress)
    rng = np.random.default_rng(seed)
    W = scenario.limits.evader

    # 1) seeds: the library's evaders, closed loop
    seeds = EVADERS.names() if config.seed_evaders is None else list(config.seed_evaders)
    for ev in seeds:
        if search.exhausted():
            break
        search.play(ev, "seeds")

    # 2) exhaustive over the extreme points
    points = extreme_inputs(W, config.n_disk)
    k = int(points.shape[0])
    H = config.horizon_exhaustive
    if H is None:
        left = config.budget - search.rollouts
        H = 0
        while k ** (H + 1) <= left / 2:
            H += 1
    played = 0
    seg = config.exhaustive_segment
    if H > 0:
        for combo in itertools.product(range(k), repeat=H):
            if search.exhausted():
                break
            seq = np.repeat(points[list(combo)], seg, axis=0)
            search.play_sequence(seq, "exhaustive")
            played += 1
    complete = H > 0 and played == k**H

    # 3) stochastic: random shooting or cross-entropy over segment headings
    horizon = config.horizon if config.horizon is not None else min(max_steps, DEFAULT_HORIZON)
    L = config.segment_length
    n_seg = math.ceil(horizon / L)
    mean = _segment_headings(search.best[1] if search.best is not None else None, n_seg, L)
    std = np.full(n_seg, math.pi)
    n_elite = max(1, round(config.elite_fraction * config.population))
    while not search.exhausted():
        batch = min(config.population, config.budget - search.rollouts)
        if config.method == "random":
            thetas = rng.uniform(0.0, 2.0 * math.pi, size=(batch, n_seg))
        else:
            thetas = mean + std * rng.standard_normal((batch, n_seg))
        scored: list[tuple[tuple[int, int, int], int]] = []
        for j in range(batch):
            if search.exhausted():
                break
            rec = search.play_sequence(_headings_to_inputs(thetas[j], W, L, horizon), "stochastic")
            scored.append((rec.key, j))
        if config.method == "cem" and scored:
            scored.sort()
            elite = thetas[[j for _, j in scored[:n_elite]]]
            assert search.best is not None
            elite = np.vstack([elite, _segment_headings(search.best[1], n_seg, L)])
            c, s = np.cos(elite).mean(axis=0), np.sin(elite).mean(axis=0)
            a = config.smoothing
            c = a * c + (1 - a) * np.cos(mean)
            s = a * s + (1 - a) * np.sin(mean)
            mean = np.arctan2(s, c)
            spread = np.sqrt(-2.0 * np.log(np.clip(np.hypot(c, s), 1e-12, 1.0)))
            std = np.clip(a * spread + (1 - a) * std, config.min_std, math.pi)

    assert search.best is not None
    seconds = time.perf_counter() - search.start
    _, inputs, best_ep = search.best
    replay = simulate(
        scenario, search.make_strategy(), SequenceEvader(inputs), seed=seed, max_steps=max_steps
    )
    matches = bool(
        np.array_equal(replay.pursuers, best_ep.pursuers)
        and np.array_equal(replay.evader, best_ep.evader)
        and (
            replay.pursuer_velocities is None
            or best_ep.pursuer_velocities is None
            or np.array_equal(replay.pursuer_velocities, best_ep.pursuer_velocities)
        )
    )
    rec = search.record(replay)
    info = dict(replay.info)
    info["falsifier"] = {
        "seed": seed,
        "rollouts": search.rollouts,
        "worst_margin": min(search.margins),
        "replayed_from": best_ep.evader_policy,
    }
    episode = replace(replay, info=info)
    if search.bar is not None:
        search.bar.close()
    return FalsifierResult(
        scenario=scenario,
        strategy=search.strategy_name or _spec_name(strategy),
        seed=seed,
        config=config,
        violation_found=search.violations > 0,
        worst_margin=float(min(search.margins)),
        first_violation=rec.violation,
        evader_inputs=np.array(replay.evader_inputs),
        episode=episode,
        rollouts=search.rollouts,
        seconds=seconds,
        violations=search.violations,
        first_violation_rollout=search.first_violation_rollout,
        first_violation_seconds=search.first_violation_seconds,
        longest_survival=int(max(search.survivals)),
        never_captured=search.never_captured,
        solver_failures=search.solver_failures,
        exhaustive_points=k,
        exhaustive_horizon=H,
        exhaustive_complete=complete,
        phase_rollouts=dict(search.phases),
        margins=np.array(search.margins),
        survivals=np.array(search.survivals, dtype=np.int64),
        capture_bound=bound,
        bound_exceeded=search.bound_exceeded,
        replay_matches=matches,
        tube_violations=search.tube_violations,
    )


def _segment_headings(
    inputs: NDArray[np.float64] | None, n_seg: int, L: int
) -> NDArray[np.float64]:
    """Per-segment heading of an input sequence (its mean input's angle); 0 past its end."""
    out = np.zeros(n_seg)
    if inputs is None:
        return out
    for j in range(n_seg):
        chunk = inputs[j * L : (j + 1) * L]
        if chunk.shape[0] == 0:
            chunk = inputs[-1:] if inputs.shape[0] else chunk
        if chunk.shape[0]:
            m = chunk.mean(axis=0)
            out[j] = math.atan2(float(m[1]), float(m[0]))
    return out


def _headings_to_inputs(
    theta: NDArray[np.float64], W: InputSet, L: int, horizon: int
) -> NDArray[np.float64]:
    dirs = np.column_stack([np.cos(theta), np.sin(theta)])
    dirs[np.abs(dirs) < 1e-15] = 0.0
    return np.repeat(W.full_speed(dirs), L, axis=0)[:horizon]


# -- random encircled starts ---------------------------------------------------------------
