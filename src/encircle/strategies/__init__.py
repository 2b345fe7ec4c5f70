"""Pursuit strategies and their registry.

Registered names: ``"egp-tmpc"`` (Algorithm 2 with the first-step tube and a centred
EGP), ``"egp-tmpc-paper"`` (Algorithm 2 exactly as written), ``"voronoi"`` (the Voronoi
partition baseline) and ``"direct-charge"``. Every factory takes keyword options only,
``factory(**options)`` (the contract of the evaders' registry too).
"""

from __future__ import annotations

from typing import Any

from encircle.errors import ValidationError
from encircle.registry import Registry
from encircle.scenario import Scenario
from encircle.strategies.base import PursuitStrategy
from encircle.strategies.direct_charge import DirectCharge
from encircle.strategies.egp_tmpc import EGPTubeMPC
from encircle.strategies.voronoi import VoronoiPartition

__all__ = [
    "STRATEGIES",
    "PursuitStrategy",
    "DirectCharge",
    "EGPTubeMPC",
    "VoronoiPartition",
    "make_strategy",
]

STRATEGIES: Registry[PursuitStrategy] = Registry("strategy")


def _egp_tmpc(**options: Any) -> PursuitStrategy:
    return EGPTubeMPC(**options)


def _egp_tmpc_paper(**options: Any) -> PursuitStrategy:
    for key in ("formulation", "partition"):
        if key in options:
            raise TypeError(f"egp-tmpc-paper fixes {key!r}; use egp-tmpc to choose it")
    strategy = EGPTubeMPC(formulation="paper", partition="paper", **options)
    strategy.name = "egp-tmpc-paper"
    return strategy


def _direct_charge(**options: Any) -> PursuitStrategy:
    if options:
        raise TypeError(f"direct-charge takes no options, got {sorted(options)}")
    return DirectCharge()


def _voronoi(**options: Any) -> PursuitStrategy:
    return VoronoiPartition(**options)


STRATEGIES.register(
    "egp-tmpc",
    _egp_tmpc,
    summary="Algorithm 2 with a first-step tube and centred EGP (guaranteed, faster)",
)
STRATEGIES.register(
    "egp-tmpc-paper",
    _egp_tmpc_paper,
    summary="Algorithm 2 exactly as the paper writes it: eq. (ERPQP) + eq. (TMPCOp)",
)
STRATEGIES.register("direct-charge", _direct_charge, summary="full speed at the evader")
STRATEGIES.register(
    "voronoi",
    _voronoi,
    summary="Voronoi partition: neighbours to their shared-edge midpoints, others at the evader",
)

#: Strategies that read the tube settings (``tube`` option) a scenario file may carry.
_TUBE_STRATEGIES = ("egp-tmpc", "egp-tmpc-paper")


def make_strategy(
    spec: str | PursuitStrategy, scenario: Scenario | None = None, **options: Any
) -> PursuitStrategy:
    """A strategy from a registered name or an instance as is.

    Every registered factory takes keyword options only (``factory(**options)``, the same
    contract as evaders). ``scenario`` supplies the options its file gives for the named
    strategy (for egp-tmpc: the ``[tube]`` table); explicit ``options`` take precedence.
    """
    if isinstance(spec, PursuitStrategy):
        if options:
            raise TypeError("options are only accepted with a strategy name")
        return spec
    if isinstance(spec, str):
        factory = STRATEGIES.get(spec)
        merged = dict(scenario.strategy_options(spec)) if scenario is not None else {}
        merged.update(options)
        return factory(**merged)
    raise ValidationError(f"strategy must be a registered name or a PursuitStrategy, got {spec!r}")
