"""The viewer page in a real browser: Debian's Chromium driven by Playwright.

One browser for the whole module. Skipped, with the reason, when Playwright or the
``chromium`` executable is missing (``pip install playwright``; ``apt-get install
chromium``). What is checked: the page loads without console errors or page errors; the
slider and the step keys move every agent of every panel to the recorded positions (read
back from the SVG's attributes and compared with the episode's arrays within the page's
rounding), shorter episodes hold their last frame; layer toggles hide and show the layer
in every panel (and the tube toggles are disabled without tube data, enabled with it);
hovering a pursuer names its role; play advances the clock; the docs screenshot script
writes a PNG.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import itertools
import math
import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

import encircle
from encircle.viz.viewer import viewer_data, write_viewer

sync_api = pytest.importorskip(
    "playwright.sync_api", reason="Playwright is not installed (pip install playwright)"
)
if shutil.which("chromium") is None and shutil.which("chromium-browser") is None:
    pytest.skip(
        "no chromium executable on PATH (apt-get install chromium)", allow_module_level=True
    )

ROOT = Path(__file__).resolve().parents[2]


def load_script() -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        "make_viewer_screenshot", ROOT / "docs" / "make_viewer_screenshot.py"
    )
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


SCRIPT = load_script()


@pytest.fixture(scope="module")
def episodes() -> list[encircle.Episode]:
    return SCRIPT.side_by_side_episodes()  # egp-tmpc, voronoi, direct-charge


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with sync_api.sync_playwright() as pw:
        b = SCRIPT.launch(pw)
        try:
            yield b
        finally:
            b.close()


class Loaded:
    """One browser page, the console errors and warnings it logged, and its file."""

    def __init__(self, page: Any, errors: list[str]) -> None:
        self.page, self.errors = page, errors
        self.path: Path | None = None

    def state(self) -> dict[str, Any]:
        return self.page.evaluate("window.encircleViewer.state()")  # type: ignore[no-any-return]


def open_page(browser: Any) -> Loaded:
    page = browser.new_page(viewport={"width": 1300, "height": 900})
    page.set_default_timeout(5000)  # fail fast: everything here is local
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type in ("error", "warning") else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on(
        "request",
        lambda r: errors.append("request " + r.url) if not r.url.startswith("file:") else None,
    )
    return Loaded(page, errors)


def show(v: Loaded, path: Path) -> None:
    if v.path != path:
        v.page.goto(path.as_uri())
        assert v.page.evaluate("typeof window.encircleViewer") == "object"
        v.path = path


@pytest.fixture(scope="module")
def page(browser: Any) -> Iterator[Loaded]:
    loaded = open_page(browser)
    yield loaded
    loaded.page.close()


@pytest.fixture(scope="module")
def side_by_side(
    episodes: list[encircle.Episode], tmp_path_factory: pytest.TempPathFactory
) -> Path:
    return write_viewer(episodes, tmp_path_factory.mktemp("viewer") / "side-by-side.html")


@pytest.fixture
def viewer(page: Loaded, side_by_side: Path) -> Loaded:
    """The side-by-side viewer, freshly loaded if another test navigated away."""
    show(page, side_by_side)
    return page


def length_quantum(episodes: list[encircle.Episode]) -> float:
    return float(10.0 ** -viewer_data(episodes)["decimals"]["length"])


#: Every agent's drawn position, read from the SVG attributes (not from the state() hook).
DOM_POSITIONS = """() => Array.from(document.querySelectorAll("section.panel")).map(
  (sec) => Array.from(sec.querySelectorAll("[data-agent]")).map(
    (c) => [c.getAttribute("data-agent"), Number(c.getAttribute("cx")),
            -Number(c.getAttribute("cy"))]))"""


def assert_at_step(v: Loaded, episodes: list[encircle.Episode], k: int) -> None:
    q = length_quantum(episodes)
    tol = q / 2 * (1 + 1e-9) + 1e-9
    st = v.state()
    assert st["step"] == k
    for idx, ep in enumerate(episodes):
        f = min(k, ep.steps)  # a finished episode holds its last frame
        panel = st["panels"][idx]
        assert panel["frame"] == f
        shown = np.array(panel["pursuers"])
        assert np.all(np.abs(shown - ep.pursuers[f]) <= tol)
        assert np.all(np.abs(np.array(panel["evader"]) - ep.evader[f]) <= tol)
    # and straight from the SVG
    for ep, agents in zip(episodes, v.page.evaluate(DOM_POSITIONS), strict=True):
        f = min(k, ep.steps)
        n = ep.pursuers.shape[1]
        assert [a[0] for a in agents] == [f"p{i}" for i in range(n)] + ["e"]
        drawn = np.array([a[1:] for a in agents])
        truth = np.vstack([ep.pursuers[f], ep.evader[f][None]])
        assert np.all(np.abs(drawn - truth) <= tol)


def test_page_loads_without_errors(viewer: Loaded, episodes: list[encircle.Episode]) -> None:
    st = viewer.state()
    assert viewer.errors == []
    assert st["maxStep"] == max(ep.steps for ep in episodes)
    assert len(st["panels"]) == 3
    assert viewer.page.locator("section.panel").count() == 3
    assert_at_step(viewer, episodes, 0)


def test_slider_moves_agents_to_recorded_positions(
    viewer: Loaded, episodes: list[encircle.Episode]
) -> None:
    slider = viewer.page.locator("#step")
    shortest = min(ep.steps for ep in episodes)
    for k in (1, 37, shortest + 25, max(ep.steps for ep in episodes)):
        slider.fill(str(k))
        assert_at_step(viewer, episodes, k)
    held = viewer.page.locator('section[data-episode="0"] .status').text_content()
    assert held is not None and f"game over at step {episodes[0].steps}" in held
    assert viewer.errors == []


@pytest.mark.slow
def test_step_keys(viewer: Loaded, episodes: list[encircle.Episode]) -> None:
    page = viewer.page
    page.locator("#step").fill("20")
    page.locator("#step").focus()
    page.keyboard.press("ArrowRight")
    assert_at_step(viewer, episodes, 21)
    page.keyboard.press("Shift+ArrowLeft")
    assert_at_step(viewer, episodes, 11)
    page.keyboard.press("End")
    assert viewer.state()["step"] == max(ep.steps for ep in episodes)
    page.keyboard.press("Home")
    assert_at_step(viewer, episodes, 0)
    page.locator("#next").click()
    assert_at_step(viewer, episodes, 1)


LABELS = {
    "trails": "trails",
    "hull": "pursuers' hull",
    "capture": "capture circle",
    "arrows": "move arrows",
}


def layer_visible(page: Any, layer: str) -> list[bool]:
    groups = page.locator(f'g[data-layer="{layer}"]')
    return [groups.nth(i).is_visible() for i in range(groups.count())]


def test_toggles_hide_and_show_layers(viewer: Loaded, episodes: list[encircle.Episode]) -> None:
    page = viewer.page
    page.locator("#step").fill("30")
    for layer in ("trails", "hull", "capture", "arrows"):
        assert layer_visible(page, layer) == [True] * 3
        page.get_by_label(LABELS[layer], exact=True).uncheck()  # found by its label
        assert layer_visible(page, layer) == [False] * 3
        assert not any(p["visible"][layer] for p in viewer.state()["panels"])
        page.get_by_label(LABELS[layer], exact=True).check()
        assert layer_visible(page, layer) == [True] * 3
    # sectors and guardians exist only in the egp-tmpc panel
    assert layer_visible(page, "sectors") == [True, False, False]
    page.locator("#layer-sectors").uncheck()
    assert layer_visible(page, "sectors") == [False, False, False]
    page.locator("#layer-sectors").check()
    # egp-tmpc records its tightened sectors (the toggle works); no episode records its
    # nominal plans, so that toggle is disabled
    assert not page.locator("#layer-tube-sector").is_disabled()
    page.locator("#layer-tube-sector").check()
    assert layer_visible(page, "tube-sector") == [True, False, False]
    page.locator("#layer-tube-sector").uncheck()
    assert layer_visible(page, "tube-sector") == [False, False, False]
    assert page.locator("#layer-tube-plan").is_disabled()
    assert viewer.state()["layers"]["tube-plan"] == {"on": False, "disabled": True}
    assert viewer.errors == []


def test_hover_names_the_role(viewer: Loaded, episodes: list[encircle.Episode]) -> None:
    page = viewer.page
    page.locator("#step").fill("10")
    info = episodes[0].info
    guardian, sector = info["egp"]["pursuers"][2], 2
    chaser = info["chasers"][0]
    page.locator(f'section[data-episode="0"] [data-agent="p{guardian}"]').hover()
    tip = page.locator("#tooltip")
    assert tip.is_visible()
    text = tip.text_content() or ""
    assert f"pursuer {guardian}: guardian of sector {sector}" in text
    u = episodes[0].pursuer_inputs[10, guardian]
    d = viewer_data(episodes)["decimals"]["input"]
    assert f"input ({u[0]:.{d}f}, {u[1]:.{d}f})" in text
    assert "tube status not recorded" in text
    page.locator(f'section[data-episode="0"] [data-agent="p{chaser}"]').hover()
    assert f"pursuer {chaser}: chaser" in (tip.text_content() or "")
    page.locator('section[data-episode="1"] [data-agent="p0"]').hover()
    assert "voronoi: no roles" in (tip.text_content() or "")
    page.mouse.move(1, 1)
    assert tip.is_hidden()


def test_play_advances_and_pause_stops(viewer: Loaded) -> None:
    page = viewer.page
    page.locator("#step").fill("0")
    page.locator("#speed").select_option("50")
    page.locator("#play").click()
    # polled from Python: the page's policy forbids the eval behind wait_for_function
    deadline = time.monotonic() + 3.0
    while viewer.state()["step"] < 3 and time.monotonic() < deadline:
        page.wait_for_timeout(20)
    page.locator("#play").click()
    st = viewer.state()
    assert not st["playing"] and st["step"] >= 3
    page.wait_for_timeout(120)
    assert viewer.state()["step"] == st["step"]


def test_tube_layers_appear_with_tube_data(
    page: Loaded, episodes: list[encircle.Episode], tmp_path: Path
) -> None:
    ep = episodes[0]
    egp = ep.info["egp"]
    phi = egp["start"] + np.concatenate([[0.0], np.cumsum(egp["widths"])])
    hp = [
        {"A": [[math.sin(a), -math.cos(a)], [-math.sin(b), math.cos(b)]], "b": [-1.0, -1.0]}
        for a, b in itertools.pairwise(phi)
    ]
    M, T = len(hp), ep.steps
    rel = ep.pursuers[:, egp["pursuers"], :] - ep.evader[:, None, :]
    nominal = np.stack([rel[t : t + 1].repeat(3, axis=0).transpose(1, 0, 2) for t in range(T)])
    info = dict(ep.info)
    info["tube"] = {"halfplanes": hp, "nominal": nominal.tolist(), "status": [["qp"] * M] * T}
    path = write_viewer([dataclasses.replace(ep, info=info), episodes[1]], tmp_path / "t.html")
    show(page, path)
    p = page.page
    for layer in ("tube-sector", "tube-plan"):
        assert p.locator(f"#layer-{layer}").is_enabled()
        assert page.state()["layers"][layer] == {"on": True, "disabled": False}
    assert p.locator('g[data-layer="tube-sector"] polygon').count() == M
    p.locator("#step").fill("5")
    assert p.locator('g[data-layer="tube-plan"] polyline').count() == M
    assert layer_visible(p, "tube-plan")[0]
    p.locator("#layer-tube-sector").uncheck()
    assert layer_visible(p, "tube-sector") == [False, False]
    g = egp["pursuers"][0]
    p.locator(f'section[data-episode="0"] [data-agent="p{g}"]').hover()
    assert "tube: qp" in (p.locator("#tooltip").text_content() or "")
    assert page.errors == []


def test_panels_side_by_side_and_stacked_on_a_phone(viewer: Loaded) -> None:
    page = viewer.page

    def boxes() -> list[dict[str, float]]:
        found = [page.locator(f'section[data-episode="{i}"]').bounding_box() for i in range(3)]
        assert all(b is not None for b in found)
        return [b for b in found if b is not None]

    wide = boxes()
    assert len({round(b["y"]) for b in wide}) == 1  # one row
    page.set_viewport_size({"width": 390, "height": 800})
    try:
        narrow = boxes()
        assert len({round(b["x"]) for b in narrow}) == 1  # one column
        assert all(b["x"] >= 0 and b["x"] + b["width"] <= 390 for b in narrow)
        width = page.evaluate("document.documentElement.scrollWidth")
        assert width <= 390  # no sideways scrolling
    finally:
        page.set_viewport_size({"width": 1300, "height": 900})
    assert viewer.errors == []


def test_screenshot_script_writes_png(page: Loaded, side_by_side: Path, tmp_path: Path) -> None:
    page.path = None  # the script navigates the page itself
    out = SCRIPT.screenshot(page.page, side_by_side, tmp_path / "shot.png", step=12)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width = int.from_bytes(data[16:20], "big")
    assert width == 1300 and len(data) > 20_000
    assert page.state()["step"] == 12
    assert page.errors == []


def test_zero_step_episode_loads(page: Loaded, tmp_path: Path) -> None:
    # captured at t = 0 (no inputs at all) next to a one-step game of the same start
    sc = encircle.Scenario.paper().with_(
        pursuers=[[3.0, 0.0], [0.0, 3.0], [-3.0, 0.0], [0.0, -3.0]]
    )
    eps = [
        encircle.simulate(sc, "egp-tmpc", "widest-gap", seed=0),
        encircle.simulate(
            sc.with_(capture_radius=0.5), "direct-charge", "straight", seed=0, max_steps=1
        ),
    ]
    assert [ep.steps for ep in eps] == [0, 1]
    path = write_viewer(eps, tmp_path / "tiny.html")
    show(page, path)
    assert page.state()["maxStep"] == 1
    page.page.keyboard.press("End")
    assert_at_step(page, eps, 1)
    radii = page.page.evaluate(
        "Array.from(document.querySelectorAll('g[data-layer=\"capture\"] circle'))"
        ".map((c) => Number(c.getAttribute('r')))"
    )
    assert radii == [ep.scenario.capture_radius for ep in eps]  # each its own r_c
    assert page.errors == []


#: The first ray's angle of the sector set each panel shows (read from the SVG).
SHOWN_RAYS = """() => Array.from(document.querySelectorAll("section.panel")).map((sec) => {
  const sets = Array.from(sec.querySelectorAll("g.sector-set"))
    .filter((g) => g.getAttribute("visibility") === "visible");
  return sets.map((g) => {
    const l = g.querySelector("line.sector-ray");
    return [Number(g.getAttribute("data-from")),
            Math.atan2(-Number(l.getAttribute("y2")), Number(l.getAttribute("x2")))];
  });
})"""


def test_sectors_follow_the_partitions_in_force(page: Loaded, tmp_path: Path) -> None:
    # a disk-norm start where egp-tmpc re-partitions (guidance): the page shows, at each
    # step, the last partition adopted at or before it
    from encircle.experiments.families import FAMILIES, sample_scenario

    rng = np.random.default_rng(2021)
    starts = [sample_scenario(FAMILIES[k % len(FAMILIES)], rng, n_pursuers=5) for k in range(2)]
    ep = encircle.simulate(starts[1].with_(norm="2"), "egp-tmpc", "widest-gap", seed=1)
    log = ep.info["partitions"]
    assert len(log) >= 3
    path = write_viewer([ep], tmp_path / "repartition.html")
    show(page, path)
    slider = page.page.locator("#step")
    for k in (0, int(log[1]["t"]), int(log[-1]["t"]), ep.steps):
        slider.fill(str(k))
        shown = page.page.evaluate(SHOWN_RAYS)[0]
        assert len(shown) == 1  # one set at a time
        want = [p for p in log if int(p["t"]) <= k][-1]
        assert shown[0][0] == int(want["t"])
        assert abs(math.remainder(shown[0][1] - want["start"], 2 * math.pi)) < 1e-5
    assert page.errors == []


def test_a_63_bit_seed_is_shown_exactly(page: Loaded, tmp_path: Path) -> None:
    """A sweep's seeds exceed 2**53, where a JavaScript number would round them."""
    seed = 6376686342124826943
    sc = encircle.Scenario.paper().with_(max_steps=3)
    ep = encircle.simulate(sc, "direct-charge", "random", seed=seed)
    show(page, write_viewer([ep], tmp_path / "seed.html"))
    title = page.page.evaluate("document.querySelector('section.panel h2').textContent")
    assert title == f"direct-charge vs random (seed {seed})"
    assert page.errors == []


#: The guardians' polygon of the first panel, as the points its SVG element holds.
GUARD_POINTS = """() => document.querySelector('section.panel polygon[stroke="#2b6e2b"]')
  .getAttribute("points").trim().split(/\\s+/).map((s) => s.split(",").map(Number))"""


def test_polygon_and_roles_follow_the_handovers(page: Loaded, tmp_path: Path) -> None:
    # guardian_rule="farthest" hands a sector over during the game: the guardians' polygon
    # and the pursuers' roles of each frame are those in force there
    from encircle.experiments.families import FAMILIES, sample_scenario
    from encircle.strategies import make_strategy

    rng = np.random.default_rng(11)
    ep = None
    for k in range(40):
        sc = sample_scenario(FAMILIES[k % len(FAMILIES)], rng, n_pursuers=8)
        run = encircle.simulate(
            sc, make_strategy("egp-tmpc", sc, guardian_rule="farthest"), "dominance", seed=k
        )
        if run.info["handovers"] and run.info["handovers"][0]["t"] > 0:
            ep = run
            break
    assert ep is not None
    h = ep.info["handovers"][0]
    path = write_viewer([ep], tmp_path / "handovers.html")
    show(page, path)
    slider = page.page.locator("#step")
    q = length_quantum([ep])
    for k, holder in ((h["t"] - 1, h["from"]), (h["t"], h["to"])):
        slider.fill(str(k))
        pts = page.page.evaluate(GUARD_POINTS)
        # the sector's vertex of the polygon is its guardian at that frame (y drawn negated)
        got = pts[h["sector"]]
        want = ep.pursuers[k, holder]
        assert abs(got[0] - want[0]) <= q and abs(-got[1] - want[1]) <= q
        page.page.locator(f'section[data-episode="0"] [data-agent="p{holder}"]').hover()
        text = page.page.locator("#tooltip").text_content() or ""
        assert f"pursuer {holder}: guardian of sector {h['sector']}" in text
    page.page.mouse.move(1, 1)
    assert page.errors == []
