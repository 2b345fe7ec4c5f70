"""Scenario: the paper's values, TOML round trips, and an error for every invalid field."""

from __future__ import annotations

import copy
import math
import re

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from encircle.errors import EncircleError, ScenarioError, ValidationError
from encircle.scenario import (
    Limits,
    Scenario,
    TubeSettings,
    builtin_scenarios,
    load_scenario,
)
from encircle.sets import InputSet

PAPER_PURSUERS = [[10, 90], [-60, 80], [-90, -90], [90, -10], [-90, 30]]


def write(tmp_path, text: str, name: str = "s.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# -- the paper's scenario ---------------------------------------------------------------------
@pytest.mark.parametrize("norm", ["inf", "2"])
def test_paper_values(norm):
    s = Scenario.paper(norm)
    assert np.array_equal(s.pursuers, PAPER_PURSUERS)
    assert s.pursuers.shape == (5, 2) and s.pursuers.dtype == np.float64
    assert np.array_equal(s.evader, [0.0, 0.0])
    assert s.pursuer_speed == 1.1
    assert s.evader_speed == 1.0
    assert s.capture_radius == 5.0
    assert s.norm == norm
    assert s.n_pursuers == 5
    assert np.array_equal(s.tube.Q, np.eye(2))
    assert np.array_equal(s.tube.R, np.zeros((2, 2)))
    assert np.array_equal(s.tube.P, 3 * np.eye(2))
    assert s.tube.horizon >= 1


def test_paper_limits():
    lim = Scenario.paper().limits
    assert isinstance(lim, Limits)
    assert lim.pursuer == InputSet(1.1, "inf")
    assert lim.evader == InputSet(1.0, "inf")
    assert lim.capture_radius == 5.0
    assert lim.norm == "inf"
    assert Scenario.paper("2").limits.norm == "2"


def test_arrays_are_read_only():
    s = Scenario.paper()
    with pytest.raises(ValueError):
        s.pursuers[0, 0] = 1.0
    with pytest.raises(ValueError):
        s.evader[0] = 1.0
    with pytest.raises(ValueError):
        s.tube.Q[0, 0] = 2.0


def test_frozen_and_with_revalidates():
    s = Scenario.paper()
    with pytest.raises(AttributeError):
        s.evader_speed = 2.0  # type: ignore[misc]
    t = s.with_(evader_speed=0.5, name="slow")
    assert t.evader_speed == 0.5 and t.name == "slow"
    assert s.evader_speed == 1.0
    with pytest.raises(ScenarioError, match="evader_speed"):
        s.with_(evader_speed=-1.0)
    with pytest.raises(ScenarioError, match=r"no field 'bogus'; its fields are pursuers, "):
        s.with_(bogus=1)


def test_equality_and_hash():
    assert Scenario.paper() == Scenario.paper()
    assert hash(Scenario.paper()) == hash(Scenario.paper())
    assert Scenario.paper() != Scenario.paper("2")
    assert Scenario.paper() != Scenario.paper().with_(max_steps=7)
    assert Scenario.paper() != "paper"
    assert TubeSettings() == TubeSettings(Q=[[1, 0], [0, 1]], P=3)


def test_scalar_weights_mean_multiples_of_identity():
    t = TubeSettings(Q=2, R=0.5, P=[[3, 1], [1, 3]])
    assert np.array_equal(t.Q, 2 * np.eye(2))
    assert np.array_equal(t.R, 0.5 * np.eye(2))
    assert np.array_equal(t.P, [[3.0, 1.0], [1.0, 3.0]])


def test_zero_evader_speed_is_allowed():
    assert Scenario.paper().with_(evader_speed=0).evader_speed == 0.0


# -- TOML round trips ---------------------------------------------------------------------------
@pytest.mark.parametrize("scenario", list(builtin_scenarios().values()), ids=builtin_scenarios())
def test_builtin_round_trip(tmp_path, scenario):
    path = write(tmp_path, scenario.to_toml())
    back = Scenario.from_toml(path)
    assert back == scenario
    assert back.to_dict() == scenario.to_dict()
    assert back.to_toml() == scenario.to_toml()


def test_custom_round_trip(tmp_path):
    s = Scenario(
        pursuers=[[0.1, -2.5e-7], [1e6, 3.0], [-0.3, 1 / 3]],
        evader=[1 / 7, -0.0],
        pursuer_speed=2.25,
        evader_speed=0.0,
        capture_radius=0.5,
        norm="2",
        max_steps=12,
        tube=TubeSettings(horizon=3, Q=[[2.0, 0.5], [0.5, 1.0]], R=[[0, 0], [0, 1e-3]], P=7),
        name='quote " and back\\slash',
    )
    back = Scenario.from_toml(write(tmp_path, s.to_toml()))
    assert back == s
    assert np.array_equal(back.pursuers, s.pursuers)
    assert np.array_equal(back.tube.Q, s.tube.Q)


@pytest.mark.parametrize("name", ["line\nbreak", "tab\there", "bell\x07", "del\x7f", "café ✓"])
def test_round_trip_of_names_with_special_characters(tmp_path, name):
    s = Scenario.paper().with_(name=name)
    assert Scenario.from_toml(write(tmp_path, s.to_toml())).name == name


finite = st.floats(-1e9, 1e9, allow_nan=False, allow_infinity=False)
positive = st.floats(1e-6, 1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=100, deadline=None)
@given(
    pursuers=st.lists(st.tuples(finite, finite), min_size=1, max_size=6),
    evader=st.tuples(finite, finite),
    speeds=st.tuples(positive, positive, positive),
    norm=st.sampled_from(["inf", "2"]),
    max_steps=st.integers(1, 10**7),
    horizon=st.integers(1, 50),
    name=st.text(alphabet=st.characters(blacklist_categories=("Cs", "Cc")), max_size=20),
)
def test_round_trip_property(
    tmp_path_factory, pursuers, evader, speeds, norm, max_steps, horizon, name
):
    # a game whose moves double precision resolves where it can reach (else refused:
    # tests/test_scenario_resolution.py): one ulp there at most 1/1024 of the slower speed
    far = max(abs(c) for point in [*pursuers, evader] for c in point)
    assume(math.ulp(far + max_steps * speeds[1]) <= min(speeds[0], speeds[1]) / 1024)
    s = Scenario(
        pursuers=pursuers,
        evader=evader,
        pursuer_speed=speeds[0],
        evader_speed=speeds[1],
        capture_radius=speeds[2],
        norm=norm,
        max_steps=max_steps,
        tube=TubeSettings(horizon=horizon),
        name=name,
    )
    path = tmp_path_factory.mktemp("rt") / "s.toml"
    path.write_text(s.to_toml(), encoding="utf-8")
    assert Scenario.from_toml(path) == s


def test_from_toml_accepts_the_documented_layout(tmp_path):
    text = """
name = "doc"
pursuers = [[10, 90], [-60, 80], [-90, -90], [90, -10], [-90, 30]]
evader = [0, 0]
pursuer_speed = 1.1
evader_speed = 1.0
capture_radius = 5.0
norm = "inf"
max_steps = 3000

[tube]
horizon = 10
Q = [[1, 0], [0, 1]]
R = 0
P = 3
disk_sides = 16
"""
    s = Scenario.from_toml(write(tmp_path, text))
    assert s == Scenario.paper().with_(name="doc", max_steps=3000)


def test_from_toml_minimal_file_uses_defaults(tmp_path):
    s = Scenario.from_toml(
        write(tmp_path, "pursuers = [[1, 0], [0, 1], [-1, -1]]\nevader = [0, 0]\n")
    )
    assert s.n_pursuers == 3
    assert s.tube == TubeSettings()
    assert s.norm == "inf"


# -- every invalid field ------------------------------------------------------------------------
def _set(path: str, value):
    def change(d: dict) -> None:
        keys = path.split(".")
        target = d
        for k in keys[:-1]:
            target = target[k]
        target[keys[-1]] = value

    return change


def _delete(key: str):
    def change(d: dict) -> None:
        del d[key]

    return change


# (case id, change to the paper's dict, field the message must name, value it must name)
INVALID = [
    ("pursuers-1d", _set("pursuers", [1.0, 2.0]), "pursuers", "(2,)"),
    ("pursuers-3-columns", _set("pursuers", [[1, 2, 3], [4, 5, 6]]), "pursuers", "(2, 3)"),
    ("pursuers-empty", _set("pursuers", []), "pursuers", "(0,)"),
    ("pursuers-ragged", _set("pursuers", [[1, 2], [3]]), "pursuers", "[[1, 2], [3]]"),
    ("pursuers-nan", _set("pursuers", [[math.nan, 1.0], [2.0, 3.0]]), "pursuers", "nan"),
    ("pursuers-inf", _set("pursuers", [[1.0, math.inf], [2.0, 3.0]]), "pursuers", "inf"),
    ("pursuers-strings", _set("pursuers", [["a", "b"], ["c", "d"]]), "pursuers", "'a'"),
    ("pursuers-string", _set("pursuers", "north"), "pursuers", "'north'"),
    ("evader-3d", _set("evader", [0.0, 0.0, 0.0]), "evader", "(3,)"),
    ("evader-scalar", _set("evader", 0.0), "evader", "()"),
    ("evader-nan", _set("evader", [math.nan, 0.0]), "evader", "nan"),
    ("evader-inf", _set("evader", [0.0, -math.inf]), "evader", "inf"),
    ("pursuer_speed-0", _set("pursuer_speed", 0), "pursuer_speed", "0"),
    ("pursuer_speed-neg", _set("pursuer_speed", -1), "pursuer_speed", "-1"),
    ("pursuer_speed-nan", _set("pursuer_speed", math.nan), "pursuer_speed", "nan"),
    ("pursuer_speed-inf", _set("pursuer_speed", math.inf), "pursuer_speed", "inf"),
    ("pursuer_speed-bool", _set("pursuer_speed", True), "pursuer_speed", "True"),
    ("pursuer_speed-str", _set("pursuer_speed", "fast"), "pursuer_speed", "'fast'"),
    ("evader_speed-neg", _set("evader_speed", -1), "evader_speed", "-1"),
    ("capture_radius-0", _set("capture_radius", 0), "capture_radius", "0"),
    ("capture_radius-neg", _set("capture_radius", -5.0), "capture_radius", "-5.0"),
    ("norm-1", _set("norm", "1"), "norm", "'1'"),
    ("norm-int", _set("norm", 2), "norm", "2"),
    ("max_steps-0", _set("max_steps", 0), "max_steps", "0"),
    ("max_steps-float", _set("max_steps", 1.5), "max_steps", "1.5"),
    ("max_steps-bool", _set("max_steps", True), "max_steps", "True"),
    ("name-int", _set("name", 3), "name", "3"),
    ("tube-not-a-table", _set("tube", 5), "tube", "5"),
    ("tube.horizon-0", _set("tube.horizon", 0), "tube.horizon", "0"),
    ("tube.horizon-float", _set("tube.horizon", 2.5), "tube.horizon", "2.5"),
    ("tube.Q-indefinite", _set("tube.Q", [[1, 2], [2, 1]]), "tube.Q", "[[1.0, 2.0], [2.0, 1.0]]"),
    ("tube.Q-zero", _set("tube.Q", 0), "tube.Q", "0.0"),
    ("tube.Q-shape", _set("tube.Q", [1, 2, 3]), "tube.Q", "(3,)"),
    ("tube.R-neg-definite", _set("tube.R", -1), "tube.R", "-1.0"),
    ("tube.R-nan", _set("tube.R", [[math.nan, 0], [0, 1]]), "tube.R", "nan"),
    ("tube.P-asymmetric", _set("tube.P", [[3, 1], [0, 3]]), "tube.P", "[[3.0, 1.0], [0.0, 3.0]]"),
    ("tube.P-string", _set("tube.P", "big"), "tube.P", "'big'"),
    ("tube.disk_sides-3", _set("tube.disk_sides", 3), "tube.disk_sides", "3"),
    ("unknown-top-key", _set("speed", 1.0), "unknown", "'speed'"),
    ("unknown-tube-key", _set("tube.horizn", 5), "tube", "'horizn'"),
    ("missing-pursuers", _delete("pursuers"), "missing", "'pursuers'"),
    ("missing-evader", _delete("evader"), "missing", "'evader'"),
]


@pytest.mark.parametrize(
    ("change", "field", "value"), [c[1:] for c in INVALID], ids=[c[0] for c in INVALID]
)
def test_invalid_field_is_a_scenario_error_naming_field_and_value(change, field, value):
    data = copy.deepcopy(Scenario.paper().to_dict())
    change(data)
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data)
    message = str(info.value)
    assert field in message
    assert value in message


def test_scenario_error_hierarchy():
    with pytest.raises(ScenarioError) as info:
        Scenario(pursuers=[[0, 0]], evader=[0, 0], capture_radius=0)
    assert isinstance(info.value, ValueError)
    assert isinstance(info.value, ValidationError)
    assert isinstance(info.value, EncircleError)
    assert issubclass(ScenarioError, ValueError) and issubclass(ScenarioError, EncircleError)


def test_constructor_validates_like_from_dict():
    with pytest.raises(ScenarioError, match=r"tube must be a TubeSettings or a table, got 'x'"):
        Scenario(pursuers=[[0, 0]], evader=[0, 0], tube="x")  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match=r"tube\.horizon"):
        Scenario(pursuers=[[0, 0]], evader=[0, 0], tube={"horizon": -1})  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match="expected a table"):
        Scenario.from_dict([1, 2])


@pytest.mark.parametrize(
    ("text", "field", "value"),
    [
        ("pursuer_speed = nan", "pursuer_speed", "nan"),
        ("pursuer_speed = -inf", "pursuer_speed", "-inf"),
        ('norm = "1"', "norm", "'1'"),
        ("max_steps = 1.5", "max_steps", "1.5"),
        ('pursuers = "north"', "pursuers", "'north'"),
        ("pursuers = [[1, 2, 3]]", "pursuers", "(1, 3)"),
        ("evader = [nan, 0]", "evader", "nan"),
        ("tube = { horizon = 0 }", "tube.horizon", "0"),
        ("tube = { R = [[-1, 0], [0, -1]] }", "tube.R", "-1.0"),
        ("tube = { disk_sides = 3 }", "tube.disk_sides", "3"),
        ("tube = { Q = [[1, 0], [1, 1]] }", "tube.Q", "[[1.0, 0.0], [1.0, 1.0]]"),
        ("colour = 'red'", "unknown", "'colour'"),
    ],
)
def test_invalid_fields_in_a_file(tmp_path, text, field, value):
    base = {"pursuers": "pursuers = [[1, 0], [0, 1], [-1, -1]]", "evader": "evader = [0, 0]"}
    key = text.split("=")[0].strip()
    lines = [line for k, line in base.items() if k != key] + [text]
    path = write(tmp_path, "\n".join(lines) + "\n")
    with pytest.raises(ScenarioError) as info:
        Scenario.from_toml(path)
    assert field in str(info.value)
    assert value in str(info.value)


def test_missing_pursuers_in_a_file(tmp_path):
    with pytest.raises(ScenarioError, match=r"missing required field\(s\) \['pursuers'\]"):
        Scenario.from_toml(write(tmp_path, "evader = [0, 0]\n"))


@pytest.mark.parametrize(
    "text", ["pursuers = [[1, 0]\n", "evader = \n", "[tube\nhorizon = 1\n", "x = 1\nx = 2\n"]
)
def test_malformed_toml(tmp_path, text):
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError, match="not valid TOML") as info:
        Scenario.from_toml(path)
    assert str(path) in str(info.value)


def test_unreadable_paths(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(ScenarioError, match=re.escape(repr(str(missing)))):
        Scenario.from_toml(missing)
    with pytest.raises(ScenarioError, match="cannot read"):
        Scenario.from_toml(tmp_path)  # a directory


def test_binary_file_is_a_scenario_error(tmp_path):
    path = tmp_path / "binary.toml"
    path.write_bytes(b'name = "\xff\xfe"\n')  # not UTF-8: UnicodeDecodeError, not OSError
    with pytest.raises(ScenarioError, match=r"binary\.toml"):
        Scenario.from_toml(path)


# -- load_scenario --------------------------------------------------------------------------------
def test_builtins():
    b = builtin_scenarios()
    assert sorted(b) == ["paper", "paper-norm2"]
    assert b["paper"] == Scenario.paper()
    assert b["paper-norm2"] == Scenario.paper("2")


def test_load_by_name_and_by_path(tmp_path):
    assert load_scenario("paper") == Scenario.paper()
    assert load_scenario("paper-norm2") == Scenario.paper("2")
    s = Scenario.paper().with_(name="mine", evader=[1.0, 2.0])
    path = write(tmp_path, s.to_toml(), name="mine.toml")
    assert load_scenario(path) == s
    assert load_scenario(str(path)) == s
    noext = write(tmp_path, s.to_toml(), name="mine_scenario")  # an existing file, no suffix
    assert load_scenario(noext) == s


def test_load_unknown_name_lists_builtins():
    with pytest.raises(ScenarioError, match=r"'papr'.*\['paper', 'paper-norm2'\]"):
        load_scenario("papr")


def test_load_missing_toml_path(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "absent.toml")


def test_ill_conditioned_tube_weights_are_refused_in_one_line() -> None:
    from encircle.scenario import TubeSettings

    with pytest.raises(ScenarioError, match="ratio of 1e\\+16"):
        TubeSettings(Q=1e-8, P=1e8)
    TubeSettings(Q=[[1e4, 0.0], [0.0, 1e-4]], P=1.0)  # 1e8: at the limit, accepted


# -- several evaders (issue 16) and double-integrator pursuers (issue 15) ------------------------
TEAM_PURSUERS = [[-30, 0], [0, 30], [0, -30], [30, 0], [60, 0], [90, 30], [90, -30], [120, 0]]


def test_single_evader_form_is_one_evader():
    s = Scenario.paper()
    assert s.n_evaders == 1 and s.evaders is None
    assert np.array_equal(s.evader_positions, [[0.0, 0.0]])
    assert s.evader_speed_list == (1.0,)
    assert "evaders" not in s.to_dict() and "evader_speeds" not in s.to_dict()


def test_evaders_round_trip_through_toml(tmp_path):
    s = Scenario(
        pursuers=TEAM_PURSUERS,
        evaders=[[0, 0], [90, 0]],
        evader_speeds=[1.0, 0.5],
        name="two",
    )
    assert s.n_evaders == 2
    assert np.array_equal(s.evader, [0.0, 0.0])  # evader is evaders[0]
    assert s.evader_speed_list == (1.0, 0.5)
    back = Scenario.from_toml(write(tmp_path, s.to_toml()))
    assert back == s and np.array_equal(back.evaders, [[0, 0], [90, 0]])
    assert not back.evaders.flags.writeable


def test_evaders_in_a_file_without_evader(tmp_path):
    text = "pursuers = [[-1, 0], [0, 1], [1, 0], [0, -1]]\nevaders = [[0, 0], [0.5, 0]]\n"
    s = Scenario.from_toml(write(tmp_path, text))
    assert s.n_evaders == 2 and s.evader_speed_list == (1.0, 1.0)


def test_a_file_with_neither_evader_nor_evaders_names_the_field(tmp_path):
    with pytest.raises(ScenarioError, match=r"missing required field\(s\) \['evader'\]"):
        Scenario.from_toml(write(tmp_path, "pursuers = [[0, 1], [1, 0], [0, -1]]\n"))


@pytest.mark.parametrize(
    ("changes", "pattern"),
    [
        ({"evaders": [[0, 0], [1, 1]], "evader": [5, 5]}, r"give 'evader' or 'evaders'"),
        ({"evaders": [[0, 0], [np.nan, 1]]}, r"evaders must be finite"),
        ({"evaders": [0, 0]}, r"evaders must have shape \(N, 2\)"),
        ({"evaders": [[0, 0], [1, 1]], "evader_speeds": [1.0]}, r"one speed per evader \(2\)"),
        ({"evaders": [[0, 0], [1, 1]], "evader_speeds": [1.0, 2.0]}, r"evader_speeds\[1\] = 2.0"),
        ({"evaders": [[0, 0], [1, 1]], "evader_speeds": [1.0, -1]}, r"evader_speeds\[1\] must"),
        ({"evaders": [[0, 0], [1, 1]], "evader_speeds": "fast"}, r"evader_speeds must"),
    ],
)
def test_bad_evaders_are_one_line_errors(changes, pattern):
    base = {"pursuers": TEAM_PURSUERS, "evader": None}
    with pytest.raises(ScenarioError, match=pattern) as info:
        Scenario(**{**base, **changes})
    assert "\n" not in str(info.value)


def test_with_follows_derived_evader_fields():
    s = Scenario(pursuers=TEAM_PURSUERS, evaders=[[0, 0], [90, 0]], evader_speeds=[1.0, 0.5])
    moved = s.with_(evaders=[[1, 1], [80, 0], [60, 10]])
    assert moved.n_evaders == 3 and moved.evader_speeds is None
    assert np.array_equal(moved.evader, [1, 1])
    single = s.with_(evader=[2, 2])
    assert single.n_evaders == 1 and single.evaders is None and single.evader_speeds is None


def test_the_single_evader_game_refuses_several_evaders():
    from encircle import simulate

    s = Scenario(pursuers=TEAM_PURSUERS, evaders=[[0, 0], [90, 0]])
    with pytest.raises(ScenarioError, match=r"has 2 evaders.*simulate_teams"):
        simulate(s, "egp-tmpc", "straight")


def test_double_integrator_fields_round_trip(tmp_path):
    s = Scenario.paper("2").with_(
        dynamics="double-integrator",
        accel_limit=0.3,
        pursuer_speed=1.2,
        pursuer_velocities=[[0.1, 0], [0, 0], [0, -0.2], [0, 0], [1.2, 0]],
    )
    assert s.double_integrator and s.limits.accel_limit == 0.3
    back = Scenario.from_toml(write(tmp_path, s.to_toml()))
    assert back == s and np.array_equal(back.pursuer_velocities, s.pursuer_velocities)
    rest = Scenario.paper().with_(dynamics="double-integrator", accel_limit=0.5, pursuer_speed=2)
    assert np.array_equal(rest.pursuer_velocities, np.zeros((5, 2)))  # at rest by default
    assert Scenario.paper().with_(**{"dynamics": "single-integrator"}) == Scenario.paper()
    back_to_single = s.with_(dynamics="single-integrator")
    assert back_to_single.accel_limit is None and back_to_single.pursuer_velocities is None


def test_the_velocity_bound_uses_the_scenario_norm():
    box = Scenario.paper("inf").with_(
        dynamics="double-integrator",
        accel_limit=0.3,
        pursuer_speed=1.2,
        pursuer_velocities=[[1.2, -1.2]] + [[0, 0]] * 4,
    )  # a corner of the box: allowed in the box norm ...
    assert box.pursuer_velocities[0, 1] == -1.2
    with pytest.raises(ScenarioError, match=r"pursuer_velocities\[0\].*2-norm 1.69"):
        box.with_(norm="2")  # ... and 1.697 > 1.2 in the disk


@pytest.mark.parametrize(
    ("changes", "pattern"),
    [
        ({"dynamics": "unicycle"}, r"dynamics must be one of"),
        ({"accel_limit": 0.3}, r"accel_limit is only used with dynamics = 'double-integrator'"),
        ({"pursuer_velocities": [[0, 0]] * 5}, r"pursuer_velocities is only used"),
        ({"dynamics": "double-integrator"}, r"need accel_limit"),
        ({"dynamics": "double-integrator", "accel_limit": 0}, r"accel_limit must be > 0"),
        ({"dynamics": "double-integrator", "accel_limit": np.inf}, r"accel_limit"),
        (
            {"dynamics": "double-integrator", "accel_limit": 0.3, "pursuer_speed": 1.0},
            r"pursuer_speed \(their velocity bound, 1.0\) above evader_speed \(1.0\)",
        ),
        (
            {"dynamics": "double-integrator", "accel_limit": 0.3, "pursuer_velocities": [[0, 0]]},
            r"pursuer_velocities must have the shape of pursuers \(5, 2\)",
        ),
        (
            {
                "dynamics": "double-integrator",
                "accel_limit": 0.3,
                "pursuer_velocities": [[2, 0]] * 5,
            },
            r"pursuer_velocities\[0\] = \[2.0, 0.0\] is faster than pursuer_speed 1.1",
        ),
    ],
)
def test_bad_dynamics_fields_are_one_line_errors(changes, pattern):
    with pytest.raises(ScenarioError, match=pattern) as info:
        Scenario.paper().with_(**changes)
    assert "\n" not in str(info.value)
