"""Team evader policies: contracts, the single-evader checks, and what each one does."""

from __future__ import annotations

import numpy as np
import pytest

from encircle.errors import RegistryError, UsageError, ValidationError
from encircle.evaders import TEAM_EVADERS, OneEvader, SharedGap, Split, TeamLookAhead
from encircle.evaders.coordinated import TeamObservation, make_team_evader
from encircle.scenario import Scenario
from encircle.testing import check_evader


def obs() -> TeamObservation:
    P = np.array(
        [[-60, 20], [-60, -20], [-20, 20], [-20, -20], [20, 20], [20, -20], [60, 20], [60, -20]],
        dtype=float,
    )
    return TeamObservation(
        0,
        np.array([[-40.0, 0.0], [40.0, 0.0]]),
        P,
        (True, True),
        ((0, 1, 2, 3), (4, 5, 6, 7)),
        (1.0, 0.5),
    )


@pytest.mark.parametrize("name", ["split", "shared-gap", "team-look-ahead"])
def test_registered_and_shape(name: str) -> None:
    pol = make_team_evader(name)
    pol.reset(obs(), Scenario.paper().limits, np.random.default_rng(0))
    u = np.asarray(pol(obs()))
    assert u.shape == (2, 2) and np.all(np.isfinite(u))
    assert np.abs(u[1]).max() <= 0.5 + 1e-12  # each evader's own speed bound (box)
    assert name in TEAM_EVADERS


@pytest.mark.parametrize("factory", [Split, SharedGap, lambda: TeamLookAhead(samples=4, depth=2)])
def test_single_evader_contract(factory) -> None:
    check_evader(lambda: OneEvader(factory()), steps=6)


def test_split_runs_apart_and_shared_gap_converges_on_one_gap() -> None:
    o = obs()
    s = Split()
    s.reset(o, Scenario.paper().limits, np.random.default_rng(0))
    u = s(o)
    assert u[0, 0] < 0 < u[1, 0]  # away from each other along x
    g = SharedGap()
    g.reset(o, Scenario.paper().limits, np.random.default_rng(0))
    v = g(o)
    # both head for one target: the rays e_j + a_j v_j (a_j > 0) meet at one point
    a = np.linalg.solve(np.column_stack([v[0], -v[1]]), o.evaders[1] - o.evaders[0])
    assert np.all(a > 0)
    target = o.evaders[0] + a[0] * v[0]
    # ... outside evader 1's team hull (evader 1 at speed 0.5 is nearer its hull boundary)
    from scipy.spatial import ConvexHull

    h = ConvexHull(o.pursuers[[4, 5, 6, 7]])
    assert (h.equations[:, :2] @ target + h.equations[:, 2]).max() > 0


def test_look_ahead_is_seeded() -> None:
    o = obs()
    outs = []
    for _ in range(2):
        p = TeamLookAhead(samples=6, depth=2)
        p.reset(o, Scenario.paper().limits, np.random.default_rng(4))
        outs.append(p(o))
    assert np.array_equal(outs[0], outs[1])


def test_errors() -> None:
    with pytest.raises(UsageError):
        Split()(obs())
    with pytest.raises(RegistryError):
        make_team_evader("nope")
    with pytest.raises(ValidationError):
        TeamLookAhead(depth=0)
    with pytest.raises(ValidationError):
        OneEvader("split")  # type: ignore[arg-type]
