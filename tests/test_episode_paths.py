"""Where :meth:`Episode.to_html` writes: the same path rules as :meth:`Episode.save`.

Neither creates a missing folder: both refuse it with a ``ValidationError`` naming the
path, and leave the file system untouched. The CLI's ``view`` command (which writes
through :func:`encircle.viz.viewer.write_viewer`) still creates its output folder.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import encircle
from encircle.cli import main
from encircle.errors import EncircleError, ValidationError
from encircle.viz.viewer import episode_html


@pytest.fixture(scope="module")
def ep() -> encircle.Episode:
    return encircle.simulate(
        encircle.Scenario.paper(), "egp-tmpc", "widest-gap", seed=0, max_steps=5
    )


def test_save_refuses_a_missing_folder(ep: encircle.Episode, tmp_path: Path) -> None:
    target = tmp_path / "missing" / "dir" / "x.npz"
    with pytest.raises(ValidationError, match=r"cannot save an episode to .*x\.npz"):
        ep.save(target)
    assert not (tmp_path / "missing").exists()


def test_to_html_refuses_a_missing_folder(ep: encircle.Episode, tmp_path: Path) -> None:
    target = tmp_path / "missing" / "dir" / "x.html"
    with pytest.raises(ValidationError) as info:
        ep.to_html(target)
    message = str(info.value)
    assert str(target) in message
    assert "No such file or directory" in message
    assert str(target.parent) in message
    assert isinstance(info.value, EncircleError)
    # nothing created, not even the first missing level
    assert not (tmp_path / "missing").exists()


def test_to_html_refuses_a_file_as_folder(ep: encircle.Episode, tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    with pytest.raises(ValidationError, match="is not a folder"):
        ep.to_html(blocker / "x.html")
    assert blocker.read_text() == "x"


def test_to_html_refuses_a_directory(ep: encircle.Episode, tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match="it is a directory"):
        ep.to_html(tmp_path)


@pytest.mark.parametrize("bad", [3, "", b"x.html"])
def test_to_html_refuses_a_non_path(ep: encircle.Episode, bad: object) -> None:
    with pytest.raises(ValidationError, match="path must be a file path"):
        ep.to_html(bad)  # type: ignore[arg-type]


def test_to_html_writes_into_an_existing_folder(ep: encircle.Episode, tmp_path: Path) -> None:
    target = tmp_path / "x.html"
    text = ep.to_html(str(target), title="t")
    assert target.read_text(encoding="utf-8") == text
    assert text == episode_html(ep, title="t")
    assert text.lstrip().lower().startswith("<!doctype html")


def test_to_html_without_path_writes_nothing(ep: encircle.Episode, tmp_path: Path) -> None:
    assert ep.to_html() == episode_html(ep)


def test_cli_view_still_creates_its_output_folder(
    ep: encircle.Episode, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    saved = ep.save(tmp_path / "ep.npz")
    target = tmp_path / "new" / "sub" / "page.html"
    assert main(["view", str(saved), "--out", str(target)]) == 0
    assert target.is_file()
    assert "wrote" in capsys.readouterr().out
