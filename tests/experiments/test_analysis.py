"""Wilson and Newcombe intervals (published values), tables and the report from a store."""

from __future__ import annotations

import base64
import math
from collections.abc import Callable
from dataclasses import replace
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from encircle.errors import ValidationError
from encircle.experiments import Axes, EpisodeResult, Plan, ResultStore, StoreError
from encircle.experiments.analysis import (
    headline,
    newcombe_interval,
    summarize,
    wilson_interval,
    write_report,
)
from encircle.experiments.store import load_results

PNG = b"\x89PNG\r\n\x1a\n"


# Newcombe (1998), "Two-sided confidence intervals for the single proportion: comparison of
# seven methods", Statistics in Medicine 17, Table I, method 3 (Wilson score, no continuity
# correction), to 4 decimals.
@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    [
        (81, 263, 0.2553, 0.3662),
        (15, 148, 0.0624, 0.1605),
        (0, 20, 0.0, 0.1611),
        (1, 29, 0.0061, 0.1718),
    ],
)
def test_wilson_published_values(k: int, n: int, lo: float, hi: float) -> None:
    got = wilson_interval(k, n)
    assert got == pytest.approx((lo, hi), abs=5e-5)


def test_wilson_by_hand() -> None:
    # 0 of 10: centre = (z^2/20) / (1 + z^2/10), half the same, so the upper bound is
    # (z^2/10) / (1 + z^2/10) with z = 1.959964 -> 3.841459/13.841459 = 0.277533
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.277533), abs=1e-6)
    # symmetric: k of n and n-k of n mirror each other
    lo, hi = wilson_interval(3, 10)
    assert wilson_interval(7, 10) == pytest.approx((1 - hi, 1 - lo), abs=1e-15)
    assert wilson_interval(10, 10)[1] == 1.0
    lo, hi = wilson_interval(200, 400)
    assert hi - 0.5 == pytest.approx(0.5 - lo) and hi - 0.5 < 0.05  # +-4.9 points at n=400
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    # 99% is wider than 95%
    assert wilson_interval(5, 10, 0.99)[0] < wilson_interval(5, 10)[0]


def _score_test_bounds(k: int, n: int, confidence: float) -> tuple[float, float]:
    """The Wilson interval by its definition: the p the score test does not reject,
    ``(k/n - p)^2 <= z^2 p (1 - p) / n``, found by bisection on each side of k/n."""
    from statistics import NormalDist

    z = NormalDist().inv_cdf(0.5 + confidence / 2)
    phat = k / n

    def inside(p: float) -> bool:
        return (phat - p) ** 2 <= z * z * p * (1 - p) / n

    def edge(outer: float) -> float:
        lo, hi = (outer, phat) if outer < phat else (phat, outer)
        if inside(outer):
            return outer
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if inside(mid) == (outer < phat):
                hi = mid
            else:
                lo = mid
        return 0.5 * (lo + hi)

    return edge(0.0), edge(1.0)


@pytest.mark.parametrize("confidence", [0.8, 0.95, 0.99])
@pytest.mark.parametrize(
    ("k", "n"), [(0, 1), (1, 1), (0, 7), (3, 7), (7, 7), (81, 263), (399, 400)]
)
def test_wilson_inverts_the_score_test(k: int, n: int, confidence: float) -> None:
    lo, hi = wilson_interval(k, n, confidence)
    want_lo, want_hi = _score_test_bounds(k, n, confidence)
    assert lo == pytest.approx(want_lo, abs=1e-12)
    assert hi == pytest.approx(want_hi, abs=1e-12)


def test_wilson_bad_arguments() -> None:
    with pytest.raises(ValidationError, match="successes must be <= n"):
        wilson_interval(11, 10)
    with pytest.raises(ValidationError, match="n must be >= 0"):
        wilson_interval(0, -1)
    with pytest.raises(ValidationError, match="successes must be an integer"):
        wilson_interval(1.5, 10)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="confidence must be a float in"):
        wilson_interval(1, 10, 1.0)


# Newcombe (1998), "Interval estimation for the difference between independent
# proportions: comparison of eleven methods", Statistics in Medicine 17, Table II,
# method 10 (hybrid score, no continuity correction).
@pytest.mark.parametrize(
    ("k1", "n1", "k2", "n2", "lo", "hi"),
    [
        (56, 70, 48, 80, 0.0524, 0.3339),
        (9, 10, 3, 10, 0.1705, 0.8090),
        (5, 56, 0, 29, -0.0381, 0.1926),
    ],
)
def test_newcombe_published_values(
    k1: int, n1: int, k2: int, n2: int, lo: float, hi: float
) -> None:
    d, got_lo, got_hi = newcombe_interval(k1, n1, k2, n2)
    assert d == pytest.approx(k1 / n1 - k2 / n2)
    assert (got_lo, got_hi) == pytest.approx((lo, hi), abs=5e-5)


# -- a store with known counts ------------------------------------------------------------

_TEMPLATE = EpisodeResult(
    id="",
    plan="known",
    package_version="0.1.0",
    family="ring",
    n_pursuers=5,
    speed_ratio=1.1,
    norm="inf",
    strategy="egp-tmpc",
    evader="random",
    replicate=0,
    scenario_seed=1,
    seed=2,
    status="played",
    no_egp=False,
    captured=True,
    capture_step=10,
    steps=10,
    encirclement_kept=True,
    first_violation=None,
    min_hull_margin=1.0,
    initial_hull_margin=20.0,
    solver_failures=0,
    time_median_us=50.0,
    time_p99_us=90.0,
    wall_time_s=0.01,
)


def _rows(family: str, strategy: str, kinds: list[tuple[int, str]]) -> list[EpisodeResult]:
    """``kinds``: (count, kind) with kind in captured-kept, captured-lost, free-kept,
    free-lost, no-egp."""
    out = []
    rep = 0
    for count, kind in kinds:
        for _ in range(count):
            r = replace(
                _TEMPLATE,
                id=f"{family}/{strategy}/{rep}",
                family=family,
                strategy=strategy,
                replicate=rep,
                capture_step=10 + rep,
                steps=10 + rep,
            )
            if kind.endswith("lost"):
                r = replace(r, encirclement_kept=False, first_violation=3, min_hull_margin=-2.0)
            if kind.startswith("free"):
                r = replace(r, captured=False, capture_step=None, steps=300)
            if kind == "no-egp":
                r = replace(
                    r,
                    status="no-egp",
                    no_egp=True,
                    captured=False,
                    capture_step=None,
                    steps=0,
                    encirclement_kept=None,
                    min_hull_margin=None,
                    time_median_us=None,
                    time_p99_us=None,
                    message="no EGP",
                )
            out.append(r)
            rep += 1
    return out


@pytest.fixture
def known_store(tmp_path: Path) -> Path:
    path = tmp_path / "known.sqlite"
    plan = Plan(
        name="known",
        seeds=20,
        axes=Axes(
            family=("uniform", "ring"), strategy=("egp-tmpc", "direct-charge"), evader=("random",)
        ),
        description="hand-made rows",
    )
    rows = (
        _rows("ring", "egp-tmpc", [(18, "captured-kept"), (2, "free-kept")])
        + _rows(
            "ring", "direct-charge", [(3, "captured-kept"), (3, "captured-lost"), (14, "free-lost")]
        )
        + _rows("uniform", "egp-tmpc", [(10, "captured-kept"), (8, "free-kept"), (2, "no-egp")])
        + _rows("uniform", "direct-charge", [(20, "captured-kept")])
    )
    with ResultStore(path) as store:
        store.prepare(plan, resume=False)
        store.write(rows)
    return path


def _fmt(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n)
    return f"{100 * k / n:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]"


def test_summary_counts_from_the_store(known_store: Path) -> None:
    s = summarize(load_results(known_store)).set_index(["family", "strategy"])
    ring_egp = s.loc[("ring", "egp-tmpc")]
    assert ring_egp["n"] == 20 and ring_egp["captured"] == 18 and ring_egp["success"] == 18
    assert ring_egp["capture_median"] == pytest.approx(np.median(np.arange(10, 28)))
    assert ring_egp["capture_p90"] == pytest.approx(np.percentile(np.arange(10, 28), 90))
    ring_dc = s.loc[("ring", "direct-charge")]
    assert ring_dc["captured"] == 6 and ring_dc["success"] == 3 and ring_dc["violations"] == 17
    assert ring_dc["violation_rate"] == pytest.approx(17 / 20)
    uni_egp = s.loc[("uniform", "egp-tmpc")]
    assert uni_egp["played"] == 18 and uni_egp["no_egp"] == 2 and uni_egp["not_started"] == 2
    assert uni_egp["no_egp_rate"] == pytest.approx(0.1)
    assert uni_egp["capture_rate"] == pytest.approx(0.5)  # no EGP counts as not captured
    assert (uni_egp["capture_lo"], uni_egp["capture_hi"]) == wilson_interval(10, 20)
    # rows ordered by family (FAMILIES order), then evader, then egp-tmpc first
    assert list(s.index) == [
        ("uniform", "egp-tmpc"),
        ("uniform", "direct-charge"),
        ("ring", "egp-tmpc"),
        ("ring", "direct-charge"),
    ]


def test_headline_verdicts(known_store: Path) -> None:
    head = headline(summarize(load_results(known_store))).set_index("family")
    assert head.loc["ring", "capture verdict"] == "held"  # 18/20 vs 6/20
    assert head.loc["ring", "success verdict"] == "held"  # 18/20 vs 3/20
    assert head.loc["uniform", "capture verdict"].startswith("contradicted")  # 10/20 vs 20/20
    assert head.loc["uniform", "success verdict"] == "contradicted (worse than direct-charge)"


@pytest.mark.slow
def test_report_files_and_numbers(known_store: Path, tmp_path: Path) -> None:
    report = write_report(known_store, tmp_path / "rep")
    md = report.markdown.read_text(encoding="utf-8")
    page = report.html.read_text(encoding="utf-8")
    assert report.markdown == tmp_path / "rep" / "report.md"
    for text in (md, page):
        assert _fmt(18, 20) in text and _fmt(6, 20) in text and _fmt(3, 20) in text
        assert _fmt(10, 20) in text and _fmt(17, 20) in text  # violations of ring/dc
        assert "hand-made rows" in text and "60 episodes" not in text
        assert "80 episodes" in text
    assert "| ring | random | " + _fmt(18, 20) + " | " + _fmt(6, 20) + " | held |" in md
    assert md.count("\n| ") >= 3 * 2 + 2 + 2 + 4  # 3 headers + headline, time, detail rows
    assert page.startswith("<!DOCTYPE html>") and page.count("<table>") == 3
    ring_egp = np.arange(10, 28)  # capture steps of the 18 captured ring/egp-tmpc episodes
    med, p90 = np.median(ring_egp), np.percentile(ring_egp, 90)
    assert f"| ring | random | {med:.1f} [{p90:.1f}] (n=18) |" in md
    assert "[axes]" in md  # the plan, as stored
    assert "On the **capture rate**, the claim held against every baseline in 1 of 2" in md
    names = sorted(p.name for p in report.figures)
    assert names == [
        "capture_rate.png",
        "capture_time.png",
        "success_rate.png",
        "violation_rate.png",
    ]
    for p in report.figures:
        data = p.read_bytes()
        assert data.startswith(PNG) and len(data) > 5_000
        assert f"({p.name})" in md  # the Markdown links the files next to it
    assert report.headline_markdown in md
    _check_self_contained_phone_page(page, report.figures)


class _Page(HTMLParser):
    """Collects what a self-contained, phone-readable page must have."""

    def __init__(self) -> None:
        super().__init__()
        self.metas: list[dict[str, str | None]] = []
        self.images: list[dict[str, str | None]] = []
        self.links: list[str] = []
        self.stack: list[str] = []
        self.tables_in_scroller = 0
        self.tables = 0
        self.style = ""

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag == "meta":
            self.metas.append(a)
        elif tag == "img":
            self.images.append(a)
        elif tag in ("link", "script", "a", "iframe", "source"):
            self.links.append(str(a.get("href") or a.get("src") or a.get("srcset") or tag))
        if tag == "table":
            self.tables += 1
            if any(t.startswith("div.scroll") for t in self.stack):
                self.tables_in_scroller += 1
        if tag not in ("meta", "img", "br", "hr", "link"):
            self.stack.append(f"{tag}.{a.get('class') or ''}")

    def handle_endtag(self, tag: str) -> None:
        if tag not in ("meta", "img", "br", "hr", "link") and self.stack:
            self.stack.pop()

    def handle_data(self, data: str) -> None:
        if self.stack and self.stack[-1].startswith("style"):
            self.style += data


def _check_self_contained_phone_page(page: str, figures: tuple[Path, ...]) -> None:
    parsed = _Page()
    parsed.feed(page)
    # one file: every figure embedded as a data: URI of the very PNG written next to it
    assert parsed.links == []
    assert len(parsed.images) == len(figures)
    embedded = []
    for img in parsed.images:
        src = str(img["src"])
        head, _, payload = src.partition(",")
        assert head == "data:image/png;base64"
        embedded.append(base64.b64decode(payload, validate=True))
        assert img.get("alt")
    assert sorted(embedded) == sorted(p.read_bytes() for p in figures)
    # phone width: device-width viewport, tables scroll inside the page, images shrink
    viewport = [m for m in parsed.metas if m.get("name") == "viewport"]
    assert viewport and "width=device-width" in str(viewport[0].get("content"))
    assert parsed.tables == parsed.tables_in_scroller == 3
    css = parsed.style.replace(" ", "")
    assert "img{max-width:100%;height:auto" in css
    assert ".scroll{overflow-x:auto" in css


def test_report_changes_with_the_store(known_store: Path, tmp_path: Path) -> None:
    before = write_report(known_store, tmp_path / "a", figures=False)
    assert before.figures == () and "## Figures" not in before.markdown.read_text("utf-8")
    before_md = before.markdown.read_text(encoding="utf-8")
    extra = _rows("ring", "egp-tmpc", [(1, "free-kept")])
    with ResultStore(known_store) as store:
        store.write([replace(extra[0], id="ring/egp-tmpc/extra", replicate=20)])
    after = write_report(known_store, tmp_path / "b", figures=False).markdown.read_text("utf-8")
    assert _fmt(18, 20) in before_md and _fmt(18, 21) in after and _fmt(18, 20) not in after


def test_report_errors(tmp_path: Path) -> None:
    with pytest.raises(StoreError, match="does not exist"):
        write_report(tmp_path / "none.sqlite")
    empty = tmp_path / "empty.sqlite"
    ResultStore(empty).close()
    with pytest.raises(ValidationError, match="no episodes"):
        write_report(empty)


def test_the_report_links_each_cells_worst_episode_to_its_viewer(
    tmp_path: Path, make_plan: Callable[..., Plan]
) -> None:
    """The linked viewer replays the stored episode: same capture step as the stored row."""
    import json
    import re

    from encircle.experiments import run_sweep

    plan = make_plan(seeds=1, family=("ring",), strategy=("egp-tmpc",), evader=("random",))
    store = tmp_path / "v.sqlite"
    with ResultStore(store) as handle:
        run_sweep(plan, handle)
    report = write_report(store, tmp_path / "rep", figures=False)
    text = report.html.read_text("utf-8")
    links = re.findall(r'href="(viewers/[^"]+\.html)"', text)
    assert len(links) == 1
    # the viewer is among the files the report says it wrote (what --quiet prints)
    assert report.viewers == (tmp_path / "rep" / links[0],)
    assert report.files[-1] == tmp_path / "rep" / links[0]
    page = (tmp_path / "rep" / links[0]).read_text("utf-8")
    with ResultStore(store, readonly=True) as s:
        (row,) = s.rows()
    data = json.loads(
        re.search(r'<script type="application/json"[^>]*>(.*?)</script>', page, re.S).group(1)
    )
    assert data["episodes"][0]["capture_step"] == row["capture_step"]


def test_capture_time_against_the_lower_bound(tmp_path: Path) -> None:
    # one cell, hand-made: captures at 12, 20, 30, 9 with bounds 10, 10, 12, NULL; one not
    # captured (bound 10); one start captured at t = 0 (bound 0, no ratio)
    steps = [12, 20, 30, 9, None, 0]
    bounds = [10, 10, 12, None, 10, 0]
    rows = []
    for k, (cs, b) in enumerate(zip(steps, bounds, strict=True)):
        r = replace(_TEMPLATE, id=f"ring/{k}", replicate=k, capture_step=cs, capture_bound=b)
        if cs is None:
            r = replace(r, captured=False, steps=300)
        rows.append(r)
    path = tmp_path / "bounds.sqlite"
    plan = Plan(name="known", seeds=6, axes=Axes(family=("ring",), evader=("random",)))
    with ResultStore(path) as store:
        store.prepare(plan, resume=False)
        store.write(rows)
    (cell,) = summarize(load_results(path)).to_dict("records")
    ratios = [12 / 10, 20 / 10, 30 / 12]  # captured, with a bound >= 1
    assert cell["capture_median"] == 12.0  # of 0, 9, 12, 20, 30
    assert cell["capture_worst"] == 30.0 and cell["not_captured"] == 1
    assert cell["bound_n"] == 5 and cell["bound_median"] == 10.0
    assert cell["ratio_n"] == 3 and cell["ratio_median"] == 2.0
    assert cell["ratio_worst"] == max(ratios) == 2.5
    report = write_report(path, tmp_path / "out", figures=False, viewers=False)
    assert "| capture / bound median | capture / bound worst |" in report.bound_markdown
    assert "| 12.0 | 30 | 1 | 10.0 | 2.00 | 2.50 |" in report.bound_markdown
    md = report.markdown.read_text(encoding="utf-8")
    assert "## Capture time and the lower bound" in md and report.bound_markdown in md


def test_a_store_without_bounds_says_so(known_store: Path, tmp_path: Path) -> None:
    report = write_report(known_store, tmp_path / "out", figures=False, viewers=False)
    assert report.bound_markdown == ""
    assert "No episode of this store has a capture-time lower bound" in (
        report.markdown.read_text(encoding="utf-8")
    )


# -- an episode that could not start is not captured (captured + not captured = n) --------

_COUNTED = replace(
    _TEMPLATE,
    plan="counts",
    family="near-degenerate",
    evader="straight",
    capture_step=20,
    steps=20,
    capture_bound=10,
)


def _counts_store(tmp_path: Path) -> Path:
    """One cell of 4: captured, played and not captured, no EGP, infeasible tube."""
    not_started = {
        "captured": False,
        "capture_step": None,
        "steps": 0,
        "encirclement_kept": False,
        "min_hull_margin": None,
        "time_median_us": None,
        "time_p99_us": None,
    }
    rows = [
        replace(_COUNTED, id="c/0", replicate=0),
        replace(_COUNTED, id="c/1", replicate=1, captured=False, capture_step=None, steps=400),
        replace(_COUNTED, id="c/2", replicate=2, status="no-egp", no_egp=True, **not_started),
        replace(_COUNTED, id="c/3", replicate=3, status="infeasible", **not_started),
    ]
    path = tmp_path / "counts.sqlite"
    plan = Plan(
        name="counts",
        seeds=4,
        axes=Axes(family=("near-degenerate",), strategy=("egp-tmpc",), evader=("straight",)),
    )
    with ResultStore(path) as store:
        store.prepare(plan, resume=False)
        assert store.write(rows) == 4
    return path


def test_not_captured_counts_the_episodes_that_never_started(tmp_path: Path) -> None:
    (cell,) = summarize(load_results(_counts_store(tmp_path))).to_dict("records")
    assert cell["n"] == 4 and cell["played"] == 2 and cell["not_started"] == 2
    assert cell["captured"] == 1 and cell["capture_rate"] == 0.25
    assert cell["not_captured"] == 3  # one played to max_steps, two that could not start
    assert cell["captured"] + cell["not_captured"] == cell["n"]
    assert cell["no_egp"] == 1 and cell["no_egp_rate"] == 0.25
    assert cell["success"] == 1 and cell["success_rate"] == 0.25
    assert cell["violations"] == 0 and cell["violation_rate"] == 0.0  # over played episodes


def test_the_printed_bound_table_agrees_with_the_capture_rate(tmp_path: Path) -> None:
    path = _counts_store(tmp_path)
    report = write_report(path, tmp_path / "out", figures=False, viewers=False)
    table = report.bound_markdown
    header, _, row = table.splitlines()[:3]
    cells = dict(
        zip(
            [c.strip() for c in header.strip("|").split("|")],
            [c.strip() for c in row.strip("|").split("|")],
            strict=True,
        )
    )
    assert cells["n"] == "4" and cells["capture %"] == "25.0"
    assert cells["not captured"] == "3"
    n, rate = int(cells["n"]), float(cells["capture %"]) / 100
    assert round(n * rate) + int(cells["not captured"]) == n
    md = report.markdown.read_text(encoding="utf-8")
    assert "those that could not start included" in md
