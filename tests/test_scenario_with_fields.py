"""``Scenario.with_``'s refusal of an unknown name lists every field it accepts."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

import encircle


def _listed(message: str) -> list[str]:
    match = re.search(r"its fields are (.*)$", message)
    assert match is not None, message
    return [name.strip() for name in match.group(1).split(",")]


def test_unknown_field_lists_every_field() -> None:
    with pytest.raises(encircle.ScenarioError, match="no field 'foo'") as info:
        encircle.Scenario.paper().with_(foo=1)
    listed = _listed(str(info.value))
    expected = [f.name for f in dataclasses.fields(encircle.Scenario)]
    assert sorted(listed) == sorted(expected)
    for name in ("dynamics", "accel_limit", "pursuer_velocities", "evader_speeds"):
        assert name in listed


def test_every_listed_field_is_accepted_by_with_() -> None:
    sc = encircle.Scenario.paper()
    with pytest.raises(encircle.ScenarioError) as info:
        sc.with_(foo=1, bar=2)
    assert "no fields 'foo', 'bar'" in str(info.value)
    for name in _listed(str(info.value)):
        # the name is a field with_ knows: it may refuse the value, never the name
        try:
            sc.with_(**{name: getattr(sc, name)})
        except encircle.ScenarioError as exc:
            assert "has no field" not in str(exc)
    di = sc.with_(
        dynamics="double-integrator", accel_limit=0.3, pursuer_velocities=np.zeros((5, 2))
    )
    assert di.dynamics == "double-integrator" and di.accel_limit == 0.3
