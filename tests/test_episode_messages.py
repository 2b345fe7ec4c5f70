"""Episode files that lack a field, the summary of an episode of no step, ``max_steps=0``,
and the unknown-name message of a registry for a name another registry has."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import encircle
from encircle.cli import main
from encircle.episode import _ARRAYS, _META
from encircle.errors import EpisodeFormatError, RegistryError, ValidationError
from encircle.evaders import EVADERS
from encircle.registry import Registry


@pytest.fixture(scope="module")
def episode() -> encircle.Episode:
    return encircle.simulate(encircle.Scenario.paper(), "voronoi", "straight", seed=0, max_steps=3)


def test_a_json_file_of_only_a_schema_names_its_first_missing_field(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": "encircle.episode/1"}', encoding="utf-8")
    with pytest.raises(EpisodeFormatError) as err:
        encircle.load_episode(bad)
    text = str(err.value)
    assert str(bad) in text
    assert "missing field 'pursuers'" in text
    # every other array and key is missing too: 8 arrays + 8 meta keys - 1 named
    assert "(and 15 more)" in text


@pytest.mark.parametrize("name", [*_ARRAYS, *_META])
def test_a_json_file_without_one_field_names_it(
    tmp_path: Path, episode: encircle.Episode, name: str
) -> None:
    good = episode.save(tmp_path / "ep.json")
    data = json.loads(good.read_text(encoding="utf-8"))
    del data[name]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(EpisodeFormatError) as err:
        encircle.load_episode(bad)
    assert str(err.value) == f"cannot read episode {str(bad)!r}: missing field {name!r}"


@pytest.mark.parametrize("name", [*_ARRAYS, "meta"])
def test_an_npz_file_without_one_array_names_it(
    tmp_path: Path, episode: encircle.Episode, name: str
) -> None:
    good = episode.save(tmp_path / "ep.npz")
    with np.load(good) as z:
        arrays = {k: z[k] for k in z.files if k != name}
    assert len(arrays) == len(_ARRAYS)  # one of the 8 arrays + meta is gone
    bad = tmp_path / "bad.npz"
    np.savez(bad, **arrays)
    with pytest.raises(EpisodeFormatError) as err:
        encircle.load_episode(bad)
    assert str(err.value) == f"cannot read episode {str(bad)!r}: missing field {name!r}"


@pytest.mark.parametrize("name", _META)
def test_an_npz_file_whose_meta_lacks_a_key_names_it(
    tmp_path: Path, episode: encircle.Episode, name: str
) -> None:
    good = episode.save(tmp_path / "ep.npz")
    with np.load(good) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    del meta[name]
    arrays["meta"] = np.array(json.dumps(meta))
    bad = tmp_path / "bad.npz"
    np.savez(bad, **arrays)
    with pytest.raises(EpisodeFormatError, match=f"missing field '{name}'"):
        encircle.load_episode(bad)


def test_complete_files_still_load(tmp_path: Path, episode: encircle.Episode) -> None:
    for suffix in (".json", ".npz"):
        back = encircle.load_episode(episode.save(tmp_path / f"ep{suffix}"))
        assert back.pursuers.tobytes() == episode.pursuers.tobytes()
        assert back.strategy == "voronoi" and back.seed == 0


def test_the_cli_names_the_missing_field_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": "encircle.episode/1"}', encoding="utf-8")
    assert main(["animate", str(bad)]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("encircle: error: cannot read episode ")
    assert str(bad) in lines[0] and "missing field 'pursuers'" in lines[0]
    assert "Traceback" not in err


def test_the_summary_of_no_step_says_so_and_never_nan() -> None:
    sc = encircle.Scenario.paper()
    none_played = encircle.simulate(sc, "voronoi", "straight", seed=0, max_steps=0)
    on_the_evader = sc.with_(pursuers=[sc.evader.tolist(), *sc.pursuers[1:].tolist()])
    caught_at_start = encircle.simulate(on_the_evader, "voronoi", "straight", seed=0)
    assert none_played.steps == 0 and not none_played.captured
    assert caught_at_start.steps == 0 and caught_at_start.capture_step == 0
    for ep in (none_played, caught_at_start):
        text = ep.summary()
        assert "nan" not in text
        assert "controller time per step: no step played" in text
        assert "median" not in text
    assert "captured at step 0" in caught_at_start.summary()
    assert "not captured in 0 steps" in none_played.summary()


def test_the_summary_of_played_steps_gives_median_and_p99(episode: encircle.Episode) -> None:
    med = float(np.median(episode.compute_time)) * 1e6
    p99 = float(np.percentile(episode.compute_time, 99)) * 1e6
    text = episode.summary()
    assert f"controller time per step median {med:.1f} us, p99 {p99:.1f} us" in text
    assert "no step played" not in text


def test_simulate_takes_max_steps_zero_and_refuses_below() -> None:
    sc = encircle.Scenario.paper()
    ep = encircle.simulate(sc, "voronoi", "straight", seed=0, max_steps=0)
    assert ep.pursuers.tobytes() == sc.pursuers[None].tobytes()
    assert ep.pursuer_inputs.shape == (0, sc.n_pursuers, 2) and ep.compute_time.size == 0
    with pytest.raises(ValidationError, match="max_steps"):
        encircle.simulate(sc, "voronoi", "straight", seed=0, max_steps=-1)
    with pytest.raises(encircle.ScenarioError, match="max_steps"):
        sc.with_(max_steps=0)


def test_an_unknown_evader_that_is_a_team_evader_is_named_as_one() -> None:
    with pytest.raises(RegistryError) as err:
        encircle.simulate(encircle.Scenario.paper(), "voronoi", "split", seed=0)
    text = str(err.value)
    assert text.startswith("unknown evader 'split'; registered: ")
    assert ", ".join(EVADERS.names()) in text
    assert text.endswith(
        "; 'split' is registered as a team evader (a policy for several evaders: "
        "simulate_teams, or a scenario with `evaders`)"
    )


def test_a_name_of_no_registry_gets_no_hint() -> None:
    with pytest.raises(RegistryError) as err:
        EVADERS.get("no-such-evader")
    assert str(err.value) == (
        f"unknown evader 'no-such-evader'; registered: {', '.join(EVADERS.names())}"
    )


def test_the_hint_gives_the_other_registrys_note() -> None:
    widgets: Registry[object] = Registry("widget")
    gadgets: Registry[object] = Registry("gadget", note="for the workshop: see gadgets")
    gadgets.register("spanner", object)
    with pytest.raises(RegistryError) as err:
        widgets.get("spanner")
    assert str(err.value) == (
        "unknown widget 'spanner'; registered: ; "
        "'spanner' is registered as a gadget (for the workshop: see gadgets)"
    )
    assert gadgets.get("spanner") is object
