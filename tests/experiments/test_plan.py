"""Plans: TOML schema and errors, episode ids and derived seeds."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from encircle.errors import EncircleError
from encircle.evaders import EVADERS
from encircle.experiments import Axes, Plan, PlanError, builtin_plans, derive_seed, load_plan
from encircle.experiments.families import FAMILIES
from encircle.strategies import STRATEGIES

GOOD = """
name = "mine"
description = "two families"
seeds = 3
seed = 11

[axes]
family = ["uniform", "clustered"]
n_pursuers = [5, 6]
speed_ratio = [1.1, 1]
norm = ["inf", "2"]
strategy = ["egp-tmpc", "direct-charge"]
evader = ["straight", "random"]

[scenario]
capture_radius = 4.0
max_steps = 500
[scenario.tube]
horizon = 8

[strategy_options.egp-tmpc]
sectors = 5

[evader_options.straight]
heading = 1.0
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "plan.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_builtin_plans_load_and_are_valid() -> None:
    assert {"smoke", "paper-claim"} <= set(builtin_plans())
    smoke = load_plan("smoke")
    assert smoke.name == "smoke" and 0 < smoke.size <= 64
    claim = load_plan("paper-claim")
    assert claim.axes.family == FAMILIES
    assert claim.axes.n_pursuers == (5,) and claim.axes.speed_ratio == (1.1,)
    assert claim.axes.norm == ("inf",)
    assert claim.base.evader_speed == 1.0 and claim.base.capture_radius == 5.0
    assert "egp-tmpc" in claim.axes.strategy and "direct-charge" in claim.axes.strategy
    # every registered evader is in the claim's evader library
    assert set(claim.axes.evader) == set(EVADERS.names())
    # intervals narrower than +-5 points at any rate: n >= 385 gives a Wilson half-width
    # below 0.05 at p = 0.5, its widest
    assert claim.seeds >= 385


def test_toml_loads_every_field(tmp_path: Path) -> None:
    plan = Plan.from_toml(write(tmp_path, GOOD))
    assert plan.name == "mine" and plan.seeds == 3 and plan.seed == 11
    assert plan.axes.speed_ratio == (1.1, 1.0)
    assert plan.axes.size == 2 * 2 * 2 * 2 * 2 * 2
    assert plan.size == 3 * 64
    assert plan.base.capture_radius == 4.0 and plan.base.max_steps == 500
    assert plan.base.tube.horizon == 8
    assert plan.base.evader_speed == 1.0  # the paper's, not overridden
    assert dict(plan.strategy_options["egp-tmpc"]) == {"sectors": 5}
    assert dict(plan.evader_options["straight"]) == {"heading": 1.0}


def test_toml_round_trip(tmp_path: Path) -> None:
    plan = Plan.from_toml(write(tmp_path, GOOD))
    again = Plan.from_toml_text(plan.to_toml())
    assert again.to_dict() == plan.to_dict()
    assert again.fingerprint == plan.fingerprint
    assert [s.id for s in again.episodes()] == [s.id for s in plan.episodes()]


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("seeds = 3", "seeds = 3\nrepeats = 2"), "unknown field(s) ['repeats']"),
        (("[axes]", "[axes]\nfamilies = ['ring']"), "axes: unknown field(s) ['families']"),
        (
            ("max_steps = 500", "max_steps = 500\npursuers = [[0, 1]]"),
            "scenario: unknown field(s) ['pursuers']",
        ),
        (("horizon = 8", "horizon = 8\nK = 3"), "tube: unknown field(s) ['K']"),
        (('"uniform", "clustered"', '"uniform", "blob"'), "unknown family 'blob'"),
        (('strategy = ["egp-tmpc"', 'strategy = ["egp-tmpd"'), "unknown strategy 'egp-tmpd'"),
        (('evader = ["straight"', 'evader = ["sideways"'), "unknown evader 'sideways'"),
        (("n_pursuers = [5, 6]", "n_pursuers = [2]"), "axes.n_pursuers"),
        (("speed_ratio = [1.1, 1]", "speed_ratio = [0]"), "axes.speed_ratio"),
        (('norm = ["inf", "2"]', 'norm = ["1"]'), "axes.norm"),
        (("seeds = 3", "seeds = 0"), "seeds must be an integer >= 1, got 0"),
        (('name = "mine"', 'name = "my plan"'), "name must be"),
        (("sectors = 5", "sectors = 5\nspeed = 2"), "strategy_options.egp-tmpc"),
        (("heading = 1.0", "heading = 'north'"), "evader_options.straight"),
        (
            ("[evader_options.straight]", "[evader_options.widest-gap]"),
            "'widest-gap' is not in axes.evader",
        ),
        (("capture_radius = 4.0", "capture_radius = -4.0"), "capture_radius must be > 0"),
        (
            ('family = ["uniform", "clustered"]', 'family = ["ring", "ring"]'),
            "lists ['ring'] more than once",
        ),
    ],
)
def test_bad_plans_name_the_field(tmp_path: Path, edit: tuple[str, str], message: str) -> None:
    old, new = edit
    assert old in GOOD
    path = write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(PlanError) as info:
        Plan.from_toml(path)
    assert message in str(info.value)
    assert str(path) in str(info.value)
    assert isinstance(info.value, (EncircleError, ValueError))


def test_unknown_names_list_what_is_registered() -> None:
    with pytest.raises(PlanError) as info:
        Axes(strategy=("nope",))
    for name in STRATEGIES.names():
        assert name in str(info.value)
    with pytest.raises(PlanError) as info:
        Axes(evader=("nope",))
    for name in EVADERS.names():
        assert name in str(info.value)


def test_missing_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(PlanError, match="missing required field"):
        Plan.from_toml(write(tmp_path, 'name = "x"\n'))
    with pytest.raises(PlanError, match="not valid TOML"):
        Plan.from_toml(write(tmp_path, "name = \n"))
    with pytest.raises(PlanError, match="cannot read plan file"):
        Plan.from_toml(tmp_path / "absent.toml")
    with pytest.raises(PlanError, match=r"unknown plan 'nonesuch'.*smoke"):
        load_plan("nonesuch")


def test_episodes_are_the_product_with_unique_ids(make_plan: Callable[..., Plan]) -> None:
    plan = make_plan(seeds=3)
    specs = list(plan.episodes())
    assert len(specs) == plan.size == 3 * 2 * 2 * 2
    assert len({s.id for s in specs}) == len(specs)
    assert specs[0].id == "ring/n5/r1.1/inf/egp-tmpc/widest-gap/0"
    # replicate-major: a partial sweep is balanced over the cells
    assert [s.replicate for s in specs] == sorted(s.replicate for s in specs)


def test_seed_derivation_is_sha256_of_the_parts() -> None:
    digest = hashlib.sha256(b"scenario\x1f7\x1fring\x1f5\x1f0").digest()
    assert derive_seed("scenario", 7, "ring", 5, 0) == int.from_bytes(digest[:8], "big") >> 1
    assert 0 <= derive_seed("a") < 2**63
    assert derive_seed(1.1) != derive_seed(1.1000000000000003)  # floats by exact repr


def test_common_random_numbers(make_plan: Callable[..., Plan]) -> None:
    plan = make_plan(seeds=2, speed_ratio=(1.1, 1.0))
    specs = list(plan.episodes())
    by_cell: dict[tuple[str, int], set[int]] = {}
    for s in specs:
        by_cell.setdefault((s.family, s.replicate), set()).add(s.scenario_seed)
    # one initial state per (family, N, replicate), shared by strategies, evaders, ratios
    assert all(len(v) == 1 for v in by_cell.values())
    assert len({next(iter(v)) for v in by_cell.values()}) == len(by_cell)
    # the simulation seed does not depend on the strategy
    sims: dict[tuple[object, ...], set[int]] = {}
    for s in specs:
        key = (s.family, s.speed_ratio, s.evader, s.replicate)
        sims.setdefault(key, set()).add(s.seed)
    assert all(len(v) == 1 for v in sims.values())
    assert len({next(iter(v)) for v in sims.values()}) == len(sims)


@pytest.mark.slow
def test_ids_and_seeds_do_not_depend_on_the_process(make_plan: Callable[..., Plan]) -> None:
    plan = make_plan()
    here = [(s.id, s.scenario_seed, s.seed) for s in plan.episodes()]
    code = (
        "import json, sys\n"
        "from encircle.experiments import Plan\n"
        "plan = Plan.from_toml_text(sys.stdin.read())\n"
        "print(json.dumps([(s.id, s.scenario_seed, s.seed) for s in plan.episodes()]))\n"
    )
    for hashseed in ("0", "12345"):
        env = {**os.environ, "PYTHONHASHSEED": hashseed}
        out = subprocess.run(
            [sys.executable, "-c", code],
            input=plan.to_toml(),
            capture_output=True,
            text=True,
            env=env,
            check=True,
            timeout=60,
        ).stdout
        assert [tuple(x) for x in json.loads(out)] == here


def test_fingerprint_tracks_what_fixes_results(make_plan: Callable[..., Plan]) -> None:
    plan = make_plan()
    same = [
        make_plan(name="renamed"),
        make_plan(seeds=5),
        make_plan(family=("ring",)),
        plan.select(strategy="egp-tmpc"),
    ]
    assert all(p.fingerprint == plan.fingerprint for p in same)
    d = plan.to_dict()
    other_seed = Plan.from_dict({**d, "seed": 8})
    other_base = Plan.from_dict({**d, "scenario": {**d["scenario"], "max_steps": 301}})
    other_opts = Plan.from_dict({**d, "strategy_options": {"egp-tmpc": {"sectors": 5}}})
    for p in (other_seed, other_base, other_opts):
        assert p.fingerprint != plan.fingerprint


def test_select_keeps_ids_and_seeds(make_plan: Callable[..., Plan]) -> None:
    plan = make_plan(seeds=2)
    sub = plan.select(strategy="egp-tmpc", family=["near-degenerate"])
    all_specs = {s.id: (s.scenario_seed, s.seed) for s in plan.episodes()}
    sub_specs = list(sub.episodes())
    assert len(sub_specs) == 2 * 2  # seeds x evaders
    for s in sub_specs:
        assert s.strategy == "egp-tmpc" and s.family == "near-degenerate"
        assert all_specs[s.id] == (s.scenario_seed, s.seed)
    with pytest.raises(PlanError, match=r"\['voronoi'\] not in the plan's axes.strategy"):
        plan.select(strategy="voronoi")
    with pytest.raises(PlanError, match="cannot select on 'colour'"):
        plan.select(colour="red")


def test_spec_rebuilds_the_same_scenario(make_plan: Callable[..., Plan]) -> None:
    spec = next(iter(make_plan().episodes()))
    a, b = spec.scenario(), spec.scenario()
    assert a == b
    assert a.pursuers.tobytes() == b.pursuers.tobytes()
    assert a.max_steps == 300


def test_the_specs_of_one_start_share_its_scenario_sampled_once(
    make_plan: Callable[..., Plan],
) -> None:
    import numpy as np

    from encircle.experiments import plan as plan_module
    from encircle.experiments.families import sample_scenario
    from encircle.experiments.plan import EpisodeSpec

    specs = list(make_plan().episodes())
    by_start: dict[tuple[object, ...], list[EpisodeSpec]] = {}
    for s in specs:
        by_start.setdefault((s.family, s.scenario_seed), []).append(s)
    assert all(len(v) == 4 for v in by_start.values())  # 2 strategies x 2 evaders
    plan_module._STARTS.clear()
    for group in by_start.values():
        first = group[0].scenario()
        assert all(s.scenario() is first for s in group)
        s0 = group[0]
        direct = sample_scenario(
            s0.family,
            np.random.default_rng(s0.scenario_seed),
            n_pursuers=s0.n_pursuers,
            speed_ratio=s0.speed_ratio,
            norm=s0.norm,
            base=s0.base,
            velocity_scale=s0.velocity_scale,
        )
        assert direct == first and direct.pursuers.tobytes() == first.pursuers.tobytes()
    assert len(plan_module._STARTS) == len(by_start)
    # another base (a different step limit) is another start
    from dataclasses import replace

    s0 = specs[0]
    longer = replace(s0, base=s0.base.with_(max_steps=301))
    assert longer.scenario().max_steps == 301 and s0.scenario().max_steps == 300


def test_the_start_memo_is_bounded(
    make_plan: Callable[..., Plan], monkeypatch: pytest.MonkeyPatch
) -> None:
    from encircle.experiments import plan as plan_module

    monkeypatch.setattr(plan_module._STARTS, "maxsize", 3)
    plan_module._STARTS.clear()
    specs = list(make_plan(seeds=4).episodes())
    for s in specs:
        s.scenario()
    assert len(plan_module._STARTS) == 3


def test_a_shared_start_cannot_be_written_and_its_key_is_exact(
    make_plan: Callable[..., Plan],
) -> None:
    from dataclasses import replace

    spec = next(iter(make_plan().episodes()))
    sc = spec.scenario()
    with pytest.raises(ValueError):
        sc.pursuers.flags.writeable = True  # on bytes: the shared start stays as sampled
    # bases that differ only in the sign of a zero are two starts
    neg = replace(spec, base=spec.base.with_(encirclement_margin=-0.0))
    pos = replace(spec, base=spec.base.with_(encirclement_margin=0.0))
    assert str(neg.scenario().encirclement_margin) == "-0.0"
    assert str(pos.scenario().encirclement_margin) == "0.0"
    # no base: the family's default, as before
    assert replace(spec, base=None).scenario().max_steps == 1000
