"""The ``tube`` strategy option of egp-tmpc (both dynamics): clear errors for bad tables."""

from __future__ import annotations

import re
import types

import numpy as np
import pytest

import encircle
from encircle.errors import ValidationError
from encircle.scenario import TubeSettings
from encircle.strategies.egp_tmpc import EGPTubeMPC, tube_settings
from encircle.strategies.egp_tmpc_di import EGPTubeMPCDI

_KNOWN = "['horizon', 'Q', 'R', 'P', 'disk_sides']"


@pytest.mark.parametrize("cls", [EGPTubeMPC, EGPTubeMPCDI])
def test_unknown_field_is_named_with_the_known_ones(cls: type) -> None:
    with pytest.raises(ValidationError) as exc:
        cls(tube={"hz": 1})
    assert str(exc.value) == f"tube: unknown field(s) ['hz']; known fields are {_KNOWN}"


@pytest.mark.parametrize("cls", [EGPTubeMPC, EGPTubeMPCDI])
def test_several_unknown_fields_sorted_known_field_alongside(cls: type) -> None:
    with pytest.raises(ValidationError, match=re.escape("unknown field(s) ['hz', 'q']")):
        cls(tube={"horizon": 5, "q": 1.0, "hz": 1})


@pytest.mark.parametrize("cls", [EGPTubeMPC, EGPTubeMPCDI])
@pytest.mark.parametrize("bad", [3, "x", [1, 2], 1.5, ("horizon", 3)])
def test_non_mapping_tube_is_refused(cls: type, bad: object) -> None:
    with pytest.raises(
        ValidationError, match=re.escape(f"tube must be a TubeSettings or a table, got {bad!r}")
    ):
        cls(tube=bad)


def test_non_string_keys_are_reported_not_a_type_error() -> None:
    with pytest.raises(ValidationError, match="unknown field"):
        tube_settings({1: 2, "hz": 3})


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"horizon": "x"}, "tube.horizon must be an integer, got 'x'"),
        ({"horizon": 0}, "tube.horizon"),
        ({"Q": "x"}, "tube.Q must be a 2x2 matrix or a scalar, got 'x'"),
        ({"disk_sides": 2}, "tube.disk_sides"),
    ],
)
def test_wrong_field_values_are_validation_errors(table: dict, message: str) -> None:
    for cls in (EGPTubeMPC, EGPTubeMPCDI):
        with pytest.raises(ValidationError, match=re.escape(message)):
            cls(tube=table)


def test_valid_tables_and_mappings_give_the_same_settings() -> None:
    assert tube_settings(None) == TubeSettings()
    ts = TubeSettings(horizon=6)
    assert tube_settings(ts) is ts
    assert tube_settings({"horizon": 6}) == ts
    assert tube_settings(types.MappingProxyType({"horizon": 6, "P": 4.0})) == TubeSettings(
        horizon=6, P=4.0
    )
    assert EGPTubeMPC(tube={"horizon": 6}).tube_settings == ts
    assert EGPTubeMPCDI(tube={"horizon": 6}).tube_settings == ts


def test_make_strategy_and_simulate_report_the_option() -> None:
    sc = encircle.Scenario.paper()
    with pytest.raises(ValidationError, match=re.escape("tube: unknown field(s) ['hz']")):
        encircle.make_strategy("egp-tmpc", sc, tube={"hz": 1})
    with pytest.raises(ValidationError, match=re.escape("tube: unknown field(s) ['hz']")):
        encircle.make_strategy("egp-tmpc-paper", sc, tube={"hz": 1})
    # a valid table still plays
    ep = encircle.simulate(
        sc,
        encircle.make_strategy("egp-tmpc", sc, tube={"horizon": 10}),
        "widest-gap",
        seed=0,
        max_steps=3,
    )
    assert np.all(ep.encircled)
