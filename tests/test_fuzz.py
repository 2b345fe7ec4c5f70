"""Hypothesis fuzzing of every public entry point.

The contract under test: whatever the input, a public function either returns a valid
result or raises an :class:`~encircle.errors.EncircleError` subclass (an unknown keyword
option too); the CLI always returns an exit status,
never raises, and reports an error as one line. Every other exception that escapes is a
bug; Hypothesis shrinks it to a minimal input.

Each entry point has two kinds of test: *valid-domain* tests (finite input, degenerate
geometry: duplicate positions, collinear pursuers, the evader on a vertex or an edge),
which also check the results, and *bad-input* tests (NaN, inf, huge and tiny values, wrong
types and shapes), which check that only documented errors escape. The inputs tried are
tabulated in ``docs/verification.md``.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st

import encircle.cli
from encircle import (
    EVADERS,
    STRATEGIES,
    AnglePartition,
    EncircleError,
    InputSet,
    Limits,
    Scenario,
    SectorTube,
    TubeSettings,
    ValidationError,
    find_egp,
    load_episode,
    load_scenario,
    make_evader,
    make_strategy,
    simulate,
    theorem1_holds,
)
from encircle.geometry import (
    angles,
    convex_hull,
    geom_tol,
    hull_margin,
    is_captured,
    is_encircled,
    max_angular_gap,
    nearest_distance,
    segment_distance,
)
from encircle.observation import Observation
from encircle.sets import CONTAINS_RTOL
from encircle.verify import FalsifierConfig, capture_bound, extreme_inputs

#: Shrinking a failure to a minimal example can take minutes; the default run skips it and
#: reports the first failing input. ``ENCIRCLE_FUZZ_SHRINK=1`` turns shrinking back on.
PHASES = (
    tuple(Phase)
    if os.environ.get("ENCIRCLE_FUZZ_SHRINK")
    else (Phase.explicit, Phase.reuse, Phase.generate)
)
FUZZ = settings(
    max_examples=60,
    deadline=None,
    phases=PHASES,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
FEW = settings(FUZZ, max_examples=25)

# -- value strategies ----------------------------------------------------------------------

SPECIAL_FLOATS = [
    0.0,
    -0.0,
    5e-324,
    1e-308,
    1e-154,
    1e154,
    1e300,
    1.7976931348623157e308,
    -1e300,
    math.nan,
    math.inf,
    -math.inf,
]
any_float = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from(SPECIAL_FLOATS)
junk = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=4),
    st.integers(-(2**70), 2**70),
    st.sampled_from([10**400, -(10**400), 2**63, 10**30]),
    any_float,
    st.lists(any_float, max_size=3),
    st.lists(st.lists(any_float, max_size=3), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)
coord = st.floats(-1e4, 1e4, allow_nan=False) | st.sampled_from([0.0, 1e-300, -1e-9, 100.0])


@st.composite
def configs(draw: st.DrawFn, n_min: int = 1, n_max: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Pursuers and evader, often degenerate (finite coordinates)."""
    n = draw(st.integers(n_min, n_max))
    mode = draw(
        st.sampled_from(["random", "duplicates", "collinear", "coincident", "vertex", "edge"])
    )
    pts = np.array([[draw(coord), draw(coord)] for _ in range(n)])
    if mode == "duplicates" and n > 1:
        k = draw(st.integers(1, n - 1))
        pts[k:] = pts[draw(st.integers(0, k - 1))]
    elif mode == "collinear":
        a, d = pts[0], np.array([draw(coord), draw(coord)])
        pts = a + np.outer(np.array([draw(st.floats(-3, 3)) for _ in range(n)]), d)
    elif mode == "coincident":
        pts[:] = pts[0]
    e = np.array([draw(coord), draw(coord)])
    if mode == "vertex":
        e = pts[draw(st.integers(0, n - 1))].copy()
    elif mode == "edge" and n > 1:
        hull = convex_hull(pts)
        i = draw(st.integers(0, len(hull) - 1))
        s = draw(st.floats(0, 1))
        e = hull[i] + s * (hull[(i + 1) % len(hull)] - hull[i])
    return pts, e


def encircling(draw: st.DrawFn, n: int) -> tuple[np.ndarray, np.ndarray]:
    ang = np.sort(np.array([draw(st.floats(0, 2 * math.pi)) for _ in range(n)]))
    r = np.array([draw(st.floats(0.5, 200)) for _ in range(n)])
    e = np.array([draw(coord), draw(coord)])
    return e + np.column_stack([r * np.cos(ang), r * np.sin(ang)]), e


@st.composite
def scenarios(draw: st.DrawFn) -> Scenario:
    """Valid scenarios, encircled or not, with small step limits."""
    if draw(st.booleans()):
        P, e = encircling(draw, draw(st.integers(4, 7)))
    else:
        P, e = draw(configs())
    return Scenario(
        pursuers=P,
        evader=e,
        pursuer_speed=draw(st.sampled_from([0.5, 1.0, 1.0 + 1e-9, 1.1, 2.0, 1e-3])),
        evader_speed=draw(st.sampled_from([0.0, 1e-6, 0.5, 1.0])),
        capture_radius=draw(st.sampled_from([1e-6, 0.5, 5.0, 50.0])),
        norm=draw(st.sampled_from(["inf", "2"])),
        max_steps=draw(st.integers(1, 4)),
        tube=TubeSettings(
            horizon=draw(st.integers(1, 12)), disk_sides=draw(st.sampled_from([4, 7, 16]))
        ),
    )


def only_documented(
    fn: Callable[..., Any], *args: Any, allowed: tuple[type, ...] = (), **kw: Any
) -> Any:
    """Call ``fn``; an EncircleError (or an ``allowed`` type) is an answer, not a crash."""
    try:
        return fn(*args, **kw)
    except (EncircleError, *allowed):
        return None


# -- Scenario construction and TOML loading ------------------------------------------------

FIELDS = {
    "pursuers": st.one_of(st.just([[10, 0], [0, 10], [-10, -10]]), junk),
    "evader": st.one_of(st.just([0, 0]), junk),
    "pursuer_speed": st.one_of(st.just(1.1), junk),
    "evader_speed": st.one_of(st.just(1.0), junk),
    "capture_radius": st.one_of(st.just(5.0), junk),
    "norm": st.one_of(st.sampled_from(["inf", "2"]), junk),
    "max_steps": st.one_of(st.just(10), junk),
    "tube": st.one_of(
        st.just({}),
        st.dictionaries(
            st.sampled_from(["horizon", "Q", "R", "P", "disk_sides", "x"]), junk, max_size=3
        ),
    ),
    "name": st.one_of(st.just("x"), junk),
}


def _check_scenario(s: Scenario) -> None:
    assert s.pursuers.ndim == 2 and s.pursuers.shape[1] == 2
    assert np.all(np.isfinite(s.pursuers)) and np.all(np.isfinite(s.evader))
    assert s.pursuer_speed > 0 and s.evader_speed >= 0 and s.capture_radius > 0
    assert math.isfinite(s.pursuer_speed + s.evader_speed + s.capture_radius)
    assert s.norm in ("inf", "2") and s.max_steps >= 1
    assert Scenario.from_dict(s.to_dict()) == s


@FUZZ
@given(st.fixed_dictionaries({}, optional=FIELDS))
@example({"pursuer_speed": 10**400})
@example({"capture_radius": -(10**400)})
def test_scenario_construction(fields: dict[str, Any]) -> None:
    fields.setdefault("pursuers", [[1.0, 2.0]])
    fields.setdefault("evader", [0.0, 0.0])
    s = only_documented(Scenario, **fields)
    if s is not None:
        _check_scenario(s)


def _toml(value: Any) -> str:
    """A TOML rendering of ``value`` (tables inline); floats may be nan/inf."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return json.dumps(str(value))


toml_junk = st.one_of(
    st.booleans(),
    st.integers(-(2**64), 2**64),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=5),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=3),
    st.lists(st.lists(st.integers(-5, 5) | st.floats(allow_nan=True), max_size=3), max_size=4),
    st.lists(st.one_of(st.integers(), st.text(max_size=2)), max_size=3),
)
TOML_FIELDS = {
    k: st.one_of(st.just(v), toml_junk)
    for k, v in Scenario.paper().to_dict().items()
    if k != "tube"
}
TOML_FIELDS["tube"] = st.one_of(
    st.just({"horizon": 3}),
    st.dictionaries(
        st.sampled_from(["horizon", "Q", "R", "P", "disk_sides", "bogus"]), toml_junk, max_size=3
    ),
    toml_junk,
)
TOML_FIELDS["bogus"] = toml_junk


@st.composite
def toml_documents(draw: st.DrawFn) -> bytes:
    data = draw(st.fixed_dictionaries({}, optional=TOML_FIELDS))
    text = "\n".join(f"{k} = {_toml(v)}" for k, v in data.items()) + "\n"
    how = draw(st.sampled_from(["as is", "as is", "truncate", "delete", "duplicate", "bytes"]))
    if how == "truncate":
        text = text[: draw(st.integers(0, len(text)))]
    elif how == "delete" and text:
        i = draw(st.integers(0, len(text) - 1))
        text = text[:i] + text[i + 1 :]
    elif how == "duplicate":
        text = text + text  # duplicate keys are a TOML error
    raw = text.encode("utf-8")
    if how == "bytes":
        raw = draw(st.binary(max_size=40))
    return raw


@FUZZ
@given(toml_documents())
def test_scenario_toml_loading(raw: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "s.toml"
        path.write_bytes(raw)
        for loader in (Scenario.from_toml, load_scenario):
            s = only_documented(loader, path)
            if s is not None:
                _check_scenario(s)


@FUZZ
@given(
    st.one_of(
        st.text(max_size=12),
        st.sampled_from(["/", ".", "", "paper", "x.toml", "a\x00b", "a\x00b.toml", "/proc/1/mem"]),
    )
)
def test_load_scenario_by_name_or_path(text: str) -> None:
    s = only_documented(load_scenario, text)
    if s is not None:
        _check_scenario(s)


@FEW
@given(
    horizon=junk,
    Q=junk,
    R=junk,
    P=junk,
    disk_sides=junk,
)
def test_tube_settings(horizon: Any, Q: Any, R: Any, P: Any, disk_sides: Any) -> None:
    t = only_documented(TubeSettings, horizon=horizon, Q=Q, R=R, P=P, disk_sides=disk_sides)
    if t is not None:
        assert t.horizon >= 1 and t.disk_sides >= 4


# -- geometry ------------------------------------------------------------------------------


@settings(FUZZ, max_examples=100)
@given(configs())
def test_geometry_valid_domain(cfg: tuple[np.ndarray, np.ndarray]) -> None:
    P, e = cfg
    hull = convex_hull(P)
    assert 1 <= len(hull) <= len(P)
    assert all(any(np.array_equal(h, p) for p in P) for h in hull)
    m = hull_margin(P, e)
    tol = geom_tol(P, e)
    assert math.isfinite(m)
    assert is_encircled(P, e) == (m >= -tol)
    if any(np.array_equal(e, h) for h in hull):
        assert abs(m) <= tol and is_encircled(P, e)  # closed hull: a vertex is inside
    d = nearest_distance(P, e)
    assert math.isfinite(d) and d >= 0
    assert is_captured(P, e, d) and (d == 0 or not is_captured(P, e, d / 2))
    a = angles(P, e)
    assert np.all((a >= 0) & (a < 2 * math.pi))
    g = max_angular_gap(P, e)
    assert 0 < g <= 2 * math.pi + 1e-12
    if len(hull) >= 3 and m > tol:
        assert g < math.pi  # strictly inside: every gap below a half-turn
    assert segment_distance(e, P[0], P[-1]) >= 0


@settings(FUZZ, max_examples=80)
@given(junk, junk)
def test_geometry_bad_input(points: Any, evader: Any) -> None:
    for fn in (hull_margin, is_encircled, nearest_distance, angles, max_angular_gap):
        out = only_documented(fn, points, evader)
        if out is not None:
            assert np.all(np.isfinite(out)) or isinstance(out, bool)
    only_documented(convex_hull, points)
    only_documented(is_captured, points, evader, 1.0)
    only_documented(segment_distance, evader, points, evader)


@settings(FUZZ, max_examples=80)
@given(
    st.lists(st.tuples(any_float, any_float), min_size=1, max_size=6),
    st.tuples(any_float, any_float),
)
def test_geometry_non_finite_and_huge_coordinates(
    points: list[tuple[float, float]], e: tuple[float, float]
) -> None:
    for fn in (hull_margin, is_encircled, nearest_distance):
        out = only_documented(fn, points, e)
        if out is not None:
            assert math.isfinite(float(out))


# -- partition -----------------------------------------------------------------------------


@settings(FUZZ, max_examples=60)
@given(
    st.one_of(
        configs(4, 9),
        st.integers(4, 9).flatmap(lambda n: st.composite(lambda d: encircling(d, n))()),
    ),
    st.integers(4, 6),
)
def test_find_egp_valid_domain(cfg: tuple[np.ndarray, np.ndarray], sectors: int) -> None:
    P, e = cfg
    egp = only_documented(find_egp, P, e, sectors)
    if egp is None:
        assert len(P) < sectors  # the only documented error for valid coordinates
        return
    if egp.exists:
        part = egp.require()
        assert part.is_encirclement_guaranteed()
        assert np.array_equal(part.sector_of(P[egp.pursuers], e), np.arange(sectors))
        assert is_encircled(P, e)
    else:
        assert egp.reason


@FUZZ
@given(junk, junk, junk, junk)
def test_find_egp_bad_input(P: Any, e: Any, sectors: Any, margin: Any) -> None:
    only_documented(find_egp, P, e, sectors, margin=margin)
    only_documented(find_egp, P, e)


@FUZZ
@given(st.one_of(any_float, junk), st.one_of(st.lists(any_float, max_size=6), junk), junk, junk)
def test_angle_partition(start: Any, widths: Any, m: Any, pts: Any) -> None:
    part = only_documented(AnglePartition, start, widths)
    only_documented(theorem1_holds, widths)
    if part is None:
        return
    assert math.isfinite(part.start) and abs(float(np.sum(part.widths)) - 2 * math.pi) < 1e-8
    for k in range(part.n_sectors):
        A = only_documented(part.halfplanes, k)
        if A is not None:
            assert A.shape == (2, 2) and np.all(np.isfinite(A))
    only_documented(part.halfplanes, m)
    out = only_documented(part.sector_of, pts)
    if out is not None:
        assert np.all((out >= -1) & (out < part.n_sectors))


@FUZZ
@given(
    st.floats(0, 2 * math.pi),
    st.integers(4, 8),
    st.lists(st.tuples(coord, coord), min_size=1, max_size=5),
)
def test_angle_partition_sector_of_valid(
    start: float, M: int, pts: list[tuple[float, float]]
) -> None:
    part = AnglePartition(start, np.full(M, 2 * math.pi / M))
    idx = part.sector_of(np.array(pts))
    for (x, y), k in zip(pts, idx, strict=True):
        if x == 0 and y == 0:
            assert k == -1
        else:
            A = part.halfplanes(int(k))
            assert np.all(A @ np.array([x, y]) <= 1e-9 * max(1, abs(x), abs(y)))  # closed


# -- tube ----------------------------------------------------------------------------------

odd_A = st.one_of(
    st.builds(
        lambda s, w: AnglePartition(s, np.array([w, *[(2 * math.pi - w) / 3] * 3])).halfplanes(0),
        st.floats(0, 6.3),
        st.floats(0.05, 3.1),
    ),
    st.sampled_from(
        [
            np.zeros((2, 2)),
            np.array([[1.0, 0.0], [1.0, 0.0]]),
            np.array([[1.0, 0.0], [-1.0, 0.0]]),
            np.array([[1e300, 0.0], [0.0, 1e300]]),
            np.array([[1e-300, 0.0], [0.0, -1e-300]]),
            np.array([[math.nan, 0.0], [0.0, 1.0]]),
            np.array([[3.0, 4.0], [-4.0, 3.0]]),
        ]
    ),
    junk,
)
radius = st.sampled_from([0.0, 1e-300, 1e-9, 0.5, 1.0, 1.0 + 1e-9, 1.1, 2.0, 1e6, 1e300])


@FUZZ
@given(
    A=odd_A,
    up=radius,
    ue=radius,
    nu=st.sampled_from(["inf", "2"]),
    nw=st.sampled_from(["inf", "2"]),
    horizon=st.integers(1, 8),
    sides=st.sampled_from([4, 5, 16]),
    xs=st.lists(st.tuples(any_float | coord, any_float | coord), min_size=1, max_size=4),
)
def test_sector_tube(
    A: Any,
    up: float,
    ue: float,
    nu: str,
    nw: str,
    horizon: int,
    sides: int,
    xs: list[tuple[float, float]],
) -> None:
    limits = only_documented(Limits, InputSet(up, nu), InputSet(ue, nw), 1.0)
    if limits is None:  # (mixed norms are refused by Limits itself)
        return
    tube = only_documented(SectorTube, A, limits, TubeSettings(horizon=horizon, disk_sides=sides))
    if tube is None:
        return
    first = only_documented(tube.reset, xs[0])
    if first is None:
        return
    for x in xs:
        step = only_documented(tube.control, x)
        if step is not None:
            assert np.all(np.isfinite(step.u)), step
            assert bool(limits.pursuer.contains(step.u, rtol=CONTAINS_RTOL)), step


# -- strategies and evaders ----------------------------------------------------------------


def _limits(draw: st.DrawFn) -> Limits:
    norm = draw(st.sampled_from(["inf", "2"]))
    ue = draw(st.sampled_from([0.0, 0.5, 1.0]))
    up = draw(st.sampled_from([ue, ue + 1e-9, 1.1, 2.0])) or 1.0
    return Limits(InputSet(up, norm), InputSet(ue, norm), draw(st.sampled_from([1e-6, 5.0])))


@pytest.mark.slow
@settings(FUZZ, max_examples=40)
@given(st.data(), st.sampled_from(STRATEGIES.names()))
def test_strategies_reset_act(data: st.DataObject, name: str) -> None:
    P, e = data.draw(
        st.one_of(
            configs(4, 8),
            st.integers(4, 7).flatmap(lambda n: st.composite(lambda d: encircling(d, n))()),
        )
    )
    limits = data.draw(st.composite(_limits)())
    strat = make_strategy(name, Scenario.paper())
    assert only_documented(strat.act, Observation.make(0, e, P)) is None  # before reset
    try:
        strat.reset(Observation.make(0, e, P), limits, np.random.default_rng(0))
    except EncircleError:
        return
    for t in range(1, 4):
        jitter = np.array(
            data.draw(st.lists(st.floats(-2, 2), min_size=2 * len(P), max_size=2 * len(P)))
        )
        Pt = P + jitter.reshape(-1, 2)
        et = e + np.array(data.draw(st.tuples(st.floats(-2, 2), st.floats(-2, 2))))
        u = only_documented(strat.act, Observation.make(t, et, Pt))
        if u is not None:
            u = np.asarray(u)
            assert u.shape == P.shape and np.all(np.isfinite(u))
            assert np.all(limits.pursuer.contains(u, rtol=CONTAINS_RTOL))
    info = strat.info()
    json.dumps(info)


@FEW
@given(st.sampled_from(STRATEGIES.names()), st.integers(1, 3))
def test_strategies_act_with_another_team_size(name: str, change: int) -> None:
    """An observation whose N differs from the reset's is bad input, not an IndexError."""
    s = Scenario.paper()
    strat = make_strategy(name, s)
    strat.reset(Observation.make(0, s.evader, s.pursuers), s.limits, np.random.default_rng(0))
    P = s.pursuers[: 5 - change] if change < 3 else np.vstack([s.pursuers, [[50.0, 50.0]]])
    u = only_documented(strat.act, Observation.make(1, s.evader, P))
    if u is not None:
        assert np.asarray(u).shape == P.shape and np.all(np.isfinite(u))


@settings(FUZZ, max_examples=60)
@given(st.data(), st.sampled_from(EVADERS.names()))
def test_evaders(data: st.DataObject, name: str) -> None:
    P, e = data.draw(configs(1, 6))
    limits = data.draw(st.composite(_limits)())
    ev = make_evader(name)
    obs = Observation.make(0, e, P)
    assert only_documented(ev, obs) is None  # before reset: a UsageError
    ev.reset(obs, limits, np.random.default_rng(data.draw(st.integers(0, 9))))  # type: ignore[attr-defined]
    for t in range(3):
        w = np.asarray(ev(Observation.make(t, e + t * 0.3, P)), dtype=float)
        assert w.shape == (2,) and np.all(np.isfinite(w))
        assert bool(limits.evader.contains(w, rtol=CONTAINS_RTOL)), (name, w)


@FEW
@given(st.sampled_from(EVADERS.names()), junk)
def test_make_evader_options(name: str, value: Any) -> None:
    only_documented(make_evader, name, bogus=value)  # a ValidationError naming 'bogus'
    with pytest.raises(ValidationError, match="unknown option 'bogus'"):
        make_evader(name, bogus=value)
    only_documented(make_evader, value)


# -- simulate and episodes -----------------------------------------------------------------


@settings(FUZZ, max_examples=50)
@given(
    scenarios(),
    st.sampled_from(STRATEGIES.names()),
    st.sampled_from(EVADERS.names()),
    st.integers(0, 3),
)
def test_simulate(s: Scenario, strategy: str, evader: str, seed: int) -> None:
    ep = only_documented(simulate, s, strategy, evader, seed=seed)
    if ep is None:
        return
    T, N = ep.steps, s.n_pursuers
    assert ep.pursuers.shape == (T + 1, N, 2) and ep.evader.shape == (T + 1, 2)
    assert np.all(np.isfinite(ep.pursuers)) and np.all(np.isfinite(ep.evader))
    assert np.all(s.limits.pursuer.contains(ep.pursuer_inputs, rtol=CONTAINS_RTOL))
    assert np.all(s.limits.evader.contains(ep.evader_inputs, rtol=CONTAINS_RTOL))
    assert s.max_steps >= T
    if strategy == "egp-tmpc" and T > 0:  # it started, so an EGP existed
        assert ep.encirclement_kept, ep.summary()


@FEW
@given(junk, junk, junk)
def test_simulate_bad_arguments(strategy: Any, seed: Any, max_steps: Any) -> None:
    s = Scenario.paper().with_(max_steps=3)
    only_documented(simulate, s, strategy, "straight", seed=0)
    only_documented(simulate, s, "direct-charge", "straight", seed=seed)
    only_documented(simulate, s, "direct-charge", "straight", max_steps=max_steps)
    only_documented(simulate, strategy, "direct-charge", "straight")


@FUZZ
@given(st.binary(max_size=60), st.sampled_from([".npz", ".json"]))
def test_load_episode_garbage(raw: bytes, suffix: str) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"e{suffix}"
        path.write_bytes(raw)
        only_documented(load_episode, path)


_EPISODE = simulate(Scenario.paper().with_(max_steps=3), "direct-charge", "straight", seed=0)


@FUZZ
@given(
    st.sampled_from(
        sorted(
            json.loads(json.dumps(_EPISODE._meta())) | {"pursuers": 0, "evader": 0, "encircled": 0}
        )
    ),
    junk,
)
def test_load_episode_corrupted_fields(key: str, value: Any) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = _EPISODE.save(Path(d) / "e.json")
        data = json.loads(path.read_text())
        data[key] = value
        path.write_text(json.dumps(data, allow_nan=True))
        only_documented(load_episode, path)


# -- the verification API ------------------------------------------------------------------


@FUZZ
@given(scenarios(), st.sampled_from(["egp-tmpc", "direct-charge", "voronoi", "x"]))
def test_capture_bound(s: Scenario, strategy: str) -> None:
    b = capture_bound(s, strategy)
    assert (b.steps is not None) <= b.proven
    json.dumps(b.to_dict())


@FEW
@given(st.fixed_dictionaries({}, optional={f: junk for f in FalsifierConfig.__dataclass_fields__}))
def test_falsifier_config(fields: dict[str, Any]) -> None:
    only_documented(FalsifierConfig, **fields)


@FEW
@given(radius, st.sampled_from(["inf", "2"]), st.integers(-3, 40))
def test_extreme_inputs(r: float, norm: str, n: int) -> None:
    out = only_documented(extreme_inputs, InputSet(r, norm), n)  # type: ignore[arg-type]
    if out is not None:
        assert np.all(np.isfinite(out))


# -- the command line ----------------------------------------------------------------------

COMMANDS = ["run", "egp", "list", "verify", "bogus", "", "--version", "-h"]
OPTIONS = {
    "run": [
        "--scenario",
        "--strategy",
        "--evader",
        "--seed",
        "--norm",
        "--max-steps",
        "--out",
        "--format",
        "--no-plot",
        "--quiet",
    ],
    "egp": ["--scenario", "--sectors", "--out", "--no-plot"],
    "verify": [
        "--scenario",
        "--strategy",
        "--budget",
        "--seed",
        "--time-limit",
        "--method",
        "--horizon-exhaustive",
        "--exhaustive-segment",
        "--segment-length",
        "--tail",
        "--seed-evaders",
        "--max-steps",
        "--norm",
        "--stop-on-violation",
        "--out",
        "--format",
        "--quiet",
    ],
}
VALUES = [
    "paper",
    "paper-norm2",
    "nope",
    "",
    "-1",
    "0",
    "1",
    "3",
    "4",
    "7",
    "nan",
    "inf",
    "-inf",
    "1e999",
    "abc",
    "egp-tmpc",
    "direct-charge",
    "voronoi",
    "widest-gap",
    "straight",
    "random",
    "2",
    "json",
    "npz",
    "cem",
    "none",
    "x.toml",
    "bad.toml",
    "nan.toml",
    "dir",
    "out",
    "/proc/no/such/dir",
    "--",
    "-",
    "\u00e9",
    "a\x00b.toml",
]
#: Appended so every run stays short (argparse keeps the last value).
TAIL = {
    "run": ["--max-steps", "3", "--no-plot"],
    "egp": ["--no-plot"],
    "verify": ["--budget", "2", "--max-steps", "3", "--no-plot", "--seed-evaders", "straight"],
}


@st.composite
def argvs(draw: st.DrawFn) -> list[str]:
    cmd = draw(st.sampled_from(COMMANDS))
    argv = [cmd] if cmd else []
    opts = OPTIONS.get(cmd, ["--scenario", "--x"])
    for _ in range(draw(st.integers(0, 5))):
        argv.append(draw(st.sampled_from([*opts, "--bogus"])))
        if draw(st.integers(0, 4)):
            argv.append(draw(st.sampled_from(VALUES) | st.text(max_size=3)))
    return argv + TAIL.get(cmd, [])


def _run_cli(argv: list[str], where: Path) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    mods = tuple(encircle.cli.COMMAND_MODULES)
    with pytest.MonkeyPatch.context() as mp:
        if "encircle.cli.verify" not in mods:
            mp.setattr(encircle.cli, "COMMAND_MODULES", (*mods, "encircle.cli.verify"))
        os.chdir(where)
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                rc = encircle.cli.main(argv)
        finally:
            os.chdir(cwd)
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def cli_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("cli")
    (d / "bad.toml").write_text("pursuers = [[1, 2], [3]]\nevader = 'x'\n")
    (d / "nan.toml").write_text("pursuers = [[nan, 0], [1, 1]]\nevader = [0, 0]\n")
    (d / "dir").mkdir()
    return d


@settings(
    FUZZ,
    max_examples=40,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(argvs())
@example(argv=["run", "--scenario", "a\x00b.toml", "--max-steps", "3", "--no-plot"])
@example(argv=["egp", "--scenario", "nan.toml", "--no-plot"])
def test_cli_never_raises(cli_dir: Path, argv: list[str]) -> None:
    rc, _, err = _run_cli(argv, cli_dir)
    assert isinstance(rc, int)
    assert "Traceback" not in err
    ok = {0, 1} if argv[:1] == ["verify"] else {0}
    if rc not in ok:
        assert rc == 2 and err.strip(), (argv, rc, err)


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "--seed", "x"],
        ["bogus"],
        ["run", "--norm", "3"],
        ["verify", "--budget", "abc"],
        ["egp", "--sectors"],
        [],
    ],
)
def test_cli_errors_are_one_line(cli_dir: Path, argv: list[str]) -> None:
    """Usage errors too: one line ``encircle: error: ...`` (cli.py's own docstring)."""
    rc, _, err = _run_cli(argv, cli_dir)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and re.match(r"^encircle( \w+)?: error: ", lines[0]), err
