"""Test-session set-up: the kernels' reference backend, unless ``ENCIRCLE_KERNELS`` is set.

Results do not depend on the backend (the kernels' own tests check that bit for bit, with
``kernels.use("numba")``), so the rest of the suite runs the reference code and no worker
spends a minute compiling kernels it does not test. ``ENCIRCLE_KERNELS=numba python -m
pytest`` runs the whole suite on the compiled kernels instead.
"""

from __future__ import annotations

import os
from typing import Any

import pytest

from encircle import kernels


def pytest_configure(config: pytest.Config) -> None:
    """Choose the ``python`` backend unless the environment chose one."""
    if not os.environ.get(kernels.ENV_VAR, "").strip():
        kernels.set_backend("python")


@pytest.fixture
def law_builds(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """A one-item list counting the explicit laws built (``_QPLaws.build`` calls)."""
    import encircle.tube.explicit as ex

    count = [0]
    build = ex._QPLaws.build

    def counting(self: ex._QPLaws, sides: Any) -> Any:
        count[0] += 1
        return build(self, sides)

    monkeypatch.setattr(ex._QPLaws, "build", counting)
    return count
