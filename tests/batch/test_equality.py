"""simulate_batch equals simulate: every built-in strategy x every built-in evader.

The contract of :mod:`encircle.batch`: each batched episode is the episode
:func:`encircle.simulate` records for the same scenario, names and seed, bit for bit
(positions, inputs, per-step metrics, capture step, solver accounting, info); only
``compute_time`` (wall time) differs. Each pair is checked on one batch holding the
paper scenario in both norms, random starts of the ``"uniform"`` family and episodes with
bounded noise, with different seeds. The searching evaders (``lookahead``, ``dominance``)
run per episode through their scalar code inside the batch (exact by construction; with
compiled kernels ``dominance`` solves all episodes in one kernel call, checked against
``simulate()`` in ``tests/test_capture_bound_kernel.py``); they are checked on short
episodes in their own test, as they cost 10 to 100 times a step of the others.
"""

from __future__ import annotations

import numpy as np
import pytest

import encircle
from encircle.batch import simulate_batch, simulate_batch_table
from encircle.experiments.families import sample_scenario

STRATEGIES = encircle.STRATEGIES.names()
SEARCHING = ("lookahead", "dominance")
EVADERS = [e for e in encircle.EVADERS.names() if e not in SEARCHING]

#: Steps of the shorter episodes. The first case, the paper's start scaled by 0.3 (pursuers
#: 27 to 38 from the evader), ends in capture within 50 steps for every pair; the slow test
#: plays every case to its end, the paper's own start included.
SHORT = 15
SMALL = 0.3


def _random_starts(count: int) -> list[encircle.Scenario]:
    """Uniform-family starts from which every built-in strategy can start."""
    rng = np.random.default_rng(14)
    out: list[encircle.Scenario] = []
    while len(out) < count:
        sc = sample_scenario("uniform", rng, n_pursuers=5)
        try:
            encircle.simulate(sc, "egp-tmpc-paper", "straight", seed=0, max_steps=1)
        except encircle.EncircleError:
            continue
        out.append(sc)
    return out


RANDOM = _random_starts(2)


def _cases(strategy: str, full: bool = False) -> list[tuple[encircle.Scenario, int]]:
    paper = encircle.Scenario.paper()
    short = {} if full else {"max_steps": SHORT}
    small = paper.with_(pursuers=paper.pursuers * SMALL, name="paper-small", max_steps=60)
    cases = [
        (small, 2),
        (paper.with_(**short), 3),
        (encircle.Scenario.paper("2").with_(**short), 5),
        (RANDOM[0].with_(**short), 7),
        (RANDOM[1].with_(norm="2", **short), 11),
    ]
    if strategy != "egp-tmpc-paper":  # the paper's formulation refuses noise (its reset says so)
        cases.append((paper.with_(position_noise=0.02, input_noise=0.02, **short), 13))
        noisy = RANDOM[1].with_(position_noise=0.02, input_noise=0.02, noise="adversarial")
        cases.append((noisy.with_(**short), 17))
    return cases


def assert_same(batch: encircle.Episode, ref: encircle.Episode) -> None:
    assert batch.capture_step == ref.capture_step
    assert batch.captured == ref.captured
    for name in (
        "pursuers",
        "evader",
        "pursuer_inputs",
        "evader_inputs",
        "hull_margin",
        "encircled",
        "nearest_distance",
    ):
        a, b = getattr(batch, name), getattr(ref, name)
        assert a.shape == b.shape, name
        assert a.tobytes() == b.tobytes(), name  # bit for bit (also the sign of zero)
    assert batch.compute_time.shape == ref.compute_time.shape
    assert (batch.strategy, batch.evader_policy, batch.seed) == (
        ref.strategy,
        ref.evader_policy,
        ref.seed,
    )
    assert batch.solver_failures == ref.solver_failures
    assert batch.info == ref.info
    assert batch.encirclement_kept == ref.encirclement_kept
    assert batch.first_violation == ref.first_violation


def _check_pair(strategy: str, evader: str, full: bool) -> None:
    cases = _cases(strategy, full)
    scenarios = [sc for sc, _ in cases]
    seeds = [s for _, s in cases]
    batch = simulate_batch(scenarios, strategy, evader, seeds)
    assert len(batch) == len(cases)
    for ep, (sc, seed) in zip(batch, cases, strict=True):
        assert_same(ep, encircle.simulate(sc, strategy, evader, seed=seed))
    assert batch[0].captured  # the capture step itself is compared


@pytest.mark.slow
@pytest.mark.parametrize("evader", EVADERS)
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_batch_equals_simulate(strategy: str, evader: str) -> None:
    _check_pair(strategy, evader, full=False)


@pytest.mark.slow
@pytest.mark.parametrize("evader", EVADERS)
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_batch_equals_simulate_to_the_end(strategy: str, evader: str) -> None:
    _check_pair(strategy, evader, full=True)


@pytest.mark.parametrize("evader", SEARCHING)
def test_searching_evaders_run_per_episode(evader: str) -> None:
    options = {"depth": 1, "headings": 4, "horizon": 3} if evader == "lookahead" else {}
    scenarios = [encircle.Scenario.paper(), encircle.Scenario.paper("2")]
    seeds = [1, 2]
    batch = simulate_batch(
        scenarios, "egp-tmpc", evader, seeds, max_steps=6, evader_options=options
    )
    for ep, sc, seed in zip(batch, scenarios, seeds, strict=True):
        ref = encircle.simulate(
            sc, "egp-tmpc", encircle.make_evader(evader, **options), seed=seed, max_steps=6
        )
        assert_same(ep, ref)


def test_table_equals_episode_outcomes() -> None:
    scenarios = [encircle.Scenario.paper(), RANDOM[0], encircle.Scenario.paper("2")]
    seeds = [0, 1, 3]
    for strategy, evader in (("voronoi", "widest-gap"), ("direct-charge", "repulsion")):
        table = simulate_batch_table(scenarios, strategy, evader, seeds, max_steps=90)
        for k, (sc, seed) in enumerate(zip(scenarios, seeds, strict=True)):
            ref = encircle.simulate(sc, strategy, evader, seed=seed, max_steps=90)
            assert table.status[k] == "played"
            assert bool(table.captured[k]) == ref.captured
            assert int(table.capture_step[k]) == (
                ref.capture_step if ref.capture_step is not None else -1
            )
            assert int(table.steps[k]) == ref.steps
            assert bool(table.encirclement_kept[k]) == ref.encirclement_kept
            fv = ref.first_violation
            assert int(table.first_violation[k]) == (fv if fv is not None else -1)
            assert float(table.min_hull_margin[k]) == ref.min_hull_margin
            assert bool(table.margin_kept[k]) == ref.margin_kept
            assert table.info[k] == ref.info


def test_an_episode_does_not_depend_on_its_batch() -> None:
    sc = encircle.Scenario.paper()
    alone = simulate_batch([sc], "egp-tmpc", "random", [4])[0]
    others = [s.with_(max_steps=SHORT) for s in RANDOM]
    crowd = simulate_batch([others[0], sc, others[1]], "egp-tmpc", "random", [9, 4, 8])[1]
    assert_same(crowd, alone)


def test_plain_and_guided_egp_tmpc_episodes_share_a_batch() -> None:
    """Default egp-tmpc: box-norm episodes on arrays, guided (disk) and u_e != 1 ones by
    their own act, in one batch; every episode equals simulate()."""
    from encircle.batch.engine import _Run

    paper = encircle.Scenario.paper()
    cases = [
        (paper.with_(max_steps=25), 1),
        (encircle.Scenario.paper("2").with_(max_steps=25), 2),  # guidance="auto": guided
        (paper.with_(evader_speed=0.5, pursuer_speed=0.6, max_steps=25), 3),  # u_e != 1
        (RANDOM[0].with_(max_steps=25), 4),
    ]
    scenarios, seeds = [sc for sc, _ in cases], [s for _, s in cases]
    run = _Run(scenarios, "egp-tmpc", "widest-gap", seeds, None, None, None, True, False)
    run.start()
    scalar = run.strategy._scalar.tolist()  # type: ignore[attr-defined]
    assert scalar == [False, True, True, False]
    batch = simulate_batch(scenarios, "egp-tmpc", "widest-gap", seeds)
    for ep, (sc, seed) in zip(batch, cases, strict=True):
        assert_same(ep, encircle.simulate(sc, "egp-tmpc", "widest-gap", seed=seed))
