"""Limits and listings a new user meets on the command line and in the environments.

``encircle list`` names the team evaders too; ``encircle verify`` always says its step
limit; an animation's frame rate is one its format can play; ``reproduce`` bounds its
workers as ``sweep`` does; an environment refuses a ``length_scale`` so large that the
observations lose their digits, and ``evader_options`` when no evader is scripted.
"""

from __future__ import annotations

import numpy as np
import pytest

import encircle
from encircle import ValidationError
from encircle.cli import main
from encircle.envs import EvaderEnv, parallel_env
from encircle.evaders import TEAM_EVADERS
from encircle.viz.animate import MAX_GIF_FPS, MAX_MP4_FPS, check_fps


def test_list_names_the_team_evaders(capsys) -> None:
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    section = out.split("team evaders")[1].split("scenarios:")[0]
    for name in TEAM_EVADERS.names():
        assert f"  {name} " in section


def test_verify_always_says_its_step_limit(tmp_path, capsys) -> None:
    rc = main(
        ["verify", "--budget", "2", "--max-steps", "500", "--out", str(tmp_path), "--no-plot"]
    )
    out = capsys.readouterr().out
    assert rc == 0 and "of the 500-step limit" in out


@pytest.mark.parametrize(
    ("fps", "suffix", "ok"),
    [(50, ".gif", True), (51, ".gif", False), (240, ".mp4", True), (241, ".mp4", False)],
)
def test_frame_rates_are_ones_the_format_can_play(fps: int, suffix: str, ok: bool) -> None:
    assert (MAX_GIF_FPS, MAX_MP4_FPS) == (50, 240)
    if ok:
        assert check_fps(fps, suffix) == fps
    else:
        with pytest.raises(ValidationError, match=rf"fps must be at most .* got {fps}$"):
            check_fps(fps, suffix)


def test_animate_refuses_a_gif_faster_than_50_fps(tmp_path, capsys) -> None:
    ep = encircle.simulate(
        encircle.Scenario.paper(), "direct-charge", "straight", seed=0, max_steps=3
    )
    path = ep.save(tmp_path / "ep.npz")
    rc = main(["animate", str(path), "--fps", "100", "--out", str(tmp_path / "a.gif")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "fps must be at most 50 for .gif" in err[0]
    assert not (tmp_path / "a.gif").exists()


def test_reproduce_bounds_its_workers() -> None:
    from encircle.viz.reproduction import run_study

    with pytest.raises(ValidationError, match=r"workers must be at most 256 .* got 300"):
        run_study(workers=300)


def test_a_length_scale_too_large_for_float32_is_refused() -> None:
    with pytest.raises(ValidationError, match=r"length_scale must be <= 8\.51e\+37 .* got 1e\+300"):
        EvaderEnv(length_scale=1e300)
    # the largest allowed keeps a move of u_e = 1 a normal float32
    env = EvaderEnv(length_scale=8.5e37)
    obs, _ = env.reset(seed=0)
    assert np.all(np.abs(obs[obs != 0]) >= np.finfo(np.float32).tiny)


def test_evader_options_without_a_scripted_evader_are_refused() -> None:
    with pytest.raises(ValidationError, match=r"evader_options apply only to a scripted evader"):
        parallel_env(evader_options={"bogus": 1})
    parallel_env(evader="straight", evader_options={"heading": 0.5}).reset(seed=0)


def test_run_refuses_the_frame_rate_before_playing(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    rc = main(["run", "--animate", "gif", "--fps", "51", "--out", "out"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--fps must be at most 50 for .gif" in err[0]
    assert not (tmp_path / "out").exists()  # no game was played, no file written
