"""The dominance evader after the fast paths of issue 14: the same escapes, still escapes.

Per step of a simulated paper episode, the evader's input is compared bit for bit with a
fresh solve from plain lists (which goes through the validator and none of the array fast
paths of the entry point), and the escape it plays is checked directly against the
capture condition: from that state, no pursuer's reachable set ``p_i + s U`` comes within
``r_c`` of ``e + s w`` before the claimed bound.
"""

from __future__ import annotations

import numpy as np
import pytest

import encircle
from encircle import Scenario
from encircle.capture_bound import capture_time_bound_at
from encircle.evaders.dominance import DominanceEvader
from encircle.game import project_input
from encircle.observation import Observation

NORMS = ("inf", "2")


def _clear(P, e, w, s, up, rc, norm):
    """min_i dist_2(e + s w, p_i + s U) - r_c, directly."""
    y = e + s * w - P
    if norm == "2":
        dist = np.maximum(np.linalg.norm(y, axis=1) - s * up, 0.0)
    else:
        dist = np.linalg.norm(y - np.clip(y, -s * up, s * up), axis=1)
    return float(dist.min()) - rc


@pytest.mark.parametrize("norm", NORMS)
def test_episode_steps_match_a_validated_solve_and_escape(norm):
    sc = Scenario.paper(norm)
    ep = encircle.simulate(sc, "direct-charge", "dominance", seed=0)
    lim = sc.limits
    up, rc = lim.pursuer.radius, lim.capture_radius
    ev = DominanceEvader()
    obs0 = Observation.make(0, ep.evader[0], ep.pursuers[0])
    ev.reset(obs0, lim, np.random.default_rng(0))
    hint = None
    previous = None
    steps = len(ep.evader_inputs)
    assert steps > 10
    for t in range(steps):
        P, e = ep.pursuers[t], ep.evader[t]
        u = ev(Observation.make(t, e, P))
        # what the game played: the evader's output projected onto W (an ulp at most)
        assert project_input(lim.evader, u).tobytes() == ep.evader_inputs[t].tobytes()
        ref = capture_time_bound_at(
            P.tolist(),
            e.tolist(),
            lim,
            hint=None if hint is None else hint.tolist(),
            refine_iters=0,
        )
        bound = ev.last_bound
        assert bound is not None
        assert bound.steps == ref.steps
        assert bound.direction.tobytes() == ref.direction.tobytes()
        assert bound.target.tobytes() == ref.target.tobytes()
        if ref.steps == 0:
            break
        hint = ref.direction
        # (a) of the theorem, checked directly for the escape played
        for s in range(1, min(ref.steps, 60)):
            assert _clear(P, e, ref.direction, s, up, rc, norm) > 0.0
        # re-planning never loses more than the step just played
        if previous is not None:
            assert ref.steps >= previous - 1
        previous = ref.steps
