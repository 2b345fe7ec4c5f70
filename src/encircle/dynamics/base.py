"""The dynamics seam: how an agent's state moves under an input.

The paper's agents are single integrators (eq. 1): the state *is* the position and the
input is a velocity, ``p(t+1) = p(t) + u(t)`` with ``u`` in a box or disk (eq. 2). Richer
models (a double integrator with bounded acceleration) implement the same small
interface, so the game step (:mod:`encircle.game`), the simulator, the environments and
the experiments do not change when the dynamics do. What a tube MPC needs from a model is
the pair ``(A, B)`` of its discrete-time linear system ``x(t+1) = A x(t) + B u(t)``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import NDArray

__all__ = ["Dynamics"]


class Dynamics(ABC):
    """Discrete-time linear dynamics of one kind of agent, unit time step.

    Attributes
    ----------
    name : str
        Registered name (``"single-integrator"``).
    state_dim : int
        Length of one agent's state (2 for a single integrator: the position).
    """

    name: str = "dynamics"
    state_dim: int = 2

    @abstractmethod
    def step(
        self,
        state: NDArray[np.float64],
        u: NDArray[np.float64],
        out: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """The next state(s), row-wise (``(..., state_dim)``), written into ``out`` if given."""

    @abstractmethod
    def position(self, state: NDArray[np.float64]) -> NDArray[np.float64]:
        """The position part ``(..., 2)`` of state(s) (a view where possible)."""

    @abstractmethod
    def initial_state(self, position: NDArray[np.float64]) -> NDArray[np.float64]:
        """The state of agents that start at ``position`` (at rest where that applies)."""

    @abstractmethod
    def matrices(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(A, B)`` of ``x(t+1) = A x(t) + B u(t)``, as a tube MPC needs them."""
