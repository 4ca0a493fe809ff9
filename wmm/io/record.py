"""A recorded run in memory: its arrays, its status, and their statistics.

:class:`Record` is what views read; :class:`wmm.io.result.Result` is a record that can be
written to a directory and read back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from wmm.exceptions import InvalidArgumentError

if TYPE_CHECKING:
    import pandas as pd

#: The arrays every result has, in order.
ARRAYS = ("t", "q", "nu", "tau", "x", "xd", "q_pin")
#: How a run ended.
STATUSES = ("completed", "interrupted", "controller-error", "diverged", "singular", "error")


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
class Record:
    """A recorded run: its arrays, its status and their statistics.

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
        raise AttributeError(f"{type(self).__name__} has no array {name!r} (series: "
                             f"{sorted(series)})")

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

    def to_dataframe(self, arrays: str | tuple[str, ...] | None = None) -> pd.DataFrame:
        """Return the record as a pandas table indexed by ``t`` [s], one column per row.

        The columns are a two-level index ``(array, row)``: ``df["error"]`` is the errors
        with the task rows' labels (``x_E``...) as columns, ``df["error", "x_E"]`` one row.
        The task arrays ``x``, ``xd`` and ``error`` take the stack's labels; ``q`` the paper
        coordinates ``x_C, y_C, phi`` then the joints by index; ``nu``, ``tau``, ``q_pin`` and
        the other series their indices (``"0"``, ``"1"``...). Samples a run that stopped early
        never reached stay, as NaN.

        Args:
            arrays: The arrays to include, in order, or one by its name (:data:`ARRAYS` but
                ``t``, ``error``, then the series, by default).

        Returns:
            The table (a copy: changing it leaves the record as it is).

        Raises:
            InvalidArgumentError: An array the record does not have.
            ImportError: pandas is not installed (it comes with wmm's dependencies).
        """
        try:
            import pandas as pandas_module
        except ImportError as exc:  # a dependency of wmm's: only a broken install lacks it
            raise ImportError("Record.to_dataframe needs pandas: pip install pandas") from exc
        available = [name for name in ARRAYS if name != "t"] + ["error"] + [
            name for name in self.series if name != "error"]
        chosen = available if arrays is None else [arrays] if isinstance(arrays, str) else (
            list(arrays))
        if not chosen:
            raise InvalidArgumentError("arrays: expected at least one array's name, got none")
        labels = list(self.labels)
        frames, keys = [], []
        for name in chosen:
            if name not in available:
                raise InvalidArgumentError(f"arrays: the record has no array {name!r}; it has "
                                           f"{available}")
            values = np.asarray(self.error if name == "error" else getattr(self, name))
            values = values.reshape(values.shape[0], -1)
            columns = [str(i) for i in range(values.shape[1])]
            if name in ("x", "xd", "error") and len(labels) == values.shape[1]:
                columns = labels
            elif name == "q":
                columns = ["x_C", "y_C", "phi", *columns[3:]]
            frames.append(pandas_module.DataFrame(values, columns=columns, copy=True))
            keys.append(name)
        index = pandas_module.Index(np.asarray(self.t, dtype=float), name="t")
        table = pandas_module.concat(frames, axis=1, keys=keys, names=["array", "row"])
        table.index = index
        return table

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


def _max(values: np.ndarray) -> float:
    return float(values.max()) if values.size else math.nan


def _number(value: float | None) -> float:
    return math.nan if value is None else float(value)
