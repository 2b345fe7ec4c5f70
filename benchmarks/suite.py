"""The benchmark suite: ``python -m benchmarks [--quick] [--json PATH]`` or ``encircle bench``.

Every figure is measured in one run on the machine at hand and printed side by side with
its median and 99th percentile; each row names the machine (cores, CPU model), and the
header the load average at the start and the end of the run. Nothing here is a test:
there are no assertions, the targets of the performance issue are *reported* (met, or
missed by how much), and results are saved as JSON with ``--json``. Timed runs do not
profit from the package's process-wide memos of an earlier identical run
(:func:`clear_memos`; see the ``episode`` and ``memory`` rows).

Rows
----
``tube-qp``
    One tube QP (eq. (TMPCOp), ``K = 10``, ``R = 0``, ``P = 3I``, box norm, the 90-degree
    sector ``{y >= |x|}``) re-solved at 2000 states: the closed-loop trajectory of a
    guardian against a random evader (the control loop's workload) and states drawn
    uniformly in the sector (no temporal coherence). Paths: encircle's
    :meth:`~encircle.tube.SectorTube.control` (explicit-law cache, DAQP on a miss); the
    same with the cache off (``max_laws=0``: warm-started DAQP every step); the **bare
    solver call**, ``daqp.Model.solve()`` on one persistent model whose bounds were
    updated beforehand (untimed) - the floor of any DAQP-based path; and the same QP
    written with cvxpy Parameters (what a typical user writes; the ``bench`` extra), with
    its answer's distance to encircle's printed.
``team-step``
    One team step (``strategy.act``) of egp-tmpc, voronoi and direct-charge for
    ``N = 5`` (the paper scenario), 20 and 100 (pursuers on a ring), from
    :attr:`~encircle.simulate.Episode.compute_time`.
``episode``
    A whole paper-scenario episode through :func:`~encircle.simulate.simulate`, end to
    end (strategy built from its name, EGP, tube set-up, every step, metrics), no plots:
    egp-tmpc vs widest-gap in both norms and Voronoi vs straight (box norm). Each episode
    is followed by a **bare loop** of the same number of steps that only steps the
    dynamics (``p + u``, ``e + w`` on the recorded inputs), so the row's ratio to it is
    measured under the same load (issue 14). Each episode is timed with the reference
    code and, when Numba works, again with the compiled kernels (rows named ``numba
    kernels``: ``ENCIRCLE_KERNELS=numba``, a loop over ``simulate()`` that has paid
    Numba's load), the two backends in turn episode by episode. Each timed episode is a
    **new start in a process that has played before**: the package's memos are emptied
    (:func:`clear_memos`) and another start of the same game (a paper-family start, seed
    :data:`EPISODE_OTHER_SEED`) is played untimed first, so the paper episode pays its own
    EGP, tubes and explicit laws, as a user's single episode does, instead of finding them
    in the memos of the previous repetition (measured: the warm repeat of the box-norm
    egp-tmpc episode costs about half; the disk-norm and Voronoi episodes hardly differ).
    Imports and Numba's load are not counted.
``batch``
    :class:`~encircle.tube.batch.TubeBatch` on 10,000 states of one sector: cold (empty
    cache), warm (the same states again), and the next step of all 10,000 with the
    previous regions as hints; amortised per QP, with the largest deviation from DAQP on
    a sample. Then the batched engine against serial ``simulate()`` side by side in one
    run: :func:`~encircle.batch.simulate_batch_table` on ``B`` paper-family starts
    (1,000; 200 with ``--quick``) and serial ``simulate()`` on the first 200 (40) of them,
    for egp-tmpc vs widest-gap and Voronoi vs straight, with the ratio of episodes per
    second (issue 14). The same serial episodes are then batched once more with the
    native solvers timed (:func:`_solver_clock`: the time inside DAQP and HiGHS, which
    every engine whose games equal ``simulate()``'s spends, as it makes the same solves):
    serial time over that floor is the most the ratio could be if all else were free.
``egp``
    :func:`~encircle.partition.find_egp` for ``N = 7, 100, 1000`` random pursuers.
``horizon``
    The tube QP at ``K = 5, 10, 20``: encircle's path and the bare solver call.
``memory``
    Peak resident memory of a 10,000-episode sweep (the experiments package's
    :func:`~encircle.experiments.run_sweep` with a serial executor when importable, else a
    loop of :func:`~encircle.simulate.simulate`), at checkpoints: flat means it does not
    grow with the number of episodes.
    The group starts with the memos emptied and the process's peak resident size reset
    (``/proc/self/clear_refs``), so its peaks are the sweep's, not the earlier groups'.

Timing: ``time.perf_counter_ns`` around each call, garbage collector paused in the
micro-benchmarks (as :mod:`timeit` does) and running in the episode and sweep rows.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import gc
import importlib
import json
import math
import os
import platform
import sys
import time
from collections import OrderedDict
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal, TextIO

import numpy as np
from numpy.typing import NDArray

from encircle.errors import EncircleError, ValidationError

__all__ = [
    "BenchConfig",
    "BenchRow",
    "BenchReport",
    "Target",
    "GROUPS",
    "machine_info",
    "run_suite",
    "format_report",
    "run_command",
    "main",
]

#: Row groups, in the order they run and print.
GROUPS: tuple[str, ...] = ("tube-qp", "team-step", "episode", "batch", "egp", "horizon", "memory")


@dataclass(frozen=True)
class BenchConfig:
    """Sizes of one benchmark run.

    Parameters
    ----------
    solves : int
        Tube QP re-solves per path.
    horizons : tuple of int
        Horizons of the ``horizon`` group.
    team_sizes : tuple of int
        Team sizes ``N`` of the ``team-step`` group.
    team_steps : int
        Team steps timed per strategy and ``N`` (over several episodes if needed).
    episodes : int
        Paper episodes timed end to end.
    batch : int
        States per batched call.
    egp_sizes : tuple of int
        Numbers of pursuers of the ``egp`` group.
    egp_repeats : int
        Calls of ``find_egp`` per size.
    sweep : int
        Episodes of the memory sweep; checkpoints at a tenth of it and at the end.
    batch_episodes : int
        Paper-family episodes of the batched-engine rows (``B``; the issue's 1,000).
    batch_serial : int
        How many of them serial :func:`~encircle.simulate` plays for the ratio (a rate).
    cvxpy : bool
        Include the cvxpy row (skipped with a note when cvxpy is not installed).
    groups : tuple of str
        Which groups to run (default all, :data:`GROUPS`).
    seed : int
        Seed of every random draw of the suite.
    """

    solves: int = 2000
    horizons: tuple[int, ...] = (5, 10, 20)
    team_sizes: tuple[int, ...] = (5, 20, 100)
    team_steps: int = 300
    episodes: int = 50
    batch: int = 10_000
    egp_sizes: tuple[int, ...] = (7, 100, 1000)
    egp_repeats: int = 50
    sweep: int = 10_000
    batch_episodes: int = 1000
    batch_serial: int = 200
    cvxpy: bool = True
    groups: tuple[str, ...] = GROUPS
    seed: int = 0

    def __post_init__(self) -> None:
        for name in (
            "solves",
            "team_steps",
            "episodes",
            "batch",
            "egp_repeats",
            "sweep",
            "batch_episodes",
            "batch_serial",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValidationError(f"BenchConfig.{name} must be an integer >= 1, got {value!r}")
        for name in ("horizons", "team_sizes", "egp_sizes"):
            values = tuple(getattr(self, name))
            if not values or any(isinstance(v, bool) or not isinstance(v, int) for v in values):
                raise ValidationError(f"BenchConfig.{name} must be integers, got {values!r}")
            object.__setattr__(self, name, values)
        if any(k < 1 for k in self.horizons):
            raise ValidationError(f"BenchConfig.horizons must be >= 1, got {self.horizons!r}")
        if any(n < 5 for n in self.team_sizes) or any(n < 4 for n in self.egp_sizes):
            raise ValidationError(
                f"BenchConfig.team_sizes must be >= 5 and egp_sizes >= 4, got "
                f"{self.team_sizes!r} and {self.egp_sizes!r}"
            )
        groups = tuple(self.groups)
        for g in groups:
            if g not in GROUPS:
                raise ValidationError(f"BenchConfig.groups: unknown group {g!r}; known: {GROUPS}")
        object.__setattr__(self, "groups", groups)

    @classmethod
    def quick(cls) -> BenchConfig:
        """A run of a minute or so: fewer repetitions, a 1,000-episode sweep, B = 200."""
        return cls(
            solves=500,
            team_steps=100,
            episodes=10,
            egp_repeats=10,
            sweep=1000,
            batch_episodes=200,
            batch_serial=40,
        )


@dataclass(frozen=True)
class BenchRow:
    """One measured figure.

    Attributes
    ----------
    group, name : str
        Where it belongs and what it measures.
    median, p99 : float or None
        In ``unit``; None when not applicable (e.g. a single measurement).
    unit : str
        ``"s"`` (seconds, per call unless the name says otherwise) or ``"B"`` (bytes).
    n : int
        Number of samples.
    note : str
        Ratios, hit rates, accuracy, skip reasons.
    machine : str
        Short machine tag (cores, CPU) the row ran on.
    extra : dict
        Further numbers (JSON only).
    """

    group: str
    name: str
    median: float | None
    p99: float | None
    unit: str
    n: int
    note: str = ""
    machine: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Target:
    """A target of a performance issue (``issue``: 5 or 14) and how this run did against it."""

    name: str
    goal: str
    measured: str
    met: bool | None
    detail: str = ""
    issue: int = 5


@dataclass(frozen=True)
class BenchReport:
    """The result of :func:`run_suite`."""

    machine: dict[str, Any]
    config: BenchConfig
    rows: tuple[BenchRow, ...]
    targets: tuple[Target, ...]
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form (every row carries the machine)."""
        return {
            "schema": "encircle.bench/1",
            "machine": self.machine,
            "config": asdict(self.config),
            "seconds": self.seconds,
            "rows": [asdict(r) | {"machine_info": self.machine} for r in self.rows],
            "targets": [asdict(t) for t in self.targets],
        }

    def row(self, group: str, name: str) -> BenchRow | None:
        """The row of that group and name, if it ran."""
        for r in self.rows:
            if r.group == group and r.name == name:
                return r
        return None


# -- machine ---------------------------------------------------------------------------------


def cpu_model() -> str:
    """The CPU model from ``/proc/cpuinfo``, else what :mod:`platform` knows."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def _version(dist: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return "not installed"


def _kernels_backend() -> str:
    from encircle import kernels

    return kernels.describe()


def machine_info() -> dict[str, Any]:
    """Cores, CPU model, load, Python and library versions of this machine."""
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        usable = os.cpu_count() or 1
    try:
        load = list(os.getloadavg())
    except OSError:  # pragma: no cover - not on Unix
        load = []
    cpu = cpu_model()
    return {
        "cores": os.cpu_count() or 1,
        "usable_cores": usable,
        "cpu": cpu,
        "load_average": load,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "daqp": _version("daqp"),
        "cvxpy": _version("cvxpy"),
        "numba": _version("numba"),
        "kernels": _kernels_backend(),
        "blas_threads_env": os.environ.get("OPENBLAS_NUM_THREADS", ""),
        "tag": f"{os.cpu_count() or 1} cores, {cpu}",
    }


# -- timing helpers --------------------------------------------------------------------------


def _stats(samples: Sequence[float] | NDArray[np.float64]) -> tuple[float, float]:
    a = np.asarray(samples, dtype=float)
    return float(np.median(a)), float(np.percentile(a, 99))


def _time_calls(fn: Callable[[Any], Any], args: Sequence[Any]) -> NDArray[np.float64]:
    """Seconds of ``fn(a)`` for each ``a``, garbage collector paused."""
    out = np.empty(len(args))
    clock = time.perf_counter_ns
    enabled = gc.isenabled()
    gc.disable()
    try:
        for i, a in enumerate(args):
            t0 = clock()
            fn(a)
            out[i] = clock() - t0
    finally:
        if enabled:
            gc.enable()
    return out * 1e-9


# -- workloads -------------------------------------------------------------------------------


def _sector() -> NDArray[np.float64]:
    """The 90-degree sector ``{y >= |x|}`` as ``{x : A x <= 0}``."""
    from encircle.partition import AnglePartition

    rest = 1.5 * math.pi / 3
    part = AnglePartition(math.pi / 4, np.array([math.pi / 2, rest, rest, rest]))
    return part.halfplanes(0)


def _limits(norm: str = "inf", up: float = 1.1) -> Any:
    from encircle.scenario import Limits
    from encircle.sets import InputSet

    return Limits(InputSet(up, norm), InputSet(1.0, norm), capture_radius=5.0)  # type: ignore[arg-type]


def _trajectory(K: int, n: int, seed: int) -> NDArray[np.float64]:
    """``n`` relative states of a guardian's closed loop against a random evader.

    Restarted from a random far point whenever the guardian reaches the capture disk, so
    the sequence keeps moving through the sector.
    """
    from encircle.scenario import TubeSettings
    from encircle.tube import SectorTube

    rng = np.random.default_rng(seed)
    A = _sector()
    lim = _limits()
    tube = SectorTube(A, lim, TubeSettings(horizon=K))
    ext = lim.evader.extreme_points()

    def start() -> NDArray[np.float64]:
        ang = rng.uniform(math.pi / 4 + 0.2, 3 * math.pi / 4 - 0.2)
        return np.array([math.cos(ang), math.sin(ang)]) * rng.uniform(60.0, 120.0)

    x = start()
    tube.reset(x)
    out = np.empty((n, 2))
    for t in range(n):
        out[t] = x
        x = x + tube.control(x).u + ext[rng.integers(len(ext))]
        if math.hypot(x[0], x[1]) < 8.0:
            x = start()
            tube.reset(x)
    return out


def _random_states(n: int, seed: int, K: int = 10) -> NDArray[np.float64]:
    """``n`` states uniform in the tightened sector within distance 150 of the apex."""
    from encircle.scenario import TubeSettings
    from encircle.tube import SectorTube

    rng = np.random.default_rng(seed)
    A = _sector()
    _, b = SectorTube(A, _limits(), TubeSettings(horizon=K)).tightened_state_set()
    out = np.empty((0, 2))
    while out.shape[0] < n:
        X = rng.uniform(-150.0, 150.0, size=(4 * n, 2))
        inside = np.all(b >= X @ A.T, axis=1) & (np.hypot(X[:, 0], X[:, 1]) <= 150.0)
        X = X[inside]
        out = np.vstack([out, X])
    return out[:n]


def _tube_path(K: int, states: NDArray[np.float64], max_laws: int | None = None) -> Any:
    from encircle.scenario import TubeSettings
    from encircle.tube import MAX_LAWS, SectorTube

    tube = SectorTube(
        _sector(),
        _limits(),
        TubeSettings(horizon=K),
        max_laws=MAX_LAWS if max_laws is None else max_laws,
    )
    tube.reset(states[0])
    return tube


def _xy_caller(tube: Any) -> Callable[[Any], Any]:
    """``a -> tube.control_xy(a[0], a[1])``."""

    def call(a: Any) -> Any:
        return tube.control_xy(a[0], a[1])

    return call


def _bare_solver(K: int, states: NDArray[np.float64]) -> NDArray[np.float64]:
    """Seconds of ``daqp.Model.solve()`` per state, bounds updated beforehand (untimed)."""
    import daqp

    from encircle.scenario import TubeSettings
    from encircle.tube import SectorTube

    qp = SectorTube(_sector(), _limits(), TubeSettings(horizon=K)).parametric_qp
    H, f, A = qp.H.copy(), qp.f.copy(), qp.G[qp.n_simple :].copy()
    bu, bl = qp.bounds(states[0])
    model = daqp.Model()
    model.setup(H, f, A, bu, bl, np.zeros(bu.size, dtype=np.int32))
    model.settings = {"primal_tol": 1e-10}
    out = np.empty(len(states))
    clock = time.perf_counter_ns
    enabled = gc.isenabled()
    gc.disable()
    try:
        for i, x in enumerate(states):
            bu[:], bl[:] = qp.bounds(x)
            model.update(bupper=bu, blower=bl)
            t0 = clock()
            model.solve()
            out[i] = clock() - t0
    finally:
        if enabled:
            gc.enable()
    return out * 1e-9


def _cvxpy_path(
    K: int, states: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], str]:
    """The tube QP written in cvxpy with Parameters; per-state seconds and inputs."""
    cp: Any = importlib.import_module("cvxpy")

    from encircle.scenario import TubeSettings
    from encircle.tube import SectorTube

    settings = TubeSettings(horizon=K)
    lim = _limits()
    ref = SectorTube(_sector(), lim, settings)
    A, b_x = ref.tightened_state_set()
    r_err = lim.evader.radius + ref.eps
    room = lim.pursuer.radius - r_err
    x = cp.Parameter(2)
    z = cp.Variable((K + 1, 2))
    v = cp.Variable((K, 2))
    Q, R, P = (np.asarray(m, dtype=float) for m in (settings.Q, settings.R, settings.P))
    cost = sum(cp.quad_form(z[k], Q) + cp.quad_form(v[k], R) for k in range(K))
    cost = cost + cp.quad_form(z[K], P)
    cons = [cp.abs(x - z[0]) <= r_err, cp.abs(v) <= room]
    cons += [z[k + 1] == z[k] + v[k] for k in range(K)]
    cons += [A @ z[k] <= b_x for k in range(K + 1)]
    prob = cp.Problem(cp.Minimize(cost), cons)
    solver = "CLARABEL" if "CLARABEL" in cp.installed_solvers() else None
    times = np.empty(len(states))
    us = np.empty((len(states), 2))
    clock = time.perf_counter_ns
    for i, xi in enumerate(states):
        x.value = xi
        t0 = clock()
        prob.solve(solver=solver, warm_start=True)
        times[i] = clock() - t0
        us[i] = lim.pursuer.project(v.value[0] + z.value[0] - xi)
    return times * 1e-9, us, solver or "cvxpy default"


# -- memos -----------------------------------------------------------------------------------
# encircle keeps pure-function memos across episodes (the explicit laws of a tube QP, the EGP
# of a start, the condensed QPs and tightened rows of a sector, the batched engine's reset
# memo, ...): a later episode of the *same* start in one process finds its set-up done. A
# benchmark that repeats one start would time that warm repeat instead of the episode a
# user plays once, so the groups empty them (changing no result: each is a pure function of
# its key). Compiled kernels stay loaded (machine code, not a memo).


#: Plain ``dict`` memos of the package, ``(module, name)``: what :func:`_memos` cannot tell
#: apart from other module-level dictionaries by type (a start's capture-time bound in a
#: sweep; the EGP QP's fixed data per number of sectors).
DICT_MEMOS: tuple[tuple[str, str], ...] = (
    ("encircle.experiments.executors", "_BOUNDS"),
    ("encircle.partition", "_EGP_QP_DATA"),
)


def _memos() -> list[Any]:
    from encircle._lru import LRUMemo

    found: list[Any] = []
    seen: set[int] = set()
    for name, module in list(sys.modules.items()):
        if module is None or not (name == "encircle" or name.startswith("encircle.")):
            continue
        for attr, value in list(vars(module).items()):
            if id(value) in seen:
                continue
            memo = isinstance(value, functools._lru_cache_wrapper | LRUMemo) or (
                isinstance(value, OrderedDict) and attr.endswith("_MEMO")
            )
            if memo:
                seen.add(id(value))
                found.append(value)
    for module_name, attr in DICT_MEMOS:
        value = getattr(sys.modules.get(module_name), attr, None)
        if isinstance(value, dict) and id(value) not in seen:
            seen.add(id(value))
            found.append(value)
    return found


def clear_memos() -> int:
    """Empty the memos of the loaded encircle modules; returns how many were emptied.

    Every ``functools.lru_cache`` function, :class:`encircle._lru.LRUMemo`, ``OrderedDict``
    named ``*_MEMO`` and the dictionaries of :data:`DICT_MEMOS`, the law memo and the
    batched engine's reset memo.
    """
    from encircle.batch._memo import RESETS
    from encircle.tube.explicit import clear_law_memo

    clear_law_memo()
    RESETS.clear()
    memos = _memos()
    for memo in memos:
        if isinstance(memo, functools._lru_cache_wrapper):
            memo.cache_clear()
        else:
            memo.clear()
    return len(memos)


def reset_peak_rss() -> bool:
    """Reset the process's peak resident set size to its current one (Linux), if possible.

    Writing ``5`` to ``/proc/self/clear_refs`` resets ``VmHWM``; a memory measurement after
    other groups then reads its own peak, not theirs. Returns False where it is not possible.
    """
    try:
        with open("/proc/self/clear_refs", "w", encoding="ascii") as fh:
            fh.write("5")
    except OSError:
        return False
    return True


# -- groups ----------------------------------------------------------------------------------


def _group_tube_qp(cfg: BenchConfig, tag: str, log: TextIO | None) -> list[BenchRow]:
    rows: list[BenchRow] = []
    K = 10
    traj = _trajectory(K, cfg.solves, cfg.seed)
    rand = _random_states(cfg.solves, cfg.seed + 1, K)
    # the trajectory's own tube built this QP's laws in the process-wide memo: empty it, so
    # that the timed tube builds the laws it counts (its misses as a new start pays them)
    clear_memos()
    tube = _tube_path(K, traj)
    t_enc = _time_calls(tube.control, list(traj))
    u_enc = np.array([tube.control(x).u for x in traj])  # answers, for the cvxpy check
    stats = tube.law_stats
    med_enc, p99_enc = _stats(t_enc)
    bare = _bare_solver(K, traj)
    med_bare, p99_bare = _stats(bare)
    rows.append(
        BenchRow(
            "tube-qp",
            "encircle SectorTube.control, trajectory (K=10)",
            med_enc,
            p99_enc,
            "s",
            len(traj),
            f"{med_enc / med_bare:.2f}x bare solver; law cache {stats['hits']} hits, "
            f"{stats['misses']} solver calls, {stats['laws']} laws",
            tag,
            {"law_stats": stats, "ratio_to_bare": med_enc / med_bare},
        )
    )
    clear_memos()  # each timed tube builds its own laws (not the previous tube's)
    tube_xy = _tube_path(K, traj)
    pairs = traj.tolist()
    t_xy = _time_calls(_xy_caller(tube_xy), pairs)
    med_xy, p99_xy = _stats(t_xy)
    rows.append(
        BenchRow(
            "tube-qp",
            "encircle SectorTube.control_xy (floats; egp-tmpc's path), trajectory",
            med_xy,
            p99_xy,
            "s",
            len(traj),
            f"{med_xy / med_bare:.2f}x bare solver; the same inputs as control, no arrays",
            tag,
            {"ratio_to_bare": med_xy / med_bare},
        )
    )
    clear_memos()
    tube_r = _tube_path(K, rand)
    t_rand = _time_calls(tube_r.control, list(rand))
    st_r = tube_r.law_stats
    med, p99 = _stats(t_rand)
    rows.append(
        BenchRow(
            "tube-qp",
            "encircle SectorTube.control, random states (K=10)",
            med,
            p99,
            "s",
            len(rand),
            f"law cache {st_r['hits']} hits, {st_r['misses']} solver calls, {st_r['laws']} laws",
            tag,
            {"law_stats": st_r},
        )
    )
    tube0 = _tube_path(K, traj, max_laws=0)
    t0_ = _time_calls(tube0.control, list(traj))
    med0, p990 = _stats(t0_)
    rows.append(
        BenchRow(
            "tube-qp",
            "encircle, cache off (warm-started DAQP), trajectory",
            med0,
            p990,
            "s",
            len(traj),
            f"{med0 / med_bare:.2f}x bare solver",
            tag,
        )
    )
    rows.append(
        BenchRow(
            "tube-qp",
            "bare solver call: daqp Model.solve(), bounds pre-updated",
            med_bare,
            p99_bare,
            "s",
            len(traj),
            "the floor of any DAQP path (update of the bounds not timed)",
            tag,
        )
    )
    if cfg.cvxpy:
        try:
            import cvxpy  # noqa: F401
        except ImportError:
            rows.append(
                BenchRow(
                    "tube-qp",
                    "cvxpy with Parameters",
                    None,
                    None,
                    "s",
                    0,
                    "skipped: cvxpy is not installed (pip install 'encircle[bench]')",
                    tag,
                )
            )
        else:
            n_cvx = min(len(traj), cfg.solves)
            t_cvx, u_cvx, solver = _cvxpy_path(K, traj[:n_cvx])
            med_c, p99_c = _stats(t_cvx)
            err = float(np.max(np.abs(u_cvx - u_enc[:n_cvx])))
            rows.append(
                BenchRow(
                    "tube-qp",
                    f"cvxpy with Parameters ({solver}), trajectory",
                    med_c,
                    p99_c,
                    "s",
                    n_cvx,
                    f"encircle is {med_c / med_enc:.0f}x faster; max |u_cvxpy - u_encircle| "
                    f"= {err:.1e}",
                    tag,
                    {"speedup": med_c / med_enc, "max_input_error": err},
                )
            )
    _log(log, rows)
    return rows


def _ring_scenario(n: int, seed: int) -> Any:
    from encircle.scenario import Scenario

    if n == 5:
        return Scenario.paper().with_(max_steps=1000)
    rng = np.random.default_rng(seed)
    ang = np.sort(rng.uniform(0.0, 2 * math.pi, n))
    rad = rng.uniform(60.0, 100.0, n)
    P = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
    return Scenario(pursuers=P, evader=[0.0, 0.0], name=f"ring-{n}")


def _group_team_step(cfg: BenchConfig, tag: str, log: TextIO | None) -> list[BenchRow]:
    from encircle.simulate import simulate
    from encircle.strategies import STRATEGIES

    rows: list[BenchRow] = []
    names = [s for s in ("egp-tmpc", "voronoi", "direct-charge") if s in STRATEGIES.names()]
    for strategy in ("egp-tmpc", "voronoi", "direct-charge"):
        if strategy not in names:
            rows.append(
                BenchRow(
                    "team-step",
                    f"{strategy} team step",
                    None,
                    None,
                    "s",
                    0,
                    f"skipped: strategy {strategy!r} is not registered",
                    tag,
                )
            )
            continue
        for n in cfg.team_sizes:
            sc = _ring_scenario(n, cfg.seed + n)
            samples: list[float] = []
            seed = cfg.seed
            while len(samples) < cfg.team_steps:
                ep = simulate(
                    sc, strategy, "random", seed=seed, max_steps=cfg.team_steps - len(samples)
                )
                samples.extend(ep.compute_time.tolist())
                seed += 1
                if ep.steps == 0:
                    break
            med, p99 = _stats(samples) if samples else (math.nan, math.nan)
            rows.append(
                BenchRow(
                    "team-step",
                    f"{strategy} team step, N={n}",
                    med,
                    p99,
                    "s",
                    len(samples),
                    f"{med / n * 1e6:.2f} us per pursuer",
                    tag,
                    {"N": n, "strategy": strategy},
                )
            )
    _log(log, rows)
    return rows


def _bare_loop(up: NDArray[np.float64], ue: NDArray[np.float64], P0: Any, E0: Any) -> float:
    """Seconds of a loop that only steps the dynamics (``p + u``, ``e + w``) ``len(up)`` times."""
    P = np.array(P0, dtype=float)
    E = np.array(E0, dtype=float)
    t0 = time.perf_counter_ns()
    for t in range(up.shape[0]):
        P = P + up[t]
        E = E + ue[t]
    return (time.perf_counter_ns() - t0) * 1e-9


#: Seed of the family start the ``episode`` group plays (untimed) before each timed paper
#: episode, after emptying the memos (:func:`clear_memos`).
EPISODE_OTHER_SEED = 11

#: The paper episodes of the ``episode`` group: (norm, strategy, evader).
EPISODES: tuple[tuple[Literal["inf", "2"], str, str], ...] = (
    ("inf", "egp-tmpc", "widest-gap"),
    ("2", "egp-tmpc", "widest-gap"),
    ("inf", "voronoi", "straight"),
)


def _episode_backends() -> tuple[str, ...]:
    """The kernel backends the ``episode`` group runs: the reference, and Numba if it works."""
    from encircle import kernels

    return ("python", "numba") if kernels.available() else ("python",)


def _group_episode(cfg: BenchConfig, tag: str, log: TextIO | None) -> list[BenchRow]:
    from encircle import kernels
    from encircle.scenario import Scenario
    from encircle.simulate import simulate

    rows: list[BenchRow] = []
    backends = _episode_backends()
    for norm, strategy, evader in EPISODES:
        sc = Scenario.paper(norm)
        # another start of the same game (N, speeds, norm, weights), played before each
        # timed episode once the memos are emptied: the paper episode is then a new start
        # in a process that has played before, as a user's single episode is
        (other,) = _family_starts(1, seed=EPISODE_OTHER_SEED)
        other = other.with_(norm=norm)
        times: dict[str, list[float]] = {b: [] for b in backends}
        cpu: dict[str, list[float]] = {b: [] for b in backends}
        steps: dict[str, list[int]] = {b: [] for b in backends}
        bare: dict[str, list[float]] = {b: [] for b in backends}
        for backend in backends:
            with kernels.use(backend):  # type: ignore[arg-type]
                simulate(sc, strategy, evader, seed=0)  # imports, caches, kernels warmed up
        # the backends in turn, episode by episode: both rows see the same machine (a
        # shared host changes speed over seconds), each episode followed by the bare loop
        for i in range(cfg.episodes):
            for backend in backends:
                with kernels.use(backend):  # type: ignore[arg-type]
                    clear_memos()
                    with contextlib.suppress(EncircleError):
                        simulate(other, strategy, evader, seed=i)
                    c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
                    ep = simulate(sc, strategy, evader, seed=i)
                    times[backend].append((time.perf_counter_ns() - t0) * 1e-9)
                    cpu[backend].append((time.thread_time_ns() - c0) * 1e-9)
                steps[backend].append(ep.steps)
                bare[backend].append(
                    _bare_loop(ep.pursuer_inputs, ep.evader_inputs, sc.pursuers, sc.evader)
                )
        for backend in backends:
            med, p99 = _stats(times[backend])
            cpu_med = float(np.median(cpu[backend]))
            bare_med = float(np.median(bare[backend]))
            n_steps = int(np.median(steps[backend]))
            ratio = med / bare_med if bare_med > 0 else math.inf
            # the reference code's row keeps its name; the kernels' row says so
            label = "" if backend == "python" else ", numba kernels"
            rows.append(
                BenchRow(
                    "episode",
                    f"paper scenario (norm {norm}), {strategy} vs {evader}, end to end{label}",
                    med,
                    p99,
                    "s",
                    len(times[backend]),
                    f"{n_steps} steps; {med / n_steps * 1e6:.1f} us per "
                    f"step all included; CPU time median {_fmt(cpu_med, 's')}; bare loop "
                    f"{_fmt(bare_med, 's')}, x{ratio:.0f}",
                    tag,
                    {
                        "steps": n_steps,
                        "cpu_time_median": cpu_med,
                        "strategy": strategy,
                        "evader": evader,
                        "norm": norm,
                        "kernels": backend,
                        "bare_loop_median": bare_med,
                        "bare_loop_ratio": ratio,
                    },
                )
            )
    _log(log, rows)
    return rows


#: The pairs of the batched-engine rows (the issue's: egp-tmpc vs widest-gap, Voronoi vs
#: straight).
BATCH_PAIRS: tuple[tuple[str, str], ...] = (("egp-tmpc", "widest-gap"), ("voronoi", "straight"))


#: Starts of the batched rows' warm-up (:func:`_batch_vs_serial`) and their seed (not the
#: timed starts' 2021).
WARM_STARTS = 64
WARM_SEED = 7


class _SolverClock:
    """Seconds spent inside the native solvers while :func:`_solver_clock` is active.

    ``daqp``: DAQP's ``Model.setup``, ``Model.update``, ``Model.solve`` and ``daqp.solve``
    (the tube QPs, the EGP's QP); ``highs``: HiGHS's ``run`` (Algorithm 1's LP); with the
    number of calls of each.
    """

    def __init__(self) -> None:
        self.daqp = 0.0
        self.highs = 0.0
        self.daqp_calls = 0
        self.highs_calls = 0

    @property
    def total(self) -> float:
        return self.daqp + self.highs


@contextlib.contextmanager
def _solver_clock() -> Iterator[_SolverClock]:
    """Time the native calls of the game's solvers, for the block.

    DAQP: the tube QPs' workspaces (:mod:`encircle.tube.solvers.daqp_`), the tube
    controller's guided projection and the partition's EGP QP see, for the block, a
    ``daqp`` whose ``Model`` is a subclass timing ``setup``, ``update`` and ``solve``, and
    whose ``solve`` is timed. HiGHS: the partition's LP solver (Algorithm 1) is handed out
    behind a proxy timing ``run``. Not timed: the HiGHS QP backend and the certificate LP
    of the tube's rescues (rare), so the floor is if anything low and the bound it gives
    generous. The answers are untouched (the same games: ``tests/test_bench.py``); the
    timers add about a microsecond a call.
    """
    import types

    import daqp

    import encircle.partition as partition
    import encircle.tube.controller as controller
    import encircle.tube.solvers.daqp_ as daqp_backend

    clock = _SolverClock()

    def clocked(call: Callable[..., Any], args: Any, kwargs: Any, solver: str, count: bool) -> Any:
        t = time.perf_counter()
        try:
            return call(*args, **kwargs)
        finally:
            setattr(clock, solver, getattr(clock, solver) + time.perf_counter() - t)
            if count:
                setattr(clock, f"{solver}_calls", getattr(clock, f"{solver}_calls") + 1)

    class TimedModel(daqp.Model):  # type: ignore[misc]
        def setup(self, *args: Any, **kwargs: Any) -> Any:
            return clocked(super().setup, args, kwargs, "daqp", False)

        def update(self, *args: Any, **kwargs: Any) -> Any:
            return clocked(super().update, args, kwargs, "daqp", False)

        def solve(self, *args: Any, **kwargs: Any) -> Any:
            return clocked(super().solve, args, kwargs, "daqp", True)

    def timed_solve(*args: Any, **kwargs: Any) -> Any:
        return clocked(daqp.solve, args, kwargs, "daqp", True)

    class TimedHighs:
        def __init__(self, highs: Any) -> None:
            self._highs = highs

        def __getattr__(self, name: str) -> Any:
            return getattr(self._highs, name)

        def run(self) -> Any:
            return clocked(self._highs.run, (), {}, "highs", True)

    timed = types.SimpleNamespace(Model=TimedModel, solve=timed_solve)
    modules = (daqp_backend, controller, partition)
    saved = [m.daqp for m in modules]
    highs_solver = partition._highs_solver
    for m in modules:
        setattr(m, "daqp", timed)  # noqa: B010 (mypy: module attributes)
    setattr(partition, "_highs_solver", lambda hc: TimedHighs(highs_solver(hc)))  # noqa: B010
    try:
        yield clock
    finally:
        for m, d in zip(modules, saved, strict=True):
            setattr(m, "daqp", d)  # noqa: B010
        setattr(partition, "_highs_solver", highs_solver)  # noqa: B010


def _family_starts(count: int, seed: int = 2021) -> list[Any]:
    """``count`` paper-family starts (``N = 5``), the families in turn, from one generator."""
    from encircle.experiments.families import FAMILIES, sample_scenario

    rng = np.random.default_rng(seed)
    return [sample_scenario(FAMILIES[k % len(FAMILIES)], rng, n_pursuers=5) for k in range(count)]


def _batch_vs_serial(cfg: BenchConfig, tag: str) -> list[BenchRow]:
    """Batched :func:`~encircle.batch.simulate_batch_table` against serial ``simulate()``.

    ``B = cfg.batch_episodes`` starts; serial plays the first ``cfg.batch_serial`` of them
    (a rate, failed starts included as the table records them), in the same run.

    Both sides are warmed up first on other starts of the families (:data:`WARM_STARTS`
    of them, from another seed, so no memo holds a timed start): the first call of a
    compiled kernel with new argument types loads its machine code (tens of ms a kernel),
    and a few starts do not reach every kernel (four left the hull kernel of the margins
    to the timed run, 12 % of a Voronoi batch of 1,000). A throughput is then measured
    without one-time costs. The package's memos are emptied before each side
    (:func:`clear_memos`): the serial side replays starts the batch has just played.
    """
    from encircle.batch import simulate_batch_table
    from encircle.errors import InfeasibleError, NoEGPError
    from encircle.simulate import simulate

    rows: list[BenchRow] = []
    B, S = cfg.batch_episodes, min(cfg.batch_serial, cfg.batch_episodes)
    starts = _family_starts(B)
    warm = _family_starts(min(B, WARM_STARTS), seed=WARM_SEED)
    for strategy, evader in BATCH_PAIRS:
        simulate_batch_table(warm, strategy, evader, list(range(len(warm))))
        for k, sc in enumerate(warm[: min(S, 4)]):
            with contextlib.suppress(NoEGPError, InfeasibleError):
                simulate(sc, strategy, evader, seed=k)
        clear_memos()
        t0 = time.perf_counter_ns()
        table = simulate_batch_table(starts, strategy, evader, list(range(B)))
        t_batch = (time.perf_counter_ns() - t0) * 1e-9
        clear_memos()  # the serial side plays starts the batch just played: not its memos
        t0 = time.perf_counter_ns()
        for k, sc in enumerate(starts[:S]):
            with contextlib.suppress(NoEGPError, InfeasibleError):
                simulate(sc, strategy, evader, seed=k)
        t_serial = (time.perf_counter_ns() - t0) * 1e-9
        batched, serial = B / t_batch, S / t_serial
        ratio = batched / serial
        # the native solver calls of the same S episodes, batched again with the solvers
        # timed: what any engine whose games equal simulate()'s spends in DAQP and HiGHS
        # (the same solves), so the ratio can be at most the serial time over it
        clear_memos()
        with _solver_clock() as clock:
            simulate_batch_table(starts[:S], strategy, evader, list(range(S)))
        floor = clock.total / S
        bound = (1.0 / serial) / floor if floor > 0 else math.inf
        floor_note = (
            f"; inside DAQP and HiGHS {_fmt(floor, 's')} an episode "
            f"({clock.daqp_calls / S:.1f} DAQP and {clock.highs_calls / S:.1f} HiGHS calls, "
            f"HiGHS {_fmt(clock.highs / S, 's')}): at most x{bound:.0f} with all else free"
            if floor > 0
            else "; no native solver calls"
        )
        rows.append(
            BenchRow(
                "batch",
                f"simulate_batch_table vs serial simulate(), {strategy} vs {evader}, "
                f"B={B} paper-family episodes (per episode)",
                t_batch / B,
                None,
                "s",
                1,
                f"batched {batched:.1f} ep/s, serial {serial:.1f} ep/s (on {S}): x{ratio:.1f}; "
                f"captured {int(table.captured.sum())} of {B}{floor_note}",
                tag,
                {
                    "B": B,
                    "serial_episodes": S,
                    "batched_rate": batched,
                    "serial_rate": serial,
                    "ratio": ratio,
                    "strategy": strategy,
                    "evader": evader,
                    "solver_time_per_episode": floor,
                    "daqp_calls_per_episode": clock.daqp_calls / S,
                    "highs_calls_per_episode": clock.highs_calls / S,
                    "highs_time_per_episode": clock.highs / S,
                    "ratio_bound": bound,
                },
            )
        )
    return rows


def _group_batch(cfg: BenchConfig, tag: str, log: TextIO | None) -> list[BenchRow]:
    import daqp

    from encircle.scenario import TubeSettings
    from encircle.tube import SectorTube, TubeBatch

    rows: list[BenchRow] = []
    B = cfg.batch
    X = _random_states(B, cfg.seed + 2)
    lim = _limits()
    clear_memos()  # "cold": no law of this QP built yet (the tube-qp group built them)
    tube = SectorTube(_sector(), lim, TubeSettings())
    tube.reset(X[0])
    batch = TubeBatch(tube)
    t0 = time.perf_counter_ns()
    cold = batch.solve(X)
    t_cold = (time.perf_counter_ns() - t0) * 1e-9
    warm_times = []
    for _ in range(5):
        t0 = time.perf_counter_ns()
        warm = batch.solve(X)
        warm_times.append((time.perf_counter_ns() - t0) * 1e-9 / B)
    # the next step of every episode, hinted by the regions of this one
    rng = np.random.default_rng(cfg.seed + 3)
    ext = lim.evader.extreme_points()
    X2 = X + warm.u + ext[rng.integers(len(ext), size=B)]
    ok = np.all(X2 @ _sector().T <= 0.0, axis=1)
    X2 = np.where(ok[:, None], X2, X)
    hint_times = []
    for _ in range(5):
        t0 = time.perf_counter_ns()
        nxt = batch.solve(X2, hint=warm.region)
        hint_times.append((time.perf_counter_ns() - t0) * 1e-9 / B)
    # exactness against a fresh DAQP solve on a sample
    qp = batch.qp
    sample = rng.choice(B, size=min(B, 300), replace=False)
    worst = 0.0
    for j in sample:
        bu, bl = qp.bounds(X[j])
        y, _, flag, _ = daqp.solve(
            qp.H.copy(),
            qp.f.copy(),
            qp.G[qp.n_simple :].copy(),
            bu,
            bl,
            np.zeros(bu.size, dtype=np.int32),
            primal_tol=1e-10,
        )
        if flag >= 1:
            worst = max(worst, float(np.max(np.abs(warm.y[j] - y))))
    regions = batch.cache.n_regions
    rows.append(
        BenchRow(
            "batch",
            f"TubeBatch, {B} QPs, cold cache (per QP)",
            t_cold / B,
            None,
            "s",
            1,
            f"{int(cold.solver.sum())} DAQP solves built {regions} laws; "
            f"hit rate {cold.hit_rate:.4f}",
            tag,
            {"regions": regions, "solver_calls": int(cold.solver.sum())},
        )
    )
    med, p99 = _stats(warm_times)
    rows.append(
        BenchRow(
            "batch",
            f"TubeBatch, {B} QPs, warm cache (per QP)",
            med,
            p99,
            "s",
            len(warm_times),
            f"hit rate {warm.hit_rate:.4f}; max |y - y_daqp| on {sample.size} states {worst:.1e}",
            tag,
            {"max_error_vs_daqp": worst},
        )
    )
    med, p99 = _stats(hint_times)
    rows.append(
        BenchRow(
            "batch",
            f"TubeBatch, next step of {B} QPs, hinted (per QP)",
            med,
            p99,
            "s",
            len(hint_times),
            f"hit rate {nxt.hit_rate:.4f}",
            tag,
        )
    )
    rows += _batch_vs_serial(cfg, tag)
    _log(log, rows)
    return rows


def _group_egp(cfg: BenchConfig, tag: str, log: TextIO | None) -> list[BenchRow]:
    from encircle.partition import find_egp

    rows: list[BenchRow] = []
    rng = np.random.default_rng(cfg.seed + 4)
    for n in cfg.egp_sizes:
        for M in sorted({4, min(8, n)} | ({32} if n >= 100 else set())):
            configs: list[NDArray[np.float64]] = []
            while len(configs) < cfg.egp_repeats:
                ang = rng.uniform(0.0, 2 * math.pi, n)
                P = np.column_stack([np.cos(ang), np.sin(ang)]) * rng.uniform(20, 100, (n, 1))
                configs.append(P)
            times = []
            found = 0
            for P in configs:
                t0 = time.perf_counter_ns()
                egp = find_egp(P, (0.0, 0.0), M)
                times.append((time.perf_counter_ns() - t0) * 1e-9)
                found += bool(egp.exists)
            med, p99 = _stats(times)
            rows.append(
                BenchRow(
                    "egp",
                    f"find_egp, N={n}, M={M}",
                    med,
                    p99,
                    "s",
                    len(times),
                    f"EGP found in {found}/{len(times)} random configurations",
                    tag,
                    {"N": n, "M": M, "found": found},
                )
            )
    _log(log, rows)
    return rows


def _group_horizon(cfg: BenchConfig, tag: str, log: TextIO | None) -> list[BenchRow]:
    rows: list[BenchRow] = []
    n = cfg.solves
    for K in cfg.horizons:
        traj = _trajectory(K, n, cfg.seed + K)
        clear_memos()  # as in the tube-qp group: the timed tube builds its own laws
        tube = _tube_path(K, traj)
        t_enc = _time_calls(tube.control, list(traj))
        clear_memos()
        tube_xy = _tube_path(K, traj)
        t_xy = _time_calls(_xy_caller(tube_xy), traj.tolist())
        bare = _bare_solver(K, traj)
        tube0 = _tube_path(K, traj, max_laws=0)
        t0_ = _time_calls(tube0.control, list(traj))
        med, p99 = _stats(t_enc)
        mb, pb = _stats(bare)
        m0, p0 = _stats(t0_)
        st = tube.law_stats
        rows.append(
            BenchRow(
                "horizon",
                f"K={K}: encircle SectorTube.control",
                med,
                p99,
                "s",
                n,
                f"{tube.n_vars} variables; {med / mb:.2f}x bare; {st['laws']} laws, "
                f"{st['misses']} solver calls",
                tag,
                {"K": K},
            )
        )
        mx, px = _stats(t_xy)
        rows.append(
            BenchRow(
                "horizon",
                f"K={K}: encircle SectorTube.control_xy",
                mx,
                px,
                "s",
                n,
                f"{mx / mb:.2f}x bare",
                tag,
                {"K": K},
            )
        )
        rows.append(
            BenchRow("horizon", f"K={K}: encircle, cache off", m0, p0, "s", n, "", tag, {"K": K})
        )
        rows.append(
            BenchRow("horizon", f"K={K}: bare solver call", mb, pb, "s", n, "", tag, {"K": K})
        )
    _log(log, rows)
    return rows


def _rss() -> tuple[int, int]:
    """Current and peak resident set size in bytes (``/proc/self/status``)."""
    cur = peak = 0
    try:
        with open("/proc/self/status", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    cur = int(line.split()[1]) * 1024
                elif line.startswith("VmHWM:"):
                    peak = int(line.split()[1]) * 1024
    except OSError:  # pragma: no cover - not on Linux
        import resource

        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        cur = peak
    return cur, peak


#: Episodes of the memory sweep after which its bounded caches are full: the explicit
#: laws' memo (:data:`encircle.tube.explicit.LAW_MEMO_SIZE` laws, with the QPs their keys
#: keep alive) and the reset memo fill within about this many egp-tmpc episodes (the peak
#: RSS grows by ~80 % from 100 to 1,000 episodes and by ~5 % from 1,000 to 10,000). Before
#: it, growth is the caches filling, not a leak, so flatness is judged only from here on.
MEMORY_WARM_EPISODES = 1000


def _group_memory(cfg: BenchConfig, tag: str, log: TextIO | None) -> list[BenchRow]:
    import tempfile

    total = cfg.sweep
    checkpoints = sorted({max(1, total // 10), total})
    marks: list[tuple[int, int, int, float]] = []
    # the sweep's own memory: the memos the earlier groups filled emptied, and the peak
    # resident size they set forgotten (Linux), so the checkpoints read this sweep's
    clear_memos()
    gc.collect()
    peak_reset = reset_peak_rss()
    t_start = time.perf_counter()
    method = "simulate loop"
    try:
        experiments: Any = importlib.import_module("encircle.experiments")
    except ImportError:  # pragma: no cover - the experiments package ships with encircle
        experiments = None
    if experiments is not None:
        Axes, Plan = experiments.Axes, experiments.Plan
        ResultStore, SerialExecutor = experiments.ResultStore, experiments.SerialExecutor
        run_sweep = experiments.run_sweep
        method = "experiments.run_sweep, serial executor, SQLite store"
        axes = Axes(
            family=("uniform",),
            n_pursuers=(5,),
            strategy=("egp-tmpc",),
            evader=("random",),
        )
        with tempfile.TemporaryDirectory() as tmp:
            store = ResultStore(Path(tmp) / "bench-sweep.sqlite")
            try:
                for c in checkpoints:
                    plan = Plan(name="bench-memory", seeds=c, axes=axes, seed=cfg.seed)
                    run_sweep(plan, store, SerialExecutor(), resume=True)
                    cur, peak = _rss()
                    marks.append((c, cur, peak, time.perf_counter() - t_start))
            finally:
                store.close()
    else:  # pragma: no cover - the experiments package ships with encircle
        from encircle.scenario import Scenario
        from encircle.simulate import simulate

        sc = Scenario.paper()
        done = 0
        for c in checkpoints:
            while done < c:
                simulate(sc, "egp-tmpc", "random", seed=done)
                done += 1
            cur, peak = _rss()
            marks.append((c, cur, peak, time.perf_counter() - t_start))
    rows = []
    first = marks[0]
    for c, cur, peak, secs in marks:
        rows.append(
            BenchRow(
                "memory",
                f"sweep peak RSS after {c} episodes",
                float(peak),
                None,
                "B",
                c,
                f"current RSS {cur / 2**20:.1f} MiB; {c / secs:.0f} episodes/s; {method}"
                + ("" if peak_reset else "; peak since the process started (not resettable)")
                + (
                    ""
                    if c == first[0]
                    else f"; growth since {first[0]}: {(peak - first[2]) / 2**20:+.1f} MiB"
                ),
                tag,
                {"current_rss": cur, "seconds": secs, "method": method},
            )
        )
    _log(log, rows)
    return rows


_RUNNERS: dict[str, Callable[[BenchConfig, str, TextIO | None], list[BenchRow]]] = {
    "tube-qp": _group_tube_qp,
    "team-step": _group_team_step,
    "episode": _group_episode,
    "batch": _group_batch,
    "egp": _group_egp,
    "horizon": _group_horizon,
    "memory": _group_memory,
}


def _log(log: TextIO | None, rows: Sequence[BenchRow]) -> None:
    if log is not None:
        for r in rows:
            print(f"  {r.group:<10} {r.name:<58} {_fmt(r.median, r.unit):>10}", file=log)
        log.flush()


# -- targets ---------------------------------------------------------------------------------


def _targets(report_rows: Sequence[BenchRow]) -> list[Target]:
    def find(group: str, prefix: str) -> BenchRow | None:
        for r in report_rows:
            if r.group == group and r.name.startswith(prefix) and r.median is not None:
                return r
        return None

    out: list[Target] = []

    def check(name: str, goal: str, value: float | None, limit: float, unit: str) -> None:
        if value is None or not math.isfinite(value):
            out.append(Target(name, goal, "not measured", None))
            return
        met = value <= limit
        shown = _fmt(value, unit)
        detail = "" if met else f"missed by {_fmt(value - limit, unit)} ({value / limit:.2f}x)"
        out.append(Target(name, goal, shown, met, detail))

    enc = find("tube-qp", "encircle SectorTube.control, trajectory")
    bare = find("tube-qp", "bare solver")
    cvx = find("tube-qp", "cvxpy")
    check("tube QP K=10 median", "<= 10 us", enc.median if enc else None, 10e-6, "s")
    if enc and cvx and enc.median and cvx.median:
        ratio = cvx.median / enc.median
        out.append(
            Target(
                "tube QP vs cvxpy",
                ">= 100x faster",
                f"{ratio:.0f}x",
                ratio >= 100,
                "" if ratio >= 100 else f"short by a factor {100 / ratio:.1f}",
            )
        )
    else:
        out.append(Target("tube QP vs cvxpy", ">= 100x faster", "not measured", None))
    if enc and bare and enc.median and bare.median:
        ratio = enc.median / bare.median
        out.append(
            Target(
                "tube QP vs bare solver call",
                "<= 1.5x",
                f"{ratio:.2f}x",
                ratio <= 1.5,
                "" if ratio <= 1.5 else f"over by a factor {ratio / 1.5:.2f}",
            )
        )
    else:
        out.append(Target("tube QP vs bare solver call", "<= 1.5x", "not measured", None))
    t5 = find("team-step", "egp-tmpc team step, N=5")
    check("egp-tmpc team step N=5", "<= 80 us", t5.median if t5 else None, 80e-6, "s")
    steps = [
        r
        for r in report_rows
        if r.group == "team-step" and r.name.startswith("egp-tmpc") and r.median is not None
    ]
    if len(steps) >= 2:
        lo, hi = steps[0], steps[-1]
        n_lo, n_hi = lo.extra["N"], hi.extra["N"]
        growth = (hi.median or 0.0) / (lo.median or 1.0)
        linear = growth <= n_hi / n_lo
        out.append(
            Target(
                "egp-tmpc team step grows linearly in N",
                f"time(N={n_hi}) / time(N={n_lo}) <= {n_hi / n_lo:.0f} (linear)",
                f"{growth:.2f}",
                linear,
                "",
            )
        )
    ep = find("episode", "paper scenario (norm inf)")
    check("paper episode end to end", "<= 10 ms", ep.median if ep else None, 10e-3, "s")
    bw = [r for r in report_rows if r.group == "batch" and "warm" in r.name]
    bwr = bw[0] if bw else None
    check("batched path per QP (warm, 10,000)", "<= 2 us", bwr.median if bwr else None, 2e-6, "s")
    big = [r for r in report_rows if r.group == "egp" and r.extra.get("N") == 1000]
    e1000 = max(big, key=lambda r: r.median or 0.0) if big else None
    check("EGP N=1000", "<= 50 ms", e1000.median if e1000 else None, 50e-3, "s")
    _issue14_targets(report_rows, out)
    mem = [r for r in report_rows if r.group == "memory"]
    if len(mem) >= 2 and mem[0].median and mem[-1].median:
        growth = (mem[-1].median - mem[0].median) / mem[0].median
        warm = mem[0].n >= MEMORY_WARM_EPISODES
        out.append(
            Target(
                "sweep memory flat in episodes",
                f"peak RSS at {mem[-1].n} within 10% of {mem[0].n}",
                f"{growth * 100:+.1f}%",
                (growth <= 0.10) if warm else None,
                ""
                if warm
                else (
                    f"not judged: the first checkpoint ({mem[0].n} episodes) comes before the "
                    f"bounded caches fill (about {MEMORY_WARM_EPISODES:,} episodes: the law "
                    "memo's 8,192 laws and their QPs); the full run compares 1,000 and 10,000"
                ),
            )
        )
    else:
        out.append(Target("sweep memory flat in episodes", "flat", "not measured", None))
    return out


def _issue14_targets(report_rows: Sequence[BenchRow], out: list[Target]) -> None:
    """Issue 14's targets: single paper episodes and the batched engine against serial."""

    def episode(strategy: str, backend: str) -> BenchRow | None:
        for r in report_rows:
            if (
                r.group == "episode"
                and r.extra.get("strategy") == strategy
                and r.extra.get("norm") == "inf"
                and r.extra.get("kernels", "python") == backend
            ):
                return r
        return None

    # the reference code (simulate()'s default), then the same episode with the kernels
    # (ENCIRCLE_KERNELS=numba: a loop over simulate() that has paid Numba's load)
    for backend in ("python", "numba"):
        for strategy, limit in (("egp-tmpc", 10e-3), ("voronoi", 15e-3)):
            r = episode(strategy, backend)
            if r is None and backend == "numba":
                continue  # (Numba not installed: the reference rows only)
            label = "" if backend == "python" else ", numba kernels"
            name = f"paper episode, {strategy} vs {r.extra['evader'] if r else '-'}{label}"
            goal = f"<= {limit * 1e3:.0f} ms end to end (bare-loop ratio in the same run)"
            if r is None or r.median is None:
                out.append(Target(name, goal, "not measured", None, issue=14))
                continue
            met = r.median <= limit
            shown = f"{_fmt(r.median, 's')} (x{r.extra['bare_loop_ratio']:.0f} bare)"
            detail = (
                "" if met else f"missed by {_fmt(r.median - limit, 's')} ({r.median / limit:.2f}x)"
            )
            out.append(Target(name, goal, shown, met, detail, issue=14))
    for strategy, evader in BATCH_PAIRS:
        found = [
            r
            for r in report_rows
            if r.group == "batch"
            and r.extra.get("strategy") == strategy
            and r.extra.get("evader") == evader
        ]
        name = f"batched vs serial, {strategy} vs {evader}"
        if not found:
            out.append(Target(name, ">= 100x serial simulate()", "not measured", None, issue=14))
            continue
        r = found[0]
        ratio = float(r.extra["ratio"])
        goal = f">= 100x serial simulate() (B={r.extra['B']}; issue: B=1000)"
        detail = "" if ratio >= 100 else f"short by a factor {100 / ratio:.1f}"
        bound = float(r.extra.get("ratio_bound", math.inf))
        if ratio < 100 and bound < 100:
            detail += (
                f"; the native solver calls alone cap it at x{bound:.0f} "
                "(games equal to simulate()'s make the same calls)"
            )
        out.append(Target(name, goal, f"x{ratio:.1f}", ratio >= 100, detail, issue=14))


# -- running and printing --------------------------------------------------------------------


def run_suite(config: BenchConfig | None = None, *, log: TextIO | None = None) -> BenchReport:
    """Run the benchmark suite.

    Parameters
    ----------
    config : BenchConfig, optional
        Sizes (default: the full suite).
    log : file, optional
        Where to print rows as they complete.

    Returns
    -------
    BenchReport
    """
    cfg = config if config is not None else BenchConfig()
    machine = machine_info()
    tag = machine["tag"]
    t0 = time.perf_counter()
    rows: list[BenchRow] = []
    for g in GROUPS:
        if g in cfg.groups:
            if log is not None:
                print(f"[{g}]", file=log)
            w0, c0 = time.perf_counter(), time.process_time()
            done = _RUNNERS[g](cfg, tag, log)
            share = (time.process_time() - c0) / max(time.perf_counter() - w0, 1e-9)
            # the CPU this process got while the group ran: below ~90% the figures include
            # time spent waiting for a core (a shared or loaded machine)
            rows.extend(replace(r, extra={**r.extra, "cpu_share": share}) for r in done)
    with contextlib.suppress(OSError):  # no load average off Unix
        machine["load_average_end"] = list(os.getloadavg())
    return BenchReport(machine, cfg, tuple(rows), tuple(_targets(rows)), time.perf_counter() - t0)


def _fmt(value: float | None, unit: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if unit == "B":
        return f"{value / 2**20:.1f} MiB"
    a = abs(value)
    if a >= 1.0:
        return f"{value:.2f} s"
    if a >= 1e-3:
        return f"{value * 1e3:.2f} ms"
    return f"{value * 1e6:.2f} us"


def format_report(report: BenchReport) -> str:
    """The report as text: machine, one table of all rows, then the targets."""
    m = report.machine
    lines = [
        "encircle benchmark suite",
        f"machine: {m['cores']} cores ({m['usable_cores']} usable), {m['cpu']}; {m['platform']}",
        f"python {m['python']}, numpy {m['numpy']}, daqp {m['daqp']}, cvxpy {m['cvxpy']}, "
        f"numba {m.get('numba', '-')}; kernels {m.get('kernels', '-')}; "
        f"load average at start {', '.join(f'{v:.2f}' for v in m.get('load_average', []))}"
        + (
            f", at end {', '.join(f'{v:.2f}' for v in m['load_average_end'])}"
            if "load_average_end" in m
            else ""
        ),
        "",
    ]
    head = ("group", "case", "median", "p99", "n", "cpu", "notes", "machine")
    table = [head]
    for r in report.rows:
        share = r.extra.get("cpu_share")
        table.append(
            (
                r.group,
                r.name,
                _fmt(r.median, r.unit),
                _fmt(r.p99, r.unit),
                str(r.n),
                "-" if share is None else f"{min(share, 9.99) * 100:.0f}%",
                r.note,
                r.machine,
            )
        )
    widths = [max(len(row[i]) for row in table) for i in range(6)]
    for i, row in enumerate(table):
        cells = [row[0].ljust(widths[0]), row[1].ljust(widths[1])]
        cells += [row[k].rjust(widths[k]) for k in range(2, 6)]
        lines.append("  ".join(cells) + "  " + row[6] + ("  [" + row[7] + "]" if row[7] else ""))
        if i == 0:
            lines.append("-" * (sum(widths) + 10 + len("notes")))
    lines.append(
        "cpu: CPU time this process got while the group ran, over wall time; below ~90% "
        "the figures include waiting for a core (a shared machine)."
    )
    for issue in sorted({t.issue for t in report.targets}):
        lines += ["", f"targets (issue {issue}):"]
        for t in report.targets:
            if t.issue != issue:
                continue
            if t.met is None:
                verdict = "not measured" if t.measured == "not measured" else "not judged"
            else:
                verdict = "MET" if t.met else "MISSED"
            lines.append(
                f"  {t.name:<42} goal {t.goal:<48} measured {t.measured:<12} {verdict}"
                + (f" - {t.detail}" if t.detail else "")
            )
    lines.append(f"\ntotal {report.seconds:.1f} s")
    return "\n".join(lines)


# -- command line ----------------------------------------------------------------------------


def run_command(args: argparse.Namespace, out: TextIO) -> int:
    """Run the suite for parsed ``bench`` options; print the table to ``out``."""
    cfg = BenchConfig.quick() if args.quick else BenchConfig()
    if args.only:
        cfg = replace(cfg, groups=tuple(args.only))
    if args.no_cvxpy:
        cfg = replace(cfg, cvxpy=False)
    if args.json is not None:
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.touch()  # an unwritable path fails now, not after the run
    report = run_suite(cfg, log=sys.stderr)
    print(format_report(report), file=out)
    if args.json is not None:
        Path(args.json).write_text(json.dumps(report.to_dict(), indent=2), encoding="utf-8")
        print(f"wrote {args.json}", file=out)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m benchmarks``: the ``bench`` subcommand as a program.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status.
    """
    from encircle.cli import Parser, run_parser
    from encircle.cli.bench import register

    parser = Parser(prog="python -m benchmarks")
    register(parser.add_subparsers(dest="command", parser_class=Parser))
    return run_parser(parser, ["bench", *(sys.argv[1:] if argv is None else list(argv))])
