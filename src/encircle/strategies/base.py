"""The interface every pursuit strategy implements.

A strategy is reset once per episode, then asked for the whole team's inputs at every
step (``u = strategy.act(observation)``), as in do-mpc's ``make_step``. It never sees the
evader's input (the information structure of Problem 1).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle.observation import Observation, check_observation
from encircle.scenario import Limits, check_reset

__all__ = ["PursuitStrategy", "check_observation", "check_reset"]


class PursuitStrategy(ABC):
    """Base class of pursuit strategies.

    Subclasses implement :meth:`reset` and :meth:`act`; :meth:`info` and
    :attr:`solver_failures` have defaults.
    """

    #: Registered name of the strategy.
    name: str = "strategy"

    @abstractmethod
    def reset(self, observation: Observation, limits: Limits, rng: np.random.Generator) -> None:
        """Prepare for an episode that starts at ``observation``.

        Everything that does not change between steps (partitions, QP matrices, solver
        workspaces) is built here.
        """

    @abstractmethod
    def act(self, observation: Observation) -> NDArray[np.float64]:
        """Inputs of all pursuers for this step, shape ``(N, 2)``, each inside ``U``.

        ``act`` may update the strategy's internal state (e.g. egp-tmpc's history of the
        evader's headings and its re-partitioning), so calling it twice on the same
        observation may give different inputs; to predict what a strategy would do, ask a
        copy (``copy.deepcopy(strategy)``) and leave the original untouched.
        """

    def info(self) -> dict[str, Any]:
        """JSON-serialisable facts about the episode so far (partition, roles, ...)."""
        return {}

    @property
    def solver_failures(self) -> int:
        """Number of steps on which a QP failed and a fallback input was used."""
        return 0
