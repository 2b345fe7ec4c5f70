"""The paper's dynamics, eq. (1): ``p(t+1) = p(t) + u(t)``."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from encircle.dynamics.base import Dynamics

__all__ = ["SingleIntegrator", "SINGLE_INTEGRATOR"]


class SingleIntegrator(Dynamics):
    """Single integrator of eq. (1): the state is the position, the input a velocity."""

    name = "single-integrator"
    state_dim = 2

    def step(
        self,
        state: NDArray[np.float64],
        u: NDArray[np.float64],
        out: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """``state + u`` (one IEEE addition per coordinate), into ``out`` if given."""
        if out is None:
            res: NDArray[np.float64] = np.add(state, u)
            return res
        np.add(state, u, out=out)
        return out

    def position(self, state: NDArray[np.float64]) -> NDArray[np.float64]:
        """The state itself."""
        return state

    def initial_state(self, position: NDArray[np.float64]) -> NDArray[np.float64]:
        """A copy of ``position``."""
        return np.array(position, dtype=float)

    def matrices(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(I, I)``."""
        return np.eye(2), np.eye(2)


#: The shared instance (the model has no parameters).
SINGLE_INTEGRATOR = SingleIntegrator()
