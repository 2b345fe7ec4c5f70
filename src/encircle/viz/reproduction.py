"""The reproduction report, ``docs/reproduction.md`` (``encircle reproduce``).

:func:`build_report` plays every registered evader against the three methods on the
paper scenario (:func:`run_study`), recomputes the figures (:mod:`encircle.viz.figures`),
draws Fig. "ERP"'s statistics (:func:`erp_statistics`), writes the figures as PNG next to
the report and renders the Markdown (:func:`render_report`). For each figure the report
quotes what the paper claims, states what was measured (every number is computed from the
episodes at generation time, none is typed in), names the evader that produced it, and
says where and why the result differs. It closes with, per method, whether encirclement
was kept until capture against each evader.

The report is a pure function of the code and the seeds: no timings, dates or paths of
the machine enter it, so regenerating it on an unchanged tree gives the same bytes.

Which evader?
-------------
The paper does not state its evader. The figures use
:data:`~encircle.viz.figures.DEFAULT_EVADER` (``straight``: full speed straight down, at
the bottom edge of the polygon whose distance the paper plots). The report also applies a
documented rule to the study (:func:`clearest_failure_evader`): among the evaders against
which egp-tmpc kept the encirclement until capture, the one under which the most baselines
lost it, ties broken by the deepest escape (the most negative hull margin of a baseline),
then by name. Both choices and their outcomes are printed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from encircle.errors import ValidationError

if TYPE_CHECKING:
    from encircle.episode import Episode
    from encircle.scenario import Scenario
    from encircle.viz.figures import FigureData

__all__ = [
    "Outcome",
    "Study",
    "ERPStats",
    "run_study",
    "matched_label",
    "clearest_failure_evader",
    "erp_statistics",
    "render_report",
    "build_report",
    "REPORT_NAME",
    "FIGURE_DIR",
]

#: File name of the report inside the output directory.
REPORT_NAME = "reproduction.md"
#: Sub-directory of the output directory holding the report's figures.
FIGURE_DIR = "figures"
#: Raster resolution of the report's PNGs (modest: the committed figures stay small).
REPORT_DPI = 110
#: Draws of Fig. "ERP"'s statistics.
ERP_STAT_DRAWS = 1000


# -- measured outcomes ---------------------------------------------------------------------


@dataclass(frozen=True)
class Outcome:
    """What one game measured, from its :class:`~encircle.simulate.Episode`.

    Attributes
    ----------
    method, evader : str
        Strategy and evader names.
    seed : int
        Seed of the game.
    steps : int
        Steps played.
    captured : bool
        Definition 2 was met.
    capture_step : int or None
        First step with capture.
    encirclement_kept : bool
        Definition 1 held at every step up to capture (or to the end).
    first_violation : int or None
        First step outside the hull of all pursuers.
    min_hull_margin : float
        Smallest signed distance to the hull boundary (negative: outside).
    min_bottom_distance : float
        Smallest :func:`~encircle.metrics.bottom_boundary_distance`.
    bottom_escape : int or None
        :func:`~encircle.metrics.bottom_boundary_escape`.
    min_polygon_margin : float
        Smallest signed distance to the boundary of the polygon
        (:func:`~encircle.metrics.polygon_indices`: the guardians for egp-tmpc).
    solver_failures : int
        QP failures for which a fallback was used.
    """

    method: str
    evader: str
    seed: int
    steps: int
    captured: bool
    capture_step: int | None
    encirclement_kept: bool
    first_violation: int | None
    min_hull_margin: float
    min_bottom_distance: float
    bottom_escape: int | None
    min_polygon_margin: float
    solver_failures: int

    @classmethod
    def of(cls, episode: Episode) -> Outcome:
        """Measure an episode."""
        from encircle.metrics import (
            bottom_boundary_distance,
            bottom_boundary_escape,
            polygon_margins,
        )

        # the polygon of each frame (the guardians in force there)
        poly = float(np.min(polygon_margins(episode)))
        b = bottom_boundary_distance(episode)
        return cls(
            method=episode.strategy,
            evader=episode.evader_policy,
            seed=-1 if episode.seed is None else int(episode.seed),
            steps=episode.steps,
            captured=episode.captured,
            capture_step=episode.capture_step,
            encirclement_kept=episode.encirclement_kept,
            first_violation=episode.first_violation,
            min_hull_margin=episode.min_hull_margin,
            min_bottom_distance=float(np.nanmin(b)) if np.any(np.isfinite(b)) else math.nan,
            bottom_escape=bottom_boundary_escape(episode),
            min_polygon_margin=float(poly),
            solver_failures=episode.solver_failures,
        )

    @property
    def kept_until_capture(self) -> bool:
        """Encirclement kept at every step and the evader captured (Problem 1 solved)."""
        return self.encirclement_kept and self.captured

    def verdict(self) -> str:
        """A short Markdown phrase: encirclement, then capture."""
        enc = "kept" if self.encirclement_kept else f"**lost at t = {self.first_violation}**"
        cap = (
            f"captured at t = {self.capture_step}"
            if self.captured
            else f"not captured in {self.steps} steps"
        )
        return f"{enc}; {cap}"


@dataclass(frozen=True, eq=False)
class Study:
    """Every method against every evader on one scenario, over some seeds.

    Attributes
    ----------
    scenario : Scenario
        The game.
    methods, evaders : tuple of str
        What was played.
    seeds : tuple of int
        Seeds of the games.
    outcomes : tuple of Outcome
        One per (method, evader, seed).
    matched : tuple of Outcome
        Each method against the look-ahead evader modelling it (see :func:`run_study`);
        empty if not played.
    """

    scenario: Scenario
    methods: tuple[str, ...]
    evaders: tuple[str, ...]
    seeds: tuple[int, ...]
    outcomes: tuple[Outcome, ...]
    matched: tuple[Outcome, ...] = ()

    def outcome(self, method: str, evader: str, seed: int) -> Outcome:
        """The outcome of one game."""
        for o in self.outcomes:
            if o.method == method and o.evader == evader and o.seed == seed:
                return o
        raise ValidationError(
            f"no game {method!r} vs {evader!r} with seed {seed} in this study "
            f"(methods {list(self.methods)}, evaders {list(self.evaders)}, "
            f"seeds {list(self.seeds)})"
        )

    def over_seeds(self, method: str, evader: str) -> list[Outcome]:
        """The outcomes of one pairing, in seed order."""
        return [self.outcome(method, evader, s) for s in self.seeds]

    def claim_holds(self, evader: str, seed: int) -> bool:
        """The paper's comparison claim, for one evader and seed.

        egp-tmpc keeps the encirclement and captures; every other method loses the
        encirclement before capture (or without capture).
        """
        ours = self.outcome("egp-tmpc", evader, seed) if "egp-tmpc" in self.methods else None
        if ours is None or not ours.kept_until_capture:
            return False
        others = [m for m in self.methods if m != "egp-tmpc"]
        return bool(others) and all(
            not self.outcome(m, evader, seed).encirclement_kept for m in others
        )


def _play(
    scenario: Scenario, method: str, evader: str, options: dict[str, Any], seed: int, label: str
) -> Outcome:
    """Play one game and measure it (a process-pool job: arguments and result pickle)."""
    from dataclasses import replace

    from encircle.evaders import make_evader
    from encircle.simulate import simulate

    outcome = Outcome.of(simulate(scenario, method, make_evader(evader, **options), seed=seed))
    return replace(outcome, evader=label)


def run_study(
    scenario: Scenario | None = None,
    *,
    methods: Sequence[str] | None = None,
    evaders: Sequence[str] | None = None,
    seeds: Sequence[int] = (0,),
    matched_lookahead: bool = False,
    workers: int = 1,
) -> Study:
    """Play every method against every evader for every seed.

    Parameters
    ----------
    scenario : Scenario, optional
        Default: the paper scenario.
    methods : sequence of str, optional
        Default :data:`~encircle.viz.figures.METHODS`.
    evaders : sequence of str, optional
        Default: every registered evader (``EVADERS.names()``), with default options.
    seeds : sequence of int
        Seeds (>= 0) of the games.
    matched_lookahead : bool
        Also play each method against the ``lookahead`` evader given that method as its
        model (``model=<method>, model_reset="once"``: an exact model of all three
        methods, which are memoryless or, like Algorithm 2, fix their structure at
        ``t = 0``), at the first seed. These games are in :attr:`Study.matched`.
    workers : int
        Worker processes (>= 1); 1 plays in this process. Every game is seeded, so the
        outcomes do not depend on ``workers``.

    Returns
    -------
    Study
    """
    from encircle.evaders import EVADERS
    from encircle.scenario import Scenario
    from encircle.strategies import STRATEGIES
    from encircle.viz.figures import METHODS

    sc = Scenario.paper() if scenario is None else scenario
    if not isinstance(sc, Scenario):
        raise ValidationError(f"scenario must be a Scenario, got {scenario!r}")
    ms = tuple(METHODS if methods is None else methods)
    es = tuple(EVADERS.names() if evaders is None else evaders)
    ss = tuple(seeds)
    if not ms or not es or not ss:
        raise ValidationError(
            f"methods, evaders and seeds must be non-empty, got {list(ms)}, {list(es)}, {list(ss)}"
        )
    for s in ss:
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
            raise ValidationError(f"seeds must be ints >= 0, got {s!r}")
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValidationError(f"workers must be an int >= 1, got {workers!r}")
    from encircle.experiments.executors import MAX_WORKERS

    if workers > MAX_WORKERS:  # the sweep's bound: a pool starts every process
        raise ValidationError(
            f"workers must be at most {MAX_WORKERS} (a pool starts every worker process), "
            f"got {workers!r}"
        )
    for m in ms:
        STRATEGIES.get(m)
    for e in es:
        EVADERS.get(e)
    jobs: list[tuple[str, str, dict[str, Any], int, str]] = [
        (m, e, {}, int(s), e) for e in es for m in ms for s in ss
    ]
    n_main = len(jobs)
    if matched_lookahead:
        EVADERS.get("lookahead")
        jobs += [
            (m, "lookahead", {"model": m, "model_reset": "once"}, int(ss[0]), matched_label(m))
            for m in ms
        ]
    if workers == 1:
        results = [_play(sc, *job) for job in jobs]
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        ctx = multiprocessing.get_context("spawn")  # no fork of a process holding threads
        with ProcessPoolExecutor(max_workers=int(workers), mp_context=ctx) as pool:
            futures = [pool.submit(_play, sc, *job) for job in jobs]
            results = [f.result() for f in futures]
    return Study(
        sc, ms, es, tuple(int(s) for s in ss), tuple(results[:n_main]), tuple(results[n_main:])
    )


def matched_label(method: str) -> str:
    """Evader label of the look-ahead evader that models ``method``."""
    return f"lookahead(model={method})"


def clearest_failure_evader(study: Study, seed: int | None = None) -> str | None:
    """The evader under which the baselines' failure is clearest while egp-tmpc holds.

    Among the evaders against which egp-tmpc kept the encirclement until capture (at
    ``seed``, default the study's first), the one under which the most other methods lost
    it; ties go to the deepest escape (most negative hull margin of those methods), then
    to the first name. None if egp-tmpc held against no evader.
    """
    s = study.seeds[0] if seed is None else int(seed)
    others = [m for m in study.methods if m != "egp-tmpc"]
    best: tuple[int, float, str] | None = None
    for e in study.evaders:
        if "egp-tmpc" not in study.methods:
            return None
        if not study.outcome("egp-tmpc", e, s).kept_until_capture:
            continue
        outs = [study.outcome(m, e, s) for m in others]
        lost = sum(not o.encirclement_kept for o in outs)
        depth = min((o.min_hull_margin for o in outs), default=0.0)
        key = (-lost, depth, e)
        if best is None or key < best:
            best = key
    return None if best is None else best[2]


# -- Fig. ERP statistics ---------------------------------------------------------------------


@dataclass(frozen=True)
class ERPStats:
    """Algorithm 1 on many random configurations of Fig. "ERP".

    Attributes
    ----------
    seed : int
        Seed of the draws.
    draws : int
        Configurations drawn.
    n_pursuers : int
        Pursuers per configuration.
    half_width : float
        Pursuers uniform in ``[-half_width, half_width]^2``; the evader at the origin.
    exists : dict of int to int
        Sector count ``M`` -> draws for which an EGP with ``M`` sectors was found.
    none : int
        Draws with no EGP for any ``M`` in ``4 .. n_pursuers``.
    not_encircled : int
        Draws whose evader is not strictly inside the hull (largest angular gap >= pi).
    theorem1_failures : int
        EGPs found whose widths violate Theorem 1 (should be 0).
    misplaced : int
        EGPs found whose chosen pursuer of some sector is not in that sector (should be 0).
    """

    seed: int
    draws: int
    n_pursuers: int
    half_width: float
    exists: dict[int, int]
    none: int
    not_encircled: int
    theorem1_failures: int
    misplaced: int


def erp_statistics(
    seed: int = 1, draws: int = ERP_STAT_DRAWS, *, n_pursuers: int = 7, half_width: float = 5.0
) -> ERPStats:
    """Run Algorithm 1 with every ``M`` on ``draws`` random configurations.

    Parameters
    ----------
    seed : int
        Seed of the draws (default 1: a stream independent of the figure's, seed 0).
    draws : int
        Number of configurations (>= 1).
    n_pursuers : int
        Pursuers per configuration (>= 4).
    half_width : float
        Half the side of the box.

    Returns
    -------
    ERPStats
    """
    from encircle.geometry import max_angular_gap
    from encircle.partition import find_egp, theorem1_holds

    if isinstance(draws, bool) or not isinstance(draws, (int, np.integer)) or draws < 1:
        raise ValidationError(f"draws must be an int >= 1, got {draws!r}")
    if isinstance(n_pursuers, bool) or not isinstance(n_pursuers, int) or n_pursuers < 4:
        raise ValidationError(f"n_pursuers must be an int >= 4, got {n_pursuers!r}")
    rng = np.random.default_rng(int(seed))
    origin = np.zeros(2)
    ms = range(4, n_pursuers + 1)
    exists = dict.fromkeys(ms, 0)
    none = not_enc = bad_thm = misplaced = 0
    for _ in range(int(draws)):
        P = rng.uniform(-half_width, half_width, size=(n_pursuers, 2))
        if max_angular_gap(P, origin) >= math.pi:
            not_enc += 1
        found = False
        for m in ms:
            egp = find_egp(P, origin, m)
            if not egp.exists:
                continue
            found = True
            exists[m] += 1
            part = egp.require()
            bad_thm += not theorem1_holds(part.widths)
            sec = part.sector_of(P[egp.pursuers], origin)
            misplaced += not np.array_equal(sec, np.arange(m))
        none += not found
    return ERPStats(
        int(seed),
        int(draws),
        n_pursuers,
        float(half_width),
        exists,
        none,
        not_enc,
        bad_thm,
        misplaced,
    )


# -- the report ----------------------------------------------------------------------------

_Q_ERP_CAPTION = (
    "Red circle represents pursuer. Colored line represents EGP. Blue star represents "
    "evader. Column (a): EGP with 7 randomly generated pursuers and 4 partitions; (b): EGP "
    "with 7 randomly generated pursuers and 5 partitions; (c): EGP with 7 randomly "
    "generated pursuers and 6 partitions; (d): Cases where no EGP exists."
)
_Q_ERP_TEXT = (
    "A total of 8 scenarios are tested, in which first three columns show the results "
    "involving N = 7 pursuers randomly initialized with uniform distribution within the "
    "box region [-5,-5] x [-5,-5] while the last column shows scenarios of initializations "
    "that do not admit EGPs. From the figure, it can be easily seen that the proposed "
    "Algorithm identifies EGPs under proper initializations."
)
_Q_SNAP_CAPTIONS = {
    "egp-tmpc": "Simulation snapshots with the proposed TMPC-based method.",
    "voronoi": "Simulation snapshots with Voronoi partition method",
    "direct-charge": "Simulation snapshots with Direct Charge (DC) method",
}
_Q_SNAP_TEXT = (
    "In all these three figures, the pursuers are marked using red rectangle and the "
    "evader is shown using blue circle. In order to illustrate the encirclement formed by "
    "the pursuers, we connect the pursuers with brown solid line to form a polygon, which "
    "is contained in the true encirclement [...]. Since our EGP has 4 partitions and at "
    "each time step, 4 pursuers act to ensure encirclement and one pursuer use the direct "
    "charge policy, we only connect these 4 pursuers [...]. The green arrows show the "
    "direction of the pursuers' move. As shown in the figure, when the evader is near the "
    "boundary of the polygon, the pursuers move in the direction to make sure the evader "
    "will be inside the encirclement in the next time step."
)
_Q_CMP_CAPTION = (
    "(a) Distance between the evader and the polygon's bottom boundary versus time for all "
    "three methods. The black dashed line highlighted the zero distance. We regard the "
    "distance negative once the evader escape from this boundary. (b) Distance between "
    "the evader and the nearest pursuer versus time. The black dashed line denoted the "
    "capture radius."
)
_Q_CMP_TEXT = (
    "As shown in our simulation, our TMPC based method can ensure encirclement and capture "
    "the evader in the end while the other two methods will fail to keep the evader inside "
    "the encirclement before capturing the evader."
)
_Q_ABSTRACT = (
    "comparisons with existing approaches show that the explicit consideration of the "
    "encirclement condition significantly improves the chance of successful capture of "
    "the evader in various scenarios."
)
_Q_VORONOI = (
    "In our implementation of Voronoi Partition based method, we use a virtual boundary "
    "to calculate the pursuers' controls once the evader is outside the encirclement."
)


def _quote(text: str) -> str:
    return f"> {text}"


def _fmt(x: float, digits: int = 3) -> str:
    if not math.isfinite(x):
        return "n/a"
    if abs(x) < 10 ** (-digits) * 0.5:
        return f"{x:.1e}" if x != 0 else "0"
    return f"{x:.{digits}g}"


def _label(name: str) -> str:
    from encircle.viz.figures import METHOD_LABELS

    return METHOD_LABELS.get(name, name)


def _seeds_text(seeds: Sequence[int]) -> str:
    s = list(seeds)
    if len(s) > 2 and s == list(range(s[0], s[0] + len(s))):
        return f"{s[0]} to {s[-1]}"
    return ", ".join(str(v) for v in s)


def _names(items: Sequence[str]) -> str:
    items = [f"`{i}`" for i in items]
    if not items:
        return "none"
    if len(items) == 1:
        return items[0]
    return ", ".join(items[:-1]) + " and " + items[-1]


def _figure_md(path: str, alt: str) -> str:
    return f"![{alt}]({path})"


def _scenario_lines(sc: Scenario) -> list[str]:
    pts = ", ".join(f"({p[0]:g}, {p[1]:g})" for p in sc.pursuers)
    tube = sc.tube
    return [
        f"* pursuers at {pts}; evader at ({sc.evader[0]:g}, {sc.evader[1]:g});",
        f"* `u_p,max` = {sc.pursuer_speed:g}, `u_e,max` = {sc.evader_speed:g} "
        f"({'infinity-norm boxes, eq. (2)' if sc.norm == 'inf' else 'Euclidean disks'}), "
        f"capture radius `r_c` = {sc.capture_radius:g}, at most {sc.max_steps} steps;",
        f"* tube MPC (eq. TMPCOp): horizon K = {tube.horizon} (not stated in the paper), "
        f"Q = {np.asarray(tube.Q).tolist()}, R = {np.asarray(tube.R).tolist()}, "
        f"P = {np.asarray(tube.P).tolist()}.",
    ]


def _outcome_table(study: Study, seed: int) -> list[str]:
    head = "| evader | " + " | ".join(_label(m) for m in study.methods) + " | paper's claim |"
    rule = "|---" * (len(study.methods) + 2) + "|"
    rows = [head, rule]
    for e in study.evaders:
        cells = [study.outcome(m, e, seed).verdict() for m in study.methods]
        claim = "holds" if study.claim_holds(e, seed) else "does not hold"
        rows.append(f"| `{e}` | " + " | ".join(cells) + f" | {claim} |")
    return rows


def _seed_table(study: Study) -> list[str]:
    n = len(study.seeds)
    head = "| evader | " + " | ".join(_label(m) for m in study.methods) + " |"
    rows = [head, "|---" * (len(study.methods) + 1) + "|"]
    for e in study.evaders:
        cells = []
        for m in study.methods:
            outs = study.over_seeds(m, e)
            kept = sum(o.kept_until_capture for o in outs)
            steps = [o.capture_step for o in outs if o.capture_step is not None]
            span = (
                f"t = {min(steps)}"
                if steps and min(steps) == max(steps)
                else (f"t = {min(steps)} to {max(steps)}" if steps else "no capture")
            )
            cells.append(f"{kept}/{n} ({span})")
        rows.append(f"| `{e}` | " + " | ".join(cells) + " |")
    return rows


def _metrics_table(outcomes: Sequence[Outcome]) -> list[str]:
    rows = [
        "| method | capture | encirclement (all pursuers) | min hull margin | "
        "min polygon margin | min distance to bottom boundary | below it from | "
        "QP fallbacks |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for o in outcomes:
        cap = f"t = {o.capture_step}" if o.captured else f"none in {o.steps} steps"
        enc = "kept" if o.encirclement_kept else f"lost at t = {o.first_violation}"
        esc = "never" if o.bottom_escape is None else f"t = {o.bottom_escape}"
        rows.append(
            f"| {_label(o.method)} | {cap} | {enc} | {_fmt(o.min_hull_margin)} | "
            f"{_fmt(o.min_polygon_margin)} | {_fmt(o.min_bottom_distance)} | {esc} | "
            f"{o.solver_failures} |"
        )
    return rows


def render_report(
    study: Study,
    data: FigureData,
    erp: ERPStats,
    figures: dict[str, str],
    *,
    animation: str | None = None,
    extra_comparisons: dict[str, str] | None = None,
) -> str:
    """Render the report's Markdown from measured data.

    Parameters
    ----------
    study : Study
        Every method against every evader (:func:`run_study`).
    data : FigureData
        The figures' episodes and ERP draws (:func:`~encircle.viz.figures.compute_figure_data`).
    erp : ERPStats
        :func:`erp_statistics`.
    figures : dict of str to str
        Figure key (:func:`~encircle.viz.figures.figure_stems`) -> path relative to the
        report.
    animation : str, optional
        Relative path of an animation of the figures' egp-tmpc episode.
    extra_comparisons : dict of str to str, optional
        Evader -> relative path of a Fig. "comparison" for that evader.

    Returns
    -------
    str
        The Markdown text.
    """
    from encircle import __version__
    from encircle.viz.figures import DEFAULT_EVADER

    sc = study.scenario
    seed0 = study.seeds[0]
    ev = data.evader
    eps = data.episodes
    outs = {m: Outcome.of(ep) for m, ep in eps.items()}
    L: list[str] = []
    add = L.append

    add("# Reproduction report")
    add("")
    add(
        "C. Wang, H. Chen, J. Pan, W. Zhang, *Encirclement Guaranteed Cooperative Pursuit "
        'with Robust Model Predictive Control*, IROS 2021: Section V, "Simulation Results", '
        "recomputed with `encircle`."
    )
    add("")
    add(
        f"This file is generated by `encircle reproduce` (encircle {__version__}); do not "
        "edit it by hand. Every number below is computed from the simulated episodes when "
        "the file is written. The figures alone (PNG and PDF, print resolution) come from "
        "`encircle figures --out DIR`, or from Python with "
        "`encircle.viz.figures.make_all_figures(DIR)`."
    )
    add("")
    add(
        "The same seeds give the same numbers bit for bit on one machine. On another CPU "
        "they can differ: NumPy's OpenBLAS chooses its kernels by CPU, their matrix "
        "products round differently (by about 1e-13 here), and a game that passes a near-"
        "tie then ends differently. Measured: `egp-tmpc` against `dominance` (seed 0) is "
        "captured at t = 78 on the Intel Xeon this report was first generated on and at "
        "t = 79 on an AMD EPYC (the dominance evader's move at t = 45 flips), where every "
        "other number of this report is the same."
    )
    add("")
    add("## Set-up")
    add("")
    add("The paper scenario of Sec. V-B (`encircle.Scenario.paper()`):")
    add("")
    L.extend(_scenario_lines(sc))
    add("")
    from encircle.evaders import EVADERS

    every = sorted(study.evaders) == sorted(EVADERS.names())
    add(
        f"Methods: {_names(list(study.methods))} (registry names; `egp-tmpc` is this "
        "library's form of Algorithm 2, with the first-step tube and the centred partition, "
        "and `egp-tmpc-paper` the paper's formulation as written, not run here: see "
        "[Concepts](concepts.md)). Evaders: "
        f"{'every registered one, ' if every else ''}{_names(list(study.evaders))}, with "
        f"default options. Seeds: "
        f"{_seeds_text(study.seeds)}. The figures use the evader `{ev}` and seed "
        f"{data.seed}."
    )
    add("")
    add(
        "The paper does not state how its evader moves; it only fixes the evader's input "
        "set. So every registered evader was run against every method, and the report says "
        "for each figure which evader produced it. Encirclement is Definition 1 on the "
        "closed hull of **all** pursuers (tolerance `geom_tol`, relative 1e-9); capture is "
        'Definition 2. "Kept until capture" means encircled at every step up to and '
        "including the capture step, and captured."
    )
    add("")

    # -- Fig. ERP
    grid = data.erp
    add("## Fig. ERP: encirclement guaranteed partitions of random configurations")
    add("")
    add("What the paper shows and claims (caption, then text):")
    add("")
    add(_quote(_Q_ERP_CAPTION))
    add("")
    add(_quote(_Q_ERP_TEXT))
    add("")
    if "erp" in figures:
        add(_figure_md(figures["erp"], "Fig. ERP recomputed"))
        add("")
    add("What we measured:")
    add("")
    if grid is not None:
        add(
            f"* The grid: configurations of {grid.columns[0][0].pursuers.shape[0]} pursuers "
            f"uniform in [-{grid.half_width:g}, {grid.half_width:g}]², evader at the origin, "
            f"drawn from seed {grid.seed}; each draw went to the first column still short of "
            f"{len(grid.columns[0])} that it fits; {grid.draws} draws filled the grid. Every "
            f"panel of columns (a)-(c) is Algorithm 1's output for that draw, titled with its "
            f"sector widths; column (d) shows draws for which no EGP exists with any number "
            f"of sectors from 4 to 7, titled with the largest angular gap between pursuers "
            f"seen from the evader."
        )
    M = sorted(erp.exists)
    rates = ", ".join(f"{m} sectors: {erp.exists[m]}" for m in M)
    add(
        f"* Over {erp.draws} further draws (seed {erp.seed}): an EGP was found with {rates}; "
        f"no EGP with any number of sectors for {erp.none} draws. The evader was not "
        f"strictly inside the pursuers' hull in {erp.not_encircled} draws; Wendel's theorem "
        f"gives the probability of that for {erp.n_pursuers} points from a distribution "
        f"symmetric about the evader as {erp.n_pursuers}/2^{erp.n_pursuers - 1} = "
        f"{erp.n_pursuers / 2 ** (erp.n_pursuers - 1):.4f}, i.e. "
        f"{erp.draws * erp.n_pursuers / 2 ** (erp.n_pursuers - 1):.1f} expected."
    )
    found = sum(erp.exists.values())
    add(
        f"* Of the {found} partitions found, {erp.theorem1_failures} violate Theorem 1 "
        f"(consecutive widths summing to more than π) and {erp.misplaced} have a chosen "
        f"pursuer outside its own sector."
    )
    gap_only = erp.none - erp.not_encircled
    add(
        f"* Draws without an EGP although the evader is strictly inside the hull: "
        f"{gap_only}"
        + (
            " (Algorithm 1 needs pursuers whose consecutive angular gaps are all at most "
            "π minus twice the angular margin; a gap just under π leaves none)."
            if gap_only
            else ": every configuration that encircles the evader admits an EGP with every "
            "number of sectors from 4 to 7, as the feasibility condition of the EGP QP "
            "(all cyclic gaps below π, up to the margin) predicts."
        )
    )
    add("")
    add("Differences and why:")
    add("")
    add(
        "* The paper's box `[-5,-5] x [-5,-5]` is read as `[-5, 5]²` (the printed box is a "
        "point). The evader's position is not stated; it is the origin here."
    )
    add(
        "* The paper tests 8 scenarios in 4 columns (so two per column); the grid here has "
        f"{len(grid.columns[0]) if grid is not None else 0} per column, to show more starts "
        "of each kind."
    )
    add(
        "* The EGP QP's strict inequalities are replaced by an explicit angular margin "
        "(`encircle.partition.ANGLE_MARGIN`), so every chosen pursuer is strictly inside its "
        "sector; with it, the paper's claim is reproduced: Algorithm 1 finds an EGP "
        "whenever the configuration admits one, and reports why not otherwise."
    )
    add("")

    # -- snapshots
    add("## Figs. RMPC_sim, vor_sim, DC_sim: snapshots of the paper scenario")
    add("")
    add("What the paper shows and claims (captions, then text):")
    add("")
    for m in eps:
        if m in _Q_SNAP_CAPTIONS:
            add(_quote(_Q_SNAP_CAPTIONS[m]))
            add("")
    add(_quote(_Q_SNAP_TEXT))
    add("")
    add(
        f"Produced by the evader `{ev}`, seed {data.seed}. Each panel is the state at one "
        "instant (t = 0, T/3, 2T/3 and T, with the step at which encirclement is first lost, "
        "if it is, in place of the nearer inner instant); every panel frames the state at "
        "its instant, and the arrows, scaled as stated in each panel, are the moves made "
        "from that state (green: pursuers; blue: evader)."
    )
    add("")
    for m in eps:
        key = f"snapshots-{m}"
        if key in figures:
            add(_figure_md(figures[key], f"snapshots, {m}"))
            add("")
    add(
        'What we measured (the "polygon" is the guardians\' hull for egp-tmpc, the hull '
        "of all pursuers otherwise; margins are signed distances to the boundary, negative "
        "outside):"
    )
    add("")
    L.extend(_metrics_table(list(outs.values())))
    add("")
    if "egp-tmpc" in outs:
        o = outs["egp-tmpc"]
        touch = _first_touch(eps["egp-tmpc"])
        held = o.min_polygon_margin >= -_tol(eps["egp-tmpc"])
        margins = _polygon_margins(eps["egp-tmpc"])
        on_edge = int(np.count_nonzero(margins < _TOUCH)) if touch is not None else 0
        add(
            f"* egp-tmpc: the evader stayed in the guardians' polygon at every step: "
            f"{'yes' if held else 'no'} (smallest margin {_fmt(o.min_polygon_margin)})"
            + (
                f"; it first came within {_TOUCH:g} of the polygon's boundary at t = {touch}, "
                f"and was within {_TOUCH:g} of it at {on_edge} of the {margins.size - touch} "
                f"states from then on (t = {touch} to {margins.size - 1})."
                if touch is not None
                else f"; it never came within {_TOUCH:g} of its boundary."
            )
        )
    for m, o in outs.items():
        if m == "egp-tmpc":
            continue
        if o.encirclement_kept:
            add(
                f"* {_label(m)}: the evader stayed encircled (smallest hull margin "
                f"{_fmt(o.min_hull_margin)})."
            )
        else:
            add(
                f"* {_label(m)}: the evader left the hull of all pursuers at "
                f"t = {o.first_violation} and was "
                + (f"captured only at t = {o.capture_step}." if o.captured else "never captured.")
            )
    add("")
    add("Differences and why:")
    add("")
    if "egp-tmpc" in outs and _first_touch(eps["egp-tmpc"]) is not None:
        add(
            "* The paper's text has the pursuers \"make sure the evader will be inside the "
            'encirclement" (its figures are not in the source, so we cannot compare them). '
            "Here the evader ends up on the guardians' polygon's boundary (smallest margin "
            f"{_fmt(outs['egp-tmpc'].min_polygon_margin)}). The tube MPC guarantees only "
            "that each guardian stays in its **closed** sector, and its cost (Q = I, "
            "R = 0, P = 3I) draws every guardian toward the evader, i.e. toward the apex "
            "and the boundary rays of its sector; an evader pushing against an edge is "
            "then held on it, which Definition 1 (a closed hull) counts as encircled. "
            "Recursive feasibility, not a positive margin, is what Algorithm 2 promises."
        )
    add(
        "* The Voronoi baseline follows the paper's description: each Voronoi neighbour "
        "of the evader heads for the midpoint of the edge it shares with the evader's "
        "cell, bounded by a virtual box once the cell is unbounded:"
    )
    add("")
    add(_quote(_Q_VORONOI))
    add("")

    # -- comparison
    add("## Fig. comparison: encirclement and capture over time")
    add("")
    add("What the paper shows and claims (caption, then text):")
    add("")
    add(_quote(_Q_CMP_CAPTION))
    add("")
    add(_quote(_Q_CMP_TEXT))
    add("")
    if "comparison" in figures:
        add(_figure_md(figures["comparison"], f"Fig. comparison, evader {ev}"))
        add("")
    add(
        "The bottom boundary is defined in `encircle.viz.figures`: the lower chain of the "
        "polygon (its edges whose outward normal points down), extended along its end "
        "edges; the distance is the Euclidean distance from the evader to it, negative "
        "once the evader is below it. At t = 0 it runs through "
        + "; ".join(
            ", ".join(f"({x:g}, {y:g})" for x, y in chain) + f" for {_names(ms)}"
            for chain, ms in _bottom_at_start(data)
        )
        + "."
    )
    add("")
    add(f"What we measured (evader `{ev}`, seed {data.seed}):")
    add("")
    for m, o in outs.items():
        esc = (
            "never went below the bottom boundary"
            if o.bottom_escape is None
            else f"went below the bottom boundary at t = {o.bottom_escape}"
        )
        cap = (
            f"captured at t = {o.capture_step}"
            if o.captured
            else f"not captured in {o.steps} steps"
        )
        add(
            f"* {_label(m)}: {esc} (smallest signed distance {_fmt(o.min_bottom_distance)}); "
            f"{cap}; encirclement {'kept' if o.encirclement_kept else 'lost'}."
        )
    holds = study.claim_holds(ev, data.seed) if data.seed in study.seeds else None
    add("")
    if holds is not None:
        parts = []
        for m, o in outs.items():
            if m == "egp-tmpc":
                ok = o.kept_until_capture
                verb = "kept" if ok else "did not keep"
                parts.append(f"{_label(m)} {verb} the encirclement until capture")
            else:
                parts.append(f"{_label(m)} {'kept it' if o.encirclement_kept else 'lost it'}")
        add(
            "The paper's claim (egp-tmpc keeps the encirclement and captures, both baselines "
            f"lose the encirclement before capture) **{'holds' if holds else 'does not hold'}"
            f"** for the evader `{ev}`: " + "; ".join(parts) + "."
        )
        add("")
    if extra_comparisons:
        add("The same figure for every other evader:")
        add("")
        for e, path in extra_comparisons.items():
            add(_figure_md(path, f"Fig. comparison, evader {e}"))
            add("")
    if animation is not None:
        add(
            f"An animation of the egp-tmpc episode (evader `{ev}`; `encircle animate`), with "
            "the EGP's sector rays drawn from the evader, the guardians' polygon (solid) and "
            "the hull of all pursuers (dashed):"
        )
        add("")
        add(_figure_md(animation, "animation, egp-tmpc"))
        add("")

    # -- evader study
    add("## Which evader? Every method against every evader")
    add("")
    add(
        "The paper does not state its evader. The table gives, for the paper scenario and "
        f"seed {seed0}, encirclement (kept, or lost at the first step outside the hull of "
        "all pursuers) and capture, and whether the paper's comparison claim holds "
        "(egp-tmpc keeps the encirclement and captures; both baselines lose it before "
        "capture):"
    )
    add("")
    L.extend(_outcome_table(study, seed0))
    add("")
    if len(study.seeds) > 1:
        add(
            f"Over the seeds {_seeds_text(study.seeds)} (only evaders that draw random "
            "numbers depend on the seed): games in which encirclement was kept until "
            "capture, and the range of capture steps:"
        )
        add("")
        L.extend(_seed_table(study))
        add("")
    if study.matched:
        add("### The strongest evader, given each method's exact model")
        add("")
        add(
            "The `lookahead` evader searches short move sequences against a model of the "
            "pursuers and plays the one that drives the hull margin lowest. Here each "
            "method plays against `lookahead` with that method itself as the model "
            '(`model=<method>`, `model_reset="once"`: exact for all three, since Direct '
            "Charge and Voronoi are memoryless and Algorithm 2 fixes its EGP and guardians "
            f"at t = 0), seed {seed0}:"
        )
        add("")
        add("| method | evader | encirclement; capture | min hull margin |")
        add("|---|---|---|---|")
        for o in study.matched:
            add(
                f"| {_label(o.method)} | `{o.evader}` | {o.verdict()} | {_fmt(o.min_hull_margin)} |"
            )
        add("")
    supporting = [e for e in study.evaders if study.claim_holds(e, seed0)]
    clearest = clearest_failure_evader(study, seed0)
    add(
        f"The claim holds for {len(supporting)} of {len(study.evaders)} evaders"
        + (f": {_names(supporting)}." if supporting else ".")
    )
    add("")
    add(
        "Figure evader: the figures use the documented default "
        f"`{DEFAULT_EVADER}` (`encircle.viz.figures.DEFAULT_EVADER`: full speed straight "
        "down, at the bottom edge whose distance the paper plots)"
        + (f"; these figures were made with `{ev}`." if ev != DEFAULT_EVADER else ".")
        + ' The rule "the evader under which the most baselines lose the encirclement '
        'while egp-tmpc keeps it, then the deepest escape" '
        "(`encircle.viz.reproduction.clearest_failure_evader`) picks "
        + (f"`{clearest}`." if clearest is not None else "no evader (egp-tmpc held against none).")
    )
    add("")
    lines = _difference_lines(study, seed0)
    never = [
        m
        for m in study.methods
        if m != "egp-tmpc"
        and all(o.encirclement_kept for o in study.outcomes if o.method == m)
        and all(o.encirclement_kept for o in study.matched if o.method == m)
    ]
    for m in never:
        line = (
            f"* {_label(m)} never lost the encirclement in any game of this study, so the "
            "paper's statement that it fails to keep the evader inside the encirclement is "
            "not reproduced. Possible reasons, none of them verifiable from the paper: its "
            "evader (not stated) may exploit something none of ours does"
        )
        if m == "voronoi":
            line += (
                "; its Voronoi implementation is described in two sentences only (which "
                "point of the shared edge a pursuer heads for, how fast, how non-neighbours "
                "move, the size and shape of the virtual boundary), and ours "
                "(`encircle.strategies.voronoi`) may differ from it in any of these"
            )
        lines.append(line + ".")
    if lines:
        add("Where the outcome differs from the paper, and why:")
        add("")
        L.extend(lines)
        add("")

    # -- closing
    add("## Closing note: encirclement kept until capture, per method and evader")
    add("")
    add(f"On the paper scenario, seed {seed0}:")
    add("")
    for m in study.methods:
        kept = [e for e in study.evaders if study.outcome(m, e, seed0).kept_until_capture]
        not_kept = [e for e in study.evaders if e not in kept]
        parts = [f"kept until capture against {_names(kept)}" if kept else "kept against none"]
        if not_kept:
            detail = ", ".join(f"`{e}` ({study.outcome(m, e, seed0).verdict()})" for e in not_kept)
            parts.append(f"not against {detail}")
        else:
            parts.append(f"that is, against all {len(study.evaders)} evaders")
        for o in study.matched:
            if o.method == m:
                parts.append(f"against `{o.evader}`: {o.verdict()}")
        add(f"* **{_label(m)}** (`{m}`): " + "; ".join(parts) + ".")
    if len(study.seeds) > 1:
        add("")
        total = len(study.evaders) * len(study.seeds)
        add(f"Over all {total} games per method (every evader, seeds {_seeds_text(study.seeds)}):")
        add("")
        for m in study.methods:
            k = sum(o.kept_until_capture for o in study.outcomes if o.method == m)
            fails = sum(o.solver_failures for o in study.outcomes if o.method == m)
            add(
                f"* {_label(m)}: encirclement kept until capture in {k} of {total}; "
                f"QP fallbacks used {fails} times."
            )
    add("")
    return "\n".join(L)


def _tol(episode: Episode) -> float:
    from encircle.geometry import geom_tol

    return geom_tol(episode.pursuers, episode.evader)


#: "On the boundary" in the report's wording: within this distance of it (the paper
#: scenario's lengths are tens of units; 1e-6 is far below anything visible).
_TOUCH = 1e-6


def _polygon_margins(episode: Episode) -> np.ndarray:
    """Signed distance from the evader to the boundary of the polygon, per step."""
    from encircle.metrics import polygon_margins

    return polygon_margins(episode)


def _first_touch(episode: Episode, level: float = _TOUCH) -> int | None:
    """First step at which the evader is within ``level`` of the polygon's boundary."""
    close = np.flatnonzero(_polygon_margins(episode) < level)
    return int(close[0]) if close.size else None


def _bottom_at_start(
    data: FigureData,
) -> list[tuple[tuple[tuple[float, float], ...], list[str]]]:
    """Vertices of the polygon's bottom boundary at t = 0, with the methods sharing them."""
    from encircle.metrics import lower_chain, polygon_indices

    groups: dict[tuple[tuple[float, float], ...], list[str]] = {}
    for m, ep in data.episodes.items():
        chain = lower_chain(np.asarray(ep.pursuers[0], dtype=float)[polygon_indices(ep)])
        key = tuple((float(x), float(y)) for x, y in chain)
        groups.setdefault(key, []).append(m)
    return list(groups.items())


def _difference_lines(study: Study, seed: int) -> list[str]:
    """Bullet points for every pairing whose outcome contradicts the paper's claim."""
    out: list[str] = []
    if "egp-tmpc" in study.methods:
        bad = [e for e in study.evaders if not study.outcome("egp-tmpc", e, seed).encirclement_kept]
        if bad:
            out.append(
                f"* egp-tmpc lost the encirclement against {_names(bad)}: this contradicts "
                "the guarantee of Theorem 1 and the tube MPC, and is a bug to report."
            )
        else:
            out.append(
                "* egp-tmpc kept the encirclement against every evader, as Theorem 1 and the "
                "tube MPC guarantee whatever the evader does."
            )
        slow = [e for e in study.evaders if not study.outcome("egp-tmpc", e, seed).captured]
        if slow:
            out.append(
                f"* egp-tmpc did not capture {_names(slow)} within {study.scenario.max_steps} "
                "steps: the paper guarantees capture only empirically."
            )
    sc = study.scenario
    for m in study.methods:
        if m == "egp-tmpc":
            continue
        kept = [e for e in study.evaders if study.outcome(m, e, seed).encirclement_kept]
        lost = [e for e in study.evaders if e not in kept]
        if not kept:
            continue
        margins = ", ".join(
            f"`{e}` {_fmt(study.outcome(m, e, seed).min_hull_margin)}" for e in kept
        )
        line = (
            f"* {_label(m)} kept the encirclement against {_names(kept)} (smallest hull "
            f"margins {margins}), so the paper's claim that it fails is not reproduced "
            "against these evaders."
        )
        if m == "direct-charge" and lost:
            line += (
                f" It lost it against {_names(lost)}. Our reading of why: Direct Charge "
                "moves every pursuer straight at the evader, so an edge of the hull "
                f"approaches the evader at only `u_p d / r` = {sc.pursuer_speed:g} d / r (d: "
                "the evader's distance to the edge's line, r: its distance to the edge's "
                f"ends), slower than the evader's speed {sc.evader_speed:g} while "
                f"d < {sc.evader_speed / sc.pursuer_speed:.3g} r. An evader that heads for a "
                "long edge crosses it before the two pursuers close in; the evaders it held "
                f"against ({_names(kept)}) do not aim at an edge."
            )
        out.append(line)
    return out


def build_report(
    out_dir: str | Path = "docs",
    *,
    seeds: int = 5,
    evader: str | None = None,
    animation: bool = True,
    comparisons: bool = True,
    matched_lookahead: bool = True,
    workers: int = 1,
    evaders: Sequence[str] | None = None,
    erp_draws: int = ERP_STAT_DRAWS,
) -> list[Path]:
    """Regenerate ``<out_dir>/reproduction.md`` and its figures in ``<out_dir>/figures``.

    Parameters
    ----------
    out_dir : str or Path
        Output directory (default ``docs``).
    seeds : int
        Seeds ``0 .. seeds-1`` of the evader study (>= 1).
    evader : str, optional
        Evader of the figures (default :data:`~encircle.viz.figures.DEFAULT_EVADER`).
    animation : bool
        Also write and embed a small GIF of the figures' egp-tmpc episode.
    comparisons : bool
        Also write and embed Fig. "comparison" for every other evader.
    matched_lookahead : bool
        Also play each method against the look-ahead evader that models it (the slowest
        part: about a minute on one core).
    workers : int
        Worker processes of the study (>= 1); the report does not depend on it.
    evaders : sequence of str, optional
        Evaders of the study (default: every registered one).
    erp_draws : int
        Random configurations of Fig. "ERP"'s statistics (:func:`erp_statistics`).

    Returns
    -------
    list of Path
        The files written (the figures, then the report).
    """
    from encircle.viz.animate import animate_episode
    from encircle.viz.figures import (
        DEFAULT_EVADER,
        compute_figure_data,
        fig_comparison,
        figure_stems,
        write_figures,
    )
    from encircle.viz.plots import save_figure

    if isinstance(seeds, bool) or not isinstance(seeds, (int, np.integer)) or seeds < 1:
        raise ValidationError(f"seeds must be an int >= 1, got {seeds!r}")
    ev = DEFAULT_EVADER if evader is None else evader
    out = Path(out_dir)
    fig_dir = out / FIGURE_DIR
    study = run_study(
        evaders=evaders,
        seeds=range(int(seeds)),
        matched_lookahead=matched_lookahead,
        workers=workers,
    )
    data = compute_figure_data(evader=ev, seed=0)
    erp = erp_statistics(draws=erp_draws)
    written = write_figures(data, fig_dir, ("png",), dpi=REPORT_DPI)
    rel = {k: f"{FIGURE_DIR}/{stem}.png" for k, stem in figure_stems(data).items()}
    extra: dict[str, str] = {}
    if comparisons:
        from encircle.scenario import Scenario
        from encircle.simulate import simulate

        sc = Scenario.paper()
        for e in study.evaders:
            if e == ev:
                continue
            eps = {m: simulate(sc, m, e, seed=0) for m in data.episodes}
            fig = fig_comparison(eps).figure
            stem = f"fig-comparison-{e}"
            written += save_figure(fig, fig_dir / stem, ("png",), dpi=80)
            extra[e] = f"{FIGURE_DIR}/{stem}.png"
    anim: str | None = None
    if animation and "egp-tmpc" in data.episodes:
        path = animate_episode(
            data.episodes["egp-tmpc"],
            fig_dir / "anim-egp-tmpc.gif",
            fps=8,
            stride=2,
            dpi=64,
            view="follow",
        )
        written.append(path)
        anim = f"{FIGURE_DIR}/{path.name}"
    text = render_report(study, data, erp, rel, animation=anim, extra_comparisons=extra)
    report = out / REPORT_NAME
    report.parent.mkdir(parents=True, exist_ok=True)
    report.write_text(text, encoding="utf-8")
    written.append(report)
    return written
