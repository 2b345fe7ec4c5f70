"""Verification: try to break the guarantee, bound the capture time, run campaigns.

Verification: a falsifier that searches for escapes, a capture-time bound, a start sampler.

The paper's claim is a guarantee (Sec. IV-B): under Algorithm 2 the evader stays in the
pursuers' convex hull at every step, *whatever* it does inside ``W``. This module tries to
break that claim, for any registered strategy, and reports what it found.

=========================  ===============================================================
module                     what it holds
=========================  ===============================================================
:mod:`.falsifier`          :func:`falsify`: searches evader input sequences for an escape
:mod:`.bounds`             :func:`capture_bound`: a proven upper bound on the capture step
:mod:`.campaign`           :func:`sample_encircled_start`, :func:`check_guarantee`
:mod:`.teams`              :func:`falsify_teams`: the search with ``E`` evaders and teams
=========================  ===============================================================
"""

from encircle.verify.bounds import CaptureBound, capture_bound
from encircle.verify.campaign import GuaranteeReport, check_guarantee, sample_encircled_start
from encircle.verify.falsifier import (
    METHODS,
    FalsifierConfig,
    FalsifierResult,
    SequenceEvader,
    extreme_inputs,
    falsify,
)
from encircle.verify.teams import (
    TeamFalsifierResult,
    TeamSequenceEvader,
    falsify_teams,
)

__all__ = [
    "METHODS",
    "SequenceEvader",
    "FalsifierConfig",
    "FalsifierResult",
    "falsify",
    "CaptureBound",
    "capture_bound",
    "sample_encircled_start",
    "extreme_inputs",
    "GuaranteeReport",
    "check_guarantee",
    "TeamFalsifierResult",
    "TeamSequenceEvader",
    "falsify_teams",
]
