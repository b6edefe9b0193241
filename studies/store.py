"""The results store: one SQLite file per study output folder.

``results.sqlite`` holds one row per finished (grid point, replicate), each
written in its own transaction as it arrives, keyed by (study, point key,
replicate, parameter hash). The database runs in WAL mode, so a process killed
at any moment (SIGKILL included) leaves every committed row intact and no torn
row; the parent process of a sweep is its only writer (the lock file
``results.sqlite.lock``, created with ``O_CREAT | O_EXCL`` and holding the
writer's pid and host, guards that on every platform; a lock whose process is
gone is stale and taken over). Optional arrays returned by a study are stored
in the same row as a compressed ``.npz`` BLOB.

A file in place of ``results.sqlite`` is inspected read-only before anything
is written: a folder, a file that is not SQLite, a damaged database or another
program's SQLite file is refused with one line and left exactly as it was.
Exported tables are written to a unique temporary file in the same folder and
renamed over the target, so concurrent writers never see a torn file.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import socket
import sqlite3
import tempfile
import time
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np
import pandas as pd

from sensorplan.models.errors import InputError

FILENAME = "results.sqlite"
RESERVED = ("study", "point_key", "replicate", "seed", "param_hash", "status", "error", "elapsed_s")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS rows (
    study TEXT NOT NULL,
    point_key TEXT NOT NULL,
    replicate INTEGER NOT NULL,
    param_hash TEXT NOT NULL,
    seed INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    metrics TEXT NOT NULL,
    error TEXT,
    traceback TEXT,
    arrays BLOB,
    elapsed_s REAL,
    finished_at REAL NOT NULL,
    PRIMARY KEY (study, point_key, replicate, param_hash)
);
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    study TEXT NOT NULL,
    plan TEXT NOT NULL,
    started_at REAL NOT NULL,
    wall_time_s REAL
);
"""


def encode_arrays(arrays: Mapping[str, np.ndarray] | None) -> bytes | None:
    if not arrays:
        return None
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **{k: np.asarray(v) for k, v in arrays.items()})
    return buffer.getvalue()


def decode_arrays(blob: bytes | None) -> dict:
    if blob is None:
        return {}
    with np.load(io.BytesIO(blob), allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


class Store:
    """Read/write access to ``DIR/results.sqlite``.

    Parameters
    ----------
    directory : path
        The study's output folder (must exist).
    writer : bool
        Take the exclusive writer lock (a sweep); readers (reports) do not.
    """

    def __init__(self, directory, writer: bool = False):
        self.path = Path(directory) / FILENAME
        inspect(self.path)
        self._lock = WriterLock(self.path.with_name(FILENAME + ".lock")) if writer else None
        try:
            if not writer and _read_only(self.path):
                self.conn = _connect_read_only(self.path)
            else:
                self.conn = sqlite3.connect(self.path, timeout=30, isolation_level=None)
                self.conn.execute("PRAGMA journal_mode=WAL")
                self.conn.execute("PRAGMA synchronous=NORMAL")
                self.conn.executescript(_SCHEMA)
        except sqlite3.Error as exc:
            if self._lock is not None:
                self._lock.release()
            raise InputError("--out", f"cannot open the results store {self.path}: {exc}; the rows it holds "
                                      "are intact: fix that and rerun to resume") from None

    def close(self) -> None:
        self.conn.close()
        if self._lock is not None:
            self._lock.release()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------ writing

    def put(self, task, record: Mapping) -> None:
        """Write one finished row in its own transaction (replacing a failed one)."""
        with self.conn:
            self.conn.execute("BEGIN IMMEDIATE")
            self.conn.execute(
                "INSERT OR REPLACE INTO rows VALUES (?,?,?,?,?,?,?,?,?,?,?,?)",
                (record["study"], task.point_key, task.replicate, task.param_hash, task.seed,
                 record["status"], json.dumps(record.get("metrics", {})), record.get("error"),
                 record.get("traceback"), record.get("arrays"), record.get("elapsed_s"), time.time()))
            self.conn.execute("COMMIT")

    def clear(self, study: str) -> None:
        with self.conn:
            self.conn.execute("BEGIN IMMEDIATE")
            self.conn.execute("DELETE FROM rows WHERE study = ?", (study,))
            self.conn.execute("COMMIT")

    def start_run(self, study: str, plan: Mapping) -> int:
        cursor = self.conn.execute("INSERT INTO runs (study, plan, started_at) VALUES (?,?,?)",
                                   (study, json.dumps(plan), time.time()))
        return cursor.lastrowid

    def finish_run(self, run_id: int, wall_time_s: float) -> None:
        self.conn.execute("UPDATE runs SET wall_time_s = ? WHERE id = ?", (wall_time_s, run_id))

    # ------------------------------------------------------------ reading

    def studies(self) -> list[str]:
        return [r[0] for r in self.conn.execute("SELECT DISTINCT study FROM runs")]

    def last_plan(self, study: str) -> tuple[dict, float | None] | None:
        row = self.conn.execute("SELECT plan, wall_time_s FROM runs WHERE study = ? ORDER BY id DESC LIMIT 1",
                                (study,)).fetchone()
        return (json.loads(row[0]), row[1]) if row else None

    def statuses(self, study: str) -> dict[str, str]:
        """param_hash -> status of every stored row of ``study``."""
        return dict(self.conn.execute("SELECT param_hash, status FROM rows WHERE study = ?", (study,)))

    def rows(self, study: str, hashes: Iterable[str] | None = None) -> list[dict]:
        query = ("SELECT point_key, replicate, param_hash, seed, status, metrics, error, traceback, elapsed_s "
                 "FROM rows WHERE study = ?")
        wanted = None if hashes is None else set(hashes)
        out = []
        for key, rep, phash, seed, status, metrics, error, trace, elapsed in self.conn.execute(query, (study,)):
            if wanted is None or phash in wanted:
                out.append(dict(point_key=key, replicate=rep, param_hash=phash, seed=seed, status=status,
                                metrics=json.loads(metrics), error=error, traceback=trace,
                                elapsed_s=elapsed))
        return out

    def arrays(self, param_hash: str) -> dict:
        row = self.conn.execute("SELECT arrays FROM rows WHERE param_hash = ?", (param_hash,)).fetchone()
        return decode_arrays(row[0]) if row else {}


_TABLES = {"rows": ("study", "point_key", "replicate", "param_hash", "seed", "status", "metrics", "error",
                     "traceback", "arrays", "elapsed_s", "finished_at"),
           "runs": ("id", "study", "plan", "started_at", "wall_time_s")}
_MAGIC = b"SQLite format 3\x00"


def inspect(path) -> list[str]:
    """Check, read-only, that ``path`` is absent or a sensorplan store; return the studies it holds.

    Raises :class:`InputError` (field ``--out``) for a folder in its place, a
    file that is not SQLite, a damaged database or another program's tables;
    such a file is never modified.
    """
    path = Path(path)
    if not os.path.lexists(path):
        return []
    if path.is_dir():
        raise InputError("--out", f"{path} is a folder, not a results store; move it away or choose another --out")
    try:
        with open(path, "rb") as handle:
            head = handle.read(len(_MAGIC))
    except OSError as exc:
        raise InputError("--out", f"cannot read {path}: {exc.strerror or exc}") from None
    if not head:
        return []  # an empty file is an empty database
    if head != _MAGIC:
        raise InputError("--out", f"{path} is not a sensorplan results store (not an SQLite file); "
                                  "move it away or choose another --out")
    try:
        conn = _connect_read_only(path)
        try:
            columns = {name: tuple(c[1] for c in conn.execute(f"PRAGMA table_info('{name}')"))
                       for (name,) in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            ours = {k: v for k, v in columns.items() if k != "sqlite_sequence"}
            if any(_TABLES.get(k) != v for k, v in ours.items()):
                names = ", ".join(sorted(ours)) or "none"
                raise InputError("--out", f"{path} is an SQLite file of another program (tables: {names}); "
                                          "it was left untouched: choose another --out")
            if "runs" not in ours:
                return []
            return [r[0] for r in conn.execute("SELECT DISTINCT study FROM runs")]
        finally:
            conn.close()
    except sqlite3.DatabaseError as exc:
        raise InputError("--out", f"{path} is damaged ({exc}); move it away or choose another --out") from None


def count_rows(path) -> int:
    """Rows stored in the store file ``path``, read without writing anything."""
    path = Path(path)
    inspect(path)
    conn = _connect_read_only(path)
    try:
        has_rows = conn.execute("SELECT 1 FROM sqlite_master WHERE name = 'rows'").fetchone()
        return int(conn.execute("SELECT COUNT(*) FROM rows").fetchone()[0]) if has_rows else 0
    finally:
        conn.close()


def _connect_read_only(path: Path) -> sqlite3.Connection:
    from urllib.parse import quote

    uri = f"file:{quote(str(path.resolve()))}?mode=ro"
    if _read_only(path) or not path.with_name(path.name + "-wal").exists():
        # no write-ahead log: the file is the whole database, read it without creating -shm/-wal files
        uri += "&immutable=1"
    return sqlite3.connect(uri, uri=True, timeout=30)


def _read_only(path: Path) -> bool:
    return not os.access(path.parent, os.W_OK)


class WriterLock:
    """An exclusive, portable writer lock: the file ``path`` created with ``O_CREAT | O_EXCL``.

    It holds ``pid host time``. A lock of a process that no longer runs on this
    host is stale and taken over; a live one is refused with one line.
    """

    def __init__(self, path):
        self.path = Path(path)
        self.token = f"{os.getpid()} {socket.gethostname()} {time.time():.3f}\n"
        for _attempt in range(3):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                self._take_over_if_stale()
                continue
            except OSError as exc:
                raise InputError("--out", f"cannot create the lock {self.path}: {exc.strerror or exc}") from None
            try:
                os.write(fd, self.token.encode())
            finally:
                os.close(fd)
            return
        raise InputError("--out", f"cannot take the lock {self.path}: other sweeps keep taking it")

    def _take_over_if_stale(self) -> None:
        if self.path.is_dir():
            raise InputError("--out", f"{self.path} is a folder where the writer lock belongs; remove it")
        try:
            text = self.path.read_text(errors="replace")
            age = time.time() - self.path.stat().st_mtime
        except FileNotFoundError:
            return  # released meanwhile: try again
        except OSError as exc:
            raise InputError("--out", f"cannot read the lock {self.path}: {exc.strerror or exc}") from None
        owner = text.split()
        if len(owner) >= 2 and owner[0].isdigit():
            pid, host = int(owner[0]), owner[1]
            if host != socket.gethostname():
                raise InputError("--out", f"a sweep on host {host} (pid {pid}) holds {self.path}; "
                                          "remove the file if that sweep is no longer running")
            if _process_exists(pid) and pid != os.getpid():
                raise InputError("--out", f"another sweep (pid {pid}) is writing to {self.path.parent}; "
                                          "wait for it to finish or choose another --out")
        elif age < 10.0:  # just created, its owner is writing its pid
            raise InputError("--out", f"another sweep is starting in {self.path.parent}; "
                                      "wait for it to finish or choose another --out")
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass
        except OSError as exc:
            raise InputError("--out", f"cannot remove the stale lock {self.path}: {exc.strerror or exc}") from None

    def release(self) -> None:
        try:
            if self.path.read_text() == self.token:
                self.path.unlink()
        except OSError:
            pass


def _process_exists(pid: int) -> bool:
    import psutil  # a dependency of dask.distributed; portable, unlike os.kill(pid, 0)

    return psutil.pid_exists(pid)


def atomic_write(target, write) -> Path:
    """Call ``write(temporary_path)``, then rename the file over ``target``.

    The temporary name is unique to this writer (``tempfile.mkstemp`` in the
    target's folder), so concurrent writers cannot collide; the file is fsynced
    before the rename and removed if anything fails.
    """
    target = Path(target)
    fd, name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    os.close(fd)
    try:
        os.chmod(name, 0o666 & ~_umask())  # mkstemp's 0600 would hide the tables from the group
        write(name)
        with open(name, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(name, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(name)
        raise
    return target


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def load_arrays(directory, param_hash: str) -> dict:
    """The arrays a study returned for one row (``param_hash`` column of the table)."""
    with Store(directory) as store:
        return store.arrays(param_hash)


def table(study: str, tasks, rows: list[dict]) -> pd.DataFrame:
    """The tidy table of a plan: one row per stored (point, replicate), in grid order.

    Columns: ``study``, each axis, ``replicate``, ``seed``, ``status``,
    ``error``, each metric, ``elapsed_s``, ``point_key``, ``param_hash``.
    """
    by_hash = {r["param_hash"]: r for r in rows}
    records = []
    for task in tasks:
        row = by_hash.get(task.param_hash)
        if row is None:
            continue
        records.append({"study": study, **task.point, "replicate": task.replicate, "seed": task.seed,
                        "status": row["status"], "error": row["error"], **row["metrics"],
                        "elapsed_s": row["elapsed_s"], "point_key": task.point_key,
                        "param_hash": task.param_hash})
    frame = pd.DataFrame.from_records(records)
    if frame.empty:
        axes = list(tasks[0].point) if tasks else []
        frame = pd.DataFrame(columns=["study", *axes, "replicate", "seed", "status", "error",
                                      "elapsed_s", "point_key", "param_hash"])
    return frame


def export(frame: pd.DataFrame, directory) -> list[Path]:
    """Write ``results.csv`` and ``results.parquet`` (atomically: see :func:`atomic_write`)."""
    directory = Path(directory)
    written = []
    for name, write in (("results.csv", lambda p: frame.to_csv(p, index=False)),
                        ("results.parquet", lambda p: _to_parquet(frame, p))):
        written.append(atomic_write(directory / name, write))
    return written


def _to_parquet(frame: pd.DataFrame, path) -> None:
    """Parquet needs one type per column: bools with gaps become nullable booleans, other mixes strings."""
    clean = frame.copy()
    for column in clean.columns:
        if clean[column].dtype != object:
            continue
        values = [v for v in clean[column] if v is not None and not (isinstance(v, float) and math.isnan(v))]
        if values and all(isinstance(v, bool) for v in values):
            clean[column] = clean[column].map(lambda v: v if isinstance(v, bool) else None).astype("boolean")
        elif values and not all(isinstance(v, str) for v in values):
            clean[column] = clean[column].map(lambda v: None if v is None else str(v))
    clean.to_parquet(path, index=False)
