"""A plan's ``[scenario]`` may set the robustness fields of a scenario file.

``position_noise``, ``input_noise``, ``noise`` and ``encirclement_margin`` reach every
sampled start; they are written (and fingerprinted) only when set, so a plan without them
keeps its fingerprint. The stored rows of a noisy sweep, batched or one by one, are the
outcomes ``simulate`` gives each episode.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

import encircle
from encircle.errors import EncircleError, PlanError
from encircle.experiments import Plan, ResultStore, make_executor, run_sweep

TEXT = """
name = "noisy"
seeds = 3
[axes]
family = ["uniform"]
strategy = ["egp-tmpc", "voronoi"]
evader = ["widest-gap"]
norm = ["inf", "2"]
speed_ratio = [1.450001]
[scenario]
max_steps = 60
position_noise = 0.1
input_noise = 0.05
noise = "adversarial"
encirclement_margin = 0.1
"""


def test_the_fields_reach_every_start_and_survive_the_round_trip() -> None:
    plan = Plan.from_toml_text(TEXT, source="noisy.toml")
    for spec in plan.episodes():
        sc = spec.scenario()
        assert (sc.position_noise, sc.input_noise, sc.noise, sc.encirclement_margin) == (
            0.1,
            0.05,
            "adversarial",
            0.1,
        )
    again = Plan.from_toml_text(plan.to_toml(), source="again")
    assert again.fingerprint == plan.fingerprint
    clean = Plan.from_toml_text(TEXT.split("position_noise")[0], source="clean")
    assert clean.fingerprint != plan.fingerprint
    assert "position_noise" not in clean.to_toml() and "position_noise" in plan.to_toml()


def test_bad_values_name_the_field() -> None:
    with pytest.raises(PlanError, match="position_noise"):
        Plan.from_toml_text(TEXT.replace("position_noise = 0.1", "position_noise = -1"))
    with pytest.raises(PlanError, match="noise"):
        Plan.from_toml_text(TEXT.replace('"adversarial"', '"loud"'))


@pytest.mark.parametrize("batch", [True, False])
def test_a_noisy_sweep_stores_simulates_outcomes(tmp_path: Path, batch: bool) -> None:
    plan = Plan.from_toml_text(TEXT, source="noisy.toml")
    path = tmp_path / "n.sqlite"
    with ResultStore(path) as store:
        run_sweep(plan, store, make_executor("serial"), batch=batch)
    db = sqlite3.connect(path)
    rows = {
        r[0]: r[1:]
        for r in db.execute("SELECT id, status, captured, steps, min_hull_margin FROM episodes")
    }
    played = 0
    for spec in plan.episodes():
        try:
            ep = encircle.simulate(spec.scenario(), spec.strategy, spec.evader, seed=spec.seed)
        except EncircleError:
            assert rows[spec.id][0] != "ok"
            continue
        played += 1
        _, captured, steps, margin = rows[spec.id]
        assert (bool(captured), steps) == (ep.captured, ep.steps)
        assert margin == float(ep.hull_margin.min())
        if spec.strategy == "egp-tmpc":
            assert margin >= 0.1  # the promised margin, under adversarial noise
    assert played >= 6
