"""Episode files: valid ones load equal to what was saved; corrupt ones are refused.

Every corruption names its field (``EpisodeFormatError``), the same checks guard
``dataclasses.replace`` (``ValidationError``), ``save`` refuses paths it cannot honour, and
the CLI's ``animate`` and ``view`` report a corrupt file in one line.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import encircle
from encircle import Scenario, simulate
from encircle.episode import Episode, load_episode
from encircle.errors import EncircleError, EpisodeFormatError, ValidationError
from encircle.teams.episode import TeamEpisode, load_team_episode

ARRAYS = (
    "pursuers",
    "evader",
    "pursuer_inputs",
    "evader_inputs",
    "encircled",
    "hull_margin",
    "nearest_distance",
    "compute_time",
)


def _di() -> Scenario:
    return Scenario.paper().with_(dynamics="double-integrator", accel_limit=0.3)


@pytest.fixture(scope="module")
def episodes() -> dict[str, Episode]:
    out = {
        "egp-tmpc-2": simulate(Scenario.paper(), "egp-tmpc", seed=0),
        "egp-tmpc-inf": simulate(Scenario.paper("inf"), "egp-tmpc", seed=0),
        "voronoi-2": simulate(Scenario.paper(), "voronoi", seed=1),
        "voronoi-inf": simulate(Scenario.paper("inf"), "voronoi", seed=1),
        "direct-charge-2": simulate(Scenario.paper(), "direct-charge", seed=2),
        "direct-charge-inf": simulate(Scenario.paper("inf"), "direct-charge", seed=2),
        "short": simulate(Scenario.paper(), "voronoi", seed=3, max_steps=5),
        "di": simulate(_di(), "egp-tmpc", seed=0, max_steps=12),
    }
    assert out["egp-tmpc-2"].captured and not out["short"].captured
    assert out["di"].pursuer_velocities is not None
    return out


def _same(a: Episode, b: Episode) -> None:
    for name in (*ARRAYS, "pursuer_velocities"):
        x, y = getattr(a, name), getattr(b, name)
        if x is None or y is None:
            assert x is None and y is None, name
            continue
        assert x.dtype == y.dtype and x.shape == y.shape, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    for name in ("strategy", "evader_policy", "seed", "captured", "capture_step"):
        assert getattr(a, name) == getattr(b, name), name
    assert a.solver_failures == b.solver_failures
    assert a.scenario.to_dict() == b.scenario.to_dict()
    assert json.dumps(a.info, sort_keys=True) == json.dumps(b.info, sort_keys=True)


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_every_valid_episode_loads_equal(
    episodes: dict[str, Episode], tmp_path: Path, suffix: str
) -> None:
    for key, ep in episodes.items():
        path = ep.save(tmp_path / f"{key}{suffix}")
        back = load_episode(path)
        _same(ep, back)
        assert back.summary() == ep.summary()
        again = load_episode(back.save(tmp_path / f"{key}-again{suffix}"))
        _same(ep, again)
        team = load_team_episode(path)  # read as a game with one evader
        assert team.n_evaders == 1 and team.steps == ep.steps


# -- corruptions of a JSON file -----------------------------------------------------------
def _base(episodes: dict[str, Episode], tmp_path: Path, key: str = "egp-tmpc-2") -> dict:
    path = episodes[key].save(tmp_path / "v.json")
    data: dict[str, Any] = json.loads(path.read_text())
    return data


def _nan_position(d: dict) -> None:
    d["pursuers"][3][1][0] = math.nan


def _inf_evader(d: dict) -> None:
    d["evader"][2][1] = math.inf


def _nan_input(d: dict) -> None:
    d["pursuer_inputs"][0][0][1] = math.nan


def _empty(d: dict) -> None:
    for name in ARRAYS:
        d[name] = []


CORRUPTIONS: dict[str, tuple[Any, str]] = {
    "pursuers truncated": (lambda d: d.update(pursuers=d["pursuers"][:5]), "pursuers"),
    "evader truncated": (lambda d: d.update(evader=d["evader"][:5]), "pursuers"),
    "hull_margin of length 2": (
        lambda d: d.update(hull_margin=d["hull_margin"][:2]),
        "hull_margin",
    ),
    "nearest of length 3": (
        lambda d: d.update(nearest_distance=d["nearest_distance"][:3]),
        "nearest_distance",
    ),
    "one input too many": (
        lambda d: d.update(evader_inputs=[*d["evader_inputs"], [0.0, 0.0]]),
        "evader_inputs",
    ),
    "compute_time short": (lambda d: d.update(compute_time=d["compute_time"][1:]), "compute_time"),
    "capture_step 99": (lambda d: d.update(capture_step=99), "capture_step"),
    "capture_step -3": (lambda d: d.update(capture_step=-3), "capture_step"),
    "capture_step x": (lambda d: d.update(capture_step="x"), "capture_step"),
    "capture_step 2.0": (lambda d: d.update(capture_step=2.0), "capture_step"),
    "captured without step": (lambda d: d.update(capture_step=None), "capture_step"),
    "not captured with step": (lambda d: d.update(captured=False, capture_step=3), "capture_step"),
    "captured 1": (lambda d: d.update(captured=1), "captured"),
    "seed x": (lambda d: d.update(seed="x"), "seed"),
    "seed -1": (lambda d: d.update(seed=-1), "seed"),
    "seed 1.5": (lambda d: d.update(seed=1.5), "seed"),
    "encircled 2": (
        lambda d: d.update(encircled=[2, *d["encircled"][1:]]),
        "encircled",
    ),
    "encircled strings": (lambda d: d.update(encircled=["a"] * len(d["encircled"])), "encircled"),
    "NaN position": (_nan_position, "pursuers"),
    "inf evader": (_inf_evader, "evader"),
    "NaN input": (_nan_input, "pursuer_inputs"),
    "negative compute time": (
        lambda d: d.update(compute_time=[-1.0, *d["compute_time"][1:]]),
        "compute_time",
    ),
    "all arrays empty": (_empty, "evader"),
    "solver_failures 1.7": (lambda d: d.update(solver_failures=1.7), "solver_failures"),
    "solver_failures -1": (lambda d: d.update(solver_failures=-1), "solver_failures"),
    "strategy a number": (lambda d: d.update(strategy=3), "strategy"),
    "info a list": (lambda d: d.update(info=[]), "info"),
    "velocities of a single integrator": (
        lambda d: d.update(pursuer_velocities=d["pursuers"]),
        "pursuer_velocities",
    ),
    "positions as strings": (
        lambda d: d.update(pursuers=[["x"]] * len(d["pursuers"])),
        "pursuers",
    ),
    "seed missing": (lambda d: d.pop("seed"), "seed"),
}


@pytest.mark.parametrize("case", sorted(CORRUPTIONS))
def test_corrupt_json_is_refused_naming_the_field(
    episodes: dict[str, Episode], tmp_path: Path, case: str
) -> None:
    edit, field = CORRUPTIONS[case]
    data = _base(episodes, tmp_path)
    edit(data)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    with pytest.raises(EpisodeFormatError, match=field) as info:
        load_episode(bad)
    assert str(bad) in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(EpisodeFormatError, match=field):
        load_team_episode(bad)


def test_double_integrator_velocities_are_checked(
    episodes: dict[str, Episode], tmp_path: Path
) -> None:
    data = _base(episodes, tmp_path, "di")
    data["pursuer_velocities"] = data["pursuer_velocities"][:4]
    (tmp_path / "a.json").write_text(json.dumps(data))
    with pytest.raises(EpisodeFormatError, match="pursuer_velocities must have shape"):
        load_episode(tmp_path / "a.json")
    del data["pursuer_velocities"]
    (tmp_path / "b.json").write_text(json.dumps(data))
    with pytest.raises(EpisodeFormatError, match="pursuer_velocities must be given"):
        load_episode(tmp_path / "b.json")


def test_corrupt_npz_is_refused(episodes: dict[str, Episode], tmp_path: Path) -> None:
    ep = episodes["voronoi-2"]
    path = ep.save(tmp_path / "v.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["hull_margin"] = arrays["hull_margin"][:2]
    np.savez_compressed(tmp_path / "bad.npz", **arrays)
    with pytest.raises(EpisodeFormatError, match="hull_margin must have shape"):
        load_episode(tmp_path / "bad.npz")
    meta = json.loads(str(arrays["meta"]))
    meta["capture_step"] = ep.steps + 1
    arrays["meta"] = np.array(json.dumps(meta))
    arrays["hull_margin"] = ep.hull_margin
    np.savez_compressed(tmp_path / "bad2.npz", **arrays)
    with pytest.raises(EpisodeFormatError, match=r"capture_step must be .*\[0, 63\]|capture_step"):
        load_episode(tmp_path / "bad2.npz")


def test_nan_metrics_still_load(episodes: dict[str, Episode], tmp_path: Path) -> None:
    """The metrics may hold NaN and infinities (the viewer shows them as gaps)."""
    ep = episodes["voronoi-2"]
    margin = ep.hull_margin.copy()
    margin[1], margin[2] = np.nan, -np.inf
    odd = dataclasses.replace(ep, hull_margin=margin)
    back = load_episode(odd.save(tmp_path / "m.npz"))
    assert np.isnan(back.hull_margin[1]) and back.hull_margin[2] == -np.inf


# -- every construction path --------------------------------------------------------------
def test_replace_is_checked(episodes: dict[str, Episode]) -> None:
    ep = episodes["egp-tmpc-2"]
    with pytest.raises(ValidationError, match=r"pursuers must have shape \(64, 5, 2\)"):
        dataclasses.replace(ep, pursuers=ep.pursuers[:3])
    with pytest.raises(ValidationError, match="capture_step"):
        dataclasses.replace(ep, capture_step=ep.steps + 1)
    with pytest.raises(ValidationError, match="capture_step must be None"):
        dataclasses.replace(ep, captured=False)
    with pytest.raises(ValidationError, match="seed"):
        dataclasses.replace(ep, seed=-1)
    with pytest.raises(ValidationError, match="encircled must be an array of bool"):
        dataclasses.replace(ep, encircled=ep.encircled.astype(int))
    with pytest.raises(ValidationError, match="evader must be finite"):
        e = ep.evader.copy()
        e[0, 0] = np.inf
        dataclasses.replace(ep, evader=e)
    same = dataclasses.replace(ep)
    _same(ep, same)


def test_team_episode_replace_is_checked(episodes: dict[str, Episode]) -> None:
    team = TeamEpisode.from_episode(episodes["egp-tmpc-2"])
    with pytest.raises(ValidationError, match="pursuers must have shape"):
        dataclasses.replace(team, pursuers=team.pursuers[:3])
    with pytest.raises(ValidationError, match="capture_steps"):
        dataclasses.replace(team, capture_steps=(99,))
    with pytest.raises(ValidationError, match="capture_steps must have one entry"):
        dataclasses.replace(team, capture_steps=(1, 2))
    with pytest.raises(ValidationError, match="solver_failures"):
        dataclasses.replace(team, solver_failures=(1.7,))
    with pytest.raises(ValidationError, match="team_of"):
        dataclasses.replace(team, team_of=team.team_of + 5)


def test_team_file_corruptions(episodes: dict[str, Episode], tmp_path: Path) -> None:
    team = TeamEpisode.from_episode(episodes["egp-tmpc-2"])
    path = team.save(tmp_path / "t.json")
    data = json.loads(path.read_text())
    for key, value, field in (
        ("pursuers", data["pursuers"][:5], "pursuers"),
        ("solver_failures", [1.7], "solver_failures"),
        ("capture_steps", [99], "capture_steps"),
        ("active", [[2], *data["active"][1:]], "active"),
        ("seed", "x", "seed"),
    ):
        bad = dict(data, **{key: value})
        (tmp_path / "bad.json").write_text(json.dumps(bad))
        with pytest.raises(EpisodeFormatError, match=field):
            load_team_episode(tmp_path / "bad.json")
    back = load_team_episode(path)
    np.testing.assert_array_equal(back.hull_margin, team.hull_margin)
    assert back.capture_steps == team.capture_steps


# -- save ---------------------------------------------------------------------------------
def test_save_refuses_what_it_cannot_write(episodes: dict[str, Episode], tmp_path: Path) -> None:
    ep = episodes["short"]
    with pytest.raises(ValidationError, match=r"ep\.txt.*'\.txt'.*\.npz, \.json"):
        ep.save(tmp_path / "ep.txt")
    assert not (tmp_path / "ep.npz").exists()
    with pytest.raises(ValidationError, match="is a directory"):
        ep.save(tmp_path)
    assert not tmp_path.with_suffix(".npz").exists()
    with pytest.raises(ValidationError, match=r"missing.*No such file"):
        ep.save(tmp_path / "missing" / "ep.json")
    assert isinstance(ValidationError("x"), EncircleError)
    # documented: no suffix means .npz
    written = ep.save(tmp_path / "plain")
    assert written == tmp_path / "plain.npz"
    _same(ep, load_episode(written))
    team = TeamEpisode.from_episode(ep)
    with pytest.raises(ValidationError, match=r"'\.txt'"):
        team.save(tmp_path / "t.txt")


# -- the CLI ------------------------------------------------------------------------------
@pytest.mark.parametrize("command", ["animate", "view"])
def test_cli_reports_a_corrupt_file_in_one_line(
    episodes: dict[str, Episode], tmp_path: Path, command: str
) -> None:
    data = _base(episodes, tmp_path)
    data["pursuers"] = data["pursuers"][:5]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    src = str(Path(encircle.__file__).parents[1])
    out = tmp_path / ("o.gif" if command == "animate" else "o.html")
    res = subprocess.run(
        [sys.executable, "-m", "encircle", command, str(bad), "--out", str(out)],
        capture_output=True,
        text=True,
        env={"PYTHONPATH": src, "PATH": "/usr/bin:/bin", "MPLBACKEND": "Agg"},
        timeout=300,
        check=False,
    )
    assert res.returncode != 0
    assert "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr
    assert "pursuers must have shape" in lines[0] and str(bad) in lines[0]
