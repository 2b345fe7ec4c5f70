"""An episode: one played game's trajectories, inputs and per-step metrics, and its files.

Episode file schema (``encircle.episode/1``)
--------------------------------------------
``.npz``: arrays ``pursuers (T+1, N, 2)``, ``evader (T+1, 2)``, ``pursuer_inputs (T, N, 2)``,
``evader_inputs (T, 2)``, ``encircled (T+1,)``, ``hull_margin (T+1,)``,
``nearest_distance (T+1,)``, ``compute_time (T,)`` (seconds per team step), and ``meta``, a
JSON string with ``schema``, ``scenario`` (the TOML fields), ``strategy``, ``evader_policy``,
``seed``, ``captured``, ``capture_step``, ``solver_failures``, ``info``. ``.json``: one
object with the same keys, arrays as nested lists.

Optional key (still ``encircle.episode/1``: files without it read as before, and readers
that do not know it ignore it): ``pursuer_velocities (T+1, N, 2)``, the velocities of
double-integrator pursuers (``scenario.dynamics = "double-integrator"``), present exactly
when the pursuers are double integrators; their ``pursuer_inputs`` are then accelerations.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle.errors import EpisodeFormatError
from encircle.scenario import Scenario

__all__ = ["Episode", "load_episode", "SCHEMA"]

SCHEMA = "encircle.episode/1"

_ARRAYS = (
    "pursuers",
    "evader",
    "pursuer_inputs",
    "evader_inputs",
    "encircled",
    "hull_margin",
    "nearest_distance",
    "compute_time",
)


@dataclass(frozen=True, eq=False)
class Episode:
    """One simulated game: trajectories, inputs and per-step metrics.

    Attributes
    ----------
    scenario : Scenario
        The game that was played.
    strategy, evader_policy : str
        Names of the pursuit strategy and of the evader.
    seed : int or None
        The seed given to :func:`simulate`.
    pursuers : ndarray, shape (T+1, N, 2)
        Pursuer positions ``p^i(t)``.
    evader : ndarray, shape (T+1, 2)
        Evader positions ``e(t)``.
    pursuer_inputs : ndarray, shape (T, N, 2)
    evader_inputs : ndarray, shape (T, 2)
    encircled : ndarray of bool, shape (T+1,)
        Definition 1 (closed hull, tolerance :func:`~encircle.geometry.geom_tol`).
    hull_margin : ndarray, shape (T+1,)
        Signed distance from the evader to the hull boundary (negative outside).
    nearest_distance : ndarray, shape (T+1,)
        Distance from the evader to the nearest pursuer.
    compute_time : ndarray, shape (T,)
        Wall time of the strategy's ``act`` per step, in seconds (not part of the
        bit-for-bit reproducible output).
    captured : bool
    capture_step : int or None
        First ``t`` with the capture condition, or None.
    solver_failures : int
        True fallbacks: steps on which no backend solved a guardian's QP and the
        recursively feasible plan (shifted or held) was used. Designed holds and solves the
        second backend rescued are in ``info`` (:attr:`holds`, :attr:`rescued`).
    info : dict
        Strategy facts (for egp-tmpc: the EGP, guardians, chasers).
    pursuer_velocities : ndarray, shape (T+1, N, 2), or None
        Velocities ``v^i(t)`` of double-integrator pursuers (whose ``pursuer_inputs`` are
        accelerations); None for single integrators.
    """

    scenario: Scenario
    strategy: str
    evader_policy: str
    seed: int | None
    pursuers: NDArray[np.float64]
    evader: NDArray[np.float64]
    pursuer_inputs: NDArray[np.float64]
    evader_inputs: NDArray[np.float64]
    encircled: NDArray[np.bool_]
    hull_margin: NDArray[np.float64]
    nearest_distance: NDArray[np.float64]
    compute_time: NDArray[np.float64]
    captured: bool
    capture_step: int | None
    solver_failures: int = 0
    info: dict[str, Any] = field(default_factory=dict)
    pursuer_velocities: NDArray[np.float64] | None = None

    @property
    def steps(self) -> int:
        """Number of steps played, ``T``."""
        return int(self.evader_inputs.shape[0])

    @property
    def first_violation(self) -> int | None:
        """First step at which the evader was not encircled (None if never)."""
        bad = np.flatnonzero(~self.encircled)
        return int(bad[0]) if bad.size else None

    @property
    def encirclement_kept(self) -> bool:
        """Encircled at every step up to capture (or to the end, if not captured)."""
        end = self.capture_step if self.capture_step is not None else self.steps
        return bool(np.all(self.encircled[: end + 1]))

    @property
    def min_hull_margin(self) -> float:
        """Smallest hull margin over the episode."""
        return float(self.hull_margin.min())

    @property
    def margin_achieved(self) -> float:
        """Smallest hull margin from ``t = 0`` up to capture (or the end): what was kept."""
        end = self.capture_step if self.capture_step is not None else self.steps
        return float(self.hull_margin[: end + 1].min())

    @property
    def margin_kept(self) -> bool:
        """The scenario's ``encirclement_margin`` held at every step up to capture.

        Compared with no tolerance: ``hull_margin >= encirclement_margin`` exactly (the
        tube's own margin ``eps`` is far below any margin a user asks for). With the default
        margin 0 this is the closed hull of Definition 1 without the rounding tolerance of
        :attr:`encirclement_kept`.
        """
        return self.margin_achieved >= self.scenario.encirclement_margin

    @property
    def holds(self) -> int:
        """Designed holds of the tube (hold mode: the plan kept on purpose)."""
        return int(self.info.get("holds", 0))

    @property
    def rescued(self) -> int:
        """Solves the primary QP backend missed and the second backend answered."""
        return int(self.info.get("rescued", 0))

    def summary(self) -> str:
        """A few human-readable lines."""
        ct = self.compute_time
        med = float(np.median(ct)) * 1e6 if ct.size else float("nan")
        p99 = float(np.percentile(ct, 99)) * 1e6 if ct.size else float("nan")
        cap = (
            f"captured at step {self.capture_step}"
            if self.captured
            else f"not captured in {self.steps} steps"
        )
        fv = self.first_violation
        enc = "encirclement kept" if self.encirclement_kept else f"encirclement lost at step {fv}"
        delta = self.scenario.encirclement_margin
        if delta > 0:
            enc += f" (margin {self.margin_achieved:.4g} vs required {delta:g}: "
            enc += "kept)" if self.margin_kept else "VIOLATED)"
        return (
            f"{self.scenario.name}: {self.strategy} vs {self.evader_policy} (seed {self.seed}): "
            f"{cap}; {enc}; min hull margin {self.min_hull_margin:.4g}; "
            f"controller time per step median {med:.1f} us, p99 {p99:.1f} us; "
            f"solver: {self.solver_failures} fallbacks, {self.rescued} rescued by the "
            f"second backend, {self.holds} designed holds"
        )

    # -- persistence --------------------------------------------------------------------
    def _meta(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "scenario": self.scenario.to_dict(),
            "strategy": self.strategy,
            "evader_policy": self.evader_policy,
            "seed": self.seed,
            "captured": self.captured,
            "capture_step": self.capture_step,
            "solver_failures": self.solver_failures,
            "info": self.info,
        }

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` (default) or ``.json`` (by suffix); returns the path."""
        p = Path(path)
        if p.suffix == ".json":
            data = self._meta()
            for name in _ARRAYS:
                data[name] = getattr(self, name).tolist()
            if self.pursuer_velocities is not None:
                data["pursuer_velocities"] = self.pursuer_velocities.tolist()
            p.write_text(json.dumps(data), encoding="utf-8")
            return p
        if p.suffix != ".npz":
            p = p.with_suffix(".npz")
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        if self.pursuer_velocities is not None:
            arrays["pursuer_velocities"] = self.pursuer_velocities
        with p.open("wb") as fh:
            np.savez_compressed(fh, meta=np.array(json.dumps(self._meta())), **arrays)
        return p

    def to_html(self, path: str | Path | None = None, *, title: str | None = None) -> str:
        """The interactive viewer of this episode (:mod:`encircle.viz.viewer`) as HTML text.

        With ``path``, the page is also written there.
        """
        from encircle.viz.viewer import episode_html, write_viewer

        if path is not None:
            write_viewer(self, Path(path), title=title)
        return episode_html(self, title=title)

    @classmethod
    def load(cls, path: str | Path) -> Episode:
        """Read an episode written by :meth:`save`."""
        return load_episode(path)


def load_episode(path: str | Path) -> Episode:
    """Read an episode file (``.npz`` or ``.json``, schema ``encircle.episode/1``)."""
    p = Path(path)
    try:
        if p.suffix == ".json":
            data = json.loads(p.read_text(encoding="utf-8"))
            if not isinstance(data, dict):
                raise EpisodeFormatError(f"{p}: expected a JSON object")
            meta = data
            _check_schema(meta, p)
            arrays = {k: np.asarray(data[k]) for k in _ARRAYS}
            if "pursuer_velocities" in data:
                arrays["pursuer_velocities"] = np.asarray(data["pursuer_velocities"])
        else:
            with np.load(p, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                _check_schema(meta, p)
                arrays = {k: np.asarray(z[k]) for k in _ARRAYS}
                if "pursuer_velocities" in z.files:
                    arrays["pursuer_velocities"] = np.asarray(z["pursuer_velocities"])
    except EpisodeFormatError:
        raise
    except (OSError, ValueError, KeyError, EOFError, OverflowError, zipfile.BadZipFile) as exc:
        text = str(exc)
        if "pickle" in text:  # NumPy's advice to load it unsafely is not ours to pass on
            text = "not an episode file (no .npz archive of arrays); it is never unpickled"
        raise EpisodeFormatError(f"cannot read episode {str(p)!r}: {text}") from exc
    try:
        scenario = Scenario.from_dict(meta["scenario"], source=f"{p}:scenario")
        return Episode(
            scenario=scenario,
            strategy=str(meta["strategy"]),
            evader_policy=str(meta["evader_policy"]),
            seed=meta["seed"],
            pursuers=arrays["pursuers"].astype(float).reshape(-1, scenario.n_pursuers, 2),
            evader=arrays["evader"].astype(float).reshape(-1, 2),
            pursuer_inputs=arrays["pursuer_inputs"]
            .astype(float)
            .reshape(-1, scenario.n_pursuers, 2),
            evader_inputs=arrays["evader_inputs"].astype(float).reshape(-1, 2),
            encircled=arrays["encircled"].astype(bool),
            hull_margin=arrays["hull_margin"].astype(float),
            nearest_distance=arrays["nearest_distance"].astype(float),
            compute_time=arrays["compute_time"].astype(float),
            captured=bool(meta["captured"]),
            capture_step=meta["capture_step"],
            solver_failures=int(meta["solver_failures"]),
            info=dict(meta["info"]),
            pursuer_velocities=(
                arrays["pursuer_velocities"].astype(float).reshape(-1, scenario.n_pursuers, 2)
                if "pursuer_velocities" in arrays
                else None
            ),
        )
    except (KeyError, TypeError, ValueError, OverflowError) as exc:
        raise EpisodeFormatError(f"{p}: malformed episode: {exc}") from exc


def _check_schema(meta: Any, p: Path) -> None:
    schema = meta.get("schema") if isinstance(meta, dict) else None
    if schema != SCHEMA:
        raise EpisodeFormatError(f"{p}: schema {schema!r}, expected {SCHEMA!r}")
