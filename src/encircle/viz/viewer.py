"""An interactive episode viewer: one self-contained HTML file.

:func:`episode_html` turns one or several :class:`~encircle.simulate.Episode` objects of the
same scenario into a single HTML page, and :func:`write_viewer` writes it to disk. The page
needs no network and no server: the episodes are embedded as JSON, the script and the
style sheet are embedded too (``assets/viewer.js`` and ``assets/viewer.css`` beside this
module, hand-written), and a ``Content-Security-Policy`` meta tag forbids every fetch, so
the file opens from an e-mail attachment exactly as it was written.

What the page shows
-------------------
One panel per episode, side by side (one column on a phone), all driven by one time slider:
play/pause, speed (steps per second), step keys (``Left``/``Right``, with ``Shift`` ten
steps, ``Home``/``End``, ``Space`` to play or pause). An episode shorter than the longest
one holds its last frame. Layers, each with a labelled toggle:

* **sectors held**: the rays ``phi_m = theta_bar + sum_{l<m} theta_l`` of the partition
  the guardians are held in at the step shown: ``info["partitions"]`` (egp-tmpc's log:
  the partition of ``t = 0``, then each re-partition from the step it was adopted at),
  else ``info["partition"]`` (its centred boundaries), else the EGP's, ``info["egp"]``
  (Definition 3); evader-centred frame, so the sectors move with the evader; each sector
  tinted in its own colour;
* **guardians' polygon**: the polygon through ``info["guardians"]`` in sector order;
* **pursuers' hull**: the convex hull of all pursuers (Definition 1);
* **tube: tightened sector** and **tube: nominal plan** (see the data contract below;
  the toggles are disabled when no episode carries the data);
* **capture circle** of radius ``r_c`` around the evader (Definition 2);
* **trails** and **move arrows** (the inputs ``u(t)``, drawn from ``p(t)`` and scaled by
  the factor the legend states, so that a full-speed move is 8 % of the arena).

Hovering (or focusing) a pursuer shows its role (guardian of sector ``m``, chaser, or plain
pursuer for strategies without roles), its input at the shown step and its tube status.
Under each arena, the hull margin ``episode.hull_margin`` and the distance to capture
``episode.nearest_distance - r_c`` are plotted against the step, with a cursor that follows
the slider.

Rounding (to keep the file small)
---------------------------------
Lengths (positions, margins, distances, tube geometry) are rounded to the decimal quantum
``10**floor(log10(span / 1000))``, where ``span`` is the side of the (square) arena, i.e.
to at most 1/1000 of the arena: below a pixel on any screen. Inputs are rounded to
``10**floor(log10(speed / 1000))`` with ``speed`` the larger of the two speed limits, and
sector angles to ``1e-6`` rad. A paper-length episode (69 steps, 5 pursuers) makes a page of
about 30 kB. Non-finite values become JSON ``null`` (drawn as gaps).

Data contract for the tube layers
---------------------------------
Today's episodes carry no tube geometry; these layers appear as soon as the data is there
and everything else works without it. All keys are optional and read with ``.get`` /
``getattr``; sectors are indexed ``m = 0 .. M-1`` in the order of ``info["egp"]["pursuers"]``
(= ``info["guardians"]``), and every vector is in the evader-centred frame ``x = p - e``.

``episode.info["tube"]`` (a mapping) may hold

* ``"halfplanes"``: a list of ``M`` entries, one per sector, each ``{"A": [[a0, a1], ...],
  "b": [b0, ...]}`` (or an ``(A, b)`` pair): the tightened state set
  ``X_bar_m = {x : A x <= b}`` of the sector's guardian (Sec. IV-B-2, as
  :meth:`encircle.SectorTube.tightened_state_set` returns it). The viewer clips it to a
  box of three arena sides around the evader and draws the polygon.
* ``"nominal"``: an array of shape ``(T, M, K+1, 2)``: the nominal plan ``z_0 .. z_K`` of
  each guardian at each step (also read from an attribute ``episode.tube_nominal``, which
  takes precedence), drawn as a polyline with its first point ``z_0`` marked; or an array
  of shape ``(T, M, 2)``, the layout egp-tmpc's double-integrator guardians record
  (:mod:`encircle.strategies.egp_tmpc_di`): the nominal position ``z_0`` of each guardian
  at each step, in the *world* frame, columns in increasing pursuer index. The viewer
  moves it to the evader-centred frame (``z_0 - e(t)``), puts it in sector order (by
  ``info["guardians"]``) and draws the marker ``z_0`` alone, as a plan of one point
  (``plan_points = 1``): that strategy does not record the rest of the plan.
* ``"status"``: an array of shape ``(T, M)`` of strings, e.g. the
  :class:`~encircle.tube.TubeStep` ``source`` (``"qp"``, ``"shifted"``, ``"held"``), shown
  on hover (also read from an attribute ``episode.tube_status``, which takes precedence).

Malformed tube data (wrong shapes) raises :class:`~encircle.errors.ValidationError` naming
the key; missing data only disables the toggle.

Embedded JSON (``<script type="application/json" id="encircle-data">``, schema
``encircle.viewer/1``): ``decimals`` (``length``, ``input``), ``bounds`` ``[xmin, ymin,
xmax, ymax]``, ``scenario`` (``name``, ``n_pursuers``, ``capture_radius``, speeds, ``norm``),
and ``episodes``, each with its ``strategy``, ``evader_policy``, ``seed`` (a decimal
string, or ``null``: JavaScript numbers hold integers exactly only up to ``2**53``, and a
sweep's seeds are 63-bit), its own ``capture_radius`` (the circle and the distance to
capture use it) and flat row-major arrays ``pursuers`` (``(T+1)*N*2``), ``evader``
(``(T+1)*2``), ``pursuer_inputs`` (``T*N*2``), ``evader_inputs`` (``T*2``),
``hull_margin`` and ``distance_to_capture`` (``T+1``), ``encircled`` (0/1), plus ``egp``,
``guardians``, ``chasers`` and ``tube`` (``sectors``: flat polygons; ``nominal``: flat
``T*M*(K+1)*2`` with ``plan_points = K+1``; ``status``: flat ``T*M``), each ``null`` when
absent. The page exposes ``window.encircleViewer`` (``state()``, ``setStep(k)``,
``setLayer(name, on)``, ``play()``, ``pause()``) for scripting and tests.
"""

from __future__ import annotations

import html
import json
import math
import re
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from encircle.errors import ValidationError
from encircle.viz.partitions import held_partitions

if TYPE_CHECKING:
    from encircle.episode import Episode

__all__ = ["VIEWER_SCHEMA", "viewer_data", "episode_html", "write_viewer"]

#: Schema name of the JSON embedded in the page.
VIEWER_SCHEMA = "encircle.viewer/1"

#: Fraction of the arena's side by which the arena box extends past the recorded positions
#: (and at least ``r_c``), so that agents and the capture circle are never cut at the edge.
_PAD_FRACTION = 0.05

#: Coordinates are rounded to a decimal quantum no larger than 1/_RESOLUTION of the scale
#: (the arena side for lengths, the larger speed limit for inputs).
_RESOLUTION = 1000.0

#: Decimals of the sector angles (radians): 1e-6 rad moves a ray's far end by less than
#: 1e-5 arena sides.
_ANGLE_DECIMALS = 6

#: The tightened sectors are clipped to a square of this many arena sides around the
#: evader, so that they cover the visible arena wherever the evader is.
_TUBE_CLIP_SIDES = 3.0

#: Relative tolerance of the "same scenario" check on the initial positions (positions
#: that went through a JSON or ``.npz`` round trip are bit-identical; this only absorbs
#: a hand-edited file's last digit).
_SAME_START_RTOL = 1e-9


# -- validation ---------------------------------------------------------------------------
_EPISODE_FIELDS = ("scenario", "pursuers", "evader", "pursuer_inputs", "hull_margin", "info")


def _is_episode(obj: Any) -> bool:
    """Whether ``obj`` has the fields of an :class:`~encircle.episode.Episode`."""
    return all(hasattr(obj, name) for name in _EPISODE_FIELDS) and not isinstance(obj, type)


def _episodes(episodes: Episode | Sequence[Episode]) -> list[Episode]:
    """Validate the input: a non-empty list of episodes of one scenario."""
    # duck-typed (no runtime import of encircle.episode: Episode.to_html imports this module)
    if _is_episode(episodes):
        items: list[Any] = [episodes]
    elif isinstance(episodes, (str, bytes, Path)) or not isinstance(episodes, Sequence):
        raise ValidationError(
            f"episodes must be an Episode or a sequence of Episodes, got {type(episodes).__name__}"
        )
    else:
        items = list(episodes)
    if not items:
        raise ValidationError("episodes must not be empty, got an empty sequence")
    for k, ep in enumerate(items):
        if not _is_episode(ep):
            raise ValidationError(f"episodes[{k}] must be an Episode, got {type(ep).__name__}")
    first = items[0]
    n = int(first.pursuers.shape[1])
    p0 = np.asarray(first.pursuers[0], dtype=float)
    e0 = np.asarray(first.evader[0], dtype=float)
    scale = max(1.0, float(np.max(np.abs(np.vstack([p0, e0[None]])))))
    for k, ep in enumerate(items[1:], start=1):
        nk = int(ep.pursuers.shape[1])
        if nk != n:
            raise ValidationError(
                f"episodes[{k}] has {nk} pursuers, episodes[0] has {n}: "
                "a viewer shows episodes of one scenario"
            )
        start = np.vstack([ep.pursuers[0], ep.evader[0][None]])
        ref = np.vstack([p0, e0[None]])
        if not np.allclose(start, ref, rtol=0.0, atol=_SAME_START_RTOL * scale):
            raise ValidationError(
                f"episodes[{k}] starts at pursuers={np.asarray(ep.pursuers[0]).tolist()}, "
                f"evader={np.asarray(ep.evader[0]).tolist()}, episodes[0] at "
                f"pursuers={p0.tolist()}, evader={e0.tolist()}: "
                "a viewer shows episodes of one scenario"
            )
    return items


# -- rounding -----------------------------------------------------------------------------
def _decimals(scale: float) -> int:
    """Decimals of the quantum ``10**floor(log10(scale / _RESOLUTION))``."""
    if not (math.isfinite(scale) and scale > 0.0):
        return 3
    return -math.floor(math.log10(scale / _RESOLUTION))


def _flat(values: Any, decimals: int) -> list[Any]:
    """Round and flatten to a JSON list; non-finite values become ``None``."""
    arr = np.asarray(values, dtype=float).reshape(-1)
    rounded = np.round(arr, decimals) + 0.0  # + 0.0 turns -0.0 into 0.0
    finite = np.isfinite(rounded)
    if decimals <= 0:
        out: list[Any] = [int(v) if ok else None for v, ok in zip(rounded, finite, strict=True)]
    else:
        out = [float(v) if ok else None for v, ok in zip(rounded, finite, strict=True)]
    return out


# -- tube geometry (data contract, see the module docstring) ------------------------------
def _clip_halfplanes(
    A: NDArray[np.float64], b: NDArray[np.float64], half: float
) -> NDArray[np.float64]:
    """Polygon ``{x : A x <= b}`` intersected with the square ``|x|_inf <= half``.

    Sutherland-Hodgman clipping of the square by each half-plane in turn; returns the
    vertices counter-clockwise (possibly none, for an empty intersection).
    """
    poly = [(-half, -half), (half, -half), (half, half), (-half, half)]
    for (a0, a1), bi in zip(A.tolist(), b.tolist(), strict=True):
        if not poly:
            break
        out: list[tuple[float, float]] = []
        for k, cur in enumerate(poly):
            prev = poly[k - 1]
            fc = a0 * cur[0] + a1 * cur[1] - bi
            fp = a0 * prev[0] + a1 * prev[1] - bi
            if (fc <= 0.0) != (fp <= 0.0):
                s = fp / (fp - fc)
                out.append((prev[0] + s * (cur[0] - prev[0]), prev[1] + s * (cur[1] - prev[1])))
            if fc <= 0.0:
                out.append(cur)
        poly = out
    return np.array(poly, dtype=float).reshape(-1, 2)


def _halfplane_entry(entry: Any, m: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    field = f'info["tube"]["halfplanes"][{m}]'
    if isinstance(entry, Mapping):
        A_raw, b_raw = entry.get("A"), entry.get("b")
    elif isinstance(entry, Sequence) and len(entry) == 2:
        A_raw, b_raw = entry[0], entry[1]
    else:
        raise ValidationError(
            f"{field} must be {{'A': ..., 'b': ...}} or (A, b), got {entry!r:.80}"
        )
    try:
        A = np.asarray(A_raw, dtype=float)
        b = np.asarray(b_raw, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"{field} must hold numbers, got {entry!r:.80}") from exc
    if A.ndim != 2 or A.shape[1] != 2 or A.shape[0] != b.shape[0] or A.shape[0] == 0:
        raise ValidationError(
            f"{field}: A must have shape (k, 2) and b shape (k,), got {A.shape} and {b.shape}"
        )
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
        raise ValidationError(f"{field} must be finite, got {entry!r:.80}")
    return A, b


def _per_step(
    episode: Episode,
    attr: str,
    key: str,
    tube: Mapping[str, Any],
    shape: tuple[int, ...],
    label: str,
) -> NDArray[Any] | None:
    """An optional per-step tube array, attribute first, then ``info["tube"][key]``."""
    raw = getattr(episode, attr, None)
    name = f"episode.{attr}"
    if raw is None:
        raw = tube.get(key)
        name = f'info["tube"]["{key}"]'
    if raw is None:
        return None
    arr = np.asarray(raw, dtype=object if key == "status" else float)
    ok = arr.ndim == len(shape) and all(
        want < 0 or got == want for got, want in zip(arr.shape, shape, strict=True)
    )
    if not ok:
        want = "(" + ", ".join("*" if w < 0 else str(w) for w in shape) + ")"
        raise ValidationError(f"{name} must have shape {label} = {want}, got {arr.shape}")
    return arr


def _nominal_plans(
    episode: Episode,
    tube: Mapping[str, Any],
    sectors: int,
    guardians: Sequence[int] | None,
) -> NDArray[np.float64] | None:
    """The nominal plans ``(T, M, K+1, 2)``, evader-centred, in sector order (or None).

    Read from ``episode.tube_nominal``, else ``info["tube"]["nominal"]``, in either layout
    of the module docstring: plans ``(T, M, K+1, 2)`` as they are, or the nominal
    positions ``(T, M, 2)`` of egp-tmpc's double-integrator guardians (world frame,
    columns in increasing pursuer index), moved to the evader-centred frame
    (``z_0 - e(t)``), put in sector order and returned as plans of one point
    (``K + 1 = 1``).

    Raises
    ------
    ValidationError
        If the data fits neither layout (or, for ``(T, M, 2)``, the guardians of the
        sectors are not known).
    """
    raw = getattr(episode, "tube_nominal", None)
    name = "episode.tube_nominal"
    if raw is None:
        raw = tube.get("nominal")
        name = 'info["tube"]["nominal"]'
    if raw is None:
        return None
    T = episode.steps
    expected = (
        f"{name} must have shape (T, M, K+1, 2) = ({T}, {sectors}, *, 2) (plans, "
        f"evader-centred) or (T, M, 2) = ({T}, {sectors}, 2) (nominal positions, world frame)"
    )
    try:
        arr = np.asarray(raw, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"{expected}, got {raw!r:.80}") from exc
    if arr.ndim == 4 and arr.shape[:2] == (T, sectors) and arr.shape[3] == 2:
        return arr
    if arr.ndim == 3 and arr.shape == (T, sectors, 2):
        order = sorted(int(g) for g in guardians or [])
        if len(order) != sectors or len(set(order)) != sectors:
            raise ValidationError(
                f"{name} of shape (T, M, 2) needs the M = {sectors} guardians of the sectors "
                f'(info["guardians"]) to order its columns, got {guardians!r:.80}'
            )
        cols = [order.index(int(g)) for g in guardians or []]
        evader: NDArray[np.float64] = np.asarray(episode.evader, dtype=float)[:T]
        rel: NDArray[np.float64] = arr[:, cols, :] - evader[:, None, :]
        return rel[:, :, None, :]
    raise ValidationError(f"{expected}, got {arr.shape}")


def _tube_payload(
    episode: Episode,
    sectors: int,
    guardians: Sequence[int] | None,
    length_dec: int,
    half: float,
) -> dict[str, Any] | None:
    raw = episode.info.get("tube") if isinstance(episode.info, Mapping) else None
    tube: Mapping[str, Any] = raw if isinstance(raw, Mapping) else {}
    out: dict[str, Any] = {"sectors": None, "nominal": None, "plan_points": 0, "status": None}
    halfplanes = tube.get("halfplanes")
    if halfplanes is not None:
        if not isinstance(halfplanes, Sequence) or len(halfplanes) != sectors:
            got = len(halfplanes) if isinstance(halfplanes, Sequence) else type(halfplanes)
            raise ValidationError(
                f'info["tube"]["halfplanes"] must have one entry per sector ({sectors}), got {got}'
            )
        polys = []
        for m, entry in enumerate(halfplanes):
            A, b = _halfplane_entry(entry, m)
            polys.append(_flat(_clip_halfplanes(A, b, half), length_dec))
        out["sectors"] = polys
    nominal = _nominal_plans(episode, tube, sectors, guardians)
    if nominal is not None:
        out["nominal"] = _flat(nominal, length_dec)
        out["plan_points"] = int(nominal.shape[2])
    T = episode.steps
    status = _per_step(episode, "tube_status", "status", tube, (T, sectors), "(T, M)")
    if status is not None:
        out["status"] = [str(s) for s in status.reshape(-1).tolist()]
    if out["sectors"] is None and out["nominal"] is None and out["status"] is None:
        return None
    return out


# -- payload ------------------------------------------------------------------------------
def _bounds(items: list[Episode], capture_radius: float) -> list[float]:
    pts = np.vstack(
        [np.vstack([np.asarray(ep.pursuers).reshape(-1, 2), ep.evader]) for ep in items]
    )
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2.0
    side = float(max(hi - lo))
    side = max(side, 2.0 * capture_radius, 1e-9)
    side += 2.0 * max(_PAD_FRACTION * side, capture_radius)
    return [
        float(centre[0] - side / 2),
        float(centre[1] - side / 2),
        float(centre[0] + side / 2),
        float(centre[1] + side / 2),
    ]


def _egp_payload(info: Mapping[str, Any]) -> dict[str, Any] | None:
    egp = info.get("egp")
    if not isinstance(egp, Mapping) or not egp.get("exists", True):
        return None
    # the partition the guardians actually hold (egp-tmpc's centred boundaries), else the EGP
    used = info.get("partition")
    source = used if isinstance(used, Mapping) else egp
    start, widths = source.get("start"), source.get("widths")
    if start is None or widths is None:
        return None
    w = np.asarray(widths, dtype=float).reshape(-1)
    if w.size == 0 or not (math.isfinite(float(start)) and np.all(np.isfinite(w))):
        return None
    pursuers = [int(i) for i in info.get("guardians", egp.get("pursuers", []))]
    return {
        "start": round(float(start), _ANGLE_DECIMALS),
        "widths": [round(float(x), _ANGLE_DECIMALS) for x in w],
        "pursuers": pursuers,
        "partitions": _partitions_payload(info, w.size),
    }


def _partitions_payload(info: Mapping[str, Any], M: int) -> list[dict[str, Any]] | None:
    """egp-tmpc's partitions in force, ``[{t, start, widths}, ...]``, or None.

    ``info["partitions"]`` lists the partition of ``t = 0`` (with ``t = -1``) and each
    re-partition with the step it was adopted at (in force from that step on). None when
    it has fewer than two usable entries (the one partition of :func:`_egp_payload` is
    drawn then); entries that are not finite ``M``-sector partitions are skipped.
    """
    held = held_partitions(info, M)
    if len(held) < 2:
        return None
    return [
        {
            "t": t,
            "start": round(start, _ANGLE_DECIMALS),
            "widths": [round(float(x), _ANGLE_DECIMALS) for x in w],
        }
        for t, start, w in held
    ]


def _index_list(value: Any) -> list[int] | None:
    if value is None:
        return None
    try:
        return [int(i) for i in value]
    except (TypeError, ValueError):
        return None


def _episode_payload(ep: Episode, length_dec: int, input_dec: int, half: float) -> dict[str, Any]:
    info: Mapping[str, Any] = ep.info if isinstance(ep.info, Mapping) else {}
    egp = _egp_payload(info)
    guardians = _index_list(info.get("guardians"))
    if guardians is None and egp is not None:
        guardians = list(egp["pursuers"])
    sectors = len(egp["widths"]) if egp is not None else len(guardians or [])
    first_violation = ep.first_violation
    r_c = float(ep.scenario.capture_radius)
    return {
        "strategy": str(ep.strategy),
        "evader_policy": str(ep.evader_policy),
        # as text: JavaScript numbers hold integers exactly only up to 2**53, and a sweep's
        # seeds are 63-bit (a number would show another seed than the one to replay)
        "seed": None if ep.seed is None else str(ep.seed),
        "steps": ep.steps,
        "capture_radius": r_c,
        "captured": bool(ep.captured),
        "capture_step": ep.capture_step,
        "encirclement_kept": bool(ep.encirclement_kept),
        "first_violation": first_violation,
        "pursuers": _flat(ep.pursuers, length_dec),
        "evader": _flat(ep.evader, length_dec),
        "pursuer_inputs": _flat(ep.pursuer_inputs, input_dec),
        "evader_inputs": _flat(ep.evader_inputs, input_dec),
        "hull_margin": _flat(ep.hull_margin, length_dec),
        "distance_to_capture": _flat(np.asarray(ep.nearest_distance) - r_c, length_dec),
        "encircled": [1 if bool(v) else 0 for v in np.asarray(ep.encircled).tolist()],
        "egp": egp,
        "guardians": guardians,
        "chasers": _index_list(info.get("chasers")),
        "tube": _tube_payload(ep, sectors, guardians, length_dec, half) if sectors else None,
        **_handovers_payload(info),
    }


def _handovers_payload(info: Mapping[str, Any]) -> dict[str, Any]:
    """``{"handovers": [[t, sector, from, to], ...]}`` of ``guardian_rule="farthest"``, or {}.

    The viewer draws the guardians' polygon and the roles of each frame from
    ``guardians`` (those of ``t = 0``) and these (:func:`encircle.metrics.guardians_by_frame`).
    """
    rows = []
    for h in info.get("handovers") or []:
        try:
            rows.append([int(h["t"]), int(h["sector"]), int(h["from"]), int(h["to"])])
        except (KeyError, TypeError, ValueError):
            return {}  # not the strategy's log: no roles that change
    return {"handovers": rows} if rows else {}


def viewer_data(episodes: Episode | Sequence[Episode]) -> dict[str, Any]:
    """The JSON document embedded in the viewer page (schema ``encircle.viewer/1``).

    Parameters
    ----------
    episodes : Episode or sequence of Episode
        Episodes of one scenario (same number of pursuers and same positions at ``t = 0``).

    Returns
    -------
    dict
        Plain-Python data (lists, floats rounded as the module docstring states).

    Raises
    ------
    ValidationError
        If ``episodes`` is empty, holds something that is not an Episode, or mixes
        scenarios; or if tube data of the data contract has the wrong shape.
    """
    items = _episodes(episodes)
    sc = items[0].scenario
    r_c = float(sc.capture_radius)
    bounds = _bounds(items, max(float(ep.scenario.capture_radius) for ep in items))
    side = bounds[2] - bounds[0]
    length_dec = _decimals(side)
    input_dec = _decimals(max(float(sc.pursuer_speed), float(sc.evader_speed)))
    half = _TUBE_CLIP_SIDES * side / 2.0
    return {
        "schema": VIEWER_SCHEMA,
        "decimals": {"length": length_dec, "input": input_dec},
        "bounds": _flat(bounds, length_dec),
        "scenario": {
            "name": str(sc.name),
            "n_pursuers": int(items[0].pursuers.shape[1]),
            "capture_radius": r_c,
            "pursuer_speed": float(sc.pursuer_speed),
            "evader_speed": float(sc.evader_speed),
            "norm": str(sc.norm),
        },
        "episodes": [_episode_payload(ep, length_dec, input_dec, half) for ep in items],
    }


# -- page ---------------------------------------------------------------------------------
def _asset(name: str) -> str:
    return (resources.files("encircle.viz") / "assets" / name).read_text(encoding="utf-8")


def _script_json(data: Mapping[str, Any]) -> str:
    """JSON safe inside a ``<script>`` element (no ``<``, ``>`` or ``&`` left literal)."""
    text = json.dumps(data, separators=(",", ":"), allow_nan=False, ensure_ascii=True)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


#: Slots of ``assets/viewer.html``.
_SLOT = re.compile(r"%(CSP|TITLE|STYLE|SCRIPT|DATA)%")

#: No fetch of any kind: the page is data, inline script and inline style only.
_CSP = (
    "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; "
    "img-src data:; base-uri 'none'; form-action 'none'"
)


def episode_html(episodes: Episode | Sequence[Episode], *, title: str | None = None) -> str:
    """One self-contained HTML page showing ``episodes`` side by side.

    Parameters
    ----------
    episodes : Episode or sequence of Episode
        Episodes of one scenario, e.g. egp-tmpc, voronoi and direct-charge against the same
        evader. They play in sync; a shorter one holds its last frame.
    title : str, optional
        Page title; by default ``"<scenario>: <strategy> vs <evader>, ..."``.

    Returns
    -------
    str
        The page. It loads nothing (no network, no server): data, script and style are
        embedded. The same episodes give the same text, byte for byte.

    Raises
    ------
    ValidationError
        As :func:`viewer_data`.
    """
    data = viewer_data(episodes)
    if title is None:
        runs = ", ".join(f"{e['strategy']} vs {e['evader_policy']}" for e in data["episodes"])
        title = f"{data['scenario']['name']}: {runs}"
    elif not isinstance(title, str):
        raise ValidationError(f"title must be a string, got {title!r:.80}")
    fills = {
        "CSP": html.escape(_CSP, quote=True),
        "TITLE": html.escape(title),
        "STYLE": _asset("viewer.css"),
        "SCRIPT": _asset("viewer.js"),
        "DATA": _script_json(data),
    }
    # one pass over the template only: nothing inserted is scanned again
    return _SLOT.sub(lambda m: fills[m.group(1)], _asset("viewer.html"))


def write_viewer(
    episodes: Episode | Sequence[Episode], out: str | Path, *, title: str | None = None
) -> Path:
    """Write the viewer page of ``episodes`` to ``out`` (UTF-8); returns the path.

    Parameters
    ----------
    episodes : Episode or sequence of Episode
        As :func:`episode_html`.
    out : str or Path
        The file to write (conventionally ``*.html``); missing parent folders are created.
    title : str, optional
        As :func:`episode_html`.

    Returns
    -------
    Path
        ``out``.
    """
    path = Path(out)
    text = episode_html(episodes, title=title)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path
