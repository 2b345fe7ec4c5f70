"""Registries: a misspelt or unknown option is a ValidationError that lists the accepted ones."""

from __future__ import annotations

import pytest

import encircle
from encircle.evaders import Straight, make_evader
from encircle.registry import check_options
from encircle.strategies import make_strategy

DI = encircle.Scenario.paper().with_(dynamics="double-integrator", accel_limit=0.5)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: make_strategy("egp-tmpc", horizn=3), r"'egp-tmpc': unknown option 'horizn'"),
        (lambda: make_strategy("egp-tmpc", DI, horizn=3), r"double integrator.*'horizn'"),
        (lambda: make_strategy("egp-tmpc-paper", formulation="x"), "fixes 'formulation'"),
        (lambda: make_strategy("egp-tmpc-paper", sector=5), "unknown option 'sector'"),
        (lambda: make_strategy("voronoi", box=3.0, k=1), r"options 'box', 'k'; .*box_half_size"),
        (lambda: make_strategy("direct-charge", k=1), "direct-charge takes no options"),
        (lambda: make_evader("straight", headin=1.0), r"unknown option 'headin'; .*heading"),
        (lambda: make_evader(Straight, headin=1.0), r"evader Straight: unknown option"),
    ],
)
def test_unknown_options_are_named(call: object, match: str) -> None:
    with pytest.raises(encircle.ValidationError, match=match):
        call()  # type: ignore[operator]


def test_known_options_still_build() -> None:
    assert make_strategy("egp-tmpc", sectors=5).sectors == 5  # type: ignore[attr-defined]
    assert make_strategy("voronoi", box_half_size=10.0).box_half_size == 10.0  # type: ignore[attr-defined]
    assert repr(make_evader("straight", heading=1.0)) == "Straight(heading=1.0)"


def test_check_options_leaves_var_keywords_to_the_call() -> None:
    def takes_any(**kw: object) -> None:
        return None

    def takes_none() -> None:
        return None

    check_options(takes_any, {"anything": 1}, "f")  # no error: the call decides
    with pytest.raises(encircle.ValidationError, match="f: unknown option 'a'; it accepts no"):
        check_options(takes_none, {"a": 1}, "f")
