"""A recorded run on disk: how a :class:`~wmm.io.record.Record` is written and read.

A result directory holds ``results.npz`` (every array), ``summary.json`` (the run's metadata
and error statistics, strict JSON) and, unless told otherwise, the figures. It is written
whole or not at all (:mod:`wmm.io.storage`); reading it checks every array and the summary's
fields before anything is trusted.
"""

from __future__ import annotations

import json
import math
import re
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import numpy as np

from wmm._signals import deferred_signals, stage
from wmm.exceptions import InvalidArgumentError
from wmm.io.record import ARRAYS, STATUSES, CoordinateSummary, Record
from wmm.io.storage import (
    ResultExistsError,
    check_writable,
    result_lock,
    staging,
    strict_json,
)

#: The most a deflated member can expand (deflate's limit is about 1032 to 1).
_DEFLATE_RATIO = 1100


@dataclass(frozen=True)
class Result(Record):
    """A recorded run that can be saved to a directory and loaded from one."""

    def save(self, directory: str | Path, plots: bool = True, transient: float = 10.0,
             on_written: Callable[[Path], object] | None = None) -> Path:
        """Write ``results.npz``, ``summary.json`` and (unless told not to) the figures.

        The directory is replaced whole or not at all: the files are written into a
        temporary directory beside it, which then takes its place. The metadata is turned
        into JSON before anything is written (values JSON has no type for are written as
        their ``repr``). A signal (Ctrl-C, SIGTERM, SIGHUP) that arrives during the import of
        the figures' modules or during the rename is delivered right after it.

        Args:
            directory: Output directory (its parents are created if needed).
            plots: Whether to write the PNG figures (a record of one sample has none).
            transient: Start of the after-transient window of the summary [s].
            on_written: Called with the directory as soon as the new result has taken its
                place (before any signal held during the rename is delivered), so a caller
                interrupted afterwards knows the result is there.

        Returns:
            The directory.

        Raises:
            ResultExistsError: If another process is writing the same directory.
            InvalidArgumentError: If the directory is a symbolic link or some other
                non-directory, or the metadata cannot be written as JSON (a cycle).
            OSError: If the files cannot be written (the old directory is then unchanged).
        """
        out = Path(directory)
        summary = {**self.meta, "transient": transient, "final_time": self.last_time,
                   "errors": [row._asdict() for row in self.summary(transient)]}
        summary_text = strict_json(summary, "meta")
        with result_lock(out), staging(out, on_written) as stage_dir:
            stage("before-write")
            arrays = {name: getattr(self, name) for name in ARRAYS}
            arrays.update({f"series_{name}": value for name, value in self.series.items()})
            with open(stage_dir / "results.npz", "wb") as f:
                np.savez(f, **arrays)
            (stage_dir / "summary.json").write_text(summary_text)
            if plots and len(self.t) > 1:
                with deferred_signals():  # a C extension's initialisation is not cut short
                    stage("figures-import")
                    from wmm.io import figures as plots_mod

                plots_mod.save_figures(self, stage_dir, transient)
        return out

    @classmethod
    def load(cls, path: str | Path) -> Result:
        """Load a result from ``results.npz`` (or its directory), with ``summary.json``.

        Raises:
            InvalidArgumentError: If the file is missing, is not a wmm result, is truncated,
                or its arrays are inconsistent; the message says which.
        """
        path = Path(path)
        if path.is_dir():
            path = path / "results.npz"
        if not path.is_file():
            raise InvalidArgumentError(f"path: no results file {str(path)!r}")
        arrays, series = _read_arrays(path)
        _check_consistent(path, arrays, series)
        meta = _read_summary(path.with_name("summary.json"), arrays["x"].shape[1])
        meta.pop("errors", None)
        meta.pop("final_time", None)
        return cls(**arrays, meta=meta, series=series)


def _read_arrays(path: Path) -> tuple[dict, dict]:
    """The arrays of ``results.npz``, each header checked before its data is read."""
    try:
        with open(path, "rb") as file:
            _check_members(path, file)
            file.seek(0)
            with np.load(file, allow_pickle=False) as data:
                names = list(data.files)
                missing = [name for name in ARRAYS if name not in names]
                if missing:
                    raise InvalidArgumentError(f"path: {str(path)!r} is not a wmm result: "
                                               f"it lacks the arrays {missing}")
                arrays = {name: np.array(data[name], dtype=float) for name in ARRAYS}
                series = {name[len("series_"):]: np.array(data[name]) for name in names
                          if name.startswith("series_")}
    except MemoryError as exc:
        raise InvalidArgumentError(f"path: {str(path)!r} holds arrays larger than the "
                                   "memory available") from exc
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError, ValueError,
            TypeError, KeyError, NotImplementedError) as exc:
        if isinstance(exc, InvalidArgumentError):
            raise
        raise InvalidArgumentError(f"path: {str(path)!r} is not a readable wmm result "
                                   f"(.npz): {type(exc).__name__}: {exc}") from exc
    return arrays, series


def _read_summary(meta_path: Path, columns: int) -> dict:
    """``summary.json`` beside the arrays, checked (an empty one when there is none)."""
    if not meta_path.is_file():
        return {}
    try:
        meta = json.loads(meta_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InvalidArgumentError(f"path: {str(meta_path)!r} is not valid JSON: "
                                   f"{exc}") from exc
    except RecursionError as exc:
        raise InvalidArgumentError(f"path: {str(meta_path)!r} is nested too deeply to "
                                   "be a wmm summary") from exc
    if not isinstance(meta, dict):
        raise InvalidArgumentError(f"path: {str(meta_path)!r} holds a JSON "
                                   f"{type(meta).__name__}, expected an object")
    _SummaryCheck(meta_path, columns).check(meta)
    return meta


def _check_members(path: Path, file) -> None:
    """Read each array's header (not its data) and check it against the archive.

    A crafted or damaged header (a shape of 1e13 samples in a small file, a structured or
    non-numeric dtype) is refused here, before any memory is allocated for it.
    """
    with zipfile.ZipFile(file) as archive:
        for info in archive.infolist():
            if not info.filename.endswith(".npy"):
                continue
            name = info.filename[:-len(".npy")]
            if info.compress_type != zipfile.ZIP_STORED and (
                    info.file_size > _DEFLATE_RATIO * info.compress_size + 4096):
                raise InvalidArgumentError(
                    f"path: {str(path)!r} is not a readable wmm result: {name} claims "
                    f"{info.file_size} bytes from {info.compress_size} compressed ones")
            with archive.open(info) as member:
                version = np.lib.format.read_magic(member)
                if version == (1, 0):
                    shape, _, dtype = np.lib.format.read_array_header_1_0(member)
                elif version == (2, 0):
                    shape, _, dtype = np.lib.format.read_array_header_2_0(member)
                else:
                    raise InvalidArgumentError(f"path: {str(path)!r} is not a wmm result: "
                                               f"{name} is a .npy of version {version}")
                header = member.tell()
            kinds = "biuf" if name in ARRAYS else "biufcSU"
            if dtype.fields is not None or dtype.subdtype is not None or dtype.kind not in kinds:
                raise InvalidArgumentError(f"path: {str(path)!r} is not a wmm result: {name} "
                                           f"has dtype {dtype}, expected numbers")
            size = math.prod(shape) * dtype.itemsize
            if header + size != info.file_size:
                raise InvalidArgumentError(
                    f"path: {str(path)!r} is inconsistent: {name} claims shape {shape} "
                    f"({size} bytes) but holds {info.file_size - header} bytes")


def _check_consistent(path: Path, arrays: dict, series: dict) -> None:
    n = arrays["t"].shape[0] if arrays["t"].ndim == 1 else -1
    if n < 1:
        raise InvalidArgumentError(f"path: {str(path)!r} holds no samples (t has shape "
                                   f"{arrays['t'].shape})")
    for name, value in {**arrays, **series}.items():
        if value.ndim < 1 or value.shape[0] != n:
            raise InvalidArgumentError(f"path: {str(path)!r} is inconsistent: {name} has "
                                       f"shape {value.shape}, t has {n} samples")
    for name in ("q", "nu", "tau", "x", "xd", "q_pin"):
        if arrays[name].ndim != 2:
            raise InvalidArgumentError(f"path: {str(path)!r} is inconsistent: {name} has "
                                       f"shape {arrays[name].shape}, expected (N, columns)")
    if not np.all(np.isfinite(arrays["t"])) or not np.all(np.isfinite(arrays["q_pin"])):
        raise InvalidArgumentError(f"path: {str(path)!r} holds non-finite times or "
                                   "configurations")
    if arrays["x"].shape != arrays["xd"].shape:
        raise InvalidArgumentError(f"path: {str(path)!r} is inconsistent: x has shape "
                                   f"{arrays['x'].shape}, xd {arrays['xd'].shape}")


_SLUG = re.compile(r"[A-Za-z0-9_-]+")


def _is_number(value: object) -> bool:
    return value is None or (isinstance(value, (int, float)) and not isinstance(value, bool))


def _strings(value: object, count: int) -> bool:
    return (isinstance(value, list) and len(value) == count
            and all(isinstance(v, str) for v in value))


class _SummaryCheck:
    """Checks of the fields of a loaded summary that the views read: types and ranges."""

    def __init__(self, path: Path, columns: int) -> None:
        self.path, self.columns = path, columns

    def refuse(self, name: str, value: object, expected: str) -> NoReturn:
        raise InvalidArgumentError(f"path: {str(self.path)!r} is not a wmm summary: {name} is "
                                   f"{_describe(value)}, expected {expected}")

    def check(self, meta: dict) -> None:
        """Refuse a summary whose fields the views could not read."""
        self.scalars(meta)
        self.tables(meta)
        tasks = meta.get("tasks")
        if tasks is None:
            return
        if not isinstance(tasks, list):
            self.refuse("tasks", tasks, "a list of task objects")
        for k, task in enumerate(tasks):
            self.task(f"tasks[{k}]", task)

    def scalars(self, meta: dict) -> None:
        for name in ("robot", "cause", "mode", "backend", "controller"):
            if meta.get(name) is not None and not isinstance(meta[name], str):
                self.refuse(name, meta[name], "a string")
        if "status" in meta and meta["status"] not in STATUSES:
            self.refuse("status", meta["status"], f"one of {', '.join(STATUSES)}")
        for name in ("failed_at", "transient", "dt", "duration", "max_lateral_velocity"):
            if not _is_number(meta.get(name)):
                self.refuse(name, meta[name], "a number")
        if "labels" in meta and not _strings(meta["labels"], self.columns):
            self.refuse("labels", meta["labels"],
                        f"a list of {self.columns} strings (one per task row)")

    def tables(self, meta: dict) -> None:
        bounds = meta.get("bounds")
        if bounds is not None and not (isinstance(bounds, dict)
                                       and all(_is_number(v) for v in bounds.values())):
            self.refuse("bounds", bounds, "an object of numbers by task name")
        motors = meta.get("motors")
        if motors is not None and not (isinstance(motors, dict)
                                       and _is_number(motors.get("saturation_time"))):
            self.refuse("motors", motors, "an object with a numeric saturation_time")

    def task(self, where: str, task: object) -> None:
        if not isinstance(task, dict):
            self.refuse(where, task, "a task object")
            return
        if not isinstance(task.get("name"), str):
            self.refuse(f"{where}.name", task.get("name"), "a string")
        rows = task.get("rows")
        if not (isinstance(rows, list) and rows and all(
                isinstance(r, int) and not isinstance(r, bool) and 0 <= r < self.columns
                for r in rows)):
            self.refuse(f"{where}.rows", rows, f"a list of row indices in [0, {self.columns})")
        for name in ("title", "units", "kind", "axes", "frame"):
            if name in task and not isinstance(task[name], str):
                self.refuse(f"{where}.{name}", task[name], "a string")
        if "labels" in task and not _strings(task["labels"], len(rows)):
            self.refuse(f"{where}.labels", task["labels"], f"a list of {len(rows)} strings")
        if "slug" in task and not (isinstance(task["slug"], str)
                                   and _SLUG.fullmatch(task["slug"])):
            self.refuse(f"{where}.slug", task["slug"], "a name of letters, digits, '_' and '-'")


def _describe(value: object) -> str:
    """``value`` for a message: its JSON type, and the value itself when short."""
    kinds = {dict: "an object", list: "a list", str: "a string", bool: "a boolean",
             int: "a number", float: "a number", type(None): "null"}
    kind = kinds.get(type(value), type(value).__name__)
    if isinstance(value, (dict, list)) or value is None:
        return kind
    text = json.dumps(value)
    return f"{kind} {text if len(text) <= 40 else text[:37] + '...'}"


__all__ = ["ARRAYS", "STATUSES", "CoordinateSummary", "Record", "Result", "ResultExistsError",
           "check_writable", "result_lock", "staging", "strict_json"]
