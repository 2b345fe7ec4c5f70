"""Campaign for issue 16: several evaders, each kept encircled by its own team.

Usage::

    python benchmarks/teams_campaign.py run --evaders 2 --pursuers 10 --starts 500 \\
        --norm inf --out /tmp/teams/e2n10-inf.jsonl
    python benchmarks/teams_campaign.py summary /tmp/teams/*.jsonl

``run`` draws ``--starts`` random encircling starts (:func:`encircle.experiments.families.
sample_teams_start`, seed ``--seed``, u_p = 1.1, u_e = 1) and plays, on each, egp-tmpc
against one built-in single evader (one instance per evader; straight, widest-gap, random,
flee-nearest in turn) and one coordinated team policy (split, shared-gap in turn), every
``--heavy-every``-th start also against ``dominance`` and ``team-look-ahead``, every
``--falsify-every``-th start the E-evader falsifier, and the Voronoi and Direct Charge
baselines (nearest-evader assignment) against ``widest-gap`` or ``split`` (in turn; egp-tmpc
plays that evader too, for paired capture times). The split at t = 0 is computed once per
start and passed to every game. One JSON line per game; progress on stderr.
``summary`` prints the tables (``--merge``: one table over several files).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from encircle.experiments.families import sample_teams_start
from encircle.teams import simulate_teams, split_pursuers
from encircle.teams.episode import TeamEpisode
from encircle.verify.teams import falsify_teams

SINGLE = ("straight", "widest-gap", "random", "flee-nearest")
COORDINATED = ("split", "shared-gap")
HEAVY = ("dominance", "team-look-ahead")
BASELINE_EVADERS = ("widest-gap", "split")


def _record(ep: TeamEpisode, start: int, strategy: str, evader: str) -> dict[str, Any]:
    owed = ep.owed()
    m = ep.hull_margin[owed]
    enc_rates = [ep.encirclement_rate(j) for j in range(ep.n_evaders)]
    return {
        "start": start,
        "strategy": strategy,
        "evader": evader,
        "steps": ep.steps,
        "captured": ep.captured,
        "n_captured": ep.n_captured,
        "capture_steps": list(ep.capture_steps),
        "last_capture": ep.last_capture_step,
        "losses": list(ep.losses),
        "worst_margin": float(m.min()) if m.size else None,
        "encirclement_rate": [None if math.isnan(r) else r for r in enc_rates],
        "always_encircled": [
            bool(np.all(ep.encircled[ep.active[:, j], j])) for j in range(ep.n_evaders)
        ],
        "solver_failures": list(ep.solver_failures),
    }


def run(args: argparse.Namespace) -> None:
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    t0 = time.time()
    with out.open("w", encoding="utf-8") as fh:
        for s in range(args.first, args.first + args.starts):
            sc = sample_teams_start(
                rng,
                n_evaders=args.evaders,
                n_pursuers=args.pursuers,
                norm=args.norm,
                speed_ratio=1.1,
                evader_speed=1.0,
                max_steps=args.max_steps,
            )
            split = split_pursuers(sc)
            single, team = SINGLE[s % len(SINGLE)], COORDINATED[s % len(COORDINATED)]
            games = [("egp-tmpc", single), ("egp-tmpc", team)]
            if s % args.heavy_every == 0 and not args.light:
                games += [("egp-tmpc", ev) for ev in HEAVY]
            base_ev = BASELINE_EVADERS[s % len(BASELINE_EVADERS)]
            if not args.light:
                if base_ev not in (single, team):
                    games.append(("egp-tmpc", base_ev))
                games += [(b, base_ev) for b in ("voronoi", "direct-charge")]
            for strategy, ev in games:
                steps = args.max_steps if strategy == "egp-tmpc" else args.baseline_steps
                ep = simulate_teams(sc, strategy, ev, seed=s, max_steps=steps, assignment=split)
                fh.write(json.dumps(_record(ep, s, strategy, ev)) + "\n")
            if s % args.falsify_every == 0:
                res = falsify_teams(
                    sc, "egp-tmpc", budget=args.falsify_budget, seed=s, max_steps=args.max_steps
                )
                rec = _record(res.best, s, "egp-tmpc", "falsifier")
                rec["falsifier"] = {
                    "rollouts": res.rollouts,
                    "losses": res.losses,
                    "worst_margin": res.worst_margin,
                    "never_captured": res.never_captured,
                }
                fh.write(json.dumps(rec) + "\n")
            fh.write(json.dumps({"start": s, "done": True}) + "\n")
            fh.flush()
            done = s + 1 - args.first
            if done % 10 == 0:
                print(
                    f"[{time.time() - t0:7.1f}s] {out.name}: {done}/{args.starts} starts",
                    file=sys.stderr,
                    flush=True,
                )
    print(f"done {out} in {time.time() - t0:.1f}s", file=sys.stderr, flush=True)


def summary(args: argparse.Namespace) -> None:
    sets = [[p] for p in args.files] if not args.merge else [list(args.files)]
    for paths in sets:
        rows = [
            json.loads(line)
            for path in paths
            for line in Path(path).read_text().splitlines()
            if line
        ]
        # a start whose games were cut short (a killed run) is dropped whole (a start is
        # complete with its "done" line, or, in files written before it, its last game)
        complete = {
            r["start"] for r in rows if r.get("done") or r.get("strategy") == "direct-charge"
        }
        rows = [r for r in rows if r["start"] in complete and not r.get("done")]
        starts = len(complete)
        names = " + ".join(Path(p).name for p in paths)
        print(f"\n## {names}: {starts} starts, {len(rows)} games")
        groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
        for r in rows:
            groups[(r["strategy"], r["evader"])].append(r)
        print(
            "| strategy | evader | games | per-evader losses | all captured | "
            "last capture median | worst | in own hull (all steps) | worst margin |"
        )
        print("|---|---|---|---|---|---|---|---|---|")
        for (strat, ev), rs in sorted(groups.items()):
            losses = sum(len(r["losses"]) for r in rs)
            cap = sum(r["captured"] for r in rs)
            last = [r["last_capture"] for r in rs if r["last_capture"] is not None]
            med = f"{np.median(last):.0f}" if last else "-"
            worst = f"{max(last)}" if last else "-"
            enc = [a for r in rs for a in r["always_encircled"]]
            wm = [r["worst_margin"] for r in rs if r["worst_margin"] is not None]
            wms = f"{min(wm):.3g}" if wm else "-"
            fals = ""
            if ev == "falsifier":
                roll = sum(r["falsifier"]["rollouts"] for r in rs)
                fl = sum(r["falsifier"]["losses"] for r in rs)
                fals = f" ({roll} rollouts, {fl} with a loss)"
            print(
                f"| {strat} | {ev}{fals} | {len(rs)} | {losses} | {cap}/{len(rs)} | {med} | "
                f"{worst} | {sum(enc)}/{len(enc)} | {wms} |"
            )
        # paired capture times on the same starts (all captured by both)
        for ev in BASELINE_EVADERS:
            egp = {r["start"]: r for r in groups.get(("egp-tmpc", ev), [])}
            for b in ("voronoi", "direct-charge"):
                pairs = [
                    (egp[r["start"]]["last_capture"], r["last_capture"])
                    for r in groups.get((b, ev), [])
                    if r["start"] in egp
                    and r["last_capture"] is not None
                    and egp[r["start"]]["last_capture"] is not None
                ]
                if pairs:
                    a = np.array(pairs, dtype=float)
                    print(
                        f"paired vs {ev}: egp-tmpc median {np.median(a[:, 0]):.0f} vs {b} "
                        f"median {np.median(a[:, 1]):.0f} on {len(pairs)} starts both capture "
                        f"all (egp faster on {int((a[:, 0] < a[:, 1]).sum())})"
                    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--evaders", type=int, default=2)
    r.add_argument("--pursuers", type=int, default=10)
    r.add_argument("--starts", type=int, default=500)
    r.add_argument("--norm", default="inf")
    r.add_argument("--seed", type=int, default=2026)
    r.add_argument("--first", type=int, default=0, help="index (and game seed) of the first start")
    r.add_argument("--max-steps", type=int, default=800)
    r.add_argument("--baseline-steps", type=int, default=400)
    r.add_argument("--heavy-every", type=int, default=10)
    r.add_argument("--falsify-every", type=int, default=25)
    r.add_argument("--falsify-budget", type=int, default=10)
    r.add_argument("--out", required=True)
    r.add_argument(
        "--light",
        action="store_true",
        help="egp-tmpc against one single and one coordinated evader only (no baselines, no "
        "dominance/team-look-ahead); the falsifier still every --falsify-every starts",
    )
    s = sub.add_parser("summary")
    s.add_argument("files", nargs="+")
    s.add_argument("--merge", action="store_true", help="one table for all files")
    args = ap.parse_args()
    if args.cmd == "run":
        run(args)
    else:
        summary(args)


if __name__ == "__main__":
    main()
