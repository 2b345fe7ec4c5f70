"""The falsifier on the paper's scenario with double-integrator pursuers (one norm per run).

Run from the repository root::

    python -m benchmarks.di_falsify --norm inf --budget 200
    python -m benchmarks.di_falsify --norm 2 --budget 200

The paper's Sec. V-B start with ``dynamics = "double-integrator"``, ``accel_limit = 0.3``,
``pursuer_speed = 1.2`` (evader speed 1, pursuers at rest), egp-tmpc; the search
(:func:`encircle.verify.falsify`: every built-in evader as a seed, then cross-entropy over
full-speed evader input sequences) minimises the hull margin and maximises survival.
"""

from __future__ import annotations

import argparse
import json
import sys

from encircle.scenario import Scenario
from encircle.verify.falsifier import falsify


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--norm", choices=("inf", "2"), default="inf")
    ap.add_argument("--budget", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    sc = Scenario.paper(args.norm).with_(
        dynamics="double-integrator", accel_limit=0.3, pursuer_speed=1.2
    )
    res = falsify(sc, "egp-tmpc", budget=args.budget, seed=args.seed)
    print(res.summary())
    print(f"  tube check violations summed over rollouts: {res.tube_violations}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({k: v for k, v in res.to_dict().items() if k != "evader_inputs"}, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main())
