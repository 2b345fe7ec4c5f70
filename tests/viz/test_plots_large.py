"""Plots of many pursuers scale (one collection per role) and titles never warn of glyphs."""

from __future__ import annotations

import warnings
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

import encircle
from encircle.cli import main
from encircle.scenarios import paper
from encircle.viz import plot_episode, plot_trajectories, save_figure
from encircle.viz.plots import LABEL_LIMIT, displayable


def ring(n: int, seed: int = 0) -> np.ndarray:
    """``n`` pursuers in the annulus 50 <= r <= 100 around the origin."""
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0.0, 2.0 * np.pi, n)
    r = rng.uniform(50.0, 100.0, n)
    return np.column_stack([r * np.cos(ang), r * np.sin(ang)])


def episode_of(n: int, strategy: str = "direct-charge", steps: int = 3) -> encircle.Episode:
    scenario = paper().with_(pursuers=ring(n), max_steps=steps, name=f"ring{n}")
    return encircle.simulate(scenario, strategy, "straight", seed=0)


def legend_texts(drawn: encircle.viz.PlotArtists) -> list[str]:
    assert drawn.legend is not None
    return [t.get_text() for t in drawn.legend.get_texts()]


@pytest.fixture(autouse=True)
def _dejavu() -> object:
    """The font matplotlib ships (DejaVu Sans), whatever the machine's defaults: the glyphs
    the tests expect (``ö``, ``☃`` present, the emoji absent) are that font's."""
    with matplotlib.rc_context({"font.family": "DejaVu Sans"}):
        yield


@pytest.fixture(scope="module")
def big() -> encircle.Episode:
    return episode_of(20_000)


def test_twenty_thousand_pursuers_plot_as_one_collection(
    big: encircle.Episode, tmp_path: Path
) -> None:
    drawn = plot_episode(big)
    written = save_figure(drawn.figure, tmp_path / "big")
    assert written == [tmp_path / "big.png"]
    assert written[0].stat().st_size > 10_000
    ax = drawn.axes[0]
    paths = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(paths) == 1
    assert paths[0].get_label() == "pursuers (20000)"
    # a handful of lines (markers, evader), not one per pursuer
    assert len(ax.lines) < 10
    # no per-pursuer "P<i>" labels above the limit
    assert not [t for t in ax.texts if t.get_text().startswith("P")]
    assert "pursuers (20000)" in legend_texts(drawn)


def test_collection_holds_every_pursuer_path(big: encircle.Episode) -> None:
    drawn = plot_trajectories(big)
    (coll,) = [c for c in drawn.axes[0].collections if isinstance(c, LineCollection)]
    P = np.asarray(big.pursuers)
    verts = np.concatenate([p.vertices for p in coll.get_paths()])
    finite = verts[np.all(np.isfinite(verts), axis=1)]
    # every recorded position once, pursuer after pursuer, in step order
    expected = np.transpose(P, (1, 0, 2)).reshape(-1, 2)
    np.testing.assert_array_equal(finite, expected)
    # the data limits cover the pursuers (the collection takes part in autoscaling)
    x0, x1 = drawn.axes[0].get_xlim()
    assert x0 <= P[..., 0].min() and x1 >= P[..., 0].max()


def test_roles_get_one_collection_each_with_counts() -> None:
    ep = episode_of(LABEL_LIMIT + 10, strategy="egp-tmpc", steps=2)
    g, c = len(ep.info["guardians"]), len(ep.info["chasers"])
    assert g + c == LABEL_LIMIT + 10 and g > 0 and c > 0
    drawn = plot_trajectories(ep)
    labels = sorted(
        str(x.get_label()) for x in drawn.axes[0].collections if isinstance(x, LineCollection)
    )
    assert labels == sorted([f"guardians ({g})", f"chasers ({c})"])
    texts = legend_texts(drawn)
    assert f"guardians ({g})" in texts and f"chasers ({c})" in texts


def test_at_the_limit_each_pursuer_keeps_its_line_and_label() -> None:
    ep = episode_of(LABEL_LIMIT)
    drawn = plot_trajectories(ep)
    ax = drawn.axes[0]
    assert not [c for c in ax.collections if isinstance(c, LineCollection)]
    paths = [a for a in drawn.artists["pursuers"] if isinstance(a, Line2D)]
    assert len(paths) == LABEL_LIMIT + 2  # one per pursuer, plus the start and final markers
    names = {t.get_text() for t in drawn.artists["labels"]}
    assert names == {f"P{i}" for i in range(LABEL_LIMIT)}
    assert legend_texts(drawn).count("pursuers") == 1


# -- glyphs -------------------------------------------------------------------------------


EMOJI_NAME = "snö☃ 🐍"


def glyph_warnings(record: list[warnings.WarningMessage]) -> list[str]:
    return [str(w.message) for w in record if "Glyph" in str(w.message)]


def test_raw_emoji_title_warns_so_the_check_can_fail(tmp_path: Path) -> None:
    fig = Figure()
    fig.add_subplot().set_title(EMOJI_NAME)
    with pytest.warns(UserWarning, match="Glyph 128013"):
        fig.savefig(tmp_path / "raw.png")


def test_displayable_replaces_only_missing_glyphs() -> None:
    assert displayable(EMOJI_NAME) == "snö☃ ?"
    assert displayable("paper-norm2 (x, y)") == "paper-norm2 (x, y)"
    assert displayable("🐍", replacement="_") == "_"


def test_emoji_scenario_name_plots_without_glyph_warning(
    tmp_path: Path, recwarn: pytest.WarningsRecorder
) -> None:
    scenario = paper().with_(name=EMOJI_NAME, max_steps=5)
    ep = encircle.simulate(scenario, "direct-charge", "straight", seed=0)
    drawn = plot_episode(ep)
    save_figure(drawn.figure, tmp_path / "emoji")
    assert glyph_warnings(list(recwarn)) == []
    title = drawn.axes[0].get_title()
    assert title.startswith("snö☃ ?:") and "🐍" not in title


def test_cli_run_with_emoji_name_prints_no_warning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    toml = tmp_path / "emoji.toml"
    toml.write_text(
        f'name = "{EMOJI_NAME}"\n'
        "pursuers = [[10.0, 90.0], [-60.0, 80.0], [-90.0, -90.0], [90.0, -10.0]]\n"
        "evader = [0.0, 0.0]\npursuer_speed = 1.1\nevader_speed = 1.0\n"
        'capture_radius = 5.0\nnorm = "inf"\nmax_steps = 5\n',
        encoding="utf-8",
    )
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        code = main(
            [
                "run",
                "--scenario",
                str(toml),
                "--strategy",
                "direct-charge",
                "--out",
                str(tmp_path / "out"),
                "--quiet",
            ]
        )
    assert code == 0
    assert glyph_warnings(record) == []
    err = capsys.readouterr().err
    assert "Glyph" not in err
    assert list((tmp_path / "out").glob("*.png"))
