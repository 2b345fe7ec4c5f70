"""TeamEpisode files: schema 2 round trips, schema 1 files read as E = 1."""

from __future__ import annotations

import json

import numpy as np
import pytest

from encircle.errors import EpisodeFormatError
from encircle.scenario import Scenario
from encircle.simulate import simulate
from encircle.teams import SCHEMA, TeamEpisode, load_team_episode, simulate_teams

SC2 = Scenario(
    pursuers=[
        [-60, 20],
        [-60, -20],
        [-20, 20],
        [-20, -20],
        [20, 20],
        [20, -20],
        [60, 20],
        [60, -20],
        [0, 40],
    ],
    evaders=[[-40, 0], [40, 0]],
    max_steps=30,
    name="pair",
)

ARRAYS = (
    "pursuers",
    "evaders",
    "pursuer_inputs",
    "evader_inputs",
    "active",
    "guaranteed",
    "encircled",
    "hull_margin",
    "team_of",
    "guardian",
)


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_schema_2_round_trip(tmp_path, suffix: str) -> None:
    ep = simulate_teams(SC2, "egp-tmpc", "split", seed=2, max_steps=12)
    path = ep.save(tmp_path / f"game{suffix}")
    back = load_team_episode(path)
    for name in ARRAYS:
        assert np.array_equal(getattr(ep, name), getattr(back, name), equal_nan=True), name
    assert back.capture_steps == ep.capture_steps
    assert back.scenario == ep.scenario and back.assignment == ep.assignment
    if suffix == ".json":
        assert json.loads(path.read_text())["schema"] == SCHEMA


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_schema_1_file_loads_as_one_evader(tmp_path, suffix: str) -> None:
    one = simulate(Scenario.paper(), "egp-tmpc", "widest-gap", seed=0, max_steps=20)
    path = one.save(tmp_path / f"old{suffix}")
    ep = TeamEpisode.load(path)
    assert ep.n_evaders == 1
    assert np.array_equal(ep.evaders[:, 0], one.evader)
    assert np.array_equal(ep.pursuers, one.pursuers)
    assert np.array_equal(ep.hull_margin[:, 0], one.hull_margin)
    assert ep.capture_steps == (one.capture_step,)
    assert ep.losses == () and ep.guaranteed.all()
    assert set(np.flatnonzero(ep.guardian[0])) == set(one.info["guardians"])


def test_bad_files_one_line(tmp_path) -> None:
    bad = tmp_path / "x.json"
    bad.write_text(json.dumps({"schema": "encircle.episode/9"}))
    with pytest.raises(EpisodeFormatError, match=r"expected 'encircle\.episode/2'"):
        load_team_episode(bad)
    junk = tmp_path / "y.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(EpisodeFormatError) as info:
        load_team_episode(junk)
    assert "\n" not in str(info.value)


def test_summary_lines() -> None:
    ep = simulate_teams(SC2, "voronoi", "straight", seed=0, max_steps=5)
    lines = ep.summary().splitlines()
    assert len(lines) == 3 and "evader 1" in lines[2]
