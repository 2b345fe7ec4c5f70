"""A game with several evaders, recorded: :class:`TeamEpisode` and its files.

Episode file schema ``encircle.episode/2``
-------------------------------------------
``.npz``: arrays ``pursuers (T+1, N, 2)``, ``evaders (T+1, E, 2)``,
``pursuer_inputs (T, N, 2)``, ``evader_inputs (T, E, 2)``, ``active (T+1, E)`` (the evader
not captured before step ``t``), ``guaranteed (T+1, E)`` (its team had guardians at ``t``),
``encircled (T+1, E)``, ``hull_margin (T+1, E)`` (signed margin w.r.t. its own team's hull,
NaN where it has no team or was captured before), ``team_of (T+1, N)`` (the evader whose
team holds each pursuer at ``t``, ``-1``: none), ``guardian (T+1, N)``, ``compute_time (T,)``
and ``meta``, a JSON string with ``schema``, ``scenario``, ``strategy``, ``evader_policy``,
``seed``, ``capture_steps`` (one per evader, ``null``: not captured), ``solver_failures``
(one per evader), ``assignment`` and ``info``. ``.json``: one object with the same keys,
arrays as nested lists. :func:`load_team_episode` also reads ``encircle.episode/1`` files
(:mod:`encircle.episode`) as a game with ``E = 1``.

As for version 1: two runs of the same command give files that differ only in
``compute_time`` (wall-clock timings), the simulated arrays are identical bit for bit;
a file whose arrays do not fit ``T`` steps, ``N`` pursuers and ``E`` evaders, or whose
capture steps, solver failures or seed are invalid, is refused
(:class:`~encircle.errors.EpisodeFormatError`, naming the field); the arrays are read-only.
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle._validate import _short, as_int, as_seed
from encircle.episode import (
    READ_ERRORS,
    Episode,
    _checked_array,
    _loaded_bools,
    _loaded_floats,
    _save_path,
    _write,
    load_episode,
    require_fields,
    unreadable,
)
from encircle.episode import SCHEMA as SCHEMA_V1
from encircle.errors import EpisodeFormatError, ValidationError
from encircle.scenario import Scenario

__all__ = ["TeamEpisode", "load_team_episode", "SCHEMA", "SCHEMA_V1"]

#: Schema of the files :meth:`TeamEpisode.save` writes.
SCHEMA = "encircle.episode/2"

_ARRAYS = (
    "pursuers",
    "evaders",
    "pursuer_inputs",
    "evader_inputs",
    "active",
    "guaranteed",
    "encircled",
    "hull_margin",
    "team_of",
    "guardian",
    "compute_time",
)


#: The strategies that carry the per-evader guarantee (played through the assignment).
GUARANTEED_STRATEGIES: tuple[str, ...] = ("egp-tmpc", "egp-tmpc-paper")


@dataclass(frozen=True, eq=False)
class TeamEpisode:
    """One game with ``E >= 1`` evaders, each played against its own team.

    Attributes
    ----------
    scenario : Scenario
    strategy : str
        The pursuit strategy every team played (``"egp-tmpc"``, ``"voronoi"``, ...).
    evader_policy : str
        Name of the evaders' policy (coordinated, or single policies joined by ``+``).
    seed : int or None
    pursuers : ndarray, shape (T+1, N, 2)
    evaders : ndarray, shape (T+1, E, 2)
        A captured evader stays where it was caught.
    pursuer_inputs : ndarray, shape (T, N, 2)
    evader_inputs : ndarray, shape (T, E, 2)
        Zero for captured evaders.
    active : ndarray of bool, shape (T+1, E)
        Evader ``j`` not captured before step ``t`` (it is active at its capture step).
    guaranteed : ndarray of bool, shape (T+1, E)
        Its team at step ``t`` had guardians (egp-tmpc: Theorem 1 applies to it).
    encircled : ndarray of bool, shape (T+1, E)
        Definition 1 w.r.t. its own team (closed hull, tolerance
        :func:`~encircle.geometry.geom_tol`); False where it has no team or is not active.
    hull_margin : ndarray, shape (T+1, E)
        Signed hull margin w.r.t. its own team's pursuers (NaN: no team, or not active).
    team_of : ndarray of int, shape (T+1, N)
        The evader whose team holds each pursuer at step ``t`` (``-1``: none).
    guardian : ndarray of bool, shape (T+1, N)
        Whether the pursuer was a guardian at step ``t``.
    compute_time : ndarray, shape (T,)
        Wall time of all teams' strategies per step (not reproducible bit for bit).
    capture_steps : tuple of (int or None)
        Capture step of every evader.
    solver_failures : tuple of int
        True tube fallbacks of every evader's team(s).
    assignment : dict
        The split at ``t = 0`` (:meth:`encircle.assignment.Assignment.to_dict`).
    info : dict
        Events (captures, releases, re-partitions) and strategy facts per team.
    """

    scenario: Scenario
    strategy: str
    evader_policy: str
    seed: int | None
    pursuers: NDArray[np.float64]
    evaders: NDArray[np.float64]
    pursuer_inputs: NDArray[np.float64]
    evader_inputs: NDArray[np.float64]
    active: NDArray[np.bool_]
    guaranteed: NDArray[np.bool_]
    encircled: NDArray[np.bool_]
    hull_margin: NDArray[np.float64]
    team_of: NDArray[np.int64]
    guardian: NDArray[np.bool_]
    compute_time: NDArray[np.float64]
    capture_steps: tuple[int | None, ...]
    solver_failures: tuple[int, ...]
    assignment: dict[str, Any] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Check the fields against each other and make the arrays read-only.

        Raises
        ------
        ValidationError
            A field of the wrong type, an array of the wrong shape or dtype (``T`` is the
            number of steps, ``evaders.shape[0] - 1``; ``N`` and ``E`` the scenario's
            pursuers and evaders), a non-finite position, input or time (``hull_margin``
            may hold NaN, not infinities), a ``team_of`` entry outside ``[-1, E-1]``,
            ``capture_steps`` or ``solver_failures`` not one entry per evader, a capture
            step outside ``[0, T]``, a negative solver failure count, or a bad seed.
        """
        _check_team_fields(self)

    # -- derived ---------------------------------------------------------------------------
    @property
    def n_evaders(self) -> int:
        """Number of evaders ``E``."""
        return int(self.evaders.shape[1])

    @property
    def n_pursuers(self) -> int:
        """Number of pursuers ``N``."""
        return int(self.pursuers.shape[1])

    @property
    def steps(self) -> int:
        """Number of steps played, ``T``."""
        return int(self.evader_inputs.shape[0])

    @property
    def captured(self) -> bool:
        """Whether every evader was captured."""
        return all(c is not None for c in self.capture_steps)

    @property
    def n_captured(self) -> int:
        """Number of evaders captured."""
        return sum(c is not None for c in self.capture_steps)

    @property
    def last_capture_step(self) -> int | None:
        """Step of the last capture when all are captured, else None."""
        if not self.captured:
            return None
        return max(int(c) for c in self.capture_steps if c is not None)

    @property
    def guarantees(self) -> bool:
        """Whether the episode's strategy owes encirclement (not a baseline).

        True for a strategy of :data:`GUARANTEED_STRATEGIES`, or when some step is
        guaranteed (a single-evader egp-tmpc episode read as ``E = 1``).
        """
        return self.strategy in GUARANTEED_STRATEGIES or bool(self.guaranteed.any())

    def in_team(self) -> NDArray[np.bool_]:
        """``(T+1, E)``: steps at which evader ``j`` is active and has a team (a margin)."""
        return np.asarray(self.active & np.isfinite(self.hull_margin))

    def outside_hull(self) -> NDArray[np.bool_]:
        """``(T+1, E)``: steps of :meth:`in_team` with the evader outside its team's hull."""
        return np.asarray(self.in_team() & ~self.encircled)

    def owed(self) -> NDArray[np.bool_]:
        """``(T+1, E)``: steps at which evader ``j``'s encirclement is guaranteed."""
        return np.asarray(self.active & self.guaranteed)

    def first_violation(self, evader: int) -> int | None:
        """First step at which a guaranteed evader was outside its team's hull."""
        bad = np.flatnonzero(self.owed()[:, evader] & ~self.encircled[:, evader])
        return int(bad[0]) if bad.size else None

    @property
    def losses(self) -> tuple[int, ...]:
        """Evaders whose guarantee broke: owed encirclement and not encircled at some step."""
        bad = np.any(self.owed() & ~self.encircled, axis=0)
        return tuple(int(j) for j in np.flatnonzero(bad))

    def margin_achieved(self, evader: int) -> float:
        """Smallest hull margin of ``evader`` w.r.t. its team over the guaranteed steps."""
        m = self.hull_margin[self.owed()[:, evader], evader]
        return float(m.min()) if m.size else math.nan

    def encirclement_rate(self, evader: int) -> float:
        """Fraction of its active steps at which ``evader`` was in its team's hull."""
        a = self.active[:, evader]
        return float(self.encircled[a, evader].mean()) if a.any() else math.nan

    @property
    def margin_kept(self) -> bool:
        """``hull_margin >= encirclement_margin`` at every guaranteed step, exactly."""
        owed = self.owed()
        return bool(np.all(self.hull_margin[owed] >= self.scenario.encirclement_margin))

    def summary(self) -> str:
        """One line for the game, then one line per evader.

        A game of a strategy that guarantees nothing (not :attr:`guarantees`: voronoi,
        direct-charge) says ``no guarantee (baseline)`` and counts the evaders, and the
        steps, at which an active evader was outside its team's closed hull
        (:meth:`outside_hull`); egp-tmpc counts the guarantees lost.
        """
        last = self.last_capture_step
        baseline = not self.guarantees
        out = self.outside_hull()
        if baseline:
            n_out = int(out.any(axis=0).sum())
            tail = (
                f"; no guarantee (baseline): {n_out} of {self.n_evaders} evaders outside "
                f"their team's hull, at {int(out.sum())} evader-steps"
            )
        else:
            tail = f"; {len(self.losses)} guarantees lost"
        head = (
            f"{self.scenario.name}: {self.strategy} vs {self.evader_policy} (seed {self.seed}): "
            f"{self.n_captured}/{self.n_evaders} evaders captured"
            + (f", the last at step {last}" if last is not None else f" in {self.steps} steps")
            + tail
        )
        lines = [head]
        for j in range(self.n_evaders):
            cap = self.capture_steps[j]
            c = f"captured at step {cap}" if cap is not None else "not captured"
            owed = bool(self.owed()[:, j].any())
            if owed:
                fv = self.first_violation(j)
                enc = "encirclement kept" if fv is None else f"encirclement LOST at step {fv}"
                enc += f" (min margin {self.margin_achieved(j):.4g})"
            elif baseline:
                enc = f"no guarantee (in its team's hull {self.encirclement_rate(j):.0%} of steps"
                scored = self.in_team()[:, j]
                if scored.any():
                    bad = np.flatnonzero(out[:, j])
                    if bad.size:
                        enc += f", outside it first at step {int(bad[0])}"
                    enc += f", min margin {float(self.hull_margin[scored, j].min()):.4g}"
                enc += ")"
            else:
                enc = f"no guarantee (in its team's hull {self.encirclement_rate(j):.0%} of steps)"
            members = sorted(np.flatnonzero(self.team_of[0] == j).tolist())
            lines.append(
                f"  evader {j}: {c}; {enc}; team at t=0 {members}; "
                f"{self.solver_failures[j]} solver fallbacks"
            )
        return "\n".join(lines)

    # -- persistence -------------------------------------------------------------------------
    def _meta(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "scenario": self.scenario.to_dict(),
            "strategy": self.strategy,
            "evader_policy": self.evader_policy,
            "seed": self.seed,
            "capture_steps": list(self.capture_steps),
            "solver_failures": list(self.solver_failures),
            "assignment": self.assignment,
            "info": self.info,
        }

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` or ``.json`` (by suffix); returns the path written.

        The suffix rules of :meth:`encircle.episode.Episode.save`: ``.json``, ``.npz``,
        or none (``.npz`` is appended).

        Raises
        ------
        ValidationError
            Another suffix, a path that is a directory, or a file that cannot be written;
            the message names the path.
        """
        p = _save_path(path)
        if p.suffix == ".json":
            data = self._meta()
            for name in _ARRAYS:
                arr = getattr(self, name)
                if arr.dtype.kind == "f":  # NaN is not JSON: null
                    obj = arr.astype(object)
                    obj[np.isnan(arr)] = None
                    data[name] = obj.tolist()
                else:
                    data[name] = arr.tolist()
            _write(p, json.dumps(data).encode("utf-8"))
            return p
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        buf = io.BytesIO()
        np.savez_compressed(buf, meta=np.array(json.dumps(self._meta())), **arrays)
        _write(p, buf.getvalue())
        return p

    @classmethod
    def load(cls, path: str | Path) -> TeamEpisode:
        """Read a file written by :meth:`save` (or a version-1 episode, as ``E = 1``)."""
        return load_team_episode(path)

    @classmethod
    def from_episode(cls, episode: Episode) -> TeamEpisode:
        """A single-evader :class:`~encircle.episode.Episode` as a game with ``E = 1``.

        The whole team is evader 0's; the guardians are ``info["guardians"]`` when the
        strategy recorded them (egp-tmpc), and the guarantee is owed only then.
        """
        T1 = episode.evader.shape[0]
        N = episode.pursuers.shape[1]
        cap = episode.capture_step
        steps = np.arange(T1)
        active = (steps <= cap) if cap is not None else np.ones(T1, dtype=bool)
        guardians = [int(i) for i in episode.info.get("guardians", [])]
        guard_row = np.zeros(N, dtype=bool)
        guard_row[guardians] = True
        margin = np.where(active, episode.hull_margin, np.nan)
        return cls(
            scenario=episode.scenario,
            strategy=episode.strategy,
            evader_policy=episode.evader_policy,
            seed=episode.seed,
            pursuers=episode.pursuers,
            evaders=episode.evader[:, None, :],
            pursuer_inputs=episode.pursuer_inputs,
            evader_inputs=episode.evader_inputs[:, None, :],
            active=active[:, None],
            guaranteed=np.full((T1, 1), bool(guardians)),
            encircled=(episode.encircled & active)[:, None],
            hull_margin=margin[:, None],
            team_of=np.zeros((T1, N), dtype=np.int64),
            guardian=np.tile(guard_row, (T1, 1)),
            compute_time=episode.compute_time,
            capture_steps=(cap,),
            solver_failures=(int(episode.solver_failures),),
            assignment={},
            info={"from_schema": SCHEMA_V1, "single": episode.info},
        )


def _check_team_fields(ep: TeamEpisode) -> None:
    """The checks of :meth:`TeamEpisode.__post_init__` (no copy of a float64 array)."""
    set_ = object.__setattr__
    if not isinstance(ep.scenario, Scenario):
        raise ValidationError(f"scenario must be a Scenario, got {_short(ep.scenario)}")
    for name in ("strategy", "evader_policy"):
        if not isinstance(getattr(ep, name), str):
            raise ValidationError(f"{name} must be a string, got {_short(getattr(ep, name))}")
    for name in ("assignment", "info"):
        if not isinstance(getattr(ep, name), dict):
            raise ValidationError(f"{name} must be a dict, got {_short(getattr(ep, name))}")
    set_(ep, "seed", as_seed(ep.seed, "seed"))
    N, E = ep.scenario.n_pursuers, ep.scenario.n_evaders
    ev = ep.evaders
    if not isinstance(ev, np.ndarray) or ev.ndim != 3 or ev.shape[0] < 1:
        shape = getattr(ev, "shape", None)
        raise ValidationError(
            f"evaders must have shape (T+1, {E}, 2) with T+1 >= 1 frames, got "
            f"{'shape ' + str(shape) if shape is not None else _short(ev)}"
        )
    T = ev.shape[0] - 1
    ctx = f"T = {T} steps, N = {N} pursuers and E = {E} evaders"
    for name, shape, kind in (
        ("evaders", (T + 1, E, 2), "f"),
        ("pursuers", (T + 1, N, 2), "f"),
        ("pursuer_inputs", (T, N, 2), "f"),
        ("evader_inputs", (T, E, 2), "f"),
        ("active", (T + 1, E), "b"),
        ("guaranteed", (T + 1, E), "b"),
        ("encircled", (T + 1, E), "b"),
        ("team_of", (T + 1, N), "i"),
        ("guardian", (T + 1, N), "b"),
        ("compute_time", (T,), "f"),
    ):
        set_(ep, name, _checked_array(getattr(ep, name), name, shape, kind, ctx))
    margin = _checked_array(ep.hull_margin, "hull_margin", (T + 1, E), "f", ctx, nonfinite="nan")
    set_(ep, "hull_margin", margin)
    if ep.team_of.size and not ((ep.team_of >= -1) & (ep.team_of < E)).all():
        bad = ep.team_of[(ep.team_of < -1) | (ep.team_of >= E)][0]
        raise ValidationError(
            f"team_of must hold -1 (no team) or an evader in [0, {E - 1}], got {bad}"
        )
    if (ep.compute_time < 0).any():
        bad_t = float(ep.compute_time[ep.compute_time < 0][0])
        raise ValidationError(f"compute_time must be >= 0 (seconds), got {bad_t!r}")
    for name in ("capture_steps", "solver_failures"):
        value = getattr(ep, name)
        if not isinstance(value, (tuple, list)) or len(value) != E:
            raise ValidationError(
                f"{name} must have one entry per evader ({E}), got {_short(value)}"
            )
    caps = []
    for j, c in enumerate(ep.capture_steps):
        if c is not None and (
            isinstance(c, bool) or not isinstance(c, (int, np.integer)) or not 0 <= c <= T
        ):
            raise ValidationError(
                f"capture_steps[{j}] must be None or an integer in [0, T] = [0, {T}], "
                f"got {_short(c)}"
            )
        caps.append(None if c is None else int(c))
    set_(ep, "capture_steps", tuple(caps))
    fails = tuple(
        as_int(x, f"solver_failures[{j}]", minimum=0) for j, x in enumerate(ep.solver_failures)
    )
    set_(ep, "solver_failures", fails)


def _schema_of(path: Path) -> Any:
    if path.suffix == ".json":
        data = json.loads(path.read_text(encoding="utf-8"))
        return data.get("schema") if isinstance(data, dict) else None
    with np.load(path, allow_pickle=False) as z:
        require_fields(z.files, ("meta",), path)
        meta = json.loads(str(z["meta"]))
    return meta.get("schema") if isinstance(meta, dict) else None


#: The keys of a schema-2 file's JSON object (or ``.npz`` meta) besides its arrays.
_META_KEYS = (
    "scenario",
    "strategy",
    "evader_policy",
    "seed",
    "capture_steps",
    "solver_failures",
    "assignment",
    "info",
)


def load_team_episode(path: str | Path) -> TeamEpisode:
    """Read an episode file: schema ``encircle.episode/2``, or ``/1`` as ``E = 1``.

    Raises
    ------
    EpisodeFormatError
        Not an episode file, another schema, or malformed content (one line).
    """
    p = Path(path)
    try:
        schema = _schema_of(p)
        if schema == SCHEMA_V1:
            return TeamEpisode.from_episode(load_episode(p))
        if schema != SCHEMA:
            raise EpisodeFormatError(
                f"{p}: schema {schema!r}, expected {SCHEMA!r} or {SCHEMA_V1!r}"
            )
        if p.suffix == ".json":
            meta = json.loads(p.read_text(encoding="utf-8"))
            require_fields(meta, (*_ARRAYS, *_META_KEYS), p)
            arrays = {
                k: np.asarray(meta[k], dtype=float if k in ("hull_margin",) else None)
                for k in _ARRAYS
            }
        else:
            with np.load(p, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                require_fields(z.files, _ARRAYS, p)
                if isinstance(meta, dict):
                    require_fields(meta, _META_KEYS, p)
                arrays = {k: np.asarray(z[k]) for k in _ARRAYS}
    except EpisodeFormatError:
        raise
    except READ_ERRORS as exc:
        raise unreadable(p, exc) from exc
    try:
        scenario = Scenario.from_dict(meta["scenario"], source=f"{p}:scenario")
        N, E = scenario.n_pursuers, scenario.n_evaders

        def f(name: str, *tail: int) -> NDArray[np.float64]:
            return _loaded_floats(arrays[name], name, tail)

        def b(name: str) -> NDArray[np.bool_]:
            return _loaded_bools(arrays[name], name)

        team_of = np.asarray(arrays["team_of"])
        if team_of.size == 0:  # ``[]`` in JSON: the shape check names it
            team_of = np.zeros((0, N), dtype=np.int64)
        caps, fails = meta["capture_steps"], meta["solver_failures"]
        return TeamEpisode(
            scenario=scenario,
            strategy=meta["strategy"],
            evader_policy=meta["evader_policy"],
            seed=meta["seed"],
            pursuers=f("pursuers", N, 2),
            evaders=f("evaders", E, 2),
            pursuer_inputs=f("pursuer_inputs", N, 2),
            evader_inputs=f("evader_inputs", E, 2),
            active=b("active"),
            guaranteed=b("guaranteed"),
            encircled=b("encircled"),
            hull_margin=f("hull_margin", E),
            team_of=team_of,
            guardian=b("guardian"),
            compute_time=f("compute_time"),
            capture_steps=tuple(caps) if isinstance(caps, list) else caps,
            solver_failures=tuple(fails) if isinstance(fails, list) else fails,
            assignment=meta["assignment"],
            info=meta["info"],
        )
    except EpisodeFormatError:
        raise
    except (KeyError, TypeError, ValueError, OverflowError) as exc:
        # ValidationError (a ValueError) included: the field's message, with the path
        text = f"missing field {exc}" if isinstance(exc, KeyError) else str(exc)
        raise EpisodeFormatError(f"{p}: malformed episode: {text}") from exc
