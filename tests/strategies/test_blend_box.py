"""``egp-tmpc`` with ``guidance="blend"`` under the box norm: every input inside ``U``.

The blend is the angle bisector of the intercept input and the Voronoi input at the shorter
of their lengths *in U's own norm*: under the box norm a Euclidean length put diagonal
bisectors outside the box (``ValidationError`` from :func:`encircle.simulate`). The disk
norm's blend is unchanged, bit for bit: its trajectories are checked against hashes
recorded with the code before the fix.
"""

from __future__ import annotations

import hashlib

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


# Hashes (sha256 of ``Episode.pursuers.tobytes()`` and ``Episode.evader.tobytes()``, first 16
# hex digits) of disk-norm blend episodes recorded with the ORIGINAL code, before the box
# norm fix (commit 103ff59, both from a clean checkout and from /work/main/src): the disk
# norm's blend must play exactly as before.
_DISK_BEFORE = [
    ("uniform", 21, 6, 1.15, "e2b7f68470d2fb1e", "76da237f91b5d2d0", 20),
    ("uniform", 3, 4, 1.3, "66a51c1cc0fac736", "f9de37d67caa505d", 61),
    ("uniform", 7, 8, 1.05, "5890d01ef3a4eb21", "e4c685348434facc", 31),
    ("uniform", 11, 5, 1.5, "aeb9a664bd37f85c", "b8771c8f0f452595", 51),
    ("ring", 2, 6, 1.1, "2d966dcf463fb0c1", "49d054d1302d02db", 37),
    ("clustered", 4, 5, 1.25, "6d6e1e6b85add404", "3d4c7f5bbb2227d6", 46),
    ("near-degenerate", 8, 7, 1.4, "78e7004d1235d02e", "7f002a0da1fcc4be", 36),
    ("ring", 9, 8, 1.5, "d59bc55da44cc899", "bac2c316d7e916cc", 33),
]


def _h(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()[:16]


@pytest.mark.parametrize(("family", "seed", "n", "ratio", "hp", "he", "rows"), _DISK_BEFORE)
def test_disk_blend_plays_exactly_as_before(
    family: str, seed: int, n: int, ratio: float, hp: str, he: str, rows: int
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
    assert _h(ep.pursuers) == hp
    assert _h(ep.evader) == he
