"""What the agents see at each step: the positions, never the other side's input."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle._validate import _short, as_int, as_point, as_points
from encircle.errors import ValidationError

__all__ = ["Observation", "check_observation", "checked_observation"]


@dataclass(frozen=True, eq=False, init=False)
class Observation:
    """The state of the game at step ``t`` (the information structure of Problem 1).

    Attributes
    ----------
    t : int
        Step index.
    evader : ndarray, shape (2,)
        Evader position ``e(t)`` (read-only).
    pursuers : ndarray, shape (N, 2)
        Pursuer positions ``p^i(t)`` (read-only).
    pursuer_velocities : ndarray, shape (N, 2), or None
        Pursuer velocities ``v^i(t)`` of double-integrator pursuers (read-only); None for
        the paper's single integrators, whose state is the position alone.
    """

    t: int
    evader: NDArray[np.float64]
    pursuers: NDArray[np.float64]
    pursuer_velocities: NDArray[np.float64] | None = None

    def __init__(
        self,
        t: int,
        evader: NDArray[np.float64],
        pursuers: NDArray[np.float64],
        pursuer_velocities: NDArray[np.float64] | None = None,
    ) -> None:
        # what the generated __init__ of a frozen dataclass does, without its four
        # object.__setattr__ calls (one observation per player per step): the fields are
        # set once, here, and the instance is frozen from then on
        state = self.__dict__
        state["t"] = t
        state["evader"] = evader
        state["pursuers"] = pursuers
        state["pursuer_velocities"] = pursuer_velocities

    @classmethod
    def make(
        cls,
        t: int,
        evader: ArrayLike,
        pursuers: ArrayLike,
        pursuer_velocities: ArrayLike | None = None,
    ) -> Observation:
        """Validated constructor: an integer step ``t >= 0``, finite ``(2,)`` and ``(N, 2)``.

        Raises
        ------
        ValidationError
            If ``t`` is not an integer >= 0 (a bool, a float, a string), a value is not
            finite, or ``pursuer_velocities`` does not have the shape of ``pursuers``.
        """
        step = as_int(t, "t", minimum=0)
        p = as_points(pursuers, "pursuers")
        if pursuer_velocities is None:
            return checked_observation(step, as_point(evader, "evader"), p)
        v = as_points(pursuer_velocities, "pursuer_velocities")
        if v.shape != p.shape:
            raise ValidationError(
                f"pursuer_velocities must have the shape of pursuers {p.shape}, got {v.shape}"
            )
        return checked_observation(step, as_point(evader, "evader"), p, v)

    @property
    def relative(self) -> NDArray[np.float64]:
        """Pursuer positions in the evader-centred frame, ``x^i = p^i - e`` (eq. rt_system)."""
        return self.pursuers - self.evader


def checked_observation(
    t: int,
    evader: NDArray[np.float64],
    pursuers: NDArray[np.float64],
    pursuer_velocities: NDArray[np.float64] | None = None,
) -> Observation:
    """An observation of values known to be valid, marked so: strategies skip their check.

    For the library's own loops (the game, the batched engine, team games), which build
    observations of state they have validated: read-only finite float arrays of shapes
    ``(2,)`` and ``(N, 2)``. :meth:`Observation.make` marks what it has checked the same
    way; a bare ``Observation(...)`` is unmarked, and the built-in strategies and evaders
    check it (:func:`check_observation`).
    """
    obs = Observation(t, evader, pursuers, pursuer_velocities)
    obs.__dict__["_checked"] = True
    return obs


def check_observation(observation: Observation, who: str) -> None:
    """Refuse an observation a strategy cannot act on (shapes, non-finite values).

    ``Observation(...)`` itself checks nothing; :meth:`Observation.make` checks, and the
    library's own loops build observations of state they have validated
    (:func:`checked_observation`): both are marked, and pass at once. A strategy or an
    evader used by hand gets whatever its caller built, so the built-in strategies and
    evaders call this first: a NaN never becomes a move. An unmarked observation costs one sum in
    the common case (finite values cannot sum to a non-finite one below ``1e300``);
    anything else is looked at field by field.

    Parameters
    ----------
    observation : Observation
    who : str
        The strategy's or evader's name, for the message.

    Raises
    ------
    ValidationError
        ``evader`` not a finite ``(2,)`` NumPy array of numbers, ``pursuers`` not a
        finite ``(N, 2)`` one with ``N >= 1``, or ``pursuer_velocities`` neither None nor
        a finite array of the shape of ``pursuers``.
    """
    if observation.__dict__.get("_checked", False):
        return  # built by Observation.make or the library's own loops (checked_observation)
    e, p, v = observation.evader, observation.pursuers, observation.pursuer_velocities
    if (
        type(e) is np.ndarray
        and type(p) is np.ndarray
        and e.shape == (2,)
        and p.ndim == 2
        and p.shape[1] == 2
        and p.shape[0] >= 1
        and e.dtype.kind in "fiu"
        and p.dtype.kind in "fiu"
        and math.isfinite(float(np.add.reduce(p, axis=None)) + float(e[0]) + float(e[1]))
        and (
            v is None
            or (
                type(v) is np.ndarray
                and v.shape == p.shape
                and v.dtype.kind in "fiu"
                and math.isfinite(float(np.add.reduce(v, axis=None)))
            )
        )
    ):
        return
    _check_fields(observation, who)


def _check_fields(observation: Observation, who: str) -> None:
    """The slow path of :func:`check_observation`: the first bad field, named."""
    shapes = {"evader": "(2,)", "pursuers": "(N, 2) with N >= 1", "pursuer_velocities": ""}
    p = observation.pursuers
    for field, want in shapes.items():
        a = getattr(observation, field)
        if a is None and field == "pursuer_velocities":
            continue
        if type(a) is not np.ndarray:
            raise ValidationError(
                f"{who}: observation.{field} must be a NumPy array (build observations with "
                f"Observation.make), got {type(a).__name__} {_short(a)}"
            )
        if a.dtype.kind not in "fiu":
            raise ValidationError(
                f"{who}: observation.{field} must be an array of numbers (build observations "
                f"with Observation.make), got {_short(a)}"
            )
        if field == "evader":
            ok = a.shape == (2,)
        elif field == "pursuers":
            ok = a.ndim == 2 and a.shape[1] == 2 and a.shape[0] >= 1
        else:  # velocities: the pursuers' shape (checked just before)
            ok, want = a.shape == p.shape, str(p.shape)
        if not ok:
            raise ValidationError(
                f"{who}: observation.{field} must have shape {want}, got shape {a.shape}"
            )
        bad = np.argwhere(~np.isfinite(a))
        if bad.size:
            row = int(bad[0][0])
            where, value = ("", a.tolist()) if a.ndim == 1 else (f"[{row}]", a[row].tolist())
            raise ValidationError(
                f"{who}: observation.{field}{where} must be finite, got {_short(value)}"
            )
