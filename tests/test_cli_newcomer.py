"""What a newcomer meets on the command line (review T).

* ``encircle egp`` answers "no EGP" (exit 0, with the reason and the plot) also when there
  are fewer pursuers than sectors: each sector needs a pursuer of its own.
* ``encircle run --assignment`` on a one-evader scenario is refused, as ``--partial`` is.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from encircle.cli import main


def test_egp_with_fewer_pursuers_than_sectors_is_an_answer(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sc = tmp_path / "three.toml"
    sc.write_text('name = "three"\npursuers = [[50, 50], [-50, 50], [0, -60]]\nevader = [0, 0]\n')
    assert main(["egp", "--scenario", str(sc), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "no EGP with 4 sectors exists:" in out
    assert "only 3 pursuers, fewer than the 4 sectors" in out
    assert (tmp_path / "three-egp4.png").stat().st_size > 0
    assert main(["egp", "--sectors", "6", "--no-plot"]) == 0
    assert "only 5 pursuers, fewer than the 6 sectors" in capsys.readouterr().out
    assert main(["egp", "--sectors", "3", "--no-plot"]) == 2
    assert "--sectors must be >= 4, got 3" in capsys.readouterr().err


def test_assignment_with_one_evader_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["run", "--assignment", "greedy", "--out", str(tmp_path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--assignment applies to scenarios with several evaders" in err[0]
    assert not list(tmp_path.iterdir())
