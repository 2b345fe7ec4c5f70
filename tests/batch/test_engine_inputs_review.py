"""The batched engine's entry points on inputs a review found mishandled (issue 14).

Each was a bare ``TypeError`` or an inconsistency: scenarios that are not a sequence,
option names that are not strings (here and in the environments), an empty batch with a
misspelt name, and the stored message of a double-integrator episode that cannot start
(the same text with or without batching).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import encircle
from encircle.batch import simulate_batch, simulate_batch_table
from encircle.errors import RegistryError, ValidationError
from encircle.experiments.families import sample_scenario


@pytest.mark.parametrize("bad", [3, None, 2.5, "paper", {"a": 1}])
@pytest.mark.parametrize("entry", [simulate_batch, simulate_batch_table])
def test_scenarios_that_are_not_a_sequence_are_named(bad: object, entry: object) -> None:
    with pytest.raises(ValidationError, match=r"scenarios must be a Scenario or a sequence"):
        entry(bad, "voronoi", "straight", [1])  # type: ignore[operator]


def test_a_generator_of_scenarios_still_plays() -> None:
    paper = encircle.Scenario.paper()
    eps = simulate_batch((paper for _ in range(2)), "voronoi", "straight", [1, 2], max_steps=3)
    assert [ep.steps for ep in eps] == [3, 3]


@pytest.mark.parametrize("field", ["strategy_options", "evader_options"])
@pytest.mark.parametrize("key", [1, None, ("a",)])
def test_option_names_must_be_strings(field: str, key: object) -> None:
    paper = encircle.Scenario.paper()
    for entry in (simulate_batch, simulate_batch_table):
        with pytest.raises(
            ValidationError,
            match=rf"{field}: option names must be strings, got {re.escape(repr(key))}",
        ):
            entry([paper], "voronoi", "straight", [1], **{field: {key: 2}})  # type: ignore[operator]


def test_option_names_must_be_strings_in_the_environments() -> None:
    gym = pytest.importorskip("gymnasium")
    import encircle.envs  # noqa: F401  (registers the environments)

    with pytest.raises(ValidationError, match="strategy_options: option names must be strings"):
        gym.make_vec(
            "encircle/Evader-v0",
            num_envs=2,
            vectorization_mode="vector_entry_point",
            strategy="voronoi",
            strategy_options={1: 2},
        )
    with pytest.raises(ValidationError, match="strategy_options: option names must be strings"):
        gym.make("encircle/Evader-v0", strategy="voronoi", strategy_options={1: 2})


@pytest.mark.parametrize("names", [("no-such", "straight"), ("voronoi", "no-such")])
def test_an_empty_batch_checks_the_names(names: tuple[str, str]) -> None:
    with pytest.raises(RegistryError, match="no-such"):
        simulate_batch([], names[0], names[1], [])
    with pytest.raises(RegistryError, match="no-such"):
        simulate_batch_table([], names[0], names[1], [])
    assert simulate_batch([], "voronoi", "straight", []) == []


def test_a_double_integrator_row_that_cannot_start_has_the_same_message_alone_or_batched() -> None:
    base = encircle.Scenario.paper().with_(
        dynamics="double-integrator", accel_limit=0.3, pursuer_speed=1.2
    )
    rng = np.random.default_rng(0)
    scs = [sample_scenario("moving", rng, base=base, speed_ratio=1.2) for _ in range(6)]
    seeds = list(range(6))
    batched = simulate_batch_table(scs, "egp-tmpc", "widest-gap", seeds, max_steps=30)
    failed = [k for k, s in enumerate(batched.status) if s != "played"]
    assert failed, "the sample should hold a start egp-tmpc cannot take"
    for k in failed:
        alone = simulate_batch_table(scs[k : k + 1], "egp-tmpc", "widest-gap", [k], max_steps=30)
        assert batched.message[k] == alone.message[0]
        assert not batched.message[k].startswith("episode ")
        # the message is the strategy's own error, as simulate() raises it
        with pytest.raises(encircle.EncircleError) as info:
            encircle.simulate(scs[k], "egp-tmpc", "widest-gap", seed=k, max_steps=30)
        assert str(info.value) == batched.message[k]


@pytest.mark.parametrize("strategy, evader", [(123, "straight"), ("voronoi", None)])
def test_an_empty_batch_refuses_what_is_not_a_name(strategy: object, evader: object) -> None:
    with pytest.raises(ValidationError, match=r"must be a registered .* name, got"):
        simulate_batch([], strategy, evader, [])  # type: ignore[arg-type]


def test_the_message_for_a_mapping_of_scenarios_is_one_line() -> None:
    with pytest.raises(ValidationError) as info:
        simulate_batch({"a": encircle.Scenario.paper()}, "voronoi", "straight", [0])  # type: ignore[arg-type]
    assert "\n" not in str(info.value) and "(dict)" in str(info.value)
