"""``encircle animate`` and ``encircle view`` on a saved multi-evader episode (schema 2)."""

from __future__ import annotations

from pathlib import Path

import pytest
from tests.references import one_error_line

from encircle.cli import main
from encircle.teams.episode import load_team_episode

TEAMS_TOML = Path(__file__).resolve().parents[2] / "examples" / "teams.toml"
GIF_SIGNATURE = (b"GIF87a", b"GIF89a")


@pytest.fixture(scope="module")
def teams_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("teams")
    assert main(["run", "--scenario", str(TEAMS_TOML), "--out", str(out), "--quiet"]) == 0
    (path,) = sorted(out.glob("*.npz"))
    return path


def test_teams_file_is_schema_2(teams_file: Path) -> None:
    ep = load_team_episode(teams_file)
    assert ep.n_evaders == 2


def test_animate_dispatches_a_teams_file_to_the_teams_animation(
    teams_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "teams.gif"
    argv = ["animate", str(teams_file), "--out", str(target), "--stride", "5", "--dpi", "40"]
    assert main(argv) == 0
    steps = load_team_episode(teams_file).steps
    frames = -(-steps // 5) + 1
    assert capsys.readouterr().out.strip() == f"wrote {target} ({frames} frames)"
    assert target.read_bytes()[:6] in GIF_SIGNATURE
    from PIL import Image

    with Image.open(target) as im:
        assert im.n_frames == frames


def test_animate_teams_default_output_next_to_the_file(teams_file: Path, tmp_path: Path) -> None:
    copy = tmp_path / teams_file.name
    copy.write_bytes(teams_file.read_bytes())
    assert main(["animate", str(copy), "--stride", "10", "--dpi", "40"]) == 0
    assert copy.with_suffix(".gif").read_bytes()[:6] in GIF_SIGNATURE


def test_animate_teams_refuses_follow_view(
    teams_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "no.gif"
    assert main(["animate", str(teams_file), "--out", str(target), "--view", "follow"]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith("encircle: error: --view follow is for one-evader episodes")
    assert not target.exists()


def test_view_refuses_a_teams_file_in_one_line(
    teams_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "no.html"
    assert main(["view", str(teams_file), "--out", str(target)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith("encircle: error: ")
    assert "multi-evader episode" in line and f"encircle animate {teams_file}" in line
    assert "expected 'encircle.episode/1'" not in line
    assert not target.exists()


def test_view_and_animate_still_report_a_non_episode_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    assert main(["view", str(bad)]) == 2
    assert one_error_line(capsys.readouterr().err).startswith("encircle: error: ")
    assert main(["animate", str(bad)]) == 2
    assert one_error_line(capsys.readouterr().err).startswith("encircle: error: ")
