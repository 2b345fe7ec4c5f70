"""Where a sweep's time goes: CPU per episode of every strategy x evader cell, batched.

Run from the repository root::

    python -m benchmarks.bench_cells                  # paper-claim's cells, B = 256
    python -m benchmarks.bench_cells --batch 64 --plan paper-claim --skip lookahead

For each strategy x evader cell of the plan (at its first team size, speed ratio and norm),
the cell's first ``--batch`` episodes of the sweep itself (its starts, seeds and options,
the families in turn, as a sweep's batch holds them) are played by
:func:`encircle.batch.simulate_batch_table` as one batch, and the row prints the CPU time
per episode (``time.process_time``, the best of ``--repeats``), the steps per episode, the
CPU time per episode-step, and the cell's share of the total (every cell of a plan has
the same number of episodes, so the shares are those of a sweep's play). The last lines
give the mean CPU time per episode over the cells, the episodes per second that makes on
one core and on every core at perfect scaling, and the rate issue 14 asks for.

Nothing here asserts anything: it prints the figures with the machine and its load.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from typing import Any

import numpy as np

from benchmarks.suite import cpu_model

#: Episodes per second of paper-claim without lookahead on 2 cores, issue 14's target.
TARGET_RATE = 1000.0


def _load() -> str:
    if not hasattr(os, "getloadavg"):
        return "n/a"
    a, b, c = os.getloadavg()
    return f"{a:.2f} {b:.2f} {c:.2f}"


def _cells(plan: Any, batch: int, skip: set[str]) -> dict[tuple[str, str], list[Any]]:
    """The first ``batch`` episode specs of every strategy x evader cell of ``plan``.

    The plan is re-made with enough replicates (``ceil(batch / families)``), so each cell
    holds the sweep's own starts, seeds and options, the families in turn.
    """
    from encircle.experiments import Plan

    data = plan.to_dict()
    families = len(data["axes"]["family"])
    data["seeds"] = max(1, -(-batch // families))
    data["axes"]["n_pursuers"] = data["axes"]["n_pursuers"][:1]
    data["axes"]["speed_ratio"] = data["axes"]["speed_ratio"][:1]
    data["axes"]["norm"] = data["axes"]["norm"][:1]
    data["axes"]["evader"] = [e for e in data["axes"]["evader"] if e not in skip]
    for key in ("strategy_options", "evader_options"):  # options of the cells left out go
        axis = data["axes"][key.split("_")[0]]
        data[key] = {name: opts for name, opts in data.get(key, {}).items() if name in axis}
    cells: dict[tuple[str, str], list[Any]] = {}
    for spec in Plan.from_dict(data, source=plan.name).episodes():
        cells.setdefault((spec.strategy, spec.evader), []).append(spec)
    return {key: specs[:batch] for key, specs in cells.items()}


def main(argv: list[str] | None = None) -> int:
    """Measure every cell and print the table; returns 0."""
    from encircle.batch import simulate_batch_table
    from encircle.experiments import load_plan
    from encircle.experiments.executors import default_workers

    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_cells")
    parser.add_argument("--plan", default="paper-claim")
    parser.add_argument("--batch", type=int, default=256, help="episodes per cell (one batch)")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--skip", nargs="*", default=["lookahead"], metavar="EVADER")
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args(argv)

    plan = load_plan(args.plan)
    cells = _cells(plan, args.batch, set(args.skip))
    cores = default_workers()
    print(f"machine: {cores} cores, {cpu_model()}; Python {platform.python_version()}")
    from encircle import kernels

    print(f"kernels: {kernels.describe()}; load average at start: {_load()}")
    print(
        f"plan {plan.name}: {len(cells)} strategy x evader cells (skipped evaders: "
        f"{', '.join(args.skip) or 'none'}), {args.batch} of its episodes per cell, one batch "
        f"each\n"
    )
    rows: list[tuple[str, str, float, float, int, int]] = []
    for (strategy, evader), specs in cells.items():
        scenarios = [spec.scenario() for spec in specs]
        seeds = [spec.seed for spec in specs]
        opts: dict[str, Any] = {
            "strategy_options": dict(specs[0].strategy_options),
            "evader_options": dict(specs[0].evader_options),
        }
        simulate_batch_table(scenarios[:4], strategy, evader, seeds[:4], **opts)  # warm
        best = float("inf")
        table: Any = None
        for _ in range(args.repeats):
            t0 = time.process_time()
            table = simulate_batch_table(scenarios, strategy, evader, seeds, **opts)
            best = min(best, time.process_time() - t0)
        B = len(specs)
        steps = float(np.sum(table.steps)) / B
        rows.append((strategy, evader, best / B, steps, int(table.captured.sum()), B))
    total = sum(r[2] for r in rows)
    print(
        "| strategy | evader | CPU ms/episode | steps/episode | us/episode-step | share "
        "| captured |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for strategy, evader, per_ep, steps, captured, B in rows:
        per_step = 1e6 * per_ep / steps if steps else float("nan")
        print(
            f"| {strategy} | {evader} | {1e3 * per_ep:.2f} | {steps:.1f} | {per_step:.1f} | "
            f"{100 * per_ep / total:.1f}% | {captured}/{B} |"
        )
    mean = total / len(rows)
    print(f"\nmean CPU per episode over the cells: {1e3 * mean:.2f} ms")
    print(
        f"that is {1 / mean:.0f} episodes/s on one core, {cores / mean:.0f} on {cores} at "
        f"perfect scaling (issue 14's target: {TARGET_RATE:.0f} on 2 cores, i.e. "
        f"{1e3 * 2 / TARGET_RATE:.1f} ms of CPU per episode)"
    )
    print(f"load average at end: {_load()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
