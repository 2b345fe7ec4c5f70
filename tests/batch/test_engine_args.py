"""simulate_batch / simulate_batch_table argument checks, and the batched input checks."""

from __future__ import annotations

import numpy as np
import pytest

import encircle
from encircle.batch.engine import check_evader_inputs, check_pursuer_inputs
from encircle.errors import ValidationError

SC = encircle.Scenario.paper()
RUNNERS = [encircle.simulate_batch, encircle.simulate_batch_table]


@pytest.mark.parametrize("run", RUNNERS)
@pytest.mark.parametrize("field", ["strategy_options", "evader_options"])
@pytest.mark.parametrize("value", [[1], "tube", 3, ("a", 1)])
def test_options_must_be_a_mapping(run, field, value):
    with pytest.raises(ValidationError, match=field):
        run(SC, "voronoi", "straight", [0], max_steps=2, **{field: value})


@pytest.mark.parametrize("run", RUNNERS)
@pytest.mark.parametrize(
    "seeds", [{0: 1, 1: 2}, {0, 1}, frozenset({3}), np.array([[0, 1]]), np.array([0.0, 1.0]), "01"]
)
def test_seeds_must_be_a_sequence(run, seeds):
    with pytest.raises(ValidationError, match=r"seeds must be a sequence \(list, tuple, range"):
        run(SC, "voronoi", "straight", seeds, max_steps=2)


@pytest.mark.parametrize("seeds", [[0, 1], (0, 1), range(2), np.array([0, 1])])
def test_sequences_of_seeds_play_the_same(seeds):
    eps = encircle.simulate_batch(SC, "voronoi", "straight", seeds, max_steps=3)
    ref = encircle.simulate_batch(SC, "voronoi", "straight", [0, 1], max_steps=3)
    assert [e.seed for e in eps] == [0, 1]
    for a, b in zip(eps, ref, strict=True):
        assert np.array_equal(a.pursuers, b.pursuers)
    # options as a mapping are still accepted
    encircle.simulate_batch(SC, "voronoi", "straight", [0], max_steps=2, strategy_options={})


@pytest.mark.parametrize(
    "value", [np.full((1, 5, 2), 1j), [[[1j, 0.0]] * 5], np.array([[["a", "b"]] * 5])]
)
def test_batched_pursuer_inputs_refuse_non_numeric(value):
    with pytest.raises(ValidationError, match=r"strategy 'mine' returned non-numeric inputs"):
        check_pursuer_inputs(value, np.array([0]), None, 5, "mine")  # type: ignore[arg-type]


@pytest.mark.parametrize("value", [np.full((1, 2), 1j), [[1j, 0.0]], [["a", "b"]]])
def test_batched_evader_inputs_refuse_non_numeric(value):
    with pytest.raises(ValidationError, match=r"evader 'ev' returned non-numeric inputs"):
        check_evader_inputs(value, np.array([0]), None, "ev")  # type: ignore[arg-type]
