"""A study's summary: tables by controller and by axis (CSV), and figures (PNG).

For each group of runs: the number of runs, the failure rate (runs that did not complete)
and the median, 90th percentile and maximum of a metric over the completed runs. The
figures follow the study's shape: error against the parameter for a one-axis grid, a
heatmap of the median for a two-axis grid, and the distribution of the metric for random
draws. Everything goes to ``DIR/report/``, each file written whole or not at all.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from wmm.exceptions import InvalidArgumentError
from wmm.studies.metrics import METRICS
from wmm.studies.store import load, write_whole

_STATS = ("runs", "failure_rate", "median", "p90", "max")


def _study(out: Path) -> dict:
    try:
        return json.loads((out / "study.json").read_text())["spec"]
    except (OSError, ValueError, KeyError, TypeError):
        raise InvalidArgumentError(f"study: {str(out)!r} holds no readable wmm study "
                                   "(study.json)") from None


def summarize(frame, by: list[str], metric: str):
    """Return the statistics of ``metric`` grouped by the columns ``by``."""
    import pandas as pd

    if metric not in frame.columns:
        raise InvalidArgumentError(f"metric: the study has no {metric!r}; it has "
                                   f"{', '.join(c for c in frame.columns if c in METRICS)}")
    rows = []
    for key, group in frame.groupby(by, dropna=False, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        done = group.loc[group["status"] == "completed", metric].to_numpy(dtype=float)
        done = done[np.isfinite(done)]
        stats = ((float(np.median(done)), float(np.percentile(done, 90)), float(done.max()))
                 if done.size else (np.nan, np.nan, np.nan))
        rows.append({**dict(zip(by, key, strict=True)), "runs": len(group),
                     "failure_rate": float((group["status"] != "completed").mean()),
                     "median": stats[0], "p90": stats[1], "max": stats[2]})
    return pd.DataFrame(rows, columns=[*by, *_STATS])


def text(out: str | Path, metric: str = "ee_error_max_after_transient") -> str:
    """The summary by controller, as a table to print."""
    frame = load(out)
    if frame.empty:
        return "no runs stored yet"
    table = summarize(frame, ["controller"], metric)
    lines = [f"{metric} [{METRICS[metric][1]}], completed runs",
             f"{'controller':<18}{'runs':>6}{'failed':>8}{'median':>11}{'p90':>11}{'max':>11}"]
    for row in table.itertuples():
        lines.append(f"{row.controller:<18}{row.runs:>6}{row.failure_rate:>8.0%}"
                     f"{row.median:>11.3g}{row.p90:>11.3g}{row.max:>11.3g}")
    return "\n".join(lines)


def write(out: str | Path, metric: str = "ee_error_max_after_transient",
          plots: bool = True) -> list[Path]:
    """Write the tables and figures of study ``out`` into ``out/report``; return the paths.

    Raises:
        InvalidArgumentError: ``out`` holds no study, or no such metric.
    """
    out = Path(out)
    spec = _study(out)
    if metric not in spec.get("metrics", []):
        raise InvalidArgumentError(f"metric: the study records {', '.join(spec['metrics'])}, "
                                   f"not {metric!r}")
    frame = load(out)
    if frame.empty:
        raise InvalidArgumentError(f"study: {str(out)!r} has no stored runs yet")
    report = out / "report"
    report.mkdir(exist_ok=True)
    written = [_csv(report / "by_controller.csv", summarize(frame, ["controller"], metric))]
    grid = [name for name, _ in spec.get("grid", [])]
    drawn = [name for name, *_ in spec.get("random", {}).get("axes", [])]
    zipped = [name for name, _ in spec.get("zip", [])]
    for axis in grid + zipped + [a for a in spec.get("fixed", {}) if a in frame.columns]:
        if axis in frame.columns:
            written.append(_csv(report / f"by_{axis}.csv",
                                summarize(frame, ["controller", axis], metric)))
    if len(grid) == 2:
        written.append(_csv(report / f"by_{grid[0]}_{grid[1]}.csv",
                            summarize(frame, ["controller", *grid], metric)))
    if plots:
        written += _figures(frame, report, grid, drawn, metric)
    return written


def _csv(path: Path, table) -> Path:
    return write_whole(path, lambda f: f.write(table.to_csv(index=False).encode()))


def _png(path: Path, figure) -> Path:
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=120, bbox_inches="tight")
    plt.close(figure)
    return write_whole(path, lambda f: f.write(buffer.getvalue()))


def _label(value: object) -> str:
    return f"{value:g}" if isinstance(value, (int, float)) else str(value)


def _figures(frame, report: Path, grid: list[str], drawn: list[str], metric: str
             ) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    units = METRICS[metric][1]
    if len(grid) == 2:
        written = _heatmaps(plt, frame, report, grid, metric, units)
    else:
        written = [_curve(plt, frame, report, axis, metric, units) for axis in grid]
    if drawn:
        written.append(_distribution(plt, frame, report, drawn, metric, units))
    return written


def _heatmaps(plt, frame, report: Path, grid: list[str], metric: str, units: str
              ) -> list[Path]:
    """A two-axis grid: one heatmap of the median per controller that uses both axes."""
    written = []
    for controller, group in frame.groupby("controller"):
        if group[grid].isna().any(axis=None):
            continue  # a controller that does not use an axis of the grid
        table = summarize(group, grid, metric).pivot(index=grid[0], columns=grid[1],
                                                     values="median")
        figure, ax = plt.subplots(figsize=(6, 4.5))
        image = ax.imshow(table.to_numpy(dtype=float), origin="lower", aspect="auto",
                          cmap="viridis")
        ax.set_xticks(range(table.shape[1]), [_label(v) for v in table.columns])
        ax.set_yticks(range(table.shape[0]), [_label(v) for v in table.index])
        ax.set_xlabel(grid[1])
        ax.set_ylabel(grid[0])
        ax.set_title(f"{controller}: median {metric}")
        figure.colorbar(image, ax=ax, label=f"[{units}]")
        name = f"heatmap_{grid[0]}_{grid[1]}_{controller}.png"
        written.append(_png(report / name, figure))
    return written


def _curve(plt, frame, report: Path, axis: str, metric: str, units: str) -> Path:
    """One grid axis: the median against the axis per controller, shaded up to the p90."""
    figure, ax = plt.subplots(figsize=(6, 4))
    for controller, group in frame.groupby("controller"):
        table = summarize(group, [axis], metric).dropna(subset=[axis])
        if table.empty:
            continue
        ax.plot(table[axis], table["median"], "o-", label=controller)
        if (table["runs"] > 1).any():
            ax.fill_between(table[axis], table["median"], table["p90"], alpha=0.2)
    ax.set_xlabel(axis)
    ax.set_ylabel(f"{metric} [{units}]")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return _png(report / f"curve_{axis}.png", figure)


def _distribution(plt, frame, report: Path, drawn: list[str], metric: str, units: str
                  ) -> Path:
    """Random draws: a histogram of the completed runs' metric per controller."""
    figure, ax = plt.subplots(figsize=(6, 4))
    for controller, group in frame.groupby("controller"):
        values = group.loc[group["status"] == "completed", metric].to_numpy(dtype=float)
        values = values[np.isfinite(values) & (values > 0)]
        if values.size:
            bins = np.logspace(np.log10(values.min()), np.log10(values.max()) + 1e-9, 30)
            ax.hist(values, bins=bins, alpha=0.5, label=f"{controller} ({values.size})")
    ax.set_xscale("log")
    ax.set_xlabel(f"{metric} [{units}]")
    ax.set_ylabel("runs")
    ax.set_title(f"distribution over {', '.join(drawn)}")
    ax.legend()
    return _png(report / "distribution.png", figure)
