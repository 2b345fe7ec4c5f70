"""Test-session set-up: the kernels' reference backend, unless ``ENCIRCLE_KERNELS`` is set.

Results do not depend on the backend (the kernels' own tests check that bit for bit, with
``kernels.use("numba")``), so the rest of the suite runs the reference code and no worker
spends a minute compiling kernels it does not test. ``ENCIRCLE_KERNELS=numba python -m
pytest`` runs the whole suite on the compiled kernels instead.
"""

from __future__ import annotations

import os

import pytest

from encircle import kernels


def pytest_configure(config: pytest.Config) -> None:
    """Choose the ``python`` backend unless the environment chose one."""
    if not os.environ.get(kernels.ENV_VAR, "").strip():
        kernels.set_backend("python")
