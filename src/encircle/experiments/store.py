"""The results store: one SQLite row per episode, written crash-safely.

A sweep writes its results in batches (one batch per finished chunk of episodes), each in
**one transaction** (``BEGIN IMMEDIATE ... COMMIT``) of ``INSERT OR IGNORE`` statements keyed
by the episode id (the primary key). While a writer has the store open the database runs in
WAL mode with ``synchronous = FULL``: a committed batch survives the writer being killed
(even by ``SIGKILL``) and a batch whose transaction had not committed leaves no trace.
Resuming is therefore "skip the ids already stored": nothing is lost (every id of the plan
is either stored or run again) and nothing is duplicated (the primary key, and ``OR
IGNORE`` as a second line of defence).

Readers and writers
-------------------
* **One writer at a time.** A store opened for writing takes an exclusive lock
  (``flock`` on the file ``<store>.lock`` next to it, which holds the writer's pid, host
  and start time) for as long as it is open. A second writer, in this process or another,
  gets a :class:`StoreError` naming the holder, at once; it never waits and never runs
  episodes that the first one is running. The operating system releases the lock when its
  holder dies, so a killed sweep leaves nothing to clean up (a stale ``.lock`` file is
  harmless: only the lock on it counts).
* **Readers never write.** ``ResultStore(path, readonly=True)`` (used by
  :func:`load_results` and the report) opens the file with SQLite's ``mode=ro``: no journal
  pragma, no schema change, no lock file. A writer returns the store to the rollback
  journal mode when it closes (``journal_mode = DELETE``: a closed store is one self-contained
  file), so reading it creates no ``-wal`` or ``-shm`` file either. A store left in WAL mode
  (its writer was killed, or an older version wrote it) is read with its ``-wal`` file
  (SQLite then creates the ``-wal``/``-shm`` pair if missing, once, and a read-only
  connection cannot remove it); on a read-only file system, where SQLite cannot create the
  ``-shm`` index it needs for that, the file is opened ``immutable`` (nothing can be
  writing to it there) and its checkpointed rows are read.
  Readers do not wait for a writer: a report can be made while a sweep runs.

Schema ``encircle.results/2``
-----------------------------
Table ``meta`` (``key``, ``value`` text): ``schema``, ``plan`` (name), ``plan_toml`` (the
last plan run into the store), ``plan_fingerprint`` (:attr:`Plan.fingerprint`),
``package_version``, ``created``.

Table ``episodes``, one row per episode (:data:`COLUMNS`):

==================== ======= =========================================================
column               type    meaning
==================== ======= =========================================================
id                   text    the episode id (primary key)
plan                 text    name of the plan that ran it
package_version      text    ``encircle.__version__`` of the worker
family .. replicate          the axis values: family, n_pursuers, speed_ratio, norm,
                             strategy, evader, replicate
scenario_seed, seed  integer the derived seeds (:mod:`encircle.experiments.plan`)
status               text    ``played``; ``no-egp`` (egp-tmpc found no EGP);
                             ``infeasible`` (a guardian's tube could not start);
                             ``solver-error`` (a QP failed with no fallback)
no_egp               0/1     ``status == "no-egp"``
captured             0/1     capture condition reached (0 unless played)
capture_step         integer first step with capture, or NULL
steps                integer steps played (0 unless played)
encirclement_kept    0/1     encircled at every step up to capture or the end (NULL
                             unless played)
first_violation      integer first step not encircled, or NULL
min_hull_margin      real    smallest signed hull margin (NULL unless played)
initial_hull_margin  real    hull margin at ``t = 0``
solver_failures      integer steps on which a QP fallback was used
time_median_us       real    median controller time per step, microseconds
time_p99_us          real    99th percentile of it
wall_time_s          real    wall time of the whole episode (simulation included)
message              text    the reason, for an episode that was not played
capture_bound        integer the start's capture-time lower bound
                             (:func:`encircle.capture_time_bound`, ``steps``), or NULL
                             where it does not apply (see below)
==================== ======= =========================================================

The three timing columns (:data:`TIMING_COLUMNS`) are measurements; every other column is
a function of the plan and the package version alone. An episode played through the
batched engine (:mod:`encircle.batch`, the sweep's default) has no per-step controller
times: its ``time_median_us`` and ``time_p99_us`` are NULL and its ``wall_time_s`` is its
share of the batch's wall time.

``capture_bound`` is a property of the start alone (the same for every strategy and evader
of it): no pursuit strategy captures before that step against the evader that plays the
bound's constant escape. It is NULL for starts where the theorem of
:mod:`encircle.capture_bound` does not apply: several evaders (the team families),
double-integrator pursuers (their reachable sets are not ``p(0) + s U``) and actuation
noise (``input_noise > 0``: applied inputs may leave ``U``). When the escape survives the
scenario's ``max_steps`` the value is ``max_steps + 1``.

Versions
--------
``encircle.results/1`` (stores written before the capture bound was recorded) is the same
without ``capture_bound``. Such a store is read as is (its rows have
``capture_bound = None``); a writer opening it (``--resume``) adds the column (NULL in the
old rows) and records schema 2.
"""

from __future__ import annotations

import contextlib
import datetime
import operator
import os
import socket
import sqlite3
import sys
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

from encircle.errors import EncircleError, StoreError

if TYPE_CHECKING:
    import pandas as pd

    from encircle.experiments.plan import Plan

__all__ = [
    "STORE_SCHEMA",
    "READABLE_SCHEMAS",
    "STATUSES",
    "COLUMNS",
    "TIMING_COLUMNS",
    "StoreError",
    "EpisodeResult",
    "ResultStore",
    "load_results",
]

STORE_SCHEMA = "encircle.results/2"

#: Older schemas a store may have: read as they are, upgraded when opened for writing.
READABLE_SCHEMAS: tuple[str, ...] = ("encircle.results/1", STORE_SCHEMA)

#: Columns each older schema lacks (filled with None when read).
_MISSING_IN: dict[str, tuple[str, ...]] = {"encircle.results/1": ("capture_bound",)}

#: Values of the ``status`` column.
STATUSES: tuple[str, ...] = ("played", "no-egp", "infeasible", "solver-error")

#: Columns that are measurements (excluded from reproducibility comparisons).
TIMING_COLUMNS: tuple[str, ...] = ("time_median_us", "time_p99_us", "wall_time_s")

_BOOL_COLUMNS = ("no_egp", "captured", "encirclement_kept")

#: What a value of each SQL type is called in the message of a wrongly typed one.
_WANTED = {"INTEGER": "an integer", "REAL": "a number", "TEXT": "text"}

#: Milliseconds a closing writer waits for readers before it leaves the store in WAL mode.
_CLOSE_BUSY_MS = 200


@dataclass(frozen=True)
class EpisodeResult:
    """The metrics of one episode: one row of the ``episodes`` table.

    See the module docstring for the meaning of each field.
    """

    id: str
    plan: str
    package_version: str
    family: str
    n_pursuers: int
    speed_ratio: float
    norm: str
    strategy: str
    evader: str
    replicate: int
    scenario_seed: int
    seed: int
    status: str
    no_egp: bool
    captured: bool
    capture_step: int | None
    steps: int
    encirclement_kept: bool | None
    first_violation: int | None
    min_hull_margin: float | None
    initial_hull_margin: float
    solver_failures: int
    time_median_us: float | None
    time_p99_us: float | None
    wall_time_s: float
    message: str = ""
    capture_bound: int | None = None

    def as_dict(self) -> dict[str, Any]:
        """The row as a dict keyed by column name."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _column_types() -> tuple[tuple[str, str], ...]:
    types = {
        "id": "TEXT PRIMARY KEY NOT NULL",
        "n_pursuers": "INTEGER",
        "speed_ratio": "REAL",
        "replicate": "INTEGER",
        "scenario_seed": "INTEGER",
        "seed": "INTEGER",
        "no_egp": "INTEGER",
        "captured": "INTEGER",
        "capture_step": "INTEGER",
        "steps": "INTEGER",
        "encirclement_kept": "INTEGER",
        "first_violation": "INTEGER",
        "min_hull_margin": "REAL",
        "initial_hull_margin": "REAL",
        "solver_failures": "INTEGER",
        "time_median_us": "REAL",
        "time_p99_us": "REAL",
        "wall_time_s": "REAL",
        "capture_bound": "INTEGER",
    }
    return tuple((f.name, types.get(f.name, "TEXT")) for f in fields(EpisodeResult))


#: ``(name, SQL type)`` of every column of the ``episodes`` table, in order.
COLUMNS: tuple[tuple[str, str], ...] = _column_types()
_NAMES = tuple(name for name, _ in COLUMNS)
#: A result's row: the tuple of its columns in :data:`COLUMNS` order.
_ROW = operator.attrgetter(*_NAMES)


def _package_version() -> str:
    from encircle import __version__

    return __version__


class _WriterLock:
    """An exclusive, non-blocking lock on ``<store>.lock``, released when its holder dies.

    POSIX ``flock`` (Windows: ``msvcrt.locking``) on a side file rather than on the
    database: SQLite's own locks live on the database file, and closing a second descriptor
    of that file would drop them. The holder writes its pid, host and start time into the
    file so that a refused writer can say who holds the store; the holder deletes the file
    when it lets go, and an acquirer checks that the file it locked is still the one at the
    path (otherwise a releasing holder deleted it in between and it tries again).
    """

    def __init__(self, store: Path) -> None:
        self.store = store
        self.path = store.with_name(store.name + ".lock")
        self._fd: int | None = None

    @staticmethod
    def _try_lock(fd: int) -> bool:
        if sys.platform == "win32":  # pragma: no cover - exercised on Windows only
            import msvcrt

            try:
                msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
            except OSError:
                return False
            return True
        import fcntl

        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        return True

    def acquire(self) -> None:
        """Take the lock, or raise :class:`StoreError` naming its holder."""
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            if not self._try_lock(fd):
                holder = os.read(fd, 400).decode("utf-8", "replace").strip() or "unknown"
                os.close(fd)
                raise StoreError(
                    f"{str(self.store)!r}: another sweep ({holder}) is writing to it; wait "
                    "for it to finish (then --resume), or choose another output"
                )
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # the previous holder deleted the file we locked: lock the new one
        now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} on {socket.gethostname()}, since {now}".encode())
        self._fd = fd

    def release(self) -> None:
        """Delete the lock file, then let go of the lock (idempotent)."""
        if self._fd is None:
            return
        with contextlib.suppress(OSError):
            os.unlink(self.path)
        os.close(self._fd)
        self._fd = None


def _read_only_location(path: Path) -> bool:
    """Whether ``path`` is on a read-only file system or cannot be written by this user."""
    try:
        if os.statvfs(path).f_flag & os.ST_RDONLY:
            return True
    except (AttributeError, OSError):  # pragma: no cover - no statvfs (Windows)
        pass
    return not (os.access(path, os.W_OK) and os.access(path.parent, os.W_OK))


def _differences(stored_toml: str | None, plan: Plan) -> str:
    """The settings in which the store's recorded plan differs from ``plan``, as text."""
    from encircle.experiments.plan import Plan as _Plan

    generic = "seed, [scenario] or options"
    if not stored_toml:
        return generic
    try:
        stored = _Plan.from_toml_text(stored_toml, source="the store's plan")
    except EncircleError:
        return generic
    diff = plan.settings_difference(stored)
    if not diff:
        return generic
    shown = [
        d.replace(" here, ", " in the plan, ").replace(" in other", " in the store") for d in diff
    ]
    more = f"; and {len(shown) - 3} more" if len(shown) > 3 else ""
    return "; ".join(shown[:3]) + more


class ResultStore:
    """A results database (SQLite file); created if missing.

    Parameters
    ----------
    path : str or Path
        The database file. Its directory is created if needed (writers only).
    create : bool
        If False, the file must already be a results store.
    readonly : bool
        Open for reading only (implies ``create=False``): nothing is written, neither to
        the file nor next to it, no lock is taken, and :meth:`prepare` and :meth:`write`
        raise :class:`StoreError`. The store may be on a read-only file system.

    Raises
    ------
    StoreError
        The file is not a results store of this schema (or is missing and ``create`` is
        False, or is a directory), cannot be opened, or (writers) another writer holds it.

    Notes
    -----
    Use as a context manager, or call :meth:`close`. One process writes (the sweep's
    driver), holding the store's writer lock while it is open; workers only return
    results; any number of readers may read at the same time (module docstring).
    """

    def __init__(self, path: str | Path, *, create: bool = True, readonly: bool = False) -> None:
        self.path = Path(path)
        #: Whether the store was opened with ``readonly=True``.
        self.readonly = bool(readonly)
        create = create and not self.readonly
        if self.path.is_dir():
            raise StoreError(
                f"results store {str(self.path)!r} is a directory, not a results file; name "
                f"an SQLite file (e.g. {str(self.path / 'results.sqlite')!r})"
            )
        if not create and not self.path.is_file():
            raise StoreError(f"results store {str(self.path)!r} does not exist")
        self._lock: _WriterLock | None = None
        #: Columns of the ``episodes`` table this store has (an older schema lacks some).
        self._present: tuple[str, ...] = _NAMES
        if self.readonly:
            self._db = self._open_read_only()
            return
        try:
            if create:
                self.path.parent.mkdir(parents=True, exist_ok=True)
            self._lock = _WriterLock(self.path)
            self._lock.acquire()
        except OSError as exc:
            blocked = next((p for p in self.path.parents if p.exists() and not p.is_dir()), None)
            why = (
                f"{str(blocked)!r} is a file, not a directory"
                if blocked is not None
                else exc.strerror or exc
            )
            raise StoreError(f"cannot write results store {str(self.path)!r}: {why}") from exc
        try:
            self._db = sqlite3.connect(str(self.path), isolation_level=None, timeout=60.0)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._init_schema(create)
        except sqlite3.OperationalError as exc:  # locked, read-only, cannot open
            self._abandon()
            raise StoreError(f"cannot write results store {str(self.path)!r}: {exc}") from exc
        except sqlite3.DatabaseError as exc:  # not a database at all
            self._abandon()
            raise StoreError(f"{str(self.path)!r} is not a results store: {exc}") from exc
        except BaseException:
            self._abandon()
            raise

    def _abandon(self) -> None:
        db = getattr(self, "_db", None)
        if db is not None:
            db.close()
        if self._lock is not None:
            self._lock.release()

    def _open_read_only(self) -> sqlite3.Connection:
        """Connect with ``mode=ro``; ``immutable`` on a read-only location if that fails."""
        uri = self.path.resolve().as_uri()
        attempts = [f"{uri}?mode=ro"]
        if _read_only_location(self.path):
            attempts.append(f"{uri}?mode=ro&immutable=1")
        error: sqlite3.DatabaseError | None = None
        for target in attempts:
            db = sqlite3.connect(target, uri=True, isolation_level=None, timeout=60.0)
            try:
                self._db = db
                self._init_schema(False)
                return db
            except sqlite3.OperationalError as exc:  # e.g. no -shm possible on a RO mount
                db.close()
                error = exc
            except sqlite3.DatabaseError as exc:
                db.close()
                raise StoreError(f"{str(self.path)!r} is not a results store: {exc}") from exc
            except BaseException:
                db.close()
                raise
        raise StoreError(f"cannot read results store {str(self.path)!r}: {error}") from error

    def _init_schema(self, create: bool) -> None:
        tables = {
            row[0] for row in self._db.execute("SELECT name FROM sqlite_master WHERE type='table'")
        }
        if {"meta", "episodes"} <= tables:
            self._check_integrity()
            schema = self.meta().get("schema")
            if schema not in READABLE_SCHEMAS:
                raise StoreError(
                    f"{str(self.path)!r}: schema {schema!r}, expected one of "
                    f"{list(READABLE_SCHEMAS)}"
                )
            if schema != STORE_SCHEMA and not self.readonly:
                self._upgrade(str(schema))
                schema = STORE_SCHEMA
            have = {str(r[1]) for r in self._db.execute("PRAGMA table_info(episodes)")}
            self._present = tuple(n for n in _NAMES if n in have)
            return
        if tables == {"meta"} and self._schema_of_meta() in READABLE_SCHEMAS:
            # a store's meta without its episodes (both tables are made in one transaction)
            raise StoreError(
                f"{str(self.path)!r} has the meta table of an encircle results store but no "
                "episodes table; the store was edited or is damaged"
            )
        if tables or not create:
            raise StoreError(f"{str(self.path)!r} is not an encircle results store")
        cols = ", ".join(f"{name} {sql}" for name, sql in COLUMNS)
        self._db.execute("BEGIN IMMEDIATE")
        self._db.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT)")
        self._db.execute(f"CREATE TABLE IF NOT EXISTS episodes ({cols})")
        self._db.execute("INSERT OR IGNORE INTO meta VALUES ('schema', ?)", (STORE_SCHEMA,))
        self._db.execute("COMMIT")
        self._present = _NAMES

    def _schema_of_meta(self) -> str | None:
        """The ``schema`` entry of a ``meta`` table, or None if it has none or another shape."""
        try:
            row = self._db.execute("SELECT value FROM meta WHERE key = 'schema'").fetchone()
        except sqlite3.Error:
            return None
        return None if row is None else str(row[0])

    def _check_integrity(self) -> None:
        """Raise :class:`StoreError` if SQLite's ``quick_check`` finds the file damaged.

        ``PRAGMA quick_check(1)`` reads every page once (measured: about 60 ms for 48,000
        rows, 1.1 to 1.4 s for a million, some 4 ms per MB of file): a
        damaged page that the queries of a report would not touch (e.g. an index) is
        found before any result is read from, or written into, the file.
        """
        try:
            found = [str(r[0]) for r in self._db.execute("PRAGMA quick_check(1)")]
        except sqlite3.OperationalError:
            raise
        except sqlite3.DatabaseError as exc:
            raise self._damaged(exc) from exc
        if found != ["ok"]:
            text = " ".join(" ".join(found).replace("*** in database main ***", "").split())
            raise self._damaged(f"integrity check: {text or 'failed'}")

    def _damaged(self, detail: object) -> StoreError:
        """The error for a store that SQLite cannot read (``detail``: SQLite's reason)."""
        return StoreError(f"{str(self.path)!r} is not a readable results store ({detail})")

    @contextlib.contextmanager
    def _guard(self) -> Iterator[None]:
        """Turn an SQLite error of the file (damaged, locked, I/O) into :class:`StoreError`.

        ``sqlite3.ProgrammingError`` (a misuse of the connection: a bug) passes through.
        """
        try:
            yield
        except (sqlite3.ProgrammingError, sqlite3.IntegrityError, sqlite3.InterfaceError):
            raise  # a misuse of the connection or a row the code built wrong: a bug
        except sqlite3.OperationalError as exc:  # locked, read-only, I/O error
            verb = "read" if self.readonly else "use"
            raise StoreError(f"cannot {verb} results store {str(self.path)!r}: {exc}") from exc
        except sqlite3.DatabaseError as exc:  # damaged file
            raise self._damaged(exc) from exc

    def _upgrade(self, schema: str) -> None:
        """Bring a store of an older schema to :data:`STORE_SCHEMA` (one transaction)."""
        have = {str(r[1]) for r in self._db.execute("PRAGMA table_info(episodes)")}
        types = dict(COLUMNS)
        self._db.execute("BEGIN IMMEDIATE")
        for name in _MISSING_IN.get(schema, ()):
            if name not in have:
                self._db.execute(f"ALTER TABLE episodes ADD COLUMN {name} {types[name]}")
        self._db.execute("INSERT OR REPLACE INTO meta VALUES ('schema', ?)", (STORE_SCHEMA,))
        self._db.execute("COMMIT")

    # -- context manager ---------------------------------------------------------------
    def __enter__(self) -> ResultStore:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """Close the database connection; a writer also lets go of the writer lock.

        A writer first returns the database to the rollback journal (``journal_mode =
        DELETE``), which checkpoints the WAL and removes the ``-wal`` and ``-shm`` files,
        so that the closed store is one file that readers open without writing. If a
        reader has it open at that moment the mode stays WAL (harmless; SQLite then
        checkpoints when the last connection closes).
        """
        if self._lock is not None:
            try:  # needs exclusive access: do not wait for a reader to finish
                self._db.execute(f"PRAGMA busy_timeout={_CLOSE_BUSY_MS}")
                self._db.execute("PRAGMA journal_mode=DELETE")
            except sqlite3.DatabaseError:  # a reader holds it (or damaged): stay in WAL mode
                pass
            self._db.close()
            self._lock.release()
            self._lock = None
        else:
            self._db.close()

    def _check_writable(self) -> None:
        if self.readonly:
            raise StoreError(f"results store {str(self.path)!r} was opened read-only")

    # -- metadata ----------------------------------------------------------------------
    def meta(self) -> dict[str, str]:
        """The ``meta`` table as a dict."""
        with self._guard():
            return {str(k): str(v) for k, v in self._db.execute("SELECT key, value FROM meta")}

    def plan(self) -> Plan:
        """The last plan run into this store.

        Raises
        ------
        StoreError
            No plan has been run into the store yet.
        """
        from encircle.experiments.plan import Plan

        text = self.meta().get("plan_toml")
        if text is None:
            raise StoreError(f"{str(self.path)!r} holds no plan yet")
        return Plan.from_toml_text(text, source=f"{self.path}:plan")

    def prepare(self, plan: Plan, *, resume: bool) -> int:
        """Attach ``plan`` to the store before a sweep; returns the number of rows stored.

        Parameters
        ----------
        plan : Plan
            The plan about to run.
        resume : bool
            Whether stored episodes may be kept (and skipped).

        Raises
        ------
        StoreError
            The store holds episodes and ``resume`` is False, or it holds episodes of a
            plan of another name (its rows carry that name), or of a plan with another
            :attr:`~encircle.experiments.plan.Plan.fingerprint` (another seed, base scenario
            or options: its rows would not be the rows of ``plan``), or it holds episodes
            that ``plan`` does not have (a resume with a plan shrunk by seeds or axis
            values: recording it would make the store's plan disagree with its rows; a
            grown plan is accepted), or a stored value does not have its column's type (the
            message of :meth:`to_frame`).
        """
        self._check_writable()
        stored = self.count()
        meta = self.meta()
        if stored:
            if not resume:
                same = meta.get("plan") is None or meta.get("plan") == plan.name
                raise StoreError(
                    f"{str(self.path)!r} already holds {stored} episodes (plan "
                    f"{meta.get('plan')!r}); "
                    + (
                        "pass --resume (resume=True) to continue it, or choose another output"
                        if same
                        else f"choose another output (--out) for plan {plan.name!r}"
                    )
                )
            if meta.get("plan") is not None and meta.get("plan") != plan.name:
                raise StoreError(
                    f"{str(self.path)!r} holds episodes of plan {meta.get('plan')!r}, not of "
                    f"plan {plan.name!r}; resume only under the same plan name, or choose "
                    "another output"
                )
            if meta.get("plan_fingerprint") != plan.fingerprint:
                raise StoreError(
                    f"{str(self.path)!r} holds episodes of plan {meta.get('plan')!r} with "
                    f"other settings than plan {plan.name!r} "
                    f"({_differences(meta.get('plan_toml'), plan)}); "
                    "resume only with the same settings, or choose another output"
                )
            self._check_types_sql()
            lacking, example = self._not_in(plan)
            if lacking:
                raise StoreError(
                    f"{str(self.path)!r} holds {lacking} episodes the plan no longer has "
                    f"({example}): resume with the plan that wrote it (use --only to run "
                    "part of it) or sweep into a new store"
                )
        now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        values = {
            "plan": plan.name,
            "plan_toml": plan.to_toml(),
            "plan_fingerprint": plan.fingerprint,
            "package_version": _package_version(),
            "updated": now,
        }
        with self._guard():
            self._db.execute("BEGIN IMMEDIATE")
            try:
                self._db.execute("INSERT OR IGNORE INTO meta VALUES ('created', ?)", (now,))
                self._db.executemany(
                    "INSERT OR REPLACE INTO meta VALUES (?, ?)", sorted(values.items())
                )
            except BaseException:
                with contextlib.suppress(sqlite3.Error):
                    self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")
        return stored

    def _not_in(self, plan: Plan) -> tuple[int, str]:
        """How many stored episodes ``plan`` does not have, and one axis value they have.

        An episode is the plan's when each of its axis values is on the plan's axis and
        its replicate is below ``plan.seeds`` (its id and seeds then follow from those,
        the fingerprint being equal). Returns ``(0, "")`` when every stored episode is.
        """
        axes = plan.axes.to_dict()
        names = list(axes)
        allowed = {k: set(v) for k, v in axes.items()}
        sql = (
            f"SELECT {', '.join(names)}, replicate, COUNT(*) FROM episodes "
            f"GROUP BY {', '.join(names)}, replicate"
        )
        lacking = 0
        example = ""
        with self._guard():
            groups = self._db.execute(sql).fetchall()
        for *values, replicate, n in groups:
            why = next(
                (f"{k} {v!r}" for k, v in zip(names, values, strict=True) if v not in allowed[k]),
                None,
            )
            if why is None and not (isinstance(replicate, int) and replicate < plan.seeds):
                why = f"replicate {replicate!r}, the plan has seeds = {plan.seeds}"
            if why is not None:
                lacking += int(n)
                example = example or why
        return lacking, example

    # -- rows --------------------------------------------------------------------------
    def count(self) -> int:
        """Number of episodes stored."""
        with self._guard():
            (n,) = self._db.execute("SELECT COUNT(*) FROM episodes").fetchone()
        return int(n)

    def stored_ids(self) -> set[str]:
        """The ids of the stored episodes."""
        with self._guard():
            return {str(r[0]) for r in self._db.execute("SELECT id FROM episodes")}

    def write(self, results: Iterable[EpisodeResult]) -> int:
        """Store a batch of results in one transaction; returns the rows added.

        A result whose id is already stored is ignored (never duplicated, never
        overwritten).
        """
        self._check_writable()
        # by column name, shallow (the fields are plain values: astuple's deep copy costs
        # a tenth of a millisecond a row), one C-level getter for all columns
        rows = [_ROW(r) for r in results]
        if not rows:
            return 0
        marks = ", ".join("?" for _ in _NAMES)
        before = self._db.total_changes
        with self._guard():
            self._db.execute("BEGIN IMMEDIATE")
            try:
                self._db.executemany(
                    f"INSERT OR IGNORE INTO episodes ({', '.join(_NAMES)}) VALUES ({marks})", rows
                )
            except BaseException:
                with contextlib.suppress(sqlite3.Error):
                    self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")
        return int(self._db.total_changes - before)

    def rows(self, where: str = "", params: Sequence[Any] = ()) -> list[dict[str, Any]]:
        """Stored rows as dicts, ordered by id (booleans as ``bool``).

        Parameters
        ----------
        where : str
            An optional SQL condition, e.g. ``"strategy = ?"``.
        params : sequence
            Its parameters.
        """
        present = self._present
        missing = {n: None for n in _NAMES if n not in present}
        sql = f"SELECT {', '.join(present)} FROM episodes"
        if where:
            sql += f" WHERE {where}"
        out = []
        with self._guard():
            fetched = self._db.execute(sql + " ORDER BY id", tuple(params)).fetchall()
        for values in fetched:
            found = dict(zip(present, values, strict=True))
            row = {n: found[n] if n in found else missing[n] for n in _NAMES}
            for key in _BOOL_COLUMNS:
                if row[key] is not None:
                    if row[key] not in (0, 1):
                        raise self._bad_value(row["id"], key, row[key], "0, 1")
                    row[key] = bool(row[key])
            out.append(row)
        return out

    def _bad_value(self, episode: object, column: str, value: object, want: str) -> StoreError:
        """The error for a stored value that does not have its column's type."""
        return StoreError(
            f"{str(self.path)!r}: episode {episode!r} has {column} = {value!r}, expected "
            f"{want} or NULL; the store was edited or is damaged"
        )

    def _check_types_sql(self) -> None:
        """:meth:`_check_types` in SQL, without loading the rows (before a resume adds rows).

        Raises :class:`StoreError` for the first column (in :data:`COLUMNS` order) holding
        a value of another type than a sweep writes (its first such episode by id), with
        the message :meth:`to_frame` gives: a resumed sweep must not grow a store that the
        report would then refuse.
        """
        types = {"INTEGER": "'integer'", "REAL": "'integer', 'real'", "TEXT": "'text'"}
        # the flags first, row by row in id order (as rows() reads them), then by column
        flags = [n for n in _BOOL_COLUMNS if n in self._present]
        if flags:
            row = self._first_row(
                flags,
                " OR ".join(
                    f"({n} IS NOT NULL AND NOT (typeof({n}) = 'integer' AND {n} IN (0, 1)))"
                    for n in flags
                ),
            )
            if row is not None:
                for name, value in zip(flags, row[1:], strict=True):
                    if value is not None and not (type(value) is int and value in (0, 1)):
                        raise self._bad_value(row[0], name, value, "0, 1")
        for name, sql in COLUMNS:
            if name not in self._present or name in _BOOL_COLUMNS:
                continue
            kind = sql.split()[0]
            row = self._first_row(
                [name], f"{name} IS NOT NULL AND typeof({name}) NOT IN ({types[kind]})"
            )
            if row is not None:
                raise self._bad_value(row[0], name, row[1], _WANTED[kind])

    def _first_row(self, names: list[str], condition: str) -> tuple[Any, ...] | None:
        """``(id, *names)`` of the first episode by id where ``condition`` holds, or None."""
        with self._guard():
            row = self._db.execute(
                f"SELECT id, {', '.join(names)} FROM episodes WHERE {condition} ORDER BY id LIMIT 1"
            ).fetchone()
        return None if row is None else tuple(row)

    def _check_types(self, frame: pd.DataFrame) -> None:
        """Raise :class:`StoreError` for the first value not of its column's SQL type.

        A sweep writes integers into the ``INTEGER`` columns, numbers into the ``REAL``
        ones and text into the ``TEXT`` ones; anything else means the file was edited or
        damaged. Cheap when every column is clean (a dtype test per numeric column).
        """
        import numpy as np
        import pandas as pd

        allowed: dict[str, tuple[type, ...]] = {
            "INTEGER": (int, np.integer),
            "REAL": (int, float, np.integer, np.floating),
            "TEXT": (str,),
        }
        for name, sql in COLUMNS:
            if name in _BOOL_COLUMNS or name not in self._present:
                continue
            column = frame[name]
            kind = sql.split()[0]
            dtype = column.dtype
            if dtype.kind in "iu" and kind != "TEXT":
                continue
            if dtype.kind == "f" and kind == "REAL":
                continue
            if dtype.kind == "f" and kind == "INTEGER":  # clean unless a fraction or inf
                values = column.to_numpy()
                bad = np.flatnonzero(
                    np.isinf(values) | (np.isfinite(values) & (values != np.round(values)))
                )
                first = int(bad[0]) if bad.size else None
            elif (kind == "TEXT" and isinstance(dtype, pd.StringDtype)) or (
                dtype.kind == "O" and bool(column.isna().all())
            ):  # a string column (pandas 3's default for text; only str or NA), or all NULL
                continue
            else:
                ok = allowed[kind]
                first = next(
                    (
                        i
                        for i, v in enumerate(column)
                        if not (v is None or v is pd.NA or (isinstance(v, float) and v != v))
                        and (isinstance(v, bool) or not isinstance(v, ok))
                    ),
                    None,
                )
            if first is not None:
                value = column.iloc[first]
                value = value.item() if isinstance(value, np.generic) else value
                raise self._bad_value(frame["id"].iloc[first], name, value, _WANTED[kind])

    def to_frame(self) -> pd.DataFrame:
        """All rows as a :class:`pandas.DataFrame` (see :func:`load_results`).

        Raises
        ------
        StoreError
            A stored value does not have its column's type (the file was edited or is
            damaged); the message names the episode, the column and the value.
        """
        import pandas as pd

        frame = pd.DataFrame(self.rows(), columns=list(_NAMES))
        self._check_types(frame)
        for key in ("capture_step", "first_violation", "capture_bound"):
            frame[key] = frame[key].astype("Int64")
        for name, sql in COLUMNS:  # numbers, NaN where NULL (an all-NULL column included)
            if sql == "REAL":
                frame[name] = frame[name].astype("float64")
        for key in _BOOL_COLUMNS:
            frame[key] = frame[key].astype("boolean")
        return frame


def load_results(path: str | Path) -> pd.DataFrame:
    """Load a results store as a :class:`pandas.DataFrame`, one row per episode.

    Parameters
    ----------
    path : str or Path
        A store written by a sweep.

    Returns
    -------
    pandas.DataFrame
        The columns of :data:`COLUMNS`, ordered by id; ``capture_step``,
        ``first_violation`` and ``capture_bound`` as nullable integers, the flags as
        nullable booleans, the ``REAL`` columns as ``float64`` with NaN for NULL (the
        timing columns of a batched sweep, which records no controller times, are all NaN).

    Raises
    ------
    StoreError
        ``path`` is not a results store, is damaged (SQLite's ``quick_check`` fails, or a
        value does not have its column's type) or cannot be read.
    """
    with ResultStore(path, readonly=True) as store:
        return store.to_frame()
