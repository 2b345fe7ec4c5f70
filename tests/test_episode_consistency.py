"""An episode file whose capture record or array lengths contradict each other is refused.

The capture record is checked against the file's own distances (the simulator's test: the
first frame with ``min ||p^i - e|| <= r_c``), recomputed here from the positions; a file
with one truncated array names the arrays that disagree instead of the shape one of them
would need.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from encircle import Scenario, load_episode, simulate
from encircle.errors import EpisodeFormatError


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    ep = simulate(Scenario.paper(), "egp-tmpc", "widest-gap", seed=0)
    path = tmp_path_factory.mktemp("ep") / "ep.json"
    ep.save(path)
    data = json.loads(path.read_text())
    # independently: the first frame where some pursuer is within r_c
    P, e = np.array(data["pursuers"]), np.array(data["evader"])
    d = np.hypot(*(P - e[:, None, :]).transpose(2, 0, 1)).min(axis=1)
    assert int(np.flatnonzero(d <= 5.0)[0]) == data["capture_step"] == ep.capture_step
    return path, data


def _write(tmp_path: Path, data: dict) -> Path:
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(data))
    return p


def test_the_simulators_files_load(saved: tuple[Path, dict], tmp_path: Path) -> None:
    path, _ = saved
    ep = load_episode(path)
    ep.save(tmp_path / "again.npz")
    assert load_episode(tmp_path / "again.npz").capture_step == ep.capture_step


def test_a_capture_step_before_any_pursuer_is_within_r_c(
    saved: tuple[Path, dict], tmp_path: Path
) -> None:
    _, data = saved
    bad = dict(data, capture_step=2)
    with pytest.raises(
        EpisodeFormatError, match=r"capture_step 2 contradicts nearest_distance: .* > r_c = 5\.0"
    ):
        load_episode(_write(tmp_path, bad))


def test_not_captured_though_a_pursuer_is_within_r_c(
    saved: tuple[Path, dict], tmp_path: Path
) -> None:
    _, data = saved
    T = len(data["evader"]) - 1  # the last frame is the capture
    bad = dict(data, captured=False, capture_step=None)
    with pytest.raises(EpisodeFormatError, match=rf"already at frame {T}"):
        load_episode(_write(tmp_path, bad))


def test_a_truncated_array_names_the_arrays_that_disagree(
    saved: tuple[Path, dict], tmp_path: Path
) -> None:
    _, data = saved
    bad = dict(data, evader=data["evader"][:3])
    n = len(data["pursuers"])
    with pytest.raises(
        EpisodeFormatError,
        match=rf"disagree on the number of frames T \+ 1 \(pursuers {n}, evader 3",
    ):
        load_episode(_write(tmp_path, bad))
