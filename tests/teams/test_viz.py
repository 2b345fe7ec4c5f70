"""Figures and animations of team games."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from encircle.errors import ValidationError
from encircle.scenario import Scenario
from encircle.teams import simulate_teams
from encircle.viz import save_figure
from encircle.viz.teams import animate_teams, plot_teams

P = np.array(
    [
        [-60, 20],
        [-60, -20],
        [-20, 20],
        [-20, -20],
        [20, 20],
        [20, -20],
        [60, 20],
        [60, -20],
        [0, 40],
    ],
    dtype=float,
)
SC = Scenario(pursuers=P, evaders=[[-40, 0], [40, 0]], max_steps=300, name="pair")


@pytest.mark.slow
def test_plot_and_gif(tmp_path) -> None:
    ep = simulate_teams(SC, "egp-tmpc", "split", seed=0, max_steps=8)
    paths = save_figure(plot_teams(ep), tmp_path / "teams", formats=("png", "svg"))
    assert [p.suffix for p in paths] == [".png", ".svg"] and all(p.stat().st_size for p in paths)
    gif = animate_teams(ep, tmp_path / "teams.gif", stride=4, dpi=40)
    with Image.open(gif) as im:
        assert im.n_frames == 3  # t = 0, 4, 8
    with pytest.raises(ValidationError):
        animate_teams(ep, tmp_path / "teams.avi")
    with pytest.raises(ValidationError):
        plot_teams("not an episode")  # type: ignore[arg-type]
