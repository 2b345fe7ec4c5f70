"""Rerun export read back with rerun-sdk's own RRD reader."""

from __future__ import annotations

import math
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import encircle
from encircle.errors import EncoderUnavailableError, ValidationError
from encircle.export import to_rerun


@pytest.fixture(scope="module")
def rrd_reader() -> Any:
    chunk = pytest.importorskip(
        "rerun.chunk", reason="rerun-sdk is not installed (encircle[rerun])"
    )
    if not hasattr(chunk, "RrdReader"):
        pytest.skip("this rerun-sdk has no rerun.chunk.RrdReader to read files back")
    return chunk.RrdReader


@pytest.fixture(scope="module")
def egp_ep() -> encircle.Episode:
    return encircle.simulate(encircle.Scenario.paper(), "egp-tmpc", "widest-gap", seed=0)


class Read:
    """Rows per entity and step (``None`` for static rows), from the file's chunks."""

    def __init__(self, reader_cls: Any, path: Path) -> None:
        self.rows: dict[str, dict[int | None, dict[str, Any]]] = defaultdict(dict)
        self.timelines: set[str] = set()
        reader = reader_cls(path)
        self.recordings = reader.recordings()
        for chunk in reader.stream():
            self.timelines |= set(chunk.timeline_names)
            data = chunk.to_record_batch().to_pydict()
            steps = data.get("step", [None] * chunk.num_rows)
            for r in range(chunk.num_rows):
                row = self.rows[chunk.entity_path].setdefault(steps[r], {})
                for name, col in data.items():
                    if name not in ("step", "rerun.controls.RowId") and col[r] is not None:
                        row[name] = col[r]


@pytest.fixture(scope="module")
def read(
    rrd_reader: Any, egp_ep: encircle.Episode, tmp_path_factory: pytest.TempPathFactory
) -> Read:
    path = to_rerun(egp_ep, tmp_path_factory.mktemp("rrd") / "sub" / "egp.rrd")
    print(
        f"RRD of a paper-length egp-tmpc episode ({egp_ep.steps} steps): "
        f"{path.stat().st_size} bytes"
    )
    return Read(rrd_reader, path)


def test_one_recording_on_the_step_timeline(read: Read, egp_ep: encircle.Episode) -> None:
    assert [(r.application_id, r.recording_id) for r in read.recordings] == [
        ("encircle", "paper-egp-tmpc-widest-gap-seed0")
    ]
    assert read.timelines == {"step"}  # no wall-clock timeline
    steps = list(range(egp_ep.steps + 1))
    for entity in (
        "/world/pursuers",
        "/world/evader",
        "/world/hull",
        "/world/guardians",
        "/world/sectors",
        "/world/capture",
        "/metrics/hull_margin",
        "/metrics/distance_to_capture",
    ):
        assert sorted(read.rows[entity]) == steps, entity
    assert sorted(read.rows["/world/inputs"]) == steps  # the last one clears the arrows
    assert None in read.rows["/world/paths"] and None in read.rows["/episode"]


def test_positions_equal_the_episode(read: Read, egp_ep: encircle.Episode) -> None:
    # Rerun stores Position2D as float32
    for t in range(egp_ep.steps + 1):
        got = np.array(read.rows["/world/pursuers"][t]["Points2D:positions"])
        assert np.array_equal(got, egp_ep.pursuers[t].astype(np.float32))
        e = np.array(read.rows["/world/evader"][t]["Points2D:positions"])
        assert np.array_equal(e, egp_ep.evader[t][None].astype(np.float32))
    labels = read.rows["/world/pursuers"][0]["Points2D:labels"]
    for m, g in enumerate(egp_ep.info["egp"]["pursuers"]):
        assert labels[g] == f"{g}: guardian of sector {m}"
    assert labels[egp_ep.info["chasers"][0]].endswith("chaser")


def test_scalars_equal_the_episode(read: Read, egp_ep: encircle.Episode) -> None:
    r_c = egp_ep.scenario.capture_radius
    margin = [
        read.rows["/metrics/hull_margin"][t]["Scalars:scalars"][0] for t in range(egp_ep.steps + 1)
    ]
    dist = [
        read.rows["/metrics/distance_to_capture"][t]["Scalars:scalars"][0]
        for t in range(egp_ep.steps + 1)
    ]
    assert np.array_equal(margin, egp_ep.hull_margin)
    assert np.array_equal(dist, egp_ep.nearest_distance - r_c)


def test_line_strips_draw_hull_rays_and_circle(read: Read, egp_ep: encircle.Episode) -> None:
    t = 25
    pts = egp_ep.pursuers[t]
    hull = np.array(read.rows["/world/hull"][t]["LineStrips2D:strips"][0])
    assert np.array_equal(hull[0], hull[-1])  # closed
    want = {tuple(v) for v in pts[ConvexHull(pts).vertices].astype(np.float32)}
    assert {tuple(v) for v in hull[:-1]} == want
    e = egp_ep.evader[t]
    circle = np.array(read.rows["/world/capture"][t]["LineStrips2D:strips"][0])
    assert np.allclose(np.hypot(*(circle - e).T), egp_ep.scenario.capture_radius, rtol=1e-5)
    rays = read.rows["/world/sectors"][t]["LineStrips2D:strips"]
    egp = egp_ep.info["egp"]
    phi = egp["start"] + np.concatenate([[0.0], np.cumsum(egp["widths"])[:-1]])
    got = [math.atan2(r[1][1] - r[0][1], r[1][0] - r[0][0]) % (2 * math.pi) for r in rays]
    assert np.allclose(got, np.mod(phi, 2 * math.pi), atol=1e-5)
    assert all(np.allclose(r[0], e, atol=1e-4) for r in rays)


def test_not_an_episode() -> None:
    with pytest.raises(ValidationError, match="episode must be an Episode, got int"):
        to_rerun(3, "out.rrd")


def test_missing_package_names_the_extra(
    egp_ep: encircle.Episode, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "rerun", None)
    with pytest.raises(EncoderUnavailableError, match=r'pip install "encircle\[rerun\]"'):
        to_rerun(egp_ep, tmp_path / "x.rrd")
