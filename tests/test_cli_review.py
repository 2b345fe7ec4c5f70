"""The CLI's error policy: a closed stdout, internal errors, --max-steps, directories."""

from __future__ import annotations

import importlib
import io
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from tests.references import one_error_line

import encircle
from encircle.cli import EXIT_INTERNAL, EXIT_USAGE, main
from encircle.simulate import load_episode
from encircle.strategies import STRATEGIES, DirectCharge

SRC = str(Path(encircle.__file__).resolve().parents[1])


def _env(unbuffered: bool) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("PYTHONUNBUFFERED", None)
    if unbuffered:
        env["PYTHONUNBUFFERED"] = "1"
    env.pop("ENCIRCLE_DEBUG", None)
    return env


@pytest.mark.parametrize("unbuffered", [True, False])
def test_run_writes_its_files_when_stdout_is_closed_first(tmp_path: Path, unbuffered: bool) -> None:
    out = tmp_path / "o5"
    argv = [sys.executable, "-m", "encircle", "run", "--max-steps", "20", "--out", str(out)]
    proc = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env(unbuffered)
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # the reader is gone before the command prints anything
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=300) == 0, err
    assert err == ""  # no "Exception ignored ... BrokenPipeError"
    episode = load_episode(out / "paper-egp-tmpc-widest-gap-seed0.npz")
    assert episode.steps == 20
    assert (out / "paper-egp-tmpc-widest-gap-seed0.png").stat().st_size > 1000


def test_run_piped_into_head_writes_its_files(tmp_path: Path) -> None:
    out = tmp_path / "o5"
    script = (
        f"'{sys.executable}' -m encircle run --max-steps 20 --no-plot --out '{out}' | head -1; "
        "echo status=${PIPESTATUS[0]}"
    )
    result = subprocess.run(
        ["bash", "-c", script], capture_output=True, text=True, env=_env(True), timeout=300
    )
    lines = result.stdout.splitlines()
    assert lines[0].startswith("scenario paper:") and lines[-1] == "status=0", result.stdout
    assert result.stderr == ""
    assert load_episode(out / "paper-egp-tmpc-widest-gap-seed0.npz").steps == 20


def test_a_closed_stdout_keeps_the_exit_status_of_bad_input(tmp_path: Path) -> None:
    argv = [sys.executable, "-m", "encircle", "run", "--max-steps", "0", "--out", str(tmp_path)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env(True))
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=300) == EXIT_USAGE
    assert "--max-steps" in one_error_line(err)


class _ClosedPipe(io.StringIO):
    """A stdout whose reader has gone: every write raises BrokenPipeError."""

    def write(self, text: str) -> int:
        raise BrokenPipeError(32, "Broken pipe")


def test_every_printing_command_keeps_going_on_a_broken_pipe(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(sys, "stdout", _ClosedPipe())
    assert main(["run", "--max-steps", "5", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "paper-egp-tmpc-widest-gap-seed0.npz").is_file()
    assert (tmp_path / "paper-egp-tmpc-widest-gap-seed0.png").is_file()
    monkeypatch.setattr(sys, "stdout", _ClosedPipe())
    assert main(["egp", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "paper-egp4.png").is_file()


@pytest.fixture
def boom() -> Iterator[str]:
    """A registered strategy whose ``act`` raises a RuntimeError (a bug, not bad input)."""

    class Boom(DirectCharge):
        name = "boom"

        def act(self, observation):  # type: ignore[no-untyped-def]
            raise RuntimeError("the strategy broke\non two lines")

    STRATEGIES.register("boom", lambda **options: Boom(), replace=True)
    yield "boom"
    STRATEGIES._entries.pop("boom", None)
    STRATEGIES._docs.pop("boom", None)


def test_an_internal_error_is_one_line_and_exit_3(
    boom: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("ENCIRCLE_DEBUG", raising=False)
    status = main(["run", "--strategy", boom, "--max-steps", "5", "--out", str(tmp_path)])
    assert status == EXIT_INTERNAL == 3 and EXIT_INTERNAL != EXIT_USAGE
    line = one_error_line(capsys.readouterr().err, "encircle: internal error: ")
    assert line.startswith("encircle: internal error: RuntimeError: the strategy broke on two")
    assert "please report it" in line and "ENCIRCLE_DEBUG=1" in line


def test_encircle_debug_re_raises(
    boom: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("ENCIRCLE_DEBUG", "1")
    with pytest.raises(RuntimeError, match="the strategy broke"):
        main(["run", "--strategy", boom, "--max-steps", "5", "--out", str(tmp_path)])


def test_an_overflow_error_from_inside_is_an_internal_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("ENCIRCLE_DEBUG", raising=False)

    def overflow(*args: object, **kwargs: object) -> None:
        raise OverflowError("int too large to convert to float")

    monkeypatch.setattr(importlib.import_module("encircle.simulate"), "simulate", overflow)
    assert main(["run", "--max-steps", "5", "--out", str(tmp_path)]) == 3
    line = one_error_line(capsys.readouterr().err, "encircle: internal error: ")
    assert "OverflowError: int too large to convert to float" in line


def test_keyboard_interrupt_still_exits_130(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(importlib.import_module("encircle.simulate"), "simulate", interrupted)
    assert main(["run", "--max-steps", "5", "--out", str(tmp_path)]) == 130
    assert capsys.readouterr().err.strip() == "encircle: interrupted"


@pytest.mark.parametrize("command", ["run", "verify"])
@pytest.mark.parametrize("value", ["0", "-3"])
def test_max_steps_must_be_positive(
    command: str, value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "o"
    assert main([command, "--max-steps", value, "--out", str(out)]) == EXIT_USAGE
    line = one_error_line(capsys.readouterr().err)
    assert f"--max-steps must be a positive integer, got {value}" in line
    assert not out.exists()  # refused before any game or file


def test_max_steps_one_is_a_game(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--max-steps", "1", "--no-plot", "--quiet", "--out", str(tmp_path)]) == 0
    assert load_episode(tmp_path / "paper-egp-tmpc-widest-gap-seed0.npz").steps == 1


def test_report_and_sweep_name_a_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "st"
    folder.mkdir()
    assert main(["report", str(folder)]) == EXIT_USAGE
    line = one_error_line(capsys.readouterr().err)
    assert f"results store {str(folder)!r} is a directory" in line
    argv = ["sweep", "smoke", "--out", str(folder), "--executor", "serial", "--quiet"]
    assert main([*argv, "--only", "strategy=direct-charge", "--only", "family=ring"]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert f"results store {str(folder)!r} is a directory" in line
    assert "unable to open database file" not in line
    assert list(folder.iterdir()) == [] and not (tmp_path / "st.lock").exists()


def test_strategy_options_message_spells_strategies(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = tmp_path / "p.toml"
    plan.write_text(
        'name = "p"\nseeds = 1\n[axes]\nstrategy = ["direct-charge"]\n'
        "[strategy_options.voronoi]\nbox_half_size = 10.0\n",
        encoding="utf-8",
    )
    assert main(["sweep", str(plan), "--out", str(tmp_path / "s.sqlite")]) == EXIT_USAGE
    line = one_error_line(capsys.readouterr().err)
    assert "options apply to the strategies the plan plays" in line and "strategys" not in line
