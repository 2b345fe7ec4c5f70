"""CLI output checks: --dpi's maximum, and an --out DIR that is a file, refused before work."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import pytest
from tests.references import one_error_line

from encircle.cli import main
from encircle.cli.viz import _FRAME_INCHES, _MAX_DPI, _MAX_FRAME_PIXELS


@pytest.fixture(scope="module")
def episode_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ep")
    assert main(["run", "--max-steps", "5", "--no-plot", "--quiet", "--out", str(out)]) == 0
    (path,) = out.glob("*.npz")
    return path


def test_frame_inches_match_the_animation() -> None:
    from encircle.viz.animate import FRAME_INCHES

    assert _FRAME_INCHES == FRAME_INCHES
    # the largest allowed dpi draws a frame of at most the bound, one more exceeds it
    assert int(FRAME_INCHES * _MAX_DPI["animate"]) <= _MAX_FRAME_PIXELS
    assert int(FRAME_INCHES * (_MAX_DPI["animate"] + 1)) > _MAX_FRAME_PIXELS
    assert _MAX_DPI == {"figures": 600, "animate": 320}


@pytest.mark.parametrize("dpi", ["321", "100000"])
def test_animate_refuses_too_large_dpi(
    episode_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], dpi: str
) -> None:
    target = tmp_path / "a.gif"
    assert main(["animate", str(episode_file), "--dpi", dpi, "--out", str(target)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "--dpi must be <= 320 for `encircle animate`" in line
    assert "allowed: 5 to 320" in line and line.endswith(f"got {dpi}")
    assert not target.exists()


def test_animate_largest_dpi_draws_2048_pixel_frames(episode_file: Path, tmp_path: Path) -> None:
    from PIL import Image

    target = tmp_path / "a.gif"
    argv = ["animate", str(episode_file), "--dpi", "320", "--stride", "5", "--out", str(target)]
    assert main(argv) == 0
    with Image.open(target) as im:
        assert im.size == (2048, 2048)


@pytest.mark.parametrize("dpi", ["601", "100000"])
def test_figures_refuses_too_large_dpi(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, dpi: str
) -> None:
    calls = _record(monkeypatch, "encircle.viz.figures", "compute_figure_data")
    out = tmp_path / "fig"
    assert main(["figures", "--out", str(out), "--formats", "png", "--dpi", dpi]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "--dpi must be <= 600 for `encircle figures`" in line
    assert "allowed: 7 to 600" in line and line.endswith(f"got {dpi}")
    assert calls == [] and not out.exists()


def test_help_states_the_dpi_ranges(capsys: pytest.CaptureFixture[str]) -> None:
    for command, text in (("animate", "5 to 320"), ("figures", "7 to 600")):
        assert main([command, "--help"]) == 0
        assert text in " ".join(capsys.readouterr().out.split())


def _record(monkeypatch: pytest.MonkeyPatch, module: str, name: str) -> list[Any]:
    """Replace ``module.name`` by a function that records its calls (and must not run)."""
    __import__(module)
    calls: list[Any] = []

    def fake(*args: Any, **kwargs: Any) -> Any:
        calls.append((args, kwargs))
        raise AssertionError(f"{name} ran")

    monkeypatch.setattr(sys.modules[module], name, fake)
    return calls


def _blocker(tmp_path: Path) -> Path:
    f = tmp_path / "afile"
    f.write_text("keep me")
    return f


@pytest.mark.parametrize(
    ("argv", "module", "name"),
    [
        (["figures", "--formats", "png"], "encircle.viz.figures", "compute_figure_data"),
        (["run", "--no-plot"], "encircle.simulate", "simulate"),
        (["reproduce", "--quick"], "encircle.viz.reproduction", "build_report"),
        (["verify", "--budget", "2"], "encircle.verify", "falsify"),
        (["egp"], "encircle.partition", "find_egp"),
    ],
)
def test_out_file_is_refused_before_any_game(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    argv: list[str],
    module: str,
    name: str,
) -> None:
    calls = _record(monkeypatch, module, name)
    blocker = _blocker(tmp_path)
    assert main([*argv, "--out", str(blocker)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line == f"encircle: error: --out {str(blocker)!r} is a file, not a directory"
    assert calls == []
    assert blocker.read_text() == "keep me" and sorted(tmp_path.iterdir()) == [blocker]


def test_out_under_a_file_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = _record(monkeypatch, "encircle.simulate", "simulate")
    blocker = _blocker(tmp_path)
    out = blocker / "sub"
    assert main(["run", "--no-plot", "--out", str(out)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line == (
        f"encircle: error: --out {str(out)!r}: {str(blocker)!r} is a file, not a directory"
    )
    assert calls == []


def test_report_out_file_is_refused_before_reading(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = _record(monkeypatch, "encircle.experiments.analysis", "write_report")
    blocker = _blocker(tmp_path)
    store = tmp_path / "r.sqlite"
    store.write_bytes(b"")
    assert main(["report", str(store), "--out", str(blocker)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line == f"encircle: error: --out {str(blocker)!r} is a file, not a directory"
    # the default directory, RESULTS without suffix + "-report", is checked as well
    default = tmp_path / "r-report"
    default.write_text("")
    assert main(["report", str(store)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line == (
        f"encircle: error: the report directory {str(default)!r} is a file, not a directory"
    )
    assert calls == []
