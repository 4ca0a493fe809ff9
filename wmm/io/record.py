"""A recorded run in memory: its arrays, its status, and their statistics.

:class:`Record` is what views read; :class:`wmm.io.result.Result` is a record that can be
written to a directory and read back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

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
