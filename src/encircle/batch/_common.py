"""What the batched strategies and evaders share: per-episode constants and helpers."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from encircle.observation import Observation, checked_observation
from encircle.scenario import Scenario

__all__ = ["EpisodeConstants", "observation", "unit_headings", "TWO_PI", "HEADING_SNAP"]

F64 = NDArray[np.float64]

TWO_PI = 2.0 * math.pi

#: Unit-heading components below this are exactly 0 (``_HEADING_SNAP`` of the evaders).
HEADING_SNAP = 1e-15


@dataclass(frozen=True, eq=False)
class EpisodeConstants:
    """The per-episode data of a batch that never changes during a game.

    Attributes
    ----------
    scenarios : list of Scenario
        One per episode.
    u_radius, w_radius : ndarray, shape (B,)
        ``u_{p,max}`` and ``u_{e,max}``.
    box : ndarray of bool, shape (B,)
        True for the infinity norm (the paper's box), False for the disk.
    capture_radius : ndarray, shape (B,)
        ``r_c``.
    """

    scenarios: list[Scenario]
    u_radius: F64
    w_radius: F64
    box: NDArray[np.bool_]
    capture_radius: F64

    def set(self, b: int, scenario: Scenario) -> None:
        """Replace episode ``b``'s scenario (a slot of a vector environment restarting)."""
        self.scenarios[b] = scenario
        self.u_radius[b] = float(scenario.limits.pursuer.radius)
        self.w_radius[b] = float(scenario.limits.evader.radius)
        self.box[b] = scenario.norm == "inf"
        self.capture_radius[b] = float(scenario.capture_radius)

    @classmethod
    def of(cls, scenarios: list[Scenario]) -> EpisodeConstants:
        """The constants of these scenarios (validated already)."""
        return cls(
            scenarios=list(scenarios),
            # the radii of ``s.limits`` (an InputSet keeps its radius as this float)
            u_radius=np.array([float(s.pursuer_speed) for s in scenarios]),
            w_radius=np.array([float(s.evader_speed) for s in scenarios]),
            box=np.array([s.norm == "inf" for s in scenarios], dtype=bool),
            capture_radius=np.array([float(s.capture_radius) for s in scenarios]),
        )


def _readonly_copy(a: F64) -> F64:
    c = np.array(a, dtype=float)
    c.setflags(write=False)
    return c


def observation(t: int, evader: F64, pursuers: F64) -> Observation:
    """What a scalar policy sees: read-only copies, as :meth:`encircle.game.Game.observe`."""
    return checked_observation(t, _readonly_copy(evader), _readonly_copy(pursuers))


def unit_headings(heading: F64) -> F64:
    """``(cos h, sin h)`` per heading with tiny components snapped to 0 (``_unit``).

    :func:`math.cos` and :func:`math.sin` per element, as the scalar evaders compute them
    on floats (NumPy's vectorised versions need not give the same bits everywhere).
    """
    hs = heading.tolist()
    n = len(hs)
    out = np.empty((n, 2))
    # the functions themselves mapped over the Python floats (no per-element tuples)
    out[:, 0] = np.fromiter(map(math.cos, hs), dtype=float, count=n)
    out[:, 1] = np.fromiter(map(math.sin, hs), dtype=float, count=n)
    out[np.abs(out) < HEADING_SNAP] = 0.0
    return out
