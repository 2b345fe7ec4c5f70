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

Reproducible: two runs of the same command (same scenario, strategy, evader and seed) give
files that differ only in ``compute_time`` (wall-clock timings); the simulated arrays and
the metadata are identical bit for bit.

Checked: :func:`load_episode` refuses (:class:`~encircle.errors.EpisodeFormatError`, naming
the field and the value) a file that lacks one of these arrays or keys (``missing field
'pursuers'``), a file whose arrays do not fit ``T = evader.shape[0] - 1`` steps and the
scenario's ``N`` pursuers, whose positions, inputs, velocities or timings are not
finite, whose ``capture_step`` is not in ``[0, T]`` exactly when ``captured``, or whose
``seed``, ``solver_failures``, ``captured`` or ``encircled`` are not of their types; the
same checks run on every :class:`Episode` built (``dataclasses.replace`` included, as
:class:`~encircle.errors.ValidationError`), whose arrays are read-only.
"""

from __future__ import annotations

import io
import json
import zipfile
import zlib
from collections import Counter
from collections.abc import Collection, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle._validate import _short, as_int, as_seed
from encircle.errors import EpisodeFormatError, ValidationError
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

#: The metadata keys of a file (the ``meta`` string of ``.npz``, the object of ``.json``).
_META = (
    "scenario",
    "strategy",
    "evader_policy",
    "seed",
    "captured",
    "capture_step",
    "solver_failures",
    "info",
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

    def __post_init__(self) -> None:
        """Check the fields against each other and make the arrays read-only.

        Raises
        ------
        ValidationError
            A field of the wrong type, an array of the wrong shape or dtype (``T`` is the
            number of steps, ``evader.shape[0] - 1``, and ``N`` the scenario's pursuers),
            a non-finite position, input, velocity or compute time (the metrics
            ``hull_margin`` and ``nearest_distance`` may hold NaN or infinities), a
            negative nearest distance or compute time, ``capture_step`` outside
            ``[0, T]`` or not None exactly when ``captured`` is False, a seed that is not
            None or an integer >= 0, a negative or non-integer ``solver_failures``, or
            ``pursuer_velocities`` given (or missing) for single (double) integrator
            pursuers.
        """
        _check_fields(self)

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
        """A few human-readable lines.

        The controller's time per step is given as its median and 99th percentile; an
        episode of no step (captured at ``t = 0``, or played with ``max_steps=0``) says
        ``controller time per step: no step played`` instead.
        """
        ct = self.compute_time
        if ct.size:
            med, p99 = float(np.median(ct)) * 1e6, float(np.percentile(ct, 99)) * 1e6
            timing = f"controller time per step median {med:.1f} us, p99 {p99:.1f} us"
        else:  # captured at step 0, or ``max_steps=0``: the controller never ran
            timing = "controller time per step: no step played"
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
            f"{cap}; {enc}; min hull margin {self.min_hull_margin + 0.0:.4g}; "
            f"{timing}; "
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
        """Write to ``.npz`` or ``.json`` (by suffix); returns the path written.

        Parameters
        ----------
        path : str or Path
            The file: suffix ``.json`` for JSON, ``.npz`` for NumPy's compressed archive;
            with no suffix, ``.npz`` is appended.

        Returns
        -------
        Path
            The file written (``path``, or ``path`` with ``.npz`` appended).

        Raises
        ------
        ValidationError
            Another suffix (``ep.txt``), a path that is a directory, or a file that cannot
            be written (a missing directory, no permission); the message names the path.
        """
        p = _save_path(path)
        if p.suffix == ".json":
            data = self._meta()
            for name in _ARRAYS:
                data[name] = getattr(self, name).tolist()
            if self.pursuer_velocities is not None:
                data["pursuer_velocities"] = self.pursuer_velocities.tolist()
            _write(p, json.dumps(data).encode("utf-8"))
            return p
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        if self.pursuer_velocities is not None:
            arrays["pursuer_velocities"] = self.pursuer_velocities
        buf = io.BytesIO()
        np.savez_compressed(buf, meta=np.array(json.dumps(self._meta())), **arrays)
        _write(p, buf.getvalue())
        return p

    def to_html(self, path: str | Path | None = None, *, title: str | None = None) -> str:
        """The interactive viewer of this episode (:mod:`encircle.viz.viewer`) as HTML text.

        Parameters
        ----------
        path : str or Path, optional
            Also write the page to this file (UTF-8; conventionally ``*.html``). Its
            folder must exist: like :meth:`save`, no missing folder is created.
        title : str, optional
            Page title; by default ``"<scenario>: <strategy> vs <evader>"``.

        Returns
        -------
        str
            The page (the same text that is written to ``path``).

        Raises
        ------
        ValidationError
            ``path`` is not a file path, is a directory, or cannot be written (a missing
            folder, no permission); the message names the path. A bad ``title`` as
            :func:`encircle.viz.viewer.episode_html`.
        """
        from encircle.viz.viewer import episode_html

        # check the path before the (costlier) page is built: nothing is written on error
        target = None if path is None else _html_path(path)
        text = episode_html(self, title=title)
        if target is not None:
            try:
                target.write_text(text, encoding="utf-8")
            except OSError as exc:
                why = exc.strerror or type(exc).__name__
                raise ValidationError(
                    f"cannot write the viewer page to {str(target)!r}: {why}"
                ) from exc
        return text

    @classmethod
    def load(cls, path: str | Path) -> Episode:
        """Read an episode written by :meth:`save`."""
        return load_episode(path)


#: The suffixes :meth:`Episode.save` writes (no suffix: ``.npz`` is appended).
SAVE_SUFFIXES = (".npz", ".json")


def _save_path(path: str | Path) -> Path:
    """The file :meth:`Episode.save` writes for ``path`` (``.npz`` appended to no suffix).

    Raises
    ------
    ValidationError
        ``path`` is not a path, is a directory, or has a suffix other than ``.npz`` and
        ``.json``.
    """
    p = _file_path(
        path,
        "a file path ending in .npz or .json",
        "save an episode to",
        f"give a file name ending in {' or '.join(SAVE_SUFFIXES)}",
    )
    if p.suffix == "":
        p = p.with_name(p.name + ".npz")
        if p.is_dir():
            raise ValidationError(f"cannot save an episode to {str(p)!r}: it is a directory")
    elif p.suffix not in SAVE_SUFFIXES:
        raise ValidationError(
            f"cannot save an episode to {str(p)!r}: suffix {p.suffix!r} is not one of "
            f"{', '.join(SAVE_SUFFIXES)} (no suffix: .npz)"
        )
    return p


def _file_path(path: str | Path, want: str, doing: str, hint: str) -> Path:
    """``path`` as a :class:`Path` that is not a directory (the checks both writers share).

    Raises
    ------
    ValidationError
        ``path`` is not a non-empty str or Path (``want`` says what is), or is a
        directory ("cannot {doing} ...: it is a directory ({hint})").
    """
    if not isinstance(path, (str, Path)) or str(path) == "":
        raise _fail("path", want, path)
    p = Path(path)
    if p.is_dir():
        raise ValidationError(f"cannot {doing} {str(p)!r}: it is a directory ({hint})")
    return p


def _html_path(path: str | Path) -> Path:
    """The file :meth:`Episode.to_html` writes for ``path``, checked before writing.

    Raises
    ------
    ValidationError
        ``path`` is not a path, is a directory, or its folder does not exist (as
        :meth:`Episode.save`, which creates no folder either).
    """
    p = _file_path(
        path,
        "a file path (conventionally ending in .html)",
        "write the viewer page to",
        "give a file name, conventionally ending in .html",
    )
    if not p.parent.is_dir():
        folder = str(p.parent)
        why = (
            f"Not a directory ({folder!r} is not a folder)"
            if p.parent.exists()
            else f"No such file or directory (the folder {folder!r} does not exist; "
            f"create it first)"
        )
        raise ValidationError(f"cannot write the viewer page to {str(p)!r}: {why}")
    return p


def _write(p: Path, data: bytes) -> None:
    """Write ``data`` to ``p``; an OS error becomes a :class:`ValidationError` naming it."""
    try:
        p.write_bytes(data)
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise ValidationError(f"cannot save an episode to {str(p)!r}: {why}") from exc


def _fail(field_: str, what: str, value: Any) -> ValidationError:
    return ValidationError(f"{field_} must be {what}, got {_short(value)}")


def _checked_array(
    value: Any,
    name: str,
    shape: tuple[int, ...],
    kind: str,
    context: str,
    *,
    nonfinite: str = "refuse",
) -> NDArray[Any]:
    """``value`` as a read-only view, checked for shape, dtype and finiteness.

    Parameters
    ----------
    value : ndarray
        The array (not copied when already of the dtype asked for).
    name : str
        The field, for the error message.
    shape : tuple of int
        The shape it must have.
    kind : {"f", "i", "b"}
        float64 (from any real dtype), int64 (from any integer dtype), or bool.
    context : str
        What fixes the shape, e.g. ``"T = 30 steps and N = 4 pursuers"``.
    nonfinite : {"refuse", "nan", "allow"}
        A float array's NaN and infinities: both refused, NaN allowed (infinities
        refused), or both allowed.

    Raises
    ------
    ValidationError
        Not an array, another shape or dtype, or a non-finite entry.
    """
    if not isinstance(value, np.ndarray):
        raise _fail(name, "a NumPy array", value)
    if value.shape != shape:
        raise ValidationError(
            f"{name} must have shape {shape} for {context}, got shape {value.shape}"
        )
    arr: NDArray[Any]
    if kind == "b":
        if value.dtype.kind != "b":
            raise ValidationError(f"{name} must be an array of bool, got dtype {value.dtype}")
        arr = value
    elif kind == "i":
        if value.dtype.kind not in "iu":
            raise ValidationError(f"{name} must be an array of integers, got dtype {value.dtype}")
        arr = np.asarray(value, dtype=np.int64)
    else:
        if value.dtype.kind not in "iuf":
            raise ValidationError(f"{name} must be an array of numbers, got dtype {value.dtype}")
        arr = np.asarray(value, dtype=np.float64)  # no copy when already float64
        ok = ~np.isinf(arr) if nonfinite == "nan" else np.isfinite(arr)
        if nonfinite != "allow" and arr.size and not ok.all():
            bad = float(arr[~ok][0])
            raise ValidationError(f"{name} must be finite, got {bad!r}")
    view: NDArray[Any] = arr.view()
    view.setflags(write=False)
    return view


def _check_fields(ep: Episode) -> None:
    """The checks of :meth:`Episode.__post_init__` (cheap: no copy of a float64 array)."""
    set_ = object.__setattr__
    if not isinstance(ep.scenario, Scenario):
        raise _fail("scenario", "a Scenario", ep.scenario)
    for name in ("strategy", "evader_policy"):
        if not isinstance(getattr(ep, name), str):
            raise _fail(name, "a string", getattr(ep, name))
    set_(ep, "seed", as_seed(ep.seed, "seed"))
    if not isinstance(ep.captured, (bool, np.bool_)):
        raise _fail("captured", "a bool", ep.captured)
    set_(ep, "captured", bool(ep.captured))
    set_(ep, "solver_failures", as_int(ep.solver_failures, "solver_failures", minimum=0))
    if not isinstance(ep.info, dict):
        raise _fail("info", "a dict", ep.info)
    evader = ep.evader
    if not isinstance(evader, np.ndarray) or evader.ndim != 2 or evader.shape[0] < 1:
        shape = getattr(evader, "shape", None)
        raise ValidationError(
            f"evader must have shape (T+1, 2) with T+1 >= 1 frames, got "
            f"{'shape ' + str(shape) if shape is not None else _short(evader)}"
        )
    T, N = evader.shape[0] - 1, ep.scenario.n_pursuers
    ctx = f"T = {T} steps and N = {N} pursuers"
    for name, shape, kind in (
        ("evader", (T + 1, 2), "f"),
        ("pursuers", (T + 1, N, 2), "f"),
        ("pursuer_inputs", (T, N, 2), "f"),
        ("evader_inputs", (T, 2), "f"),
        ("encircled", (T + 1,), "b"),
    ):
        set_(ep, name, _checked_array(getattr(ep, name), name, shape, kind, ctx))
    # the metrics are finite for finite positions (simulate, the batch engine), but the
    # viewer and the figures take NaN and infinities (shown as gaps): not refused here
    margin = _checked_array(ep.hull_margin, "hull_margin", (T + 1,), "f", ctx, nonfinite="allow")
    set_(ep, "hull_margin", margin)
    nearest = _checked_array(
        ep.nearest_distance, "nearest_distance", (T + 1,), "f", ctx, nonfinite="allow"
    )
    if (nearest < 0).any():
        raise _fail("nearest_distance", ">= 0", float(nearest[nearest < 0][0]))
    set_(ep, "nearest_distance", nearest)
    ct = _checked_array(ep.compute_time, "compute_time", (T,), "f", ctx)
    if (ct < 0).any():
        raise _fail("compute_time", ">= 0 (seconds)", float(ct[ct < 0][0]))
    set_(ep, "compute_time", ct)
    di = ep.scenario.double_integrator
    if ep.pursuer_velocities is None:
        if di:
            raise ValidationError(
                "pursuer_velocities must be given for double-integrator pursuers "
                "(scenario.dynamics = 'double-integrator'), got None"
            )
    elif not di:
        raise ValidationError(
            "pursuer_velocities must be None for single-integrator pursuers "
            f"(scenario.dynamics = {ep.scenario.dynamics!r}), got an array"
        )
    else:
        vel = _checked_array(ep.pursuer_velocities, "pursuer_velocities", (T + 1, N, 2), "f", ctx)
        set_(ep, "pursuer_velocities", vel)
    cs = ep.capture_step
    span = f"an integer in [0, T] = [0, {T}] when captured"
    if cs is None:
        if ep.captured:
            raise ValidationError(f"capture_step must be {span}, got None")
    elif not ep.captured:
        raise ValidationError(f"capture_step must be None when not captured, got {_short(cs)}")
    elif isinstance(cs, bool) or not isinstance(cs, (int, np.integer)) or not 0 <= cs <= T:
        raise _fail("capture_step", span, cs)
    else:
        set_(ep, "capture_step", int(cs))


def load_episode(path: str | Path) -> Episode:
    """Read an episode file (``.npz`` or ``.json``, schema ``encircle.episode/1``).

    Parameters
    ----------
    path : str or Path
        The file; ``.json`` is read as JSON, any other suffix as an ``.npz`` archive.

    Returns
    -------
    Episode

    Raises
    ------
    EpisodeFormatError
        A file that cannot be read or is not an episode, another schema, a missing field
        (``cannot read episode 'ep.json': missing field 'pursuers'``; in ``.npz`` a
        missing array or ``meta`` key), or a field of the wrong shape, type or value (one
        line naming the file and the field); also a capture record, distances, hull
        margins or encirclement flags that contradict the file's own positions (recomputed
        as the simulator computes them).
    """
    p = Path(path)
    try:
        if p.suffix == ".json":
            data = json.loads(p.read_text(encoding="utf-8"))
            if not isinstance(data, dict):
                raise EpisodeFormatError(f"{p}: expected a JSON object")
            meta = data
            _check_schema(meta, p)
            require_fields(data, (*_ARRAYS, *_META), p)
            arrays = {k: np.asarray(data[k]) for k in _ARRAYS}
            if "pursuer_velocities" in data:
                arrays["pursuer_velocities"] = np.asarray(data["pursuer_velocities"])
        else:
            with np.load(p, allow_pickle=False) as z:
                require_fields(z.files, ("meta",), p)
                meta = json.loads(str(z["meta"]))
                _check_schema(meta, p)
                require_fields(z.files, _ARRAYS, p)
                require_fields(meta, _META, p)
                arrays = {k: np.asarray(z[k]) for k in _ARRAYS}
                if "pursuer_velocities" in z.files:
                    arrays["pursuer_velocities"] = np.asarray(z["pursuer_velocities"])
    except EpisodeFormatError:
        raise
    except READ_ERRORS as exc:
        raise unreadable(p, exc) from exc
    try:
        scenario = Scenario.from_dict(meta["scenario"], source=f"{p}:scenario")
        N = scenario.n_pursuers
        floats = {
            name: _loaded_floats(arrays[name], name, tail)
            for name, tail in (
                ("pursuers", (N, 2)),
                ("evader", (2,)),
                ("pursuer_inputs", (N, 2)),
                ("evader_inputs", (2,)),
                ("hull_margin", ()),
                ("nearest_distance", ()),
                ("compute_time", ()),
            )
        }
        velocities = arrays.get("pursuer_velocities")
        frames = {k: v.shape[0] for k, v in floats.items() if v.ndim >= 1}
        frames["encircled"] = arrays["encircled"].shape[0] if arrays["encircled"].ndim else 0
        per_frame = {k: n for k, n in frames.items() if k not in _PER_STEP}
        usual = Counter(per_frame.values()).most_common(1)
        if usual and per_frame.get("evader") != usual[0][0]:
            # T is read from the evader: when the evader disagrees with most of the other
            # arrays (it is the truncated one), say which arrays disagree rather than the
            # shape the others would need for its T
            listed = ", ".join(f"{k} {n}" for k, n in per_frame.items())
            raise ValidationError(
                f"the per-frame arrays disagree on the number of frames T + 1 ({listed})"
            )
        episode = Episode(
            scenario=scenario,
            strategy=meta["strategy"],
            evader_policy=meta["evader_policy"],
            seed=meta["seed"],
            encircled=_loaded_bools(arrays["encircled"], "encircled"),
            captured=meta["captured"],
            capture_step=meta["capture_step"],
            solver_failures=meta["solver_failures"],
            info=meta["info"],
            pursuer_velocities=(
                None
                if velocities is None
                else _loaded_floats(velocities, "pursuer_velocities", (N, 2))
            ),
            **floats,
        )
        _check_capture(episode)
        _check_metrics(episode)
        from encircle.metrics import check_roles

        check_roles(episode)  # what the figures, viewer and exporters index pursuers by
        return episode
    except EpisodeFormatError:
        raise
    except (KeyError, TypeError, ValueError, OverflowError) as exc:
        # ValidationError (a ValueError) included: the field's message, with the path
        text = f"missing field {exc}" if isinstance(exc, KeyError) else str(exc)
        raise EpisodeFormatError(f"{p}: malformed episode: {text}") from exc


#: The arrays of an episode file with one row per step (``T``), not per frame (``T + 1``).
_PER_STEP = ("pursuer_inputs", "evader_inputs", "compute_time")


def _check_capture(ep: Episode) -> None:
    """A file's capture record agrees with its distances (where they are finite).

    ``captured`` at ``capture_step`` means the nearest pursuer is within ``r_c`` there and
    at no earlier frame (the simulator's test, ``min ||p^i - e|| <= r_c``); not captured
    means no frame within ``r_c``. Non-finite distances (gaps a viewer shows) are not judged.
    """
    d = ep.nearest_distance
    r = ep.scenario.capture_radius
    end = ep.capture_step if ep.captured else d.shape[0]
    assert end is not None
    early = np.flatnonzero(np.isfinite(d[:end]) & (d[:end] <= r))
    if early.size:
        t = int(early[0])
        raise ValidationError(
            f"capture_step {ep.capture_step!r} (captured={ep.captured}) contradicts "
            f"nearest_distance: {float(d[t])!r} <= r_c = {r!r} already at frame {t}"
        )
    if ep.captured and np.isfinite(d[end]) and not float(d[end]) <= r:
        raise ValidationError(
            f"capture_step {end} contradicts nearest_distance: {float(d[end])!r} > r_c = "
            f"{r!r} at that frame"
        )


def _check_metrics(ep: Episode) -> None:
    """A file's per-frame metrics agree with its positions (where both are finite).

    ``nearest_distance``, ``hull_margin`` and ``encircled`` are recomputed from the stored
    positions as the simulator computes them (:func:`encircle.metrics.step_metrics`) and
    compared frame by frame: a distance within ``1e-9`` of its size, a margin within the
    geometry's tolerance of the frame (:func:`encircle.geometry.geom_tols`, about
    ``1e-9`` of the game's size), and the encirclement flag wherever the recomputed margin
    is clear of the test's threshold by that tolerance (a file of an older version, which
    rounded differently, still loads). A file whose guarantee flag contradicts its own
    positions is refused, naming the first frame. Frames with a non-finite position or
    value (gaps a viewer shows) are not judged.
    """
    from encircle.geometry import geom_tols
    from encircle.metrics import step_metrics

    P, E = ep.pursuers, ep.evader
    frames = np.flatnonzero(np.isfinite(P).all(axis=(1, 2)) & np.isfinite(E).all(axis=1))
    if frames.size == 0 or P.shape[1] == 0:
        return
    with np.errstate(all="ignore"):
        margins, _, nearest = step_metrics(P[frames], E[frames])
        tols = geom_tols(P[frames], E[frames])
    d, h, flag = ep.nearest_distance[frames], ep.hull_margin[frames], ep.encircled[frames]
    clear_in, clear_out = margins >= 0.0, margins < -2.0 * tols
    checks = (  # (field, its stored values, the positions' values, where they contradict)
        (
            "nearest_distance",
            d,
            nearest,
            np.isfinite(d) & ~(np.abs(d - nearest) <= 1e-9 * np.maximum(1.0, nearest)),
        ),
        ("hull_margin", h, margins, np.isfinite(h) & ~(np.abs(h - margins) <= tols)),
        ("encircled", flag, margins, (clear_in & ~flag) | (clear_out & flag)),
    )
    for name, stored, derived, wrong in checks:
        bad = np.flatnonzero(wrong)
        if bad.size:
            k = int(bad[0])
            said = "whose hull margin there is" if name == "encircled" else "which give"
            raise ValidationError(
                f"{name}[{int(frames[k])}] = {stored[k].item()!r} contradicts the positions, "
                f"{said} {float(derived[k])!r}"
            )


def _loaded_floats(raw: NDArray[Any], name: str, tail: tuple[int, ...]) -> NDArray[np.float64]:
    """A float array of a file; an empty one (``[]`` in JSON) gets its trailing shape."""
    if raw.dtype.kind not in "iuf":  # bool, strings, null in JSON, ragged lists
        raise ValidationError(f"{name} must be an array of numbers, got dtype {raw.dtype}")
    arr = np.asarray(raw, dtype=float)
    if arr.size == 0 and arr.ndim == 1:
        arr = arr.reshape(0, *tail)
    return arr


def _loaded_bools(raw: NDArray[Any], name: str) -> NDArray[np.bool_]:
    """A bool array of a file: bools, or the integers 0 and 1."""
    if raw.dtype.kind == "b":
        return raw
    if raw.size == 0:  # ``[]`` in JSON: the shape check names it
        return np.zeros(raw.shape, dtype=bool)
    if raw.dtype.kind in "iu":
        bad = raw[(raw != 0) & (raw != 1)]
        if not bad.size:
            return raw.astype(bool)
        raise ValidationError(
            f"{name} must hold booleans (true/false, or 0/1), got {_short(bad.flat[0].item())}"
        )
    raise ValidationError(f"{name} must be an array of booleans, got dtype {raw.dtype}")


#: What reading an ``.npz`` archive raises on a file that is not one, or a damaged one (a
#: truncated or bit-flipped archive: zip errors, a bad CRC, a broken deflate stream).
READ_ERRORS: tuple[type[BaseException], ...] = (
    OSError,
    ValueError,
    KeyError,
    EOFError,
    OverflowError,
    zipfile.BadZipFile,
    zlib.error,
)


def unreadable(path: Path, exc: BaseException) -> EpisodeFormatError:
    """The one-line error for an episode file that :data:`READ_ERRORS` refused to read."""
    text = str(exc)
    if "pickle" in text:  # NumPy's advice to load it unsafely is not ours to pass on
        text = "not an episode file (no .npz archive of arrays); it is never unpickled"
    return EpisodeFormatError(f"cannot read episode {str(path)!r}: {text}")


def require_fields(present: Collection[str], names: Iterable[str], p: Path) -> None:
    """Refuse an episode file that lacks one of ``names``.

    The names are keys of its JSON object or ``meta``, or arrays of its ``.npz`` archive.

    Parameters
    ----------
    present : collection of str
        The keys (or archive members) the file has.
    names : iterable of str
        The fields required, in the order they are reported.
    p : Path
        The file, named in the message.

    Raises
    ------
    EpisodeFormatError
        ``cannot read episode '<path>': missing field '<name>'``, the first missing
        field named (and the count of the others).
    """
    missing = [name for name in names if name not in present]
    if missing:
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise EpisodeFormatError(
            f"cannot read episode {str(p)!r}: missing field {missing[0]!r}{more}"
        )


def _check_schema(meta: Any, p: Path) -> None:
    schema = meta.get("schema") if isinstance(meta, dict) else None
    if schema != SCHEMA:
        raise EpisodeFormatError(f"{p}: schema {schema!r}, expected {SCHEMA!r}")
