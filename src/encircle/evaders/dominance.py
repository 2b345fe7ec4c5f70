"""The dominance evader: re-plans the certified open-loop escape every step.

At every step the evader solves :func:`~encircle.capture_bound.capture_time_bound_at` from
the *current* positions and plays the escape ``w*`` it returns: a constant input that no
pursuit strategy can catch before the bound ``T*`` (the discrete-time dominance-region
value, see :mod:`encircle.capture_bound`).

Why re-planning can only help: after one step of ``w*`` the pursuers are somewhere in
``p_i + U``, so their reachable sets ``p_i(1) + s U`` lie inside the old ones
``p_i(0) + (s + 1) U``, and continuing ``w*`` from the new state still survives
``T* - 1`` more steps. The new bound is therefore at least ``T*_old - 1`` and the evader is
never captured before the bound of the starting state, against any strategy; whenever the
pursuers do not play the (unknowable) best response, the new bound is larger and the
evader gains. The previous escape is handed to the solver as a hint, so the search usually
starts at the answer and a step costs one exact level test.

Ties (several escapes with the same bound) are broken by the largest continuous reach
time ``min_i a_i(w)`` found by the solver's deterministic sample and pattern search, then
by the sample's fixed order; nothing is random, so ``reset``'s generator is not used.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from encircle._validate import as_int
from encircle.capture_bound import (
    DEFAULT_HORIZON,
    MAX_HORIZON,
    CaptureTimeBound,
    capture_time_bound_at,
)
from encircle.errors import UsageError
from encircle.evaders.base import Evader
from encircle.observation import Observation
from encircle.scenario import Limits

__all__ = ["DominanceEvader"]

#: Extra pattern-search iterations per step. None by default: the per-step sample already
#: holds the previous escape and the search pattern around it, so the escape is refined by
#: one pattern step per game step; the bound itself never depends on it.
DEFAULT_REFINE_ITERS = 0


class DominanceEvader(Evader):
    """Full speed (usually) along the escape of the certified capture-time lower bound.

    Parameters
    ----------
    horizon : int
        Largest step the per-step solve examines (an escape surviving it counts as
        surviving ``horizon + 1`` steps).
    refine_iters : int
        Pattern-search iterations on the continuous reach time per step (direction
        quality only).

    Attributes
    ----------
    last_bound : CaptureTimeBound or None
        The bound solved at the latest call (None before the first call).

    Notes
    -----
    A state that is already captured (a pursuer within ``r_c``) has no escape; the evader
    then stands still. With ``u_e > u_p`` the escape is computed over speeds up to ``u_p``
    (see :mod:`encircle.capture_bound`). With input noise the pursuers are given their
    true reach ``u_p + input_noise`` per step (``limits.input_noise``, read by
    :func:`~encircle.capture_bound.capture_time_bound_at`).
    """

    name = "dominance"

    def __init__(self, *, horizon: int = DEFAULT_HORIZON, refine_iters: int = DEFAULT_REFINE_ITERS):
        super().__init__()
        self.horizon = as_int(horizon, "horizon", minimum=1, maximum=MAX_HORIZON)
        self.refine_iters = as_int(refine_iters, "refine_iters", minimum=0, maximum=100_000)
        self.last_bound: CaptureTimeBound | None = None
        self._hint: NDArray[np.float64] | None = None

    def reset(self, observation: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Store the limits; forget the previous game's escape."""
        super().reset(observation, limits, rng)
        self.last_bound = None
        self._hint = None

    def __call__(self, observation: Observation) -> NDArray[np.float64]:
        """The escape ``w*`` from the current state (a fresh ``(2,)`` array in ``W``)."""
        W = self._speed_set(observation)
        limits = self.limits
        if limits is None:  # pragma: no cover - _speed_set raised already
            raise UsageError(f"evader {self.name!r} used before reset()")
        if W.radius == 0.0:
            return np.zeros(2)
        bound = capture_time_bound_at(
            observation.pursuers,
            observation.evader,
            limits,
            horizon=self.horizon,
            hint=self._hint,
            refine_iters=self.refine_iters,
        )
        self.last_bound = bound
        if bound.steps == 0:
            self._hint = None
            return np.zeros(2)
        self._hint = bound.direction
        return np.array(bound.direction, dtype=float)
