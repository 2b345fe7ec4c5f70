"""An episode file's metrics must agree with its own positions (``load_episode``).

The flags and series a user reads (``encircled``, ``hull_margin``, ``nearest_distance``)
are recomputed from the stored positions on load: a file whose guarantee flag says the
encirclement was lost while its positions say it was kept (or the reverse) is refused,
naming the field and the frame. The expected values here come from SciPy's hull and
plain distances, not from the package.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import encircle
from encircle import EpisodeFormatError, load_episode


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> tuple[Path, encircle.Episode]:
    ep = encircle.simulate(encircle.Scenario.paper(), "egp-tmpc", "widest-gap", seed=0)
    path = tmp_path_factory.mktemp("ep") / "ep.json"
    ep.save(path)
    return path, ep


def _tampered(saved, tmp_path: Path, field: str, change) -> Path:
    path, _ = saved
    data = json.loads(path.read_text())
    data[field] = change(data[field])
    out = tmp_path / "tampered.json"
    out.write_text(json.dumps(data))
    return out


def test_the_stored_metrics_are_those_of_the_positions(saved) -> None:
    path, ep = saved
    loaded = load_episode(path)
    for t in range(0, ep.pursuers.shape[0], 7):
        P, e = ep.pursuers[t], ep.evader[t]
        hull = ConvexHull(P - e)
        margin = float(np.min(-hull.equations[:, 2]))  # the evader's distance inside
        assert loaded.hull_margin[t] == pytest.approx(margin, rel=1e-9, abs=1e-9)
        assert loaded.nearest_distance[t] == pytest.approx(np.hypot(*(P - e).T).min())
        assert bool(loaded.encircled[t]) == (margin >= 0)


def test_encircled_contradicting_the_positions_is_refused(saved, tmp_path) -> None:
    bad = _tampered(saved, tmp_path, "encircled", lambda v: [False] * len(v))
    with pytest.raises(
        EpisodeFormatError, match=r"encircled\[0\] = False contradicts the positions"
    ):
        load_episode(bad)


def test_a_hull_margin_contradicting_the_positions_is_refused(saved, tmp_path) -> None:
    def change(v):
        v[5] = 99.0
        return v

    bad = _tampered(saved, tmp_path, "hull_margin", change)
    with pytest.raises(EpisodeFormatError, match=r"hull_margin\[5\] = 99\.0 contradicts"):
        load_episode(bad)


def test_a_nearest_distance_contradicting_the_positions_is_refused(saved, tmp_path) -> None:
    def change(v):
        v[3] = v[3] * 2
        return v

    bad = _tampered(saved, tmp_path, "nearest_distance", change)
    with pytest.raises(EpisodeFormatError, match=r"nearest_distance\[3\] = .* contradicts"):
        load_episode(bad)


def test_rounding_of_another_version_still_loads(saved, tmp_path) -> None:
    # a margin and a distance a few ulps off (another version's rounding) are accepted
    def nudge(v):
        return [x * (1 + 4e-16) for x in v]

    ok = _tampered(saved, tmp_path, "hull_margin", nudge)
    assert load_episode(ok).steps == saved[1].steps
    ok = _tampered(saved, tmp_path, "nearest_distance", nudge)
    assert load_episode(ok).steps == saved[1].steps


def test_gaps_are_not_judged(saved, tmp_path) -> None:
    # a frame's margin missing (NaN), as a viewer shows a gap: not judged
    path, _ = saved
    data = json.loads(path.read_text())
    data["hull_margin"] = [x if i != 4 else float("nan") for i, x in enumerate(data["hull_margin"])]
    out = tmp_path / "gap.json"
    out.write_text(json.dumps(data))
    assert np.isnan(load_episode(out).hull_margin[4])
