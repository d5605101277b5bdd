"""The persistent knowledge database: example movements (M_i, q_i) in one SQLite file.

Teaching fills it with demonstrations, practice (structured-exploration paper, section III-B
"Augmenting the example database") adds the movements reinforcement learning
found, and roll-out collection keeps executed movements for the autoencoder
study of the autoencoder paper. The generalizers read ``queries(task)`` and
``parameters(task)`` from it.

Durability: every ``add`` is one SQLite transaction in write-ahead-log mode.
A writer killed at any instant (SIGKILL) leaves a file that opens and holds
every movement whose ``add`` returned, and nothing of the one in flight;
``synchronous=FULL`` fsyncs the log at every commit, so the same holds after
a power cut on a disk that honours fsync. WAL rather than a
rollback journal because readers (``kinpractice db info`` on a running
practice session) then never block the writer, and the workload is
append-only, which WAL suits. The ``-wal`` file beside the database belongs
to it until the last connection closes (then it is merged back and removed):
copy a database only when no process has it open, or use ``export``.

A small key-value ``state`` table (JSON values) lets long runs resume:
``add(movement, state={"accepted": n})`` commits the movement and the
progress counter in the same transaction, so the two can never disagree.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import sqlite3
import time
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from kinpractice import __version__
from kinpractice.knowledge._movement import SOURCES, Movement, dumps_json
from kinpractice.userjson import one_line, parse_json

FORMAT = "kinpractice-knowledge"
SCHEMA_VERSION = 1
_SQLITE_MAGIC = b"SQLite format 3\x00"

_SCHEMA = """
CREATE TABLE meta (
    key   TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE movements (
    id           INTEGER PRIMARY KEY AUTOINCREMENT,
    task         TEXT NOT NULL,
    source       TEXT NOT NULL,
    query        BLOB NOT NULL,   -- .npy bytes (np.save), read with allow_pickle=False
    query_dim    INTEGER NOT NULL,
    parameters   BLOB NOT NULL,
    n_parameters INTEGER NOT NULL,
    layout       TEXT NOT NULL,   -- JSON, as are measurements and extra
    reward       REAL,
    measurements TEXT NOT NULL,
    seed         TEXT,            -- decimal: numpy seeds may exceed 64-bit integers
    extra        TEXT NOT NULL,
    created      REAL NOT NULL
);
CREATE INDEX movements_by_task ON movements (task, source);
CREATE TABLE trajectories (
    movement_id INTEGER NOT NULL REFERENCES movements (id),
    position    INTEGER NOT NULL,
    name        TEXT NOT NULL,
    array       BLOB NOT NULL,
    PRIMARY KEY (movement_id, name)
);
CREATE TABLE state (
    key   TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
"""

# What opening checks: every table with at least these columns.
_EXPECTED_COLUMNS = {
    "meta": {"key", "value"},
    "movements": {
        "id", "task", "source", "query", "query_dim", "parameters", "n_parameters", "layout",
        "reward", "measurements", "seed", "extra", "created",
    },
    "trajectories": {"movement_id", "position", "name", "array"},
    "state": {"key", "value"},
}

_MOVEMENT_COLUMNS = (
    "id, task, source, query, parameters, layout, reward, measurements, seed, extra, created"
)


class KnowledgeBaseError(ValueError):
    """The file is not a (readable) kinpractice knowledge database; the message says what it is instead."""


def array_to_bytes(array: np.ndarray) -> bytes:
    """``.npy`` bytes of ``array`` (dtype and shape in the header, no pickle)."""
    buffer = io.BytesIO()
    np.save(buffer, np.asarray(array), allow_pickle=False)
    return buffer.getvalue()


def array_from_bytes(blob: bytes, what: str) -> np.ndarray:
    """Inverse of :func:`array_to_bytes`; refuses pickled data and anything but a numeric or bool array."""
    if not isinstance(blob, bytes):
        raise KnowledgeBaseError(f"{what} is a {type(blob).__name__} value; expected .npy bytes (a BLOB)")
    try:
        array = np.load(io.BytesIO(blob), allow_pickle=False)
    except (ValueError, OSError, EOFError, MemoryError) as exc:
        raise KnowledgeBaseError(f"{what} is not a valid .npy array: {one_line(exc)}") from None
    if not isinstance(array, np.ndarray) or array.dtype.kind not in "biufc":
        kind = array.dtype if isinstance(array, np.ndarray) else type(array).__name__
        raise KnowledgeBaseError(f"{what} is an array of dtype {kind}; expected a numeric or bool array")
    return array


def vector_from_bytes(blob: bytes, what: str) -> np.ndarray:
    """A query or parameter vector: .npy bytes of a non-empty 1-D array of finite real numbers, as float64."""
    array = array_from_bytes(blob, what)
    if array.ndim != 1 or array.size == 0:
        raise KnowledgeBaseError(f"{what} has shape {array.shape}; expected a non-empty 1-D array")
    if array.dtype.kind not in "iuf":
        raise KnowledgeBaseError(f"{what} has dtype {array.dtype}; expected real numbers (float64)")
    array = array.astype(np.float64, copy=False)
    if not np.all(np.isfinite(array)):
        raise KnowledgeBaseError(f"{what} holds NaN or infinite values; expected finite numbers")
    return array


def _real_or_none(value: Any, what: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise KnowledgeBaseError(f"{what} is {one_line(repr(value), 80)}; expected a number or NULL")
    if isinstance(value, int) and abs(value) > 2**53:
        raise KnowledgeBaseError(f"{what} is the integer {value}; expected a number a float holds exactly")
    value = float(value)
    if not np.isfinite(value):
        raise KnowledgeBaseError(f"{what} is {value}; expected a finite number or NULL")
    return value


def _text(value: Any, what: str) -> str:
    if not isinstance(value, str):
        raise KnowledgeBaseError(f"{what} is {one_line(repr(value), 80)}; expected text")
    return value


def _json_text(value: Any, what: str, kind: type | None = None) -> Any:
    try:
        data = parse_json(_text(value, what), what)
    except KnowledgeBaseError:
        raise
    except ValueError as exc:
        raise KnowledgeBaseError(str(exc)) from None
    if kind is not None and not isinstance(data, kind):
        raise KnowledgeBaseError(f"{what} is JSON {one_line(value, 60)}; expected a JSON object")
    return data


def _seed_value(value: Any, what: str) -> int | None:
    # Seeds are stored as decimal text (numpy seeds may exceed 64 bits); an INTEGER is accepted too.
    if value is None:
        return None
    if isinstance(value, int) and not isinstance(value, bool):
        return value
    if isinstance(value, str) and value.strip().lstrip("-").isdigit() and len(value) <= 100:
        return int(value)
    raise KnowledgeBaseError(f"{what} is {one_line(repr(value), 80)}; expected a decimal integer or NULL")


def _float_text(value: Any) -> Any:
    """A number stored as text (the meta table's 'created') as a float; other values unchanged, to be refused."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def _describe_foreign_bytes(head: bytes) -> str:
    if head.startswith(b"PK\x03\x04"):
        return "a zip/npz archive"
    if head.startswith(b"\x93NUMPY"):
        return "a numpy .npy file"
    if head[:1] in (b"{", b"["):
        return "a JSON or text file"
    try:
        head.decode("utf-8")
        return "a text file"
    except UnicodeDecodeError:
        return f"a binary file starting with {head[:16]!r}"


def _truncation_note(path: Path) -> str:
    """`` (truncated: ...)`` when the file is shorter than its SQLite header says, else ``""``.

    The header (sqlite.org/fileformat.html, section 1.3) holds the page size
    at offset 16 and the page count at offset 28; the count is valid when the
    change counter at offset 24 equals the version-valid-for number at 92.
    """
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            head = fh.read(100)
    except OSError:
        return ""
    if len(head) < 100:
        return ""
    page_size = int.from_bytes(head[16:18], "big")
    page_size = 65536 if page_size == 1 else page_size
    pages = int.from_bytes(head[28:32], "big")
    if head[24:28] != head[92:96] or pages == 0:
        return ""
    expected = pages * page_size
    if size < expected:
        return f" (truncated: the file is {size} bytes, its header says {pages} pages of {page_size} bytes = {expected})"
    return ""


class KnowledgeBase:
    """The knowledge database in one SQLite file.

    Parameters
    ----------
    path : str or Path
        The database file.
    create : bool
        Create the file (and its schema) when it does not exist, is empty,
        or is an SQLite file without any table. Without it a missing file
        raises FileNotFoundError.
    readonly : bool
        Open for reading only (``kinpractice db info``); writes raise ValueError.
    verify : bool
        Run SQLite's ``quick_check`` on opening, so a truncated or damaged
        file is reported at once rather than at the first read of a damaged
        page. Costs one pass over the file.
    timeout : float
        Seconds to wait for another process's write lock.

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist and ``create`` is false.
    KnowledgeBaseError
        The file is not SQLite, is SQLite of another application, has a newer
        schema version, lacks tables/columns, or is damaged.

    Examples
    --------
    >>> with KnowledgeBase("pouring.db", create=True) as kb:           # doctest: +SKIP
    ...     i = kb.add(Movement("pouring", [0.4, 0.1], w, layout={"kind": "dmp"}),
    ...                state={"demonstrations_done": 1})
    ...     Q, W = kb.queries("pouring"), kb.parameters("pouring")
    """

    def __init__(
        self,
        path: str | os.PathLike,
        create: bool = False,
        *,
        readonly: bool = False,
        verify: bool = True,
        timeout: float = 30.0,
    ) -> None:
        self.path = Path(path)
        self.readonly = bool(readonly)
        if create and readonly:
            raise ValueError("KnowledgeBase: create=True and readonly=True exclude each other")
        if self.path.is_dir():
            raise KnowledgeBaseError(
                f"{self.path} is a directory, not a knowledge database file "
                "(an export directory is read back with import_database or kinpractice db import)"
            )
        exists = self.path.exists()
        if not exists and not create:
            raise FileNotFoundError(f"knowledge database {self.path} does not exist")
        size = self.path.stat().st_size if exists else 0
        if exists and size == 0 and not create:
            raise KnowledgeBaseError(f"{self.path} is an empty file, not a kinpractice knowledge database")
        if size > 0:
            with open(self.path, "rb") as fh:
                head = fh.read(100)
            if not head.startswith(_SQLITE_MAGIC):
                raise KnowledgeBaseError(
                    f"{self.path} is not a kinpractice knowledge database: it is not an SQLite file at all "
                    f"(it looks like {_describe_foreign_bytes(head)}; an SQLite file starts with {_SQLITE_MAGIC!r})"
                )
            if len(head) < 100:
                raise KnowledgeBaseError(
                    f"{self.path} is truncated: {size} bytes, shorter than the 100-byte SQLite header"
                )
        if not exists and not self.path.parent.is_dir():
            raise FileNotFoundError(f"cannot create {self.path}: directory {self.path.parent} does not exist")
        # A read-only connection to a WAL database creates the -wal and -shm files when they are missing
        # but, unlike a writer, cannot remove them when it closes: close() does that for files it caused.
        self._journal_files = [Path(f"{self.path}-wal"), Path(f"{self.path}-shm")]
        self._left_journal = readonly and not any(f.exists() for f in self._journal_files)
        try:
            if readonly:
                uri = f"{self.path.resolve().as_uri()}?mode=ro"
                self._conn = sqlite3.connect(uri, uri=True, timeout=timeout, isolation_level=None)
            else:
                self._conn = sqlite3.connect(self.path, timeout=timeout, isolation_level=None)
        except sqlite3.Error as exc:
            raise KnowledgeBaseError(f"cannot open {self.path}: {exc}") from None
        try:
            deadline = time.monotonic() + timeout
            while True:
                try:
                    self._prepare(create, verify)
                    break
                except sqlite3.OperationalError as exc:
                    # Switching a new file to WAL needs an exclusive lock, and SQLite returns
                    # "locked" at once, without waiting, where waiting could deadlock: parallel
                    # workers opening one new file retry here instead.
                    if "locked" not in str(exc) or time.monotonic() > deadline:
                        raise
                    if self._conn.in_transaction:
                        self._conn.execute("ROLLBACK")
                    time.sleep(0.02)
        except sqlite3.DatabaseError as exc:
            self.close()
            raise KnowledgeBaseError(
                f"{self.path} is a damaged or unreadable SQLite file ({exc}){_truncation_note(self.path)}; "
                "expected a kinpractice knowledge database"
            ) from None
        except BaseException:
            self.close()
            raise

    # -- opening ---------------------------------------------------------------------------

    def _prepare(self, create: bool, verify: bool) -> None:
        # A file without any table is new: empty, or being created by a parallel writer that
        # has not committed its schema yet (_create_schema re-checks under the write lock).
        blank = self._conn.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()[0] == 0
        if not (create and blank and self._create_schema()):
            self._check_schema(verify)
        if not self.readonly:
            # Durability of every commit (see module docstring); WAL mode is stored in the
            # file, synchronous is per connection.
            self._conn.execute("PRAGMA journal_mode=WAL")
            self._conn.execute("PRAGMA synchronous=FULL")

    def _create_schema(self) -> bool:
        """Create the tables in an empty file; False when another process did so first."""
        self._conn.execute("PRAGMA journal_mode=WAL")
        with self._transaction():
            # Checked under the write lock: parallel workers may all open a new file with create=True.
            if self._conn.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()[0]:
                return False
            for statement in _SCHEMA.split(";"):
                if statement.strip():
                    self._conn.execute(statement)
            self._conn.executemany(
                "INSERT INTO meta (key, value) VALUES (?, ?)",
                [
                    ("format", FORMAT),
                    ("schema_version", str(SCHEMA_VERSION)),
                    ("created", repr(time.time())),
                    ("created_by", f"kinpractice {__version__}"),
                ],
            )
        self.meta = dict(self._conn.execute("SELECT key, value FROM meta").fetchall())
        return True

    def _check_schema(self, verify: bool) -> None:
        tables = {
            row[0] for row in self._conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
        }
        if "meta" not in tables:
            listed = ", ".join(sorted(tables)) or "none"
            raise KnowledgeBaseError(
                f"{self.path} is an SQLite database of another application, not a kinpractice knowledge "
                f"database: it has no 'meta' table (its tables: {listed}; expected meta, movements, "
                "trajectories, state)"
            )
        rows = self._conn.execute("SELECT key, value FROM meta").fetchall()
        meta = dict(rows)
        if meta.get("format") != FORMAT:
            raise KnowledgeBaseError(
                f"{self.path} is an SQLite database of another application: its meta table says "
                f"format={meta.get('format')!r}, expected {FORMAT!r}"
            )
        try:
            version = int(meta.get("schema_version", ""))
        except ValueError:
            raise KnowledgeBaseError(
                f"{self.path} has an unreadable schema_version {meta.get('schema_version')!r} in its meta "
                f"table; expected the integer {SCHEMA_VERSION}"
            ) from None
        if version > SCHEMA_VERSION:
            raise KnowledgeBaseError(
                f"{self.path} has knowledge schema version {version}, written by a newer kinpractice; "
                f"this kinpractice {__version__} reads schema version {SCHEMA_VERSION} (upgrade kinpractice)"
            )
        if version < 1:
            raise KnowledgeBaseError(
                f"{self.path} has knowledge schema version {version}; expected {SCHEMA_VERSION}"
            )
        for table, expected in _EXPECTED_COLUMNS.items():
            if table not in tables:
                raise KnowledgeBaseError(
                    f"{self.path} is a damaged knowledge database: table {table!r} is missing"
                )
            columns = {row[1] for row in self._conn.execute(f"PRAGMA table_info({table})")}
            missing = expected - columns
            if missing:
                raise KnowledgeBaseError(
                    f"{self.path} is a damaged knowledge database: table {table!r} lacks the columns "
                    f"{', '.join(sorted(missing))}"
                )
        for key, value in rows:
            _text(key, f"{self.path}: a meta key")
            _text(value, f"{self.path}: meta entry {key!r}")
        if "created" in meta:
            _real_or_none(_float_text(meta["created"]), f"{self.path}: meta entry 'created'")
        self.meta = meta
        if verify:
            problems = [one_line(row[0]) for row in self._conn.execute("PRAGMA quick_check(100)")]
            if problems != ["ok"]:
                more = f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""
                first = problems[0].replace("*** in database main *** ", "")
                raise KnowledgeBaseError(
                    f"{self.path} is a corrupt SQLite file{_truncation_note(self.path)}: "
                    f"SQLite's check reports {first}{more}; expected an intact kinpractice knowledge database"
                )

    # -- plumbing --------------------------------------------------------------------------

    @contextlib.contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        """One write transaction: committed when the block ends, rolled back when it raises."""
        try:
            # IMMEDIATE takes the write lock now, so a second writer waits here (up to
            # ``timeout``) instead of failing halfway through a movement.
            self._conn.execute("BEGIN IMMEDIATE")
        except sqlite3.OperationalError as exc:
            raise KnowledgeBaseError(
                f"cannot write to {self.path}: {exc} (another process may hold its write lock)"
            ) from None
        try:
            yield self._conn
            self._conn.execute("COMMIT")
        except BaseException as exc:
            if self._conn.in_transaction:  # SQLite rolls back by itself on some errors (disk full)
                self._conn.execute("ROLLBACK")
            if isinstance(exc, sqlite3.DatabaseError):
                raise KnowledgeBaseError(f"writing to {self.path} failed, nothing was stored: {exc}") from None
            raise

    def _writable(self) -> None:
        if self.readonly:
            raise ValueError(f"{self.path} was opened read-only; open it without readonly=True to write")
        if self._conn is None:
            raise ValueError(f"knowledge database {self.path} is closed")
        if self._conn.in_transaction:
            raise ValueError(f"cannot write to {self.path} inside snapshot(), which is for reading only")

    def _query(self, sql: str, params: tuple = ()) -> list[tuple]:
        if self._conn is None:
            raise ValueError(f"knowledge database {self.path} is closed")
        try:
            return self._conn.execute(sql, params).fetchall()
        except sqlite3.DatabaseError as exc:
            raise KnowledgeBaseError(f"reading {self.path} failed: {exc}{_truncation_note(self.path)}") from None

    def close(self) -> None:
        """Close the connection (the last one to close merges the ``-wal`` file into the database).

        A read-only KnowledgeBase that found no ``-wal``/``-shm`` files on opening
        leaves none behind: it lets SQLite remove the ones its reading created
        (they stay while another process has the database open).
        """
        if self._conn is not None:
            self._conn.close()
            self._conn = None  # type: ignore[assignment]
            if self._left_journal:
                self._remove_journal_files()

    def _remove_journal_files(self) -> None:
        if not any(f.exists() for f in self._journal_files):
            return
        # The last read-write connection to close deletes both files, after merging the log into the
        # database; this one writes nothing itself, so a log it finds empty leaves the database file
        # untouched, and one that a writer filled meanwhile is merged as any later opening would.
        try:
            conn = sqlite3.connect(self.path, timeout=0, isolation_level=None)
        except sqlite3.Error:
            return
        try:
            conn.execute("SELECT 1 FROM sqlite_master LIMIT 1").fetchall()
        except sqlite3.Error:
            pass
        finally:
            conn.close()

    def __enter__(self) -> "KnowledgeBase":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"KnowledgeBase({str(self.path)!r})"

    @property
    def schema_version(self) -> int:
        return int(self.meta["schema_version"])

    # -- writing ---------------------------------------------------------------------------

    def _insert(self, movement: Movement, *, keep_id: bool = False) -> int:
        movement.validate()
        rows = self._conn.execute(
            "SELECT query_dim FROM movements WHERE task = ? LIMIT 1", (movement.task,)
        ).fetchall()
        if rows and rows[0][0] != movement.query_dim:
            raise ValueError(
                f"query of a {movement.task!r} movement has {movement.query_dim} values, but the "
                f"{movement.task!r} movements already in {self.path} have {rows[0][0]}"
            )
        created = time.time() if movement.created is None else movement.created
        values = (
            movement.task,
            movement.source,
            array_to_bytes(movement.query),
            movement.query_dim,
            array_to_bytes(movement.parameters),
            int(movement.parameters.shape[0]),
            dumps_json(movement.layout, "Movement.layout"),
            movement.reward,
            json.dumps(movement.measurements, allow_nan=False),
            None if movement.seed is None else str(movement.seed),
            dumps_json(movement.extra, "Movement.extra"),
            created,
        )
        columns = "task, source, query, query_dim, parameters, n_parameters, layout, reward, measurements, seed, extra, created"
        if keep_id:
            if movement.id is None:
                raise ValueError("keeping ids needs movements that have one")
            if self._conn.execute("SELECT 1 FROM movements WHERE id = ?", (movement.id,)).fetchall():
                raise ValueError(f"movement id {movement.id} is already in {self.path}")
            cursor = self._conn.execute(
                f"INSERT INTO movements (id, {columns}) VALUES (?{', ?' * len(values)})",
                (movement.id, *values),
            )
        else:
            cursor = self._conn.execute(
                f"INSERT INTO movements ({columns}) VALUES (?{', ?' * (len(values) - 1)})", values
            )
        movement_id = int(cursor.lastrowid)
        self._conn.executemany(
            "INSERT INTO trajectories (movement_id, position, name, array) VALUES (?, ?, ?, ?)",
            [
                (movement_id, position, name, array_to_bytes(array))
                for position, (name, array) in enumerate(movement.trajectory.items())
            ],
        )
        return movement_id

    def _write_state(self, state: Mapping[str, Any]) -> None:
        if not isinstance(state, Mapping):
            raise ValueError(f"state must be a mapping of str -> JSON value, got {type(state).__name__}")
        for key, value in state.items():
            if not isinstance(key, str) or not key:
                raise ValueError(f"state keys must be non-empty str, got {key!r}")
            self._conn.execute(
                "INSERT INTO state (key, value) VALUES (?, ?) ON CONFLICT (key) DO UPDATE SET value = excluded.value",
                (key, dumps_json(value, f"state[{key!r}]")),
            )

    def add(self, movement: Movement, state: Mapping[str, Any] | None = None) -> int:
        """Store ``movement`` (and optionally update ``state``) in one committed transaction.

        ``movement.id`` is ignored (the database assigns a new one, returned);
        ``movement.created`` is kept when set, else the current unix time.
        The query must have as many values as earlier movements of the same
        task. When this returns, the movement survives any crash of the process.
        """
        self._writable()
        with self._transaction():
            movement_id = self._insert(movement)
            if state:
                self._write_state(state)
        return movement_id

    def add_many(self, movements: Iterable[Movement], state: Mapping[str, Any] | None = None) -> list[int]:
        """Store all ``movements`` (and ``state``) as one atomic batch: all of them or none.

        The iterable is consumed inside the transaction; if it raises, or a
        movement is invalid, or the process dies before the end, nothing of
        the batch is stored.
        """
        self._writable()
        with self._transaction():
            ids = [self._insert(movement) for movement in movements]
            if state:
                self._write_state(state)
        return ids

    def set_state(self, key: str, value: Any) -> None:
        """Commit ``state[key] = value`` (JSON data)."""
        self._writable()
        with self._transaction():
            self._write_state({key: value})

    def update_state(self, state: Mapping[str, Any]) -> None:
        """Commit several state entries in one transaction."""
        self._writable()
        with self._transaction():
            self._write_state(state)

    # -- reading ---------------------------------------------------------------------------

    def _state_value(self, key: Any, value: Any) -> Any:
        return _json_text(value, f"{self.path}: state entry {one_line(repr(key), 80)}")

    def get_state(self, key: str, default: Any = None) -> Any:
        rows = self._query("SELECT value FROM state WHERE key = ?", (key,))
        return self._state_value(key, rows[0][0]) if rows else default

    def state(self) -> dict[str, Any]:
        """Every state entry, keys sorted."""
        out = {}
        for key, value in self._query("SELECT key, value FROM state ORDER BY key"):
            out[_text(key, f"{self.path}: a state key")] = self._state_value(key, value)
        return out

    def _where(self, task: str | None, source: str | None) -> tuple[str, tuple]:
        if source is not None and source not in SOURCES:
            raise ValueError(f"source must be one of {', '.join(SOURCES)}; got {source!r}")
        clauses, params = [], []
        if task is not None:
            clauses.append("task = ?")
            params.append(task)
        if source is not None:
            clauses.append("source = ?")
            params.append(source)
        return (" WHERE " + " AND ".join(clauses)) if clauses else "", tuple(params)

    def _movement_from_row(self, row: tuple, with_trajectory: bool) -> Movement:
        # The one place a stored movement is read back: every column is checked here, so a hand-made or
        # damaged row is refused with the column it is in rather than failing later in numpy or json.
        movement_id, task, source, query, parameters, layout, reward, measurements, seed, extra, created = row
        what = f"movement {movement_id} in {self.path}"
        trajectory: dict[str, np.ndarray] = {}
        if with_trajectory:
            for name, blob in self._query(
                "SELECT name, array FROM trajectories WHERE movement_id = ? ORDER BY position", (movement_id,)
            ):
                name = _text(name, f"{what}: a trajectory name")
                trajectory[name] = array_from_bytes(blob, f"{what}: trajectory array {name!r}")
        created = _real_or_none(created, f"{what}: column created")
        if created is None:
            raise KnowledgeBaseError(f"{what}: column created is NULL; expected a unix time in seconds")
        try:
            return Movement(
                task=_text(task, f"{what}: column task"),
                query=vector_from_bytes(query, f"{what}: column query"),
                parameters=vector_from_bytes(parameters, f"{what}: column parameters"),
                layout=_json_text(layout, f"{what}: column layout", dict),
                trajectory=trajectory,
                source=_text(source, f"{what}: column source"),
                reward=_real_or_none(reward, f"{what}: column reward"),
                measurements=_json_text(measurements, f"{what}: column measurements", dict),
                seed=_seed_value(seed, f"{what}: column seed"),
                extra=_json_text(extra, f"{what}: column extra", dict),
                created=created,
                id=movement_id,
            )
        except KnowledgeBaseError:
            raise
        except (ValueError, TypeError) as exc:
            raise KnowledgeBaseError(f"{what} is damaged: {one_line(exc)}") from None

    def get(self, movement_id: int, *, with_trajectory: bool = True) -> Movement:
        """The movement with this id; KeyError when there is none."""
        rows = self._query(f"SELECT {_MOVEMENT_COLUMNS} FROM movements WHERE id = ?", (int(movement_id),))
        if not rows:
            raise KeyError(f"no movement with id {movement_id} in {self.path}")
        return self._movement_from_row(rows[0], with_trajectory)

    def movements(
        self, task: str | None = None, source: str | None = None, *, with_trajectory: bool = True
    ) -> list[Movement]:
        """Movements (optionally of one task and/or source) in the order they were added.

        ``with_trajectory=False`` skips the raw recordings (``trajectory == {}``),
        which are most of the bytes.
        """
        where, params = self._where(task, source)
        rows = self._query(f"SELECT {_MOVEMENT_COLUMNS} FROM movements{where} ORDER BY id", params)
        return [self._movement_from_row(row, with_trajectory) for row in rows]

    def ids(self, task: str | None = None, source: str | None = None) -> list[int]:
        where, params = self._where(task, source)
        return [row[0] for row in self._query(f"SELECT id FROM movements{where} ORDER BY id", params)]

    def __len__(self) -> int:
        return self.count()

    def __contains__(self, movement_id: object) -> bool:
        if not isinstance(movement_id, (int, np.integer)):
            return False
        return bool(self._query("SELECT 1 FROM movements WHERE id = ?", (int(movement_id),)))

    def count(self, task: str | None = None, source: str | None = None) -> int:
        where, params = self._where(task, source)
        return int(self._query(f"SELECT COUNT(*) FROM movements{where}", params)[0][0])

    def tasks(self) -> list[str]:
        return [_text(row[0], f"{self.path}: column task of a movement")
                for row in self._query("SELECT DISTINCT task FROM movements ORDER BY task")]

    def _stacked(self, columns: tuple[str, ...], task: str, source: str | None) -> tuple[np.ndarray, list[np.ndarray]]:
        # One SELECT for all columns: rows stay aligned even while another process appends.
        where, params = self._where(task, source)
        rows = self._query(f"SELECT id, {', '.join(columns)} FROM movements{where} ORDER BY id", params)
        if not rows:
            present = ", ".join(self.tasks()) or "none"
            raise ValueError(
                f"no {source + ' ' if source else ''}movements of task {task!r} in {self.path} "
                f"(tasks present: {present})"
            )
        ids = np.array([row[0] for row in rows], dtype=np.int64)
        stacked = []
        for j, column in enumerate(columns, start=1):
            arrays = [vector_from_bytes(row[j], f"movement {row[0]} in {self.path}: column {column}") for row in rows]
            if len({a.shape[0] for a in arrays}) > 1:
                by_length: dict[int, list[int]] = {}
                for i, a in zip(ids.tolist(), arrays):
                    by_length.setdefault(a.shape[0], []).append(i)
                detail = "; ".join(f"{n} values: ids {i[:5]}" for n, i in sorted(by_length.items()))
                raise ValueError(
                    f"the {task!r} movements in {self.path} have {column} vectors of different lengths "
                    f"({detail}); filter by source or keep one primitive layout per task"
                )
            stacked.append(np.stack(arrays))
        return ids, stacked

    def queries(self, task: str, source: str | None = None) -> np.ndarray:
        """Query points q_i of ``task``, shape (S, m), in id order."""
        return self._stacked(("query",), task, source)[1][0]

    def parameters(self, task: str, source: str | None = None) -> np.ndarray:
        """Parameter vectors of ``task``, shape (S, P), in id order."""
        return self._stacked(("parameters",), task, source)[1][0]

    def training_set(self, task: str, source: str | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(ids (S,), queries (S, m), parameters (S, P))`` of ``task`` read in one statement.

        What a generalizer fits (structured-exploration paper eq. 1: q_i -> M_i). Unlike separate
        ``queries`` and ``parameters`` calls, the rows always belong together,
        even while another process is adding movements.
        """
        ids, (queries, parameters) = self._stacked(("query", "parameters"), task, source)
        return ids, queries, parameters

    @contextlib.contextmanager
    def snapshot(self) -> Iterator["KnowledgeBase"]:
        """Reads inside the ``with`` block all see one state of the file.

        Movements that other processes commit meanwhile appear only after the
        block. For reading only: ``add`` inside a snapshot raises ValueError.
        """
        if self._conn is None:
            raise ValueError(f"knowledge database {self.path} is closed")
        if self._conn.in_transaction:  # nested: the outer snapshot already holds one state
            yield self
            return
        self._conn.execute("BEGIN")
        try:
            yield self
        finally:
            self._conn.execute("COMMIT")

    def summary(self) -> dict[str, Any]:
        """Plain-JSON overview: schema, counts per task and source, query ranges, rewards, state keys."""
        with self.snapshot():
            return self._summary()

    def _summary(self) -> dict[str, Any]:
        tasks = {}
        for task in self.tasks():
            # Through the checked reader, so a damaged row is reported as such, not as a numpy error.
            movements = self.movements(task, with_trajectory=False)
            queries = self.queries(task)
            by_source: dict[str, int] = {}
            for m in movements:
                by_source[m.source] = by_source.get(m.source, 0) + 1
            n_parameters = sorted({int(m.parameters.shape[0]) for m in movements})
            rewards = np.array([m.reward for m in movements if m.reward is not None], dtype=float)
            tasks[task] = {
                "movements": int(queries.shape[0]),
                "by_source": dict(sorted(by_source.items())),
                "query_dim": int(queries.shape[1]),
                "query_min": queries.min(axis=0).tolist(),
                "query_max": queries.max(axis=0).tolist(),
                "n_parameters": n_parameters,
                "rewards": (
                    {
                        "count": int(rewards.size),
                        "mean": float(rewards.mean()),
                        "min": float(rewards.min()),
                        "max": float(rewards.max()),
                    }
                    if rewards.size
                    else {"count": 0}
                ),
            }
        return {
            "path": str(self.path),
            "format": self.meta.get("format", FORMAT),
            "schema_version": self.schema_version,
            "created": _real_or_none(_float_text(self.meta.get("created")), f"{self.path}: meta entry 'created'"),
            "created_by": self.meta.get("created_by"),
            "movements": self.count(),
            "tasks": tasks,
            "state_keys": sorted(self.state()),
        }
