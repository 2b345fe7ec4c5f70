"""Progress bars: quiet off a terminal, tqdm or the text fallback on one, counts right."""

from __future__ import annotations

import io
import sys

import pytest

from encircle.errors import UsageError, ValidationError
from encircle.progress import Progress, progress, stream_is_terminal


class _Terminal(io.StringIO):
    """A text stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


@pytest.fixture(params=["tqdm", "fallback"])
def backend(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    if request.param == "fallback":
        _no_tqdm(monkeypatch)
    else:
        pytest.importorskip("tqdm")
    return str(request.param)


def _terminal(monkeypatch: pytest.MonkeyPatch) -> _Terminal:
    """Make ``sys.stderr`` a terminal (inside the test: pytest resets it between phases)."""
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    return term


def _no_tqdm(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "tqdm", None)  # the import now fails


def test_quiet_when_stderr_is_not_a_terminal(
    backend: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert not stream_is_terminal(sys.stderr)  # pytest's capture is not a terminal
    items = list(progress(range(7), desc="work"))
    with progress(3, desc="manual") as bar:
        bar.update(3)
    assert items == list(range(7)) and bar.n == 3
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""


def test_disabled_is_quiet_even_on_a_terminal(
    backend: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    terminal = _terminal(monkeypatch)
    assert list(progress("abc", desc="letters", enabled=False)) == ["a", "b", "c"]
    assert terminal.getvalue() == ""


def test_tqdm_bar_on_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("tqdm")
    terminal = _terminal(monkeypatch)
    assert list(progress(range(5), desc="frames")) == [0, 1, 2, 3, 4]
    out = terminal.getvalue()
    assert "frames" in out and "5/5" in out
    assert "100%|" in out  # tqdm's bar, not the fallback's "(100%)"


def test_text_fallback_on_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    _no_tqdm(monkeypatch)
    terminal = _terminal(monkeypatch)
    assert list(progress(range(4), desc="steps")) == [0, 1, 2, 3]
    out = terminal.getvalue()
    assert out.startswith("\rsteps: 0/4 (0%)")
    last = out.rsplit("\r", 1)[-1]
    assert last.startswith("steps: 4/4 (100%)") and last.endswith(" s\n")
    assert out.count("\n") == 1  # one line, redrawn in place, ended once
    # no length: a plain count
    terminal.seek(0)
    terminal.truncate()
    assert list(progress((k for k in range(3)), desc="gen")) == [0, 1, 2]
    assert terminal.getvalue().rsplit("\r", 1)[-1].startswith("gen: 3 ")


def test_enabled_true_shows_off_a_terminal(
    backend: str, capsys: pytest.CaptureFixture[str]
) -> None:
    list(progress(range(2), desc="forced", enabled=True))
    captured = capsys.readouterr()
    assert captured.out == "" and "forced" in captured.err and "2/2" in captured.err


def test_totals_and_counts(backend: str, monkeypatch: pytest.MonkeyPatch) -> None:
    _terminal(monkeypatch)
    bar = progress([10, 20, 30], desc="list")
    assert isinstance(bar, Progress) and bar.total == 3 and bar.n == 0
    assert list(bar) == [10, 20, 30] and bar.n == 3
    with pytest.raises(UsageError, match="only once"):
        list(bar)
    counted = progress(6, desc="count")
    assert counted.total == 6 and list(counted) == list(range(6)) and counted.n == 6
    unsized = progress(iter("xyz"), desc="iter")
    assert unsized.total is None and list(unsized) == ["x", "y", "z"] and unsized.n == 3
    assert list(progress(0, desc="empty")) == []
    with progress(10, desc="manual") as manual:
        manual.update()
        manual.update(4)
    assert manual.n == 5
    manual.close()  # idempotent


def test_bad_arguments() -> None:
    for bad in (-1, 2.5, True, None):
        with pytest.raises(ValidationError, match=r"iterable_or_total|total"):
            progress(bad, desc="x")  # type: ignore[call-overload]
    with pytest.raises(ValidationError, match="desc"):
        progress(3, desc=3)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="enabled"):
        progress(3, desc="x", enabled=1)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="n must be"):
        progress(3, desc="x", enabled=False).update(-1)


def test_stream_is_terminal_handles_odd_streams() -> None:
    closed = io.StringIO()
    closed.close()
    assert not stream_is_terminal(closed)
    assert not stream_is_terminal(None)
    assert stream_is_terminal(_Terminal())
