"""Values cut short in the scenario's error messages end with ``...``; whole ones do not."""

from __future__ import annotations

from pathlib import Path

import pytest

import encircle
from encircle.errors import ScenarioError, ValidationError
from encircle.scenario import Limits, _cut
from encircle.sets import InputSet

VELOCITIES = [[0.1, 0.0], [0.0, 0.0], [0.0, -0.2], [0.0, 0.0], [0.3, 0.3]]


def _paper_toml(tmp_path: Path, extra: str) -> Path:
    text = (
        'name = "paper"\n'
        "pursuers = [[10.0, 90.0], [-60.0, 80.0], [-90.0, -90.0], [90.0, -10.0], [-90.0, 30.0]]\n"
        "evader = [0.0, 0.0]\n"
        "pursuer_speed = 1.1\n"
        "evader_speed = 1.0\n"
        "capture_radius = 5.0\n"
        f"{extra}\n"
    )
    path = tmp_path / "scenario.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_cut_keeps_a_short_repr_and_marks_a_cut_one() -> None:
    assert _cut([1, 2], 60) == "[1, 2]"
    whole = "x" * 58  # repr adds the two quotes: exactly 60 characters
    assert _cut(whole, 60) == repr(whole)
    cut = _cut("x" * 59, 60)
    assert len(cut) == 60 and cut.endswith("...") and cut == repr("x" * 59)[:57] + "..."


def test_velocities_of_single_integrators_are_shown_cut_with_an_ellipsis(tmp_path: Path) -> None:
    path = _paper_toml(tmp_path, f"pursuer_velocities = {VELOCITIES}")
    with pytest.raises(ScenarioError) as err:
        encircle.load_scenario(path)
    text = str(err.value)
    assert "pursuer_velocities is only used with dynamics = 'double-integrator'" in text
    shown = text.split("(got ", 1)[1].removesuffix(" with single-integrator pursuers)")
    assert len(shown) == 60 and shown.endswith("...")
    assert repr(VELOCITIES).startswith(shown[:-3])


def test_a_short_value_is_shown_whole(tmp_path: Path) -> None:
    path = _paper_toml(tmp_path, "accel_limit = 0.3")
    with pytest.raises(ScenarioError) as err:
        encircle.load_scenario(path)
    assert "(got 0.3 with single-integrator pursuers)" in str(err.value)
    assert "..." not in str(err.value)


def test_a_long_input_set_value_is_cut_with_an_ellipsis() -> None:
    W = InputSet(1.0, "inf")
    with pytest.raises(ValidationError) as err:
        Limits(pursuer=list(range(100)), evader=W, capture_radius=5.0)  # type: ignore[arg-type]
    text = str(err.value)
    assert text.startswith("pursuer must be an InputSet, got list [0, 1, 2, ")
    assert text.endswith("...") and len(text.split("got list ", 1)[1]) == 60


def test_a_long_length_value_is_cut_with_an_ellipsis() -> None:
    W = InputSet(1.0, "inf")
    with pytest.raises(ValidationError) as err:
        Limits(pursuer=W, evader=W, capture_radius="5" * 200)  # type: ignore[arg-type]
    text = str(err.value)
    assert text.startswith("capture_radius must be a real number, got '5555")
    assert text.endswith("...") and len(text.split("got ", 1)[1]) == 80


def test_long_evader_speeds_are_cut_with_an_ellipsis() -> None:
    sc = encircle.Scenario.paper()
    speeds = [0.5] * 40  # one evader, 40 speeds
    with pytest.raises(ScenarioError) as err:
        sc.with_(evader_speeds=speeds)
    text = str(err.value)
    assert "evader_speeds must list one speed per evader (1)" in text
    assert text.endswith("...") and repr(speeds).startswith(text.split("got ", 1)[1][:-3])
