"""Tube MPC of one sector (Section IV-B), one job per module.

* :mod:`.sets`: tightened sets ``X_bar``, ``U_bar``, the error set ``S``; the margin and
  every safe-side choice (the only place they live);
* :mod:`.qp`: eq. (TMPCOp) condensed, as a QP parametric in the state;
* :mod:`.solvers`: QP backends behind one interface, and their registry;
* :mod:`.explicit`: the certified explicit-law cache (exact multi-parametric laws);
* :mod:`.controller`: :class:`SectorTube`, eq. (TMPCOp) + eq. (rtmpc_ctrl_law) and the
  recursively feasible fallbacks (the paper's and the first-step formulation);
* :mod:`.batch`: :class:`TubeBatch`, many states of one sector per call;
* :mod:`.rpi` and :mod:`.double_integrator`: the RPI error set and the tube
  (:class:`DITube`) of a double-integrator guardian.

Imports go one way: ``sets -> qp -> explicit -> controller -> batch`` (``solvers`` under
``controller`` and ``batch``; ``rpi -> double_integrator``).
"""

from encircle.tube.batch import BatchSolution, TubeBatch
from encircle.tube.controller import FORMULATIONS, MAX_LAWS, SectorTube, TubeStep
from encircle.tube.double_integrator import DITube
from encircle.tube.explicit import (
    DOMAIN_STEPS,
    DUAL_TOL,
    LAW_AGREE_TOL,
    PRIMAL_TOL,
    PRUNE_RTOL,
    LawCache,
)
from encircle.tube.qp import ParametricQP, build_qp
from encircle.tube.sets import TUBE_MARGIN, TubeSets, tightened_halfplanes, tube_sets
from encircle.tube.solvers import DEFAULT_SOLVER, SOLVERS, QPBackend, QPResult

__all__ = [
    "BatchSolution",
    "DEFAULT_SOLVER",
    "DITube",
    "FORMULATIONS",
    "DOMAIN_STEPS",
    "DUAL_TOL",
    "LAW_AGREE_TOL",
    "LawCache",
    "MAX_LAWS",
    "PRIMAL_TOL",
    "PRUNE_RTOL",
    "ParametricQP",
    "QPBackend",
    "QPResult",
    "SOLVERS",
    "SectorTube",
    "TUBE_MARGIN",
    "TubeBatch",
    "TubeSets",
    "TubeStep",
    "build_qp",
    "tightened_halfplanes",
    "tube_sets",
]
