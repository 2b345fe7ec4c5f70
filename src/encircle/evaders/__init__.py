"""Evader policies and their registry.

An evader is any callable ``observation -> (2,) array`` (see :mod:`encircle.evaders.base`).
The built-in ones are registered in :data:`EVADERS` under their ``name``; options are
keyword arguments of the class::

    make_evader("straight", heading=0.0)
    EVADERS.get("random")(mode="uniform")

Evaders that cooperate (several evaders moved by one policy, for
:func:`encircle.teams.simulate_teams`) are in :mod:`encircle.evaders.coordinated` and
registered in :data:`TEAM_EVADERS` (``"split"``, ``"shared-gap"``, ``"team-look-ahead"``).
"""

from __future__ import annotations

from typing import Any, cast

from encircle.errors import RegistryError, ValidationError
from encircle.evaders.advanced import (
    LookAhead,
    MaxMin,
    Repulsion,
    VoronoiCentroid,
    VoronoiVertex,
    Zigzag,
)
from encircle.evaders.base import Evader, EvaderPolicy, ResettableEvader
from encircle.evaders.basic import FleeNearest, RandomEvader, Straight, WidestGap
from encircle.evaders.coordinated import (
    TEAM_EVADERS,
    OneEvader,
    PerEvader,
    SharedGap,
    Split,
    TeamEvader,
    TeamEvaderPolicy,
    TeamLookAhead,
    TeamObservation,
    make_team_evader,
)
from encircle.evaders.dominance import DominanceEvader
from encircle.registry import Registry, check_options

__all__ = [
    "EVADERS",
    "make_evader",
    "Evader",
    "EvaderPolicy",
    "ResettableEvader",
    "Straight",
    "FleeNearest",
    "WidestGap",
    "RandomEvader",
    "VoronoiCentroid",
    "VoronoiVertex",
    "Repulsion",
    "MaxMin",
    "Zigzag",
    "LookAhead",
    "DominanceEvader",
    "TEAM_EVADERS",
    "make_team_evader",
    "TeamObservation",
    "TeamEvaderPolicy",
    "TeamEvader",
    "Split",
    "SharedGap",
    "TeamLookAhead",
    "PerEvader",
    "OneEvader",
]

#: The built-in evaders by name.
EVADERS: Registry[Evader] = Registry("evader")
EVADERS.register(Straight.name, Straight, summary="full speed along a fixed heading")
EVADERS.register(
    FleeNearest.name, FleeNearest, summary="full speed directly away from the nearest pursuer"
)
EVADERS.register(
    WidestGap.name,
    WidestGap,
    summary="full speed along the bisector of the widest angular gap between pursuers",
)
EVADERS.register(
    RandomEvader.name,
    RandomEvader,
    summary="a random extreme point of (or uniform point in) the input set every step",
)
EVADERS.register(
    VoronoiCentroid.name,
    VoronoiCentroid,
    summary="toward the centroid of its own Voronoi cell (Zhou et al. 2016)",
)
EVADERS.register(
    VoronoiVertex.name,
    VoronoiVertex,
    summary="toward the farthest vertex of its own Voronoi cell",
)
EVADERS.register(
    Repulsion.name,
    Repulsion,
    summary="full speed along the inverse-distance weighted repulsion from all pursuers",
)
EVADERS.register(
    MaxMin.name,
    MaxMin,
    summary="the sampled move maximising the nearest distance after one Direct Charge step",
)
EVADERS.register(
    Zigzag.name,
    Zigzag,
    summary="square-wave weaving around the widest-gap escape direction",
)
EVADERS.register(
    LookAhead.name,
    LookAhead,
    summary="adversarial look-ahead: searches move sequences against a pursuer model",
)
EVADERS.register(
    DominanceEvader.name,
    DominanceEvader,
    summary="re-plans the certified capture-time lower-bound escape every step",
)


def make_evader(spec: Any, **options: Any) -> EvaderPolicy:
    """Resolve an evader specification to a policy.

    Parameters
    ----------
    spec : str or callable
        A registered name (see ``EVADERS.names()``), an :class:`Evader` subclass (which is
        instantiated), or any other callable ``observation -> (2,) array``, returned
        unchanged.
    **options
        Keyword options of the evader's class; only allowed with a name or a class.

    Returns
    -------
    EvaderPolicy
        The policy; call its ``reset(observation, limits, rng)`` first if it has one.

    Raises
    ------
    RegistryError
        ``spec`` is a string that is not registered (the message lists the names), or its
        registered factory returned something that is not callable (not an evader).
    ValidationError
        ``spec`` is neither a string nor callable, options are given with a callable, or
        an option is not accepted by the evader's class (the message lists the ones it
        accepts).
    """
    if isinstance(spec, str):
        factory = EVADERS.get(spec)
        check_options(factory, options, f"evader {spec!r}")
        built: object = factory(**options)
        if not callable(built):
            text = repr(built)
            text = text if len(text) <= 60 else text[:57] + "..."
            raise RegistryError(
                f"evader {spec!r}: its registered factory returned {type(built).__name__} "
                f"{text}, not an evader (a callable observation -> input, e.g. an Evader "
                "instance)"
            )
        return cast(EvaderPolicy, built)
    if isinstance(spec, type) and issubclass(spec, Evader):
        check_options(spec, options, f"evader {spec.__name__}")
        return spec(**options)
    if callable(spec):
        if options:
            raise ValidationError(
                f"options {sorted(options)} apply only to a registered evader name or an "
                f"Evader class, not to the callable {spec!r}"
            )
        return spec  # type: ignore[no-any-return]
    raise ValidationError(
        f"evader must be a registered name ({', '.join(EVADERS.names())}) or a callable, "
        f"got {spec!r}"
    )
