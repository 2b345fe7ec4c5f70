"""The built-in evaders for many episodes at once, bit for bit the scalar ones.

Each class here plays one registered evader (:data:`encircle.EVADERS`) in every episode
of a batch: :meth:`BatchEvader.act` takes the true positions of the active episodes,
``E (n, 2)`` and ``P (n, N, 2)``, and returns their inputs ``(n, 2)``, each row equal, bit
for bit, to what the scalar evader returns for that episode's observation (the tests check
every one against it). The operations are the scalar evader's, in the same order, on
arrays: the same NumPy functions on the same values (``arctan2``, ``hypot``, sorting,
``argmax`` with the first index on ties), row-wise sums over the same number of terms
(NumPy's row-wise sum of a contiguous block adds in the same order as its sum of one
row), and :func:`math.cos` / :func:`math.sin` per element where the scalar code calls them
on floats.

Vectorised: ``straight``, ``flee-nearest``, ``widest-gap``, ``random``, ``repulsion``,
``zigzag``, ``max-min``, ``voronoi-centroid`` and ``voronoi-vertex`` (the last two on the
batched Voronoi cell of :mod:`encircle.batch.cells`). Every other evader, the searching
ones (``lookahead``, ``dominance``) and any user-registered name, runs per episode through
its own scalar instance (:class:`ScalarEvaders`), which is exact by construction; with
compiled kernels (:mod:`encircle.kernels`), ``dominance`` solves every running episode in
one kernel call instead (:class:`_Dominance`, the same bits).

The random evader draws each episode's inputs from that episode's generator in blocks
(:data:`RANDOM_BLOCK` steps per call); a block call of :meth:`numpy.random.Generator.
uniform` or ``integers`` yields the same values, in the same order, as that many calls
of one step each (tested), so the episode sees the same sequence as under
:func:`encircle.simulate`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle import capture_bound as _capture_bound
from encircle import kernels
from encircle._validate import _short
from encircle.batch import _sets
from encircle.batch._common import (
    HEADING_SNAP,
    TWO_PI,
    EpisodeConstants,
    observation,
    unit_headings,
)
from encircle.batch.cells import BatchCells, evader_cells
from encircle.errors import ValidationError
from encircle.evaders import Straight, make_evader
from encircle.evaders.dominance import DominanceEvader
from encircle.game import numeric_array
from encircle.observation import Observation
from encircle.scenario import Limits, Scenario

__all__ = [
    "BatchEvader",
    "ScalarEvaders",
    "VECTORISED_EVADERS",
    "RANDOM_BLOCK",
    "make_batch_evader",
]

F64 = NDArray[np.float64]

#: Steps of random inputs drawn per generator call (see the module docstring).
RANDOM_BLOCK = 64

#: Repulsion's "the pushes cancel" threshold (``_CANCEL_RTOL`` of the scalar evader).
_CANCEL_RTOL = 1e-12


def _policy_name(policy: Any) -> str:
    name = getattr(policy, "name", None)
    if isinstance(name, str):
        return name
    return str(getattr(policy, "__name__", type(policy).__name__))


class BatchEvader(ABC):
    """One evader kind played in every episode of a batch.

    Parameters
    ----------
    prototype : object
        A scalar instance built from the name and options (validates them; its options
        are read from it).
    constants : EpisodeConstants
        The episodes' input sets.
    """

    #: Whether :meth:`reset` keeps or draws from its generator (see
    #: :attr:`encircle.batch.strategies.BatchStrategy.uses_rng`).
    uses_rng: bool = True

    #: Whether :meth:`reset` reads nothing but the episode's index and its constants (not
    #: its observation, limits or generator) and raises nothing: the engine then starts
    #: all such episodes with one :meth:`reset_plain` call (see
    #: :attr:`encircle.batch.strategies.BatchStrategy.plain_reset`).
    plain_reset: bool = False

    def __init__(self, prototype: Any, constants: EpisodeConstants) -> None:
        self.prototype = prototype
        self.name = _policy_name(prototype)
        self.c = constants
        self.B = len(constants.scenarios)

    def reset(self, b: int, obs: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Start episode ``b`` (default: nothing to remember)."""
        return None

    def reset_plain(self, rows: NDArray[np.intp]) -> None:
        """:meth:`reset` of the episodes ``rows`` at once (default: nothing to remember)."""
        return None

    @abstractmethod
    def act(self, t: NDArray[np.intp], idx: NDArray[np.intp], E: F64, P: F64) -> F64:
        """Inputs ``(n, 2)`` of the episodes ``idx`` at their steps ``t`` (true positions)."""

    def info(self, b: int) -> dict[str, Any]:
        """Facts about episode ``b`` (none for the built-in evaders)."""
        return {}


class ScalarEvaders(BatchEvader):
    """Any evader, played per episode by its own scalar instance (exact by construction)."""

    def __init__(
        self, prototype: Any, constants: EpisodeConstants, spec: Any, options: dict[str, Any]
    ) -> None:
        super().__init__(prototype, constants)
        self._policies: list[Any] = [None] * self.B
        self._spec, self._options = spec, options

    def reset(self, b: int, obs: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Build episode ``b``'s evader and reset it if it has a ``reset``."""
        pol = make_evader(self._spec, **self._options)
        reset = getattr(pol, "reset", None)
        if callable(reset):
            reset(obs, limits, rng)
        self._policies[b] = pol

    def act(self, t: NDArray[np.intp], idx: NDArray[np.intp], E: F64, P: F64) -> F64:
        """Each episode's evader on its own observation."""
        out = np.empty((idx.size, 2))
        for r, b in enumerate(idx.tolist()):
            out[r] = self._one(b, int(t[r]), E[r], P[r])
        return out

    def _one(self, b: int, t: int, e: F64, p: F64) -> F64:
        """Episode ``b``'s evader on its observation at step ``t`` (its input, checked)."""
        u = self._policies[b](observation(t, e, p))
        arr = numeric_array(u, f"evader {self.name!r} returned")
        if arr.shape != (2,):
            raise ValidationError(
                f"evader {self.name!r} returned an input of shape {arr.shape}, need (2,): "
                f"{_short(u, 200)}"
            )
        return arr

    def info(self, b: int) -> dict[str, Any]:
        """The scalar evader's ``info()`` if it has one."""
        pol = self._policies[b]
        info = getattr(pol, "info", None)
        return dict(info()) if callable(info) else {}


class _Dominance(ScalarEvaders):
    """``dominance``: with compiled kernels, every running episode's solve in one call.

    When :func:`encircle.kernels.enabled` at :meth:`act`, the episodes' per-step solves
    (:func:`~encircle.capture_bound.capture_time_bound_at` from the true positions, with
    each episode's previous escape as the hint) run in one call of the compiled kernel
    ``encircle._kernels.capture.solve_many``; its answers are those of
    ``capture_bound._solve_compiled``, bit for bit, so the input, the new hint and the
    bound are the scalar :class:`~encircle.evaders.DominanceEvader`'s. The episodes the
    kernel hands back (captured at the start, speed 0, masked box reach times) and those
    whose limits it does not take (a zero evader speed, scalars that are not plain
    floats, limits the solve rejects) are played by their own scalar instance that step,
    with the same hint; so is every episode when the kernels are off.

    The hints live here (``_has_hint``, ``_hint``) and are handed to the scalar instance
    around each of its calls; :meth:`last_bound` gives an episode's latest bound.
    """

    def __init__(
        self, prototype: Any, constants: EpisodeConstants, spec: Any, options: dict[str, Any]
    ) -> None:
        super().__init__(prototype, constants, spec, options)
        B = self.B
        self._horizon = int(prototype.horizon)
        self._iters = int(prototype.refine_iters)
        self._up, self._ue, self._rc = np.zeros(B), np.zeros(B), np.zeros(B)
        self._disk = np.zeros(B, dtype=bool)
        self._ok = np.zeros(B, dtype=bool)  # the kernel takes this episode's limits
        self._norm: list[Any] = ["inf"] * B
        self._has_hint = np.zeros(B, dtype=bool)
        self._hint = np.zeros((B, 2))
        # the latest kernel answer per episode (last_bound), valid where _from_kernel
        self._from_kernel = np.zeros(B, dtype=bool)
        self._k: dict[str, NDArray[Any]] = {}
        self._e = np.zeros((B, 2))

    def reset(self, b: int, obs: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Build episode ``b``'s scalar evader; keep its limits; forget its escape."""
        super().reset(b, obs, limits, rng)
        U, W = limits.pursuer, limits.evader
        # the pursuers' reach per step, input noise included, as the scalar evader's
        # capture_time_bound_at gives them (the same float: u_p + 0.0 without noise)
        up = _capture_bound.pursuer_reach(U.radius, limits.input_noise)
        ue, rc = W.radius, limits.capture_radius
        self._ok[b] = (
            type(up) is float
            and type(ue) is float
            and type(rc) is float
            and U.norm == W.norm
            and W.norm in ("inf", "2")
            and up > 0.0
            and rc > 0.0
            and ue != 0.0
        )
        if self._ok[b]:
            self._up[b], self._ue[b], self._rc[b] = up, ue, rc
            self._disk[b] = W.norm == "2"
            self._norm[b] = W.norm
        self._has_hint[b] = False
        self._hint[b] = 0.0
        self._from_kernel[b] = False

    def act(self, t: NDArray[np.intp], idx: NDArray[np.intp], E: F64, P: F64) -> F64:
        """The escapes of the episodes ``idx`` (one kernel call; the rest per episode)."""
        out = np.zeros((idx.size, 2))
        if kernels.enabled():
            ok = self._ok[idx] & np.isfinite(E).all(axis=1) & np.isfinite(P).all(axis=(1, 2))
            rows = np.flatnonzero(ok)
        else:
            ok = np.zeros(idx.size, dtype=bool)
            rows = np.zeros(0, dtype=np.intp)
        if rows.size:
            kb = idx[rows]
            D = P[rows] - E[rows][:, None, :]  # P - e per episode, elementwise
            n = rows.size
            status, steps, w, bind, clear, reach, reached, tolv, tests = (
                _capture_bound._solve_many_compiled(
                    D,
                    self._up[kb],
                    self._ue[kb],
                    self._rc[kb],
                    self._disk[kb],
                    np.full(n, self._horizon, dtype=np.int64),
                    self._has_hint[kb],
                    self._hint[kb],
                    np.full(n, self._iters, dtype=np.int64),
                )
            )
            good = status == 0
            g, gk = rows[good], kb[good]
            wg = w[good]
            out[g] = wg  # np.array(bound.direction): steps >= 1 on status 0
            self._hint[gk] = wg
            self._has_hint[gk] = True
            self._from_kernel[gk] = True
            self._e[gk] = E[g]
            k = self._k
            if not k:
                B = self.B
                k["steps"] = np.zeros(B, dtype=np.int64)
                k["bind"] = np.zeros((B, bind.shape[1]), dtype=np.int8)
                k["reached"] = np.zeros(B, dtype=bool)
                k["tests"] = np.zeros(B, dtype=np.int64)
                for name in ("clear", "reach", "tol"):
                    k[name] = np.zeros(B)
            k["steps"][gk] = steps[good]
            k["bind"][gk] = bind[good]
            k["clear"][gk] = clear[good]
            k["reach"][gk] = reach[good]
            k["reached"][gk] = reached[good]
            k["tol"][gk] = tolv[good]
            k["tests"][gk] = tests[good]
            ok[rows[~good]] = False
        for r in np.flatnonzero(~ok).tolist():
            out[r] = self._scalar(int(idx[r]), int(t[r]), E[r], P[r])
        return out

    def _scalar(self, b: int, t: int, e: F64, p: F64) -> F64:
        """Episode ``b``'s scalar evader this step, with the hint handed over and back."""
        pol = self._policies[b]
        pol._hint = self._hint[b].copy() if self._has_hint[b] else None
        if self._from_kernel[b]:
            pol.last_bound = self.last_bound(b)
        u = self._one(b, t, e, p)
        hint = pol._hint
        if hint is None:
            self._has_hint[b] = False
            self._hint[b] = 0.0
        else:
            self._has_hint[b] = True
            self._hint[b] = hint
        self._from_kernel[b] = False
        return u

    def last_bound(self, b: int) -> Any:
        """Episode ``b``'s latest bound (``DominanceEvader.last_bound``; None before one)."""
        if not self._from_kernel[b]:
            return self._policies[b].last_bound
        k = self._k
        ex, ey = self._e[b].tolist()
        wx, wy = self._hint[b].tolist()
        return _capture_bound._kernel_bound(
            ex,
            ey,
            int(k["steps"][b]),
            wx,
            wy,
            k["bind"][b].tolist(),
            float(k["clear"][b]),
            float(k["reach"][b]),
            bool(k["reached"][b]),
            float(self._up[b]),
            float(self._ue[b]),
            self._norm[b],
            float(k["tol"][b]),
            int(k["tests"][b]),
        )


#: The generator handed to a plain reset's scalar call (never drawn from).
_NO_DRAWS = np.random.default_rng(0)


def _start_observation(scenario: Scenario) -> Observation:
    """The observation at ``t = 0`` of ``scenario``'s start (the true positions)."""
    E = np.array(scenario.evader, dtype=float).reshape(2)
    P = np.array(scenario.pursuers, dtype=float).reshape(-1, 2)
    return observation(0, E, P)


def _by_evader_set(
    c: EpisodeConstants, rows: NDArray[np.intp]
) -> list[tuple[tuple[float, str], NDArray[np.intp]]]:
    """The episodes ``rows`` grouped by their evader set: ``((u_e, norm), rows)``.

    The key is the one of :meth:`_Straight.reset` (``(float(W.radius), str(W.norm))``:
    ``W.radius`` is the scenario's ``evader_speed`` as a float, ``w_radius``), the groups
    in the order of their first episode. A radius of ``-0.0`` and one of ``0.0`` are
    different groups (their sets' points differ in the signs of zeros).
    """
    wr, box = c.w_radius[rows], c.box[rows]
    neg = np.signbit(wr)
    out: list[tuple[tuple[float, str], NDArray[np.intp]]] = []
    seen: set[tuple[float, bool, bool]] = set()
    for r, sg, bx in zip(wr.tolist(), neg.tolist(), box.tolist(), strict=True):
        if (r, sg, bx) in seen:
            continue
        seen.add((r, sg, bx))
        sel = rows[(wr == r) & (neg == sg) & (box == bx)]
        out.append(((r, "inf" if bx else "2"), sel))
    return out


class _Straight(BatchEvader):
    """``straight``: a constant input per episode (the scalar instance's own answer)."""

    uses_rng = False
    plain_reset = True

    def __init__(self, prototype: Any, constants: EpisodeConstants) -> None:
        super().__init__(prototype, constants)
        self._u = np.zeros((self.B, 2))
        # the input is a pure function of the heading and W: one scalar answer per W
        self._by_set: dict[tuple[float, str], F64] = {}

    def reset(self, b: int, obs: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """The constant input ``full_speed(heading)`` of episode ``b``."""
        W = limits.evader
        key = (float(W.radius), str(W.norm))
        u = self._by_set.get(key)
        if u is None:
            pol = Straight(heading=self.prototype.heading)
            pol.reset(obs, limits, rng)
            u = self._by_set[key] = np.asarray(pol(obs), dtype=float)
        self._u[b] = u

    def reset_plain(self, rows: NDArray[np.intp]) -> None:
        """:meth:`reset` of the episodes ``rows``, one scalar answer per evader set.

        The answer does not depend on the observation or the generator, so the first
        episode of each set ``W`` (``(u_e, norm)``, the constants ``w_radius`` and ``box``)
        is reset on its own start and the others take its input.
        """
        for key, sel in _by_evader_set(self.c, rows):
            u = self._by_set.get(key)
            if u is None:
                b = int(sel[0])
                obs = _start_observation(self.c.scenarios[b])
                self.reset(b, obs, self.c.scenarios[b].limits, _NO_DRAWS)
                u = self._by_set[key]
            self._u[sel] = u

    def act(self, t: NDArray[np.intp], idx: NDArray[np.intp], E: F64, P: F64) -> F64:
        """The stored inputs."""
        out: F64 = self._u[idx]
        return out


def _offsets(E: F64, P: F64) -> tuple[F64, NDArray[np.bool_]]:
    """Offsets ``p^i - e`` and which have a direction (the scalar ``_offsets`` keeps those)."""
    d = P - E[:, None, :]
    return d, np.any(d != 0.0, axis=2)


def _widest_gap_headings(d: F64, kept: NDArray[np.bool_]) -> tuple[F64, NDArray[np.bool_]]:
    """Bisector of the widest gap per row (``_widest_gap_heading``), and rows that have one."""
    with np.errstate(invalid="ignore"):
        raw = np.mod(np.arctan2(d[..., 1], d[..., 0]), TWO_PI)
    a = np.where(raw >= TWO_PI, 0.0, raw)  # wrap_angle
    a = np.sort(np.where(kept, a, np.inf), axis=1)
    count = kept.sum(axis=1)
    n, N = a.shape
    has = count > 0
    last = np.maximum(count - 1, 0)
    rows = np.arange(n)
    gaps = np.full((n, N), -np.inf)
    if N > 1:
        with np.errstate(invalid="ignore"):
            inner = a[:, 1:] - a[:, :-1]
        gaps[:, :-1] = np.where(np.arange(N - 1)[None, :] < last[:, None], inner, -np.inf)
    wrap = (a[:, 0] + TWO_PI) - a[rows, last]
    gaps[rows, last] = np.where(has, wrap, -np.inf)
    k = np.argmax(gaps, axis=1)
    heading = a[rows, k] + 0.5 * gaps[rows, k]
    return np.where(has, heading, 0.0), has


class _WidestGap(BatchEvader):
    """``widest-gap``: full speed along the bisector of the widest angular gap."""

    uses_rng = False
    plain_reset = True

    def act(self, t: NDArray[np.intp], idx: NDArray[np.intp], E: F64, P: F64) -> F64:
        """Inputs of the episodes ``idx``."""
        d, kept = _offsets(E, P)
        heading, has = _widest_gap_headings(d, kept)
        u = _sets.full_speed(unit_headings(heading), self.c.w_radius[idx], self.c.box[idx])
        out: F64 = np.where(has[:, None], u, 0.0)
        return out


class _Zigzag(BatchEvader):
    """``zigzag``: the widest-gap bisector plus or minus the amplitude, square wave."""

    uses_rng = False
    plain_reset = True

    def act(self, t: NDArray[np.intp], idx: NDArray[np.intp], E: F64, P: F64) -> F64:
        """Inputs of the episodes ``idx`` at step ``t``."""
        d, kept = _offsets(E, P)
        escape, has = _widest_gap_headings(d, kept)
        period = self.prototype.period
        sign = np.where((t % period) < period / 2, 1.0, -1.0)
        heading = escape + sign * self.prototype.amplitude
        u = _sets.full_speed(unit_headings(heading), self.c.w_radius[idx], self.c.box[idx])
        out: F64 = np.where(has[:, None], u, 0.0)
        return out


class _FleeNearest(BatchEvader):
    """``flee-nearest``: full speed directly away from the nearest pursuer."""

    uses_rng = False
    plain_reset = True

    def act(self, t: NDArray[np.intp], idx: NDArray[np.intp], E: F64, P: F64) -> F64:
        """Inputs of the episodes ``idx``."""
        d, kept = _offsets(E, P)
        dist = np.where(kept, np.hypot(d[..., 0], d[..., 1]), np.inf)
        i = np.argmin(dist, axis=1)
        has = np.asarray(kept.any(axis=1))
        di = d[np.arange(idx.size), i]
        m = np.maximum(np.abs(di[:, 0]), np.abs(di[:, 1]))
        away = -di / np.where(has, m, 1.0)[:, None]
        u = _sets.full_speed(away, self.c.w_radius[idx], self.c.box[idx])
        out: F64 = np.where(has[:, None], u, 0.0)
        return out


def _grouped_by_count(kept: NDArray[np.bool_]) -> list[tuple[int, NDArray[np.intp]]]:
    """Rows grouped by their number of kept entries (``count``, rows), count > 0."""
    count = kept.sum(axis=1)
    return [(int(c), np.flatnonzero(count == c)) for c in np.unique(count).tolist() if c > 0]


class _Repulsion(BatchEvader):
    """``repulsion``: full speed along the inverse-distance weighted sum of pushes."""

    uses_rng = False
    plain_reset = True

    def act(self, t: NDArray[np.intp], idx: NDArray[np.intp], E: F64, P: F64) -> F64:
        """Inputs of the episodes ``idx``."""
        d, kept = _offsets(E, P)
        out = np.zeros((idx.size, 2))
        power = self.prototype.power
        for c, rows in _grouped_by_count(kept):
            # the kept offsets of each row, in pursuer order, as one contiguous block
            dk = d[rows][kept[rows]].reshape(rows.size, c, 2)
            m = np.maximum(np.abs(dk[..., 0]), np.abs(dk[..., 1]))
            dn = dk / m[..., None]
            dist_n = np.hypot(dn[..., 0], dn[..., 1])
            unit = dn / dist_n[..., None]
            dist = m * dist_n
            w = (dist.min(axis=1)[:, None] / dist) ** power
            push = -(w[..., None] * unit).sum(axis=1)
            total = w.sum(axis=1)
            size = np.array([math.hypot(x, y) for x, y in push.tolist()])
            go = ~(size <= _CANCEL_RTOL * total)
            if np.any(go):
                sel = rows[go]
                out[sel] = _sets.full_speed(
                    push[go], self.c.w_radius[idx[sel]], self.c.box[idx[sel]]
                )
        return out


class _MaxMin(BatchEvader):
    """``max-min``: the candidate move maximising the distance after a Direct Charge step."""

    uses_rng = False
    plain_reset = True

    def __init__(self, prototype: Any, constants: EpisodeConstants) -> None:
        super().__init__(prototype, constants)
        self._cand: F64 | None = None

    def reset(self, b: int, obs: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Episode ``b``'s candidate moves (extreme points, then the sampled headings)."""
        W = limits.evader
        ext = W.extreme_points(4)
        ext[np.abs(ext) < HEADING_SNAP * W.radius] = 0.0
        headings = int(self.prototype.headings)
        ang = TWO_PI * (np.arange(headings) + 0.0) / headings
        d = np.column_stack([np.cos(ang), np.sin(ang)])
        d[np.abs(d) < HEADING_SNAP] = 0.0
        cand = np.vstack([ext, W.full_speed(d)])
        if self._cand is None:
            self._cand = np.zeros((self.B, *cand.shape))
        self._cand[b] = cand

    def reset_plain(self, rows: NDArray[np.intp]) -> None:
        """:meth:`reset` of the episodes ``rows``: the candidates are a function of ``W``.

        The first episode of each set ``W`` (``(u_e, norm)``) is reset from its
        scenario's limits, the others of that set copy its candidates.
        """
        for _, sel in _by_evader_set(self.c, rows):
            b = int(sel[0])
            sc = self.c.scenarios[b]
            self.reset(b, _start_observation(sc), sc.limits, _NO_DRAWS)
            assert self._cand is not None
            self._cand[sel] = self._cand[b]

    def act(self, t: NDArray[np.intp], idx: NDArray[np.intp], E: F64, P: F64) -> F64:
        """Inputs of the episodes ``idx``."""
        assert self._cand is not None  # reset first
        cand = self._cand[idx]  # (n, C, 2)
        ur, box = self.c.u_radius[idx][:, None], self.c.box[idx][:, None]
        nxt = P + _sets.toward(E[:, None, :] - P, ur, box)
        pos = E[:, None, :] + cand
        gap = pos[:, :, None, :] - nxt[:, None, :, :]
        nearest = np.hypot(gap[..., 0], gap[..., 1]).min(axis=2)
        best = np.argmax(nearest, axis=1)
        out: F64 = cand[np.arange(idx.size), best]
        return out


class _Random(BatchEvader):
    """``random``: each episode's inputs from its own generator, drawn in blocks."""

    def __init__(self, prototype: Any, constants: EpisodeConstants) -> None:
        super().__init__(prototype, constants)
        self._rngs: list[np.random.Generator | None] = [None] * self.B
        self._buf: list[F64] = [np.zeros((0, 2))] * self.B
        self._pos = np.zeros(self.B, dtype=np.intp)
        self._extreme = prototype.mode == "extreme"
        self._corners = np.zeros((self.B, 4, 2))

    def reset(self, b: int, obs: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Keep episode ``b``'s generator (and its box corners)."""
        self._rngs[b] = rng
        self._buf[b] = np.zeros((0, 2))
        self._pos[b] = 0
        if limits.evader.norm == "inf":
            self._corners[b] = limits.evader.extreme_points()

    def _draw(self, b: int) -> F64:
        """The next block of inputs of episode ``b`` (the scalar evader's draws, in order)."""
        rng = self._rngs[b]
        assert rng is not None
        r = float(self.c.w_radius[b])
        k = RANDOM_BLOCK
        if self.c.box[b]:
            if self._extreme:
                corners: F64 = self._corners[b][rng.integers(4, size=k)]
                return corners
            out: F64 = rng.uniform(-r, r, size=(k, 2))
            return out
        if self._extreme:
            theta = rng.uniform(0.0, TWO_PI, size=k).tolist()
            rho = [r] * k
        else:
            raw = rng.random(size=2 * k).tolist()
            # uniform(0, 2 pi) is 0 + 2 pi * next_double, then uniform() is next_double
            theta = [0.0 + (TWO_PI - 0.0) * v for v in raw[0::2]]
            rho = [r * math.sqrt(v) for v in raw[1::2]]
        return np.array(
            [(p * math.cos(h), p * math.sin(h)) for p, h in zip(rho, theta, strict=True)]
        )

    def act(self, t: NDArray[np.intp], idx: NDArray[np.intp], E: F64, P: F64) -> F64:
        """The input of every episode ``idx`` at this step."""
        out = np.empty((idx.size, 2))
        pos = self._pos
        for r, b in enumerate(idx.tolist()):
            j = int(pos[b])
            buf = self._buf[b]
            if j >= buf.shape[0]:
                buf = self._buf[b] = self._draw(b)
                j = 0
            out[r] = buf[j]
            pos[b] = j + 1
        return out


class _VoronoiEvader(BatchEvader):
    """``voronoi-centroid`` and ``voronoi-vertex`` on the batched cell."""

    uses_rng = False
    plain_reset = True

    def __init__(self, prototype: Any, constants: EpisodeConstants, centroid: bool) -> None:
        super().__init__(prototype, constants)
        self._centroid = centroid
        self._box = float(prototype.box_half_size)

    def act(self, t: NDArray[np.intp], idx: NDArray[np.intp], E: F64, P: F64) -> F64:
        """Inputs of the episodes ``idx``: toward the cell's centroid or farthest vertex."""
        cells: BatchCells = evader_cells(E, P, np.full(idx.size, self._box))
        target = cells.centroids() if self._centroid else cells.farthest_vertices()
        out: F64 = _sets.toward(target - E, self.c.w_radius[idx], self.c.box[idx])
        return out


#: The registered evaders played by a vectorised class (all others run per episode).
VECTORISED_EVADERS: tuple[str, ...] = (
    "straight",
    "flee-nearest",
    "widest-gap",
    "random",
    "repulsion",
    "zigzag",
    "max-min",
    "voronoi-centroid",
    "voronoi-vertex",
)


def make_batch_evader(
    spec: str, constants: EpisodeConstants, options: dict[str, Any] | None = None
) -> BatchEvader:
    """The batched player of the registered evader ``spec`` with ``options``.

    Raises
    ------
    RegistryError
        ``spec`` is not a registered evader name (the message lists them).
    ValidationError, TypeError
        Bad options (as the scalar evader's constructor raises them).
    """
    opts = dict(options or {})
    if not isinstance(spec, str):
        raise ValidationError(f"evader must be a registered evader name, got {spec!r}")
    proto = make_evader(spec, **opts)
    kinds: dict[str, type[BatchEvader]] = {
        "straight": _Straight,
        "flee-nearest": _FleeNearest,
        "widest-gap": _WidestGap,
        "random": _Random,
        "repulsion": _Repulsion,
        "zigzag": _Zigzag,
        "max-min": _MaxMin,
    }
    # only the built-in classes themselves (a user class registered under a built-in name,
    # or a subclass, is played by its own scalar code)
    builtin = type(proto).__module__.startswith("encircle.evaders.")
    own_name = getattr(proto, "name", None)
    if builtin and spec in kinds and own_name == spec:
        return kinds[spec](proto, constants)
    if builtin and spec == "dominance" and type(proto) is DominanceEvader:
        return _Dominance(proto, constants, spec, opts)
    if builtin and spec in ("voronoi-centroid", "voronoi-vertex") and own_name == spec:
        return _VoronoiEvader(proto, constants, centroid=spec == "voronoi-centroid")
    return ScalarEvaders(proto, constants, spec, opts)
