"""Plots read episodes and partitions, draw into given axes and save real files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.quiver import Quiver

from encircle.errors import ValidationError
from encircle.partition import find_egp
from encircle.scenario import Scenario
from encircle.simulate import Episode, load_episode, simulate
from encircle.viz import (
    PlotArtists,
    plot_episode,
    plot_metrics,
    plot_partition,
    plot_trajectories,
    save_figure,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: Pursuers that leave a gap of more than pi around the origin: no EGP exists.
OPEN_PURSUERS = np.array([[10.0, 10.0], [20.0, 5.0], [10.0, -10.0], [30.0, 2.0], [-2.0, 20.0]])


@pytest.fixture(scope="module")
def egp_episode() -> Episode:
    return simulate(Scenario.paper(), "egp-tmpc", "widest-gap", seed=0)


@pytest.fixture(scope="module")
def dc_episode() -> Episode:
    return simulate(Scenario.paper(), "direct-charge", "straight", seed=0, max_steps=200)


def _new_ax() -> Axes:
    return Figure().add_subplot()


def _check_drawn(result: PlotArtists, *axes: object) -> None:
    assert isinstance(result, PlotArtists)
    assert len(result) > 0
    assert len(list(result)) == len(result)
    assert all(isinstance(a, Artist) for a in result)
    for ax in axes:
        assert ax in result.axes
    children = {id(c) for ax in result.axes for c in ax.get_children()}
    # every returned artist lives on one of the axes (lines, patches, texts, collections)
    assert all(id(a) in children for a in result)


def test_plot_trajectories_draws_on_given_ax(egp_episode: Episode) -> None:
    ax = _new_ax()
    res = plot_trajectories(egp_episode, ax=ax, show_hull_every=20)
    _check_drawn(res, ax)
    assert res.figure is ax.figure
    assert len(res.artists["pursuers"]) == egp_episode.scenario.n_pursuers + 2
    assert res.artists["sectors"], "egp-tmpc episodes show the EGP sectors"
    assert res.artists["hull"] and res.artists["hull_history"] and res.artists["capture"]
    assert ax.get_aspect() == 1.0
    labels = [t.get_text() for t in res.legend.get_texts()] if res.legend else []
    assert "guardians" in labels and "chasers" in labels
    assert "captured at step" in ax.get_title()
    # the sector rays (3x the data extent) do not blow up the axes limits
    assert ax.get_xlim()[1] < 3 * np.abs(egp_episode.pursuers).max()


def test_plot_trajectories_new_figure_and_no_sectors(
    egp_episode: Episode, dc_episode: Episode
) -> None:
    res = plot_trajectories(egp_episode, show_sectors=False)
    assert isinstance(res.figure, Figure) and len(res.axes) == 1
    assert res.artists["sectors"] == []
    res = plot_trajectories(dc_episode)
    assert res.artists["sectors"] == []
    assert "encirclement lost at step" in res.axes[0].get_title()


def test_plot_trajectories_rejects_bad_hull_every(egp_episode: Episode) -> None:
    with pytest.raises(ValidationError, match="show_hull_every"):
        plot_trajectories(egp_episode, show_hull_every=0)
    with pytest.raises(TypeError):
        plot_trajectories(egp_episode, colour="red")


def test_plot_metrics_two_panels(dc_episode: Episode) -> None:
    fig = Figure()
    axes = (fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2))
    res = plot_metrics(dc_episode, axes=axes)
    _check_drawn(res, *axes)
    (margin,) = res.artists["hull_margin"][:1]
    assert np.array_equal(margin.get_ydata(), dc_episode.hull_margin)
    # dashed zero line and dashed capture radius
    zero, r_c = res.artists["references"]
    assert zero.get_ydata()[0] == 0.0 and zero.get_linestyle() == "--"
    assert r_c.get_ydata()[0] == dc_episode.scenario.capture_radius
    assert len(res.artists["events"]) == 2  # first violation and capture
    with pytest.raises(ValidationError, match="two"):
        plot_metrics(dc_episode, axes=axes[:1])


def test_plot_episode_three_axes(egp_episode: Episode) -> None:
    res = plot_episode(egp_episode)
    assert len(res.axes) == 3 and len(res.figure.axes) == 3
    assert {"pursuers", "hull_margin", "nearest_distance"} <= set(res.artists)


def test_plot_from_loaded_episode(egp_episode: Episode, tmp_path: Path) -> None:
    loaded = load_episode(egp_episode.save(tmp_path / "ep.json"))
    res = plot_trajectories(loaded)
    assert res.artists["sectors"]


def test_plot_partition_exists() -> None:
    sc = Scenario.paper()
    egp = find_egp(sc.pursuers, sc.evader)
    ax = _new_ax()
    res = plot_partition(sc.pursuers, sc.evader, egp, ax=ax)
    _check_drawn(res, ax)
    assert len(res.artists["chosen"]) == 4
    # per sector: wedge, ray and width label
    assert len(res.artists["sectors"]) == 3 * 4
    assert "4 sectors" in ax.get_title()
    # the dict form stored in an episode's info plots the same
    res2 = plot_partition(sc.pursuers, sc.evader, egp.to_dict())
    assert len(res2.artists["sectors"]) == 12


def test_plot_partition_no_egp() -> None:
    egp = find_egp(OPEN_PURSUERS, [0.0, 0.0])
    assert not egp.exists
    ax = _new_ax()
    res = plot_partition(OPEN_PURSUERS, [0.0, 0.0], egp, ax=ax)
    _check_drawn(res, ax)
    assert res.artists["sectors"] == [] and res.artists["chosen"] == []
    assert res.artists["gap"]
    title = ax.get_title()
    assert title.startswith("no EGP") and "not strictly encircled" in title
    assert len(title) < 150  # the reason is shortened


def test_plot_partition_validates() -> None:
    sc = Scenario.paper()
    egp = find_egp(sc.pursuers, sc.evader)
    with pytest.raises(ValidationError, match="pursuers"):
        plot_partition(sc.pursuers[:2], sc.evader, egp)
    with pytest.raises(ValidationError, match="shape"):
        plot_partition(sc.pursuers, [0.0, 0.0, 0.0], egp)
    with pytest.raises(ValidationError, match="widths"):
        plot_partition(sc.pursuers, sc.evader, {"exists": True, "start": 0.0, "widths": [1.0]})


@pytest.mark.slow
def test_save_figure_png_and_pdf(tmp_path: Path) -> None:
    sc = Scenario.paper()
    res = plot_partition(sc.pursuers, sc.evader, find_egp(sc.pursuers, sc.evader))
    paths = save_figure(res.figure, tmp_path / "sub" / "part", formats=("png", "pdf"), dpi=50)
    assert [p.name for p in paths] == ["part.png", "part.pdf"]
    png, pdf = (p.read_bytes() for p in paths)
    assert png.startswith(PNG_SIGNATURE) and len(png) > 1000
    assert pdf.startswith(b"%PDF") and len(pdf) > 1000
    # a format suffix on the stem is dropped, a single format may be a string
    (again,) = save_figure(res.figure, tmp_path / "x.png", formats="png", dpi=50)
    assert again == tmp_path / "x.png"


def test_save_figure_validates(tmp_path: Path) -> None:
    fig = Figure()
    with pytest.raises(ValidationError, match="supported"):
        save_figure(fig, tmp_path / "a", formats=("gif",))
    with pytest.raises(ValidationError, match="dpi"):
        save_figure(fig, tmp_path / "a", dpi=0)
    with pytest.raises(ValidationError, match="Figure"):
        save_figure("not a figure", tmp_path / "a")


# -- double-integrator episodes (issue 15): velocity arrows and the tube ---------------------


def _di_start(norm: str = "inf") -> Scenario:
    """A "moving" start (seed 2) from which egp-tmpc's double-integrator tubes can start."""
    from encircle.experiments.families import sample_scenario

    base = Scenario.paper().with_(
        pursuer_speed=1.2, dynamics="double-integrator", accel_limit=0.3, max_steps=400
    )
    return sample_scenario(
        "moving", np.random.default_rng(2), n_pursuers=5, speed_ratio=1.2, norm=norm, base=base
    )


@pytest.fixture(scope="module")
def di_episode() -> Episode:
    return simulate(_di_start(), "egp-tmpc", "widest-gap", seed=0, max_steps=20)


def _quivers(ax: Axes) -> list[Quiver]:
    return [c for c in ax.get_children() if isinstance(c, Quiver)]


def test_di_plot_draws_arrows_at_the_stamps_and_writes_files(
    di_episode: Episode, tmp_path: Path
) -> None:
    ax = _new_ax()
    res = plot_trajectories(di_episode, ax=ax, velocity_stamps=5)
    _check_drawn(res, ax)
    quivers = _quivers(ax)
    assert len(quivers) == 5 and res.artists["velocities"] == quivers
    P = np.asarray(di_episode.pursuers)
    V = np.asarray(di_episode.pursuer_velocities)
    gains = []
    for q, t in zip(quivers, (0, 5, 10, 15, 20), strict=True):
        assert np.array_equal(q.get_offsets(), P[t])  # arrows start at the positions
        uv = np.column_stack([q.U, q.V])
        moving = np.abs(V[t]) > 0
        gains.append(uv[moving] / V[t][moving])
    assert np.allclose(np.concatenate(gains), np.concatenate(gains)[0], rtol=1e-12)
    labels = [t.get_text() for t in res.legend.get_texts()] if res.legend else []
    assert any(lab.startswith("velocity x") and "t = 0, 5, 10, 15, 20" in lab for lab in labels)
    written = save_figure(res.figure, tmp_path / "di", "png", dpi=30)
    assert [p.name for p in written] == ["di.png"]
    assert written[0].read_bytes()[:8] == PNG_SIGNATURE


@pytest.mark.slow
def test_di_episode_figure_writes_svg_with_the_arrows(di_episode: Episode, tmp_path: Path) -> None:
    res = plot_episode(di_episode)
    assert len(_quivers(res.axes[0])) == 5
    (svg,) = save_figure(res.figure, tmp_path / "di", "svg")
    text = svg.read_text(encoding="utf-8")
    assert text.count("<svg") == 1 and text.count('id="Quiver_') == 5


def test_di_tube_is_the_rpi_extent_around_the_real_position_without_a_nominal(
    di_episode: Episode,
) -> None:
    from dataclasses import replace

    # episodes written before egp-tmpc recorded its nominal plan: no "nominal" key
    tube = {k: v for k, v in di_episode.info["tube"].items() if k != "nominal"}
    di_episode = replace(di_episode, info={**di_episode.info, "tube": tube})
    res = plot_trajectories(di_episode, velocity_stamps=3)
    r = float(di_episode.info["tube"]["position_extent"])
    guardians = sorted(di_episode.info["guardians"])
    patches = res.artists["tube"]
    assert r > 0 and len(patches) == 3 * len(guardians)
    P = np.asarray(di_episode.pursuers)
    k = 0
    for t in (0, 10, 20):
        for i in guardians:
            patch = patches[k]
            assert isinstance(patch, Rectangle)  # the inf-norm ball is a square
            assert patch.get_width() == pytest.approx(2 * r) == patch.get_height()
            centre = np.array(patch.get_xy()) + r
            assert np.allclose(centre, P[t, i], rtol=0, atol=1e-12)
            k += 1
    labels = [t.get_text() for t in res.legend.get_texts()] if res.legend else []
    assert any("real position (nominal not recorded)" in lab for lab in labels)


def test_egp_tmpc_records_the_nominal_the_plot_draws(di_episode: Episode) -> None:
    res = plot_trajectories(di_episode, velocity_stamps=2)
    labels = [t.get_text() for t in res.legend.get_texts()] if res.legend else []
    assert any("around the nominal z_0" in lab for lab in labels)


def test_di_tube_is_drawn_around_a_recorded_nominal(di_episode: Episode) -> None:
    from dataclasses import replace

    guardians = sorted(di_episode.info["guardians"])
    P = np.asarray(di_episode.pursuers)
    Z = P[:, guardians] + np.array([1.5, -2.0])  # a made-up nominal, offset from x
    info = {**di_episode.info, "tube": {**di_episode.info["tube"], "nominal": Z.tolist()}}
    res = plot_trajectories(replace(di_episode, info=info), velocity_stamps=2)
    r = float(info["tube"]["position_extent"])
    centres = [np.array(p.get_xy()) + r for p in res.artists["tube"]]
    expected = [Z[t, j] for t in (0, 20) for j in range(len(guardians))]
    assert np.allclose(centres, expected, rtol=0, atol=1e-12)
    labels = [t.get_text() for t in res.legend.get_texts()] if res.legend else []
    assert any("around the nominal z_0" in lab for lab in labels)


def test_di_baseline_gets_arrows_and_no_tube() -> None:
    ep = simulate(_di_start("2"), "voronoi", "straight", seed=0, max_steps=8)
    res = plot_trajectories(ep, velocity_stamps=4)
    assert len(_quivers(res.axes[0])) == 4 and res.artists["tube"] == []


def test_single_integrator_plots_are_unchanged(egp_episode: Episode) -> None:
    res = plot_trajectories(egp_episode)
    assert egp_episode.pursuer_velocities is None
    assert set(res.artists) == {
        "sectors",
        "hull_history",
        "hull",
        "pursuers",
        "evader",
        "capture",
        "labels",
    }
    assert _quivers(res.axes[0]) == []
    labels = [t.get_text() for t in res.legend.get_texts()] if res.legend else []
    assert not any("velocity" in lab or "tube" in lab for lab in labels)


def test_velocity_stamps_validated(di_episode: Episode) -> None:
    for bad in (-1, 2.5, True):
        with pytest.raises(ValidationError, match="velocity_stamps"):
            plot_trajectories(di_episode, velocity_stamps=bad)  # type: ignore[arg-type]
    res = plot_trajectories(di_episode, velocity_stamps=0)
    assert _quivers(res.axes[0]) == [] and "velocities" not in res.artists


def _ray_angles(res: PlotArtists) -> np.ndarray:
    """Angles (rad, in [0, 2 pi)) of the sector boundary rays drawn."""
    from matplotlib.lines import Line2D

    rays = [a for a in res.artists["sectors"] if isinstance(a, Line2D)]
    out = []
    for ray in rays:
        x, y = (np.asarray(v, dtype=float) for v in ray.get_data())
        out.append(np.arctan2(y[1] - y[0], x[1] - x[0]) % (2 * np.pi))
    return np.sort(np.array(out))


def _boundaries(start: float, widths: list[float]) -> np.ndarray:
    w = np.asarray(widths, dtype=float)
    return np.sort((start + np.concatenate([[0.0], np.cumsum(w[:-1])])) % (2 * np.pi))


def _same_angles(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.all(np.abs(np.angle(np.exp(1j * (a - b)))) < 1e-9))


def test_plot_episode_draws_the_partition_held_at_t0_not_the_egp(
    egp_episode: Episode, tmp_path: Path
) -> None:
    info = egp_episode.info
    held, egp = info["partition"], info["egp"]
    want = _boundaries(held["start"], held["widths"])
    # the centred partition differs from the EGP's boundaries in this episode
    assert not _same_angles(want, _boundaries(egp["start"], egp["widths"]))
    res = plot_episode(egp_episode)
    assert _same_angles(_ray_angles(res), want)
    labels = [t.get_text() for t in res.legend.get_texts()] if res.legend else []
    assert "partition held (centred EGP, t = 0)" in labels
    assert "EGP sector boundaries (t = 0)" not in labels
    written = save_figure(res.figure, tmp_path / "held", "png")
    assert written[0].read_bytes()[:8] == PNG_SIGNATURE


def test_plot_trajectories_without_recorded_partition_draws_the_egp(
    egp_episode: Episode,
) -> None:
    from dataclasses import replace

    info = {k: v for k, v in egp_episode.info.items() if k != "partition"}
    ep = replace(egp_episode, info=info)
    res = plot_trajectories(ep)
    egp = info["egp"]
    assert _same_angles(_ray_angles(res), _boundaries(egp["start"], egp["widths"]))
    labels = [t.get_text() for t in res.legend.get_texts()] if res.legend else []
    assert "EGP sector boundaries (t = 0)" in labels


def test_plot_trajectories_partition_equal_to_the_egp_is_labelled_egp(
    egp_episode: Episode,
) -> None:
    from dataclasses import replace

    egp = egp_episode.info["egp"]
    info = {**egp_episode.info, "partition": {"start": egp["start"], "widths": egp["widths"]}}
    res = plot_trajectories(replace(egp_episode, info=info))
    labels = [t.get_text() for t in res.legend.get_texts()] if res.legend else []
    assert "EGP sector boundaries (t = 0)" in labels
