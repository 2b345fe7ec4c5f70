"""Running a plan: the episode worker, three executors and the sweep driver.

:func:`play` turns one :class:`~encircle.experiments.plan.EpisodeSpec` into one
:class:`~encircle.experiments.store.EpisodeResult`: it rebuilds the initial state from the
spec's seed, calls :func:`~encircle.simulate.simulate` and keeps the metrics. An episode in
which egp-tmpc finds no encirclement guaranteed partition (``NotEncircledError`` /
``NoEGPError`` from its ``reset``) is recorded with status ``"no-egp"``; a guardian whose
tube cannot start (``InfeasibleError``) as ``"infeasible"``; a QP failure without fallback
(``SolverError``) as ``"solver-error"``. None is dropped. Any other exception is a bug or a
bad plan and stops the sweep (:class:`EpisodeError`, naming the episode).

:func:`play_batch` plays many specs of the same team size, strategy and evader (and
options) at once through the batched engine (:func:`encircle.batch.simulate_batch_table`)
and returns the same results as :func:`play` for each of them, row for row (the timing
columns aside: a batched episode has no per-step controller times, so ``time_median_us``
and ``time_p99_us`` are None, and ``wall_time_s`` is its share of the batch's wall time).
:func:`run_chunk` groups a chunk's specs by :func:`batch_key` and plays each group as one
batch; the team families, and any group the engine raises on (the per-episode path then
names the episode), are played by :func:`play`. Every result also carries the start's
capture-time lower bound (:func:`start_bound`): :func:`play` computes it once per start
and process (in a sweep, each worker for the starts it plays: the driver only writes).

Executors run chunks of specs and yield the chunks' results as they finish:

* :class:`SerialExecutor`: in this process;
* :class:`ProcessExecutor`: a :class:`concurrent.futures.ProcessPoolExecutor` with the
  ``forkserver`` start method where the platform has it, else ``spawn`` (either way no
  state is inherited from the sweep's process, which keeps DAQP and BLAS safe), all cores
  by default, every worker started before the first chunk with one BLAS thread;
* :class:`DaskExecutor`: a Dask ``distributed`` cluster, either an existing scheduler
  (``tcp://HOST:PORT``; the workers need ``encircle`` installed) or a
  :class:`distributed.LocalCluster` of worker processes on the loopback interface; its
  failures (no worker within ``timeout``, a lost scheduler) are one-line
  :class:`ExecutorError` s.

Every executor runs the same :func:`run_chunk` on the same specs, and a spec determines
its result, so all of them store the same rows, bit for bit, except the timing columns.
Each executor keeps at most a few chunks per worker in flight, so a killed sweep loses
little work. With batches (the default) the sweep cuts every chunk from one batch group
(:func:`batch_chunks`), each group into as few chunks as ``--chunk-size`` allows (a batch
cut in two costs up to twice the CPU time: the engine's cost is largely per step of the
batch), taking the groups in turn so that a partial sweep stays balanced over the plan's
cells. The groups of a strategy that memoises its resets (:data:`RESET_MEMO_STRATEGIES`:
egp-tmpc) that meet the same starts against different evaders are cut together, piece
``r`` of each in one chunk (a batch per evader), so that one worker resets each start
once and copies it for the other evaders; ``--chunk-size`` then bounds each batch of such
a chunk (at most 256 starts), and they are cut finer on several workers for balance
(about four chunks per worker, pieces of at least 64 starts). Played one by one
(``--no-batch``), chunks shrink towards the end of a sweep
(:func:`chunk_sizes`) so that the workers finish together.

Why the parallel executors were slower than serial on 2 cores, and what changed: see
``docs/experiments.md`` (Performance) and ``benchmarks/bench_executors.py``.

:func:`run_sweep` skips the episodes already in the store, feeds the rest to an executor
in plan order, and writes each finished chunk in one transaction.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import re
import sys
import time
from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, CancelledError, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, TextIO

import numpy as np

from encircle import kernels
from encircle.batch._memo import MEMO_STRATEGIES
from encircle.errors import (
    EncircleError,
    EpisodeError,
    ExecutorError,
    InfeasibleError,
    NoEGPError,
    NotEncircledError,
    SolverError,
    ValidationError,
)
from encircle.experiments.families import TEAM_FAMILIES
from encircle.experiments.plan import EpisodeSpec, Plan
from encircle.experiments.store import EpisodeResult, ResultStore
from encircle.scenario import Scenario

__all__ = [
    "EXECUTORS",
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_TIMEOUT",
    "WORKER_PRELOAD",
    "default_start_method",
    "EpisodeError",
    "ExecutorError",
    "DEFAULT_BATCH_SIZE",
    "play",
    "play_batch",
    "batch_key",
    "bound_applies",
    "start_bound",
    "run_chunk",
    "chunk_sizes",
    "batch_chunks",
    "RESET_MEMO_STRATEGIES",
    "estimated_cost",
    "STRATEGY_COST_MS",
    "EVADER_COST_MS",
    "Executor",
    "SerialExecutor",
    "ProcessExecutor",
    "DaskExecutor",
    "make_executor",
    "default_workers",
    "MAX_WORKERS",
    "SweepSummary",
    "run_sweep",
]

#: Executor names accepted by :func:`make_executor` and ``encircle sweep --executor``.
EXECUTORS: tuple[str, ...] = ("serial", "processes", "dask")

#: Episodes per chunk: one chunk is one task of a worker and one transaction of the store.
#: Eight episodes of the paper's size take about 0.2 s, long against the per-task overhead
#: of a process pool or Dask (~1 ms) and short enough that a killed sweep loses little.
DEFAULT_CHUNK_SIZE = 8

#: Episodes per chunk with batches (``encircle sweep`` without ``--no-batch``): one chunk is
#: one batch of :func:`encircle.batch.simulate_batch_table` (or a few, when a chunk holds
#: several batch groups), and the engine's cost per episode falls with the batch, whose
#: steps it shares (CPU per episode on paper-family starts, one process: Voronoi against
#: the straight runner 6.4 ms at 64 episodes, 2.9 at 256, 1.3 at 1,000; Direct Charge
#: against widest-gap 3.6 at 256, 1.7 at 1,000; egp-tmpc against widest-gap, fresh starts,
#: 20 ms at 64, 16.5 at 256: see :data:`_MERGED_BATCH`). A
#: batch of 1,024 egp-tmpc episodes holds ~400 MB (its tubes and laws); a killed sweep loses
#: at most the chunks in flight.
DEFAULT_BATCH_SIZE = 1024

#: Chunks in flight per worker of a process pool: enough to keep every worker busy while
#: the driver writes. The pool's workers take the next chunk when they are free.
_IN_FLIGHT_PER_WORKER = 2

#: Chunks in flight per Dask worker with batches. Dask assigns a task to a worker when it
#: is submitted (a task's duration is unknown until one has run), so a second chunk per
#: worker queued behind a long one while the other worker idled at the end of a sweep
#: (measured: 5.3 s of a 49 s sweep of 9 chunks on 2 workers); with one, a worker gets its
#: next chunk when it has returned one (the driver submits it before writing the results:
#: a round trip of milliseconds against seconds of play). Chunks played one by one
#: (``--no-batch``, 8 episodes) are short: :data:`_IN_FLIGHT_PER_WORKER` of them.
_DASK_IN_FLIGHT_PER_WORKER = 1

#: Default seconds a Dask executor waits for its scheduler and for a worker (``--timeout``).
DEFAULT_TIMEOUT = 60.0

#: Seconds between the Dask executor's checks that its cluster still has workers.
_DASK_POLL = 1.0

#: Longest wait for a Dask client or local cluster to close.
_CLOSE_TIMEOUT = 10.0

_SCHEDULER_RE = re.compile(r"^[a-z][a-z0-9+]*://[^\s/]+:\d+$")


def _spec_fields(spec: EpisodeSpec, initial_hull_margin: float) -> dict[str, Any]:
    """The row fields every result (single-evader or team) copies from its spec."""
    from encircle import __version__

    return {
        "id": spec.id,
        "plan": spec.plan,
        "package_version": __version__,
        "family": spec.family,
        "n_pursuers": spec.n_pursuers,
        "speed_ratio": spec.speed_ratio,
        "norm": spec.norm,
        "strategy": spec.strategy,
        "evader": spec.evader,
        "replicate": spec.replicate,
        "scenario_seed": spec.scenario_seed,
        "seed": spec.seed,
        "initial_hull_margin": initial_hull_margin,
    }


def default_workers() -> int:
    """The number of CPU cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def _percentile_us(times: np.ndarray, q: float) -> float | None:
    return float(np.percentile(times, q)) * 1e6 if times.size else None


#: Starts whose bound this process has computed, keyed by what the bound depends on.
_BOUNDS: dict[tuple[Any, ...], int | None] = {}

#: Largest number of starts remembered by :func:`start_bound` (then it starts afresh).
_BOUNDS_LIMIT = 100_000


def bound_applies(scenario: Scenario) -> bool:
    """Whether :func:`encircle.capture_time_bound` is a lower bound for ``scenario``.

    Its theorem (:mod:`encircle.capture_bound`) needs one evader, single-integrator
    pursuers (``p(s) in p(0) + s U``) and no actuation noise (an applied input stays in
    ``U``).
    """
    return (
        scenario.n_evaders == 1
        and not scenario.double_integrator
        and float(scenario.input_noise) == 0.0
    )


def start_bound(scenario: Scenario) -> int | None:
    """The capture-time lower bound of a start (``capture_time_bound(scenario).steps``).

    Computed once per start and process (remembered by the positions, speeds, capture
    radius, norm and ``max_steps``: every strategy and evader of a plan plays the same
    starts). None where :func:`bound_applies` says it does not apply.

    Parameters
    ----------
    scenario : Scenario
        The episode's initial state.

    Returns
    -------
    int or None
        ``steps`` of :func:`encircle.capture_time_bound`: no pursuit strategy captures
        before it against the evader playing the bound's constant escape
        (``max_steps + 1`` when the escape survives ``max_steps``).
    """
    if not bound_applies(scenario):
        return None
    from encircle.capture_bound import capture_time_bound

    p = np.asarray(scenario.pursuers, dtype=float)
    e = np.asarray(scenario.evader, dtype=float)
    key = (
        p.tobytes(),
        e.tobytes(),
        float(scenario.pursuer_speed),
        float(scenario.evader_speed),
        float(scenario.capture_radius),
        scenario.norm,
        int(scenario.max_steps),
    )
    if key not in _BOUNDS:
        if len(_BOUNDS) >= _BOUNDS_LIMIT:
            _BOUNDS.clear()
        # a sweep's computation: under the "auto" kernel backend it runs compiled (a tenth
        # of a millisecond a start instead of two or three; the same integer either way)
        with kernels.batch():
            _BOUNDS[key] = int(capture_time_bound(scenario).steps)
    return _BOUNDS[key]


def play(
    spec: EpisodeSpec, scenario: Scenario | None = None, *, bound: bool = True
) -> EpisodeResult:
    """Play one episode of a plan and return its metrics.

    Parameters
    ----------
    spec : EpisodeSpec
        The episode.
    scenario : Scenario, optional
        The initial state; default :meth:`EpisodeSpec.scenario` (pass one only to study
        a variation: the row then no longer matches the id's seeds).
    bound : bool
        Fill ``capture_bound`` (:func:`start_bound`); False leaves it None.

    Returns
    -------
    EpisodeResult

    Raises
    ------
    EpisodeError
        The strategy, the evader or the simulator raised anything but the recorded
        outcomes (see the module docstring).
    """
    from encircle.evaders import make_evader
    from encircle.geometry import hull_margin
    from encircle.simulate import simulate
    from encircle.strategies import make_strategy

    t0 = time.perf_counter()
    if spec.family in TEAM_FAMILIES:
        return play_teams(spec, scenario)
    try:
        sc = spec.scenario() if scenario is None else scenario
        strategy = make_strategy(spec.strategy, sc, **dict(spec.strategy_options))
        evader = make_evader(spec.evader, **dict(spec.evader_options))
    except (EncircleError, TypeError) as exc:
        raise EpisodeError(f"episode {spec.id}: {exc}") from exc
    common = _spec_fields(spec, hull_margin(sc.pursuers, sc.evader))
    common["capture_bound"] = start_bound(sc) if bound else None
    status = "played"
    try:
        episode = simulate(sc, strategy, evader, seed=spec.seed)
    except (NotEncircledError, NoEGPError) as exc:
        status, message = "no-egp", str(exc)
    except InfeasibleError as exc:
        status, message = "infeasible", str(exc)
    except SolverError as exc:
        status, message = "solver-error", str(exc)
    except Exception as exc:
        raise EpisodeError(f"episode {spec.id}: {type(exc).__name__}: {exc}") from exc
    if status != "played":
        return EpisodeResult(
            **common,
            status=status,
            no_egp=status == "no-egp",
            captured=False,
            capture_step=None,
            steps=0,
            encirclement_kept=None,
            first_violation=None,
            min_hull_margin=None,
            solver_failures=0,
            time_median_us=None,
            time_p99_us=None,
            wall_time_s=time.perf_counter() - t0,
            message=message,
        )
    ct = np.asarray(episode.compute_time, dtype=float)
    return EpisodeResult(
        **common,
        status=status,
        no_egp=False,
        captured=episode.captured,
        capture_step=episode.capture_step,
        steps=episode.steps,
        encirclement_kept=episode.encirclement_kept,
        first_violation=episode.first_violation,
        min_hull_margin=episode.min_hull_margin,
        solver_failures=int(episode.solver_failures),
        time_median_us=_percentile_us(ct, 50),
        time_p99_us=_percentile_us(ct, 99),
        wall_time_s=time.perf_counter() - t0,
    )


def play_teams(
    spec: EpisodeSpec, scenario: Scenario | None = None, *, max_steps: int | None = None
) -> EpisodeResult:
    """Play one episode of a team family (:func:`encircle.teams.simulate_teams`).

    The row's fields read over all evaders: ``captured`` all of them, ``capture_step`` the
    last capture, ``encirclement_kept`` no evader ever outside its own team's hull while
    free (for egp-tmpc: no guarantee lost), ``first_violation`` the first step any evader
    was outside it, ``min_hull_margin`` the smallest margin of any free evader w.r.t. its
    team, ``solver_failures`` summed over the teams, ``initial_hull_margin`` the smallest
    over the evaders. Strategy options are refused (the teams build their strategies from
    the sub-scenarios); evader options go to a team policy or to every single evader.
    """
    from encircle.evaders import TEAM_EVADERS, make_evader, make_team_evader
    from encircle.geometry import hull_margin
    from encircle.teams import simulate_teams

    t0 = time.perf_counter()
    try:
        sc = spec.scenario() if scenario is None else scenario
        if spec.strategy_options:
            raise EpisodeError(
                f"episode {spec.id}: strategy_options are not used by the team families"
            )
        opts = dict(spec.evader_options)
        if spec.evader in TEAM_EVADERS:
            evader: Any = make_team_evader(spec.evader, **opts)
        else:
            evader = [make_evader(spec.evader, **opts) for _ in range(sc.n_evaders)]
    except (EncircleError, TypeError) as exc:
        raise EpisodeError(f"episode {spec.id}: {exc}") from exc
    common = _spec_fields(spec, min(hull_margin(sc.pursuers, e) for e in sc.evader_positions))
    try:
        ep = simulate_teams(sc, spec.strategy, evader, seed=spec.seed, max_steps=max_steps)
    except (NotEncircledError, NoEGPError, InfeasibleError, SolverError) as exc:
        status = (
            "no-egp"
            if isinstance(exc, NoEGPError)
            else ("solver-error" if isinstance(exc, SolverError) else "infeasible")
        )
        return EpisodeResult(
            **common,
            status=status,
            no_egp=status == "no-egp",
            captured=False,
            capture_step=None,
            steps=0,
            encirclement_kept=None,
            first_violation=None,
            min_hull_margin=None,
            solver_failures=0,
            time_median_us=None,
            time_p99_us=None,
            wall_time_s=time.perf_counter() - t0,
            message=str(exc),
        )
    except Exception as exc:
        raise EpisodeError(f"episode {spec.id}: {type(exc).__name__}: {exc}") from exc
    outside = ep.active & ~ep.encircled
    bad = np.flatnonzero(outside.any(axis=1))
    margins = ep.hull_margin[ep.active & ~np.isnan(ep.hull_margin)]
    ct = np.asarray(ep.compute_time, dtype=float)
    return EpisodeResult(
        **common,
        status="played",
        no_egp=False,
        captured=ep.captured,
        capture_step=ep.last_capture_step,
        steps=ep.steps,
        encirclement_kept=not bool(bad.size),
        first_violation=int(bad[0]) if bad.size else None,
        min_hull_margin=float(margins.min()) if margins.size else None,
        solver_failures=int(sum(ep.solver_failures)),
        time_median_us=_percentile_us(ct, 50),
        time_p99_us=_percentile_us(ct, 99),
        wall_time_s=time.perf_counter() - t0,
    )


#: Seconds between a worker process's checks that its parent is still alive.
_PARENT_POLL = 0.5

#: Modules a worker imports before its first chunk: with the ``forkserver`` start method
#: they are imported once, by the fork server, and every worker starts with them loaded
#: (a worker then starts in milliseconds instead of the ~0.7 s of a fresh interpreter).
#: A module that cannot be imported is skipped (the worker imports it when needed).
WORKER_PRELOAD: tuple[str, ...] = (
    "encircle",
    "encircle.experiments.executors",
    "encircle.strategies",
    "encircle.evaders",
)


def _limit_blas_threads() -> None:
    """One BLAS/OpenMP thread per worker process (the workers are the parallelism).

    Through :mod:`threadpoolctl`, which changes the pools of the libraries already loaded
    (environment variables would be too late: NumPy is imported before a worker runs).
    Measured here, the BLAS thread of a worker was idle (the QPs are far below OpenBLAS's
    threading sizes), so this is insurance for other BLAS builds and larger problems, not
    a speed-up; without threadpoolctl installed it is skipped. It changes no result: no
    call in an episode is large enough to be split across threads.
    """
    import importlib

    try:
        threadpoolctl: Any = importlib.import_module("threadpoolctl")
    except ImportError:  # pragma: no cover - optional
        return
    threadpoolctl.threadpool_limits(limits=1)


def _pid_alive(pid: int) -> bool:
    """Whether process ``pid`` runs: it exists and is not a zombie.

    A sweep killed by ``SIGKILL`` stays a zombie until its own parent reaps it, and a
    parent that first reads the sweep's output to its end (``subprocess.run(...,
    capture_output=True)``, ``communicate()``) reaps it only when every holder of those
    pipes has exited, the workers included: so a zombie counts as gone (Linux's
    ``/proc/PID/stat`` state ``Z`` or ``X``), else the workers and the caller would wait
    for each other for ever.
    """
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - someone else's process now
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            stat = f.read()
    except OSError:  # no /proc (not Linux), or it just went: kill(pid, 0) answered
        return True
    state = stat[stat.rfind(b")") + 2 : stat.rfind(b")") + 3]
    return state not in (b"Z", b"X")


def _init_worker(parent_pid: int) -> None:
    """Initializer of pool workers: ignore Ctrl-C, one BLAS thread, end with the sweep.

    Ctrl-C reaches the whole process group; the sweep's process handles it (cancels what
    has not started, keeps what is stored), so workers ignore ``SIGINT``. A pool's workers
    also outlive a parent killed by ``SIGKILL`` (nothing tells them), so each one watches,
    in a daemon thread, for the sweep's process (``parent_pid``) to disappear or for being
    re-parented (a worker forked by the fork server has the server as its parent, and the
    server exits when the sweep's process does), and then exits at once.
    """
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _limit_blas_threads()
    first_parent = os.getppid()

    def watch() -> None:
        while os.getppid() == first_parent and _pid_alive(parent_pid):
            time.sleep(_PARENT_POLL)
        os._exit(1)

    threading.Thread(target=watch, name="encircle-parent-watch", daemon=True).start()


#: How long :meth:`ProcessExecutor.start` waits for its workers to be up, in seconds.
_START_TIMEOUT = 120.0


def _worker_up(directory: str, count: int, parent: int) -> int:
    """A worker's first task: say it is up (a file named by its pid), wait for ``count``.

    Returns the worker's pid once ``count`` workers are up; raises :class:`ExecutorError`
    after :data:`_START_TIMEOUT` seconds (a worker that could not start). Run by the
    sweep's own process ``parent`` (a pool that runs its tasks in place), it has no
    peers to wait for and returns at once.
    """
    pid = os.getpid()
    if pid == parent:
        return pid
    Path(directory, str(pid)).touch()
    deadline = time.monotonic() + _START_TIMEOUT
    while sum(1 for _ in Path(directory).iterdir()) < count:
        if time.monotonic() > deadline:
            raise ExecutorError(f"only some of the {count} worker processes started")
        time.sleep(0.002)
    return pid


def batch_key(spec: EpisodeSpec) -> tuple[Any, ...] | None:
    """What the episodes of one batch share: team size, strategy, evader and their options.

    None for the team families (several evaders: :func:`play_teams`, one by one).
    """
    if spec.family in TEAM_FAMILIES:
        return None
    return (
        spec.n_pursuers,
        spec.strategy,
        spec.evader,
        repr(spec.strategy_options),
        repr(spec.evader_options),
    )


def play_batch(specs: Sequence[EpisodeSpec], *, bound: bool = True) -> list[EpisodeResult]:
    """Play specs of one :func:`batch_key` through the batched engine, in their order.

    Each result equals :func:`play`'s for the same spec in every column but the timing
    ones (``time_median_us``, ``time_p99_us``: None; ``wall_time_s``: the episode's share
    of the batch's wall time). If the engine raises (an error no row records, e.g. a
    strategy's invalid input), the specs are played by :func:`play` one by one, which
    raises the same error as :class:`EpisodeError` naming the episode (or, if they all
    play, warns with a :class:`RuntimeWarning` that the engine could not).

    Parameters
    ----------
    specs : sequence of EpisodeSpec
        Episodes of the same :func:`batch_key` (not None).
    bound : bool
        As for :func:`play`.

    Returns
    -------
    list of EpisodeResult

    Raises
    ------
    ValidationError
        The specs do not share one batch key.
    EpisodeError
        As :func:`play`.
    """
    from encircle.batch import simulate_batch_table
    from encircle.batch.metrics import hull_margins

    if not specs:
        return []
    keys = {batch_key(s) for s in specs}
    if len(keys) != 1 or None in keys:
        raise ValidationError(
            "play_batch needs specs of one batch key (same n_pursuers, strategy, evader and "
            f"options, no team family), got {len(keys)} keys: {sorted(map(str, keys))[:3]}"
        )
    t0 = time.perf_counter()
    head = specs[0]
    try:
        scenarios = [s.scenario() for s in specs]
    except (EncircleError, TypeError):  # pragma: no cover - play names the episode
        return [play(s, bound=bound) for s in specs]
    try:
        table = simulate_batch_table(
            scenarios,
            head.strategy,
            head.evader,
            [s.seed for s in specs],
            strategy_options=dict(head.strategy_options),
            evader_options=dict(head.evader_options),
        )
    except Exception as exc:
        # not a recorded outcome: the per-episode path names the episode (EpisodeError),
        # or succeeds where only the batch failed (an engine limitation: say so)
        results = [play(s, sc, bound=bound) for s, sc in zip(specs, scenarios, strict=True)]
        import warnings

        warnings.warn(
            f"the batched engine raised {type(exc).__name__} ({exc}) on {len(specs)} episodes "
            f"of {head.strategy!r} vs {head.evader!r}; they were played one by one",
            RuntimeWarning,
            stacklevel=2,
        )
        return results
    # the starts' margins in one call: encircle.geometry.hull_margin's values, state by state
    initial = hull_margins(
        np.stack([sc.pursuers for sc in scenarios]),
        np.stack([sc.evader for sc in scenarios]),
        per_state=True,
    ).tolist()
    share = (time.perf_counter() - t0) / len(specs)
    out = []
    for k, (spec, sc) in enumerate(zip(specs, scenarios, strict=True)):
        played = table.status[k] == "played"
        cs, fv = int(table.capture_step[k]), int(table.first_violation[k])
        out.append(
            EpisodeResult(
                **_spec_fields(spec, initial[k]),
                status=table.status[k],
                no_egp=table.status[k] == "no-egp",
                captured=bool(table.captured[k]) if played else False,
                capture_step=cs if played and cs >= 0 else None,
                steps=int(table.steps[k]) if played else 0,
                encirclement_kept=bool(table.encirclement_kept[k]) if played else None,
                first_violation=fv if played and fv >= 0 else None,
                min_hull_margin=float(table.min_hull_margin[k]) if played else None,
                solver_failures=int(table.solver_failures[k]) if played else 0,
                time_median_us=None,
                time_p99_us=None,
                wall_time_s=share,
                message="" if played else table.message[k],
                capture_bound=start_bound(sc) if bound else None,
            )
        )
    return out


def run_chunk(
    specs: Sequence[EpisodeSpec], batch: bool = True, bound: bool = True, repeats: bool = False
) -> list[EpisodeResult]:
    """Play a chunk of episodes (the task every executor runs); results in chunk order.

    Parameters
    ----------
    specs : sequence of EpisodeSpec
        The chunk.
    batch : bool
        Play the specs of each :func:`batch_key` as one batch (:func:`play_batch`); the
        team families and a group of one spec go through :func:`play`. False: every spec
        through :func:`play` (the reference path; it records controller times).
    bound : bool
        Fill ``capture_bound`` (False: None; :func:`run_sweep` passes True, the workers fill it).
    repeats : bool
        The sweep plays each start of these specs more than once (against several
        evaders, say): the batched engine then keeps a start's reset strategy from its
        first episode on (:meth:`encircle.batch._memo.ResetMemo.eager`) rather than its
        second. Only the time changes.
    """
    if not batch:
        return [play(spec, bound=bound) for spec in specs]
    if repeats:
        from encircle.batch._memo import RESETS

        with RESETS.eager():
            return run_chunk(specs, batch, bound)
    groups: dict[tuple[Any, ...] | None, list[int]] = {}
    for k, spec in enumerate(specs):
        groups.setdefault(batch_key(spec), []).append(k)
    out: list[EpisodeResult | None] = [None] * len(specs)
    for key, members in groups.items():
        if key is None or len(members) == 1:
            results = [play(specs[k], bound=bound) for k in members]
        else:
            results = play_batch([specs[k] for k in members], bound=bound)
        for k, r in zip(members, results, strict=True):
            out[k] = r
    return [r for r in out if r is not None]


# -- executors ---------------------------------------------------------------------------


class Executor(ABC):
    """Runs chunks of episodes; use as a context manager around :meth:`imap_unordered`."""

    #: Name used by :func:`make_executor` and in summaries.
    name: str = "executor"

    def __init__(self) -> None:
        self.workers = 1
        #: Whether :meth:`start` has been called and :meth:`close` not yet.
        self.started = False

    def __enter__(self) -> Executor:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
            self.abort()
        else:
            self.close()

    def start(self) -> None:
        """Acquire workers (called by ``__enter__``); subclasses extend."""
        self.started = True

    @property
    def workers_known_before_start(self) -> bool:
        """Whether :attr:`workers` is final before :meth:`start` (True but for a remote cluster).

        A sweep cuts its chunks by the workers: before the start where this is True (so
        that a local pool starts no more processes than chunks, :meth:`expect_chunks`),
        else once started.
        """
        return True

    def expect_chunks(self, count: int) -> None:
        """Say, before :meth:`start`, that the next sweep plays at most ``count`` chunks.

        A local pool then starts at most ``count`` workers (no process without a chunk
        to play; :attr:`workers` is unchanged); the default ignores it. Reset by
        :meth:`close`.
        """
        del count  # nothing to limit here

    def close(self) -> None:
        """Release workers, cancelling chunks not started (called by ``__exit__``)."""
        self.started = False

    def abort(self) -> None:
        """Stop at once, dropping the chunks that are running (``__exit__`` on Ctrl-C).

        The default is :meth:`close`; an executor whose :meth:`close` waits for running
        chunks overrides it, so an interrupted sweep exits promptly (what is stored stays
        stored; the running chunks' episodes are run again by ``--resume``).
        """
        self.close()

    @abstractmethod
    def imap_unordered(
        self,
        chunks: Iterable[Sequence[EpisodeSpec]],
        *,
        batch: bool = True,
        bound: bool = True,
        repeats: bool = False,
    ) -> Iterator[list[EpisodeResult]]:
        """Run every chunk; yield each chunk's results as soon as it is finished.

        ``batch``, ``bound`` and ``repeats`` are passed to :func:`run_chunk`.
        """


class SerialExecutor(Executor):
    """Runs chunks one after the other in this process."""

    name = "serial"

    def imap_unordered(
        self,
        chunks: Iterable[Sequence[EpisodeSpec]],
        *,
        batch: bool = True,
        bound: bool = True,
        repeats: bool = False,
    ) -> Iterator[list[EpisodeResult]]:
        """Run every chunk in order, here."""
        for chunk in chunks:
            yield run_chunk(chunk, batch, bound, repeats)


#: Most worker processes a local pool (``"processes"``, or a local Dask cluster) may start:
#: each is a Python interpreter with numpy and the solvers loaded (some 100 MB), started
#: before the first chunk, so an accidental ``--workers 100000`` would hang the machine.
MAX_WORKERS = 256


def _check_workers(workers: int | None) -> int:
    if workers is None:
        return min(default_workers(), MAX_WORKERS)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValidationError(f"workers must be an integer >= 1, got {workers!r}")
    if workers > MAX_WORKERS:
        raise ValidationError(
            f"workers must be at most {MAX_WORKERS} (MAX_WORKERS: a local pool starts every "
            f"worker process before the first chunk), got {workers!r}"
        )
    return workers


def default_start_method() -> str:
    """``"forkserver"`` where the platform has it (Linux, macOS), else ``"spawn"``."""
    import multiprocessing

    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


class ProcessExecutor(Executor):
    """Runs chunks in local worker processes.

    Parameters
    ----------
    workers : int, optional
        Number of processes, at most :data:`MAX_WORKERS` (default: every core this process
        may use, up to that bound). A sweep that has fewer chunks starts only as many
        processes as chunks (:meth:`expect_chunks`, :attr:`processes`).
    start_method : {"forkserver", "spawn"}, optional
        How workers start (default :func:`default_start_method`). Neither inherits the
        parent's threads or solver state. With ``"forkserver"`` a server process imports
        :data:`WORKER_PRELOAD` once and forks every worker from that state, so the
        workers do not each pay the imports; ``"spawn"`` starts fresh interpreters.

    Notes
    -----
    The pool and its workers are started in :meth:`start` (not at the first chunk), and
    kept for the whole sweep: each worker keeps what it builds once per process (imports,
    the explicit tube laws a QP has met). Each worker runs with one BLAS thread
    (:func:`_limit_blas_threads`).
    """

    name = "processes"

    def __init__(self, workers: int | None = None, start_method: str | None = None) -> None:
        super().__init__()
        self.workers = _check_workers(workers)
        method = default_start_method() if start_method is None else start_method
        if method not in ("spawn", "forkserver"):
            raise ValidationError(
                f"start_method must be 'spawn' or 'forkserver', got {start_method!r}"
            )
        self.start_method = method
        self._pool: ProcessPoolExecutor | None = None
        self._chunk_cap: int | None = None

    def expect_chunks(self, count: int) -> None:
        """Start at most ``count`` processes (at least one) at the next :meth:`start`."""
        self._chunk_cap = max(1, int(count))

    @property
    def processes(self) -> int:
        """The processes :meth:`start` starts: :attr:`workers`, or fewer chunks expected."""
        cap = self._chunk_cap
        return self.workers if cap is None else min(self.workers, cap)

    def start(self) -> None:
        """Start the worker processes (all of them, now).

        A Ctrl-C while they start is held until they are all up (it would otherwise stop
        the sweep with a worker half-started, which then failed with a traceback of its
        own), and then stops the sweep as it does later (:meth:`abort`). The fork server
        is started with ``SIGINT`` ignored, which it and the workers forked from it
        inherit (a terminal's Ctrl-C reaches them all; the sweep's process handles it).
        """
        import signal
        import threading

        held: list[int] = []
        guard = threading.current_thread() is threading.main_thread()
        before = (
            signal.signal(signal.SIGINT, lambda sig, frame: held.append(sig)) if guard else None
        )
        try:
            self._start_pool(guard)
        except ExecutorError:
            if not held:
                raise
        finally:
            if guard:
                signal.signal(signal.SIGINT, before)
        if held:  # a Ctrl-C came while the workers started: it stops the sweep now
            self.abort()
            raise KeyboardInterrupt

    def _start_pool(self, main_thread: bool) -> None:
        import multiprocessing
        import signal

        ctx = multiprocessing.get_context(self.start_method)
        if self.start_method == "forkserver":
            # affects only a fork server not started yet (one per process); harmless else
            ctx.set_forkserver_preload(list(WORKER_PRELOAD))
            if main_thread:  # start it now, ignoring SIGINT, which it keeps through exec
                from multiprocessing import forkserver

                held = signal.signal(signal.SIGINT, signal.SIG_IGN)
                try:
                    forkserver.ensure_running()
                finally:
                    signal.signal(signal.SIGINT, held)
        n = self.processes
        self._pool = ProcessPoolExecutor(
            max_workers=n,
            mp_context=ctx,
            initializer=_init_worker,
            initargs=(os.getpid(),),
        )
        # start every worker now, not one per submitted chunk: a task each that returns
        # only once all n are running (one worker cannot take two of them, so none is
        # left half-started, to fail noisily if the sweep stops at once)
        import tempfile

        try:
            with tempfile.TemporaryDirectory(prefix="encircle-start-") as here:
                futures = [self._pool.submit(_worker_up, here, n, os.getpid()) for _ in range(n)]
                for future in futures:
                    future.result()
        except Exception as exc:
            self.close()
            raise ExecutorError(f"cannot start {n} worker processes: {exc}") from exc
        super().start()

    def close(self) -> None:
        """Stop the workers; chunks not started are cancelled."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        self._chunk_cap = None
        super().close()

    def abort(self) -> None:
        """Stop now: cancel what has not started and end the workers, running chunks and all.

        Workers ignore ``SIGINT`` (:func:`_init_worker`), so after a Ctrl-C a waiting
        :meth:`close` would let every running chunk (thousands of episodes, a minute and
        more) finish only to drop its results; the workers are terminated instead.
        """
        pool = self._pool
        if pool is not None:
            processes = list((getattr(pool, "_processes", None) or {}).values())
            # the queues' feeder threads may be blocked writing a chunk into a pipe that no
            # worker will read again: exit (and the pool's own clean-up) must not wait for them
            for name in ("_call_queue", "_result_queue"):
                with contextlib.suppress(Exception):
                    getattr(pool, name).cancel_join_thread()
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in processes:
                with contextlib.suppress(Exception):
                    proc.terminate()
            for proc in processes:
                with contextlib.suppress(Exception):
                    proc.join(timeout=5.0)
            self._pool = None
        self._chunk_cap = None
        Executor.close(self)

    def imap_unordered(
        self,
        chunks: Iterable[Sequence[EpisodeSpec]],
        *,
        batch: bool = True,
        bound: bool = True,
        repeats: bool = False,
    ) -> Iterator[list[EpisodeResult]]:
        """Run the chunks on the pool, a few per worker in flight."""
        from concurrent.futures.process import BrokenProcessPool

        if self._pool is None:
            raise ExecutorError("ProcessExecutor used outside its context (call start())")
        pool = self._pool
        source = iter(chunks)
        limit = _IN_FLIGHT_PER_WORKER * self.workers
        pending: set[Future[list[EpisodeResult]]] = set()

        def refill() -> None:
            for chunk in itertools.islice(source, limit - len(pending)):
                pending.add(
                    pool.submit(run_chunk, list(chunk), batch, bound, *((True,) if repeats else ()))
                )

        refill()
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                pending.difference_update(done)
                refill()  # before the driver writes and fills in bounds (seconds at times)
                for future in done:
                    yield future.result()
        except BrokenProcessPool as exc:
            raise ExecutorError(f"a worker process died: {exc}") from exc
        finally:
            for future in pending:
                future.cancel()


def _check_timeout(timeout: float) -> float:
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)):
        raise ValidationError(f"timeout must be a number > 0, got {timeout!r}")
    if not (math.isfinite(timeout) and timeout > 0):
        raise ValidationError(f"timeout must be a number > 0, got {timeout!r}")
    return float(timeout)


class _QuietDask:
    """Raise every ``distributed`` logger to CRITICAL while a sweep uses Dask, then restore.

    When a scheduler goes away, ``distributed`` logs its reconnection attempts and their
    tracebacks (some 60 lines) before the sweep can say what happened; the sweep reports
    the loss itself, in one line (:class:`ExecutorError`).
    """

    def __init__(self) -> None:
        import logging

        self._saved: dict[str, int] = {}
        names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] == "distributed"]
        for name in ["distributed", *names]:
            logger = logging.getLogger(name)
            self._saved[name] = logger.level
            logger.setLevel(logging.CRITICAL)

    def restore(self) -> None:
        import logging

        for name, level in self._saved.items():
            logging.getLogger(name).setLevel(level)
        self._saved.clear()


def _reason(exc: BaseException) -> str:
    """One short line: the exception's type and message (Dask's cancellations: the reason)."""
    text = " ".join(str(exc).split())
    if isinstance(exc, CancelledError):
        found = re.search(r"reason: ([\w-]+)", text)
        return f"its chunks were cancelled ({found.group(1) if found else 'no reason given'})"
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


#: Dask settings of a local cluster's workers (see :func:`_local_cluster_config`).
DASK_LOCAL_CONFIG: dict[str, Any] = {
    "distributed.worker.multiprocessing-method": "forkserver",
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
}


@contextlib.contextmanager
def _local_cluster_config() -> Iterator[None]:
    """Start a local cluster's workers from a fork server, without the sampling profiler.

    Measured on 2 cores: a local cluster's two spawned workers each imported
    ``distributed``, NumPy, SciPy and encircle (about 7 s of CPU for the cluster with
    its first chunk), and each worker's statistical profiler (a stack sample every 10 ms)
    and GIL monitor, and the event-loop watchdogs of its five processes (a "tick" every
    20 ms, a memory check every 100 ms, a system monitor every 0.5 s), kept about a fifth
    of a core busy even while idle (0.22 s of CPU per second). With ``forkserver`` (where
    the platform has it) one server imports ``distributed`` and :data:`WORKER_PRELOAD`
    once and the workers are forked from it (about 4 s of CPU to start); the profiler (the
    dashboard's, which a local cluster here does not serve) and the GIL monitor are off
    and the watchdogs run every second or two (0.05 s of CPU per second idle). The
    settings apply to the cluster this executor starts; nothing else is changed.
    """
    import multiprocessing

    import dask

    settings = dict(DASK_LOCAL_CONFIG)
    if "forkserver" not in multiprocessing.get_all_start_methods():  # pragma: no cover
        settings.pop("distributed.worker.multiprocessing-method")
    with dask.config.set(settings):
        if "distributed.worker.multiprocessing-method" in settings:
            import distributed.utils

            # distributed's context (its first call sets distributed's own preload list),
            # then our modules too; a fork server already running (e.g. a process
            # executor's) keeps the modules it has
            get_mp_context: Any = distributed.utils.get_mp_context
            get_mp_context().set_forkserver_preload(["distributed", *WORKER_PRELOAD])
        yield


class DaskExecutor(Executor):
    """Runs chunks on a Dask ``distributed`` cluster.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler, ``tcp://HOST:PORT``. Its workers must be able to
        import the same version of ``encircle``.
    local_cluster : bool
        Start a :class:`distributed.LocalCluster` instead: ``workers`` single-threaded
        worker processes on ``127.0.0.1``, no dashboard. Exactly one of ``scheduler`` and
        ``local_cluster`` must be given.
    workers : int, optional
        Workers of the local cluster, at most :data:`MAX_WORKERS` (default: every core, up
        to that bound); not allowed with ``scheduler`` (the cluster has the workers it has).
    timeout : float
        Seconds (> 0) to wait for the scheduler to answer, for a first worker to join it,
        and, during the sweep, for a cluster that has lost all its workers to get one
        back. Each wait that runs out is an :class:`ExecutorError`. Default
        :data:`DEFAULT_TIMEOUT`.

    Notes
    -----
    Failures are reported in one line (:class:`ExecutorError`), the logs ``distributed``
    would print being silenced while the executor is open: a scheduler that cannot be
    reached, that no worker joins, that dies or drops the connection mid-sweep, a cluster
    left without workers, a chunk whose workers kept dying (``KilledWorker``). The chunks
    already stored stay stored (``--resume`` continues).
    """

    name = "dask"

    def __init__(
        self,
        scheduler: str | None = None,
        *,
        local_cluster: bool = False,
        workers: int | None = None,
        timeout: float = DEFAULT_TIMEOUT,
    ) -> None:
        super().__init__()
        if (scheduler is None) == (not local_cluster):
            raise ValidationError(
                "DaskExecutor needs exactly one of scheduler='tcp://HOST:PORT' and "
                f"local_cluster=True, got scheduler={scheduler!r}, local_cluster={local_cluster}"
            )
        if scheduler is not None:
            if not isinstance(scheduler, str) or not _SCHEDULER_RE.match(scheduler):
                raise ValidationError(
                    f"scheduler must be an address like 'tcp://HOST:PORT', got {scheduler!r}"
                )
            if workers is not None:
                raise ValidationError(
                    "workers applies to a local cluster only; a scheduler at "
                    f"{scheduler!r} has its own workers"
                )
        self.scheduler = scheduler
        self.local_cluster = local_cluster
        self.workers = _check_workers(workers)
        self.timeout = _check_timeout(timeout)
        self._client: Any = None
        self._cluster: Any = None
        self._chunk_cap: int | None = None
        self._quiet: _QuietDask | None = None

    @property
    def workers_known_before_start(self) -> bool:
        """False for a remote scheduler: its workers are counted when connected."""
        return self.scheduler is None

    def expect_chunks(self, count: int) -> None:
        """A local cluster starts at most ``count`` workers (at least one) at :meth:`start`."""
        self._chunk_cap = max(1, int(count))

    @property
    def where(self) -> str:
        """The scheduler's address, or ``"a local cluster"`` before it has one."""
        if self.scheduler is not None:
            return self.scheduler
        if self._cluster is not None:
            return f"the local cluster at {self._cluster.scheduler_address}"
        return "a local cluster"

    def start(self) -> None:
        """Connect to the scheduler (or start the local cluster) and wait for a worker."""
        import logging

        import distributed

        # distributed is only partly typed; its constructors are used as untyped callables
        Client: Any = distributed.Client
        LocalCluster: Any = distributed.LocalCluster

        self._quiet = _QuietDask()
        try:
            if self.scheduler is not None:
                self._client = Client(self.scheduler, timeout=self.timeout)
            else:
                with _local_cluster_config():
                    cap = self._chunk_cap
                    self._cluster = LocalCluster(
                        n_workers=self.workers if cap is None else min(self.workers, cap),
                        threads_per_worker=1,
                        processes=True,
                        host="127.0.0.1",
                        dashboard_address=None,
                        silence_logs=logging.ERROR,
                    )
                self._client = Client(self._cluster, timeout=self.timeout)
        except (OSError, TimeoutError) as exc:
            self.close()
            raise ExecutorError(f"cannot start Dask on {self.where}: {exc}") from exc
        try:
            self._client.wait_for_workers(1, timeout=self.timeout)
            threads = self._client.nthreads()
        except TimeoutError as exc:
            where = self.where
            self.close()
            raise ExecutorError(
                f"no Dask worker joined the scheduler at {where} within {self.timeout:g} s "
                "(start workers with `dask worker ADDRESS`, or wait longer with --timeout)"
            ) from exc
        except (OSError, CancelledError) as exc:
            where = self.where
            self.close()
            raise ExecutorError(f"lost the Dask scheduler at {where}: {_reason(exc)}") from exc
        if self.scheduler is not None:
            self.workers = max(1, sum(int(n) for n in threads.values()))
        super().start()

    def close(self) -> None:
        """Disconnect; a local cluster is shut down. Dask's logs are restored."""
        import contextlib

        if self._client is not None:
            with contextlib.suppress(Exception):
                self._client.close(timeout=min(self.timeout, _CLOSE_TIMEOUT))
            self._client = None
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close(timeout=min(self.timeout, _CLOSE_TIMEOUT))
            self._cluster = None
        self._chunk_cap = None
        if self._quiet is not None:
            self._quiet.restore()
            self._quiet = None
        super().close()

    def _live_workers(self) -> int:
        return len(self._client.nthreads())

    def imap_unordered(
        self,
        chunks: Iterable[Sequence[EpisodeSpec]],
        *,
        batch: bool = True,
        bound: bool = True,
        repeats: bool = False,
    ) -> Iterator[list[EpisodeResult]]:
        """Submit the chunks, a few per worker in flight, and yield results as they come.

        Raises
        ------
        ExecutorError
            The scheduler was lost, the cluster had no worker for ``timeout`` seconds, or a
            chunk's workers kept dying.
        """
        import distributed

        client = self._client
        if client is None:
            raise ExecutorError("DaskExecutor used outside its context (call start())")
        wait_any: Any = distributed.wait
        killed: type[BaseException] = distributed.KilledWorker
        source = iter(chunks)
        limit = (_DASK_IN_FLIGHT_PER_WORKER if batch else _IN_FLIGHT_PER_WORKER) * self.workers
        live: set[Any] = set()

        def refill() -> None:
            for chunk in itertools.islice(source, limit - len(live)):
                live.add(
                    client.submit(
                        run_chunk,
                        list(chunk),
                        batch,
                        bound,
                        *((True,) if repeats else ()),
                        pure=False,
                    )
                )

        workerless_since: float | None = None
        try:
            refill()
            while live:
                try:
                    done = wait_any(live, timeout=_DASK_POLL, return_when="FIRST_COMPLETED").done
                except TimeoutError:
                    if self._live_workers():
                        workerless_since = None
                    elif workerless_since is None:
                        workerless_since = time.monotonic()
                    elif time.monotonic() - workerless_since > self.timeout:
                        raise ExecutorError(
                            f"the Dask cluster at {self.where} has had no worker for "
                            f"{self.timeout:g} s (--timeout); its workers died or left"
                        ) from None
                    continue
                live.difference_update(done)
                refill()  # before the driver writes and fills in bounds (seconds at times)
                for future in done:
                    results: list[EpisodeResult] = future.result()
                    future.release()
                    yield results
        except killed as exc:
            raise ExecutorError(
                f"Dask workers at {self.where} kept dying while running a chunk: {_reason(exc)}"
            ) from exc
        except (OSError, CancelledError, TimeoutError) as exc:
            raise ExecutorError(f"lost the Dask scheduler at {self.where}: {_reason(exc)}") from exc
        finally:
            for future in live:
                future.cancel()


def make_executor(
    name: str = "processes",
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    local_cluster: bool = False,
    timeout: float | None = None,
) -> Executor:
    """An executor by name.

    Parameters
    ----------
    name : {"serial", "processes", "dask"}
        Which executor.
    workers : int, optional
        Processes (``"processes"``) or local-cluster workers (``"dask"``), at most
        :data:`MAX_WORKERS` (a :class:`~encircle.errors.ValidationError` beyond).
    scheduler : str, optional
        ``"dask"`` only: the scheduler's address.
    local_cluster : bool
        ``"dask"`` only: start a local cluster.
    timeout : float, optional
        ``"dask"`` only: seconds to wait for the scheduler and for a worker (default
        :data:`DEFAULT_TIMEOUT`; see :class:`DaskExecutor`).

    Returns
    -------
    Executor
    """
    if name not in EXECUTORS:
        raise ValidationError(f"executor must be one of {list(EXECUTORS)}, got {name!r}")
    if name != "dask" and (scheduler is not None or local_cluster):
        raise ValidationError(
            f"a scheduler or a local cluster needs executor 'dask', got executor {name!r}"
        )
    if name != "dask" and timeout is not None:
        raise ValidationError(f"timeout applies to executor 'dask' only, got executor {name!r}")
    if name == "serial":
        if workers not in (None, 1):
            raise ValidationError(f"the serial executor has 1 worker, got workers={workers!r}")
        return SerialExecutor()
    if name == "processes":
        return ProcessExecutor(workers)
    if scheduler is None and not local_cluster:
        local_cluster = True
    return DaskExecutor(
        scheduler,
        local_cluster=local_cluster,
        workers=workers,
        timeout=DEFAULT_TIMEOUT if timeout is None else timeout,
    )


# -- the sweep driver --------------------------------------------------------------------


@dataclass(frozen=True)
class SweepSummary:
    """What a sweep did.

    Attributes
    ----------
    plan : str
        Plan name.
    store : str
        Path of the results store.
    executor : str
        Executor name.
    workers : int
        Its number of workers.
    total : int
        Episodes in the plan.
    skipped : int
        Episodes of the plan already stored before this run (resumed).
    ran : int
        Episodes run by this sweep.
    seconds : float
        Wall time of this sweep, worker start-up included.
    plan_total, plan_stored : int, optional
        When the sweep ran a selection (:meth:`~encircle.experiments.plan.Plan.select`,
        ``--only``) of the plan the store records: that plan's episodes, and how many of
        them the store holds after the sweep (``total`` and ``skipped`` then count the
        selection's). None otherwise.
    """

    plan: str
    store: str
    executor: str
    workers: int
    total: int
    skipped: int
    ran: int
    seconds: float
    plan_total: int | None = None
    plan_stored: int | None = None

    @property
    def episodes_per_second(self) -> float:
        """Episodes run per second of wall time (``nan`` when nothing ran)."""
        return self.ran / self.seconds if self.ran and self.seconds > 0 else math.nan

    def describe(self) -> str:
        """One line: counts (the whole plan's first), time and episodes per second."""
        done = self.skipped + self.ran
        if self.plan_total is not None and self.plan_stored is not None:
            head = (
                f"plan {self.plan!r}: {self.plan_stored}/{self.plan_total} episodes stored; "
                f"the selection's {done}/{self.total}"
            )
        else:
            head = f"plan {self.plan!r}: {done}/{self.total} episodes stored"
        if self.skipped:
            head += f" ({self.skipped} from before)"
        if not self.ran:
            return f"{head}; nothing to run"
        workers = "1 worker" if self.workers == 1 else f"{self.workers} workers"
        return (
            f"{head}; ran {self.ran} in {self.seconds:.1f} s: "
            f"{self.episodes_per_second:.1f} episodes/s ({self.executor}, {workers})"
        )


#: Guided chunking: a chunk is at most this fraction of what is left per worker.
_CHUNKS_PER_WORKER_LEFT = 4


def chunk_sizes(total: int, largest: int, workers: int) -> list[int]:
    """Sizes of the chunks a sweep cuts ``total`` episodes into (guided self-scheduling).

    Each chunk takes ``ceil(left / (4 * workers))`` episodes, at most ``largest`` and at
    least 1: full-size chunks while much is left, smaller ones towards the end, so that
    the workers finish together instead of one of them playing a last long chunk alone
    (episode costs vary from milliseconds to a second: a chunk of the plan's slowest
    combination can take ten times an average one).

    Parameters
    ----------
    total : int
        Episodes to run.
    largest : int
        The chunk size asked for (``--chunk-size``).
    workers : int
        The executor's workers.

    Returns
    -------
    list of int
        Positive sizes that add up to ``total``.
    """
    sizes = []
    left = total
    while left > 0:
        size = max(1, min(largest, math.ceil(left / (_CHUNKS_PER_WORKER_LEFT * workers))))
        sizes.append(size)
        left -= size
    return sizes


def _chunks(
    specs: Sequence[EpisodeSpec], size: int, workers: int = 1
) -> Iterator[list[EpisodeSpec]]:
    start = 0
    for n in chunk_sizes(len(specs), size, workers):
        yield list(specs[start : start + n])
        start += n


#: Smallest batch :func:`batch_chunks` cuts a group into to give every worker a chunk.
_SMALLEST_BATCH = 16

#: Strategies whose batched player keeps a start's reset strategy in the process's memo
#: (:data:`encircle.batch._memo.RESETS`: ``_EGPTubeMPC`` of :mod:`encircle.batch.strategies`),
#: so that a process that plays a start against several evaders resets it once and copies
#: it for the others (a reset about 10 ms, a copy about 1 ms). :func:`batch_chunks` cuts the
#: groups of such a strategy that meet the same starts together. Only the chunks depend on
#: it, never a result (a strategy listed here that does not memoise only gets other chunks).
RESET_MEMO_STRATEGIES: tuple[str, ...] = MEMO_STRATEGIES

#: Most starts per batch in a chunk of merged groups (:func:`batch_chunks`): each group's
#: piece is one batch, and the memo must still hold a start's reset when the chunk's last
#: batch meets it (:data:`encircle.batch._memo.MEMO_BYTES`: some 980 egp-tmpc starts; the
#: law memo, 8,192 laws). Egp-tmpc's CPU per episode falls with the batch (paper-claim
#: starts against widest-gap, one process, fresh starts: 37 ms at 16, 27 at 32, 20 at 64,
#: 18 at 128, 16.5 at 256; 2026-12), so the pieces are not cut smaller than needed.
_MERGED_BATCH = 256

#: Fewest starts per piece when :func:`batch_chunks` cuts merged groups finer for balance
#: over the workers (below it a batch's fixed cost per step weighs: see above).
_MERGED_SMALLEST = 64

#: Chunks per worker that the merged groups of a parallel sweep aim at, by estimated cost.
_MERGED_CHUNKS_PER_WORKER = 4


def _split(n: int, pieces: int) -> list[int]:
    """``n`` cut into ``pieces`` consecutive sizes that differ by at most one."""
    return [n // pieces + (1 if k < n % pieces else 0) for k in range(pieces)]


def _rounds_of(pieces: int, rounds: int) -> list[int]:
    """The round of each of ``pieces`` pieces spread over ``rounds`` (piece k of ``rounds``: k).

    A group with fewer pieces has its pieces in the later rounds (its last in the last
    round), so the last round holds a piece of every group, longest first: no long chunk of
    a finely cut group is left to play alone at the end.
    """
    return [-(-(k + 1) * rounds // pieces) - 1 for k in range(pieces)]


def _merged_groups(
    groups: dict[tuple[Any, ...] | None, list[EpisodeSpec]],
) -> list[list[tuple[Any, ...]]]:
    """The batch groups :func:`batch_chunks` cuts together (two or more each, plan order).

    Groups merge when their strategy is in :data:`RESET_MEMO_STRATEGIES`, their keys differ
    only in the evader and its options, and their specs meet the same starts in the same
    order (position by position the same :meth:`EpisodeSpec.start_key`: what
    :meth:`EpisodeSpec.scenario` is drawn from).
    """
    sets: dict[tuple[Any, ...], list[tuple[Any, ...]]] = {}
    for key, queue in groups.items():
        if key is None or key[1] not in RESET_MEMO_STRATEGIES:
            continue
        if any(s.base is not None and s.base.double_integrator for s in queue):
            continue  # double-integrator pursuers: EGPTubeMPCDI, whose resets are not kept
        starts = tuple(_start_of(s) for s in queue)
        sets.setdefault((key[0], key[1], key[3], starts), []).append(key)
    return [members for members in sets.values() if len(members) > 1]


def batch_chunks(
    specs: Sequence[EpisodeSpec], largest: int, workers: int = 1
) -> Iterator[list[EpisodeSpec]]:
    """Cut specs into chunks of batch groups (:func:`batch_key`), as few and as large as possible.

    The specs are grouped by batch key (each group in the given order, i.e. the plan's:
    replicate by replicate). Every group is cut into the fewest chunks of at most
    ``largest`` episodes, of equal sizes (within one), and into more only if the sweep
    would otherwise have fewer chunks than ``workers``: then every group into the same
    number of pieces, none below ``min(largest, 16)`` episodes. The chunks are taken from
    the groups in rounds (the first piece of every group, then the second, ...), so that a
    partial sweep stays balanced over the plan's cells (every group of a plan has the same
    number of episodes per replicate: a round covers the same replicates in every group;
    a group cut into fewer pieces than another has them in the later rounds, its last in
    the last round). Within a round the chunks come longest first, by
    :func:`estimated_cost` of their episodes (measured on paper-claim at 64 seeds, 2
    workers: in plan order the last chunk, of the dominance evader, ran alone for 22.5 s
    of a 111 s sweep).

    Groups that differ only in the evader (and its options), of a strategy in
    :data:`RESET_MEMO_STRATEGIES`, whose specs meet the same starts in the same order
    (single-integrator pursuers: the double integrator's strategy keeps no resets),
    are *merged*: cut into the same pieces, piece ``r`` of each of them in one chunk (one
    batch per group), so that one worker meets every evader of a start and resets it once
    (the memo of :func:`run_chunk` with ``repeats``; in a 2-worker sweep the pieces of
    such groups went to both workers, and each worker reset each start several times). For
    merged groups ``largest`` bounds each batch of a chunk, not the chunk: a piece holds at
    most ``min(largest, 256)`` starts (the memo must still hold a start when the chunk's
    last batch meets it), and a chunk of ``E`` merged groups up to ``E`` times that. With
    more than one worker, merged groups are cut into more pieces until each of their
    chunks is estimated (:func:`estimated_cost`) at most a quarter of a worker's share of
    the sweep (some four chunks per worker), none below 64 starts, and at most a whole
    share, none below ``min(largest, 16)`` starts; and, as the other groups, so that every
    worker gets a chunk (none below 16).

    A group is not cut smaller towards the end of a sweep (as :func:`chunk_sizes` does for
    episodes played one by one): the batched engine plays a batch in lock-step, and much of
    its cost is per step of the batch, not per episode. Measured on paper-claim's groups of
    240 episodes (60 seeds), in one process: Voronoi against widest-gap took 15 to 20 ms
    of CPU per episode as one batch, 31 ms as two halves, 47 ms as four quarters (direct
    charge alike). The guided cut of a 2-worker sweep (chunks of ``left / 8``) cost its
    workers 16 % more CPU per episode than the serial sweep's chunks, and the serial sweep
    5 % more than whole groups.
    Specs of the team families (key None: played one by one) go in chunks of at most
    :data:`DEFAULT_CHUNK_SIZE`, spread evenly over the rounds.

    Parameters
    ----------
    specs : sequence of EpisodeSpec
        Episodes to run.
    largest : int
        Largest chunk (``--chunk-size``); for merged groups the largest batch of a chunk.
    workers : int
        The executor's workers.

    Yields
    ------
    list of EpisodeSpec
        Non-empty chunks that hold every spec once.

    Raises
    ------
    ValidationError
        ``largest`` or ``workers`` is not an int >= 1.
    """
    for what, value in (("largest", largest), ("workers", workers)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValidationError(f"{what} must be an int >= 1, got {value!r}")
    groups: dict[tuple[Any, ...] | None, list[EpisodeSpec]] = {}
    for spec in specs:
        groups.setdefault(batch_key(spec), []).append(spec)
    teams = groups.get(None, [])
    batched = [key for key in groups if key is not None]
    if not batched:
        start = 0
        for n in chunk_sizes(len(teams), min(largest, DEFAULT_CHUNK_SIZE), workers):
            yield teams[start : start + n]
            start += n
        return
    floor = min(largest, _SMALLEST_BATCH)
    # one chunk per worker at least: every group in the same number of pieces
    wanted = math.ceil(workers / (len(batched) + (1 if teams else 0)))
    merged = _merged_groups(groups)
    in_merged = {key for members in merged for key in members}
    # units: what is cut into chunks (a group, merged groups, the team specs)
    singles = [key for key in batched if key not in in_merged]
    units: list[list[tuple[Any, ...] | None]] = [[key] for key in singles]
    pieces: dict[tuple[Any, ...] | None, list[int]] = {}
    for group in singles:
        n = len(groups[group])
        pieces[group] = _split(n, max(math.ceil(n / largest), min(wanted, n // floor), 1))
    if merged:
        total = sum(estimated_cost(s) for s in specs)
        share = math.ceil(workers / (len(singles) + len(merged) + (1 if teams else 0)))
        for members in merged:
            units.append(list(members))
            n = len(groups[members[0]])
            bound = min(largest, _MERGED_BATCH)
            count = max(math.ceil(n / bound), min(share, n // floor), 1)
            if workers > 1 and total > 0:
                cost = sum(n * estimated_cost(groups[key][0]) for key in members)
                # no chunk above a worker's share of the sweep (pieces down to 16 starts),
                # none above a quarter of it (pieces down to 64 starts)
                whole = math.ceil(workers * cost / total)
                aim = math.ceil(_MERGED_CHUNKS_PER_WORKER * workers * cost / total)
                count = max(
                    count,
                    min(whole, n // floor),
                    min(aim, n // min(bound, _MERGED_SMALLEST)),
                )
            for key in members:
                pieces[key] = _split(n, count)
    rounds = max(len(p) for p in pieces.values())
    if teams:
        portions = _split(len(teams), min(rounds, len(teams)))
        pieces[None] = portions
        units.append([None])
    # per round: (estimated cost, chunk)
    plays: list[list[tuple[float, list[EpisodeSpec]]]] = [[] for _ in range(rounds)]
    order = {key: k for k, key in enumerate(groups)}
    units.sort(key=lambda unit: order[unit[0]])  # the groups' order, as the plan's
    for unit in units:
        cursor = 0
        head = pieces[unit[0]]
        where = _rounds_of(len(head), rounds) if unit[0] is not None else range(len(head))
        for r, n in zip(where, head, strict=True):
            if unit[0] is None:
                for k in range(cursor, cursor + n, DEFAULT_CHUNK_SIZE):
                    chunk = teams[k : min(k + DEFAULT_CHUNK_SIZE, cursor + n)]
                    plays[r].append((len(chunk) * estimated_cost(chunk[0]), chunk))
            else:
                chunk, cost = [], 0.0
                for member in unit:
                    part = groups[member][cursor : cursor + n]
                    chunk.extend(part)
                    cost += len(part) * estimated_cost(part[0])
                plays[r].append((cost, chunk))
            cursor += n
    for this_round in plays:
        # longest first (stable): the round's last chunks are its cheap ones, so no worker
        # plays a long chunk alone at the end of the sweep
        this_round.sort(key=lambda item: -item[0])
        yield from (chunk for _, chunk in this_round)


#: Rough CPU milliseconds per episode of the built-in strategies and evaders' own work in
#: a batch (``benchmarks/bench_cells.py`` on paper-claim, N = 5, batches of 256, 2026-12):
#: the order in which :func:`batch_chunks` hands out a round's chunks, longest first. Only
#: the order depends on it, never a result; a name not listed costs the default.
STRATEGY_COST_MS: dict[str, float] = {
    "egp-tmpc": 20.0,
    "egp-tmpc-paper": 20.0,
    "voronoi": 2.0,
    "direct-charge": 1.0,
}
EVADER_COST_MS: dict[str, float] = {
    "straight": 0.0,
    "random": 0.0,
    "zigzag": 0.0,
    "flee-nearest": 0.5,
    "max-min": 3.0,
    "widest-gap": 4.0,
    "repulsion": 4.0,
    "voronoi-centroid": 8.0,
    "voronoi-vertex": 9.0,
    "dominance": 70.0,
    "lookahead": 420.0,
}
_DEFAULT_STRATEGY_COST_MS = 10.0
_DEFAULT_EVADER_COST_MS = 5.0


def estimated_cost(spec: EpisodeSpec) -> float:
    """Rough CPU milliseconds of one episode of ``spec``'s strategy and evader (a weight).

    The strategy's and the evader's entries of :data:`STRATEGY_COST_MS` and
    :data:`EVADER_COST_MS` added (their costs add up: a searching evader costs about the
    same against every strategy). Names not listed (user strategies and evaders, the team
    evaders) count the defaults.
    """
    strategy = STRATEGY_COST_MS.get(spec.strategy, _DEFAULT_STRATEGY_COST_MS)
    evader = EVADER_COST_MS.get(spec.evader, _DEFAULT_EVADER_COST_MS)
    return strategy + evader


def _start_of(spec: EpisodeSpec) -> tuple[Any, ...]:
    """What a spec's initial state is drawn from (its start): :meth:`EpisodeSpec.start_key`."""
    return spec.start_key()


def _takes(method: Any, name: str) -> bool:
    """Whether ``method`` accepts the keyword argument ``name``."""
    import inspect

    try:
        params = inspect.signature(method).parameters
    except (TypeError, ValueError):
        return False
    return name in params or any(p.kind is p.VAR_KEYWORD for p in params.values())


def _starts_repeat(specs: Sequence[EpisodeSpec]) -> bool:
    """Whether a strategy meets one of these starts more than once (several evaders)."""
    seen: set[tuple[Any, ...]] = set()
    for spec in specs:
        key = (spec.strategy, repr(spec.strategy_options), _start_of(spec))
        if key in seen:
            return True
        seen.add(key)
    return False


def run_sweep(
    plan: Plan,
    store: ResultStore,
    executor: Executor | None = None,
    *,
    resume: bool = False,
    chunk_size: int | None = None,
    batch: bool = True,
    progress: bool = False,
    progress_file: TextIO | None = None,
    record_plan: Plan | None = None,
) -> SweepSummary:
    """Run the episodes of ``plan`` that ``store`` does not hold yet.

    Parameters
    ----------
    plan : Plan
        What to run.
    store : ResultStore
        Where to write; see :meth:`ResultStore.prepare` for when it may already hold rows.
    executor : Executor, optional
        How to run (default: :class:`SerialExecutor`). It is started and closed here.
    resume : bool
        Keep the stored episodes of the same plan and run only the others.
    chunk_size : int, optional
        Largest number of episodes per task and per transaction: with ``batch`` each
        batch group in the fewest equal chunks of at most this size (:func:`batch_chunks`;
        egp-tmpc's groups of the same starts are cut together, and the size bounds each of
        their batches, not the chunk), without it chunks that get smaller towards the end
        of the sweep (:func:`chunk_sizes`). Default :data:`DEFAULT_BATCH_SIZE` with ``batch``, else
        :data:`DEFAULT_CHUNK_SIZE`.
    batch : bool
        Play the episodes through the batched engine (:func:`play_batch`, chunks cut by
        :func:`batch_chunks`); False: one by one through :func:`play` (the reference path,
        which also records controller times). Both store the same rows but for the
        timing columns.
    progress : bool
        Show a progress bar (tqdm: count, rate, ETA) on ``progress_file``.
    progress_file : file, optional
        Default ``sys.stderr``.
    record_plan : Plan, optional
        The plan recorded in the store's metadata (default ``plan``); pass the whole plan
        when ``plan`` is a :meth:`~encircle.experiments.plan.Plan.select` of it.

    Returns
    -------
    SweepSummary
    """
    if chunk_size is None:
        chunk_size = DEFAULT_BATCH_SIZE if batch else DEFAULT_CHUNK_SIZE
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
        raise ValidationError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")
    ex = executor if executor is not None else SerialExecutor()
    # a selection drops the options of the strategies and evaders it leaves out, which
    # the fingerprint covers: compare with the same selection of the recorded plan
    if (
        record_plan is not None
        and record_plan.select(**plan.axes.to_dict()).fingerprint != plan.fingerprint
    ):
        raise ValidationError(
            f"record_plan {record_plan.name!r} has other settings than plan {plan.name!r}"
        )
    plan.check_episodes()  # a plan that cannot play fails before the store is touched
    store.prepare(record_plan if record_plan is not None else plan, resume=resume)
    stored = store.stored_ids()
    specs = list(plan.episodes())
    pending = [s for s in specs if s.id not in stored]
    skipped = len(specs) - len(pending)
    bar: Any = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=len(specs),
            initial=skipped,
            unit="ep",
            desc=plan.name,
            file=progress_file if progress_file is not None else sys.stderr,
            dynamic_ncols=True,
            smoothing=0.1,
        )
    ran = 0
    t0 = time.perf_counter()
    try:
        if pending:

            def cut() -> list[list[EpisodeSpec]]:
                return list(
                    batch_chunks(pending, chunk_size, ex.workers)
                    if batch
                    else _chunks(pending, chunk_size, ex.workers)
                )

            # cut by ex.workers; where those are known before the pool starts (every local
            # pool), cut first, so that it starts no more processes than there are chunks;
            # a remote cluster's workers are known once connected
            chunks = cut() if ex.workers_known_before_start else None
            if chunks is not None:
                ex.expect_chunks(len(chunks))
            with ex:
                if chunks is None:
                    chunks = cut()
                # (repeats only when it is True and the executor takes it: an Executor
                # subclass of the earlier signature still runs the sweep)
                extra = (
                    {"repeats": True}
                    if _starts_repeat(pending) and _takes(ex.imap_unordered, "repeats")
                    else {}
                )
                # the workers fill each result's capture_bound (start_bound: once per
                # start and worker, compiled, a tenth of a millisecond against the
                # milliseconds of sampling the start, which the worker did to play it);
                # the driver only writes
                for results in ex.imap_unordered(chunks, batch=batch, **extra):
                    store.write(results)
                    ran += len(results)
                    if bar is not None:
                        bar.update(len(results))
    finally:
        if bar is not None:
            bar.close()
    seconds = time.perf_counter() - t0
    whole = record_plan if record_plan is not None and record_plan.size != len(specs) else None
    return SweepSummary(
        plan=plan.name,
        store=str(store.path),
        executor=ex.name,
        workers=ex.workers,
        total=len(specs),
        skipped=skipped,
        ran=ran,
        seconds=seconds,
        plan_total=None if whole is None else whole.size,
        plan_stored=None if whole is None else store.count(),
    )
