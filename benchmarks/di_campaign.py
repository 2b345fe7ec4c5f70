"""The double-integrator campaign: egp-tmpc, Voronoi and Direct Charge on random starts.

Run from the repository root (one process per norm)::

    python -m benchmarks.di_campaign --norm inf --games 500 --out /tmp/di_inf.jsonl
    python -m benchmarks.di_campaign --norm 2 --games 500 --out /tmp/di_2.jsonl
    python -m benchmarks.di_campaign --summarise /tmp/di_inf.jsonl /tmp/di_2.jsonl

Starts: :func:`encircle.experiments.families.sample_encircled_start` (strictly encircled,
an EGP exists, u_p = 1.2, u_e = 1, five pursuers, r_c = 5), then double-integrator pursuers
with ``accel_limit = 0.3`` and initial velocities drawn uniformly in the ball of radius
``--v0`` (the scenario's norm; default 0.6 = half of ``pursuer_speed``). A draw whose
double-integrator tubes cannot start (:class:`~encircle.errors.InfeasibleError` of the
egp-tmpc reset: outside the feasibility region) is rejected and counted, then new
velocities are drawn for the same positions. Evaders cycle through ``--evaders``. Every
start is played by egp-tmpc (double integrator), Voronoi and Direct Charge under the same
dynamics. One JSON line per game.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from encircle.errors import InfeasibleError
from encircle.experiments.families import sample_encircled_start
from encircle.observation import Observation
from encircle.scenario import Scenario
from encircle.simulate import simulate
from encircle.strategies import make_strategy

STRATEGIES = ("egp-tmpc", "voronoi", "direct-charge")


def ball(rng: np.random.Generator, radius: float, norm: str, n: int) -> np.ndarray:
    """``n`` points uniform in the ball of ``radius`` (box or disk)."""
    if norm == "inf":
        return rng.uniform(-radius, radius, size=(n, 2))
    r = radius * np.sqrt(rng.uniform(size=n))
    phi = rng.uniform(0.0, 2.0 * np.pi, size=n)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi)])


def feasible(sc: Scenario) -> bool:
    """Whether the double-integrator egp-tmpc can start at ``sc`` (its reset succeeds)."""
    obs = Observation.make(0, sc.evader, sc.pursuers, sc.pursuer_velocities)
    try:
        make_strategy("egp-tmpc", sc, hints=False).reset(obs, sc.limits, np.random.default_rng(0))
    except InfeasibleError:
        return False
    return True


def draw(
    rng: np.random.Generator,
    norm: str,
    v0: float,
    accel: float,
    near_edge: float,
    rejections: Counter[str],
) -> Scenario:
    """One start inside the feasibility region (module docstring)."""
    while True:
        base = sample_encircled_start(
            rng, norm=norm, speed_ratio=1.2, near_edge=near_edge, rejections=rejections
        )
        rest = base.with_(dynamics="double-integrator", accel_limit=accel)
        if not feasible(rest):
            rejections["double-integrator tubes cannot start at rest"] += 1
            continue
        for _ in range(20):
            vel = ball(rng, v0, norm, base.n_pursuers)
            sc = rest.with_(pursuer_velocities=vel)
            if feasible(sc):
                return sc
            rejections["double-integrator tubes cannot start at the drawn velocities"] += 1
        rejections["positions given up after 20 velocity draws"] += 1


def play(sc: Scenario, strategy: str, evader: str, seed: int) -> dict[str, Any]:
    t0 = time.perf_counter()
    ep = simulate(sc, strategy, evader, seed=seed)
    info = ep.info
    return {
        "strategy": strategy,
        "evader": evader,
        "kept": ep.encirclement_kept,
        "captured": ep.captured,
        "capture_step": ep.capture_step,
        "steps": ep.steps,
        "fallbacks": ep.solver_failures,
        "rpi_violations": info.get("rpi_violations"),
        "shift_violations": info.get("shift_violations"),
        "state_violations": info.get("state_violations"),
        "min_margin": ep.margin_achieved,
        "max_speed": float(
            np.max(sc.limits.pursuer.norm_of(ep.pursuer_velocities))
            if ep.pursuer_velocities is not None
            else 0.0
        ),
        "seconds": time.perf_counter() - t0,
    }


def run(args: argparse.Namespace) -> None:
    rng = np.random.default_rng(args.seed)
    rejections: Counter[str] = Counter()
    evaders = args.evaders.split(",")
    out = Path(args.out)
    with out.open("w", encoding="utf-8") as fh:
        for g in range(args.games):
            sc = draw(rng, args.norm, args.v0, args.accel, args.near_edge, rejections)
            ev = evaders[g % len(evaders)]
            v0 = float(np.max(sc.limits.pursuer.norm_of(sc.pursuer_velocities)))
            for strat in STRATEGIES:
                row = play(sc, strat, ev, seed=g)
                row.update(game=g, norm=args.norm, v0_max=v0)
                fh.write(json.dumps(row) + "\n")
                fh.flush()
        fh.write(json.dumps({"rejections": dict(rejections), "norm": args.norm}) + "\n")


def summarise(paths: list[str]) -> None:
    """Print the campaign's figures, pooling the files (shards) of each norm.

    A game counts only when all three strategies' rows are in (a shard stopped early may
    end inside a game).
    """
    pooled: dict[str, list[dict[str, Any]]] = {}
    for p in paths:
        rows = [json.loads(line) for line in Path(p).read_text().splitlines() if line.strip()]
        games = [r for r in rows if "strategy" in r]
        complete = Counter(r["game"] for r in games)
        for r in rows:
            if "strategy" in r and complete[r["game"]] < len(STRATEGIES):
                continue
            norm = r.get("norm", "?")
            r["shard"] = p
            pooled.setdefault(norm, []).append(r)
    for norm, rows in pooled.items():
        rej = [r for r in rows if "rejections" in r]
        games = [r for r in rows if "strategy" in r]
        shards = sorted({r["shard"] for r in rows})
        print(f"== norm {norm}: {len(games) // len(STRATEGIES)} starts from {shards} ==")
        for strat in STRATEGIES:
            rs = [r for r in games if r["strategy"] == strat]
            if not rs:
                continue
            cap = [r["capture_step"] for r in rs if r["captured"]]
            lost = sum(not r["kept"] for r in rs)
            line = (
                f"{strat:14s} games {len(rs):4d}  encirclement kept {len(rs) - lost:4d} "
                f"({100.0 * (len(rs) - lost) / len(rs):.1f} %)  losses {lost:4d}  captured "
                f"{len(cap):4d}"
            )
            if cap:
                line += f"  capture step median {np.median(cap):.0f} p95 " + (
                    f"{np.percentile(cap, 95):.0f} worst {max(cap)}"
                )
            if strat == "egp-tmpc":
                line += (
                    f"  fallbacks {sum(r['fallbacks'] for r in rs)}  rpi "
                    f"{sum(r['rpi_violations'] or 0 for r in rs)}  shift "
                    f"{sum(r['shift_violations'] or 0 for r in rs)}  state "
                    f"{sum(r['state_violations'] or 0 for r in rs)}"
                )
            line += f"  max speed {max(r['max_speed'] for r in rs):.6g}"
            print(line)

            def med(v: list[int]) -> float:
                done = [c for c in v if c >= 0]
                return float(np.median(done)) if done else -1.0

            by_ev: dict[str, list[int]] = {}
            for r in rs:
                by_ev.setdefault(r["evader"], []).append(r["capture_step"] or -1)
            print(
                "    per evader (median capture step, -1 = not captured): "
                + ", ".join(
                    f"{k} {med(v):.0f} ({sum(c < 0 for c in v)} uncaptured)"
                    for k, v in sorted(by_ev.items())
                )
            )
        if games:
            v0 = [r["v0_max"] for r in games if r["strategy"] == "egp-tmpc"]
            print(f"    initial speeds: max over pursuers per game, median {np.median(v0):.3g}")
        for r in rej:
            print(f"    rejections: {r['rejections']}")


def draws_only(args: argparse.Namespace) -> None:
    """Replay only the draws of the first ``--games`` starts: the rejection counts."""
    rng = np.random.default_rng(args.seed)
    rejections: Counter[str] = Counter()
    for _ in range(args.games):
        sc = draw(rng, args.norm, args.v0, args.accel, args.near_edge, rejections)
        # the games themselves draw nothing from this generator: the same starts follow
        del sc
    print(
        json.dumps(
            {
                "norm": args.norm,
                "seed": args.seed,
                "starts": args.games,
                "rejections": dict(rejections),
            }
        )
    )


def replay(args: argparse.Namespace) -> None:
    """Play games ``seed:game`` again (egp-tmpc only) with the current code, one line each."""
    wanted: dict[int, set[int]] = {}
    for spec in args.replay.split(","):
        seed, game = (int(x) for x in spec.split(":"))
        wanted.setdefault(seed, set()).add(game)
    evaders = args.evaders.split(",")
    for seed, games in sorted(wanted.items()):
        rng = np.random.default_rng(seed)
        rejections: Counter[str] = Counter()
        for g in range(max(games) + 1):
            sc = draw(rng, args.norm, args.v0, args.accel, args.near_edge, rejections)
            if g not in games:
                continue
            ev = evaders[g % len(evaders)]
            ep = simulate(sc, "egp-tmpc", ev, seed=g)
            info = ep.info
            row = {
                "seed": seed,
                "game": g,
                "evader": ev,
                "kept": ep.encirclement_kept,
                "capture_step": ep.capture_step,
                "fallbacks": ep.solver_failures,
                "rejected": info["rejected"],
                "rescued": info["rescued"],
                "rpi_violations": info["rpi_violations"],
                "shift_violations": info["shift_violations"],
                "state_violations": info["state_violations"],
            }
            print(json.dumps(row), flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--norm", choices=("inf", "2"), default="inf")
    ap.add_argument("--games", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--v0", type=float, default=0.6)
    ap.add_argument("--accel", type=float, default=0.3)
    ap.add_argument("--near-edge", type=float, default=0.5)
    ap.add_argument("--evaders", default="widest-gap,straight,random,dominance")
    ap.add_argument("--out", default="/tmp/di_campaign.jsonl")
    ap.add_argument("--summarise", nargs="*")
    ap.add_argument("--draws-only", action="store_true")
    ap.add_argument("--replay", default=None, help="seed:game,... (egp-tmpc only)")
    args = ap.parse_args(argv)
    if args.replay:
        replay(args)
        return 0
    if args.draws_only:
        draws_only(args)
        return 0
    if args.summarise:
        summarise(args.summarise)
        return 0
    run(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
