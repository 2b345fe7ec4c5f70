"""The paper's figures: the bottom-boundary metric, Fig. ERP, snapshots, comparison, the
``figures`` and ``reproduce`` commands and the report they write."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.artist import Artist
from matplotlib.figure import Figure

import encircle.cli
from encircle.cli import main
from encircle.cli import viz as viz_commands
from encircle.errors import RegistryError, ValidationError
from encircle.geometry import convex_hull, hull_margin
from encircle.metrics import (
    bottom_boundary_distance,
    bottom_boundary_escape,
    lower_chain,
    polygon_indices,
)
from encircle.partition import find_egp
from encircle.scenario import Scenario
from encircle.simulate import Episode
from encircle.strategies import STRATEGIES
from encircle.viz import PlotArtists, save_figure
from encircle.viz.figures import (
    DEFAULT_EVADER,
    METHODS,
    FigureData,
    compute_figure_data,
    erp_cases,
    fig_comparison,
    fig_erp_grid,
    fig_snapshots,
    figure_stems,
    make_all_figures,
    snapshot_times,
    write_figures,
)
from encircle.viz.reproduction import (
    Outcome,
    clearest_failure_evader,
    erp_statistics,
    render_report,
    run_study,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
STEMS = (
    "fig-erp",
    "fig-snapshots-egp-tmpc",
    "fig-snapshots-voronoi",
    "fig-snapshots-direct-charge",
    "fig-comparison",
)


def _static_episode(pursuers: list[list[float]], evaders: list[list[float]]) -> Episode:
    """An episode whose pursuers stand still while the evader visits ``evaders``."""
    P0 = np.asarray(pursuers, dtype=float)
    E = np.asarray(evaders, dtype=float)
    T = E.shape[0] - 1
    P = np.repeat(P0[None], T + 1, axis=0)
    margins = np.array([hull_margin(P0, e) for e in E])
    return Episode(
        scenario=Scenario(pursuers=P0, evader=E[0], name="hand"),
        strategy="hand",
        evader_policy="hand",
        seed=0,
        pursuers=P,
        evader=E,
        pursuer_inputs=np.zeros((T, P0.shape[0], 2)),
        evader_inputs=np.diff(E, axis=0),
        encircled=margins >= 0,
        hull_margin=margins,
        nearest_distance=np.array([np.min(np.hypot(*(P0 - e).T)) for e in E]),
        compute_time=np.zeros(T),
        captured=False,
        capture_step=None,
    )


@pytest.fixture(scope="module")
def data() -> FigureData:
    return compute_figure_data()


# -- the bottom boundary ------------------------------------------------------------------


def test_lower_chain_hand_checked() -> None:
    kite = [[-4.0, 0.0], [0.0, -2.0], [4.0, 0.0], [0.0, 4.0]]
    np.testing.assert_array_equal(lower_chain(kite), [[-4, 0], [0, -2], [4, 0]])
    box = [[-2.0, -1.0], [2.0, -1.0], [2.0, 3.0], [-2.0, 3.0]]
    np.testing.assert_array_equal(lower_chain(box), [[-2, -1], [2, -1]])  # no vertical edges
    np.testing.assert_array_equal(lower_chain([[3.0, 1.0], [-1.0, 2.0]]), [[-1, 2], [3, 1]])
    assert lower_chain([[1.0, 0.0], [1.0, 5.0]]).shape == (0, 2)  # vertical segment
    assert lower_chain([[1.0, 1.0], [1.0, 1.0]]).shape == (0, 2)  # a point


def test_bottom_boundary_distance_hand_checked() -> None:
    kite = [[-4.0, 0.0], [0.0, -2.0], [4.0, 0.0], [0.0, 4.0]]
    # inside: distance to the edge (-4,0)-(0,-2) is 8/sqrt(20); below the vertex: -1;
    # on the edge: 0; right of the polygon but above the extended last edge: +dist to (4,0)
    ep = _static_episode(kite, [[0.0, 0.0], [0.0, -3.0], [-2.0, -1.0], [6.0, 2.0], [6.0, 0.0]])
    b = bottom_boundary_distance(ep)
    np.testing.assert_allclose(
        b, [8 / math.sqrt(20), -1.0, 0.0, math.sqrt(8.0), -math.hypot(2.0, 0.0) * 1.0], atol=1e-12
    )
    assert bottom_boundary_escape(ep) == 1
    vertical = _static_episode([[1.0, 0.0], [1.0, 5.0], [1.0, 2.0]], [[0.0, 0.0], [2.0, 1.0]])
    assert np.all(np.isnan(bottom_boundary_distance(vertical)))
    assert bottom_boundary_escape(vertical) is None


@settings(max_examples=60, deadline=None)
@given(
    pts=st.lists(
        st.tuples(st.floats(-50, 50), st.floats(-50, 50)), min_size=3, max_size=8, unique=True
    ),
    q=st.tuples(st.floats(-80, 80), st.floats(-80, 80)),
)
def test_bottom_distance_bounds_the_hull_margin(
    pts: list[tuple[float, float]], q: tuple[float, float]
) -> None:
    P = np.asarray(pts)
    if convex_hull(P).shape[0] < 3:
        return  # degenerate hulls are covered by the hand-checked cases
    chain = lower_chain(P)
    assert np.all(np.diff(chain[:, 0]) > 0)
    ep = _static_episode(P.tolist(), [list(q)])
    b = float(bottom_boundary_distance(ep)[0])
    m = float(ep.hull_margin[0])
    if m >= 0:  # inside: the bottom boundary is part of the boundary, so at least as far
        assert b >= m - 1e-9
    else:  # outside: below the bottom boundary or not, never closer than the hull
        assert abs(b) >= -m - 1e-9


def test_polygon_is_the_guardians_for_egp_tmpc(data: FigureData) -> None:
    ep = data.episodes["egp-tmpc"]
    np.testing.assert_array_equal(polygon_indices(ep), ep.info["guardians"])
    assert len(polygon_indices(ep)) == 4
    dc = data.episodes["direct-charge"]
    np.testing.assert_array_equal(polygon_indices(dc), np.arange(dc.scenario.n_pursuers))
    # the paper scenario's bottom edge runs from (-90, -90) to (90, -10); the evader starts
    # at the origin, at distance |cross| / length from that line
    a, c = np.array([-90.0, -90.0]), np.array([90.0, -10.0])
    d = abs((c - a)[0] * (0 - a[1]) - (c - a)[1] * (0 - a[0])) / np.hypot(*(c - a))
    for ep in data.episodes.values():
        assert bottom_boundary_distance(ep)[0] == pytest.approx(d, rel=1e-12)


def test_snapshot_times() -> None:
    assert snapshot_times(78) == (0, 26, 52, 78)
    assert snapshot_times(2) == (0, 1, 2)
    assert snapshot_times(0) == (0,)
    assert snapshot_times(10, 3) == (0, 5, 10)
    for bad in (-1, 1.5, True):
        with pytest.raises(ValidationError, match="steps"):
            snapshot_times(bad)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="count"):
        snapshot_times(5, 1)


# -- Fig. ERP -------------------------------------------------------------------------------


def test_erp_cases_columns_and_determinism() -> None:
    grid = erp_cases(0)
    assert [len(c) for c in grid.columns] == [3, 3, 3, 3]
    draws = [case.draw for column in grid.columns for case in column]
    assert len(set(draws)) == len(draws) and max(draws) == grid.draws - 1
    for column, m in zip(grid.columns[:3], (4, 5, 6), strict=True):
        for case in column:
            assert case.egp.exists and case.egp.n_sectors == m
            assert np.all(np.abs(case.pursuers) <= 5.0) and case.pursuers.shape == (7, 2)
    for case in grid.columns[3]:  # no EGP with any number of sectors
        assert not any(find_egp(case.pursuers, case.evader, m).exists for m in range(4, 8))
    again = erp_cases(0)
    for c1, c2 in zip(grid.columns, again.columns, strict=True):
        for a, b in zip(c1, c2, strict=True):
            assert a.draw == b.draw and np.array_equal(a.pursuers, b.pursuers)
    other = erp_cases(1)
    assert not np.array_equal(other.columns[0][0].pursuers, grid.columns[0][0].pursuers)
    with pytest.raises(ValidationError, match="sectors"):
        erp_cases(0, sectors=(3,))
    with pytest.raises(ValidationError, match="max_draws"):
        erp_cases(0, max_draws=2)


def test_fig_erp_grid_draws_into_given_axes() -> None:
    grid = erp_cases(0, per_column=1)
    fig = Figure()
    axes = fig.subplots(1, 4)
    res = fig_erp_grid(grid, axes=[axes])
    assert isinstance(res, PlotArtists) and res.figure is fig
    assert set(res.axes) == set(axes)
    assert all(isinstance(a, Artist) for a in res)
    assert len(res.artists["evader"]) == 4 and len(res.artists["titles"]) == 4
    assert res.artists["sectors"] and res.artists["gap"]
    assert "(d) no EGP exists" in axes[3].get_title()
    assert "(a) EGP, 4 sectors" in axes[0].get_title()
    with pytest.raises(ValidationError, match="grid of Axes"):
        fig_erp_grid(grid, axes=Figure().subplots(2, 2))
    with pytest.raises(ValidationError, match="ERPGrid"):
        fig_erp_grid("grid")  # type: ignore[arg-type]


# -- snapshots and comparison ----------------------------------------------------------------


def test_fig_snapshots(data: FigureData) -> None:
    ep = data.episodes["egp-tmpc"]
    res = fig_snapshots(ep)
    assert len(res.axes) == 4
    assert [a.get_title().split("\n")[0] for a in res.axes] == [
        f"t = {t}" for t in snapshot_times(ep.steps)
    ]
    # one polygon per panel, through the 4 guardians; the guardians and the chaser drawn
    assert len(res.artists["polygon"]) == 4
    guardians = list(ep.info["guardians"])
    for t, patch in zip(snapshot_times(ep.steps), res.artists["polygon"], strict=True):
        hull = convex_hull(ep.pursuers[t, guardians])
        np.testing.assert_allclose(patch.get_xy()[:-1], hull)  # closed path
    assert len(res.artists["pursuers"]) == 2 * 4
    assert len(res.artists["moves"]) == 2 * 3  # no move from the final state
    assert res.artists["capture"]
    labels = [t.get_text() for t in res.legend.get_texts()] if res.legend else []
    assert "chaser (Direct Charge)" in labels and "polygon of the guardians" in labels
    # a baseline losing the encirclement: its first violation is one of the instants
    dc = data.episodes["direct-charge"]
    assert dc.first_violation is not None
    titles = [a.get_title() for a in fig_snapshots(dc).axes]
    assert any(t.startswith(f"t = {dc.first_violation}\nOUTSIDE") for t in titles)
    fig = Figure()
    axes = fig.subplots(1, 2)
    res = fig_snapshots(dc, times=[0, dc.steps], axes=list(axes), view="shared")
    assert res.figure is fig and axes[0].get_xlim() == axes[1].get_xlim()
    with pytest.raises(ValidationError, match="outside"):
        fig_snapshots(dc, times=[dc.steps + 1])
    with pytest.raises(ValidationError, match="view"):
        fig_snapshots(dc, view="zoom")


def test_fig_comparison(data: FigureData) -> None:
    fig = Figure()
    ax_a, ax_b = fig.subplots(1, 2)
    res = fig_comparison(data.episodes, axes=[ax_a, ax_b])
    assert res.figure is fig
    assert len(res.artists["bottom_distance"]) == len(res.artists["nearest_distance"]) == 3
    for line, ep in zip(res.artists["bottom_distance"], data.episodes.values(), strict=True):
        np.testing.assert_array_equal(line.get_ydata(), bottom_boundary_distance(ep))
    zero, radius = res.artists["references"]
    assert zero.get_ydata()[0] == 0.0 and zero.get_linestyle() == "--"
    assert radius.get_ydata()[0] == 5.0
    assert "bottom boundary" in ax_a.get_title() and "nearest pursuer" in ax_b.get_title()
    with pytest.raises(ValidationError, match="at least one"):
        fig_comparison([])
    with pytest.raises(ValidationError, match="two matplotlib Axes"):
        fig_comparison(data.episodes, axes=[ax_a])


def test_paper_figures_outcome(data: FigureData) -> None:
    """The default figures show what the paper's Fig. comparison shows for Direct Charge."""
    assert data.evader == DEFAULT_EVADER and list(data.episodes) == list(METHODS)
    ours, dc = data.episodes["egp-tmpc"], data.episodes["direct-charge"]
    assert ours.captured and ours.encirclement_kept and bottom_boundary_escape(ours) is None
    assert dc.captured and not dc.encirclement_kept
    assert bottom_boundary_escape(dc) == dc.first_violation  # it escapes through the bottom


def test_compute_figure_data_is_deterministic(data: FigureData) -> None:
    again = compute_figure_data()
    for name, ep in data.episodes.items():
        assert np.array_equal(ep.pursuers, again.episodes[name].pursuers)
        assert np.array_equal(ep.evader, again.episodes[name].evader)
    with pytest.raises(RegistryError, match="registered"):
        compute_figure_data(methods=("egp-tmpc", "nope"))
    with pytest.raises(ValidationError, match="seed"):
        compute_figure_data(seed=-1)


# -- the figures command ---------------------------------------------------------------------


@pytest.fixture()
def cli(monkeypatch: pytest.MonkeyPatch) -> None:
    modules = encircle.cli.COMMAND_MODULES
    if "encircle.cli.viz" not in modules:  # until the lead lists it in cli.py
        monkeypatch.setattr(encircle.cli, "COMMAND_MODULES", (*modules, "encircle.cli.viz"))


@pytest.mark.slow
def test_figures_command_writes_every_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], cli: None
) -> None:
    assert "voronoi" in STRATEGIES
    out = tmp_path / "figs"
    assert main(["figures", "--out", str(out), "--dpi", "50"]) == 0
    text = capsys.readouterr().out
    expected = [out / f"{stem}.{fmt}" for stem in STEMS for fmt in ("png", "pdf")]
    assert sorted(out.iterdir()) == sorted(expected)
    for path in expected:
        assert f"wrote {path}" in text
        head = path.read_bytes()[:8]
        assert head == PNG_SIGNATURE if path.suffix == ".png" else head.startswith(b"%PDF-")
        assert path.stat().st_size > 5_000
    for method in METHODS:
        assert f"{method} vs {DEFAULT_EVADER} (seed 0)" in text
    assert "10 files in" in text


def test_figures_command_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], cli: None
) -> None:
    assert main(["figures", "--out", str(tmp_path), "--formats", "png,bmp"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("encircle: error: formats")
    assert main(["figures", "--out", str(tmp_path), "--evader", "nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown evader 'nope'" in err[0] and "straight" in err[0]
    assert list(tmp_path.iterdir()) == []


def test_commands_register_on_a_fresh_parser() -> None:
    parser = argparse.ArgumentParser(prog="x")
    viz_commands.register(parser.add_subparsers())
    args = parser.parse_args(["figures"])
    assert args.evader == DEFAULT_EVADER and args.formats == "png,pdf" and args.out == "figures"
    args = parser.parse_args(["animate", "ep.npz", "--fps", "5"])
    assert args.episode == "ep.npz" and args.fps == 5 and args.stride == 1 and args.out is None
    args = parser.parse_args(["reproduce"])
    assert args.out == "docs" and args.seeds == 5 and not args.quick


@pytest.mark.slow
def test_write_figures_api(data: FigureData, tmp_path: Path) -> None:
    only = FigureData(data.scenario, data.evader, data.seed, {"voronoi": data.episodes["voronoi"]})
    written = write_figures(only, tmp_path, "png", dpi=30)
    assert [p.name for p in written] == ["fig-snapshots-voronoi.png", "fig-comparison.png"]
    assert all(p.read_bytes()[:8] == PNG_SIGNATURE for p in written)
    with pytest.raises(ValidationError, match="formats"):
        write_figures(only, tmp_path, ())
    with pytest.raises(ValidationError, match="formats"):
        make_all_figures(tmp_path, formats="gif")


@pytest.mark.slow
def test_figures_are_the_same_bytes_twice(data: FigureData, tmp_path: Path) -> None:
    again = compute_figure_data(methods=("egp-tmpc", "direct-charge"))
    first = {k: data.episodes[k] for k in again.episodes}
    a = save_figure(fig_comparison(first).figure, tmp_path / "a", "png", dpi=40)[0]
    b = save_figure(fig_comparison(again.episodes).figure, tmp_path / "b", "png", dpi=40)[0]
    assert a.read_bytes() == b.read_bytes()


# -- the reproduction report -----------------------------------------------------------------


@pytest.mark.slow
def test_outcome_and_study(data: FigureData) -> None:
    study = run_study(evaders=("straight", "flee-nearest"), seeds=(0,))
    dc = study.outcome("direct-charge", "straight", 0)
    ep = data.episodes["direct-charge"]
    assert dc == Outcome.of(ep)
    assert dc.first_violation == ep.first_violation and dc.capture_step == ep.capture_step
    assert not dc.kept_until_capture and "**lost at t =" in dc.verdict()
    assert study.outcome("egp-tmpc", "straight", 0).kept_until_capture
    # the paper's claim needs both baselines to lose the encirclement
    voronoi_kept = study.outcome("voronoi", "straight", 0).encirclement_kept
    assert study.claim_holds("straight", 0) is (not voronoi_kept)
    assert clearest_failure_evader(study) == "straight"
    with pytest.raises(ValidationError, match="no game"):
        study.outcome("egp-tmpc", "zigzag", 0)
    with pytest.raises(ValidationError, match="workers"):
        run_study(evaders=("straight",), workers=0)


@pytest.mark.slow
def test_run_study_workers_give_the_same_outcomes() -> None:
    serial = run_study(methods=("direct-charge",), evaders=("random",), seeds=(0, 1))
    pooled = run_study(methods=("direct-charge",), evaders=("random",), seeds=(0, 1), workers=2)
    assert serial.outcomes == pooled.outcomes
    assert serial.outcomes[0] != serial.outcomes[1]  # the random evader depends on the seed


def test_erp_statistics_small() -> None:
    stats = erp_statistics(seed=3, draws=40)
    assert stats.draws == 40 and sorted(stats.exists) == [4, 5, 6, 7]
    assert stats.theorem1_failures == 0 and stats.misplaced == 0
    assert stats.none >= stats.not_encircled
    assert all(stats.exists[m] + stats.none <= 40 for m in stats.exists)


@pytest.mark.slow
def test_render_report_states_measured_outcomes(data: FigureData) -> None:
    study = run_study(evaders=("flee-nearest", "straight"), seeds=(0, 1))
    stats = erp_statistics(seed=1, draws=30)
    figures = {k: f"figures/{v}.png" for k, v in figure_stems(data).items()}
    text = render_report(study, data, stats, figures)
    for quote in ("We regard the distance negative once the evader escape", "Red circle"):
        assert quote in text
    for path in figures.values():
        assert f"]({path})" in text
    dc = study.outcome("direct-charge", "straight", 0)
    ours = study.outcome("egp-tmpc", "straight", 0)
    assert f"| `straight` | kept; captured at t = {ours.capture_step} |" in text
    assert f"**lost at t = {dc.first_violation}**; captured at t = {dc.capture_step}" in text
    assert f"Over {stats.draws} further draws (seed {stats.seed})" in text
    assert "## Closing note" in text
    closing = text.split("## Closing note", 1)[1]
    for method in study.methods:
        assert f"(`{method}`): " in closing
    assert "against all 2 evaders" in closing  # egp-tmpc kept against both
    # a subset of the evaders is not "every registered one"
    assert "Evaders: `flee-nearest` and `straight`, with default options" in text
    assert "every registered one" not in text


@pytest.mark.slow
def test_reproduce_command_quick(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], cli: None
) -> None:
    args = ["reproduce", "--out", str(tmp_path), "--seeds", "1", "--quick", "--erp-draws", "20"]
    assert main([*args, "--evaders", "straight,widest-gap"]) == 0
    out = capsys.readouterr().out
    report = tmp_path / "reproduction.md"
    assert f"wrote {report}" in out
    text = report.read_text(encoding="utf-8")
    for stem in STEMS:
        png = tmp_path / "figures" / f"{stem}.png"
        assert png.read_bytes()[:8] == PNG_SIGNATURE
        assert f"](figures/{stem}.png)" in text
    assert not list((tmp_path / "figures").glob("*.pdf"))
    assert "| `straight` |" in text and "| `widest-gap` |" in text
    assert "`zigzag`" not in text  # only the evaders asked for
    assert "Over 20 further draws" in text


@pytest.mark.slow
def test_render_report_is_a_function_of_the_data(data: FigureData) -> None:
    kw = {"evaders": ("straight",), "seeds": (0,)}
    stats = erp_statistics(seed=1, draws=10)
    figures = {k: f"figures/{v}.png" for k, v in figure_stems(data).items()}
    a = render_report(run_study(**kw), data, stats, figures)  # type: ignore[arg-type]
    b = render_report(run_study(**kw), compute_figure_data(), stats, figures)  # type: ignore[arg-type]
    assert a == b
