"""Bad output paths of to_mcap / to_rerun: a ValidationError naming the path, nothing written."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

import encircle
from encircle.errors import ValidationError
from encircle.export import to_mcap, to_rerun

_EXPORTERS = {
    "mcap": ("mcap.writer", to_mcap, "the MCAP file"),
    "rerun": ("rerun", to_rerun, "the Rerun recording"),
}


@pytest.fixture(scope="module")
def ep() -> encircle.Episode:
    return encircle.simulate(encircle.Scenario.paper(), "egp-tmpc", "straight", seed=0, max_steps=5)


@pytest.fixture(params=sorted(_EXPORTERS))
def exporter(request: pytest.FixtureRequest) -> tuple[Callable[..., Path], str]:
    module, fn, what = _EXPORTERS[request.param]
    pytest.importorskip(module, reason=f"{module} is not installed")
    return fn, what


def _files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*")}


def test_existing_directory_is_refused(
    ep: encircle.Episode, exporter: tuple[Callable[..., Path], str], tmp_path: Path
) -> None:
    fn, what = exporter
    target = tmp_path / "existing_dir"
    target.mkdir()
    with pytest.raises(ValidationError) as info:
        fn(ep, target)
    msg = str(info.value)
    assert msg.startswith(f"cannot write {what} to {str(target)!r}: it is a directory")
    assert list(target.iterdir()) == []


def test_folder_under_a_file_is_refused(
    ep: encircle.Episode, exporter: tuple[Callable[..., Path], str], tmp_path: Path
) -> None:
    fn, what = exporter
    blocker = tmp_path / "afile"
    blocker.write_text("keep me")
    target = blocker / "sub" / "game.out"
    with pytest.raises(ValidationError) as info:
        fn(ep, target)
    assert str(info.value) == (
        f"cannot write {what} to {str(target)!r}: Not a directory "
        f"({str(blocker)!r} is not a folder)"
    )
    assert blocker.read_text() == "keep me"
    assert _files(tmp_path) == {blocker}


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
def test_folder_that_cannot_be_created_is_refused(
    ep: encircle.Episode, exporter: tuple[Callable[..., Path], str]
) -> None:
    fn, what = exporter
    with pytest.raises(ValidationError) as info:
        fn(ep, "/proc/x/game.out")
    assert str(info.value).startswith(
        f"cannot write {what} to '/proc/x/game.out': No such file or directory"
    )


@pytest.mark.parametrize("bad", ["", 3, None])
def test_non_path_is_refused(
    ep: encircle.Episode, exporter: tuple[Callable[..., Path], str], bad: Any
) -> None:
    fn, _ = exporter
    with pytest.raises(ValidationError, match=r"^path must be a file path"):
        fn(ep, bad)


def test_good_path_under_new_folders_is_written(
    ep: encircle.Episode, exporter: tuple[Callable[..., Path], str], tmp_path: Path
) -> None:
    fn, _ = exporter
    target = tmp_path / "a" / "b" / "game.out"
    assert fn(ep, target) == target
    assert target.stat().st_size > 0


def test_mcap_write_error_is_wrapped_and_the_partial_file_removed(
    ep: encircle.Episode, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    writer = pytest.importorskip("mcap.writer")

    def full_disk(self: Any, *args: Any, **kwargs: Any) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(writer.Writer, "add_message", full_disk)
    target = tmp_path / "game.mcap"
    with pytest.raises(ValidationError) as info:
        to_mcap(ep, target)
    assert str(info.value) == (
        f"cannot write the MCAP file to {str(target)!r}: No space left on device"
    )
    assert not target.exists()
