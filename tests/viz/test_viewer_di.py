"""The HTML viewer on double-integrator egp-tmpc episodes (nominal positions ``(T, M, 2)``).

egp-tmpc's double-integrator guardians record one nominal position ``z_0`` per guardian
and step, in the world frame, columns in increasing pursuer index
(:mod:`encircle.strategies.egp_tmpc_di`); the viewer draws it as a plan of one point, in
the evader-centred frame and in sector order.
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import encircle
from encircle.cli import main
from encircle.errors import ValidationError
from encircle.viz.viewer import episode_html, viewer_data

DATA_RE = re.compile(
    r'<script type="application/json" id="encircle-data">(.*?)</script>', re.DOTALL
)

NORMS = ("inf", "2")


def di_scenario(norm: str) -> encircle.Scenario:
    return encircle.Scenario.paper(norm).with_(
        dynamics="double-integrator", accel_limit=0.3, pursuer_speed=1.2
    )


@pytest.fixture(scope="module", params=NORMS)
def di_ep(request: pytest.FixtureRequest) -> encircle.Episode:
    return encircle.simulate(
        di_scenario(request.param), "egp-tmpc", "straight", seed=0, max_steps=30
    )


def decode(page: str) -> dict[str, Any]:
    found = DATA_RE.findall(page)
    assert len(found) == 1
    return json.loads(found[0])


def test_di_episode_records_the_layout_the_viewer_reads(di_ep: encircle.Episode) -> None:
    nominal = np.asarray(di_ep.info["tube"]["nominal"], dtype=float)
    M = len(di_ep.info["guardians"])
    assert nominal.shape == (di_ep.steps, M, 2)
    # the guardians of the sectors are not in increasing order here, so the test below
    # also checks that the columns are put in sector order
    assert di_ep.info["guardians"] != sorted(di_ep.info["guardians"])


def test_di_nominal_positions_become_one_point_plans_in_sector_order(
    di_ep: encircle.Episode,
) -> None:
    data = decode(episode_html(di_ep))
    e = data["episodes"][0]
    tube = e["tube"]
    T, guardians = di_ep.steps, di_ep.info["guardians"]
    M = len(guardians)
    assert tube["plan_points"] == 1
    ql = 10.0 ** -data["decimals"]["length"]
    got = np.array(tube["nominal"], dtype=float).reshape(T, M, 1, 2)[:, :, 0, :]
    world = np.asarray(di_ep.info["tube"]["nominal"], dtype=float)
    order = sorted(guardians)
    want = world[:, [order.index(g) for g in guardians], :] - di_ep.evader[:T, None, :]
    assert np.all(np.abs(got - want) <= ql / 2 * (1 + 1e-9) + 1e-12)
    # each sector's z_0 is its guardian's tube centre: the guardian's relative position
    # is within the RPI set's position extent of it (in the scenario's norm)
    rel = di_ep.pursuers[:T, guardians, :] - di_ep.evader[:T, None, :]
    gap = rel - got
    ord_ = np.inf if di_ep.scenario.norm == "inf" else 2
    dist = np.linalg.norm(gap, ord=ord_, axis=-1)
    assert np.all(dist <= di_ep.info["tube"]["position_extent"] + ql)


def test_di_episode_page_from_file_and_cli(
    di_ep: encircle.Episode, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = di_ep.save(tmp_path / "di.npz")
    page = di_ep.to_html(tmp_path / "lib.html")
    assert page == episode_html(di_ep)
    assert (tmp_path / "lib.html").read_text(encoding="utf-8") == page
    assert main(["view", str(path), "--out", str(tmp_path / "cli.html")]) == 0
    assert "wrote" in capsys.readouterr().out
    text = (tmp_path / "cli.html").read_text(encoding="utf-8")
    assert decode(text)["episodes"][0]["tube"]["plan_points"] == 1


@pytest.mark.parametrize(
    ("shape", "guardians_ok"),
    [((0, 0, 3), True), ((0, 1, 2), True), ((0, 0, 2, 2, 1), True), ((0, 0, 2), False)],
)
def test_malformed_nominal_is_still_rejected(
    di_ep: encircle.Episode, shape: tuple[int, ...], guardians_ok: bool
) -> None:
    T, M = di_ep.steps, len(di_ep.info["guardians"])
    real = tuple(T if k == 0 else (M + s if k == 1 else s) for k, s in enumerate(shape))
    info = dict(di_ep.info)
    info["tube"] = {**info["tube"], "nominal": np.zeros(real).tolist()}
    if not guardians_ok:
        # the sectors' guardians (which order the columns) repeat: not a valid record
        info["guardians"] = [info["guardians"][0]] * M
        match = r"needs the M = \d guardians"
    else:
        match = (
            r"nominal\"\] must have shape \(T, M, K\+1, 2\) = \(\d+, \d, \*, 2\) .*"
            r"or \(T, M, 2\) = \(\d+, \d, 2\)"
        )
    with pytest.raises(ValidationError, match=match):
        viewer_data(dataclasses.replace(di_ep, info=info))
