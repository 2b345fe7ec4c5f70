"""The paper figures name every mark they draw, coinciding curves stay visible, and the
snapshot panels are labelled without overlaps."""

from __future__ import annotations

import itertools

import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

import encircle
from encircle.scenarios import paper
from encircle.viz.figures import fig_comparison, fig_snapshots


@pytest.fixture(scope="module")
def episodes() -> dict[str, encircle.Episode]:
    # the figures' game: the paper scenario against the straight runner, seed 0; egp-tmpc and
    # Voronoi both capture at step 78, Direct Charge lets the evader out at step 38
    return {
        s: encircle.simulate(paper(), s, "straight", seed=0)
        for s in ("egp-tmpc", "voronoi", "direct-charge")
    }


def texts(legend: object) -> list[str]:
    assert legend is not None
    return [t.get_text() for t in legend.get_texts()]  # type: ignore[attr-defined]


def test_comparison_legends_name_the_event_markers(episodes: dict[str, encircle.Episode]) -> None:
    assert episodes["direct-charge"].first_violation is not None
    drawn = fig_comparison(episodes)
    ax_a, ax_b = drawn.axes
    assert "first below zero (escape)" in texts(ax_a.get_legend())
    assert "capture" in texts(ax_b.get_legend())
    # the legend's escape marker looks like the one drawn: a hollow circle
    legend = ax_a.get_legend()
    assert legend is not None
    (handle,) = [
        h
        for h, t in zip(legend.legend_handles, texts(legend), strict=True)
        if t == "first below zero (escape)"
    ]
    assert isinstance(handle, Line2D)
    assert handle.get_marker() == "o" and handle.get_markerfacecolor() == "white"


def test_comparison_without_events_adds_no_event_entries(
    episodes: dict[str, encircle.Episode],
) -> None:
    drawn = fig_comparison({"egp-tmpc": episodes["egp-tmpc"]})
    ax_a, ax_b = drawn.axes
    assert "first below zero (escape)" not in texts(ax_a.get_legend())
    assert "capture" in texts(ax_b.get_legend())  # egp-tmpc captures


def test_coinciding_curves_are_told_apart(episodes: dict[str, encircle.Episode]) -> None:
    egp, vor = episodes["egp-tmpc"], episodes["voronoi"]
    assert egp.capture_step == vor.capture_step  # the case reviewers saw hidden
    drawn = fig_comparison(episodes)
    for role in ("bottom_distance", "nearest_distance"):
        a, b, c = (x for x in drawn.artists[role] if isinstance(x, Line2D))
        styles = {(x.get_linestyle(), x.get_linewidth()) for x in (a, b, c)}
        assert len(styles) == 3  # no two methods share style and width
        # each later curve is thinner and drawn on top of the one before
        assert a.get_linewidth() > b.get_linewidth() > c.get_linewidth()
        assert a.get_zorder() < b.get_zorder() < c.get_zorder()
        assert b.get_linestyle() != "-"


@pytest.mark.parametrize("strategy", ["egp-tmpc", "direct-charge"])
def test_snapshots_have_trail_entries_and_axis_labels(
    episodes: dict[str, encircle.Episode], strategy: str
) -> None:
    drawn = fig_snapshots(episodes[strategy])
    labels = texts(drawn.legend)
    assert "pursuer trail" in labels and "evader trail" in labels
    for ax in drawn.axes:
        assert ax.get_xlabel() == "x"
        assert ax.get_ylabel() == "y"


def test_snapshots_without_trails_have_no_trail_entries(
    episodes: dict[str, encircle.Episode],
) -> None:
    drawn = fig_snapshots(episodes["voronoi"], trails=False)
    assert "pursuer trail" not in texts(drawn.legend)


@pytest.mark.parametrize("strategy", ["egp-tmpc", "direct-charge"])
def test_snapshot_legend_overlaps_no_panel_and_fits(
    episodes: dict[str, encircle.Episode], strategy: str
) -> None:
    drawn = fig_snapshots(episodes[strategy])
    fig: Figure = drawn.figure
    canvas = FigureCanvasAgg(fig)
    canvas.draw()  # type: ignore[no-untyped-call]
    renderer = canvas.get_renderer()  # type: ignore[no-untyped-call]
    assert drawn.legend is not None
    box = drawn.legend.get_window_extent(renderer)
    whole = fig.bbox
    assert whole.x0 - 1 <= box.x0 and box.x1 <= whole.x1 + 1 and whole.y0 - 1 <= box.y0
    for ax in drawn.axes:
        panel = ax.get_tightbbox(renderer)  # axes with tick labels, x/y labels and title
        assert panel is not None
        assert not box.overlaps(panel), (box, panel)
        assert whole.x0 - 1 <= panel.x0 and panel.x1 <= whole.x1 + 1
    # neighbouring panels (with their y labels) do not overlap each other
    boxes = [ax.get_tightbbox(renderer) for ax in drawn.axes]
    for left, right in itertools.pairwise(boxes):
        assert left is not None and right is not None
        assert left.x1 <= right.x0 + 1
