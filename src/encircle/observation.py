"""What the agents see at each step: the positions, never the other side's input."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle._validate import as_point, as_points
from encircle.errors import ValidationError

__all__ = ["Observation", "checked_observation"]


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
        """Validated constructor (finite values, shapes ``(2,)`` and ``(N, 2)``).

        Raises
        ------
        ValidationError
            If a value is not finite, or ``pursuer_velocities`` does not have the shape of
            ``pursuers``.
        """
        p = as_points(pursuers, "pursuers")
        if pursuer_velocities is None:
            return checked_observation(int(t), as_point(evader, "evader"), p)
        v = as_points(pursuer_velocities, "pursuer_velocities")
        if v.shape != p.shape:
            raise ValidationError(
                f"pursuer_velocities must have the shape of pursuers {p.shape}, got {v.shape}"
            )
        return checked_observation(int(t), as_point(evader, "evader"), p, v)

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
    way; a bare ``Observation(...)`` is unmarked, and the built-in strategies check it
    (:func:`encircle.strategies.base.check_observation`).
    """
    obs = Observation(t, evader, pursuers, pursuer_velocities)
    obs.__dict__["_checked"] = True
    return obs
