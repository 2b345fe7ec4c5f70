"""Every example runs as a script in smoke mode, and says what it is meant to show."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from encircle.simulate import load_episode

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def run(script: str, *args: str, cwd: Path) -> str:
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / script), "--smoke", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    return proc.stdout


def load(script: str) -> ModuleType:
    name = "example_" + script.removesuffix(".py")
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / script)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up while the class is built
    spec.loader.exec_module(module)
    return module


def test_every_example_is_tested() -> None:
    scripts = {p.name for p in EXAMPLES.glob("*.py")}
    assert scripts == {
        "paper_scenario.py",
        "custom_evader.py",
        "rl_environments.py",
        "learn_evader.py",
    }
    readme = (EXAMPLES / "README.md").read_text(encoding="utf-8")
    assert all(name in readme for name in scripts)


@pytest.mark.slow
def test_paper_scenario(tmp_path: Path) -> None:
    out = run("paper_scenario.py", "--out", "results", cwd=tmp_path)
    assert "EGP (Algorithm 1): start" in out
    lines = {line.split(":")[1].split("(")[0].strip(): line for line in out.splitlines()[1:]}
    assert "encirclement kept" in lines["egp-tmpc vs widest-gap"]
    ep = load_episode(tmp_path / "results" / "paper-egp-tmpc-widest-gap.npz")
    assert ep.strategy == "egp-tmpc" and ep.encirclement_kept and ep.captured


@pytest.mark.slow
def test_custom_evader(tmp_path: Path) -> None:
    out = run("custom_evader.py", cwd=tmp_path)
    rows = [line.split() for line in out.splitlines()[1:-1]]
    assert {r[2] for r in rows} == {"break-nearest-edge", "swerve"}
    assert all(r[3] == "yes" for r in rows if r[1] == "egp-tmpc")
    assert "egp-tmpc 0x" in out.splitlines()[-1]
    # direct charge loses the encirclement against the edge breaker on the paper scenario
    assert ["paper", "direct-charge", "break-nearest-edge", "no"] in [r[:4] for r in rows]


@pytest.mark.slow
def test_rl_environments(tmp_path: Path) -> None:
    out = run("rl_environments.py", "--out", "frames", cwd=tmp_path)
    assert "escaped: False" in out and "encirclement kept: True" in out
    assert (tmp_path / "frames" / "evader-v0-frame.png").read_bytes().startswith(PNG_SIGNATURE)


@pytest.mark.slow
def test_learn_evader_runs_and_egp_tmpc_holds(tmp_path: Path) -> None:
    out = run("learn_evader.py", "--out", "learn.json", cwd=tmp_path)
    assert out.splitlines()[-2] == "egp-tmpc: highest escape rate of any evader above: 0.000"
    result = json.loads((tmp_path / "learn.json").read_text(encoding="utf-8"))
    rows = result["evaluation"]
    assert {r["strategy"] for r in rows} == {"egp-tmpc", "voronoi"}
    assert all(r["escape_rate"] == 0.0 for r in rows if r["strategy"] == "egp-tmpc")
    assert all(r["min_margin"] >= 0.0 for r in rows if r["strategy"] == "egp-tmpc")
    # same seed, same result: the script's run equals an in-process run, bit for bit
    module = load("learn_evader.py")
    assert module.main(["--smoke", "--out", str(tmp_path / "again.json")]) == 0
    again = json.loads((tmp_path / "again.json").read_text(encoding="utf-8"))
    assert again == result


def test_learn_evader_policy_is_invariant_to_pursuer_order() -> None:
    module = load("learn_evader.py")
    rng = np.random.default_rng(0)
    theta = rng.standard_normal(module.N_PARAMS)
    obs = rng.uniform(-1, 1, size=10).astype(np.float32)
    perm = obs.reshape(5, 2)[[3, 0, 4, 1, 2]].ravel()
    h, hp = module.heading(theta, obs, 100.0), module.heading(theta, perm, 100.0)
    np.testing.assert_allclose(hp, h, rtol=1e-12)
    # equivariant under rotations of the plane (a quarter turn is exact in float32)
    rot = np.column_stack([-obs.reshape(5, 2)[:, 1], obs.reshape(5, 2)[:, 0]]).ravel()
    hr = module.heading(theta, rot, 100.0)
    np.testing.assert_allclose(hr, [-h[1], h[0]], atol=1e-12)
