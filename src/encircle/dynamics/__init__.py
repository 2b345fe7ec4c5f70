"""Agent dynamics behind one interface (:class:`Dynamics`) and a registry.

Built in: ``"single-integrator"`` (eq. 1, the paper's) and ``"double-integrator"``
(position and velocity, bounded acceleration; its tube is
:mod:`encircle.tube.double_integrator`). A model registers a factory in
:data:`DYNAMICS`; :func:`make_dynamics` resolves a name.
"""

from __future__ import annotations

from encircle.dynamics.base import Dynamics
from encircle.dynamics.double_integrator import DOUBLE_INTEGRATOR, DoubleIntegrator
from encircle.dynamics.single_integrator import SINGLE_INTEGRATOR, SingleIntegrator
from encircle.registry import Registry

__all__ = [
    "DYNAMICS",
    "Dynamics",
    "SingleIntegrator",
    "SINGLE_INTEGRATOR",
    "DoubleIntegrator",
    "DOUBLE_INTEGRATOR",
    "make_dynamics",
]

#: Registered dynamics (factories taking no arguments).
DYNAMICS: Registry[Dynamics] = Registry("dynamics")
DYNAMICS.register("single-integrator", SingleIntegrator, summary="eq. (1): p(t+1) = p(t) + u(t)")
DYNAMICS.register(
    "double-integrator",
    DoubleIntegrator,
    summary="p(t+1) = p + v + a/2, v(t+1) = v + a (exact zero-order hold of p'' = a)",
)


def make_dynamics(spec: str | Dynamics) -> Dynamics:
    """A :class:`Dynamics` from a registered name, or an instance as is."""
    if isinstance(spec, Dynamics):
        return spec
    return DYNAMICS.get(spec)()
