"""Observation: a frozen dataclass; its own ``__init__`` sets what the generated one would."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest

from encircle.observation import Observation


def test_fields_defaults_and_keywords() -> None:
    e, p = np.zeros(2), np.ones((3, 2))
    o = Observation(4, e, p)
    assert (o.t, o.evader, o.pursuers, o.pursuer_velocities) == (4, e, p, None)
    v = np.full((3, 2), 0.5)
    k = Observation(t=1, evader=e, pursuers=p, pursuer_velocities=v)
    assert k.pursuer_velocities is v
    assert [f.name for f in dataclasses.fields(Observation)] == [
        "t",
        "evader",
        "pursuers",
        "pursuer_velocities",
    ]
    assert repr(o).startswith("Observation(t=4, evader=array(")


def test_frozen_replace_copy_and_pickle() -> None:
    o = Observation(2, np.zeros(2), np.ones((3, 2)))
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.t = 3  # type: ignore[misc]
    r = dataclasses.replace(o, t=5)
    assert r.t == 5 and r.pursuers is o.pursuers and r.pursuer_velocities is None
    for c in (copy.copy(o), copy.deepcopy(o), pickle.loads(pickle.dumps(o))):
        assert c.t == 2 and np.array_equal(c.pursuers, o.pursuers) and c.pursuer_velocities is None
    assert o != Observation(2, o.evader, o.pursuers)  # eq=False: identity
