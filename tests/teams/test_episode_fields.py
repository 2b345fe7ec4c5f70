"""A team episode file that lacks a field is refused with the field named."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import encircle
from encircle.errors import EpisodeFormatError
from encircle.teams import simulate_teams
from encircle.teams.episode import load_team_episode

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "teams.toml"


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    ep = simulate_teams(encircle.load_scenario(EXAMPLE), "egp-tmpc", "split", seed=0, max_steps=4)
    d = tmp_path_factory.mktemp("team")
    ep.save(d / "t.json")
    ep.save(d / "t.npz")
    return d / "t.json", d / "t.npz"


@pytest.mark.parametrize("field", ["evaders", "active", "team_of", "assignment", "info"])
def test_json_missing_field(saved: tuple[Path, Path], tmp_path: Path, field: str) -> None:
    data = json.loads(saved[0].read_text(encoding="utf-8"))
    del data[field]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(EpisodeFormatError, match=f"bad.json': missing field '{field}'$"):
        load_team_episode(bad)


@pytest.mark.parametrize("field", ["meta", "active", "hull_margin"])
def test_npz_missing_member(saved: tuple[Path, Path], tmp_path: Path, field: str) -> None:
    with np.load(saved[1], allow_pickle=False) as z:
        members = {k: z[k] for k in z.files if k != field}
    bad = tmp_path / "bad.npz"
    np.savez(bad, **members)  # type: ignore[arg-type]
    with pytest.raises(EpisodeFormatError, match=f"bad.npz': missing field '{field}'$"):
        load_team_episode(bad)


def test_complete_files_still_load(saved: tuple[Path, Path]) -> None:
    a, b = (load_team_episode(p) for p in saved)
    assert np.array_equal(a.evaders, b.evaders) and a.steps == b.steps == 4
