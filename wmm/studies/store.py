"""A study's directory: its spec, and its rows as a Parquet dataset, appended in batches.

.. code-block:: text

    DIR/study.json        the normalized spec, its fingerprint, the wmm version
    DIR/spec.toml         the spec as written
    DIR/runs/part-*.parquet   one file per batch of finished runs
    DIR/series/<run_id>.npz   the runs' arrays, when the study keeps them
    DIR/quarantine/           parts a rerun found unreadable, moved out of the dataset

Every file is written under a hidden temporary name (``.<name>.<random>.tmp``), locked
while it is written, and renamed into place, so a reader (or a rerun after a crash) sees
whole batches only. One client at a time holds the directory's lock; when it opens the
directory it removes the temporary files that no live writer holds (those of a killed
client or worker) and moves a part it cannot read (a truncated copy, a damaged disk) to
``DIR/quarantine/``, so that its runs are run again.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import tempfile
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

import pyarrow as pa
import pyarrow.parquet as pq

from wmm._files import umask
from wmm._version import __version__
from wmm.exceptions import InvalidArgumentError, WmmError
from wmm.studies.spec import Spec

STORE_FORMAT = "wmm-sweep/1"


class StudyMismatchError(InvalidArgumentError):
    """The directory holds the rows of another study."""


class StudyLockedError(WmmError, RuntimeError):
    """Another client is writing the study's directory."""


class StudyCorruptError(InvalidArgumentError):
    """A file of the study's directory cannot be read.

    Attributes:
        path: The file.
        reason: Why, in a few words (the reader's error).
    """

    def __init__(self, message: str, path: Path, reason: str) -> None:
        super().__init__(message)
        self.path, self.reason = path, reason


#: A temporary file no writer holds is removed at once; where files cannot be locked (a
#: filesystem without flock), once it is this old [s].
STALE_SECONDS = 3600.0


def write_whole(path: str | Path, write: Callable[[BinaryIO], object]) -> Path:
    """Write ``path`` whole or not at all, its temporary file locked until it is renamed.

    As :func:`wmm._files.atomic_write`, with an ``flock`` on the temporary file: the lock
    tells a later client that the file is still being written. One left by a killed process
    is unlocked (the kernel drops a dead process's locks), and the next client to open the
    study removes it (:func:`remove_stale`).

    Args:
        path: Destination.
        write: Called with the open binary temporary file.

    Returns:
        The destination path.
    """
    path = Path(path)
    while True:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError:  # no locks on this filesystem: as atomic_write
            break
        if os.fstat(fd).st_nlink:
            break
        os.close(fd)  # removed as stale between its creation and the lock: again
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
            os.fchmod(f.fileno(), 0o666 & ~umask())
            os.replace(tmp, path)  # still locked: never taken for a stale file
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


#: The temporary files of a study's writers, by folder: the spec's, the parts', the series'
#: and the report's; nothing else is ever removed.
TEMPORARY = (("", ".study.json.*.tmp"), ("", ".spec.toml.*.tmp"),
             ("runs", ".part-*.parquet.*.tmp"), ("series", ".*.npz.*.tmp"),
             ("report", ".*.csv.*.tmp"), ("report", ".*.png.*.tmp"))


def remove_stale(out: Path) -> list[Path]:
    """Remove the temporary files of study ``out`` that no live writer holds; return them.

    Only the names of :data:`TEMPORARY` are considered. A file another process has locked
    (:func:`write_whole`) is being written and stays; on a filesystem without locks, a file
    stays until it is :data:`STALE_SECONDS` old.
    """
    removed = []
    found = [tmp for folder, pattern in TEMPORARY if (out / folder).is_dir()
             for tmp in sorted((out / folder).glob(pattern))]
    for tmp in found:
        try:
            fd = os.open(tmp, os.O_RDONLY)
        except OSError:  # gone meanwhile (renamed into place), or not ours to read
            continue
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                if exc.errno in (errno.EAGAIN, errno.EACCES):
                    continue  # a live writer holds it
                if time.time() - os.fstat(fd).st_mtime < STALE_SECONDS:
                    continue
            if os.stat(tmp).st_ino == os.fstat(fd).st_ino:
                tmp.unlink()
                removed.append(tmp)
        except FileNotFoundError:
            continue
        finally:
            os.close(fd)
    return removed


def read_part(part: Path, columns: list[str] | None = None) -> pa.Table:
    """Read one Parquet file of a study.

    Raises:
        StudyCorruptError: It is not a readable Parquet file with these columns, naming it
            and what to do.
    """
    try:
        table = pq.read_table(part, columns=columns)
        reason = None if "run_id" in table.column_names else "it has no run_id column"
    except (pa.ArrowException, OSError) as exc:
        if isinstance(exc, FileNotFoundError):
            raise
        reason = f"{type(exc).__name__}: {(str(exc) or 'unreadable').splitlines()[0]}"
    if reason is None:
        return table
    study = part.parent.parent
    raise StudyCorruptError(
        f"out: {part} is not a readable part of the study ({reason}); rerun `wmm sweep` "
        f"with the same spec and --out {study}, which moves it to {study / 'quarantine'} "
        "and runs its runs again, or move it out of the runs/ folder yourself", part, reason)


def schema(spec: Spec) -> pa.Schema:
    """The table's columns: identity, parameters, status, metrics, provenance."""
    fields = [("run_id", pa.string()), ("index", pa.int64()), ("study", pa.string()),
              ("scenario", pa.string()), ("plant", pa.string()), ("controller", pa.string())]
    values = _values(spec)
    for name in spec.axes:
        if name == "seed":
            continue
        kind = spec.axis(name).kind
        if kind == "bool":
            fields.append((name, pa.bool_()))
        elif kind in ("str", "any") or (kind == "limit" and "urdf" in values.get(name, ())):
            fields.append((name, pa.string()))  # "urdf", or the number as text
        else:
            fields.append((name, pa.int64() if kind == "int" else pa.float64()))
    fields += [("seed", pa.int64()), ("duration", pa.float64()), ("dt", pa.float64()),
               ("transient", pa.float64()), ("backend", pa.string()), ("status", pa.string()),
               ("cause", pa.string()), ("t_end", pa.float64())]
    fields += [(name, pa.float64()) for name in spec.metrics]
    fields += [("wall_time", pa.float64()), ("worker", pa.string()),
               ("wmm_version", pa.string())]
    return pa.schema(fields)


def _values(spec: Spec) -> dict[str, list]:
    values = {name: list(v) for name, v in spec.grid.items()}
    for name, value in spec.zip.items():
        values[name] = list(value)
    for name, value in spec.fixed.items():
        values[name] = [value]
    for name, (distribution, parameters) in spec.random.get("axes", {}).items():
        values[name] = list(parameters) if distribution == "choice" else []
    return values


class Store:
    """A study's directory, opened for writing by one client.

    Args:
        out: The directory (created if missing).
        spec: The study; a directory holding another study's rows is refused.

    Raises:
        StudyMismatchError: The directory holds another study, or is not a study's.
        StudyLockedError: Another client holds it.
    """

    def __init__(self, out: str | Path, spec: Spec) -> None:
        if not isinstance(out, (str, os.PathLike)):
            raise InvalidArgumentError(f"out: expected a directory path, got "
                                       f"{type(out).__name__}")
        self.path = Path(out)
        self.spec, self.schema = spec, schema(spec)
        self.version = __version__
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InvalidArgumentError(f"out: cannot create {str(self.path)!r}: "
                                       f"{exc.strerror or exc}") from None
        self._lock: int | None = self._acquire()
        #: Temporary files of killed writers removed on opening.
        self.removed: list[Path] = []
        #: Unreadable parts moved to ``quarantine/`` on opening, with why.
        self.quarantined: list[tuple[Path, str]] = []
        try:
            self._open()
        except BaseException:
            self.close()
            raise

    @property
    def runs_dir(self) -> Path:
        """The Parquet dataset's directory."""
        return self.path / "runs"

    @property
    def series_dir(self) -> Path:
        """Where the runs' arrays go."""
        return self.path / "series"

    @property
    def quarantine_dir(self) -> Path:
        """Where the unreadable parts go."""
        return self.path / "quarantine"

    def _acquire(self) -> int:
        fd = os.open(self.path / ".lock", os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                raise
            raise StudyLockedError(f"out: another wmm sweep is writing {str(self.path)!r}; "
                                   "wait for it to end") from None
        return fd

    def _open(self) -> None:
        study = self.path / "study.json"
        self.removed = remove_stale(self.path)
        if study.exists():
            try:
                stored = json.loads(study.read_text())
                fingerprint = stored["fingerprint"]
            except (OSError, ValueError, KeyError, TypeError):
                raise StudyMismatchError(f"out: {study} is unreadable; not a wmm study "
                                         "directory") from None
            if fingerprint != self.spec.fingerprint:
                changed = _changes(stored.get("spec", {}), self.spec.normalized())
                raise StudyMismatchError(
                    f"out: {str(self.path)!r} holds the rows of another study (it differs in "
                    f"{', '.join(changed) or 'its fingerprint'}); give the changed study its "
                    "own --out, or rerun the original spec there to finish it")
        else:
            others = [p.name for p in self.path.iterdir() if p.name != ".lock"]
            if others:
                raise StudyMismatchError(f"out: {str(self.path)!r} is not empty and holds no "
                                         f"study.json ({', '.join(sorted(others)[:3])}); "
                                         "choose a new or empty directory")
            text = json.dumps({"format": STORE_FORMAT, "fingerprint": self.spec.fingerprint,
                               "wmm_version": self.version, "spec": self.spec.normalized()},
                              indent=2)
            write_whole(study, lambda f: f.write(text.encode()))
            if (source := self.spec.source) is not None:
                write_whole(self.path / "spec.toml", lambda f: f.write(source.encode()))
        self.runs_dir.mkdir(exist_ok=True)
        self.stored = set()
        for part in _parts(self.path):
            try:  # every column: a damaged page shows here, not when the study is loaded
                ids = read_part(part).column("run_id").to_pylist()
            except FileNotFoundError:
                continue
            except StudyCorruptError as exc:
                self.quarantine_dir.mkdir(exist_ok=True)
                moved = self.quarantine_dir / part.name
                part.rename(moved)
                self.quarantined.append((moved, exc.reason))
                continue
            self.stored.update(ids)

    def append(self, rows: list[dict]) -> Path | None:
        """Write ``rows`` as one new Parquet file of the dataset, whole or not at all."""
        if not rows:
            return None
        text = [f.name for f in self.schema if f.type == pa.string()]
        full: list[dict[str, Any]] = [{name: row.get(name) for name in self.schema.names}
                                      for row in rows]
        for row in full:
            row["study"], row["wmm_version"] = self.spec.fingerprint, self.version
            for name in text:  # a limit column holding "urdf" and numbers: "20.0", "urdf"
                if row[name] is not None and not isinstance(row[name], str):
                    row[name] = repr(row[name])
        table = pa.Table.from_pylist(full, schema=self.schema)
        first = min(row["index"] for row in full)
        path = self.runs_dir / f"part-{first:06d}-{uuid.uuid4().hex[:8]}.parquet"
        write_whole(path, lambda f: pq.write_table(table, f, compression="zstd"))
        self.stored.update(row["run_id"] for row in full)
        return path

    def close(self) -> None:
        """Release the directory's lock."""
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None


def _changes(old: dict, new: dict) -> list[str]:
    return [key for key in sorted(set(old) | set(new)) if old.get(key) != new.get(key)]


def _parts(out: Path) -> list[Path]:
    return sorted(p for p in (out / "runs").glob("part-*.parquet"))


def stored_ids(out: str | Path) -> set[str]:
    """The ids of the runs already stored in study directory ``out``.

    Raises:
        StudyCorruptError: A part that cannot be read, naming it.
    """
    ids: set[str] = set()
    for part in _parts(Path(out)):
        ids.update(read_part(part, columns=["run_id"]).column("run_id").to_pylist())
    return ids


def load(out: str | Path):
    """Return the study's rows as a pandas DataFrame, in the study's order.

    Raises:
        InvalidArgumentError: If ``out`` holds no study.
        StudyCorruptError: A part that cannot be read, naming it and what to do.
    """
    import pandas as pd

    out = Path(out)
    if not (out / "study.json").exists():
        raise InvalidArgumentError(f"out: {str(out)!r} holds no wmm study (no study.json)")
    parts = _parts(out)
    if not parts:
        return pd.DataFrame()
    tables = []
    for part in parts:
        try:
            tables.append(read_part(part))
        except FileNotFoundError:  # moved to quarantine meanwhile
            continue
    if not tables:
        return pd.DataFrame()
    table = pa.concat_tables(tables, promote_options="default")
    frame = table.to_pandas()
    frame = frame.drop_duplicates("run_id", keep="last").sort_values("index")
    return frame.reset_index(drop=True)
