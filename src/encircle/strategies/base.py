"""The interface every pursuit strategy implements.

A strategy is reset once per episode, then asked for the whole team's inputs at every
step (``u = strategy.act(observation)``), as in do-mpc's ``make_step``. It never sees the
evader's input (the information structure of Problem 1).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle._validate import _short
from encircle.errors import ValidationError
from encircle.observation import Observation
from encircle.scenario import Limits

__all__ = ["PursuitStrategy", "check_observation"]


def check_observation(observation: Observation, who: str) -> None:
    """Refuse an observation a strategy cannot act on (shapes, non-finite values).

    ``Observation(...)`` itself checks nothing; :meth:`Observation.make` checks, and the
    library's own loops build observations of state they have validated
    (:func:`encircle.observation.checked_observation`): both are marked, and pass at once.
    A strategy used by hand gets whatever its caller built, so the built-in strategies
    call this first: a NaN never becomes a move. An unmarked observation costs one sum in
    the common case (finite values cannot sum to a non-finite one below ``1e300``);
    anything else is looked at field by field.

    Parameters
    ----------
    observation : Observation
    who : str
        The strategy's name, for the message.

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
