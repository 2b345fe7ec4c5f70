"""The built-in evader policies.

The paper fixes the evader's input set ``W`` (eq. (2)) but not its behaviour: the tube MPC
guarantee holds for *any* input in ``W``. These policies are the ones the library uses to
exercise that guarantee; none is taken from the paper, and each docstring states its
rationale.

Common conventions
------------------
* Every policy returns a fresh float array of shape ``(2,)`` inside ``W`` (the evader's
  :class:`~encircle.sets.InputSet` handed over in ``reset``); "full speed" means on the
  boundary of ``W`` along the chosen direction (:meth:`~encircle.sets.InputSet.full_speed`),
  so in the box norm a policy moves *along* its direction, not to the nearest corner.
* Every policy is deterministic given the generator passed to ``reset``; only
  :class:`RandomEvader` draws from it, and it draws the same number of values every step
  whatever the positions, so a seed fixes the whole sequence.
* Degenerate positions never raise: a pursuer exactly at the evader's position has no
  direction and is ignored where a direction is needed; if nothing is left to react to,
  the policy stands still (zero input).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from encircle.errors import UsageError, ValidationError
from encircle.evaders.base import Evader
from encircle.geometry import TWO_PI, angles
from encircle.observation import Observation, check_observation
from encircle.scenario import Limits
from encircle.sets import InputSet

__all__ = ["Straight", "FleeNearest", "WidestGap", "RandomEvader", "RANDOM_MODES"]

#: Sampling modes of :class:`RandomEvader`.
RANDOM_MODES: tuple[str, ...] = ("extreme", "uniform")

#: Components of a unit heading below this are set to exactly 0. ``cos(pi / 2)`` is
#: ``6.1e-17``, not 0; without the snap a "straight down" evader would drift sideways by
#: ``~1e-13`` over a few thousand steps. Any deliberate heading has components far above it.
_HEADING_SNAP = 1e-15


def _zero() -> NDArray[np.float64]:
    return np.zeros(2)


def _unit_xy(angle: float) -> tuple[float, float]:
    """``(cos, sin)`` of ``angle``, components below :data:`_HEADING_SNAP` set to 0."""
    c, s = math.cos(angle), math.sin(angle)
    if abs(c) < _HEADING_SNAP:
        c = 0.0
    if abs(s) < _HEADING_SNAP:
        s = 0.0
    return c, s


def _unit(angle: float) -> NDArray[np.float64]:
    return np.array(_unit_xy(angle))


def _widest_gap_heading(observation: Observation) -> float | None:
    """The bisector of the widest gap on the common path, or None to take the general one.

    The same operations as :meth:`WidestGap.__call__`'s general path (``numpy.arctan2``,
    ``numpy.mod`` and the wrap of :func:`~encircle.geometry.angles`, then the sorted gaps
    and the first widest one), on the pursuers of an observation whose offsets are all
    finite and non-zero; anything else (a coincident pursuer, a non-finite value) is left
    to the general path, which handles and reports it.
    """
    d = np.asarray(observation.pursuers, dtype=float) - np.asarray(observation.evader, dtype=float)
    if d.ndim != 2 or d.shape[1] != 2 or d.shape[0] == 0:
        return None
    isfinite = math.isfinite
    for x, y in d.tolist():
        if not ((x != 0.0 or y != 0.0) and isfinite(x) and isfinite(y)):
            return None
    # numpy's arctan2 on the columns of the offsets, as angles() computes it (the same
    # strided call: its SIMD loops may round differently from math.atan2); numpy.mod by
    # Python's float %, the same operation (fmod, then + 2 pi where the signs differ, and
    # +0.0 for a zero remainder); the wrap and the sort on floats
    w = np.arctan2(d[:, 1], d[:, 0]).tolist()
    a = sorted([m if (m := v % TWO_PI) < TWO_PI else 0.0 for v in w])
    a.append(a[0] + TWO_PI)
    best_k, best = 0, a[1] - a[0]
    for k in range(1, len(a) - 1):
        gap = a[k + 1] - a[k]
        if gap > best:
            best_k, best = k, gap
    return a[best_k] + 0.5 * best


def _offsets(observation: Observation) -> NDArray[np.float64]:
    """Pursuer offsets ``p^i - e`` that have a direction (exactly coincident ones dropped)."""
    d = np.asarray(observation.pursuers, dtype=float) - np.asarray(observation.evader, dtype=float)
    kept: NDArray[np.float64] = d[np.any(d != 0.0, axis=1)]
    return kept


class Straight(Evader):
    """Full speed along a fixed heading, whatever the pursuers do.

    The simplest open-loop escape. The default heading, straight down (``-pi/2``), runs at
    the bottom edge of the paper scenario's pursuer polygon, the boundary whose distance to
    the evader the paper plots in its Fig. "comparison" (a).

    Parameters
    ----------
    heading : float
        Direction of motion in radians, counter-clockwise from ``+x``.

    Notes
    -----
    The input is ``full_speed((cos heading, sin heading))``: in the box norm the evader moves
    along the heading at the box boundary (speed ``u_e / max(|cos|, |sin|)`` in the
    Euclidean sense), not to the nearest corner. Components below ``1e-15`` are snapped to 0
    so axis-aligned headings give exactly axis-aligned inputs.
    """

    name = "straight"

    def __init__(self, heading: float = -math.pi / 2) -> None:
        super().__init__()
        if isinstance(heading, bool) or not isinstance(heading, (int, float, np.number)):
            raise ValidationError(f"heading must be a number (radians), got {heading!r}")
        if not math.isfinite(float(heading)):
            raise ValidationError(f"heading must be finite, got {heading!r}")
        self.heading = float(heading)
        self._direction = _unit(self.heading)
        self._u: NDArray[np.float64] | None = None

    def reset(self, observation: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Store the limits and precompute the (constant) input."""
        super().reset(observation, limits, rng)
        self._u = limits.evader.full_speed(self._direction)

    def __call__(self, observation: Observation) -> NDArray[np.float64]:
        """Return full speed along :attr:`heading`."""
        if self._u is None:
            raise UsageError(f"evader {self.name!r} used before reset()")
        check_observation(observation, self.name)
        u: NDArray[np.float64] = self._u.copy()
        return u

    def __repr__(self) -> str:
        return f"Straight(heading={self.heading!r})"


class FleeNearest(Evader):
    """Full speed directly away from the nearest pursuer.

    The classic greedy evader: it maximises the one-step growth of the Euclidean distance
    to the nearest pursuer (exactly so in the Euclidean norm; in the box norm it keeps the
    same direction rather than switching to a corner). It ignores encirclement, so it tends
    to run into the far side of the hull: a test of capture more than of encirclement.

    Notes
    -----
    * "Nearest" is by Euclidean distance; ties go to the lowest pursuer index.
    * A pursuer exactly at the evader's position gives no direction and is skipped (the
      next nearest is fled from); if every pursuer is there, the input is zero.
    """

    name = "flee-nearest"

    def __call__(self, observation: Observation) -> NDArray[np.float64]:
        """Return full speed along ``e - p^nearest``."""
        W: InputSet = self._speed_set(observation)
        d = _offsets(observation)
        if d.shape[0] == 0:
            return _zero()
        i = int(np.argmin(np.hypot(d[:, 0], d[:, 1])))
        away = -d[i] / np.max(np.abs(d[i]))  # normalised first: no overflow for tiny offsets
        return W.full_speed(away)

    def __repr__(self) -> str:
        return "FleeNearest()"


class WidestGap(Evader):
    """Full speed along the bisector of the widest angular gap between the pursuers.

    Seen from the evader, the pursuer directions ``alpha_i`` (Sec. IV-A) split the circle
    into gaps; the evader is strictly inside the pursuers' convex hull iff every gap is
    ``< pi`` (:func:`~encircle.geometry.max_angular_gap`). The bisector of the widest gap is
    the direction angularly farthest from every pursuer, so this is the natural attempt to
    break the encirclement, and the behaviour the encirclement guarantee is meant to defeat.

    Notes
    -----
    * Gaps are taken between consecutive sorted angles, the last one wrapping through
      ``2*pi``; ties go to the gap that starts at the smallest angle.
    * Pursuers exactly at the evader's position have no direction and are ignored; a single
      remaining direction gives the gap ``2*pi`` and the evader flees straight away from it;
      with no direction at all the input is zero.
    * As for :class:`Straight`, "full speed" is along the bisector on the boundary of ``W``.
    """

    name = "widest-gap"

    def __call__(self, observation: Observation) -> NDArray[np.float64]:
        """Return full speed along the bisector of the widest gap."""
        W: InputSet = self._speed_set(observation)
        fast = _widest_gap_heading(observation)
        if fast is not None:
            return np.array(W.full_speed_xy(*_unit_xy(fast)))
        d = _offsets(observation)
        if d.shape[0] == 0:
            return _zero()
        a = np.sort(angles(d))
        gaps = np.diff(np.concatenate([a, [a[0] + TWO_PI]]))
        k = int(np.argmax(gaps))
        heading = float(a[k] + 0.5 * gaps[k])
        return W.full_speed(_unit(heading))

    def __repr__(self) -> str:
        return "WidestGap()"


class RandomEvader(Evader):
    """An independent random input every step, drawn from the generator given to ``reset``.

    Parameters
    ----------
    mode : {"extreme", "uniform"}
        ``"extreme"``: a uniformly random extreme point of ``W`` (one of the 4 corners,
        equally likely, for the box norm; a uniformly random angle on the circle for the
        Euclidean norm), i.e. always full speed. ``"uniform"``: uniform in ``W`` (uniform per
        coordinate for the box; uniform over the area of the disk, radius ``u_e sqrt(U)``).

    Notes
    -----
    The tube of eq. (TMPCOp) treats the evader's input as a bounded disturbance ``w in W``;
    for a polytopic ``W`` the worst disturbances are its vertices, so ``"extreme"`` is the
    harder test of the tube's robust invariance and ``"uniform"`` a benign reference. Each
    step draws a fixed number of values (one integer for the box corners, one float for a
    point on the circle, two floats otherwise), so the sequence depends only on the seed,
    never on the positions.
    """

    name = "random"

    def __init__(self, mode: str = "extreme") -> None:
        super().__init__()
        if not isinstance(mode, str) or mode not in RANDOM_MODES:
            raise ValidationError(f"mode must be one of {RANDOM_MODES}, got {mode!r}")
        self.mode = mode
        self._corners: NDArray[np.float64] | None = None

    def reset(self, observation: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Store the limits and the generator; precompute the extreme points (box corners)."""
        super().reset(observation, limits, rng)
        self._corners = limits.evader.extreme_points()

    def __call__(self, observation: Observation) -> NDArray[np.float64]:
        """Draw this step's input from ``W``."""
        W: InputSet = self._speed_set(observation)
        r = W.radius
        rng = self.rng
        if W.norm == "inf":
            if self.mode == "extreme":
                if self._corners is None:  # not after reset(); avoids an assert
                    self._corners = W.extreme_points()
                corner: NDArray[np.float64] = self._corners[int(rng.integers(4))].copy()
                return corner
            box: NDArray[np.float64] = rng.uniform(-r, r, size=2)
            return box
        theta = float(rng.uniform(0.0, TWO_PI))
        rho = r if self.mode == "extreme" else r * math.sqrt(float(rng.uniform()))
        return np.array([rho * math.cos(theta), rho * math.sin(theta)])

    def __repr__(self) -> str:
        return f"RandomEvader(mode={self.mode!r})"
