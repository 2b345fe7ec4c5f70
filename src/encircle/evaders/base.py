"""The evader interface.

An evader is any callable ``observation -> (2,) array``. Built-in evaders are classes that
also have ``reset(observation, limits, rng)``, called once per episode by
:func:`encircle.simulate` with the game's :class:`~encircle.scenario.Limits` and a seeded
:class:`numpy.random.Generator`; a plain callable needs no ``reset``. Whatever an evader
returns is projected onto its input set ``W`` by the simulator (documented clipping), so a
user callable may return a direction of any length.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from encircle.errors import UsageError
from encircle.observation import Observation, check_observation
from encircle.scenario import Limits, check_reset

__all__ = ["EvaderPolicy", "ResettableEvader", "Evader"]


@runtime_checkable
class EvaderPolicy(Protocol):
    """Anything that maps an observation to the evader's input."""

    def __call__(self, observation: Observation) -> Any:
        """The evader's input for this step (projected onto ``W`` by the simulator)."""
        ...


@runtime_checkable
class ResettableEvader(EvaderPolicy, Protocol):
    """An evader with per-episode state."""

    def reset(self, observation: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Prepare for an episode."""
        ...


class Evader:
    """Convenience base class for built-in evaders: stores limits and rng on reset."""

    name: str = "evader"

    def __init__(self) -> None:
        self.limits: Limits | None = None
        self._rng: np.random.Generator | None = None

    @property
    def rng(self) -> np.random.Generator:
        """The generator of the episode (``default_rng(0)`` before any ``reset``).

        The default is made on first use: seeding a generator costs about as much as a
        few game steps, and every episode replaces it in ``reset``.
        """
        rng = getattr(self, "_rng", None)
        if rng is None:
            rng = self._rng = np.random.default_rng(0)
        return rng

    @rng.setter
    def rng(self, rng: np.random.Generator) -> None:
        self._rng = rng

    def reset(self, observation: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Store the limits and the generator; subclasses may extend.

        Raises
        ------
        ValidationError
            ``limits`` not a :class:`~encircle.scenario.Limits`, or an observation a
            built-in evader cannot act on (:func:`~encircle.observation.check_observation`).
        """
        check_reset(observation, limits, self.name)
        self.limits = limits
        self.rng = rng

    def _speed_set(self, observation: Observation) -> Any:
        """``W``, once the evader is reset and ``observation`` is one it can act on.

        Every built-in evader asks for it first: an observation a caller built by hand
        (``Observation(...)``, unchecked) with a NaN or a wrong shape is refused, naming
        the field, before it can become a move (:func:`~encircle.observation.
        check_observation`; the library's own observations pass at once).
        """
        if self.limits is None:
            raise UsageError(f"evader {self.name!r} used before reset()")
        check_observation(observation, self.name)
        return self.limits.evader

    def __call__(self, observation: Observation) -> NDArray[np.float64]:
        """The evader's input; subclasses override."""
        raise NotImplementedError
