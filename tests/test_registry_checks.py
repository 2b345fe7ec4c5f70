"""Registries check what is registered and what a factory builds; ``act`` may change state."""

from __future__ import annotations

import copy
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import encircle
from encircle.errors import RegistryError, ValidationError
from encircle.evaders import EVADERS, Straight, WidestGap, make_evader
from encircle.game import Game
from encircle.registry import Registry
from encircle.strategies import STRATEGIES, DirectCharge, make_strategy

DOCS = Path(__file__).resolve().parents[1] / "docs"


@pytest.fixture
def scratch() -> Iterator[list[tuple[Registry[object], str]]]:
    """Names registered by a test, removed afterwards (the registries are global)."""
    added: list[tuple[Registry[object], str]] = []
    yield added
    for registry, name in added:
        registry._entries.pop(name, None)
        registry._docs.pop(name, None)


@pytest.mark.parametrize("name", ["", "   ", 5, None, b"foo"])
def test_register_refuses_a_name_that_is_not_a_non_empty_string(name: object) -> None:
    for registry in (STRATEGIES, EVADERS):
        with pytest.raises(RegistryError, match=r"name must be a non-empty string, got "):
            registry.register(name, DirectCharge)  # type: ignore[arg-type]
        assert name not in registry


@pytest.mark.parametrize("factory", [5, "egp-tmpc", None, [DirectCharge]])
def test_register_refuses_a_factory_that_is_not_callable(factory: object) -> None:
    with pytest.raises(RegistryError, match=r"strategy 'foo': the factory must be callable"):
        STRATEGIES.register("foo", factory)  # type: ignore[arg-type]
    with pytest.raises(RegistryError, match=r"evader 'foo': the factory must be callable"):
        EVADERS.register("foo", factory)  # type: ignore[arg-type]
    assert "foo" not in STRATEGIES and "foo" not in EVADERS


def test_re_registering_needs_replace(scratch: list[tuple[Registry[object], str]]) -> None:
    scratch.append((STRATEGIES, "again"))  # type: ignore[arg-type]
    STRATEGIES.register("again", DirectCharge, summary="first")
    with pytest.raises(RegistryError, match=r"'again' is already registered; pass replace=True"):
        STRATEGIES.register("again", DirectCharge, summary="second")
    assert STRATEGIES.summary("again") == "first"
    STRATEGIES.register("again", DirectCharge, summary="second", replace=True)
    assert STRATEGIES.summary("again") == "second"
    assert isinstance(make_strategy("again"), DirectCharge)
    # the built-in entries are never replaced by accident
    with pytest.raises(RegistryError, match="already registered"):
        STRATEGIES.register("egp-tmpc", DirectCharge)


def test_an_evader_registered_as_a_strategy_is_named(
    scratch: list[tuple[Registry[object], str]],
) -> None:
    scratch.append((STRATEGIES, "runner"))  # type: ignore[arg-type]
    STRATEGIES.register("runner", WidestGap)
    with pytest.raises(RegistryError, match=r"strategy 'runner': .*returned WidestGap.*not a Pur"):
        make_strategy("runner")
    # the same error from simulate, before any step (no AttributeError from inside the loop)
    with pytest.raises(RegistryError, match=r"strategy 'runner'"):
        encircle.simulate(encircle.Scenario.paper(), "runner", "straight", seed=0, max_steps=3)


def test_a_factory_returning_no_evader_is_named(
    scratch: list[tuple[Registry[object], str]],
) -> None:
    scratch.append((EVADERS, "number"))  # type: ignore[arg-type]
    EVADERS.register("number", lambda **options: 5)
    with pytest.raises(RegistryError, match=r"evader 'number': .*returned int 5, not an evader"):
        make_evader("number")
    with pytest.raises(encircle.EncircleError, match=r"evader 'number'"):
        encircle.simulate(encircle.Scenario.paper(), "direct-charge", "number", max_steps=3)


def test_user_components_still_register_and_build(
    scratch: list[tuple[Registry[object], str]],
) -> None:
    scratch += [(STRATEGIES, "mine"), (EVADERS, "mine")]  # type: ignore[list-item]
    STRATEGIES.register("mine", lambda **options: DirectCharge(), summary="a function")
    EVADERS.register("mine", Straight, summary="a class")
    assert isinstance(make_strategy("mine"), DirectCharge)
    assert isinstance(make_evader("mine", heading=1.0), Straight)
    ep = encircle.simulate(encircle.Scenario.paper(), "mine", "mine", seed=0, max_steps=4)
    assert ep.strategy == "direct-charge" and ep.steps == 4


@pytest.mark.parametrize("scenario", ["paper", 3, {"name": "paper"}])
def test_make_strategy_names_a_scenario_of_the_wrong_type(scenario: object) -> None:
    with pytest.raises(ValidationError, match=r"^scenario must be a Scenario or None, got "):
        make_strategy("egp-tmpc", scenario)  # type: ignore[arg-type]


def test_make_strategy_hints_at_load_scenario_for_a_name() -> None:
    with pytest.raises(ValidationError, match=re.escape("encircle.load_scenario('paper')")):
        make_strategy("egp-tmpc", "paper")  # type: ignore[arg-type]
    # and the hint is right: with the loaded scenario the call builds
    assert make_strategy("egp-tmpc", encircle.load_scenario("paper")).name == "egp-tmpc"


def test_the_squeeze_example_of_extending_md_checks_its_options(tmp_path: Path) -> None:
    text = (DOCS / "extending.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, re.DOTALL)
    (squeeze,) = [b for b in blocks if "class Squeeze" in b]
    script = tmp_path / "squeeze.py"
    script.write_text(
        squeeze
        + "\nimport encircle\n"
        + "assert encircle.make_strategy('squeeze', gain=0.8).gain == 0.8\n"
        + "try:\n    encircle.make_strategy('squeeze', gan=0.8)\n"
        + "except encircle.ValidationError as exc:\n    print(exc)\n",
        encoding="utf-8",
    )
    result = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=120, check=False
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "strategy 'squeeze': unknown option 'gan'; it accepts gain"


def test_a_deep_copy_of_a_reset_egp_tmpc_predicts_the_original() -> None:
    """Predicting with ``copy.deepcopy`` at every step leaves the game as ``simulate`` plays it."""
    sc = encircle.Scenario.paper()
    steps, seed = 25, 3
    reference = encircle.simulate(sc, "egp-tmpc", "widest-gap", seed=seed, max_steps=steps)
    game, limits = Game(sc), Game(sc).limits
    rng_strategy, rng_evader = (
        np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2)
    )
    strategy, evader = make_strategy("egp-tmpc", sc), make_evader("widest-gap")
    P, E = sc.pursuers.copy(), sc.evader.copy()
    obs = game.observe(0, E, P)
    strategy.reset(obs, limits, rng_strategy)
    evader.reset(obs, limits, rng_evader)  # type: ignore[attr-defined]
    for t in range(reference.steps):
        obs = game.observe(t, E, P)
        predicted = copy.deepcopy(strategy).act(obs)
        again = copy.deepcopy(strategy).act(obs)
        u = strategy.act(obs)
        np.testing.assert_array_equal(predicted, u)  # bit for bit
        np.testing.assert_array_equal(again, u)
        up = game.pursuer_inputs(u, strategy.name)
        np.testing.assert_array_equal(up, reference.pursuer_inputs[t])
        ue = game.evader_input(evader(obs), "widest-gap")
        P, E = game.move(P, E, up, ue)
    np.testing.assert_array_equal(P, reference.pursuers[-1])
    assert reference.steps == steps  # the copies were asked at every step of a long game


def test_a_team_evader_factory_must_build_a_team_evader() -> None:
    from encircle.evaders.coordinated import TEAM_EVADERS, TeamEvader, make_team_evader

    name = "test-not-a-team-evader"
    TEAM_EVADERS.register(name, lambda **options: 5, replace=True)
    try:
        with pytest.raises(
            RegistryError, match=r"'test-not-a-team-evader'.*int 5, not a TeamEvader"
        ):
            make_team_evader(name)
    finally:  # not left registered: other tests of this process list the registry's names
        for table in (TEAM_EVADERS._entries, TEAM_EVADERS._docs, TEAM_EVADERS._serials):
            table.pop(name, None)
    assert name not in TEAM_EVADERS
    assert isinstance(make_team_evader("split"), TeamEvader)


class _UnhashableFactory:
    """A callable factory with ``__eq__`` and so no hash (the signature cache cannot hold it)."""

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _UnhashableFactory)

    __hash__ = None  # type: ignore[assignment]

    def __call__(self, *, gain: float = 1.0) -> DirectCharge:
        return DirectCharge()


def test_options_are_checked_for_cached_and_unhashable_factories() -> None:
    from encircle.registry import check_options

    def factory(*, gain: float = 1.0, lag: int = 0) -> DirectCharge:
        return DirectCharge()

    for f in (factory, _UnhashableFactory()):
        for _ in range(2):  # the second time from the cache, for the hashable factory
            check_options(f, {"gain": 2.0}, "strategy 'mine'")
            with pytest.raises(ValidationError, match=r"unknown option 'gian'; it accepts gain"):
                check_options(f, {"gian": 2.0}, "strategy 'mine'")


def test_options_are_read_per_factory_object_not_per_equal_factory() -> None:
    """Two factories equal to each other (and one whose hash raises) keep their own options."""
    from encircle.registry import check_options

    class ByValue:
        def __init__(self, tag: int) -> None:
            self.tag = tag

        def __eq__(self, other: object) -> bool:
            return isinstance(other, ByValue)

        def __hash__(self) -> int:
            raise ValueError("no hash here")

    class TakesA(ByValue):
        def __call__(self, *, a: int = 0) -> DirectCharge:
            return DirectCharge()

    class TakesB(ByValue):
        def __call__(self, *, b: int = 0) -> DirectCharge:
            return DirectCharge()

    first, second = TakesA(1), TakesB(2)
    assert first == second
    check_options(first, {"a": 1}, "strategy 'first'")
    check_options(second, {"b": 1}, "strategy 'second'")
    with pytest.raises(ValidationError, match=r"unknown option 'a'; it accepts b"):
        check_options(second, {"a": 1}, "strategy 'second'")


def test_a_registration_has_its_own_serial() -> None:
    reg: Registry[object] = Registry("thing")
    reg.register("x", DirectCharge)
    s1 = reg.serial("x")
    reg.register("x", DirectCharge, replace=True)  # the same factory, registered again
    s2 = reg.serial("x")
    reg.register("y", DirectCharge)
    assert len({s1, s2, reg.serial("y")}) == 3
    with pytest.raises(RegistryError, match=r"'z'"):
        reg.serial("z")


# -- names that episode ids, plan files and --only lists can carry -----------------------
@pytest.mark.parametrize("name", ["a/b", "a,b", "a=b", "a b", "-lead", ".lead", "tab\t", "x\n"])
def test_a_name_that_ids_and_option_lists_cannot_carry_is_refused(name: str) -> None:
    from encircle.registry import Registry

    reg: Registry[object] = Registry("evader")
    with pytest.raises(RegistryError) as err:
        reg.register(name, dict)
    assert f"got {name!r}" in str(err.value) and "letters, digits" in str(err.value)
    assert name not in reg


@pytest.mark.parametrize("name", ["mine", "Mine_2", "v1.0-beta", "9lives"])
def test_plain_names_register(name: str) -> None:
    from encircle.registry import Registry

    reg: Registry[object] = Registry("evader")
    reg.register(name, dict)
    assert name in reg


def test_every_built_in_name_fits_the_rule() -> None:
    import re

    from encircle import EVADERS, STRATEGIES
    from encircle.registry import NAME_PATTERN

    for reg in (EVADERS, STRATEGIES):
        for name in reg.names():
            assert re.fullmatch(NAME_PATTERN, name), name


# -- make_strategy checks a registered class's options like make_evader -------------------
def test_make_strategy_names_an_unknown_option_of_a_registered_class(
    scratch: list[tuple[Registry[object], str]],
) -> None:
    from encircle.strategies import PursuitStrategy

    class Squeeze(PursuitStrategy):
        name = "squeeze-test"

        def __init__(self, gain: float = 0.5) -> None:
            self.gain = gain

        def reset(self, observation: object, limits: object, rng: object) -> None:
            pass

        def act(self, observation: encircle.Observation) -> np.ndarray:
            return np.zeros_like(observation.pursuers)

    class NoOptions(Squeeze):
        def __init__(self) -> None:
            super().__init__()

    for name, cls in (("squeeze-test", Squeeze), ("no-options-test", NoOptions)):
        STRATEGIES.register(name, cls)
        scratch.append((STRATEGIES, name))  # type: ignore[arg-type]
    with pytest.raises(ValidationError) as err:
        make_strategy("squeeze-test", gian=0.8)
    assert str(err.value) == "strategy 'squeeze-test': unknown option 'gian'; it accepts gain"
    with pytest.raises(ValidationError, match="it accepts no options"):
        make_strategy("no-options-test", foo=1)
    assert make_strategy("squeeze-test", gain=0.8).gain == 0.8  # type: ignore[attr-defined]
