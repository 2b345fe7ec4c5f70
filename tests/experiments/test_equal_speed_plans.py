"""The built-in equal-speed plan (issue 13, docs/capture.md §3): at u_p = u_e every straight
and widest-gap game is captured within its 10,000 steps, with the evader in the closed hull
of the pursuers at every step, through the sweep's own path (batched engine, 2 workers)."""

from __future__ import annotations

from pathlib import Path

import pytest

from encircle.experiments import ResultStore, load_plan
from encircle.experiments.executors import ProcessExecutor, run_sweep


@pytest.mark.slow
def test_every_equal_speed_game_is_captured_with_encirclement_kept(tmp_path: Path) -> None:
    """160 episodes, about 3 minutes on 2 cores."""
    plan = load_plan("equal-speed")
    assert {e.speed_ratio for e in plan.episodes()} == {1.0}
    with ResultStore(tmp_path / "eq.sqlite") as store:
        run_sweep(plan, store, ProcessExecutor(2))
        rows = store.rows()
    assert len(rows) == plan.size == 160
    for row in rows:
        assert row["status"] == "played", row["id"]
        assert row["captured"] and row["capture_step"] <= 10_000, row["id"]
        assert row["encirclement_kept"] and row["min_hull_margin"] >= 0.0, row["id"]
        assert row["solver_failures"] == 0, row["id"]
