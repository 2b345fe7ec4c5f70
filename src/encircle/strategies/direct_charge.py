"""The "Direct Charge" baseline of Section V: every pursuer at full speed at the evader.

With double-integrator pursuers (``limits.accel_limit`` set) the same desired velocity is
tracked under the acceleration bound, ``a = sat_A(v_des - v)``
(:mod:`encircle.strategies._di_tracking`, which proves that the velocity bound is kept).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from encircle.errors import UsageError
from encircle.observation import Observation
from encircle.scenario import Limits
from encircle.sets import InputSet
from encircle.strategies._di_tracking import accel_set, di_velocities, track_velocity
from encircle.strategies.base import PursuitStrategy, check_observation, check_reset

__all__ = ["DirectCharge", "direct_charge_inputs"]


def direct_charge_inputs(
    pursuers: NDArray[np.float64], evader: NDArray[np.float64], U: InputSet
) -> NDArray[np.float64]:
    """Full speed (boundary of ``U``) straight at the evader's current position.

    No overshoot: a pursuer closer than one step lands exactly on the evader. Used by the
    baseline and by the chasers of Algorithm 2.
    """
    return U.toward(evader - pursuers)


class DirectCharge(PursuitStrategy):
    """Direct Charge: ``u^i = full speed toward e(t)``, no coordination, no encirclement.

    Double-integrator pursuers track that velocity: ``a^i = sat_A(u^i - v^i)``.
    """

    name = "direct-charge"

    def __init__(self) -> None:
        self._U: InputSet | None = None
        self._A: InputSet | None = None

    def reset(self, observation: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Store the pursuers' input set (and acceleration set, for double integrators)."""
        check_reset(observation, limits, self.name)
        self._U = limits.pursuer
        self._A = accel_set(limits)

    def act(self, observation: Observation) -> NDArray[np.float64]:
        """Inputs (accelerations for double integrators) of all pursuers, shape ``(N, 2)``."""
        if self._U is None:
            raise UsageError("DirectCharge.act called before reset")
        check_observation(observation, self.name)
        u = direct_charge_inputs(observation.pursuers, observation.evader, self._U)
        if self._A is None:
            return u
        return track_velocity(u, di_velocities(observation, self.name), self._A)
