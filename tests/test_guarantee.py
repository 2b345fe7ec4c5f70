"""The encirclement guarantee of egp-tmpc under search and under injected solver failures.

The default run plays a small sample of random encircled starts; the marked run
(``pytest -m slow tests/test_guarantee.py``) plays more than 1,000 starts per norm.
"""

from __future__ import annotations

from typing import Any

import daqp
import numpy as np
import pytest

import encircle.tube.controller
import encircle.tube.solvers.daqp_
from encircle import EVADERS, Scenario, ValidationError, hull_margin, simulate
from encircle.observation import Observation
from encircle.partition import AnglePartition
from encircle.scenario import Limits
from encircle.strategies import EGPTubeMPC
from encircle.tube import SectorTube
from encircle.verify import (
    GuaranteeReport,
    check_guarantee,
    falsify,
    sample_encircled_start,
)

#: The look-ahead evader plans by simulation and costs about 100x a step of the others; the
#: default run leaves it to one short paper-scenario check and to the marked run.
EXPENSIVE = ("lookahead",)
CHEAP = tuple(e for e in EVADERS.names() if e not in EXPENSIVE)


# -- the sampler ---------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("norm", ["inf", "2"])
def test_sampler_gives_valid_starts(norm: str) -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        s = sample_encircled_start(rng, norm=norm, n_pursuers=5, near_edge=0.7)
        assert s.norm == norm and s.n_pursuers == 5
        assert hull_margin(s.pursuers, s.evader) > 0
        assert np.hypot(*(s.pursuers - s.evader).T).min() > s.capture_radius
        EGPTubeMPC(s.tube).reset(
            Observation(0, s.evader, s.pursuers), s.limits, np.random.default_rng()
        )
    a = sample_encircled_start(np.random.default_rng(9), norm=norm)
    b = sample_encircled_start(np.random.default_rng(9), norm=norm)
    assert a == b


def test_sampler_near_edge_is_near_an_edge() -> None:
    rng = np.random.default_rng(0)
    margins = [
        hull_margin(s.pursuers, s.evader)
        for s in (sample_encircled_start(rng, near_edge=1.0) for _ in range(20))
    ]
    assert max(margins) <= 2.0 + 1e-9 and min(margins) > 0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"n_pursuers": 3}, "n_pursuers"),
        ({"speed_ratio": 0.9}, "speed_ratio"),
        ({"near_edge": 2.0}, "near_edge"),
        ({"arena": -1.0}, "arena"),
        ({"sectors": 6, "n_pursuers": 5}, "sectors"),
        ({"capture_radius": 1e6, "max_tries": 5}, "max_tries"),
    ],
)
def test_sampler_rejects_bad_arguments(kwargs: dict[str, Any], field: str) -> None:
    with pytest.raises(ValidationError, match=field):
        sample_encircled_start(np.random.default_rng(0), **kwargs)
    with pytest.raises(ValidationError, match="rng"):
        sample_encircled_start(0)  # type: ignore[arg-type]


# -- the guarantee, small sample -----------------------------------------------------------


def _check(report: GuaranteeReport, starts: int) -> None:
    assert report.starts == starts
    assert report.violations == 0, report.failures
    assert report.failures == ()
    # the closed hull of Definition 1, at its stated strength: no negative margin at all
    assert report.worst_margin >= 0.0
    assert report.bound_exceeded == 0
    assert report.episodes >= starts * (len(report.evaders) + 1)


@pytest.mark.slow
@pytest.mark.parametrize("norm", ["inf", "2"])
def test_guarantee_small_sample(norm: str) -> None:
    """30 random starts per norm, each under one library evader (rotating through all but
    the look-ahead one) and 2 falsifier rollouts (extreme points first), 40 steps."""
    starts, batch, extra = 30, 3, 2
    episodes = violations = 0
    for k in range(starts // batch):
        evaders = (CHEAP[k % len(CHEAP)],)
        r = check_guarantee(
            norm, batch, seed=100 + k, evaders=evaders, extra_rollouts=extra, max_steps=40
        )
        _check(r, batch)
        episodes += r.episodes
        violations += r.violations
    assert violations == 0
    assert episodes == starts * (1 + extra)


def test_lookahead_evader_on_paper_scenario() -> None:
    assert "lookahead" in EVADERS  # a built-in evader: its absence is a regression
    for norm in ("inf", "2"):
        s = Scenario.paper(norm)  # type: ignore[arg-type]
        ep = simulate(s, "egp-tmpc", "lookahead", seed=0, max_steps=40)
        assert ep.encirclement_kept and ep.hull_margin.min() >= 0


@pytest.mark.slow
def test_guarantee_report_is_independent_of_workers() -> None:
    kw: dict[str, Any] = {"seed": 4, "evaders": ("widest-gap",), "extra_rollouts": 2}
    one = check_guarantee("inf", 3, max_steps=60, **kw)
    two = check_guarantee("inf", 3, max_steps=60, workers=2, **kw)
    for field in ("episodes", "violations", "worst_margin", "longest_survival", "never_captured"):
        assert getattr(one, field) == getattr(two, field)
    assert one.to_dict()["evaders"] == ["widest-gap"]
    assert "0 violations" in one.summary()


def test_check_guarantee_rejects_bad_arguments() -> None:
    with pytest.raises(ValidationError, match="starts"):
        check_guarantee("inf", 0)
    with pytest.raises(KeyError, match="registered"):
        check_guarantee("inf", 1, evaders=("nope",))
    with pytest.raises(ValidationError, match="speed_ratios"):
        check_guarantee("inf", 1, speed_ratios=(0.5, 1.0))
    with pytest.raises(ValidationError, match="both be empty"):
        check_guarantee("inf", 1, evaders=(), extra_rollouts=0)


# -- the guarantee, the marked long run ----------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("norm", ["inf", "2"])
def test_guarantee_thousand_starts(norm: str) -> None:
    """1,000 starts per norm under every cheap library evader and 12 falsifier rollouts,
    plus 200 more under the look-ahead evader; on 2 worker processes."""
    big = check_guarantee(
        norm, 1000, seed=2021, evaders=CHEAP, extra_rollouts=12, max_steps=300, workers=2
    )
    print(big.summary())
    _check(big, 1000)
    if "lookahead" in EVADERS:
        look = check_guarantee(
            norm, 200, seed=2022, evaders=("lookahead",), extra_rollouts=4, workers=2
        )
        print(look.summary())
        _check(look, 200)


@pytest.mark.slow
@pytest.mark.parametrize("norm", ["inf", "2"])
def test_capture_bound_on_random_starts(norm: str) -> None:
    """Games long enough to reach the proven bounds (Lemmas 1 and 3): none exceeds them
    (box norm; in the disk norm default egp-tmpc claims none)."""
    r = check_guarantee(
        norm,
        200,
        seed=7,
        evaders=("widest-gap", "flee-nearest", "random"),
        extra_rollouts=4,
        max_steps=8000,
        workers=2,
    )
    print(r.summary())
    _check(r, 200)
    if norm == "inf":
        assert r.bounds_proven > 0
    else:  # egp-tmpc's disk-norm guidance and re-partition: no lemma is claimed
        assert r.bounds_proven == 0


# -- injected solver failures --------------------------------------------------------------


class FaultInjector:
    """Stands in for the ``daqp`` module inside the DAQP backend of the tube.

    Models are real DAQP models; while armed, each ``solve`` fails with probability ``rate``
    in the way ``kind`` says: an error exit flag, a non-optimal status, a NaN solution, or
    an exception raised by the solver call.
    """

    KINDS = ("error-status", "non-optimal", "nan", "exception")

    def __init__(self, kind: str, seed: int, rate: float) -> None:
        self.kind, self.rate = kind, rate
        self.rng = np.random.default_rng(seed)
        self.armed = False
        self.injected = 0
        self.solves = 0

    def Model(self) -> _FaultyModel:  # mirrors daqp.Model
        return _FaultyModel(self)

    def solve(self, *args: Any, **kwargs: Any) -> Any:
        return daqp.solve(*args, **kwargs)

    def fault(self) -> bool:
        self.solves += 1
        if not self.armed or self.rng.random() >= self.rate:
            return False
        self.injected += 1
        return True


class _FaultyModel:
    def __init__(self, injector: FaultInjector) -> None:
        self._m = daqp.Model()
        self._inj = injector

    @property
    def settings(self) -> Any:
        return self._m.settings

    @settings.setter
    def settings(self, value: Any) -> None:
        self._m.settings = value

    def setup(self, *args: Any, **kwargs: Any) -> Any:
        return self._m.setup(*args, **kwargs)

    def update(self, *args: Any, **kwargs: Any) -> Any:
        return self._m.update(*args, **kwargs)

    def solve(self) -> Any:
        x, fval, flag, info = self._m.solve()
        inj = self._inj
        if not inj.fault():
            return x, fval, flag, info
        if inj.kind == "error-status":  # infeasible, cycling, unbounded, iterations, ...
            return x, fval, int(inj.rng.integers(-6, 0)), info
        if inj.kind == "non-optimal":  # neither optimal nor a documented failure
            return x + 10.0 * inj.rng.standard_normal(x.shape), fval, 0, info
        if inj.kind == "nan":
            return np.full_like(x, np.nan), fval, 1, info
        raise RuntimeError("DAQP: injected failure")


class InjectingEGP(EGPTubeMPC):
    """egp-tmpc whose guardians' solvers fail at random steps from ``from_step`` on.

    ``max_laws=0`` rebuilds the tubes without the explicit-law cache, so DAQP is called at
    every step; ``builtin_rate`` uses :meth:`SectorTube.inject_failures` at random steps
    (the explicit-law cache left on) instead of a faulty solver.
    """

    def __init__(
        self,
        tube: Any,
        injector: FaultInjector | None,
        *,
        max_laws: int | None = 0,
        builtin_rate: float = 0.0,
        from_step: int = 1,
        seed: int = 0,
    ) -> None:
        # the paper's formulation and partition: the tubes are rebuilt from the EGP below
        super().__init__(tube, formulation="paper", partition="paper")
        self.injector, self.max_laws = injector, max_laws
        self.builtin_rate, self.from_step = builtin_rate, from_step
        self.rng = np.random.default_rng(seed)
        self.builtin_injected = 0

    def reset(self, observation: Observation, limits: Limits, rng: np.random.Generator) -> None:
        if self.injector is not None:
            self.injector.armed = False
        super().reset(observation, limits, rng)
        if self.max_laws is not None:
            assert self.egp is not None and self.egp.partition is not None
            rel = observation.pursuers - observation.evader
            self.tubes = []
            for m, i in enumerate(self.guardians):
                tube = SectorTube(
                    self.egp.partition.halfplanes(m),
                    limits,
                    self.tube_settings,
                    max_laws=self.max_laws,
                )
                tube.reset(rel[i])
                self.tubes.append(tube)

    def act(self, observation: Observation) -> Any:
        armed = observation.t >= self.from_step
        if self.injector is not None:
            self.injector.armed = armed
        for tube in self.tubes:
            if armed and self.builtin_rate and self.rng.random() < self.builtin_rate:
                tube.inject_failures(1)
                self.builtin_injected += 1
        return super().act(observation)


def _assert_guardians_in_sectors(ep: Any) -> None:
    egp = ep.info["egp"]
    part = AnglePartition(egp["start"], np.array(egp["widths"]))
    for m, g in enumerate(ep.info["guardians"]):
        rel = ep.pursuers[:, g] - ep.evader
        # the guardian's closed sector, with no tolerance: the tube keeps it inside with room
        assert np.all(rel @ part.halfplanes(m).T <= 0.0), (m, g)


def _starts(norm: str, n: int, seed: int) -> list[Scenario]:
    rng = np.random.default_rng(seed)
    return [
        sample_encircled_start(
            rng,
            norm=norm,
            n_pursuers=int(rng.integers(4, 7)),
            speed_ratio=float(rng.uniform(1.02, 1.5)),
            max_steps=60,
        )
        for _ in range(n)
    ]


@pytest.mark.slow
@pytest.mark.parametrize("norm", ["inf", "2"])
@pytest.mark.parametrize("kind", FaultInjector.KINDS)
def test_injected_solver_failures_keep_encirclement(
    kind: str, norm: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A third of the guardians' solves (from step 1 on) fail; encirclement is kept."""
    injector = FaultInjector(kind, seed=11, rate=0.3)
    monkeypatch.setattr(encircle.tube.solvers.daqp_, "daqp", injector)
    # no second backend: every injected failure must reach the recursively feasible plan
    monkeypatch.setattr(encircle.tube.controller, "FALLBACK_SOLVER", None)
    total = 0
    for j, s in enumerate(_starts(norm, 3, seed=20)):
        for ev in ("widest-gap", "random"):
            before = injector.injected
            strat = InjectingEGP(s.tube, injector)
            ep = simulate(s, strat, ev, seed=j)
            hit = injector.injected - before
            assert ep.solver_failures == hit, (ep.solver_failures, hit)
            assert ep.encirclement_kept, ep.summary()
            _assert_guardians_in_sectors(ep)
            total += hit
    assert total > 20  # the failures really happened


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_the_second_backend_answers_every_injected_misfire(
    norm: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With HiGHS behind DAQP, DAQP's failures are rescued and counted apart from fallbacks.

    Every injected DAQP failure is either rescued by HiGHS or (when HiGHS also fails: its
    "solve error" status on a few of these QPs) a counted fallback; nothing is lost.
    """
    injector = FaultInjector("error-status", seed=13, rate=0.3)
    monkeypatch.setattr(encircle.tube.solvers.daqp_, "daqp", injector)
    total = 0
    for j, s in enumerate(_starts(norm, 2, seed=21)):
        before = injector.injected
        ep = simulate(s, InjectingEGP(s.tube, injector), "random", seed=j)
        hit = injector.injected - before
        assert ep.solver_failures + ep.rescued == hit, (ep.solver_failures, ep.rescued, hit)
        assert ep.rescued >= 0.8 * hit
        assert ep.encirclement_kept
        total += hit
    assert total > 5


@pytest.mark.parametrize("norm", ["inf", "2"])
def test_builtin_injected_failures_with_law_cache(norm: str) -> None:
    """The tube's own injection, with the explicit-law cache on, at random steps >= 1."""
    total = 0
    for j, s in enumerate(_starts(norm, 5, seed=30)):
        strat = InjectingEGP(s.tube, None, max_laws=None, builtin_rate=0.25, seed=j)
        ep = simulate(s, strat, "widest-gap", seed=j)
        assert ep.solver_failures == strat.builtin_injected
        assert ep.encirclement_kept, ep.summary()
        _assert_guardians_in_sectors(ep)
        total += strat.builtin_injected
    assert total > 20


@pytest.mark.slow
def test_falsifier_against_a_failing_solver(monkeypatch: pytest.MonkeyPatch) -> None:
    """The falsifier finds nothing against egp-tmpc whose solver errors half the time."""
    injector = FaultInjector("error-status", seed=5, rate=0.5)
    monkeypatch.setattr(encircle.tube.solvers.daqp_, "daqp", injector)
    monkeypatch.setattr(encircle.tube.controller, "FALLBACK_SOLVER", None)
    s = Scenario.paper()
    r = falsify(s, lambda: InjectingEGP(s.tube, injector), budget=12, seed_evaders=("widest-gap",))
    assert r.solver_failures > 50
    assert not r.violation_found and r.episode.encirclement_kept


#: A start with a guardian close to its sector's boundary (found by random search).
NEAR_BOUNDARY = Scenario(
    pursuers=[
        [4.256537403410405, -7.0068014954807865],
        [63.55245939085154, -94.86370807298061],
        [-15.484685893836513, -27.96546385423362],
        [-56.748262486635426, -76.52470783416021],
    ],
    evader=[42.57118863445706, -64.79881874931179],
    pursuer_speed=1.405594835333896,
    max_steps=30,
)


@pytest.mark.slow
@pytest.mark.parametrize("source", ["builtin", "solver"])
def test_solver_failure_at_the_first_step_keeps_encirclement(
    source: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A failure of the first solve after reset (t = 0) must not move a guardian out.

    The plan stored by ``reset`` was computed for the very state of ``t = 0``; shifting it
    there (as for a later step) is not the recursively feasible candidate.
    """
    scenarios = [NEAR_BOUNDARY, *_starts("inf", 6, seed=40), *_starts("2", 6, seed=41)]
    for j, s in enumerate(scenarios):
        if source == "builtin":
            strat = InjectingEGP(s.tube, None, max_laws=None, builtin_rate=1.0, seed=j)
        else:
            injector = FaultInjector("error-status", seed=j, rate=1.0)
            monkeypatch.setattr(encircle.tube.solvers.daqp_, "daqp", injector)
            monkeypatch.setattr(encircle.tube.controller, "FALLBACK_SOLVER", None)
            strat = InjectingEGP(s.tube, injector, from_step=0)
        strat.from_step = 0
        ep = simulate(s, strat, "widest-gap", seed=0, max_steps=10)
        assert ep.solver_failures > 0
        assert ep.encirclement_kept, (j, ep.summary())
        _assert_guardians_in_sectors(ep)
