"""The memo of reset egp-tmpc strategies (encircle.batch._memo): a start met again.

A batch that plays a start already played (the next evader of a sweep's plan cell) starts
its egp-tmpc episode from an unpickled copy of the strategy as reset then; the episodes
must be :func:`encircle.simulate`'s, bit for bit, whether the memo missed, stored or hit.
"""

from __future__ import annotations

import numpy as np
import pytest

import encircle
from encircle.batch import simulate_batch
from encircle.batch._memo import RESETS, ResetMemo
from encircle.experiments.families import sample_scenario


def _starts(count: int) -> list[encircle.Scenario]:
    rng = np.random.default_rng(21)
    out: list[encircle.Scenario] = []
    while len(out) < count:
        sc = sample_scenario("uniform", rng, n_pursuers=5).with_(max_steps=40)
        try:
            encircle.simulate(sc, "egp-tmpc", "straight", seed=0, max_steps=1)
        except encircle.EncircleError:
            continue
        out.append(sc)
    return out


def _same(ep: encircle.Episode, ref: encircle.Episode) -> None:
    for name in ("pursuers", "evader", "pursuer_inputs", "evader_inputs", "hull_margin"):
        a, b = getattr(ep, name), getattr(ref, name)
        assert a.shape == b.shape and a.tobytes() == b.tobytes(), name
    assert (ep.captured, ep.capture_step, ep.solver_failures) == (
        ref.captured,
        ref.capture_step,
        ref.solver_failures,
    )


@pytest.mark.parametrize("strategy", ["egp-tmpc", "egp-tmpc-paper"])
def test_replayed_starts_play_simulates_episodes(strategy: str) -> None:
    starts = [*_starts(3), encircle.Scenario.paper("2").with_(max_steps=40)]
    RESETS.clear()
    hits = RESETS.hits
    # met once (a digest), twice (pickled), then three times from the copy
    for k, evader in enumerate(["straight", "widest-gap", "zigzag", "flee-nearest"]):
        seeds = [11 * k + i for i in range(len(starts))]
        eps = simulate_batch(starts, strategy, evader, seeds)
        for sc, seed, ep in zip(starts, seeds, eps, strict=True):
            _same(ep, encircle.simulate(sc, strategy, evader, seed=seed))
    assert RESETS.hits - hits == 2 * len(starts)


def test_the_reset_draws_nothing_from_its_generator() -> None:
    # what lets the memo's digest leave the generator out: egp-tmpc never draws from it
    for sc in [*_starts(2), encircle.Scenario.paper(), encircle.Scenario.paper("2")]:
        rng = np.random.default_rng(5)
        before = rng.bit_generator.state
        strat = encircle.make_strategy("egp-tmpc", sc)
        obs = encircle.Observation(0, sc.evader, sc.pursuers)
        strat.reset(obs, sc.limits, rng)
        P, e = sc.pursuers, sc.evader
        for t in range(1, 15):
            P = P + strat.act(obs)
            e = e + np.array([0.0, -1.0])
            obs = encircle.Observation(t, e, P)
        assert rng.bit_generator.state == before


def test_a_memo_stores_on_the_second_sighting_and_evicts_by_size() -> None:
    memo = ResetMemo(max_bytes=3000, max_sightings=2)
    k1, k2, k3 = (ResetMemo.key("start", i) for i in range(3))
    assert k1 != k2 and ResetMemo.key("start", 0) == k1
    memo.offer(k1, {"x": np.zeros(100)})
    assert memo.get(k1) is None and len(memo) == 0  # met once: a digest only
    memo.offer(k1, {"x": np.zeros(100)})
    got = memo.get(k1)
    assert got is not None and np.array_equal(got["x"], np.zeros(100)) and memo.hits == 1
    got["x"][0] = 1.0  # a copy: the stored state does not change
    again = memo.get(k1)
    assert again is not None and again["x"][0] == 0.0
    for _ in range(2):
        memo.offer(k2, {"x": np.ones(200)})  # 1.6 KB pickled, with k1's 0.8 KB: fits
    assert len(memo) == 2
    for _ in range(2):
        memo.offer(k3, {"x": np.ones(200)})  # over 3000 bytes: the oldest goes
    assert memo.get(k1) is None and memo.get(k3) is not None
    memo.offer(k1, {"x": np.zeros(10_000)})  # larger than the whole memo: never kept
    memo.offer(k1, {"x": np.zeros(10_000)})
    assert memo.get(k1) is None
    memo.clear()
    assert len(memo) == 0 and memo.get(k3) is None
