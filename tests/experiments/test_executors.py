"""Playing episodes, and the same rows from the serial, process and Dask executors."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import pytest

from encircle.errors import ValidationError
from encircle.experiments import (
    DaskExecutor,
    ExecutorError,
    Plan,
    ProcessExecutor,
    ResultStore,
    SerialExecutor,
    make_executor,
    play,
    run_sweep,
)
from encircle.experiments.executors import chunk_sizes
from encircle.experiments.store import TIMING_COLUMNS
from encircle.scenario import Scenario
from encircle.simulate import simulate


def _no_timing(row: dict[str, object]) -> dict[str, str]:
    return {k: repr(v) for k, v in row.items() if k not in TIMING_COLUMNS}


def test_play_matches_simulate(make_plan: Callable[..., Plan]) -> None:
    spec = next(iter(make_plan().episodes()))
    result = play(spec)
    episode = simulate(spec.scenario(), spec.strategy, spec.evader, seed=spec.seed)
    assert result.status == "played" and not result.no_egp
    assert result.captured == episode.captured
    assert result.capture_step == episode.capture_step
    assert result.steps == episode.steps
    assert result.encirclement_kept == episode.encirclement_kept
    assert result.first_violation == episode.first_violation
    assert result.min_hull_margin == episode.min_hull_margin
    assert result.solver_failures == episode.solver_failures
    assert result.time_median_us is not None and result.time_median_us > 0
    assert result.time_p99_us is not None and result.time_p99_us >= result.time_median_us
    assert _no_timing(play(spec).as_dict()) == _no_timing(result.as_dict())


def test_no_egp_is_recorded_not_dropped(make_plan: Callable[..., Plan]) -> None:
    spec = next(iter(make_plan().episodes()))
    assert spec.strategy == "egp-tmpc"
    # evader on a hull edge: encircled (closed hull), but no EGP (not strictly inside)
    sc = Scenario(pursuers=[[-50, 0], [50, 0], [50, 60], [-50, 60], [0, 80]], evader=[0, 0])
    result = play(spec, scenario=sc)
    assert result.status == "no-egp" and result.no_egp
    assert not result.captured and result.capture_step is None and result.steps == 0
    assert result.encirclement_kept is None and result.time_median_us is None
    assert "egp-tmpc cannot start" in result.message
    assert result.id == spec.id
    # a baseline plays the same state
    dc = next(s for s in make_plan().episodes() if s.strategy == "direct-charge")
    assert play(dc, scenario=sc).status == "played"


def _sweep(plan: Plan, path: Path, executor: object) -> None:
    with ResultStore(path) as store:
        summary = run_sweep(plan, store, executor, chunk_size=3)  # type: ignore[arg-type]
        assert summary.ran == plan.size and summary.skipped == 0
        assert store.count() == plan.size


@pytest.mark.slow
def test_serial_and_processes_store_identical_rows(
    tmp_path: Path,
    make_plan: Callable[..., Plan],
    rows_of: Callable[[Path], list[dict[str, str]]],
) -> None:
    # small and fast: one family; the test below adds Dask and more episodes
    plan = make_plan(seeds=1, family=("ring",))
    _sweep(plan, tmp_path / "serial.sqlite", SerialExecutor())
    _sweep(plan, tmp_path / "processes.sqlite", ProcessExecutor(workers=2))
    serial = rows_of(tmp_path / "serial.sqlite")
    assert len(serial) == plan.size == 4
    assert rows_of(tmp_path / "processes.sqlite") == serial
    assert len({r["capture_step"] for r in serial}) > 1  # not all alike: could fail


@pytest.mark.slow
def test_serial_processes_and_dask_store_identical_rows(
    tmp_path: Path,
    make_plan: Callable[..., Plan],
    rows_of: Callable[[Path], list[dict[str, str]]],
) -> None:
    plan = make_plan(seeds=2)
    _sweep(plan, tmp_path / "serial.sqlite", SerialExecutor())
    _sweep(plan, tmp_path / "processes.sqlite", ProcessExecutor(workers=2, start_method="spawn"))
    dask = DaskExecutor(local_cluster=True, workers=2)
    _sweep(plan, tmp_path / "dask.sqlite", dask)
    serial = rows_of(tmp_path / "serial.sqlite")
    assert len(serial) == plan.size
    assert {r["id"] for r in serial} == {repr(s.id) for s in plan.episodes()}
    assert rows_of(tmp_path / "processes.sqlite") == serial
    assert rows_of(tmp_path / "dask.sqlite") == serial
    # the rows are not all alike (the comparison could fail)
    assert len({r["capture_step"] for r in serial}) > 1


@pytest.mark.slow
def test_dask_executor_with_an_external_scheduler(
    tmp_path: Path,
    make_plan: Callable[..., Plan],
    rows_of: Callable[[Path], list[dict[str, str]]],
) -> None:
    from distributed import LocalCluster

    plan = make_plan(seeds=1, family=("ring",))
    _sweep(plan, tmp_path / "serial.sqlite", SerialExecutor())
    with LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        executor = make_executor("dask", scheduler=address)
        _sweep(plan, tmp_path / "remote.sqlite", executor)
        assert executor.workers == 2
    assert rows_of(tmp_path / "remote.sqlite") == rows_of(tmp_path / "serial.sqlite")


def test_make_executor_errors() -> None:
    assert isinstance(make_executor("serial"), SerialExecutor)
    assert make_executor("processes", workers=3).workers == 3
    with pytest.raises(ValidationError, match=r"executor must be one of .*'threads'"):
        make_executor("threads")
    with pytest.raises(ValidationError, match="needs executor 'dask'"):
        make_executor("processes", scheduler="tcp://127.0.0.1:8786")
    with pytest.raises(ValidationError, match="serial executor has 1 worker"):
        make_executor("serial", workers=2)
    with pytest.raises(ValidationError, match="workers must be an integer >= 1, got 0"):
        make_executor("processes", workers=0)
    with pytest.raises(ValidationError, match="like 'tcp://HOST:PORT', got 'localhost'"):
        make_executor("dask", scheduler="localhost")
    with pytest.raises(ValidationError, match="workers applies to a local cluster only"):
        make_executor("dask", scheduler="tcp://127.0.0.1:8786", workers=2)


@pytest.mark.slow
def test_unreachable_scheduler_is_a_clear_error(
    tmp_path: Path, make_plan: Callable[..., Plan]
) -> None:
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    executor = DaskExecutor(f"tcp://127.0.0.1:{port}", timeout=1.0)
    with ResultStore(tmp_path / "r.sqlite") as store:
        with pytest.raises(ExecutorError, match=f"cannot start Dask on tcp://127.0.0.1:{port}"):
            run_sweep(make_plan(seeds=1), store, executor)
        assert store.count() == 0


@pytest.mark.slow
def test_resume_in_process_runs_only_the_missing(
    tmp_path: Path,
    make_plan: Callable[..., Plan],
    rows_of: Callable[[Path], list[dict[str, str]]],
) -> None:
    plan = make_plan(seeds=2)
    path = tmp_path / "r.sqlite"
    with ResultStore(path) as store:
        first = run_sweep(plan.select(family="ring"), store)
        assert first.ran == plan.size // 2
        again = run_sweep(plan, store, resume=True)
        assert again.skipped == plan.size // 2 and again.ran == plan.size // 2
        done = run_sweep(plan, store, resume=True)
        assert done.ran == 0 and "nothing to run" in done.describe()
    full = tmp_path / "full.sqlite"
    with ResultStore(full) as store:
        run_sweep(plan, store)
    assert rows_of(path) == rows_of(full)


@pytest.mark.parametrize(
    ("total", "largest", "workers"),
    [(0, 8, 2), (1, 8, 2), (7, 8, 1), (324, 8, 2), (1000, 32, 4), (50, 1, 3)],
)
def test_chunks_shrink_towards_the_end(total: int, largest: int, workers: int) -> None:
    sizes = chunk_sizes(total, largest, workers)
    assert sum(sizes) == total and all(1 <= n <= largest for n in sizes)
    assert sizes == sorted(sizes, reverse=True)  # never grows
    # the last episodes go one by one (at least 4 x workers - 1 of them): no worker is left
    # alone with a long chunk at the end
    tail = min(total, 4 * workers - 1)
    assert sizes[len(sizes) - tail :] == [1] * tail
    if total >= 8 * workers * largest:
        assert sizes[0] == largest  # full chunks while much is left


def test_process_executor_start_method() -> None:
    import multiprocessing

    ex = ProcessExecutor(workers=1)
    expected = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    assert ex.start_method == expected
    with pytest.raises(ValidationError, match="start_method must be 'spawn' or 'forkserver'"):
        ProcessExecutor(workers=1, start_method="fork")


# -- the batched path ----------------------------------------------------------------------


def _near_degenerate_plan() -> Plan:
    """Replicate 8 of this plan is a start whose egp-tmpc tube cannot start (infeasible)."""
    from encircle.experiments import Axes

    return Plan(
        name="batched",
        seeds=10,
        seed=7,
        axes=Axes(
            family=("near-degenerate",),
            strategy=("egp-tmpc", "direct-charge"),
            evader=("random",),
        ),
        base=Scenario.paper().with_(max_steps=60),
    )


def test_a_batched_sweep_stores_the_rows_of_the_per_episode_sweep(
    tmp_path: Path, rows_of: Callable[[Path], list[dict[str, str]]]
) -> None:
    plan = _near_degenerate_plan()
    for name, batch in (("one-by-one", False), ("batched", True)):
        with ResultStore(tmp_path / f"{name}.sqlite") as store:
            run_sweep(plan, store, SerialExecutor(), batch=batch, chunk_size=64)
    reference = rows_of(tmp_path / "one-by-one.sqlite")
    assert len(reference) == plan.size == 20
    assert rows_of(tmp_path / "batched.sqlite") == reference  # row for row, bar timing
    # the comparison covers a recorded failure and different outcomes
    assert {r["status"] for r in reference} == {"'played'", "'infeasible'"}
    assert len({r["capture_step"] for r in reference}) > 2
    with ResultStore(tmp_path / "batched.sqlite", readonly=True) as store:
        batched = store.rows()
    with ResultStore(tmp_path / "one-by-one.sqlite", readonly=True) as store:
        single = store.rows()
    assert all(r["time_median_us"] is None and r["wall_time_s"] > 0 for r in batched)
    assert all(r["time_median_us"] is not None for r in single if r["status"] == "played")


def test_a_group_the_engine_rejects_is_played_one_by_one(make_plan: Callable[..., Plan]) -> None:
    from dataclasses import replace

    from encircle.errors import EpisodeError
    from encircle.experiments.executors import run_chunk

    specs = [s for s in make_plan(seeds=1).episodes() if s.strategy == "direct-charge"]
    bad = [replace(s, strategy_options=(("no_such_option", 1),)) for s in specs]
    with pytest.raises(EpisodeError, match=f"episode {bad[0].id}"):
        run_chunk(bad, batch=True)


def _cut_plan(seeds: int = 40, **axes: object) -> Plan:
    from encircle.experiments import Axes

    # strategies whose groups are cut one by one (egp-tmpc's groups of the same starts are
    # cut together: tests/experiments/test_batch_chunks_affinity.py)
    chosen: dict[str, object] = {
        "family": ("ring", "uniform", "teams"),
        "strategy": ("voronoi", "direct-charge"),
        "evader": ("random", "straight"),
    }
    chosen.update(axes)
    return Plan(name="cut", seeds=seeds, axes=Axes(**chosen))  # type: ignore[arg-type]


def test_batch_chunks_cut_one_key_per_chunk_in_balanced_rounds() -> None:
    from encircle.experiments.executors import batch_chunks, batch_key

    specs = list(_cut_plan().episodes())
    chunks = list(batch_chunks(specs, 20, workers=2))
    flat = [s.id for c in chunks for s in c]
    assert sorted(flat) == sorted(s.id for s in specs) and len(set(flat)) == len(flat)
    for chunk in chunks:
        assert chunk and len({batch_key(s) for s in chunk}) == 1
        assert len(chunk) <= (20 if batch_key(chunk[0]) is not None else 8)
    # 4 groups of 80 (40 replicates x 2 families): 4 rounds of one chunk of 20 per group,
    # the same replicates in each; 160 team episodes (one by one): 40 per round, in 8s
    keyed = [c for c in chunks if batch_key(c[0]) is not None]
    assert [len(c) for c in keyed] == [20] * 16
    for r in range(4):
        reps = {tuple(s.replicate for s in c) for c in keyed[4 * r : 4 * r + 4]}
        assert reps == {tuple(sorted(list(range(10 * r, 10 * r + 10)) * 2))}
    assert [len(c) for c in chunks if batch_key(c[0]) is None] == [8] * 20
    # a round's team chunks come before the next round's batches
    rounds = [k for k, c in enumerate(chunks) if batch_key(c[0]) is not None][::4]
    assert [
        sum(batch_key(c[0]) is None for c in chunks[a:b])
        for a, b in zip(rounds, [*rounds[1:], len(chunks)], strict=True)
    ] == [5] * 4


def test_batch_chunks_keep_a_group_whole_whatever_the_workers() -> None:
    from encircle.experiments.executors import batch_chunks, batch_key

    specs = list(_cut_plan(family=("ring", "uniform")).episodes())
    # no cut below the largest chunk towards the end (a batch's cost is largely per step)
    for workers in (1, 2, 3, 4):
        chunks = list(batch_chunks(specs, 256, workers))
        assert [len(c) for c in chunks] == [80] * 4
        assert len({batch_key(c[0]) for c in chunks}) == 4
    # groups larger than the largest chunk: equal pieces, not 64 + 16
    assert [len(c) for c in batch_chunks(specs, 64, 2)] == [40] * 8
    assert [len(c) for c in batch_chunks(specs, 30, 2)] == [27] * 4 + [27] * 4 + [26] * 4
    # fewer groups than workers: every group cut so that each worker gets a chunk,
    # but not below 16 episodes
    one = [s for s in specs if s.strategy == "direct-charge" and s.evader == "random"]
    assert [len(c) for c in batch_chunks(one, 256, 1)] == [80]
    assert [len(c) for c in batch_chunks(one, 256, 2)] == [40, 40]
    assert [len(c) for c in batch_chunks(one, 256, 3)] == [27, 27, 26]
    assert [len(c) for c in batch_chunks(one, 256, 8)] == [16] * 5
    assert [len(c) for c in batch_chunks(one[:10], 256, 8)] == [10]
    # team families only: chunks of at most 8 that shrink towards the end
    teams = list(_cut_plan(seeds=4, family=("teams",)).episodes())
    sizes = [len(c) for c in batch_chunks(teams, 256, 2)]
    assert sum(sizes) == len(teams) and max(sizes) == 2 and sizes[-1] == 1


def test_batch_chunks_hand_out_each_round_longest_first() -> None:
    from encircle.experiments.executors import (
        EVADER_COST_MS,
        STRATEGY_COST_MS,
        batch_chunks,
        batch_key,
    )

    evaders = ("straight", "dominance", "random", "voronoi-vertex")
    specs = list(_cut_plan(seeds=8, family=("ring", "uniform"), evader=evaders).episodes())
    chunks = list(batch_chunks(specs, 8, workers=2))  # groups of 16: two rounds of 8
    flat = [s.id for c in chunks for s in c]
    assert sorted(flat) == sorted(s.id for s in specs) and len(set(flat)) == len(flat)
    per_round = len({batch_key(s) for s in specs})
    rounds = [chunks[k : k + per_round] for k in range(0, len(chunks), per_round)]
    assert len(rounds) == 2
    for chunk_list in rounds:
        # the cost written out from the tables: strategy's plus evader's, times the size
        costs = [
            len(c) * (STRATEGY_COST_MS[c[0].strategy] + EVADER_COST_MS[c[0].evader])
            for c in chunk_list
        ]
        assert costs == sorted(costs, reverse=True)
        first = chunk_list[0][0]
        assert (first.strategy, first.evader) == ("voronoi", "dominance")
        last = chunk_list[-1][0]
        assert last.strategy == "direct-charge" and last.evader in ("straight", "random")
        # every round holds one piece of every group (a partial sweep stays balanced)
        assert len({batch_key(c[0]) for c in chunk_list}) == per_round


def test_the_rows_do_not_depend_on_workers_or_chunks(
    tmp_path: Path, make_plan: Callable[..., Plan], rows_of: Callable[[Path], list[dict[str, str]]]
) -> None:
    """Bit for bit, whatever the executor, its workers and how the plan is cut."""
    plan = make_plan(seeds=3)
    runs = {
        "serial-whole": (SerialExecutor(), None),
        "serial-small": (SerialExecutor(), 5),
        "processes-3": (ProcessExecutor(workers=3), 4),
    }
    rows = {}
    for name, (executor, chunk) in runs.items():
        path = tmp_path / f"{name}.sqlite"
        with ResultStore(path) as store:
            run_sweep(plan, store, executor, chunk_size=chunk)
        rows[name] = rows_of(path)
    assert len(rows["serial-whole"]) == plan.size
    assert all(r == rows["serial-whole"] for r in rows.values())


def test_the_lower_bound_is_stored_once_per_start(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, make_plan: Callable[..., Plan]
) -> None:
    from encircle.capture_bound import capture_time_bound
    from encircle.experiments import executors
    from encircle.experiments.executors import run_chunk, start_bound

    monkeypatch.setattr(executors, "_BOUNDS", {})
    plan = make_plan(seeds=2, family=("ring",))  # 2 starts x 2 strategies x 2 evaders
    specs = list(plan.episodes())
    rows = run_chunk(specs, batch=True)
    starts = {s.scenario_seed: s.scenario() for s in specs}
    assert len(starts) == 2 and len(executors._BOUNDS) == 2  # computed once per start
    for spec, row in zip(specs, rows, strict=True):
        assert row.capture_bound == capture_time_bound(starts[spec.scenario_seed]).steps >= 1
    assert {r.capture_bound for r in run_chunk(specs[:2], bound=False)} == {None}
    # a sweep stores the same values, serial or with worker processes (which compute them
    # themselves, each for the starts it plays)
    for name, ex in (("serial", SerialExecutor()), ("processes", ProcessExecutor(2))):
        with ResultStore(tmp_path / f"bounds-{name}.sqlite") as store:
            run_sweep(plan, store, ex)
            stored = {r["id"]: r["capture_bound"] for r in store.rows()}
        assert stored == {r.id: r.capture_bound for r in rows}, name
    # where the theorem does not apply: None
    paper = Scenario.paper()
    assert start_bound(paper.with_(input_noise=0.1)) is None
    assert start_bound(paper.with_(dynamics="double-integrator", accel_limit=0.5)) is None
    assert start_bound(paper) == capture_time_bound(paper).steps


def test_a_sweep_that_meets_its_starts_again_keeps_them_from_the_first_episode(
    make_plan: Callable[..., Plan], monkeypatch: pytest.MonkeyPatch
) -> None:
    from encircle.batch._memo import RESETS
    from encircle.experiments.executors import _starts_repeat, run_chunk

    plan = make_plan(seeds=2)
    specs = list(plan.episodes())
    assert _starts_repeat(specs)  # two evaders: every start twice per strategy
    one_evader = [s for s in specs if s.evader == "random"]
    assert not _starts_repeat(one_evader)
    tmpc = [s for s in specs if s.strategy == "egp-tmpc"]
    first = [s for s in tmpc if s.evader == "widest-gap"]
    second = [s for s in tmpc if s.evader == "random"]
    plain = {r.id: r for r in run_chunk(first, batch=True) + run_chunk(second, batch=True)}
    RESETS.clear()
    hits = RESETS.hits
    eager = run_chunk(first, batch=True, repeats=True) + run_chunk(second, batch=True, repeats=True)
    # the second evader's episodes started from copies kept at their first episode
    assert RESETS.hits - hits == len(second) > 0

    def outcome(r: object) -> dict[str, object]:
        return {k: v for k, v in asdict(r).items() if k not in TIMING_COLUMNS}  # type: ignore[call-overload]

    assert len(eager) == len(plain)
    for r in eager:
        assert outcome(r) == outcome(plain[r.id])


def test_an_executor_of_the_earlier_signature_still_runs_a_sweep(
    tmp_path: Path, make_plan: Callable[..., Plan], rows_of: Callable[[Path], list[dict[str, str]]]
) -> None:
    from collections.abc import Iterable, Iterator, Sequence

    from encircle.experiments.executors import run_chunk
    from encircle.experiments.plan import EpisodeSpec
    from encircle.experiments.store import EpisodeResult

    class Old(SerialExecutor):
        def imap_unordered(  # the signature before ``repeats``
            self, chunks: Iterable[Sequence[EpisodeSpec]], *, batch: bool = True, bound: bool = True
        ) -> Iterator[list[EpisodeResult]]:
            for chunk in chunks:
                yield run_chunk(chunk, batch, bound)

    plan = make_plan(seeds=1)  # two evaders: its starts repeat
    for name, ex in (("old", Old()), ("new", SerialExecutor())):
        with ResultStore(tmp_path / f"{name}.sqlite") as store:
            run_sweep(plan, store, ex)
    assert rows_of(tmp_path / "old.sqlite") == rows_of(tmp_path / "new.sqlite")
