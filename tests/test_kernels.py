"""The compiled-kernel seam: choosing the backend, and the kernels' shared scalar helper."""

from __future__ import annotations

import math
import os
import struct
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from encircle import kernels
from encircle.errors import EncircleError, UsageError, ValidationError

numba = pytest.importorskip("numba", reason="the fast extra (numba) is not installed")


def test_auto_uses_numba_in_batched_runs_only() -> None:
    with kernels.use("auto"):
        assert kernels.available()
        assert kernels.choice() == "auto"
        assert not kernels.enabled() and kernels.backend() == "python"
        with kernels.batch():
            assert kernels.enabled() and kernels.backend() == "numba"
            with kernels.batch():  # nested
                assert kernels.enabled()
            assert kernels.enabled()
        assert not kernels.enabled()
        assert "numba in batched runs" in kernels.describe()


def test_explicit_choices_ignore_batches() -> None:
    with kernels.use("python"), kernels.batch():
        assert not kernels.enabled()
    with kernels.use("numba"):
        assert kernels.enabled()
        assert kernels.describe() == "numba"


def test_the_batched_engine_runs_inside_a_batch(monkeypatch: pytest.MonkeyPatch) -> None:
    import encircle
    from encircle.batch import engine

    seen: list[bool] = []
    margins = engine.hull_margins

    def spy(*args: object, **kwargs: object) -> object:
        seen.append(kernels.enabled())
        return margins(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(engine, "hull_margins", spy)
    with kernels.use("auto"):
        engine.simulate_batch_table([encircle.Scenario.paper()], "direct-charge", "straight", [0])
        assert not kernels.enabled()
    assert len(seen) > 10 and all(seen)


def test_use_restores_the_previous_choice() -> None:
    with kernels.use("python"):
        assert not kernels.enabled()
        assert kernels.backend() == "python"
        with kernels.use("numba"):
            assert kernels.backend() == "numba"
        assert kernels.backend() == "python"


def test_use_restores_after_an_exception() -> None:
    before = kernels.backend()
    with pytest.raises(RuntimeError), kernels.use("python"):
        raise RuntimeError("boom")
    assert kernels.backend() == before


@pytest.mark.parametrize("bad", ["Numba", "cython", "", None, 1])
def test_unknown_backend_is_named(bad: object) -> None:
    with pytest.raises(ValidationError, match=repr(bad).replace("(", r"\(")):
        kernels.set_backend(bad)  # type: ignore[arg-type]


def test_numba_without_numba_is_a_usage_error(monkeypatch: pytest.MonkeyPatch) -> None:
    before = kernels.choice()
    kernels.set_backend("auto")
    monkeypatch.setattr(kernels, "_AVAILABLE", False)
    try:
        with pytest.raises(UsageError, match="fast"):
            kernels.set_backend("numba")
        with kernels.use("auto"), kernels.batch():  # auto falls back to the reference code
            assert kernels.backend() == "python"
    finally:
        monkeypatch.undo()
        kernels.set_backend(before)  # type: ignore[arg-type]


def _backend_in_subprocess(value: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, kernels.ENV_VAR: value}
    code = "from encircle import kernels; print(kernels.backend())"
    return subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=False
    )


@pytest.mark.parametrize(
    ("value", "expected"), [("python", "python"), (" NUMBA ", "numba"), ("auto", "python")]
)
def test_environment_variable_chooses(value: str, expected: str) -> None:
    out = _backend_in_subprocess(value)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == expected


def test_bad_environment_variable_warns_at_the_first_batch_and_keeps_auto() -> None:
    out = _backend_in_subprocess("fortran")  # the import alone: silent, auto
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "python" and out.stderr == ""
    code = (
        "import warnings; from encircle import kernels\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    with kernels.batch(): pass\n"
        "    with kernels.batch(): pass\n"
        "print(kernels.choice(), len(w), str(w[0].message))"
    )
    env = {**os.environ, kernels.ENV_VAR: "fortran"}
    run = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=False
    )
    assert run.returncode == 0, run.stderr
    choice, count, message = run.stdout.strip().split(" ", 2)
    assert choice == "auto" and count == "1"  # once
    assert "ENCIRCLE_KERNELS" in message and "'fortran'" in message


def test_cli_rejects_a_bad_environment_variable_in_one_line() -> None:
    env = {**os.environ, kernels.ENV_VAR: "fortran"}
    out = subprocess.run(
        [sys.executable, "-m", "encircle", "list"],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("encircle: error: ")
    assert "ENCIRCLE_KERNELS" in lines[0] and "'fortran'" in lines[0]


def test_cli_kernels_option_sets_the_backend() -> None:
    code = (
        "import sys; from encircle.cli import main; from encircle import kernels, cli;"
        "import os;"
        "rc = main(['--kernels', 'python', 'list']);"
        "print('BACKEND', kernels.backend(), os.environ[kernels.ENV_VAR], rc)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    assert "BACKEND python python 0" in out.stdout


def test_errors_are_encircle_errors() -> None:
    assert issubclass(ValidationError, EncircleError)
    assert issubclass(UsageError, EncircleError)


# -- CPython's hypot, written out --------------------------------------------------------
def _pairs(seed: int, n: int, lo: int, hi: int) -> tuple[list[float], list[float]]:
    rng = np.random.default_rng(seed)
    with np.errstate(over="ignore"):
        x = rng.standard_normal(n) * np.exp2(rng.integers(lo, hi, n).astype(float))
        y = rng.standard_normal(n) * np.exp2(rng.integers(lo, hi, n).astype(float))
        # near-equal magnitudes and small integers (Pythagorean ties), where rounding is close
        y[::3] = x[::3] * np.exp2(rng.integers(-3, 3, x[::3].size).astype(float))
    ints = rng.integers(-2000, 2000, (2, 4000)).astype(float)
    return np.concatenate([x, ints[0]]).tolist(), np.concatenate([y, ints[1]]).tolist()


@pytest.mark.parametrize("fn", ["compiled", "python"])
def test_hypot_is_cpythons_bit_for_bit(fn: str) -> None:
    from encircle._kernels.common import hypot

    h = hypot if fn == "compiled" else hypot.py_func
    xs, ys = _pairs(7, 40_000, -1020, 1020)
    bad = [(a, b) for a, b in zip(xs, ys, strict=True) if h(a, b) != math.hypot(a, b)]
    assert bad == []


def _mul12_lo(v: float, hi: float) -> float:
    """Dekker's mul12 error of ``hi = v * v`` (the kernels' squares before the fma)."""
    c = 134217729.0 * v
    hp = c - (c - v)
    lp = v - hp
    return ((hp * hp - hi) + hp * lp + lp * hp) + lp * lp


def test_square_error_is_dekkers_mul12_bit_for_bit() -> None:
    """The kernels' exact square error (fma from 2**-480 up) equals mul12 everywhere."""
    from encircle._kernels.common import _square_lo

    rng = np.random.default_rng(11)
    # every binade of [2**-1074, 2), the threshold's neighbourhood and h near 1 densely
    e = np.concatenate([rng.integers(-1074, 1, 60_000), rng.integers(-484, -476, 20_000)])
    vs = (rng.random(e.size) + 1.0) * np.exp2(e.astype(float) - 1.0)
    near_one = 1.0 + rng.integers(-(2**30), 2**30, 20_000) * 2.0**-52
    values = [*vs.tolist(), *near_one.tolist(), 0.0, 5e-324, 2.0**-480, 2.0**-481]
    bad = [
        v
        for v in values
        if struct.pack("<d", _square_lo(v, v * v)) != struct.pack("<d", _mul12_lo(v, v * v))
    ]
    assert bad == []


@pytest.mark.parametrize(
    ("x", "y"),
    [
        (0.0, 0.0),
        (-0.0, 0.0),
        (3.0, 4.0),
        (0.0, -5.0),
        (1e308, 1e308),
        (math.inf, math.nan),
        (math.nan, -math.inf),
        (math.nan, 1.0),
        (-math.inf, 2.0),
        (2.2250738585072014e-308, 1e-310),
    ],
)
def test_hypot_special_values(x: float, y: float) -> None:
    from encircle._kernels.common import hypot

    want = math.hypot(x, y)
    got = hypot(x, y)
    assert (math.isnan(want) and math.isnan(got)) or got == want


# -- stale machine code across files -----------------------------------------------------
def _fake_kernel_module(src: Path, cache: Path) -> types.ModuleType:
    module = types.ModuleType("fake_kernels")
    module.__file__ = str(src / "a.py")
    module.kernel = types.SimpleNamespace(_cache=types.SimpleNamespace(_cache_path=str(cache)))  # type: ignore[attr-defined]
    return module


def test_a_changed_kernel_source_drops_the_kernels_cache(tmp_path: Path) -> None:
    src, cache = tmp_path / "src", tmp_path / "cache"
    src.mkdir()
    cache.mkdir()
    (src / "a.py").write_text("x = 1\n")
    (src / "b.py").write_text("y = 2\n")
    ours = [cache / "a.kernel-10.py311.nbi", cache / "b.helper-3.py311.1.nbc"]
    theirs = [cache / "zzz.other-1.py311.nbi", cache / "a.py311.pyc"]
    for f in ours + theirs:
        f.write_bytes(b"old")
    module = _fake_kernel_module(src, cache)

    kernels._fresh_cache(module)  # no stamp yet: ours go, theirs stay
    assert [f.exists() for f in ours] == [False, False]
    assert all(f.exists() for f in theirs)
    stamp = (cache / "encircle-kernels.stamp").read_text()

    for f in ours:  # written by the new sources
        f.write_bytes(b"new")
    kernels._fresh_cache(module)  # the same sources: kept
    assert all(f.exists() for f in ours)
    assert (cache / "encircle-kernels.stamp").read_text() == stamp

    (src / "b.py").write_text("y = 3\n")  # a callee's file changed
    kernels._fresh_cache(module)
    assert not any(f.exists() for f in ours)
    assert all(f.exists() for f in theirs)
    assert (cache / "encircle-kernels.stamp").read_text() != stamp


def test_a_broken_numba_counts_as_missing(tmp_path: Path) -> None:
    fake = tmp_path / "numba"
    fake.mkdir()
    (fake / "__init__.py").write_text("raise ImportError('built for another NumPy')\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), *sys.path])}
    env.pop(kernels.ENV_VAR, None)
    code = (
        "from encircle import kernels\n"
        "with kernels.batch(): print(kernels.available(), kernels.backend())\n"
        "try:\n"
        "    kernels.set_backend('numba')\n"
        "except Exception as exc:\n"
        "    print(type(exc).__name__, exc)\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=False
    )
    assert run.returncode == 0, run.stderr
    first, second = run.stdout.strip().splitlines()
    assert first == "False python"  # auto falls back to the reference code
    assert second.startswith("UsageError") and "built for another NumPy" in second
    cli = subprocess.run(
        [sys.executable, "-m", "encircle", "--kernels", "numba", "list"],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert cli.returncode == 2
    lines = cli.stderr.strip().splitlines()
    assert len(lines) == 1 and "built for another NumPy" in lines[0]


# -- a kernel Numba cannot compile: the batch is replayed on the reference code ----------
def _failing_kernels(monkeypatch: pytest.MonkeyPatch, error: BaseException) -> None:
    def fail(*args: object) -> object:
        raise error

    for module, name in (
        ("metrics", "hull_pass"),
        ("metrics", "fold_margins"),
        ("voronoi", "evader_cells"),
        ("voronoi", "voronoi_inputs"),
        ("step", "pursuer_inputs_ok"),
        ("step", "advance"),
    ):
        monkeypatch.setattr(kernels.load(module), name, fail)
    # restored after the test, whatever disable() does to them
    monkeypatch.setattr(kernels, "_AVAILABLE", kernels._AVAILABLE)
    monkeypatch.setattr(kernels, "_UNAVAILABLE_WHY", kernels._UNAVAILABLE_WHY)


def _voronoi_rows(n: int) -> list[dict[str, object]]:
    import encircle
    from encircle.batch import simulate_batch_table
    from encircle.experiments.families import FAMILIES, sample_scenario

    rng = np.random.default_rng(3)
    starts = [sample_scenario(FAMILIES[k % len(FAMILIES)], rng, n_pursuers=5) for k in range(n)]
    starts.append(encircle.Scenario.paper())
    table = simulate_batch_table(starts, "voronoi", "straight", list(range(len(starts))))
    return [{k: v for k, v in row.items() if k != "compute_time"} for row in table.rows()]


def test_a_kernel_numba_cannot_compile_falls_back_with_the_same_results(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from numba.core.errors import TypingError

    want = _voronoi_rows(6)  # the reference backend (the session's default)
    before = kernels.choice()
    _failing_kernels(monkeypatch, TypingError("a newer Numba cannot type this kernel"))
    try:
        with kernels.use("auto"), pytest.warns(UserWarning, match="newer Numba"):
            got = _voronoi_rows(6)
        assert got == want
        assert not kernels.available()  # off for the rest of the process
        with kernels.batch():
            assert not kernels.enabled()
        with pytest.raises(UsageError, match="a compiled kernel failed"):
            kernels.set_backend("numba")
    finally:
        monkeypatch.undo()
        kernels.set_backend(before)  # type: ignore[arg-type]
    assert kernels.available()


def test_other_errors_inside_a_kernel_propagate(monkeypatch: pytest.MonkeyPatch) -> None:
    before = kernels.choice()
    _failing_kernels(monkeypatch, RuntimeError("not Numba's"))
    try:
        with kernels.use("auto"), pytest.raises(RuntimeError, match="not Numba's"):
            _voronoi_rows(2)
        assert kernels.available()
    finally:
        monkeypatch.undo()
        kernels.set_backend(before)  # type: ignore[arg-type]


def test_is_kernel_error() -> None:
    from numba.core.errors import LoweringError, NumbaError, TypingError

    assert kernels.is_kernel_error(TypingError("x"))
    assert kernels.is_kernel_error(NumbaError("x"))
    assert kernels.is_kernel_error(LoweringError("x"))
    assert not kernels.is_kernel_error(ValueError("x"))
    assert not kernels.is_kernel_error(ValidationError("x"))
