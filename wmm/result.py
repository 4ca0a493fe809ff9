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
import shutil
import tempfile
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from wmm._io import umask
from wmm.exceptions import InvalidArgumentError, WmmError

#: The arrays every result has, in order.
ARRAYS = ("t", "q", "nu", "tau", "x", "xd", "q_pin")
#: How a run ended.
STATUSES = ("completed", "interrupted", "controller-error", "diverged", "singular", "error")


class ResultExistsError(WmmError, RuntimeError):
    """Another process is writing the same result directory."""


class CoordinateSummary(NamedTuple):
    """Tracking-error statistics of one task row.

    Attributes:
        label: Row label (``x_E`` ... ``y_C``).
        max: Largest absolute error over the run [row units].
        rms: Root-mean-square error over the run.
        final: Absolute error at the last sample.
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

    def summary(self, transient: float = 10.0) -> list[CoordinateSummary]:
        """Return per-row error statistics, ``max_after_transient`` for ``t >= transient``."""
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
            late = column[after]
            rows.append(CoordinateSummary(
                label, _max(column), float(np.sqrt(np.mean(column ** 2))) if column.size else
                math.nan, float(column[-1]) if column.size else math.nan, _max(late),
                float(row_bound.get(i, math.nan)), row_units.get(i, "m")))
        return rows

    def save(self, directory: str | Path, plots: bool = True, transient: float = 10.0) -> Path:
        """Write ``results.npz``, ``summary.json`` and (unless told not to) the figures.

        The directory is replaced whole or not at all: the files are written into a
        temporary directory beside it, which then takes its place.

        Args:
            directory: Output directory (its parents are created if needed).
            plots: Whether to write the PNG figures.
            transient: Start of the after-transient window of the summary [s].

        Returns:
            The directory.

        Raises:
            ResultExistsError: If another process is writing the same directory.
        """
        out = Path(directory)
        with result_lock(out), staging(out) as stage:
            arrays = {name: getattr(self, name) for name in ARRAYS}
            arrays.update({f"series_{name}": value for name, value in self.series.items()})
            with open(stage / "results.npz", "wb") as f:
                np.savez(f, **arrays)
            summary = {**self.meta, "transient": transient,
                       "errors": [row._asdict() for row in self.summary(transient)]}
            (stage / "summary.json").write_text(strict_json(summary))
            if plots and len(self.t) > 1:
                from wmm import plots as plots_mod

                plots_mod.save_figures(self, stage, transient)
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
            with open(path, "rb") as file, np.load(file, allow_pickle=False) as data:
                names = list(data.files)
                missing = [name for name in ARRAYS if name not in names]
                if missing:
                    raise InvalidArgumentError(f"path: {str(path)!r} is not a wmm result: it "
                                               f"lacks the arrays {missing}")
                arrays = {name: np.array(data[name], dtype=float) for name in ARRAYS}
                series = {name[len("series_"):]: np.array(data[name]) for name in names
                          if name.startswith("series_")}
        except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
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
            if not isinstance(meta, dict):
                raise InvalidArgumentError(f"path: {str(meta_path)!r} holds a JSON "
                                           f"{type(meta).__name__}, expected an object")
        meta.pop("errors", None)
        return cls(**arrays, meta=meta, series=series)


def _max(values: np.ndarray) -> float:
    return float(values.max()) if values.size else math.nan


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


# --------------------------------------------------------------------------- writing
def strict_json(value: object) -> str:
    """Return ``value`` as strict JSON: NaN and infinities become null."""
    def clean(item: object) -> object:
        if isinstance(item, float) and not math.isfinite(item):
            return None
        if isinstance(item, (np.floating, np.integer)):
            return clean(item.item())
        if isinstance(item, np.ndarray):
            return clean(item.tolist())
        if isinstance(item, dict):
            return {str(k): clean(v) for k, v in item.items()}
        if isinstance(item, (list, tuple)):
            return [clean(v) for v in item]
        return item
    return json.dumps(clean(value), indent=2, allow_nan=False)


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
def staging(out: Path) -> Iterator[Path]:
    """Yield a temporary directory beside ``out`` that replaces ``out`` on success.

    On any exception (KeyboardInterrupt included) the temporary directory is removed and
    ``out`` is left as it was. The files get the modes the umask gives normal files.
    """
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp"))
    try:
        yield stage
        mask = umask()
        os.chmod(stage, 0o777 & ~mask)
        for item in stage.rglob("*"):
            os.chmod(item, (0o777 if item.is_dir() else 0o666) & ~mask)
        if out.is_dir() and not out.is_symlink():
            if _exchange(stage, out):
                shutil.rmtree(stage)  # the old result, now at the temporary name
                return
            old = out.with_name(f".{out.name}.{os.getpid()}.old")
            os.replace(out, old)
            try:
                os.replace(stage, out)
            except BaseException:
                os.replace(old, out)
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            if out.exists():
                raise InvalidArgumentError(f"--out {str(out)!r}: exists and is not a directory")
            os.replace(stage, out)
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)


def check_writable(out: str | Path) -> None:
    """Check, before a run starts, that result directory ``out`` can be written.

    Raises:
        InvalidArgumentError: If it, or the directory it would go in, cannot be created or
            written, naming the path and the reason.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidArgumentError(f"--out {str(out)!r}: exists and is not a directory")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        probe = tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".probe")
        os.rmdir(probe)
    except OSError as exc:
        raise InvalidArgumentError(f"--out {str(out)!r}: cannot write there: "
                                   f"{exc.strerror or exc}") from exc
