"""Analysis of a results store: intervals, summary tables, figures and the report.

Everything here reads the stored rows (:func:`~encircle.experiments.store.load_results`);
no number in a table or a figure is typed in.

Definitions used by the tables
------------------------------
For a cell (strategy x evader x family, plus N, speed ratio and norm when the store holds
several values of them) of ``n`` episodes:

* **capture rate**: episodes that reached the capture condition (Definition 2) within
  ``max_steps``, over all ``n``. An episode egp-tmpc could not start (no EGP, or an
  infeasible tube) counts as not captured: the method could not play that initial state.
* **success rate** ("encirclement kept until capture"): episodes captured with the evader
  encircled (Definition 1) at every step up to the capture, i.e. Problem 1 solved, over
  all ``n``.
* **violation rate**: played episodes in which the encirclement was lost at some step,
  over played episodes.
* **no-EGP rate**: episodes recorded as ``no-egp``, over all ``n``.
* **capture time**: median and 90th percentile of the capture step over captured episodes.
* **controller time**: the median over played episodes of each episode's median (and of
  its 99th percentile) time per step of the strategy's ``act`` (recorded by sweeps run
  with ``--no-batch`` only; the batched engine has no per-step times).
* **capture time vs the lower bound**: the median and the worst (largest)
  capture step over captured episodes, and over the captured episodes whose start has a
  lower bound ``T*`` (``capture_bound``, :func:`encircle.capture_time_bound`; ``T* >= 1``)
  the median and the largest of the per-episode ratios ``capture_step / T*``. ``T*`` is the
  open-loop value of the start: no strategy captures before it against the evader that
  plays the bound's constant escape, and an evader that plays anything else may be caught
  sooner (a ratio below 1 says the evader, not the pursuers, fell short of it). Episodes
  not captured are counted beside (``not captured``, the episodes that could not start
  included, so that captured + not captured = ``n``): a played one's ratio exceeds
  ``max_steps / T*``.

Rates carry Wilson score 95% intervals (:func:`wilson_interval`).

The headline verdict
--------------------
The paper claims that explicit consideration of the encirclement condition "significantly
improves the chance of successful capture". For each evader x family (x the other varied
axes) the headline compares egp-tmpc with every other strategy on two readings of
"successful capture": the plain capture rate, and the success rate of Problem 1. For one
baseline the difference of rates is **better** / **worse** when Newcombe's 95% interval of
the difference (:func:`newcombe_interval`, built from the two Wilson intervals) excludes
zero in that direction, else **same**. The verdict is "held" when egp-tmpc is better than
every baseline, "held vs X" when better than some and worse than none, "contradicted"
when worse than any, and "not shown" otherwise. Newcombe's interval treats the samples as
independent; the plan pairs them (common initial states), which makes it conservative.
"""

from __future__ import annotations

import base64
import html
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from encircle._validate import as_int
from encircle.errors import ValidationError
from encircle.experiments.families import FAMILIES
from encircle.experiments.plan import Plan, PlanError
from encircle.experiments.store import ResultStore

__all__ = [
    "REFERENCE_STRATEGY",
    "wilson_interval",
    "newcombe_interval",
    "group_columns",
    "summarize",
    "headline",
    "Report",
    "write_report",
]

#: The strategy whose claim the headline tests.
REFERENCE_STRATEGY = "egp-tmpc"

#: Axes other than strategy x evader x family that split the tables when they vary.
_EXTRA_AXES = ("n_pursuers", "speed_ratio", "norm")


def _check_confidence(confidence: float) -> float:
    if not (isinstance(confidence, float) and 0.0 < confidence < 1.0):
        raise ValidationError(f"confidence must be a float in (0, 1), got {confidence!r}")
    return confidence


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    ``(p + z^2/(2n) -+ z * sqrt(p(1-p)/n + z^2/(4n^2))) / (1 + z^2/n)`` with
    ``p = successes / n`` and ``z`` the two-sided normal quantile (1.95996 at 95%),
    computed by SciPy: ``scipy.stats.binomtest(successes, n).proportion_ci(
    confidence_level=confidence, method="wilson")``, which equals the formula above to
    within 4e-16 on every ``n <= 60`` and a range of larger ``n`` and confidences, and is
    exactly 0 at ``successes = 0`` and 1 at ``successes = n``.

    Parameters
    ----------
    successes : int
        Number of successes, ``0 <= successes <= n``.
    n : int
        Number of trials (>= 0).
    confidence : float
        Coverage, in (0, 1).

    Returns
    -------
    (float, float)
        Lower and upper bound in ``[0, 1]``; ``(nan, nan)`` when ``n == 0`` (SciPy
        refuses an empty sample).
    """
    from scipy.stats import binomtest

    k = as_int(successes, "successes", minimum=0)
    m = as_int(n, "n", minimum=0)
    if k > m:
        raise ValidationError(f"successes must be <= n, got successes={k}, n={m}")
    level = _check_confidence(confidence)
    if m == 0:
        return (math.nan, math.nan)
    ci = binomtest(k, m).proportion_ci(confidence_level=level, method="wilson")
    return (float(ci.low), float(ci.high))


def newcombe_interval(
    k1: int, n1: int, k2: int, n2: int, confidence: float = 0.95
) -> tuple[float, float, float]:
    """Newcombe's hybrid score interval for a difference of two proportions.

    Method 10 of R. G. Newcombe (1998), "Interval estimation for the difference between
    independent proportions", Statistics in Medicine 17: with Wilson intervals
    ``(l_i, u_i)`` of ``p_i = k_i / n_i``, the difference ``d = p1 - p2`` has bounds
    ``d - sqrt((p1 - l1)^2 + (u2 - p2)^2)`` and ``d + sqrt((u1 - p1)^2 + (p2 - l2)^2)``.
    Written here on top of :func:`wilson_interval` because no library this package keeps
    provides it (SciPy has no interval for a difference of independent proportions;
    statsmodels, which has one, is not a dependency).

    Returns
    -------
    (float, float, float)
        ``d``, lower bound, upper bound; all ``nan`` if a sample is empty.
    """
    l1, u1 = wilson_interval(k1, n1, confidence)
    l2, u2 = wilson_interval(k2, n2, confidence)
    if n1 == 0 or n2 == 0:
        return (math.nan, math.nan, math.nan)
    p1, p2 = k1 / n1, k2 / n2
    d = p1 - p2
    lo = d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2)
    hi = d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)
    return (d, lo, hi)


# -- tables --------------------------------------------------------------------------------


def group_columns(frame: Any) -> list[str]:
    """``strategy, evader, family`` plus each of N, speed ratio, norm that varies."""
    extra = [c for c in _EXTRA_AXES if frame[c].nunique() > 1]
    return ["strategy", "evader", "family", *extra]


def _order(values: Sequence[Any], preferred: Sequence[Any]) -> list[Any]:
    known = [v for v in preferred if v in set(values)]
    return known + sorted(v for v in set(values) if v not in set(known))


def summarize(frame: Any, order: dict[str, Sequence[Any]] | None = None) -> Any:
    """One row per cell with counts, rates, intervals and times.

    Parameters
    ----------
    frame : pandas.DataFrame
        Rows of a results store (:func:`~encircle.experiments.store.load_results`).
    order : dict, optional
        Preferred order of the values of some columns (e.g. the plan's axes).

    Returns
    -------
    pandas.DataFrame
        Columns: the group columns, ``n``, ``played``, ``captured``, ``capture_rate``,
        ``capture_lo``, ``capture_hi``, ``success``, ``success_rate``, ``success_lo``,
        ``success_hi``, ``violations``, ``violation_rate``, ``violation_lo``,
        ``violation_hi``, ``no_egp``, ``no_egp_rate``, ``not_started``,
        ``capture_median``, ``capture_p90``, ``capture_worst``, ``not_captured`` (every
        episode not captured, started or not: ``n - captured``), ``bound_n`` (episodes
        with a lower bound), ``bound_median``,
        ``ratio_n`` (captured episodes with a bound >= 1), ``ratio_median``,
        ``ratio_worst``, ``solver_failures``, ``ctrl_median_us``, ``ctrl_p99_us``.
    """
    import numpy as np
    import pandas as pd

    if len(frame) == 0:
        raise ValidationError("the results hold no episodes")
    keys = group_columns(frame)
    prefs: dict[str, Sequence[Any]] = {"family": FAMILIES}
    prefs.update(order or {})
    records = []
    for values, g in frame.groupby(keys, sort=False):
        row: dict[str, Any] = dict(zip(keys, values, strict=True))
        played = g["status"] == "played"
        captured = g["captured"].fillna(False).astype(bool)
        kept = g["encirclement_kept"].fillna(False).astype(bool)
        n, n_played = len(g), int(played.sum())
        k_cap = int(captured.sum())
        k_succ = int((captured & kept).sum())
        k_viol = int((played & g["first_violation"].notna()).sum())
        k_noegp = int(g["no_egp"].fillna(False).astype(bool).sum())
        steps = g.loc[captured, "capture_step"].astype(float).to_numpy()
        row.update(n=n, played=n_played, captured=k_cap, success=k_succ, violations=k_viol)
        for name, k, m in (
            ("capture", k_cap, n),
            ("success", k_succ, n),
            ("violation", k_viol, n_played),
        ):
            lo, hi = wilson_interval(k, m)
            row[f"{name}_rate"] = k / m if m else math.nan
            row[f"{name}_lo"], row[f"{name}_hi"] = lo, hi
        row["no_egp"] = k_noegp
        row["no_egp_rate"] = k_noegp / n
        row["not_started"] = n - n_played
        row["capture_median"] = float(np.median(steps)) if steps.size else math.nan
        row["capture_p90"] = float(np.percentile(steps, 90)) if steps.size else math.nan
        row["capture_worst"] = float(steps.max()) if steps.size else math.nan
        # every episode not captured, started or not (captured + not_captured == n): an
        # episode the strategy could not start counts as not captured, as in the rate
        row["not_captured"] = n - k_cap
        row.update(_bound_stats(g, captured))
        row["solver_failures"] = int(g["solver_failures"].sum())
        t_med = g.loc[played, "time_median_us"].astype(float)
        t_p99 = g.loc[played, "time_p99_us"].astype(float)
        row["ctrl_median_us"] = float(t_med.median()) if len(t_med) else math.nan
        row["ctrl_p99_us"] = float(t_p99.median()) if len(t_p99) else math.nan
        records.append(row)
    out = pd.DataFrame.from_records(records)
    ranks = []
    for key in keys:
        wanted = _order(list(out[key].unique()), prefs.get(key, ()))
        if key == "strategy" and REFERENCE_STRATEGY in wanted:
            wanted.remove(REFERENCE_STRATEGY)
            wanted.insert(0, REFERENCE_STRATEGY)
        ranks.append(out[key].map({v: i for i, v in enumerate(wanted)}))
    # order rows by family, evader, the other axes, then strategy
    sort_keys = [*keys[2:], "evader", "strategy"]
    tmp = out.assign(**{f"_r_{k}": r for k, r in zip(keys, ranks, strict=True)})
    tmp = tmp.sort_values([f"_r_{k}" for k in sort_keys], kind="stable")
    return tmp.drop(columns=[f"_r_{k}" for k in keys]).reset_index(drop=True)


def _bound_stats(g: Any, captured: Any) -> dict[str, Any]:
    """The lower-bound columns of one cell (NaN where the cell has no bound)."""
    import numpy as np

    out: dict[str, Any] = {
        "bound_n": 0,
        "bound_median": math.nan,
        "ratio_n": 0,
        "ratio_median": math.nan,
        "ratio_worst": math.nan,
    }
    if "capture_bound" not in g.columns:
        return out
    bound = g["capture_bound"].astype(float)  # NaN where NULL
    known = bound.notna()
    out["bound_n"] = int(known.sum())
    if out["bound_n"]:
        out["bound_median"] = float(bound[known].median())
    use = (captured & known & (bound >= 1)).to_numpy(dtype=bool)
    if use.any():
        ratios = g["capture_step"].astype(float).to_numpy()[use] / bound.to_numpy()[use]
        out["ratio_n"] = int(use.sum())
        out["ratio_median"] = float(np.median(ratios))
        out["ratio_worst"] = float(ratios.max())
    return out


def _compare(ref: Any, other: Any, metric: str) -> str:
    _, lo, hi = newcombe_interval(
        int(ref[metric]), int(ref["n"]), int(other[metric]), int(other["n"])
    )
    if lo > 0:
        return "better"
    if hi < 0:
        return "worse"
    return "same"


def _verdict(outcomes: dict[str, str]) -> str:
    if not outcomes:
        return "n/a"
    if any(v == "worse" for v in outcomes.values()):
        worse = [k for k, v in outcomes.items() if v == "worse"]
        return "contradicted (worse than " + ", ".join(worse) + ")"
    better = [k for k, v in outcomes.items() if v == "better"]
    if len(better) == len(outcomes):
        return "held"
    if better:
        return "held vs " + ", ".join(better)
    return "not shown"


def headline(summary: Any) -> Any:
    """The headline table: per evader x family, each strategy's rates and the verdicts.

    Parameters
    ----------
    summary : pandas.DataFrame
        Output of :func:`summarize`.

    Returns
    -------
    pandas.DataFrame
        One row per evader x family (x varied axes); for each strategy ``capture <s>``
        and ``success <s>`` (rate and interval, as fractions in a tuple), and, when
        egp-tmpc and another strategy are present, ``capture verdict`` and
        ``success verdict`` (see the module docstring).
    """
    import pandas as pd

    cell_keys = [k for k in summary.columns if k in ("family", *_EXTRA_AXES)]
    keys = [*cell_keys[:1], "evader", *cell_keys[1:]]
    strategies = list(dict.fromkeys(summary["strategy"]))
    records = []
    for values, g in summary.groupby(keys, sort=False):
        row: dict[str, Any] = dict(zip(keys, values, strict=True))
        by = {s: r for s, r in zip(g["strategy"], g.to_dict("records"), strict=True)}
        for s in strategies:
            r = by.get(s)
            for metric in ("capture", "success"):
                row[f"{metric} {s}"] = (
                    None
                    if r is None
                    else (r[f"{metric}_rate"], r[f"{metric}_lo"], r[f"{metric}_hi"], r["n"])
                )
        ref = by.get(REFERENCE_STRATEGY)
        others = [s for s in strategies if s != REFERENCE_STRATEGY and s in by]
        if ref is not None and others:
            for metric, col in (("captured", "capture"), ("success", "success")):
                outcomes = {s: _compare(ref, by[s], metric) for s in others}
                row[f"{col} verdict"] = _verdict(outcomes)
        records.append(row)
    return pd.DataFrame.from_records(records)


# -- formatting ----------------------------------------------------------------------------


def _pct(rate: float) -> str:
    return "-" if rate is None or math.isnan(rate) else f"{100 * rate:.1f}"


def _rate_ci(rate: float, lo: float, hi: float) -> str:
    if rate is None or math.isnan(rate):
        return "-"
    return f"{100 * rate:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]"


def _num(x: float, digits: int = 0) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{x:.{digits}f}"


def _axis_label(key: str, value: Any) -> str:
    if key == "n_pursuers":
        return f"N={value}"
    if key == "speed_ratio":
        return f"u_p/u_e={float(value):g}"
    if key == "norm":
        return f"norm {value}"
    return str(value)


@dataclass(frozen=True)
class _Table:
    header: list[str]
    rows: list[list[str]]


@dataclass(frozen=True)
class _Doc:
    """A report as blocks, rendered to Markdown and to HTML by the same walk."""

    blocks: list[tuple[str, Any]] = field(default_factory=list)

    def h(self, level: int, text: str) -> None:
        self.blocks.append((f"h{level}", text))

    def p(self, text: str) -> None:
        self.blocks.append(("p", text))

    def ul(self, items: list[str]) -> None:
        self.blocks.append(("ul", items))

    def table(self, t: _Table) -> None:
        self.blocks.append(("table", t))

    def img(self, path: Path, alt: str) -> None:
        self.blocks.append(("img", (path, alt)))

    def pre(self, text: str, lang: str = "") -> None:
        self.blocks.append(("pre", (text, lang)))

    def markdown(self) -> str:
        out: list[str] = []
        for kind, data in self.blocks:
            if kind.startswith("h"):
                out.append("#" * int(kind[1:]) + " " + data)
            elif kind == "p":
                out.append(data)
            elif kind == "ul":
                out.append("\n".join(f"- {item}" for item in data))
            elif kind == "table":
                out.append(_md_table(data))
            elif kind == "img":  # a link to the file next to the Markdown
                out.append(f"![{data[1]}]({data[0].name})")
            elif kind == "pre":
                out.append(f"```{data[1]}\n{data[0].rstrip()}\n```")
        return "\n\n".join(out) + "\n"

    def html(self, title: str) -> str:
        body: list[str] = []
        for kind, data in self.blocks:
            if kind.startswith("h"):
                body.append(f"<{kind}>{html.escape(data)}</{kind}>")
            elif kind == "p":
                body.append(f"<p>{_inline_html(data)}</p>")
            elif kind == "ul":
                items = "".join(f"<li>{_inline_html(i)}</li>" for i in data)
                body.append(f"<ul>{items}</ul>")
            elif kind == "table":  # scrolls sideways inside the page on a narrow screen
                body.append(f'<div class="scroll">{_html_table(data)}</div>')
            elif kind == "img":  # embedded: the page is one file that can be sent
                path, alt = data
                payload = base64.b64encode(Path(path).read_bytes()).decode("ascii")
                body.append(
                    f'<figure class="scroll"><img src="data:image/png;base64,{payload}" '
                    f'alt="{html.escape(alt, quote=True)}"></figure>'
                )
            elif kind == "pre":
                body.append(f"<pre><code>{html.escape(data[0].rstrip())}</code></pre>")
        return (
            '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
            f"<title>{html.escape(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
            + "\n".join(body)
            + "\n</body>\n</html>\n"
        )


#: The report's style sheet: readable from a phone (390 px) to a desktop. Text reflows;
#: wide tables scroll sideways inside their box instead of widening the page; figures
#: shrink to the page width, but not below 640 px on a narrow screen, where they scroll
#: sideways like the tables (below that their labels would be too small to read).
_CSS = (
    "body{font-family:system-ui,sans-serif;line-height:1.45;max-width:80em;margin:1.5em auto;"
    "padding:0 1em;color:#111;overflow-wrap:break-word}"
    "h1{font-size:1.6em;line-height:1.2}h2{font-size:1.3em;margin-top:1.6em}"
    ".scroll{overflow-x:auto;-webkit-overflow-scrolling:touch;margin:1em 0;max-width:100%}"
    "table{border-collapse:collapse;font-size:.9em}"
    "th,td{border:1px solid #bbb;padding:.25em .5em;text-align:right;white-space:nowrap}"
    "th{background:#eee;position:sticky;top:0}"
    "td:first-child,td:nth-child(2),td:nth-child(3){text-align:left}"
    "figure{margin:1em 0}img{max-width:100%;height:auto;display:block}"
    "pre{background:#f6f6f6;padding:1em;overflow-x:auto;font-size:.85em}"
    "code{overflow-wrap:anywhere}"
    "@media (max-width:600px){body{padding:0 .6em;margin-top:.8em}h1{font-size:1.3em}"
    "table{font-size:.8em}th,td{padding:.2em .35em}figure.scroll img{min-width:640px}}"
)


_LINK = re.compile(r"\[([^\]]+)\]\(([^)\s]+)\)")


def _inline_html(text: str) -> str:
    """Escape, then render the inline Markdown the report uses: ``code``, **bold**, links."""
    out = _LINK.sub(r'<a href="\2">\1</a>', html.escape(text))
    parts = out.split("`")
    out = "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))
    parts = out.split("**")
    return "".join(f"<strong>{p}</strong>" if i % 2 else p for i, p in enumerate(parts))


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _md_table(t: _Table) -> str:
    lines = ["| " + " | ".join(_md_cell(h) for h in t.header) + " |"]
    lines.append("|" + "|".join(" --- " for _ in t.header) + "|")
    lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in t.rows]
    return "\n".join(lines)


def _html_table(t: _Table) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in t.header)
    rows = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in t.rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>"


def _headline_table(head: Any, strategies: list[str]) -> _Table:
    keys = [c for c in head.columns if c in ("family", "evader", *_EXTRA_AXES)]
    header = [k.replace("_", " ") for k in keys]
    header += [f"capture % {s}" for s in strategies]
    if "capture verdict" in head.columns:
        header.append("capture: claim")
    header += [f"success % {s}" for s in strategies]
    if "success verdict" in head.columns:
        header.append("success: claim")
    rows = []
    for r in head.to_dict("records"):
        row = [str(r[k]) for k in keys]
        for metric in ("capture", "success"):
            for s in strategies:
                v = r.get(f"{metric} {s}")
                row.append(_rate_ci(v[0], v[1], v[2]) if isinstance(v, tuple) else "-")
            if f"{metric} verdict" in head.columns:
                verdict = r.get(f"{metric} verdict")
                row.append(verdict if isinstance(verdict, str) else "-")
        rows.append(row)
    return _Table(header, rows)


def _time_table(summary: Any, strategies: list[str]) -> _Table:
    cell = [c for c in summary.columns if c in ("family", *_EXTRA_AXES)]
    keys = [*cell[:1], "evader", *cell[1:]]
    header = [k.replace("_", " ") for k in keys] + [f"{s} steps" for s in strategies]
    rows = []
    for values, g in summary.groupby(keys, sort=False):
        by = {r["strategy"]: r for r in g.to_dict("records")}
        row = [str(v) for v in values]
        for s in strategies:
            r = by.get(s)
            if r is None or not r["captured"]:
                row.append("-")
            else:
                med, p90 = _num(r["capture_median"], 1), _num(r["capture_p90"], 1)
                row.append(f"{med} [{p90}] (n={r['captured']})")
        rows.append(row)
    return _Table(header, rows)


def _bound_table(summary: Any) -> _Table | None:
    """The capture time vs lower bound table; None when no episode has a bound.

    Per cell: capture and success rates, median and worst capture step, and the median and
    worst ratios of the capture step to the capture-time lower bound.
    """
    if "bound_n" not in summary.columns or not int(summary["bound_n"].sum()):
        return None
    columns = [
        "n",
        "capture %",
        "success %",
        "capture step median",
        "capture step worst",
        "not captured",
        "lower bound median",
        "capture / bound median",
        "capture / bound worst",
    ]
    return _cell_table(
        summary,
        columns,
        lambda r: [
            str(r["n"]),
            _pct(r["capture_rate"]),
            _pct(r["success_rate"]),
            _num(r["capture_median"], 1),
            _num(r["capture_worst"]),
            str(r["not_captured"]),
            _num(r["bound_median"], 1),
            _num(r["ratio_median"], 2),
            _num(r["ratio_worst"], 2),
        ],
    )


def _detail_table(summary: Any) -> _Table:
    columns = [
        "n",
        "capture % [95% CI]",
        "capture time median",
        "capture time p90",
        "success % [95% CI]",
        "violation % [95% CI]",
        "no-EGP %",
        "not started",
        "solver failures",
        "ctrl median µs",
        "ctrl p99 µs",
    ]
    return _cell_table(
        summary,
        columns,
        lambda r: [
            str(r["n"]),
            _rate_ci(r["capture_rate"], r["capture_lo"], r["capture_hi"]),
            _num(r["capture_median"], 1),
            _num(r["capture_p90"], 1),
            _rate_ci(r["success_rate"], r["success_lo"], r["success_hi"]),
            _rate_ci(r["violation_rate"], r["violation_lo"], r["violation_hi"]),
            _pct(r["no_egp_rate"]),
            str(r["not_started"]),
            str(r["solver_failures"]),
            _num(r["ctrl_median_us"], 1),
            _num(r["ctrl_p99_us"], 1),
        ],
    )


def _cell_table(summary: Any, columns: list[str], cells: Callable[[Any], list[str]]) -> _Table:
    """One row per cell of ``summary``: its axes (strategy, evader, family, ...), then ``cells``."""
    keys = [c for c in summary.columns if c in ("strategy", "evader", "family", *_EXTRA_AXES)]
    header = [k.replace("_", " ") for k in keys] + columns
    rows = [[str(r[k]) for k in keys] + cells(r) for r in summary.to_dict("records")]
    return _Table(header, rows)


# -- figures -------------------------------------------------------------------------------


def _facets(summary: Any) -> list[tuple[str, dict[str, Any], Any]]:
    """One panel per family (x varied axes): ``(title, selection, rows)``."""
    keys = [c for c in summary.columns if c in ("family", *_EXTRA_AXES)]
    out = []
    for values, g in summary.groupby(keys, sort=False):
        sel = dict(zip(keys, values, strict=True))
        out.append((", ".join(_axis_label(k, v) for k, v in sel.items()), sel, g))
    return out


def _grid(n: int) -> tuple[Any, Any]:
    """A figure of ``n`` panels, at most two a row.

    Two, not four, so that a figure stays legible on a phone: the HTML report shows it at
    least 640 px wide there, scrolling sideways (see :data:`_CSS`).
    """
    from matplotlib.figure import Figure

    cols = min(2, n)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(4.4 * cols, 3.8 * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes


def _legend(fig: Any, ax: Any) -> None:
    """Put the strategies' legend below the panels.

    Above them it collides with the suptitle in constrained layout when a figure has one
    panel.
    """
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", fontsize=8, ncols=len(labels))


_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def _rate_figure(summary: Any, metric: str, ylabel: str, title: str) -> Any:
    import numpy as np

    facets = _facets(summary)
    strategies = list(dict.fromkeys(summary["strategy"]))
    evaders = list(dict.fromkeys(summary["evader"]))
    fig, axes = _grid(len(facets))
    width = 0.8 / max(1, len(strategies))
    for ax, (label, _, g) in zip(axes, facets, strict=False):
        x = np.arange(len(evaders))
        for j, s in enumerate(strategies):
            rows = g[g["strategy"] == s].set_index("evader").reindex(evaders)
            rate = rows[f"{metric}_rate"].to_numpy(dtype=float)
            lo = rows[f"{metric}_lo"].to_numpy(dtype=float)
            hi = rows[f"{metric}_hi"].to_numpy(dtype=float)
            err = np.vstack([rate - lo, hi - rate]) * 100
            ax.bar(
                x + (j - (len(strategies) - 1) / 2) * width,
                rate * 100,
                width,
                yerr=err,
                capsize=2,
                label=s,
                color=_COLOURS[j % len(_COLOURS)],
            )
        if not np.isfinite(g[f"{metric}_rate"].to_numpy(dtype=float)).any():
            # every rate undefined (no episode it counts: none played, for violations)
            _empty_note(ax, "no episodes to count")
        ax.set_xticks(x, evaders, rotation=30, ha="right", fontsize=8)
        ax.set_ylim(0, 105)
        ax.set_title(label, fontsize=10)
        ax.set_ylabel(ylabel)
        ax.grid(axis="y", alpha=0.3)
    _legend(fig, axes[0])
    fig.suptitle(title)
    return fig


def _empty_note(ax: Any, text: str) -> None:
    """Say in the middle of ``ax`` why it shows nothing (instead of a blank plot)."""
    ax.text(
        0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="0.4", fontsize=11
    )


def _time_figure(frame: Any, summary: Any) -> Any:
    import numpy as np

    facets = _facets(summary)
    strategies = list(dict.fromkeys(summary["strategy"]))
    evaders = list(dict.fromkeys(summary["evader"]))
    fig, axes = _grid(len(facets))
    width = 0.8 / max(1, len(strategies))
    for ax, (label, sel, _) in zip(axes, facets, strict=False):
        mask = np.ones(len(frame), dtype=bool)
        for k, v in sel.items():
            mask &= (frame[k] == v).to_numpy()
        sub = frame[mask & frame["captured"].fillna(False).astype(bool).to_numpy()]
        for j, s in enumerate(strategies):
            data, pos = [], []
            for i, e in enumerate(evaders):
                steps = sub.loc[(sub["strategy"] == s) & (sub["evader"] == e), "capture_step"]
                if len(steps):
                    data.append(steps.astype(float).to_numpy())
                    pos.append(i + (j - (len(strategies) - 1) / 2) * width)
            if data:
                colour = _COLOURS[j % len(_COLOURS)]
                ax.boxplot(
                    data,
                    positions=pos,
                    widths=width * 0.9,
                    patch_artist=True,
                    boxprops={"facecolor": colour, "alpha": 0.6},
                    medianprops={"color": "black"},
                    flierprops={"markersize": 2},
                    manage_ticks=False,
                )
            ax.plot([], [], color=_COLOURS[j % len(_COLOURS)], lw=6, alpha=0.6, label=s)
        if not len(sub):
            _empty_note(ax, "no captured episodes")
        ax.set_xticks(np.arange(len(evaders)), evaders, rotation=30, ha="right", fontsize=8)
        ax.set_title(label, fontsize=10)
        ax.set_ylabel("capture step (captured episodes)")
        ax.grid(axis="y", alpha=0.3)
    _legend(fig, axes[0])
    fig.suptitle("Capture-time distributions")
    return fig


# -- the report ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Report:
    """What :func:`write_report` wrote.

    Attributes
    ----------
    markdown, html : Path
        ``report.md`` and ``report.html``.
    figures : tuple of Path
        The PNG figures, next to them (linked from the Markdown, embedded in the HTML).
    summary : pandas.DataFrame
        The detailed table (:func:`summarize`).
    headline : pandas.DataFrame
        The headline table (:func:`headline`).
    headline_markdown : str
        The headline table as Markdown.
    bound_markdown : str
        The capture time vs lower bound table as Markdown; empty
        when the store has no bounds.
    viewers : tuple of Path
        The worst episodes' viewers, in ``viewers/`` next to the report (linked from it).
    """

    markdown: Path
    html: Path
    figures: tuple[Path, ...]
    summary: Any
    headline: Any
    headline_markdown: str
    bound_markdown: str = ""
    viewers: tuple[Path, ...] = ()

    @property
    def files(self) -> tuple[Path, ...]:
        """Every file written: the report, its figures and its viewers."""
        return (self.markdown, self.html, *self.figures, *self.viewers)


def _claim_sentences(head: Any) -> list[str]:
    out = []
    for metric, what in (("capture", "capture rate"), ("success", "success rate")):
        col = f"{metric} verdict"
        if col not in head.columns:
            continue
        verdicts = head[col].astype(str)
        n = len(verdicts)
        held = int((verdicts == "held").sum())
        partly = int(verdicts.str.startswith("held vs").sum())
        contra = int(verdicts.str.startswith("contradicted").sum())
        shown = n - held - partly - contra
        out.append(
            f"On the **{what}**, the claim held against every baseline in {held} of {n} "
            f"cells, against some baselines in {partly}, was not shown (no significant "
            f"difference) in {shown}, and was contradicted in {contra}."
        )
    return out


#: At most this many worst-episode viewers are written per report (one per cell, in table
#: order): each replays one episode.
MAX_VIEWERS = 48

_CELL_KEYS = ("strategy", "evader", "family", "n_pursuers", "speed_ratio", "norm")


def _worst_episodes(
    frame: Any, plan: Plan, target: Path, limit: int
) -> tuple[list[str], list[Path]]:
    """Replay each cell's worst episode and write its viewer; Markdown list items, files.

    The worst episode of a cell is the played one with the smallest hull margin if any lost
    the encirclement, else one not captured, else the one captured last. Episodes are
    replayed from their plan ids (same seeds, so the same game) and written with
    :func:`encircle.viz.viewer.write_viewer` into ``viewers/`` next to the report.
    """
    from encircle.cli.output import safe_name
    from encircle.evaders import make_evader
    from encircle.experiments.families import TEAM_FAMILIES
    from encircle.simulate import simulate
    from encircle.strategies import make_strategy
    from encircle.viz.viewer import write_viewer

    played = frame[frame["status"] == "played"]
    if played.empty:
        return [], []
    specs = {spec.id: spec for spec in plan.episodes()}
    keys = [k for k in _CELL_KEYS if k in played.columns]
    items: list[str] = []
    paths: list[Path] = []
    (target / "viewers").mkdir(exist_ok=True)
    for cell, rows in played.groupby(keys, sort=False):
        if len(items) >= limit:
            break
        lost = rows[rows["encirclement_kept"] == False]  # noqa: E712 - a pandas mask
        if len(lost):
            row = lost.loc[lost["min_hull_margin"].idxmin()]
            why = f"lost encirclement at step {_step(row['first_violation'])}"
            why += (
                f" (captured at step {_step(row['capture_step'])})"
                if bool(row["captured"])
                else f" (not captured in {_step(row['steps'])} steps)"
            )
        elif (~rows["captured"].astype(bool)).any():
            row = rows[~rows["captured"].astype(bool)].iloc[0]
            why = f"not captured in {_step(row['steps'])} steps"
        else:
            row = rows.loc[rows["capture_step"].idxmax()]
            why = f"captured last, at step {_step(row['capture_step'])}"
        spec = specs.get(str(row["id"]))
        if spec is None or spec.family in TEAM_FAMILIES:
            continue  # the viewer shows single-evader episodes (team games: viz.teams)
        sc = spec.scenario()
        episode = simulate(
            sc,
            make_strategy(spec.strategy, sc, **dict(spec.strategy_options)),
            make_evader(spec.evader, **dict(spec.evader_options)),
            seed=spec.seed,
        )
        name = safe_name(spec.id) + ".html"
        paths.append(write_viewer(episode, target / "viewers" / name, title=spec.id))
        label = " / ".join(str(v) for v in (cell if isinstance(cell, tuple) else (cell,)))
        items.append(f"[{label}](viewers/{name}): {why}")
    return items, paths


def _step(value: Any) -> str:
    """A stored step count as text (``?`` where the column is NULL)."""
    try:
        return str(int(value))
    except (TypeError, ValueError):
        return "?"


def write_report(
    results: str | Path,
    out_dir: str | Path | None = None,
    *,
    figures: bool = True,
    viewers: bool = True,
) -> Report:
    """Write the Markdown and HTML report of a results store, with its figures.

    Parameters
    ----------
    results : str or Path
        A results store (:class:`~encircle.experiments.store.ResultStore`).
    out_dir : str or Path, optional
        Directory for ``report.md``, ``report.html`` and the PNG figures (created);
        default: the store's path without suffix, plus ``-report``.
    figures : bool
        Draw the figures (capture rates, success rates, violation rates, capture-time
        distributions); without them the report holds the tables only.
    viewers : bool
        Replay each cell's worst episode (at most :data:`MAX_VIEWERS`) and link its
        interactive viewer page from the report (needs the plan recorded in the store).

    Returns
    -------
    Report

    Raises
    ------
    StoreError
        ``results`` is not a results store.
    ValidationError
        The store holds no episodes.
    """
    from encircle.viz import save_figure

    results = Path(results)
    target = Path(out_dir) if out_dir is not None else results.with_name(f"{results.stem}-report")
    with ResultStore(results, readonly=True) as store:
        frame = store.to_frame()
        meta = store.meta()
        plan = None
        if "plan_toml" in meta:
            try:
                plan = store.plan()
            except PlanError:  # e.g. a name no longer registered: report without it
                plan = None
    order: dict[str, Sequence[Any]] = {}
    if plan is not None:
        order = {k: v for k, v in plan.axes.to_dict().items()}
    summary = summarize(frame, order)
    head = headline(summary)
    strategies = list(dict.fromkeys(summary["strategy"]))
    target.mkdir(parents=True, exist_ok=True)

    written: list[Path] = []
    specs = (
        []
        if not figures
        else [
            (
                "capture_rate",
                _rate_figure(
                    summary, "capture", "capture rate (%)", "Capture rate with Wilson 95% intervals"
                ),
            ),
            (
                "success_rate",
                _rate_figure(
                    summary,
                    "success",
                    "captured, encirclement kept (%)",
                    "Problem 1 solved: capture with encirclement kept",
                ),
            ),
            (
                "violation_rate",
                _rate_figure(
                    summary,
                    "violation",
                    "encirclement lost (%)",
                    "Encirclement violations (played episodes)",
                ),
            ),
            ("capture_time", _time_figure(frame, summary)),
        ]
    )
    for stem, fig in specs:
        written += save_figure(fig, target / stem, formats=("png",), dpi=110)

    versions = ", ".join(sorted(frame["package_version"].unique()))
    doc = _Doc()
    title = f"encircle experiment report: {meta.get('plan', results.stem)}"
    doc.h(1, title)
    doc.p(
        f"Results store `{results.name}`: "
        + (
            f"{len(frame)} of the plan's {plan.size} episodes"
            if plan is not None and len(frame) < plan.size
            else f"{len(frame)} episodes"
        )
        + f" of plan `{meta.get('plan', '?')}` (encircle {versions}). "
        + (plan.description if plan is not None and plan.description else "")
    )
    doc.p(
        "Every number below is computed from the stored rows by "
        "`encircle.experiments.analysis`. Rates are percentages with Wilson 95% intervals."
    )
    doc.h(2, "Headline: the paper's claim")
    doc.p(
        "The paper claims that explicit consideration of the encirclement condition "
        '"significantly improves the chance of successful capture". Two readings: the '
        "**capture rate** (captured within max_steps) and the **success rate** (captured "
        "with the evader encircled at every step until capture: Problem 1 solved). A claim "
        f"column compares `{REFERENCE_STRATEGY}` with every other strategy by Newcombe's 95% "
        "interval of the difference: `held` (better than all), `held vs X` (better than "
        "some, worse than none), `not shown` (no significant difference), `contradicted` "
        "(worse than some)."
    )
    head_table = _headline_table(head, strategies)
    doc.table(head_table)
    for sentence in _claim_sentences(head):
        doc.p(sentence)
    doc.h(2, "Capture time")
    doc.p(
        "Median [90th percentile] of the capture step over captured episodes, per strategy "
        "(n: captured episodes)."
    )
    doc.table(_time_table(summary, strategies))
    bounds = _bound_table(summary)
    doc.h(2, "Capture time and the lower bound")
    if bounds is None:
        doc.p(
            "No episode of this store has a capture-time lower bound (a store written before "
            "schema `encircle.results/2`, or starts where the bound does not apply: several "
            "evaders, double-integrator pursuers, actuation noise)."
        )
    else:
        doc.p(
            "Per cell: capture and success rates (%), the median and worst capture step over "
            "captured episodes, the episodes not captured (those that could not start "
            "included), the median lower bound `T*` of the "
            "cell's starts (`encircle.capture_time_bound`: no strategy captures before it "
            "against the evader that plays its constant escape), and the median and worst of "
            "the per-episode ratios capture step / `T*` (captured episodes with `T* >= 1`). "
            "`T*` is the open-loop value of the start; an evader that plays something else "
            "can be caught sooner, so a ratio below 1 is the evader's shortfall."
        )
        doc.table(bounds)
    doc.h(2, "Results per strategy, evader and family")
    doc.p(
        "n: episodes; capture time in steps over captured episodes; success: captured with "
        "encirclement kept until capture; violation: played episodes that lost the "
        "encirclement; no-EGP: egp-tmpc found no encirclement guaranteed partition; not "
        "started: no EGP or an infeasible tube (counted as not captured); ctrl: median over "
        "episodes of the per-step controller time (median and p99 within an episode)."
    )
    doc.table(_detail_table(summary))
    if written:
        doc.h(2, "Figures")
        alts = ("capture rate", "success rate", "violation rate", "capture-time distributions")
        for path, alt in zip(written, alts, strict=True):
            doc.img(path, alt)
    viewer_files: list[Path] = []
    if viewers and plan is not None:
        items, viewer_files = _worst_episodes(frame, plan, target, MAX_VIEWERS)
        if items:
            doc.h(2, "Worst episode of each cell")
            doc.p(
                "Each link opens the interactive viewer (one self-contained HTML file) of the "
                "cell's worst episode, replayed from its seeds: the smallest hull margin among "
                "episodes that lost the encirclement, else one not captured, else the last "
                f"capture (at most {MAX_VIEWERS} cells)."
            )
            doc.ul(items)
    if "plan_toml" in meta:
        doc.h(2, "Plan")
        doc.p("The last plan run into the store, as recorded in it:")
        doc.pre(meta["plan_toml"], "toml")

    md_path = target / "report.md"
    html_path = target / "report.html"
    md_path.write_text(doc.markdown(), encoding="utf-8")
    html_path.write_text(doc.html(title), encoding="utf-8")
    return Report(
        markdown=md_path,
        html=html_path,
        figures=tuple(written),
        summary=summary,
        headline=head,
        headline_markdown=_md_table(head_table),
        bound_markdown=_md_table(bounds) if bounds is not None else "",
        viewers=tuple(viewer_files),
    )
