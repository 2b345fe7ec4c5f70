"""Who may touch a results store: readers never write, one writer at a time."""

from __future__ import annotations

import hashlib
import shutil
import sqlite3
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from tests.references import one_error_line

import encircle.cli
from encircle.experiments import EpisodeResult, Plan, ResultStore, StoreError, load_results, play
from encircle.experiments.analysis import write_report

POSIX = pytest.mark.skipif(sys.platform == "win32", reason="POSIX file locks and mounts")


@pytest.fixture
def results(make_plan: Callable[..., Plan]) -> list[EpisodeResult]:
    plan = make_plan(seeds=1, family=("ring",), evader=("random",))
    return [play(spec) for spec in plan.episodes()]


@pytest.fixture
def cli(monkeypatch: pytest.MonkeyPatch) -> Callable[[list[str]], int]:
    monkeypatch.setattr(encircle.cli, "COMMAND_MODULES", ("encircle.cli.experiments",))
    return encircle.cli.main


def _snapshot(directory: Path) -> dict[str, tuple[str, int]]:
    """Every file of a directory: SHA-256 of its bytes and its modification time."""
    return {
        p.name: (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
        for p in sorted(directory.iterdir())
    }


def _store(directory: Path, results: list[EpisodeResult], plan: Plan) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "r.sqlite"
    with ResultStore(path) as store:
        store.prepare(plan, resume=False)
        store.write(results)
    return path


# -- readers -------------------------------------------------------------------------------


def test_report_of_an_empty_file_leaves_it_empty(
    tmp_path: Path, cli: Callable[[list[str]], int], capsys: pytest.CaptureFixture[str]
) -> None:
    zero = tmp_path / "store" / "zero.sqlite"
    zero.parent.mkdir()
    zero.touch()
    assert cli(["report", str(zero), "--out", str(tmp_path / "report")]) == 2
    assert "not an encircle results store" in one_error_line(capsys.readouterr().err)
    assert zero.stat().st_size == 0  # was 4096 bytes: the WAL pragma wrote a header
    assert [p.name for p in zero.parent.iterdir()] == ["zero.sqlite"]
    assert not (tmp_path / "report").exists()


def test_reading_leaves_the_store_and_its_directory_as_they_were(
    tmp_path: Path, results: list[EpisodeResult], make_plan: Callable[..., Plan]
) -> None:
    path = _store(tmp_path / "store", results, make_plan())
    before = _snapshot(path.parent)
    assert list(before) == ["r.sqlite"]  # a closed store is one file
    assert len(load_results(path)) == len(results)
    with ResultStore(path, readonly=True) as store:
        assert store.count() == len(results)
        with pytest.raises(StoreError, match="opened read-only"):
            store.write(results)
    write_report(path, tmp_path / "report", figures=False)
    assert _snapshot(path.parent) == before


def test_a_reader_does_not_wait_for_a_writer(
    tmp_path: Path, results: list[EpisodeResult], make_plan: Callable[..., Plan]
) -> None:
    path = tmp_path / "r.sqlite"
    with ResultStore(path) as writer:
        writer.prepare(make_plan(), resume=False)
        writer.write(results[:1])
        # a report of the rows stored so far while the sweep goes on
        with ResultStore(path, readonly=True) as reader:
            assert reader.count() == 1
            writer.write(results[1:])
            assert reader.count() == len(results)


def _can_mount_read_only(directory: Path) -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(
        ["unshare", "-rm", "sh", "-c", _ro_mount(directory) + " && ! touch " + f"'{directory}/x'"],
        capture_output=True,
        timeout=30,
    )
    return probe.returncode == 0


def _ro_mount(directory: Path) -> str:
    d = f"'{directory}'"
    return f"mount --bind {d} {d} && mount -o remount,bind,ro {d}"


def _read_on_read_only_fs(directory: Path, paths: list[Path]) -> subprocess.CompletedProcess[str]:
    """``load_results`` of each path in a private mount namespace where ``directory`` is
    read-only; prints ``rows captured`` per store."""
    code = (
        "import sys\n"
        "from encircle.experiments import load_results\n"
        "for path in sys.argv[1:]:\n"
        "    df = load_results(path)\n"
        "    print(len(df), int(df['captured'].sum()))\n"
    )
    args = " ".join(f"'{p}'" for p in paths)
    script = f"{_ro_mount(directory)} && exec '{sys.executable}' -c \"$0\" {args}"
    return subprocess.run(
        ["unshare", "-rm", "sh", "-c", script, code],
        capture_output=True,
        text=True,
        timeout=60,
    )


@pytest.mark.slow
@POSIX
def test_a_store_on_a_read_only_file_system_reads(
    tmp_path: Path, results: list[EpisodeResult], make_plan: Callable[..., Plan]
) -> None:
    root = tmp_path / "ro"
    if not _can_mount_read_only(tmp_path):
        pytest.skip("no unprivileged read-only bind mount here (unshare -rm)")
    plan = make_plan()
    full = f"{len(results)} {sum(r.captured for r in results)}"
    # a store as a sweep leaves it (closed: rollback journal, one file)
    closed = _store(root / "closed", results, plan)
    # a store left in WAL mode with no -wal/-shm files (e.g. written by an older version)
    wal = _store(root / "wal", results, plan)
    db = sqlite3.connect(wal)
    db.execute("PRAGMA journal_mode=WAL")
    db.close()
    assert sorted(p.name for p in wal.parent.iterdir()) == ["r.sqlite"]
    # copies of a live WAL database (a killed writer): -wal and -shm present
    killed = _store(root / "killed", results, plan)
    live = tmp_path / "live.sqlite"
    shutil.copy(killed, live)
    db = sqlite3.connect(live)
    db.execute("PRAGMA journal_mode=WAL")
    db.execute("PRAGMA wal_autocheckpoint=0")
    db.execute("DELETE FROM episodes WHERE rowid = (SELECT MIN(rowid) FROM episodes)")
    db.commit()
    rows, cap = db.execute("SELECT COUNT(*), SUM(captured) FROM episodes").fetchone()
    for suffix in ("", "-wal", "-shm"):
        shutil.copy(f"{live}{suffix}", f"{killed}{suffix}")
    db.close()
    assert rows == len(results) - 1  # the deletion is in the -wal file only

    before = {d.name: _snapshot(d) for d in root.iterdir()}
    out = _read_on_read_only_fs(root, [closed, wal, killed])
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines() == [full, full, f"{rows} {cap}"]
    assert {d.name: _snapshot(d) for d in root.iterdir()} == before


# -- writers -------------------------------------------------------------------------------


@POSIX
def test_one_writer_at_a_time_in_one_process(tmp_path: Path) -> None:
    path = tmp_path / "r.sqlite"
    with ResultStore(path):
        with pytest.raises(StoreError, match=r"another sweep .*is writing to it") as info:
            ResultStore(path)
        assert len(str(info.value).splitlines()) == 1
        with ResultStore(path, readonly=True) as reader:  # readers are not locked out
            assert reader.count() == 0
    with ResultStore(path) as store:  # released on close
        assert store.count() == 0


_HOLD = (
    "import sys\n"
    "from encircle.experiments import ResultStore\n"
    "store = ResultStore(sys.argv[1])\n"
    "print('holding', flush=True)\n"
    "sys.stdin.read()\n"
    "store.close()\n"
)


@pytest.mark.slow
@POSIX
def test_a_second_sweep_is_refused_while_another_process_writes(
    tmp_path: Path, make_plan: Callable[..., Plan]
) -> None:
    plan_path = tmp_path / "plan.toml"
    plan_path.write_text(make_plan(seeds=1).to_toml(), encoding="utf-8")
    path = tmp_path / "r.sqlite"
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLD, str(path)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "holding\n"
        sweep = [sys.executable, "-m", "encircle.experiments", "sweep", str(plan_path)]
        sweep += ["--out", str(path), "--executor", "serial", "--quiet", "--resume"]
        second = subprocess.run(sweep, capture_output=True, text=True, timeout=120)
        assert second.returncode == 2
        line = one_error_line(second.stderr)
        assert line.startswith("encircle: error: ")
        assert "another sweep" in line and f"pid {holder.pid}" in line
    finally:
        if holder.stdin is not None:
            holder.stdin.close()
        holder.wait(timeout=60)
    with ResultStore(path, readonly=True) as store:
        assert store.count() == 0  # the refused sweep ran nothing


@pytest.mark.slow
@POSIX
def test_two_sweeps_started_at_once_run_each_episode_once(
    tmp_path: Path, make_plan: Callable[..., Plan]
) -> None:
    plan = make_plan(seeds=3)
    plan_path = tmp_path / "plan.toml"
    plan_path.write_text(plan.to_toml(), encoding="utf-8")
    path = tmp_path / "new.sqlite"
    cmd = [sys.executable, "-m", "encircle.experiments", "sweep", str(plan_path), "--out"]
    cmd += [str(path), "--executor", "serial", "--quiet", "--resume"]
    procs = [
        subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=300) for p in procs]
    codes = sorted(p.returncode for p in procs)
    assert codes == [0, 2], outs
    ok = next(o for p, o in zip(procs, outs, strict=True) if p.returncode == 0)
    refused = next(o for p, o in zip(procs, outs, strict=True) if p.returncode == 2)
    assert f"ran {plan.size} in" in ok[0]
    assert "another sweep" in one_error_line(refused[1])
    with ResultStore(path, readonly=True) as store:
        assert store.count() == plan.size
