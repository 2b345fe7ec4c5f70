"""A scenario's ``tube`` table and the strategies' ``tube`` option refuse the same inputs alike.

Any mapping is a table (as the strategies take it); unknown fields of mixed key types are
named (sorted by their repr: keys of different types cannot be compared); a value that is
not a table gets a one-line message, however long its repr.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np
import pytest

import encircle
from encircle.errors import ScenarioError, ValidationError
from encircle.scenario import TubeSettings
from encircle.strategies.egp_tmpc import tube_settings


def test_any_mapping_is_a_tube_table() -> None:
    sc = encircle.Scenario.paper().with_(tube=MappingProxyType({"horizon": 7}))
    assert sc.tube == TubeSettings(horizon=7)
    assert tube_settings(MappingProxyType({"horizon": 7})) == TubeSettings(horizon=7)


@pytest.mark.parametrize("table", [{1: 3, "a": 2}, {None: 1}, {("x",): 1, "horizon": 5}])
def test_unknown_fields_of_any_key_type_are_named(table: dict[object, int]) -> None:
    with pytest.raises(ScenarioError, match=r"tube: unknown field\(s\)"):
        encircle.Scenario.paper().with_(tube=table)
    with pytest.raises(ValidationError, match=r"tube: unknown field\(s\)"):
        tube_settings(table)


@pytest.mark.parametrize("bad", [np.zeros((4, 4)), list(range(10_000)), 3, "x"])
def test_a_value_that_is_not_a_table_gets_one_short_line(bad: object) -> None:
    for call in (lambda: encircle.Scenario.paper().with_(tube=bad), lambda: tube_settings(bad)):
        with pytest.raises(ValidationError) as info:
            call()
        text = str(info.value)
        assert "\n" not in text and len(text) < 200
        assert "tube must be" in text and type(bad).__name__ in text
