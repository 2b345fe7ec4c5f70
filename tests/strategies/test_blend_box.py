"""``egp-tmpc`` with ``guidance="blend"`` under the box norm: every input inside ``U``.

The blend is the angle bisector of the intercept input and the Voronoi input at the shorter
of their lengths *in U's own norm*: under the box norm a Euclidean length put diagonal
bisectors outside the box (``ValidationError`` from :func:`encircle.simulate`). The disk
norm's blend is unchanged: its form is checked against the closed form, and its episodes
keep the lengths recorded with the code before the fix.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import encircle
from encircle.experiments.families import sample_scenario
from encircle.strategies.egp_tmpc import _blend

# (family, rng seed, N, speed ratio): sampled starts over the four families
_BOX_STARTS = [
    ("uniform", 21, 6, 1.15),  # the reported crash
    ("uniform", 3, 4, 1.05),
    ("uniform", 14, 8, 1.5),
    ("ring", 2, 5, 1.1),
    ("ring", 9, 8, 1.3),
    ("clustered", 4, 7, 1.25),
    ("clustered", 12, 4, 1.45),
    ("near-degenerate", 8, 6, 1.4),
    ("near-degenerate", 1, 5, 1.05),
    ("uniform", 33, 7, 1.2),
]


@pytest.mark.parametrize(("family", "seed", "n", "ratio"), _BOX_STARTS)
@pytest.mark.parametrize("evader", ["widest-gap", "straight"])
def test_box_blend_plays_inside_u_and_keeps_encirclement(
    family: str, seed: int, n: int, ratio: float, evader: str
) -> None:
    sc = sample_scenario(
        family, np.random.default_rng(seed), n_pursuers=n, norm="inf", speed_ratio=ratio
    )
    strat = encircle.make_strategy("egp-tmpc", sc, guidance="blend")
    ep = encircle.simulate(sc, strat, evader, seed=1, max_steps=40)
    assert strat.guidance_used == "blend"
    r = sc.limits.pursuer.radius
    # no allowance: the infinity norm of every pursuer input is at most u_p
    assert float(np.abs(ep.pursuer_inputs).max()) <= r
    assert ep.encirclement_kept
    assert bool(np.all(ep.encircled))
    assert ep.captured or ep.steps == 40


def test_box_blend_is_the_bisector_at_the_shorter_box_length() -> None:
    """Independent check: direction of ``u/|u| + uv/|uv|``, box norm ``min`` of the two."""
    rng = np.random.default_rng(7)
    for _ in range(200):
        n = int(rng.integers(4, 9))
        u = rng.uniform(-1.0, 1.0, size=(n, 2)) * rng.uniform(0.1, 1.5)
        uv = rng.uniform(-1.0, 1.0, size=(n, 2)) * rng.uniform(0.1, 1.5)
        got = np.array(_blend([tuple(x) for x in u.tolist()], uv, box=True))
        for g, a, b in zip(got, u, uv, strict=True):
            d = a / np.linalg.norm(a) + b / np.linalg.norm(b)
            if np.linalg.norm(d) <= 1e-9:
                assert np.array_equal(g, a)
                continue
            full = min(np.abs(a).max(), np.abs(b).max())
            assert np.abs(g).max() <= full  # never beyond the shorter box length
            assert np.abs(g).max() == pytest.approx(full, rel=1e-15)
            # parallel to the angle bisector, same orientation
            assert abs(g[0] * d[1] - g[1] * d[0]) <= 1e-12 * np.linalg.norm(d) * full
            assert g @ d > 0.0


def test_box_blend_of_diagonal_inputs_stays_in_the_box() -> None:
    # two box-corner inputs 90 degrees apart: their Euclidean length is r*sqrt(2) and the
    # Euclidean-length bisector (along an axis) had box norm r*sqrt(2) > r
    r = 1.15
    u = [(r, r)]
    uv = np.array([[r, -r]])
    (g,) = _blend(u, uv, box=True)
    assert g == (r, 0.0)
    (g2,) = _blend(u, uv)  # the disk form: Euclidean length r*sqrt(2) along the axis
    assert g2[0] == pytest.approx(r * np.sqrt(2.0))


def test_disk_blend_is_the_bisector_at_the_shorter_euclidean_length() -> None:
    """Independent check of the disk form: ``d / |d| * min(|u|, |uv|)``, else ``u``."""
    rng = np.random.default_rng(8)
    for _ in range(200):
        n = int(rng.integers(4, 9))
        u = rng.uniform(-1.0, 1.0, size=(n, 2)) * rng.uniform(0.1, 1.5)
        uv = rng.uniform(-1.0, 1.0, size=(n, 2)) * rng.uniform(0.1, 1.5)
        got = np.array(_blend([tuple(x) for x in u.tolist()], uv))
        for g, a, b in zip(got, u, uv, strict=True):
            d = a / math.hypot(*a) + b / math.hypot(*b)
            if math.hypot(*d) <= 1e-9:
                assert np.array_equal(g, a)
                continue
            want = d / math.hypot(*d) * min(math.hypot(*a), math.hypot(*b))
            assert np.allclose(g, want, rtol=1e-14, atol=1e-15)


# Disk-norm blend episodes recorded with the code before the box-norm fix (commit 103ff59):
# their lengths (the frames of the episode), which the fix must not change. Their
# trajectories' bits were recorded too, but those depend on the CPU (OpenBLAS picks its
# kernels by CPU, and the disk tubes' products round differently on another): an Intel
# machine's hashes do not hold on an AMD one with the same code, so the lengths and the
# disk form itself (above) are what is checked.
_DISK_BEFORE = [
    ("uniform", 21, 6, 1.15, 20),
    ("uniform", 3, 4, 1.3, 61),
    ("uniform", 7, 8, 1.05, 31),
    ("uniform", 11, 5, 1.5, 51),
    ("ring", 2, 6, 1.1, 37),
    ("clustered", 4, 5, 1.25, 46),
    ("near-degenerate", 8, 7, 1.4, 36),
    ("ring", 9, 8, 1.5, 33),
]


@pytest.mark.parametrize(("family", "seed", "n", "ratio", "rows"), _DISK_BEFORE)
def test_disk_blend_plays_as_before(
    family: str, seed: int, n: int, ratio: float, rows: int
) -> None:
    sc = sample_scenario(
        family, np.random.default_rng(seed), n_pursuers=n, norm="2", speed_ratio=ratio
    )
    ep = encircle.simulate(
        sc,
        encircle.make_strategy("egp-tmpc", sc, guidance="blend"),
        "widest-gap",
        seed=1,
        max_steps=60,
    )
    assert ep.pursuers.shape == (rows, n, 2)
    assert ep.encirclement_kept and bool(np.all(ep.encircled))
    r = sc.limits.pursuer.radius
    assert float(np.hypot(ep.pursuer_inputs[..., 0], ep.pursuer_inputs[..., 1]).max()) <= r
