"""A recorded run: its arrays, its status, its summary, and how it is written and read.

A result directory holds ``results.npz`` (every array), ``summary.json`` (the run's metadata
and error statistics, strict JSON) and, unless told otherwise, the figures. It is written
whole or not at all: everything goes into a temporary directory beside the target, which
then takes the target's place in one rename (an atomic exchange where the filesystem offers
it). A lock beside the target keeps two writers from mixing.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import json
import math
import os
import re
import shutil
import stat
import tempfile
import zipfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from wmm._io import deferred_signals, stage, umask
from wmm.exceptions import InvalidArgumentError, WmmError

#: The arrays every result has, in order.
ARRAYS = ("t", "q", "nu", "tau", "x", "xd", "q_pin")
#: How a run ended.
STATUSES = ("completed", "interrupted", "controller-error", "diverged", "singular", "error")


class ResultExistsError(WmmError, RuntimeError):
    """Another process is writing the same result directory."""


class CoordinateSummary(NamedTuple):
    """Tracking-error statistics of one task row.

    Samples where the error is NaN (a row a run that stopped early never reached) are left
    out of every statistic; NaN means the row has no such sample at all.

    Attributes:
        label: Row label (``x_E`` ... ``y_C``).
        max: Largest absolute error over the run [row units].
        rms: Root-mean-square error over the run.
        final: Absolute error at the last sample that has one (:attr:`Result.last_time`).
        max_after_transient: Largest absolute error for ``t >= transient`` (NaN if none).
        bound: The scenario's bound for this row after the transient (NaN if none).
        units: The row's units (``m``, ``rad``).
    """

    label: str
    max: float
    rms: float
    final: float
    max_after_transient: float
    bound: float
    units: str = "m"


@dataclass(frozen=True)
class Result:
    """A recorded run.

    Attributes:
        t: Sample times ``(N,)`` [s].
        q: Paper coordinates ``(N, 3 + joints)``: ``[x_C, y_C, phi, joint positions]``.
        nu: Independent velocities ``(N, nu_size)`` (the true state).
        tau: Torques the plant received ``(N, nu_size)`` [N m]; ``tau[k]`` applies on
            ``[t_k, t_{k+1})``; the last row is the controller's output at ``t_N``.
        x: Task values ``(N, rows)`` of the task stack (positions [m], orientations as world
            rotation vectors [rad]).
        xd: Their targets ``(N, rows)``.
        q_pin: Pinocchio configurations ``(N, nq)`` (the true state).
        meta: Run information: robot, controller, mode, dt, status and cause, the stack's
            ``labels``, ``units`` and ``tasks``, the plant's checks.
        series: Further arrays by name, also readable as attributes: ``error`` (the stack's
            errors ``(N, rows)``), ``tau_commanded`` (the controller's torques), and, when the
            sensor is not exact, ``q_measured`` and ``nu_measured``.
    """

    t: np.ndarray
    q: np.ndarray
    nu: np.ndarray
    tau: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    q_pin: np.ndarray
    meta: dict = field(default_factory=dict)
    series: dict = field(default_factory=dict)

    def __getattr__(self, name: str) -> np.ndarray:
        series = self.__dict__.get("series", {})
        if name in series:
            return series[name]
        raise AttributeError(f"Result has no array {name!r} (series: {sorted(series)})")

    @property
    def error(self) -> np.ndarray:
        """Tracking error ``e`` ``(N, rows)``.

        ``x - x_d`` for positions, ``log3(R_d^T R)`` for orientations [rad].
        """
        error = self.series.get("error")
        return self.x - self.xd if error is None else error

    @property
    def status(self) -> str:
        """How the run ended: one of :data:`STATUSES`."""
        return self.meta.get("status", "completed")

    @property
    def completed(self) -> bool:
        """Whether the run reached its end."""
        return self.status == "completed"

    @property
    def labels(self) -> tuple[str, ...]:
        """The task rows' labels."""
        return tuple(self.meta.get("labels", [f"e{i}" for i in range(self.x.shape[1])]))

    @property
    def last_time(self) -> float:
        """Time of the last sample that has a time and errors [s] (NaN if none).

        Where the record ends: where the run stopped if it did not complete.
        """
        rows = np.isfinite(self.t) & ~np.isnan(self.error).any(axis=1)
        return float(self.t[rows][-1]) if rows.any() else math.nan

    def summary(self, transient: float = 10.0) -> list[CoordinateSummary]:
        """Return per-row error statistics, ``max_after_transient`` for ``t >= transient``.

        Each statistic is over the row's samples that have an error (not NaN); ``final`` is
        the last of them.
        """
        error = np.abs(self.error)
        after = self.t >= transient
        bounds = self.meta.get("bounds") or {}
        row_bound, row_units = {}, {}
        for task in self.meta.get("tasks", []):
            for row in task["rows"]:
                row_bound[row] = bounds.get(task["name"], math.nan)
                row_units[row] = task.get("units", "m")
        rows = []
        for i, label in enumerate(self.labels):
            column = error[:, i]
            known = ~np.isnan(column)
            values = column[known]
            rows.append(CoordinateSummary(
                label, _max(values), float(np.sqrt(np.mean(values ** 2))) if values.size else
                math.nan, float(values[-1]) if values.size else math.nan,
                _max(column[after & known]), _number(row_bound.get(i, math.nan)),
                row_units.get(i, "m")))
        return rows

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
            plots: Whether to write the PNG figures.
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
                    from wmm import plots as plots_mod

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
        _check_consistent(path, arrays, series)
        meta_path = path.with_name("summary.json")
        meta: dict = {}
        if meta_path.is_file():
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
            _check_meta(meta_path, meta, arrays["x"].shape[1])
        meta.pop("errors", None)
        meta.pop("final_time", None)
        return cls(**arrays, meta=meta, series=series)


def _max(values: np.ndarray) -> float:
    return float(values.max()) if values.size else math.nan


def _number(value: object) -> float:
    return math.nan if value is None else float(value)


#: The most a deflated member can expand (deflate's limit is about 1032 to 1).
_DEFLATE_RATIO = 1100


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


def _check_meta(path: Path, meta: dict, columns: int) -> None:
    """Check the fields of a loaded summary that the views read: their types and ranges."""
    def refuse(name: str, value: object, expected: str) -> None:
        raise InvalidArgumentError(f"path: {str(path)!r} is not a wmm summary: {name} is "
                                   f"{_describe(value)}, expected {expected}")

    def number(value: object) -> bool:
        return value is None or (isinstance(value, (int, float)) and not isinstance(value, bool))

    def strings(value: object, count: int) -> bool:
        return (isinstance(value, list) and len(value) == count
                and all(isinstance(v, str) for v in value))

    for name in ("robot", "cause", "mode", "backend", "controller"):
        if meta.get(name) is not None and not isinstance(meta[name], str):
            refuse(name, meta[name], "a string")
    if "status" in meta and meta["status"] not in STATUSES:
        refuse("status", meta["status"], f"one of {', '.join(STATUSES)}")
    for name in ("failed_at", "transient", "dt", "duration", "max_lateral_velocity"):
        if not number(meta.get(name)):
            refuse(name, meta[name], "a number")
    if "labels" in meta and not strings(meta["labels"], columns):
        refuse("labels", meta["labels"], f"a list of {columns} strings (one per task row)")
    bounds = meta.get("bounds")
    if bounds is not None and not (isinstance(bounds, dict)
                                   and all(number(v) for v in bounds.values())):
        refuse("bounds", bounds, "an object of numbers by task name")
    motors = meta.get("motors")
    if motors is not None and not (isinstance(motors, dict)
                                   and number(motors.get("saturation_time"))):
        refuse("motors", motors, "an object with a numeric saturation_time")
    tasks = meta.get("tasks")
    if tasks is None:
        return
    if not isinstance(tasks, list):
        refuse("tasks", tasks, "a list of task objects")
    for k, task in enumerate(tasks):
        where = f"tasks[{k}]"
        if not isinstance(task, dict):
            refuse(where, task, "a task object")
        if not isinstance(task.get("name"), str):
            refuse(f"{where}.name", task.get("name"), "a string")
        rows = task.get("rows")
        if not (isinstance(rows, list) and rows and all(
                isinstance(r, int) and not isinstance(r, bool) and 0 <= r < columns
                for r in rows)):
            refuse(f"{where}.rows", rows, f"a list of row indices in [0, {columns})")
        for name in ("title", "units", "kind", "axes", "frame"):
            if name in task and not isinstance(task[name], str):
                refuse(f"{where}.{name}", task[name], "a string")
        if "labels" in task and not strings(task["labels"], len(rows)):
            refuse(f"{where}.labels", task["labels"], f"a list of {len(rows)} strings")
        if "slug" in task and not (isinstance(task["slug"], str)
                                   and _SLUG.fullmatch(task["slug"])):
            refuse(f"{where}.slug", task["slug"], "a name of letters, digits, '_' and '-'")


def _describe(value: object) -> str:
    """``value`` for a message: its JSON type, and the value itself when short."""
    kinds = {dict: "an object", list: "a list", str: "a string", bool: "a boolean",
             int: "a number", float: "a number", type(None): "null"}
    kind = kinds.get(type(value), type(value).__name__)
    if isinstance(value, (dict, list)) or value is None:
        return kind
    text = json.dumps(value)
    return f"{kind} {text if len(text) <= 40 else text[:37] + '...'}"


# --------------------------------------------------------------------------- writing
def strict_json(value: object, what: str = "value") -> str:
    """Return ``value`` as strict JSON.

    NaN and infinities become null, NumPy scalars and arrays numbers and lists, paths
    strings, and any other value JSON has no type for its ``repr``.

    Args:
        value: What to write.
        what: Its name for the message (``meta``).

    Raises:
        InvalidArgumentError: If ``value`` contains itself, or is nested too deeply.
    """
    inside: set[int] = set()

    def clean(item: object) -> object:
        if item is None or isinstance(item, (bool, int, str)):
            return item
        if isinstance(item, float):
            return item if math.isfinite(item) else None
        if isinstance(item, np.generic):
            return clean(item.item())
        if isinstance(item, np.ndarray):
            return clean(item.tolist())
        if isinstance(item, os.PathLike):
            return os.fspath(item)
        if not isinstance(item, (dict, list, tuple)):
            return repr(item)
        if id(item) in inside:
            raise InvalidArgumentError(f"{what}: contains itself (a {type(item).__name__} "
                                       "inside itself), which JSON cannot hold")
        inside.add(id(item))
        try:
            if isinstance(item, dict):
                return {str(k): clean(v) for k, v in item.items()}
            return [clean(v) for v in item]
        finally:
            inside.discard(id(item))

    try:
        return json.dumps(clean(value), indent=2, allow_nan=False)
    except RecursionError as exc:
        raise InvalidArgumentError(f"{what}: is nested too deeply to write as JSON") from exc


_HELD: dict[Path, int] = {}


@contextlib.contextmanager
def result_lock(out: str | Path) -> Iterator[None]:
    """Hold the writer's lock of result directory ``out`` (a ``.<name>.lock`` beside it).

    Re-entrant within a process: a command that holds it for a whole run can save inside.

    Raises:
        ResultExistsError: At once, if another process holds it.
    """
    out = Path(out).absolute()
    if out in _HELD:
        _HELD[out] += 1
        try:
            yield
        finally:
            _HELD[out] -= 1
        return
    out.parent.mkdir(parents=True, exist_ok=True)
    lock_path = out.parent / f".{out.name}.lock"
    fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                raise
            raise ResultExistsError(f"--out {str(out)!r}: another wmm process is writing this "
                                    "result directory; wait for it or choose another") from exc
        _HELD[out] = 1
        try:
            yield
        finally:
            del _HELD[out]
    finally:
        os.close(fd)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux ``renameat2``); False where unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_uint]
    return renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b),
                     _RENAME_EXCHANGE) == 0


@contextlib.contextmanager
def staging(out: Path, on_written: Callable[[Path], object] | None = None) -> Iterator[Path]:
    """Yield a temporary directory beside ``out`` that replaces ``out`` on success.

    On any exception (KeyboardInterrupt included) before the rename the temporary directory
    is removed and ``out`` is left as it was. The rename, ``on_written`` and the removal of
    the old result run with signals held (:func:`~wmm._io.deferred_signals`), so an
    interrupt lands before the new result takes its place or after it has been announced.
    The files get the modes the umask gives normal files.

    Raises:
        InvalidArgumentError: If ``out`` is a symbolic link or something else than a
            directory (it is never followed or replaced).
    """
    _refuse_non_directory(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    stage_dir = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp"))
    try:
        yield stage_dir
        mask = umask()
        os.chmod(stage_dir, 0o777 & ~mask)
        for item in stage_dir.rglob("*"):
            os.chmod(item, (0o777 if item.is_dir() else 0o666) & ~mask)
        with deferred_signals():
            _refuse_non_directory(out)
            old = None
            if out.is_dir():
                if _exchange(stage_dir, out):
                    old = stage_dir  # the old result, now at the temporary name
                else:
                    old = out.with_name(f".{out.name}.{os.getpid()}.old")
                    os.replace(out, old)
                    try:
                        os.replace(stage_dir, out)
                    except BaseException:
                        os.replace(old, out)
                        raise
            else:
                os.replace(stage_dir, out)
            stage("renamed")
            try:
                if on_written is not None:
                    on_written(out)
            finally:
                if old is not None:
                    shutil.rmtree(old, ignore_errors=True)
    finally:
        if stage_dir.exists():
            shutil.rmtree(stage_dir, ignore_errors=True)


def _refuse_non_directory(out: Path) -> None:
    try:
        mode = os.lstat(out).st_mode
    except FileNotFoundError:
        return
    except OSError as exc:
        raise InvalidArgumentError(f"--out {str(out)!r}: cannot write there: "
                                   f"{exc.strerror or exc}") from exc
    if stat.S_ISLNK(mode):
        raise InvalidArgumentError(
            f"--out {str(out)!r}: is a symbolic link (to {os.readlink(out)!r}); a result "
            "directory is replaced whole, which would replace the link: give the directory "
            "itself, or remove the link")
    if not stat.S_ISDIR(mode):
        raise InvalidArgumentError(f"--out {str(out)!r}: exists and is not a directory")


#: What wmm's temporary names beside a result directory add to its name (``.<name>.`` and
#: ``XXXXXXXX.tmp``) [bytes].
_NAME_OVERHEAD = 14


def check_writable(out: str | Path) -> None:
    """Check, before a run starts, that result directory ``out`` can be written.

    Refused: a path that names no directory of its own (``.``, ``/``, ``x/..``), a symbolic
    link (never followed), a non-directory, an existing directory whose old result could
    not be replaced (not writable, immutable), a name too long for the temporary names
    beside it, and a parent that cannot be created or written.

    Raises:
        InvalidArgumentError: Naming the path and the reason.
    """
    out = Path(out)
    if out.name in ("", ".", ".."):
        raise InvalidArgumentError(
            f"--out {str(out)!r}: names no directory of its own (it is the current, a parent "
            "or the root directory), which a result would replace whole; give a new or a "
            "result directory, e.g. runs/paper")
    length, limit = len(os.fsencode(out.name)), _name_limit(out.parent)
    if length + _NAME_OVERHEAD > limit:
        raise InvalidArgumentError(
            f"--out {str(out)!r}: its name is {length} bytes long; at most "
            f"{limit - _NAME_OVERHEAD} (the filesystem's {limit}, less {_NAME_OVERHEAD} for "
            "the temporary names beside it)")
    _refuse_non_directory(out)
    if out.is_dir() and not os.access(out, os.W_OK | os.X_OK):
        raise InvalidArgumentError(
            f"--out {str(out)!r}: holds files that cannot be replaced (the directory is not "
            "writable, or immutable); give another directory")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        probe = tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
        os.rmdir(probe)
    except OSError as exc:
        raise InvalidArgumentError(f"--out {str(out)!r}: cannot write there: "
                                   f"{exc.strerror or exc}") from exc


def _name_limit(directory: Path) -> int:
    """The longest file name [bytes] on the filesystem of ``directory``.

    Asked of its nearest existing parent while it does not exist; 255 where none says.
    """
    for place in (directory, *directory.absolute().parents):
        try:
            return os.pathconf(place, "PC_NAME_MAX")
        except (OSError, ValueError):
            continue
    return 255
