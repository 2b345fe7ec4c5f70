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


def test_a_copy_refers_to_what_never_changes_and_copies_the_rest() -> None:
    memo = ResetMemo()
    key = ResetMemo.key("sharing")
    frozen = np.arange(6.0)
    frozen.setflags(write=False)
    base = np.arange(6.0)
    view = base[1:]
    view.setflags(write=False)  # read-only, but its memory can still be written
    mutable = np.zeros(3)
    blob = np.frombuffer(b"\x00" * 16)  # read-only, backed by immutable bytes
    state = {"frozen": frozen, "view": view, "mutable": mutable, "blob": blob}
    memo.offer(key, state)
    memo.offer(key, state)
    a, b = memo.get(key), memo.get(key)
    assert a is not None and b is not None
    assert a["frozen"] is frozen and b["frozen"] is frozen and a["blob"] is blob
    assert a["view"] is not view and a["mutable"] is not mutable
    base[3] = -1.0  # the original's view changes; the stored copy does not
    assert a["view"].tolist() == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert b["view"].tolist() == [1.0, 2.0, 3.0, 4.0, 5.0]
    a["mutable"][0] = 7.0
    assert b["mutable"][0] == 0.0


def test_the_shared_objects_count_towards_the_memo_size() -> None:
    big = np.zeros(4_000)  # 32 KB, shared (read-only), a tiny pickle
    big.setflags(write=False)
    memo = ResetMemo(max_bytes=16_000)
    key = ResetMemo.key("big")
    memo.offer(key, {"big": big})
    memo.offer(key, {"big": big})
    assert len(memo) == 0 and memo.get(key) is None
    memo = ResetMemo(max_bytes=40_000)
    memo.offer(key, {"big": big})
    memo.offer(key, {"big": big})
    got = memo.get(key)
    assert got is not None and got["big"] is big


def test_copies_share_their_qps_and_the_laws_built_by_earlier_episodes(
    law_builds: list[int],
) -> None:
    # the laws a start's episodes build stay with its tube QPs, which the copies share: a
    # start and evader played again from a copy builds no law, and plays simulate()'s
    # episode bit for bit
    builds = law_builds
    starts = _starts(2)
    RESETS.clear()
    for evader in ["straight", "widest-gap", "zigzag"]:  # met, stored, copied
        simulate_batch(starts, "egp-tmpc", evader, [1, 2])
    builds[0] = 0
    hits = RESETS.hits
    eps = simulate_batch(starts, "egp-tmpc", "zigzag", [1, 2])
    assert RESETS.hits - hits == len(starts) and builds[0] == 0
    for sc, seed, ep in zip(starts, [1, 2], eps, strict=True):
        _same(ep, encircle.simulate(sc, "egp-tmpc", "zigzag", seed=seed))


def test_an_eager_memo_stores_at_the_first_sighting_in_its_thread_only() -> None:
    import threading

    memo = ResetMemo()
    k1, k2, k3 = (ResetMemo.key("eager", i) for i in range(3))
    with memo.eager():
        memo.offer(k1, {"x": 1})
        other = threading.Thread(target=memo.offer, args=(k2, {"x": 2}))
        other.start()
        other.join()
    memo.offer(k3, {"x": 3})
    assert memo.get(k1) == {"x": 1}  # stored at once
    assert memo.get(k2) is None and memo.get(k3) is None  # another thread; after the block
    memo.offer(k3, {"x": 3})
    assert memo.get(k3) == {"x": 3}


def test_a_name_registered_again_to_another_factory_is_another_start() -> None:
    """Factories alike in name (two partials, two lambdas) are told apart by registration."""
    import functools

    from encircle.batch._memo import reset_key
    from encircle.game import Game
    from encircle.strategies import STRATEGIES, EGPTubeMPC

    sc = encircle.Scenario.paper("inf")
    game = Game(sc)
    obs = game.observe(0, np.asarray(sc.evader, float), np.asarray(sc.pursuers, float))

    def build(sectors: int, **options: object) -> EGPTubeMPC:
        return EGPTubeMPC(sectors=sectors, **options)  # type: ignore[arg-type]

    name = "memo-test-strategy"
    try:
        STRATEGIES.register(name, functools.partial(build, 4), summary="a test's strategy")
        k1 = reset_key(name, {}, sc, obs, game.limits)
        assert k1 is not None and k1 == reset_key(name, {}, sc, obs, game.limits)
        # the same module and qualified name ("functools.partial"), another factory
        STRATEGIES.register(name, functools.partial(build, 5), replace=True)
        k2 = reset_key(name, {}, sc, obs, game.limits)
        assert k2 is not None and k2 != k1
        STRATEGIES.register(name, lambda **o: build(4, **o), replace=True)
        k3 = reset_key(name, {}, sc, obs, game.limits)
        STRATEGIES.register(name, lambda **o: build(5, **o), replace=True)
        k4 = reset_key(name, {}, sc, obs, game.limits)
        assert len({k1, k2, k3, k4}) == 4
        # and a key is None, not an error, for a name no longer registered
        STRATEGIES._entries.pop(name, None)
        assert reset_key(name, {}, sc, obs, game.limits) is None
    finally:
        STRATEGIES._entries.pop(name, None)
        STRATEGIES._docs.pop(name, None)


def test_egp_tmpc_registered_again_is_not_served_the_replaced_resets() -> None:
    """End to end: replace egp-tmpc (another sector count), play the same starts again."""
    import functools

    from encircle.batch import simulate_batch_table
    from encircle.strategies import STRATEGIES, _egp_tmpc

    sc = encircle.Scenario.paper("inf")
    original = STRATEGIES.get("egp-tmpc")

    def run(factory: object) -> tuple[list[int], list[float]]:
        STRATEGIES.register("egp-tmpc", factory, replace=True)  # type: ignore[arg-type]
        with RESETS.eager():
            t = simulate_batch_table([sc, sc], "egp-tmpc", "straight", [1, 2], max_steps=30)
        return list(t.steps), t.min_hull_margin.tolist()

    five = functools.partial(_egp_tmpc, sectors=5)
    try:
        RESETS.clear()
        fresh = run(five)
        RESETS.clear()
        other = run(functools.partial(_egp_tmpc, sectors=4))
        again = run(functools.partial(_egp_tmpc, sectors=5))  # a new registration: fresh
    finally:
        STRATEGIES.register("egp-tmpc", original, replace=True)
        RESETS.clear()
    assert other != fresh  # (the two factories differ: the test could fail)
    assert again == fresh


def test_an_offer_whose_pickling_raises_anything_is_skipped() -> None:
    from encircle.batch._memo import offer_reset

    class Odd:
        def __getstate__(self) -> dict[str, object]:
            raise RuntimeError("not today")

    memo_before = len(RESETS)
    with RESETS.eager():
        offer_reset(b"odd-key-for-a-test-0000", Odd())  # must not raise
    assert len(RESETS) == memo_before
    assert RESETS.get(b"odd-key-for-a-test-0000") is None
