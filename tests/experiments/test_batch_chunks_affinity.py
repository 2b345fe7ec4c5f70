"""Start-affine chunks: egp-tmpc's groups of the same starts are cut together (issue 14)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import pytest

from encircle.experiments import Axes, Plan, ProcessExecutor, ResultStore, SerialExecutor, run_sweep
from encircle.experiments.executors import (
    RESET_MEMO_STRATEGIES,
    batch_chunks,
    batch_key,
)
from encircle.experiments.plan import EpisodeSpec
from encircle.scenario import Scenario


def _plan(seeds: int, **axes: object) -> Plan:
    chosen: dict[str, object] = {
        "family": ("ring", "uniform"),
        "strategy": ("egp-tmpc", "direct-charge"),
        "evader": ("straight", "random"),
    }
    chosen.update(axes)
    return Plan(name="affinity", seeds=seeds, axes=Axes(**chosen))  # type: ignore[arg-type]


def _start(spec: EpisodeSpec) -> tuple[object, ...]:
    """What the start of a spec is drawn from (written out here, not the module's helper)."""
    return (
        spec.family,
        spec.n_pursuers,
        spec.speed_ratio,
        spec.norm,
        spec.scenario_seed,
        spec.velocity_scale,
    )


def _ids(chunks: list[list[EpisodeSpec]]) -> list[str]:
    return [s.id for c in chunks for s in c]


def _batches(chunk: list[EpisodeSpec]) -> dict[str, list[EpisodeSpec]]:
    """A chunk's specs by evader, in chunk order."""
    out: dict[str, list[EpisodeSpec]] = {}
    for s in chunk:
        out.setdefault(s.evader, []).append(s)
    return out


def test_the_memo_strategies_are_named_once() -> None:
    assert RESET_MEMO_STRATEGIES == ("egp-tmpc", "egp-tmpc-paper")


@pytest.mark.parametrize("workers", [1, 2, 3, 8, 32])
@pytest.mark.parametrize("largest", [7, 30, 256, 1024])
def test_every_spec_is_in_exactly_one_chunk(workers: int, largest: int) -> None:
    specs = list(
        _plan(
            24,
            family=("ring", "uniform", "teams"),
            strategy=("egp-tmpc", "voronoi", "direct-charge"),
            evader=("straight", "random", "dominance"),
        ).episodes()
    )
    chunks = list(batch_chunks(specs, largest, workers))
    flat = _ids(chunks)
    assert len(flat) == len(set(flat)) == len(specs)
    assert set(flat) == {s.id for s in specs}
    assert all(chunks)
    for chunk in chunks:
        keys = {batch_key(s) for s in chunk}
        if len(keys) > 1:  # merged: egp-tmpc only, one team size and strategy options
            assert {s.strategy for s in chunk} == {"egp-tmpc"}
            assert None not in keys


def test_merged_chunks_hold_every_evader_of_the_same_starts() -> None:
    evaders = ("straight", "random", "widest-gap")
    specs = list(_plan(40, evader=evaders).episodes())
    chunks = list(batch_chunks(specs, 1024, workers=1))
    tmpc = [c for c in chunks if c[0].strategy == "egp-tmpc"]
    # 80 starts (2 families x 40 replicates) x 3 evaders: one chunk, one batch per evader
    assert [len(c) for c in tmpc] == [240]
    by_evader = _batches(tmpc[0])
    assert tuple(by_evader) == evaders
    starts = [[_start(s) for s in part] for part in by_evader.values()]
    assert starts[0] == starts[1] == starts[2]
    assert len(set(starts[0])) == 80
    # every other chunk: one group, as before
    others = [c for c in chunks if c[0].strategy != "egp-tmpc"]
    assert [len(c) for c in others] == [80] * 3
    assert all(len({batch_key(s) for s in c}) == 1 for c in others)


def test_merged_pieces_cover_the_same_replicates_in_every_batch() -> None:
    specs = list(_plan(512, family=("ring",), strategy=("egp-tmpc",)).episodes())
    # 512 starts per evader, at most 256 per batch: two pieces of 256, 2 batches each
    chunks = list(batch_chunks(specs, 1024, workers=1))
    assert [len(c) for c in chunks] == [512, 512]
    for r, chunk in enumerate(chunks):
        parts = _batches(chunk)
        assert list(parts) == ["straight", "random"]
        for part in parts.values():
            assert [s.replicate for s in part] == list(range(256 * r, 256 * r + 256))
    # largest bounds each batch of a merged chunk, not the chunk: 512 in 6 pieces <= 100
    chunks = list(batch_chunks(specs, 100, workers=1))
    assert [len(c) for c in chunks] == [172, 172, 170, 170, 170, 170]
    assert all(len(p) <= 100 for c in chunks for p in _batches(c).values())


def test_other_strategies_are_cut_as_before() -> None:
    """Groups of 80 of the baselines: the fewest equal pieces of at most ``largest``."""
    specs = list(_plan(40, strategy=("egp-tmpc", "voronoi", "direct-charge")).episodes())
    for largest, expected in ((1024, [80]), (64, [40, 40]), (30, [27, 27, 26])):
        chunks = list(batch_chunks(specs, largest, workers=1))
        for strategy in ("voronoi", "direct-charge"):
            for evader in ("straight", "random"):
                mine = [c for c in chunks if (c[0].strategy, c[0].evader) == (strategy, evader)]
                assert [len(c) for c in mine] == expected
                assert all(
                    {(s.strategy, s.evader) for s in c} == {(strategy, evader)} for c in mine
                )
                # in plan order, replicate by replicate
                flat = [s.replicate for c in mine for s in c]
                assert flat == sorted(flat)


def test_groups_of_other_starts_or_strategies_are_not_merged() -> None:
    specs = list(_plan(40, strategy=("egp-tmpc", "voronoi")).episodes())
    # voronoi's groups meet the same starts, but it keeps no reset: never merged
    chunks = list(batch_chunks(specs, 1024, workers=1))
    assert sorted(len(c) for c in chunks if c[0].strategy == "voronoi") == [80, 80]
    # a start missing from one evader's group (a resumed sweep): no longer the same starts
    partial = [s for s in specs if not (s.evader == "random" and s.replicate == 3)]
    chunks = list(batch_chunks(partial, 1024, workers=1))
    assert all(len({batch_key(s) for s in c}) == 1 for c in chunks)
    assert sorted(len(c) for c in chunks if c[0].strategy == "egp-tmpc") == [78, 80]
    # the same starts drawn on another base scenario: other starts
    other = Scenario.paper().with_(max_steps=123)
    rebased = [replace(s, base=other) if s.evader == "random" else s for s in specs]
    chunks = list(batch_chunks(rebased, 1024, workers=1))
    assert all(len({batch_key(s) for s in c}) == 1 for c in chunks)
    # other strategy options: other groups of the strategy, not merged either
    opts = [
        replace(s, strategy_options=(("horizon", 8),)) if s.evader == "random" else s for s in specs
    ]
    chunks = list(batch_chunks(opts, 1024, workers=1))
    assert all(len({batch_key(s) for s in c}) == 1 for c in chunks)
    # other evader options: still the same starts, merged
    eopts = [replace(s, evader_options=(("k", 1),)) if s.evader == "random" else s for s in specs]
    chunks = list(batch_chunks(eopts, 1024, workers=1))
    assert sorted(len(c) for c in chunks if c[0].strategy == "egp-tmpc") == [160]


def test_every_worker_gets_a_chunk_and_large_plans_four() -> None:
    one = list(_plan(40, strategy=("egp-tmpc",)).episodes())  # one merged unit of 80 starts
    assert [len(c) for c in batch_chunks(one, 1024, 1)] == [160]
    # one chunk per worker at least (pieces of at least 16 starts)
    assert [len(c) for c in batch_chunks(one, 1024, 2)] == [80, 80]
    assert [len(c) for c in batch_chunks(one, 1024, 4)] == [40] * 4
    assert [len(c) for c in batch_chunks(one, 1024, 8)] == [32] * 5
    # a large plan: four chunks per worker (pieces of 64 starts), on 2 and 4 workers
    big = list(_plan(256, strategy=("egp-tmpc",)).episodes())  # 512 starts
    assert [len(c) for c in batch_chunks(big, 1024, 2)] == [128] * 8
    sizes = [len(c) for c in batch_chunks(big, 1024, 4)]
    assert sizes == [128] * 8  # 16 would be below 64 starts a piece: as many as allowed
    bigger = list(_plan(1024, strategy=("egp-tmpc",)).episodes())  # 2,048 starts
    assert [len(c) for c in batch_chunks(bigger, 1024, 4)] == [256] * 16


def test_a_finely_cut_unit_shares_the_last_round() -> None:
    """Egp-tmpc's starts in two pieces, the baselines whole: these in the last round."""
    specs = list(_plan(64).episodes())  # groups of 128 starts
    chunks = list(batch_chunks(specs, 1024, workers=2))
    shape = [(c[0].strategy, len(c), tuple(sorted({s.evader for s in c}))) for c in chunks]
    assert shape == [
        ("egp-tmpc", 128, ("random", "straight")),
        ("egp-tmpc", 128, ("random", "straight")),
        ("direct-charge", 128, ("straight",)),
        ("direct-charge", 128, ("random",)),
    ]
    assert {s.replicate for s in chunks[0]} == set(range(32))
    assert {s.replicate for s in chunks[1]} == set(range(32, 64))


def _sweep(plan: Plan, path: Path, executor: object, **kw: object) -> None:
    with ResultStore(path) as store:
        run_sweep(plan, store, executor, **kw)  # type: ignore[arg-type]


def test_a_sweep_of_merged_chunks_stores_the_same_rows(
    tmp_path: Path,
    make_plan: Callable[..., Plan],
    rows_of: Callable[[Path], list[dict[str, str]]],
) -> None:
    plan = make_plan(seeds=3)
    specs = list(plan.episodes())
    # the sweep's chunks do merge egp-tmpc's evaders here
    assert any(len({s.evader for s in c}) == 2 for c in batch_chunks(specs, 1024, 2))
    _sweep(plan, tmp_path / "serial.sqlite", SerialExecutor())
    _sweep(plan, tmp_path / "processes.sqlite", ProcessExecutor(workers=2))
    _sweep(plan, tmp_path / "reference.sqlite", SerialExecutor(), batch=False)
    serial = rows_of(tmp_path / "serial.sqlite")
    assert len(serial) == len(specs)
    assert rows_of(tmp_path / "processes.sqlite") == serial
    assert rows_of(tmp_path / "reference.sqlite") == serial


def test_double_integrator_groups_are_not_merged() -> None:
    """egp-tmpc on double-integrator pursuers (EGPTubeMPCDI) keeps no resets: cut as before."""
    from encircle.experiments.families import MOVING_FAMILIES

    base = Scenario.paper().with_(dynamics="double-integrator", accel_limit=0.3)
    plan = Plan(
        name="moving",
        seeds=40,
        base=base,
        axes=Axes(
            family=MOVING_FAMILIES[:1], strategy=("egp-tmpc",), evader=("straight", "random")
        ),
    )
    specs = list(plan.episodes())
    chunks = list(batch_chunks(specs, 1024, 1))
    # one chunk per evader's group (40 episodes each), none holding both evaders
    assert sorted(len(c) for c in chunks) == [40, 40]
    assert all(len({s.evader for s in c}) == 1 for c in chunks)


@pytest.mark.parametrize(("largest", "workers"), [(0, 1), (-1, 1), (8, 0), (2.5, 1), (True, 1)])
def test_batch_chunks_refuses_sizes_below_one(largest: object, workers: object) -> None:
    from encircle.errors import ValidationError

    specs = list(_plan(seeds=1).episodes())
    with pytest.raises(ValidationError, match=r"(largest|workers) must be an int >= 1"):
        list(batch_chunks(specs, largest, workers))  # type: ignore[arg-type]
