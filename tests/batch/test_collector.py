"""encircle.batch._collector: the collector leaves a batch's long-lived objects alone."""

from __future__ import annotations

import gc
import weakref
from collections.abc import Iterator

import numpy as np
import pytest

from encircle.batch import simulate_batch_table
from encircle.batch._collector import SettledCollector
from encircle.experiments.families import sample_scenario


class _Node:
    def __init__(self) -> None:
        self.other: object = self


@pytest.fixture
def collector_on() -> Iterator[None]:
    was = gc.isenabled()
    gc.enable()
    yield
    if not was:  # pragma: no cover - the suite runs with the collector on
        gc.disable()


@pytest.mark.usefixtures("collector_on")
def test_objects_alive_at_a_settle_are_exempt_until_the_end() -> None:
    assert gc.get_freeze_count() == 0
    with SettledCollector() as collector:
        node = _Node()  # a reference cycle
        gone = weakref.ref(node)
        collector.settle()
        assert gc.get_freeze_count() > 0
        del node
        gc.collect()
        assert gone() is not None  # exempt: frozen at the settle point
    assert gc.get_freeze_count() == 0
    gc.collect()
    assert gone() is None  # collected once the context has ended


@pytest.mark.usefixtures("collector_on")
def test_young_cycles_are_still_collected_during_the_context() -> None:
    with SettledCollector():
        node = _Node()
        gone = weakref.ref(node)
        del node
        gc.collect()
        assert gone() is None


@pytest.mark.usefixtures("collector_on")
def test_objects_frozen_by_someone_else_stay_frozen() -> None:
    gc.freeze()
    try:
        with SettledCollector() as collector:
            node = _Node()
            gone = weakref.ref(node)
            collector.settle()  # does nothing: the application's freeze is not ours to undo
            del node
            gc.collect()
            assert gone() is None
        assert gc.get_freeze_count() > 0  # still frozen
    finally:
        gc.unfreeze()


def test_a_disabled_collector_is_left_disabled() -> None:
    was = gc.isenabled()
    gc.disable()
    try:
        with SettledCollector() as collector:
            collector.settle()
            assert gc.get_freeze_count() == 0
        assert not gc.isenabled()
    finally:
        if was:
            gc.enable()


@pytest.mark.usefixtures("collector_on")
def test_an_error_in_the_batch_unfreezes() -> None:
    with pytest.raises(RuntimeError), SettledCollector() as collector:
        collector.settle()
        raise RuntimeError("boom")
    assert gc.get_freeze_count() == 0


@pytest.mark.usefixtures("collector_on")
def test_a_batch_plays_the_same_with_the_collector_off_and_leaves_nothing_frozen() -> None:
    rng = np.random.default_rng(4)
    starts = [sample_scenario("uniform", rng, n_pursuers=5).with_(max_steps=30) for _ in range(6)]
    on = simulate_batch_table(starts, "voronoi", "widest-gap", list(range(6)))
    assert gc.get_freeze_count() == 0
    gc.disable()
    try:
        off = simulate_batch_table(starts, "voronoi", "widest-gap", list(range(6)))
    finally:
        gc.enable()
    assert list(on.rows()) == list(off.rows())
