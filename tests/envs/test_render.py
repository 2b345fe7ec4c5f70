"""Rendering: real Agg frames, and the documented behaviour of "human" without a display."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import encircle.envs.render as render
from encircle.envs import EvaderEnv, parallel_env
from encircle.errors import ValidationError
from encircle.viz.plots import EVADER_COLOR, HULL_COLOR, PURSUER_COLOR


def _rgb(hex_color: str) -> np.ndarray:
    return np.array([int(hex_color[k : k + 2], 16) for k in (1, 3, 5)])


def _count(frame: np.ndarray, hex_color: str, tol: int = 12) -> int:
    return int(np.sum(np.all(np.abs(frame.astype(int) - _rgb(hex_color)) <= tol, axis=-1)))


def test_rgb_array_frames_show_the_agents_and_change_with_the_game() -> None:
    e = EvaderEnv(render_mode="rgb_array")
    e.reset(seed=0)
    first = e.render()
    assert first is not None
    assert first.dtype == np.uint8 and first.shape == (render.FRAME_SIZE, render.FRAME_SIZE, 3)
    assert _count(first, PURSUER_COLOR) > 100  # five square markers
    assert _count(first, EVADER_COLOR) > 20  # the evader and its capture circle
    for _ in range(20):
        e.step(np.array([1.0, 0.0], dtype=np.float32))
    later = e.render()
    assert later is not None
    assert not np.array_equal(first, later)
    assert _count(later, PURSUER_COLOR) > _count(first, PURSUER_COLOR)  # trails appear
    # a new episode starts a new view
    e.reset(seed=0)
    again = e.render()
    assert again is not None and np.array_equal(again, first)
    e.close()
    e.close()  # idempotent


def test_parallel_env_renders_the_same_picture() -> None:
    p = parallel_env(render_mode="rgb_array")
    p.reset(seed=0)
    frame = p.render()
    e = EvaderEnv(render_mode="rgb_array")
    e.reset(seed=0)
    assert frame is not None and np.array_equal(frame, e.render())
    assert _count(frame, HULL_COLOR, tol=4) > 0  # the hull's edges
    p.close()


def test_render_without_mode_warns_and_returns_none() -> None:
    e = EvaderEnv()
    e.reset(seed=0)
    with pytest.warns(UserWarning, match="without a render_mode"):
        assert e.render() is None


@pytest.mark.parametrize(
    ("env", "platform", "available"),
    [
        ({"MPLBACKEND": "Agg", "DISPLAY": ":0"}, "linux", False),
        ({"MPLBACKEND": "module://matplotlib_inline.backend_inline"}, "darwin", False),
        ({}, "linux", False),
        ({"DISPLAY": ":0"}, "linux", True),
        ({"WAYLAND_DISPLAY": "wayland-0"}, "linux", True),
        ({"MPLBACKEND": "TkAgg", "DISPLAY": ":1"}, "linux", True),
        ({}, "darwin", True),
        ({}, "win32", True),
    ],
)
def test_display_detection(
    monkeypatch: pytest.MonkeyPatch, env: dict[str, str], platform: str, available: bool
) -> None:
    for var in ("MPLBACKEND", "DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(var, raising=False)
    for var, value in env.items():
        monkeypatch.setenv(var, value)
    monkeypatch.setattr(sys, "platform", platform)
    assert render.human_render_available() is available


def test_metadata_lists_the_modes_of_this_machine() -> None:
    # "human" is always offered: without a display it falls back (a warning, no window)
    assert EvaderEnv.metadata["render_modes"] == ["human", "rgb_array"]
    assert list(render.RENDER_MODES) == ["human", "rgb_array"]


def test_human_renderer_needs_an_interactive_backend(monkeypatch: pytest.MonkeyPatch) -> None:
    import matplotlib

    monkeypatch.setattr(matplotlib, "get_backend", lambda: "agg")
    with pytest.raises(ValidationError, match="needs an interactive matplotlib backend, got 'agg'"):
        render.Renderer("human", 5)
