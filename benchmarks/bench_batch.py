"""The batched engine against serial ``simulate()``: episodes per second, side by side.

Run from the repository root::

    python benchmarks/bench_batch.py              # B = 1000, serial on 200 of them
    python benchmarks/bench_batch.py --quick      # B = 200, serial on 40
    python benchmarks/bench_batch.py --profile    # also cProfile one scalar episode each
    python benchmarks/bench_batch.py --profile-batch  # also cProfile the batched runs

Rows
----
``batch``
    ``B`` paper-family starts (the four families of :mod:`encircle.experiments.families`
    in turn, ``N = 5``, the paper's speeds and capture radius, seeds ``0 .. B-1``) played
    by :func:`encircle.batch.simulate_batch_table` (outcomes only) and
    :func:`encircle.batch.simulate_batch` (full episodes), against serial
    :func:`encircle.simulate` on the first ``serial`` of them (a rate; starts whose
    strategy cannot start count as played, as the table records them), for egp-tmpc vs
    widest-gap and voronoi vs straight. The ratio is batched over serial episodes/s.
``single``
    One paper episode through ``simulate()`` end to end (egp-tmpc vs widest-gap and voronoi
    vs straight), median of repeats, and the same number of steps of a bare loop that
    only steps the dynamics (``p + u``, ``e + w`` on the same arrays), as a ratio.
``scalar residue``
    For egp-tmpc, the part of the batched run that is scalar by design: every episode's
    ``reset`` (EGP, tubes) and the tube calls of guardians whose current law does not
    certify their state (solver calls, law searches), measured by timing those calls.

The machine's load (``os.getloadavg``, as ``uptime`` prints it) is printed before and after;
compare rows of one run. Nothing here asserts a timing.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import io
import os
import pstats
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import encircle
from benchmarks.suite import WARM_SEED, clear_memos
from encircle import kernels
from encircle.batch import simulate_batch, simulate_batch_table
from encircle.experiments.families import FAMILIES, sample_scenario

PAIRS = (("egp-tmpc", "widest-gap"), ("voronoi", "straight"))


def family_starts(count: int, seed: int = 2021) -> list[encircle.Scenario]:
    """``count`` starts, the families in turn, from one generator."""
    rng = np.random.default_rng(seed)
    return [sample_scenario(FAMILIES[k % len(FAMILIES)], rng, n_pursuers=5) for k in range(count)]


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average: {one:.2f}, {five:.2f}, {fifteen:.2f} ({os.cpu_count()} cores)"


def serial_rate(
    scenarios: list[encircle.Scenario], strategy: str, evader: str
) -> tuple[float, float]:
    """Episodes per wall and per CPU second of ``simulate()`` (failed starts included)."""
    t0, c0 = time.perf_counter(), time.process_time()
    for k, sc in enumerate(scenarios):
        with contextlib.suppress(encircle.NoEGPError, encircle.InfeasibleError):
            encircle.simulate(sc, strategy, evader, seed=k)
    n = len(scenarios)
    return n / (time.perf_counter() - t0), n / (time.process_time() - c0)


def _rate(n: int, wall: float, cpu: float, serial: tuple[float, float]) -> str:
    return (
        f"{n / wall:9.1f} ep/s  x{n / wall / serial[0]:6.1f}   "
        f"(CPU: {n / cpu:9.1f} ep/s  x{n / cpu / serial[1]:6.1f})"
    )


class _Timed:
    """Wraps a callable and adds up its wall time."""

    def __init__(self, fn: Callable[..., Any]) -> None:
        self.fn, self.total, self.calls = fn, 0.0, 0

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.total += time.perf_counter() - t0
            self.calls += 1


def scalar_residue(scenarios: list[encircle.Scenario]) -> tuple[float, float, float, int]:
    """``(wall, reset seconds, scalar tube seconds, scalar tube calls)`` of one egp-tmpc batch."""
    from encircle.strategies.egp_tmpc import EGPTubeMPC
    from encircle.tube.controller import SectorTube

    reset, control = EGPTubeMPC.reset, SectorTube.control_xy
    timed_reset, timed_control = _Timed(reset), _Timed(control)
    EGPTubeMPC.reset = lambda self, *a, **k: timed_reset(self, *a, **k)  # type: ignore[method-assign]
    SectorTube.control_xy = lambda self, *a, **k: timed_control(self, *a, **k)  # type: ignore[method-assign]
    try:
        t0 = time.perf_counter()
        simulate_batch_table(scenarios, "egp-tmpc", "widest-gap", list(range(len(scenarios))))
        wall = time.perf_counter() - t0
    finally:
        EGPTubeMPC.reset, SectorTube.control_xy = reset, control  # type: ignore[method-assign]
    return wall, timed_reset.total, timed_control.total, timed_control.calls


def single(strategy: str, evader: str, repeats: int) -> tuple[float, float, int]:
    """Median seconds of one paper episode through ``simulate()`` and of the bare loop."""
    sc = encircle.Scenario.paper()
    encircle.simulate(sc, strategy, evader, seed=0)  # warm: laws, imports
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        ep = encircle.simulate(sc, strategy, evader, seed=0)
        times.append(time.perf_counter() - t0)
    steps = ep.steps
    up, ue = ep.pursuer_inputs, ep.evader_inputs
    bare = []
    for _ in range(repeats):
        P = np.array(sc.pursuers, dtype=float)
        E = np.array(sc.evader, dtype=float)
        t0 = time.perf_counter()
        for t in range(steps):
            P = P + up[t]
            E = E + ue[t]
        bare.append(time.perf_counter() - t0)
    return statistics.median(times), statistics.median(bare), steps


def profile(strategy: str, evader: str, top: int = 15) -> str:
    sc = encircle.Scenario.paper()
    encircle.simulate(sc, strategy, evader, seed=0)
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(10):
        encircle.simulate(sc, strategy, evader, seed=0)
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(top)
    return out.getvalue()


def profile_batch(
    scenarios: list[encircle.Scenario], strategy: str, evader: str, top: int = 25
) -> str:
    """cProfile of one ``simulate_batch_table`` run of ``scenarios`` (by cumulative time)."""
    seeds = list(range(len(scenarios)))
    prof = cProfile.Profile()
    prof.enable()
    simulate_batch_table(scenarios, strategy, evader, seeds)
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("cumulative").print_stats(top)
    return out.getvalue()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1000, help="episodes per batch (B)")
    parser.add_argument("--serial", type=int, default=200, help="episodes timed serially")
    parser.add_argument("--repeats", type=int, default=7, help="repeats of the single episode")
    parser.add_argument("--quick", action="store_true", help="B = 200, serial on 40")
    parser.add_argument("--profile", action="store_true", help="cProfile scalar episodes")
    parser.add_argument(
        "--profile-batch", action="store_true", help="cProfile the batched runs (table mode)"
    )
    args = parser.parse_args(argv)
    B, S = (200, 40) if args.quick else (args.batch, args.serial)
    print(
        f"bench_batch: B = {B}, serial on {min(S, B)}; kernels {kernels.describe()}; "
        f"before: {load()}"
    )
    starts = family_starts(B)
    warm = family_starts(64, seed=WARM_SEED)  # other starts: every kernel loaded, no memo
    rows: list[tuple[str, str, str]] = []
    for strategy, evader in PAIRS:
        simulate_batch_table(warm, strategy, evader, list(range(len(warm))))
        clear_memos()
        t0, c0 = time.perf_counter(), time.process_time()
        table = simulate_batch_table(starts, strategy, evader, list(range(B)))
        t_table, c_table = time.perf_counter() - t0, time.process_time() - c0
        played = [sc for sc, st in zip(starts, table.status, strict=True) if st == "played"]
        clear_memos()  # the same starts again: not from the table's memos
        t0, c0 = time.perf_counter(), time.process_time()
        simulate_batch(played, strategy, evader, list(range(len(played))))
        t_eps, c_eps = time.perf_counter() - t0, time.process_time() - c0
        clear_memos()
        serial = serial_rate(starts[:S], strategy, evader)
        pair = f"{strategy} vs {evader}"
        counts = {s: table.status.count(s) for s in sorted(set(table.status))}
        rows.append(
            (pair, "serial simulate()", f"{serial[0]:9.1f} ep/s   (CPU: {serial[1]:9.1f} ep/s)")
        )
        rows.append((pair, "simulate_batch_table", _rate(B, t_table, c_table, serial)))
        rows.append((pair, "simulate_batch (episodes)", _rate(len(played), t_eps, c_eps, serial)))
        rows.append((pair, "outcomes", f"{counts}, captured {int(table.captured.sum())}"))
    wall, t_reset, t_tube, calls = scalar_residue(starts)
    rows.append(
        (
            "egp-tmpc vs widest-gap",
            "scalar residue of the batch",
            f"resets {t_reset:.2f} s + tube calls {t_tube:.2f} s ({calls}) of {wall:.2f} s "
            f"({100 * (t_reset + t_tube) / wall:.0f}%)",
        )
    )
    for strategy, evader in PAIRS:
        t_sim, t_bare, steps = single(strategy, evader, args.repeats)
        rows.append(
            (
                f"{strategy} vs {evader}",
                f"paper episode ({steps} steps)",
                f"{t_sim * 1e3:7.2f} ms; bare loop {t_bare * 1e3:.3f} ms; x{t_sim / t_bare:.0f}",
            )
        )
    width = max(len(r[0]) for r in rows), max(len(r[1]) for r in rows)
    for a, b, c in rows:
        print(f"{a:<{width[0]}}  {b:<{width[1]}}  {c}")
    print(f"after: {load()}")
    if args.profile_batch:
        for strategy, evader in PAIRS:
            print(f"\ncProfile of simulate_batch_table, B = {B}, {strategy} vs {evader}:")
            print(profile_batch(starts, strategy, evader))
    if args.profile:
        for strategy, evader in PAIRS:
            print(f"\ncProfile of 10 paper episodes, {strategy} vs {evader} (by own time):")
            print(profile(strategy, evader))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
