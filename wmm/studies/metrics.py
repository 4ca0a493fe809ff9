r"""The metrics of a run, one number each, as a study's table stores them.

The end effector's and the platform's errors are the Euclidean norms of the position rows
of the stack's tasks named ``E`` and ``C`` (the paper's), [m]:

.. math::

    e_E(t) = \\lVert p_E(t) - p_{E,d}(t) \\rVert_2

``*_after_transient`` takes ``t >= transient``; a study that sets no ``transient`` takes
:func:`default_transient` of its scenario's. A metric a run cannot give (no task of that
name, no sample after the transient) is NaN.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from wmm.io.result import Result


def _rows(result: Result, name: str) -> list[int]:
    rows = []
    for task in result.meta.get("tasks", []):
        if task.get("name") == name and task.get("units", "m") == "m":
            rows.extend(task["rows"])
    return rows


def _norm(result: Result, name: str) -> np.ndarray | None:
    rows = _rows(result, name)
    if not rows or result.t.size == 0:
        return None
    return np.linalg.norm(result.error[:, rows], axis=1)


def _after(result: Result, name: str, transient: float, reduce: Callable) -> float:
    error = _norm(result, name)
    if error is None:
        return math.nan
    late = error[result.t >= transient]
    return float(reduce(late)) if late.size else math.nan


def _final(result: Result, name: str) -> float:
    error = _norm(result, name)
    return math.nan if error is None else float(error[-1])


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values ** 2)))


def _torque(result: Result, reduce: Callable) -> float:
    return float(reduce(np.abs(result.tau))) if result.tau.size else math.nan


#: Metric name -> (function of (result, transient), units, description).
METRICS: MappingProxyType = MappingProxyType({
    "ee_error_max_after_transient": (
        lambda r, tr: _after(r, "E", tr, np.max), "m",
        "largest end-effector position error for t >= transient"),
    "ee_error_rms_after_transient": (
        lambda r, tr: _after(r, "E", tr, _rms), "m",
        "RMS end-effector position error for t >= transient"),
    "ee_error_final": (lambda r, tr: _final(r, "E"), "m", "end-effector error at the end"),
    "platform_error_max_after_transient": (
        lambda r, tr: _after(r, "C", tr, np.max), "m",
        "largest platform (C) position error for t >= transient"),
    "platform_error_rms_after_transient": (
        lambda r, tr: _after(r, "C", tr, _rms), "m",
        "RMS platform position error for t >= transient"),
    "platform_error_final": (lambda r, tr: _final(r, "C"), "m", "platform error at the end"),
    "torque_max": (lambda r, tr: _torque(r, np.max), "N m",
                   "largest torque the plant received"),
    "torque_rms": (lambda r, tr: _torque(r, _rms), "N m",
                   "RMS torque the plant received, over wheels, joints and time"),
})


def compute(result: Result, transient: float, names: tuple[str, ...] = tuple(METRICS)
            ) -> dict[str, float]:
    """Return the metrics ``names`` of ``result``, with ``t >= transient`` as "after"."""
    return {name: METRICS[name][0](result, transient) for name in names}
