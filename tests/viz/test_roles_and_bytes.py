"""Episode files with invalid roles are refused at load; figures are the same bytes each time.

The figures, the viewer, the animation and the exporters index the pursuers by
``info["guardians"]`` and ``info["chasers"]``: a file whose roles are not distinct indices
of its pursuers is a malformed episode (one line naming the field and the value; exit 2 on
the command line), not an ``IndexError`` or a broken page later. SVG output carries a fixed
salt for its element ids, so it is byte-identical across runs like PNG and PDF; an episode
captured at step 0 marks its single frame in the metric panels.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

import encircle
from encircle.cli import main
from encircle.errors import EpisodeFormatError
from encircle.viz.plots import plot_episode, save_figure


@pytest.fixture(scope="module")
def paper_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("roles") / "paper.json"
    encircle.simulate(encircle.Scenario.paper(), "egp-tmpc", "widest-gap", seed=0).save(path)
    return path


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("guardians", [99, 1, 2, 3]),
        ("guardians", [-1, 1, 2, 3]),
        ("guardians", "abc"),
        ("guardians", [0, 0, 1, 2]),
        ("guardians", [True, 1, 2, 3]),
        ("guardians", [0.5, 1, 2, 3]),
        ("chasers", [42]),
        ("chasers", {"a": 1}),
    ],
)
def test_invalid_roles_are_refused_at_load(
    paper_file: Path, tmp_path: Path, field: str, value: object, capsys: pytest.CaptureFixture[str]
) -> None:
    data = json.loads(paper_file.read_text(encoding="utf-8"))
    data["info"][field] = value
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(
        EpisodeFormatError,
        match=rf"info\['{field}'\] = .* is not a set of indices of the 5 pursuers",
    ):
        encircle.load_episode(bad)
    for command in (
        ["animate", str(bad), "--out", str(tmp_path / "x.gif")],
        ["view", str(bad), "--out", str(tmp_path / "v.html")],
    ):
        assert main(command) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and field in err[0]


def test_valid_roles_load_unchanged(paper_file: Path) -> None:
    ep = encircle.load_episode(paper_file)
    assert sorted(ep.info["guardians"] + ep.info["chasers"]) == list(range(5))


def test_the_same_figure_gives_the_same_bytes_in_every_format(tmp_path: Path) -> None:
    ep = encircle.simulate(encircle.Scenario.paper(), "voronoi", "straight", seed=0, max_steps=20)
    digests = []
    for k in range(2):
        paths = save_figure(plot_episode(ep).figure, tmp_path / f"f{k}", ("png", "pdf", "svg"))
        digests.append([hashlib.sha256(p.read_bytes()).hexdigest() for p in paths])
    assert digests[0] == digests[1]


def test_an_episode_captured_at_step_0_marks_its_frame() -> None:
    sc = encircle.Scenario(
        pursuers=[[3, 0], [-60, 80], [-90, -90], [90, -10], [-90, 30]], evader=[0, 0]
    )
    ep = encircle.simulate(sc, "egp-tmpc", "widest-gap", seed=0)
    assert ep.steps == 0 and ep.capture_step == 0
    art = plot_episode(ep)
    (margin,) = art.artists["hull_margin"][:1]
    (near,) = art.artists["nearest_distance"]
    assert margin.get_marker() == "o" and near.get_marker() == "o"
    assert np.allclose(art.axes[-1].get_xlim(), (-1.0, 1.0))
