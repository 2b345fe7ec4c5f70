r"""Velocity tracking under an acceleration bound: the baselines' double-integrator move.

A single-integrator strategy picks a desired velocity ``v_des`` in ``V = {||v|| <= u_p}``
(its input of eq. 1). A double integrator with velocity ``v`` in ``V`` and acceleration set
``A = {||a|| <= a_max}`` (the same norm) applies

``a = sat_A(v_des - v)``,

the Euclidean projection of the velocity error onto ``A``: the acceleration that brings
the next velocity ``v + a`` closest to ``v_des`` (exactly ``v_des`` when it is within one
step's reach). This is how Direct Charge, the Voronoi baseline and the chasers of the
double-integrator egp-tmpc run under the same dynamics.

The velocity bound is kept (proof)
----------------------------------
*Claim.* If ``v`` and ``v_des`` are in ``V`` then ``v + sat_A(v_des - v)`` is in ``V``, for
the box and for the disk.

*Disk.* ``sat_A(d) = lambda d`` with ``lambda = min(1, a_max / ||d||_2)`` in ``[0, 1]``, so
``v + a = (1 - lambda) v + lambda v_des`` is a convex combination of two points of the
convex set ``V``.

*Box.* The projection onto the box clips each coordinate:
``a_k = clip(v_des,k - v_k, -a_max, a_max)``, so ``v_k + a_k`` lies between ``v_k`` and
``v_des,k``, both in ``[-u_p, u_p]``; the box is the product of these intervals. QED.

In floating point ``v + a`` can leave ``V`` by one rounding; the game projects such a
velocity back (:meth:`encircle.game.Game.move_di`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from encircle.errors import ValidationError
from encircle.observation import Observation
from encircle.scenario import Limits
from encircle.sets import InputSet

__all__ = ["accel_set", "track_velocity", "di_velocities"]


def accel_set(limits: Limits) -> InputSet | None:
    """The acceleration set ``A`` of double-integrator pursuers, or None for single integrators."""
    if limits.accel_limit is None:
        return None
    return InputSet(float(limits.accel_limit), limits.norm)


def track_velocity(
    v_des: NDArray[np.float64], v: NDArray[np.float64], A: InputSet
) -> NDArray[np.float64]:
    """``sat_A(v_des - v)`` row-wise: the acceleration toward the desired velocity."""
    res: NDArray[np.float64] = np.asarray(A.project(np.asarray(v_des) - np.asarray(v)))
    return res


def di_velocities(observation: Observation, who: str) -> NDArray[np.float64]:
    """The observed velocities of double-integrator pursuers, or an error naming ``who``.

    Raises
    ------
    ValidationError
        If the observation carries no velocities (or not one per pursuer).
    """
    v = observation.pursuer_velocities
    if v is None:
        raise ValidationError(
            f"{who} was reset for double-integrator pursuers but the observation has no "
            f"pursuer_velocities"
        )
    if v.shape != observation.pursuers.shape:
        raise ValidationError(
            f"{who}: pursuer_velocities of shape {v.shape}, need {observation.pursuers.shape}"
        )
    return v
