"""Pursuit strategies and their registry.

Registered names: ``"egp-tmpc"`` (Algorithm 2 with the first-step tube and a centred
EGP), ``"egp-tmpc-paper"`` (the paper's eq. (ERPQP) and eq. (TMPCOp) as written; Algorithm 2's
guardian rule with ``guardian_rule="farthest"``), ``"voronoi"`` (the Voronoi
partition baseline) and ``"direct-charge"``. Every factory takes keyword options only,
``factory(**options)`` (the contract of the evaders' registry too).

Double-integrator scenarios (``scenario.double_integrator``): :func:`make_strategy` with
``"egp-tmpc"`` builds :class:`~encircle.strategies.egp_tmpc_di.EGPTubeMPCDI` (Algorithm 2
with the RPI tube; the registered factory stays the single-integrator one), ``"voronoi"``
and ``"direct-charge"`` track their velocities under the acceleration bound, and
``"egp-tmpc-paper"`` (the paper's single-integrator QP) is refused.
"""

from __future__ import annotations

from typing import Any

from encircle.errors import RegistryError, ValidationError
from encircle.registry import Registry, check_options
from encircle.scenario import Scenario
from encircle.strategies.base import PursuitStrategy
from encircle.strategies.direct_charge import DirectCharge
from encircle.strategies.egp_tmpc import EGPTubeMPC
from encircle.strategies.egp_tmpc_di import EGPTubeMPCDI
from encircle.strategies.voronoi import VoronoiPartition

__all__ = [
    "STRATEGIES",
    "PursuitStrategy",
    "DirectCharge",
    "EGPTubeMPC",
    "EGPTubeMPCDI",
    "VoronoiPartition",
    "make_strategy",
]

STRATEGIES: Registry[PursuitStrategy] = Registry("strategy")


def _egp_tmpc(**options: Any) -> PursuitStrategy:
    check_options(EGPTubeMPC, options, "strategy 'egp-tmpc'")
    return EGPTubeMPC(**options)


def _egp_tmpc_paper(**options: Any) -> PursuitStrategy:
    for key in ("formulation", "partition"):
        if key in options:
            raise ValidationError(f"egp-tmpc-paper fixes {key!r}; use egp-tmpc to choose it")
    check_options(EGPTubeMPC, options, "strategy 'egp-tmpc-paper'")
    strategy = EGPTubeMPC(formulation="paper", partition="paper", **options)
    strategy.name = "egp-tmpc-paper"
    return strategy


def _direct_charge(**options: Any) -> PursuitStrategy:
    if options:
        raise ValidationError(f"direct-charge takes no options, got {sorted(options)}")
    return DirectCharge()


def _voronoi(**options: Any) -> PursuitStrategy:
    check_options(VoronoiPartition, options, "strategy 'voronoi'")
    return VoronoiPartition(**options)


STRATEGIES.register(
    "egp-tmpc",
    _egp_tmpc,
    summary="Algorithm 2 with a first-step tube and centred EGP (guaranteed, faster)",
)
STRATEGIES.register(
    "egp-tmpc-paper",
    _egp_tmpc_paper,
    summary="Algorithm 2 with the paper's eq. (ERPQP) + eq. (TMPCOp) as written",
)
STRATEGIES.register("direct-charge", _direct_charge, summary="full speed at the evader")
STRATEGIES.register(
    "voronoi",
    _voronoi,
    summary="Voronoi partition: neighbours to their shared-edge midpoints, others at the evader",
)


def _egp_tmpc_di(**options: Any) -> PursuitStrategy:
    check_options(EGPTubeMPCDI, options, "strategy 'egp-tmpc' (double integrator)")
    return EGPTubeMPCDI(**options)


def _egp_tmpc_paper_di(**options: Any) -> PursuitStrategy:
    raise ValidationError(
        "egp-tmpc-paper is the paper's single-integrator QP (eq. TMPCOp); on a scenario with "
        "dynamics = 'double-integrator' use 'egp-tmpc' (the tube with an RPI error set)"
    )


#: What a registered name builds on a double-integrator scenario, where it differs.
_DI_DISPATCH = {"egp-tmpc": _egp_tmpc_di, "egp-tmpc-paper": _egp_tmpc_paper_di}

#: Strategies that read the tube settings (``tube`` option) a scenario file may carry.
_TUBE_STRATEGIES = ("egp-tmpc", "egp-tmpc-paper")


def make_strategy(
    spec: str | PursuitStrategy, scenario: Scenario | None = None, **options: Any
) -> PursuitStrategy:
    """A strategy from a registered name or an instance as is.

    Every registered factory takes keyword options only (``factory(**options)``, the same
    contract as evaders). ``scenario`` supplies the options its file gives for the named
    strategy (for egp-tmpc: the ``[tube]`` table); explicit ``options`` take precedence.

    On a double-integrator scenario ``"egp-tmpc"`` gives :class:`EGPTubeMPCDI` and
    ``"egp-tmpc-paper"`` is an error (module docstring).

    Raises
    ------
    ValidationError
        ``"egp-tmpc-paper"`` on a double-integrator scenario, a bad ``spec``, a
        ``scenario`` that is not a :class:`~encircle.scenario.Scenario` (nor None), or an
        option the strategy does not take (the message lists the ones it does).
    RegistryError
        ``spec`` is not a registered name, or its factory returned something that is not a
        :class:`PursuitStrategy` (the rule for a strategy object given as is).
    """
    given: object = scenario  # callers without type checking pass anything
    if given is not None and not isinstance(given, Scenario):
        hint = (
            f" (load one with encircle.load_scenario({given!r}))" if isinstance(given, str) else ""
        )
        raise ValidationError(
            f"scenario must be a Scenario or None, got {given!r} ({type(given).__name__}){hint}"
        )
    if isinstance(spec, PursuitStrategy):
        if options:
            raise ValidationError("options are only accepted with a strategy name")
        return spec
    if isinstance(spec, str):
        if scenario is not None and scenario.double_integrator and spec in _DI_DISPATCH:
            factory = _DI_DISPATCH[spec]
        else:
            factory = STRATEGIES.get(spec)
        merged = dict(scenario.strategy_options(spec)) if scenario is not None else {}
        merged.update(options)
        check_options(factory, merged, f"strategy {spec!r}")
        built: object = factory(**merged)
        if not isinstance(built, PursuitStrategy):
            raise RegistryError(
                f"strategy {spec!r}: its registered factory returned {type(built).__name__} "
                f"{_short(built)}, not a PursuitStrategy (register a PursuitStrategy subclass "
                "or a function that returns an instance of one)"
            )
        return built
    raise ValidationError(f"strategy must be a registered name or a PursuitStrategy, got {spec!r}")


def _short(value: object, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
