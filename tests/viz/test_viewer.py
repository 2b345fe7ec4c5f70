"""The HTML viewer page: embedded data decodes back to the episodes, the page is small and
self-contained, and bad input is rejected (no browser needed here)."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.path import Path as MplPath

import encircle
from encircle.errors import EncircleError, ValidationError
from encircle.viz.viewer import episode_html, viewer_data, write_viewer

DATA_RE = re.compile(
    r'<script type="application/json" id="encircle-data">(.*?)</script>', re.DOTALL
)


@pytest.fixture(scope="module")
def paper() -> encircle.Scenario:
    return encircle.Scenario.paper()


@pytest.fixture(scope="module")
def egp_ep(paper: encircle.Scenario) -> encircle.Episode:
    return encircle.simulate(paper, "egp-tmpc", "widest-gap", seed=0)


@pytest.fixture(scope="module")
def vor_ep(paper: encircle.Scenario) -> encircle.Episode:
    return encircle.simulate(paper, "voronoi", "widest-gap", seed=0)


@pytest.fixture(scope="module")
def dc_ep(paper: encircle.Scenario) -> encircle.Episode:
    return encircle.simulate(paper, "direct-charge", "widest-gap", seed=0, max_steps=120)


def decode(page: str) -> dict[str, Any]:
    found = DATA_RE.findall(page)
    assert len(found) == 1
    return json.loads(found[0])


def quanta(data: dict[str, Any]) -> tuple[float, float]:
    return 10.0 ** -data["decimals"]["length"], 10.0 ** -data["decimals"]["input"]


def arr(values: list[Any], shape: tuple[int, ...]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float).reshape(shape)


def within(decoded: np.ndarray, truth: np.ndarray, quantum: float) -> bool:
    # rounding to a quantum moves a value by at most half of it (plus float noise)
    return bool(np.all(np.abs(decoded - truth) <= quantum / 2 * (1 + 1e-9) + 1e-12))


# -- the embedded data is the episode ----------------------------------------------------
def test_embedded_data_decodes_back_to_each_episode(
    egp_ep: encircle.Episode, vor_ep: encircle.Episode, dc_ep: encircle.Episode
) -> None:
    eps = [egp_ep, vor_ep, dc_ep]
    data = decode(episode_html(eps))
    assert data["schema"] == "encircle.viewer/1"
    ql, qi = quanta(data)
    assert data["scenario"]["capture_radius"] == egp_ep.scenario.capture_radius
    assert data["scenario"]["n_pursuers"] == 5
    assert [e["strategy"] for e in data["episodes"]] == ["egp-tmpc", "voronoi", "direct-charge"]
    for ep, e in zip(eps, data["episodes"], strict=True):
        T, N = ep.steps, ep.pursuers.shape[1]
        assert e["steps"] == T and e["capture_radius"] == ep.scenario.capture_radius
        assert e["captured"] == ep.captured and e["capture_step"] == ep.capture_step
        assert within(arr(e["pursuers"], (T + 1, N, 2)), ep.pursuers, ql)
        assert within(arr(e["evader"], (T + 1, 2)), ep.evader, ql)
        assert within(arr(e["pursuer_inputs"], (T, N, 2)), ep.pursuer_inputs, qi)
        assert within(arr(e["evader_inputs"], (T, 2)), ep.evader_inputs, qi)
        assert within(arr(e["hull_margin"], (T + 1,)), ep.hull_margin, ql)
        r_c = ep.scenario.capture_radius
        assert within(arr(e["distance_to_capture"], (T + 1,)), ep.nearest_distance - r_c, ql)
        assert e["encircled"] == [int(v) for v in ep.encircled]
    egp = data["episodes"][0]["egp"]
    # the sectors the guardians hold: egp-tmpc's centred partition (info["partition"])
    held = egp_ep.info["partition"]
    assert egp["pursuers"] == egp_ep.info["guardians"]
    assert abs(egp["start"] - held["start"]) <= 5e-7
    assert np.allclose(egp["widths"], held["widths"], rtol=0, atol=5e-7)
    assert data["episodes"][0]["guardians"] == egp_ep.info["guardians"]
    assert data["episodes"][0]["chasers"] == egp_ep.info["chasers"]
    assert data["episodes"][1]["egp"] is None and data["episodes"][1]["guardians"] is None
    # egp-tmpc records its guardians' tightened sectors; the baselines have no tube
    assert len(data["episodes"][0]["tube"]["sectors"]) == len(egp_ep.info["guardians"])
    assert all(e["tube"] is None for e in data["episodes"][1:])


def test_rounding_is_a_decimal_quantum_below_a_thousandth_of_the_arena(
    egp_ep: encircle.Episode,
) -> None:
    data = viewer_data(egp_ep)
    xmin, ymin, xmax, ymax = data["bounds"]
    side = xmax - xmin
    assert math.isclose(ymax - ymin, side, rel_tol=1e-6)  # square arena
    ql, qi = quanta(data)
    assert side / 10_000 < ql <= side / 1000
    vmax = max(egp_ep.scenario.pursuer_speed, egp_ep.scenario.evader_speed)
    assert vmax / 10_000 < qi <= vmax / 1000
    # every recorded position lies inside the arena box
    pts = np.vstack([egp_ep.pursuers.reshape(-1, 2), egp_ep.evader])
    assert np.all(pts >= [xmin, ymin]) and np.all(pts <= [xmax, ymax])


def test_non_finite_values_become_null(egp_ep: encircle.Episode) -> None:
    margin = egp_ep.hull_margin.copy()
    margin[3] = np.nan
    margin[4] = -np.inf
    ep = dataclasses.replace(egp_ep, hull_margin=margin)
    e = decode(episode_html(ep))["episodes"][0]
    assert e["hull_margin"][3] is None and e["hull_margin"][4] is None
    assert e["hull_margin"][5] is not None


# -- the page ----------------------------------------------------------------------------
def test_paper_episode_page_is_small_and_deterministic(
    egp_ep: encircle.Episode, tmp_path: Path
) -> None:
    out = write_viewer([egp_ep], tmp_path / "sub" / "game.html")
    size = out.stat().st_size
    print(f"viewer page of a paper-length episode ({egp_ep.steps} steps): {size} bytes")
    assert 10_000 < size < 100_000
    again = write_viewer(egp_ep, tmp_path / "again.html")
    assert out.read_bytes() == again.read_bytes()


def test_page_is_self_contained(
    egp_ep: encircle.Episode, vor_ep: encircle.Episode, dc_ep: encircle.Episode
) -> None:
    page = episode_html([egp_ep, vor_ep, dc_ep])
    low = page.lower()
    # no URL with a scheme or a network path; the only "http" is the CSP's http-equiv
    assert re.search(r"https?:", low) is None
    assert re.search(r"(src|href)\s*=\s*[\"']?//", low) is None
    assert low.count("http") == low.count('http-equiv="content-security-policy"') == 1
    assert re.search(r"<script[^>]*\ssrc=", low) is None
    assert re.findall(r"<link[^>]*>", low) == ['<link rel="icon" href="data:,">']
    assert "@import" not in low and "url(" not in low
    # the policy forbids every fetch
    assert "default-src &#x27;none&#x27;" in page
    # script and style are embedded
    assert "window.encircleViewer" in page and "grid-template-columns" in page


def test_names_and_title_are_escaped(egp_ep: encircle.Episode) -> None:
    evil = "</script><script>alert(1)</script>"
    ep = dataclasses.replace(egp_ep, strategy=evil)
    page = episode_html(ep, title="a <b>bold</b> & %DATA% title")
    assert "alert(1)</script>" not in page
    assert page.count("</script>") == 2  # the data block and the script
    assert decode(page)["episodes"][0]["strategy"] == evil
    assert "<title>a &lt;b&gt;bold&lt;/b&gt; &amp; %DATA% title</title>" in page


def test_default_title_names_scenario_and_runs(
    egp_ep: encircle.Episode, vor_ep: encircle.Episode
) -> None:
    page = episode_html([egp_ep, vor_ep])
    assert "<title>paper: egp-tmpc vs widest-gap, voronoi vs widest-gap</title>" in page


# -- errors ------------------------------------------------------------------------------
def test_empty_and_wrong_types_are_rejected(egp_ep: encircle.Episode) -> None:
    with pytest.raises(ValidationError, match="empty"):
        episode_html([])
    with pytest.raises(ValidationError, match=r"episodes\[1\] must be an Episode, got dict"):
        episode_html([egp_ep, {}])  # type: ignore[list-item]
    with pytest.raises(ValidationError, match="got str"):
        episode_html("episode.npz")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="title must be a string"):
        episode_html(egp_ep, title=3)  # type: ignore[arg-type]
    with pytest.raises(ValueError):  # the matching built-in
        viewer_data([])
    with pytest.raises(EncircleError):
        viewer_data([])


def test_episodes_of_different_scenarios_are_rejected(
    paper: encircle.Scenario, egp_ep: encircle.Episode
) -> None:
    moved = paper.pursuers.copy()
    moved[2] += [1.0, 0.0]
    other = encircle.simulate(
        paper.with_(pursuers=moved), "direct-charge", "straight", seed=0, max_steps=5
    )
    with pytest.raises(ValidationError, match=r"episodes\[1\] starts at pursuers="):
        episode_html([egp_ep, other])
    fewer = encircle.simulate(
        paper.with_(pursuers=paper.pursuers[:4]),
        "direct-charge",
        "straight",
        seed=0,
        max_steps=5,
    )
    with pytest.raises(ValidationError, match=r"episodes\[1\] has 4 pursuers"):
        episode_html([egp_ep, fewer])


def test_episodes_of_different_lengths_share_one_clock(
    egp_ep: encircle.Episode, dc_ep: encircle.Episode
) -> None:
    data = viewer_data([egp_ep, dc_ep])
    assert [e["steps"] for e in data["episodes"]] == [egp_ep.steps, dc_ep.steps]
    assert egp_ep.steps != dc_ep.steps


# -- the tube layers' data contract ------------------------------------------------------
def sector_halfplanes(ep: encircle.Episode, shrink: float) -> list[dict[str, Any]]:
    """Closed sectors of the EGP, tightened by ``shrink`` along each boundary normal."""
    egp = ep.info["egp"]
    phi = egp["start"] + np.concatenate([[0.0], np.cumsum(egp["widths"])])
    out = []
    for m in range(len(egp["widths"])):
        a, b = phi[m], phi[m + 1]
        A = np.array([[math.sin(a), -math.cos(a)], [-math.sin(b), math.cos(b)]])
        out.append({"A": A.tolist(), "b": [-shrink, -shrink]})
    return out


def with_tube(ep: encircle.Episode, **tube: Any) -> encircle.Episode:
    info = dict(ep.info)
    info["tube"] = tube
    return dataclasses.replace(ep, info=info)


def test_tightened_sectors_are_the_halfplane_sets_clipped(egp_ep: encircle.Episode) -> None:
    shrink = 2.5
    hp = sector_halfplanes(egp_ep, shrink)
    data = viewer_data(with_tube(egp_ep, halfplanes=hp))
    tube = data["episodes"][0]["tube"]
    assert tube["nominal"] is None and tube["status"] is None
    polys = [np.array(p, dtype=float).reshape(-1, 2) for p in tube["sectors"]]
    assert len(polys) == len(hp)
    ql, _ = quanta(data)
    side = data["bounds"][2] - data["bounds"][0]
    half = 1.5 * side
    # independent check: a grid of points, classified by matplotlib's point-in-polygon
    # test against the inequalities themselves (points near a boundary are skipped)
    g = np.linspace(-half * 0.99, half * 0.99, 61)
    pts = np.array([(x, y) for x in g for y in g])
    for poly, entry in zip(polys, hp, strict=True):
        A, b = np.array(entry["A"]), np.array(entry["b"])
        slack = pts @ A.T - b
        inside = np.all(slack < -2 * ql, axis=1)
        outside = np.any(slack > 2 * ql, axis=1)
        contains = MplPath(poly).contains_points(pts)
        assert np.all(contains[inside]) and not np.any(contains[outside])
        assert inside.sum() > 100  # the test means something


def test_nominal_plans_and_status_follow_the_contract(egp_ep: encircle.Episode) -> None:
    T, M, K1 = egp_ep.steps, len(egp_ep.info["guardians"]), 4
    rng = np.random.default_rng(7)
    nominal = rng.uniform(-50, 50, size=(T, M, K1, 2))
    status = [["qp" if (t + m) % 2 else "shifted" for m in range(M)] for t in range(T)]
    data = viewer_data(with_tube(egp_ep, nominal=nominal.tolist(), status=status))
    tube = data["episodes"][0]["tube"]
    ql, _ = quanta(data)
    assert tube["sectors"] is None and tube["plan_points"] == K1
    assert within(arr(tube["nominal"], (T, M, K1, 2)), nominal, ql)
    assert tube["status"] == [s for row in status for s in row]


def test_tube_attributes_take_precedence_over_info(egp_ep: encircle.Episode) -> None:
    T, M = egp_ep.steps, len(egp_ep.info["guardians"])

    @dataclasses.dataclass(frozen=True, eq=False)
    class WithTube(encircle.Episode):
        tube_status: Any = None

    ep = WithTube(
        **{f.name: getattr(egp_ep, f.name) for f in dataclasses.fields(egp_ep)},
        tube_status=[["held"] * M] * T,
    )
    ep = with_tube(ep, status=[["qp"] * M] * T)
    tube = viewer_data(ep)["episodes"][0]["tube"]
    assert set(tube["status"]) == {"held"}


@pytest.mark.parametrize(
    ("tube", "match"),
    [
        ({"halfplanes": [{"A": [[1, 0]], "b": [0]}]}, "one entry per sector"),
        ({"halfplanes": [{"A": [[1, 0, 0]], "b": [0]}] * 4}, r"halfplanes\"\]\[0\]: A must"),
        ({"halfplanes": [{"A": [[1, 0]], "b": [math.nan]}] * 4}, "must be finite"),
        ({"halfplanes": [7] * 4}, r"must be \{'A'"),
        (
            {"nominal": np.zeros((3, 4, 2, 2)).tolist()},
            r"nominal\"\] must have shape \(T, M, K\+1, 2\) = \(\d+, 4, \*, 2\)",
        ),
        ({"status": [["qp"] * 3] * 5}, r"status\"\] must have shape \(T, M\) = \(\d+, 4\)"),
    ],
)
def test_malformed_tube_data_is_rejected(
    egp_ep: encircle.Episode, tube: dict[str, Any], match: str
) -> None:
    with pytest.raises(ValidationError, match=match):
        viewer_data(with_tube(egp_ep, **tube))


def test_loaded_episode_gives_the_same_page(egp_ep: encircle.Episode, tmp_path: Path) -> None:
    path = egp_ep.save(tmp_path / "ep.npz")
    assert episode_html(encircle.load_episode(path)) == episode_html(egp_ep)


def test_partitions_payload_keeps_the_usable_entries_in_order() -> None:
    from encircle.viz.viewer import _ANGLE_DECIMALS, _partitions_payload

    w = [math.pi / 2] * 4
    log = [
        {"t": 7, "start": 0.5, "widths": w},
        {"t": -1, "start": 0.25, "widths": w},
        {"t": 3, "start": float("nan"), "widths": w},  # not finite: skipped
        {"t": 5, "start": 0.1, "widths": [math.pi] * 2},  # another M: skipped
        {"start": 0.1, "widths": w},  # no step: skipped
        "junk",
    ]
    got = _partitions_payload({"partitions": log}, 4)
    assert got is not None
    assert [p["t"] for p in got] == [-1, 7]
    assert got[1]["start"] == 0.5
    assert got[1]["widths"] == [round(x, _ANGLE_DECIMALS) for x in w]
    assert _partitions_payload({"partitions": log[:1]}, 4) is None  # one partition: none
    assert _partitions_payload({}, 4) is None


def test_held_partitions_falls_back_to_the_partition_and_compares_modulo_a_turn() -> None:
    from encircle.viz.partitions import held_partitions, same_partition

    w = [math.pi / 2] * 4
    only = held_partitions({"partition": {"start": 0.3, "widths": w}}, 4)
    assert [(t, s) for t, s, _ in only] == [(-1, 0.3)]
    assert held_partitions({"partition": {"start": 0.3, "widths": w}}, 5) == []
    assert held_partitions({}, 4) == []
    assert same_partition({"start": 0.1, "widths": w}, {"start": 0.1 + 2 * math.pi, "widths": w})
    assert not same_partition({"start": 0.1, "widths": w}, {"start": 0.1 + 1e-6, "widths": w})
    assert not same_partition({"start": 0.1, "widths": w}, {"start": 0.1, "widths": w[:3]})
