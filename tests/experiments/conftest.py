"""Shared fixtures of the experiments tests: a tiny plan and row comparison."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from encircle.experiments import Axes, Plan, ResultStore
from encircle.experiments.store import TIMING_COLUMNS
from encircle.scenario import Scenario


def _tiny_plan(seeds: int = 2, name: str = "tiny", **axes: Any) -> Plan:
    """Two families x two strategies x two evaders, short games (fast, but real)."""
    chosen: dict[str, Any] = {
        "family": ("ring", "near-degenerate"),
        "strategy": ("egp-tmpc", "direct-charge"),
        "evader": ("widest-gap", "random"),
    }
    chosen.update(axes)
    return Plan(
        name=name,
        seeds=seeds,
        seed=7,
        axes=Axes(**chosen),
        base=Scenario.paper().with_(max_steps=300),
    )


def _reproducible_rows(path: Path) -> list[dict[str, str]]:
    """All rows of a store without the timing columns, every value as its exact ``repr``."""
    with ResultStore(path, readonly=True) as store:
        rows = store.rows()
    return [{k: repr(v) for k, v in row.items() if k not in TIMING_COLUMNS} for row in rows]


@pytest.fixture
def make_plan() -> Callable[..., Plan]:
    return _tiny_plan


@pytest.fixture
def rows_of() -> Callable[[Path], list[dict[str, str]]]:
    return _reproducible_rows
