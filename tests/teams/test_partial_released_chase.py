"""With partial=True, pursuers released to an evader that had no team chase it (Direct Charge).

Found by a review: they were recorded in its team but never moved, and it escaped.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import encircle
from encircle.teams import simulate_teams

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

SCENARIO = encircle.Scenario(
    name="idle",
    pursuers=[[-95, 45], [-80, -55], [-30, 60], [-10, -50], [-100, 0]],
    evaders=[[-45, 0], [60, 0]],
    evader_speeds=[1.0, 0.5],
    pursuer_speed=1.1,
    evader_speed=1.0,
    capture_radius=5.0,
    norm="inf",
    max_steps=400,
)


def test_released_pursuers_charge_the_uncovered_evader_and_catch_it() -> None:
    ep = simulate_teams(SCENARIO, "egp-tmpc", "straight", seed=0, partial=True)
    first = ep.capture_steps[0]
    assert first is not None and list(ep.team_of[0]) == [0] * 5  # evader 1 had no team
    assert all(int(k) == 1 for k in ep.team_of[first + 1])
    # every step after the release: each pursuer at full speed straight at evader 1, in the
    # box norm (the direction scaled to |u|_inf = u_p; closer than one step: onto it)
    end = ep.capture_steps[1] if ep.capture_steps[1] is not None else ep.steps
    for t in range(first + 1, end):
        d = ep.evaders[t, 1] - ep.pursuers[t]
        reach = np.abs(d).max(axis=1, keepdims=True)
        want = np.where(reach <= 1.1, d, d * (1.1 / reach))
        np.testing.assert_allclose(ep.pursuer_inputs[t], want, rtol=1e-12, atol=1e-12)
    assert ep.capture_steps[1] is not None  # caught: 0.5 against 1.1


def test_an_assignment_of_another_team_size_is_refused() -> None:
    from encircle.assignment import assign_exact
    from encircle.errors import ValidationError

    sc = encircle.load_scenario(
        Path(__file__).resolve().parents[2] / "examples" / "teams.toml"
    ).with_(max_steps=60)
    nine = assign_exact(sc.pursuers[:9], sc.evader_positions)
    with pytest.raises(ValidationError) as err:
        simulate_teams(sc, "egp-tmpc", "split", seed=0, assignment=nine)
    assert str(err.value).startswith(
        f"the given assignment does not split this game's {sc.n_pursuers} pursuers: pursuers [9]"
    )
    whole = assign_exact(sc.pursuers, sc.evader_positions)
    ep = simulate_teams(sc, "egp-tmpc", "split", seed=0, assignment=whole)
    assert ep.steps > 0


def test_the_command_line_plays_a_partial_split_and_names_team_policies(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from tests.references import one_error_line

    from encircle.cli import main

    path = tmp_path / "idle.toml"
    path.write_text(SCENARIO.to_toml())
    out = str(tmp_path / "out")
    assert main(["run", "--scenario", str(path), "--out", out, "--quiet", "--no-plot"]) == 2
    assert "(encircle run --partial) to guarantee" in one_error_line(capsys.readouterr().err)
    status = main(["run", "--scenario", str(path), "--out", out, "--quiet", "--partial"])
    assert status == 0
    assert main(["run", "--partial", "--out", out, "--quiet"]) == 2
    assert "--partial applies to scenarios with several evaders" in one_error_line(
        capsys.readouterr().err
    )
    teams = str(EXAMPLES / "teams.toml")
    assert main(["run", "--scenario", teams, "--evader", "nosuch", "--out", out]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "a team policy (shared-gap, split, team-look-ahead)" in line and "widest-gap" in line


def test_an_assignment_naming_no_pursuer_of_the_game_says_so() -> None:
    import dataclasses

    import pytest

    from encircle.assignment import assign_exact
    from encircle.errors import ValidationError

    sc = encircle.load_scenario(EXAMPLES / "teams.toml").with_(max_steps=60)
    whole = assign_exact(sc.pursuers, sc.evader_positions)
    bad = dataclasses.replace(whole, unassigned=(-1,))
    with pytest.raises(ValidationError, match=r"indices \[-1\] are not pursuers 0\.\.9"):
        simulate_teams(sc, "egp-tmpc", "split", seed=0, assignment=bad)
