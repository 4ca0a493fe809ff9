"""The tables a command prints: a run's errors, a comparison of laws, slip, effort."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Mapping

    from wmm.io.record import Record


def summary_table(result: Record, transient: float) -> str:
    """The per-row error table of a run (bound and within-bound columns where known)."""
    lines = [f"{'row':<11}{'max':>11}{'RMS':>11}{'final':>11}"
             f"{f'max t>={transient:g}s':>14}{'bound':>11}  within"]
    for row in result.summary(transient):
        late = row.max_after_transient
        if math.isnan(late) or math.isnan(row.bound):
            within = "-"
        else:
            within = "yes" if late < row.bound else "NO"
        late_text = "-" if math.isnan(late) else f"{late:.3e}"
        bound = "-" if math.isnan(row.bound) else f"{row.bound:.1e}"
        lines.append(f"{row.label + ' [' + row.units + ']':<11}{row.max:>11.3e}{row.rms:>11.3e}"
                     f"{row.final:>11.3e}{late_text:>14}{bound:>11}  {within}")
    if not result.completed:
        lines.append(f"(the run stopped ({result.status}): its record ends at t = "
                     f"{result.last_time:.6g} s, where 'final' is taken)")
    return "\n".join(lines)


def comparison_table(results: Mapping[str, Record], transient: float) -> str:
    """One line per controller: each task's largest error after the transient, and status."""
    first = next(iter(results.values()))
    tasks = first.meta.get("tasks", [])
    header = f"{'controller':<17}" + "".join(
        f"{task['name'] + ' max t>=' + format(transient, 'g') + 's':>18}" for task in tasks)
    lines = [header + f"{'RMS all':>11}{'peak tau':>10}{'saturated':>10}  status"]
    for name, result in results.items():
        rows = result.summary(transient)
        cells = "".join(f"{max(rows[i].max_after_transient for i in task['rows']):>18.3e}"
                        for task in tasks)
        rms = float(np.sqrt(np.nanmean(result.error ** 2))) if result.t.size else math.nan
        finite = np.abs(result.tau[np.all(np.isfinite(result.tau), axis=1)])
        peak = float(finite.max()) if finite.size else math.nan
        saturated = (result.meta.get("motors") or {}).get("saturation_time", 0.0)
        lines.append(f"{name:<17}{cells}{rms:>11.3e}{peak:>10.3g}{saturated:>9.3g}s  "
                     f"{result.status}")
    return "\n".join(lines)


def slip_table(result: Record, transient: float) -> str:
    """Slip of a MuJoCo run: largest lateral slip of P and longitudinal slip of each wheel.

    The second column is over ``t >= transient``; a run that ends before it has no such
    window, and the column says it covers the whole run.
    """
    late = result.t >= transient
    window, label = (late, f"max t>={transient:g}s") if late.any() else (
        np.ones_like(late), "max (whole run)")
    lateral = np.abs(result.series["slip_lateral"])
    longitudinal = np.abs(result.series["slip_longitudinal"])
    return (f"slip [m/s]        max  {label:>15}\n"
            f"lateral of P  {lateral.max():>9.2e}  {lateral[window].max():>15.2e}\n"
            f"wheel right   {longitudinal[:, 0].max():>9.2e}  "
            f"{longitudinal[window, 0].max():>15.2e}\n"
            f"wheel left    {longitudinal[:, 1].max():>9.2e}  "
            f"{longitudinal[window, 1].max():>15.2e}")


def effort_line(result: Record, units: list[str] | None = None) -> str:
    """The peak effort of each independent velocity and the time spent in saturation.

    Args:
        result: The run.
        units: Each effort's unit (``N m`` for a revolute joint, ``N`` for a prismatic one);
            all ``N m`` when None.
    """
    peak = np.abs(result.tau[np.all(np.isfinite(result.tau), axis=1)])
    peak = peak.max(axis=0) if peak.size else np.full(result.tau.shape[1], np.nan)
    saturation = (result.meta.get("motors") or {}).get("saturation_time")
    units = units or ["N m"] * len(peak)
    if len(set(units)) == 1:
        text = f"peak torque [{units[0]}]: " + " ".join(f"{v:.3g}" for v in peak)
    else:
        text = "peak effort: " + " ".join(f"{v:.3g} {u}" for v, u in zip(peak, units,
                                                                           strict=True))
    return text + ("" if saturation is None else f"; in saturation {saturation:.3g} s")
