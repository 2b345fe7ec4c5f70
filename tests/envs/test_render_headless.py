"""Human rendering without a display: Gymnasium's make and PettingZoo's render_test, headless."""

from __future__ import annotations

import sys
import warnings

import gymnasium
import numpy as np
import pytest
from pettingzoo.test import render_test

import encircle.envs  # registers the Gymnasium ids
import encircle.envs.render as render
from encircle.envs import EvaderEnv, PursuerTeamEnv, parallel_env
from encircle.envs.render import HeadlessRenderWarning
from encircle.errors import ValidationError


@pytest.fixture()
def headless(monkeypatch: pytest.MonkeyPatch) -> None:
    """A Linux machine without a display (and no SDL dummy video driver for pygame)."""
    for var in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER", "MPLBACKEND"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(sys, "platform", "linux")


def test_metadata_lists_both_modes_on_every_machine() -> None:
    for cls in (EvaderEnv, PursuerTeamEnv, encircle.envs.PursuitParallelEnv):
        assert cls.metadata["render_modes"] == ["human", "rgb_array"]
    assert encircle.envs.RENDER_MODES == ("human", "rgb_array")


@pytest.mark.usefixtures("headless")
def test_gymnasium_make_human_headless_falls_back_with_one_warning() -> None:
    with pytest.warns(HeadlessRenderWarning, match=r"render_mode 'human': no display") as rec:
        env = gymnasium.make("encircle/Evader-v0", render_mode="human")
    assert len(rec) == 1 and "\n" not in str(rec[0].message)
    # our environment, not Gymnasium's pygame HumanRendering wrapper around rgb_array
    assert not isinstance(env, gymnasium.wrappers.HumanRendering)
    assert env.unwrapped.render_mode == "human" and env.render_mode == "human"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing more while playing
        env.reset(seed=0)
        for _ in range(3):
            env.step(env.action_space.sample())
        assert env.render() is None
    assert "matplotlib.pyplot" not in sys.modules or env.unwrapped._renderer._pyplot is None
    env.close()


@pytest.mark.usefixtures("headless")
def test_headless_human_can_be_made_an_error() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", HeadlessRenderWarning)
        with pytest.raises(HeadlessRenderWarning, match="render_mode 'human'"):
            EvaderEnv(render_mode="human")
        with pytest.raises(HeadlessRenderWarning, match="render_mode 'human'"):
            parallel_env(render_mode="human")


@pytest.mark.usefixtures("headless")
def test_pettingzoo_render_test_passes_headless() -> None:
    def make(render_mode: str | None = None) -> object:
        # the pursuit strategy plays no part in rendering; direct-charge builds fastest
        return encircle.envs.env(render_mode=render_mode, strategy="direct-charge")

    with pytest.warns(HeadlessRenderWarning):
        render_test(make)


@pytest.mark.usefixtures("headless")
def test_rgb_array_is_unaffected_headless() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        e = parallel_env(render_mode="rgb_array")
        e.reset(seed=0)
        frame = e.render()
    assert isinstance(frame, np.ndarray) and frame.shape == (480, 480, 3)
    e.close()


def test_a_non_interactive_mplbackend_falls_back(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    with pytest.warns(HeadlessRenderWarning, match="MPLBACKEND='Agg' is not an interactive"):
        assert render.opens_window("human") is False


def test_a_non_interactive_backend_falls_back_too(monkeypatch: pytest.MonkeyPatch) -> None:
    import matplotlib

    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.delenv("MPLBACKEND", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.setattr(matplotlib, "get_backend", lambda: "agg")
    with pytest.warns(HeadlessRenderWarning, match="backend 'agg' is not interactive"):
        env = PursuerTeamEnv(render_mode="human")
    env.reset(seed=0)
    assert env.render() is None


def test_with_a_display_and_an_interactive_backend_a_window_is_planned(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import matplotlib

    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.delenv("MPLBACKEND", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.setattr(matplotlib, "get_backend", lambda: "TkAgg")
    # the backend loads (this machine has no display: loading it is the subprocess test of
    # test_noise_and_checks)
    monkeypatch.setattr(render, "_load_backend", lambda name: None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert render.opens_window("human") is True
        env = EvaderEnv(render_mode="human")  # no window before reset
    assert env._render_window is True
    assert render.opens_window("rgb_array") is False and render.opens_window(None) is False


def test_unknown_mode_is_an_error_naming_it() -> None:
    with pytest.raises(ValidationError, match=r"render_mode must be None or one of .* 'ansi'"):
        EvaderEnv(render_mode="ansi")


@pytest.mark.usefixtures("headless")
def test_blitted_rgb_array_frames_match_a_full_draw() -> None:
    import copy

    e = EvaderEnv(render_mode="rgb_array", strategy="direct-charge")
    e.reset(seed=3)
    e.render()  # draws and keeps the background
    renderer = e._renderer
    assert renderer is not None
    background = renderer._background
    for _ in range(6):
        e.step(np.array([0.3, -1.0], dtype=np.float32))
    frame = e.render()
    assert frame is not None
    assert renderer._background is background  # restored, not redrawn (the view held)
    twin = copy.deepcopy(renderer)  # a renderer copies (its pixel cache is dropped)
    assert np.array_equal(twin.render(e._driver.status()), frame)
    for artist in renderer._moving:
        artist.set_animated(False)
    renderer.canvas.draw()  # everything from scratch
    full = np.asarray(renderer.canvas.buffer_rgba())[..., :3]
    d = np.abs(frame.astype(np.int16) - full.astype(np.int16)).max(axis=-1)
    # the grid lies under the hull's faint fill instead of over it; nothing else moves
    assert np.mean(d > 8) < 0.005 and np.mean(d) < 0.2
    e.close()
