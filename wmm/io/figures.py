"""Figures of a recorded run: the paths, one error figure per task, the torques.

Views read a :class:`~wmm.io.record.Record` (its arrays and the task stack described in its
metadata); they never recompute the dynamics. For the paper's stack the figures are the
paper's figures 2 (``paths.png``), 3 (``errors_end_effector.png``) and 4
(``errors_platform.png``), with ``torques.png``; a MuJoCo run adds ``slip.png`` and
``contacts.png``, a ``qp`` run ``qp_bounds.png``.
"""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from wmm.io.record import Record


def _tasks(result: Record) -> list[dict]:
    """The tasks of ``result``, each with the keys the figures read (defaults filled in)."""
    tasks = result.meta.get("tasks")
    if not tasks:
        rows = list(range(result.x.shape[1]))
        return [{"kind": "Task", "name": "task", "title": "task", "rows": rows, "units": "",
                 "slug": "task", "labels": list(result.labels)}]
    labels = result.labels
    filled = []
    for task in tasks:
        title = task.get("title") or task["name"]
        filled.append({"units": "", "title": title,
                       "slug": re.sub(r"[^A-Za-z0-9]+", "_", title).strip("_") or "task",
                       "labels": [labels[r] for r in task["rows"]], **task})
    return filled


def figure_names(result: Record) -> list[str]:
    """File names of the figures :func:`save_figures` writes for ``result``."""
    return (["paths.png"] + [f"errors_{task['slug']}.png" for task in _tasks(result)]
            + ["torques.png"] + (["slip.png"] if "slip_lateral" in result.series else [])
            + (["contacts.png"] if _has_contact_forces(result) else [])
            + (["qp_bounds.png"] if _torque_limits(result) is not None else []))


def paths_figure(result: Record) -> Figure:
    """The paper's Fig. 2: 3-D paths of the position tasks (planar ones on the ground)."""
    fig = plt.figure(figsize=(7, 5.5))
    ax = fig.add_subplot(projection="3d")
    x, xd = result.x, result.xd
    for index, task in enumerate(_tasks(result)):
        axes = task.get("axes")
        if task.get("kind") not in ("FramePosition", "PlanarPoint") or axes not in ("xyz", "xy"):
            continue
        rows = task["rows"]
        ground = np.zeros(len(x))
        path = [x[:, r] for r in rows] + ([ground] if axes == "xy" else [])
        desired = [xd[:, r] for r in rows] + ([ground] if axes == "xy" else [])
        ax.plot(*desired, "k--" if axes == "xyz" else "k:", lw=1, label=f"{task['title']}, "
                "desired")
        ax.plot(*path, f"C{(index + 1) % 10}", lw=1.5, label=task["title"])
        ax.scatter(*[p[0] for p in path], color=f"C{(index + 1) % 10}", s=15)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("Paths of the task points (paper Fig. 2)")
    ax.legend(loc="upper left", fontsize=8)
    return fig


def error_figure(result: Record, task: dict, transient: float = 10.0) -> Figure:
    """One task's errors over time, with ``|e|`` after the transient against its bound."""
    rows, labels, units = task["rows"], task["labels"], task.get("units", "")
    bound = (result.meta.get("bounds") or {}).get(task["name"], math.nan)
    fig, axes = plt.subplots(len(rows), 1, figsize=(7, 1.9 * len(rows) + 0.6), sharex=True,
                             squeeze=False)
    error = result.error
    late = result.t >= transient
    for ax, row, label in zip(axes[:, 0], rows, labels, strict=True):
        ax.plot(result.t, error[:, row], lw=1.2)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(f"e {label} [{units}]")
        ax.grid(alpha=0.3)
        if late.sum() > 1:
            inset = ax.inset_axes([0.55, 0.42, 0.42, 0.5])
            inset.semilogy(result.t[late], np.abs(error[late, row]) + 1e-16, lw=1)
            title = f"|e| for t >= {transient:g} s"
            if math.isfinite(bound):
                inset.axhline(bound, color="r", ls="--", lw=1)
                title += f"; red: bound {bound:g} {units}"
            inset.set_title(title, fontsize=7)
            inset.tick_params(labelsize=6)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(f"Tracking errors: {task['title']}")
    fig.tight_layout()
    return fig


def torques_figure(result: Record) -> Figure:
    """Wheel and joint torques over time (applied; commanded dashed where they differ)."""
    fig, (wheels, joints) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    commanded = result.series.get("tau_commanded")
    differs = commanded is not None and not np.allclose(commanded, result.tau, equal_nan=True)
    units = result.meta.get("effort_units") or ["N m"] * result.tau.shape[1]
    mixed = len(set(units[2:])) > 1
    for ax, columns in ((wheels, range(2)), (joints, range(2, result.tau.shape[1]))):
        for i in columns:
            label = ("tau_R", "tau_L")[i] if i < 2 else f"tau_{i - 1}"
            if mixed:
                label += f" [{units[i]}]"
            line, = ax.plot(result.t, result.tau[:, i], label=label)
            if differs:
                assert commanded is not None  # differs: there are commanded torques
                ax.plot(result.t, commanded[:, i], "--", lw=0.8, color=line.get_color())
    wheels.set_ylabel("wheel torque [N m]")
    joints.set_ylabel("joint torque [N m] and force [N]" if mixed else
                      f"joint {'force' if units[2:3] == ['N'] else 'torque'} "
                      f"[{units[2] if len(units) > 2 else 'N m'}]")
    joints.set_xlabel("t [s]")
    for ax in (wheels, joints):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, ncol=4)
    fig.suptitle("Torques" + (" (dashed: commanded)" if differs else ""))
    fig.tight_layout()
    return fig


def slip_figure(result: Record) -> Figure:
    """A MuJoCo run's slip: P's lateral velocity and each wheel's longitudinal slip."""
    fig, (lateral, longitudinal) = plt.subplots(2, 1, figsize=(7, 4.5), sharex=True)
    lateral.plot(result.t, result.series["slip_lateral"], lw=1)
    lateral.set_ylabel("lateral slip of P [m/s]")
    slip = result.series["slip_longitudinal"]
    for column, label in enumerate(("right", "left")):
        longitudinal.plot(result.t, slip[:, column], lw=1, label=f"{label} wheel")
    longitudinal.set_ylabel("r omega - ground speed [m/s]")
    longitudinal.set_xlabel("t [s]")
    for ax in (lateral, longitudinal):
        ax.grid(alpha=0.3)
    longitudinal.legend(fontsize=8)
    fig.suptitle("Slip (MuJoCo plant)")
    fig.tight_layout()
    return fig


def _has_contact_forces(result: Record) -> bool:
    return all(name in result.series for name in ("contact_normal", "contact_longitudinal",
                                                  "contact_lateral"))


def cone_usage(longitudinal: np.ndarray, lateral: np.ndarray, normal: np.ndarray,
               friction: float) -> np.ndarray:
    """Each wheel's use of its friction cone, ``|f_t| / (mu N)`` [-] (1: about to slide).

    Args:
        longitudinal: Wheel forces along the heading ``(samples, 2)`` [N].
        lateral: Wheel forces across it ``(samples, 2)`` [N].
        normal: Normal forces ``(samples, 2 + casters)`` [N]; the first two are the wheels'.
        friction: The friction coefficient mu [-].

    Returns:
        ``(samples, 2)``; infinite where a wheel's normal force is not positive.
    """
    wheel_normal = normal[:, :2]
    tangential = np.hypot(longitudinal, lateral)
    with np.errstate(divide="ignore", invalid="ignore"):
        usage = tangential / (friction * wheel_normal)
    return np.where(wheel_normal > 0, usage, np.inf)


def contacts_figure(result: Record) -> Figure:
    """A MuJoCo run's contact forces: each wheel's friction-cone use, the smallest normal.

    MuJoCo's forces (solid) beside the model's prediction (dashed, ``*_model`` series: the
    reduced model with MuJoCo's inertias, at the same state, under the same torque).
    """
    series = result.series
    friction = float((result.meta.get("mujoco") or {}).get("friction", 1.0))
    fig, (cone, normal) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    sources = [("", "-", "MuJoCo")]
    if all(f"contact_{name}_model" in series for name in ("normal", "longitudinal",
                                                         "lateral")):
        sources.append(("_model", "--", "model"))
    for suffix, style, who in sources:
        usage = cone_usage(series[f"contact_longitudinal{suffix}"],
                           series[f"contact_lateral{suffix}"],
                           series[f"contact_normal{suffix}"], friction)
        for column, wheel in enumerate(("right", "left")):
            cone.plot(result.t, usage[:, column], style, color=f"C{column}", lw=1,
                      label=f"{wheel} wheel, {who}")
        normal.plot(result.t, series[f"contact_normal{suffix}"].min(axis=1), style,
                    color="C2", lw=1, label=who)
    cone.axhline(1.0, color="r", ls=":", lw=1)
    cone.set_ylabel(f"|f_t| / (mu N), mu = {friction:g}")
    cone.set_ylim(0.0, 1.2)
    normal.axhline(0.0, color="k", lw=0.5)
    normal.set_ylabel("smallest normal force [N]")
    normal.set_xlabel("t [s]")
    for ax in (cone, normal):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, ncol=2)
    fig.suptitle("Contact forces (MuJoCo plant; dashed: the model's)")
    fig.tight_layout()
    return fig


def _torque_limits(result: Record) -> np.ndarray | None:
    """A ``qp`` run's torque bounds (from its law's parameters), or None."""
    if "qp_torque_bound" not in result.series:
        return None
    limits = (result.meta.get("controller_parameters") or {}).get("torque_limits")
    return None if limits is None else np.asarray(limits, dtype=float)


def qp_bounds_figure(result: Record) -> Figure:
    """A ``qp`` run's commanded torques against their bounds, one panel per ``nu`` entry."""
    limits = _torque_limits(result)
    assert limits is not None
    tau = result.series.get("tau_commanded", result.tau)
    n = tau.shape[1]
    rows = (n + 1) // 2
    fig, axes = plt.subplots(rows, 2, figsize=(8, 1.6 * rows + 1), sharex=True, squeeze=False)
    units = result.meta.get("effort_units") or ["N m"] * n
    active = np.nan_to_num(np.asarray(result.series["qp_torque_bound"]))
    for i in range(n):
        ax = axes[i // 2, i % 2]
        ax.plot(result.t, tau[:, i], lw=1)
        for sign in (-1, 1):
            ax.axhline(sign * limits[i], color="k", ls="--", lw=0.8)
        ax.fill_between(result.t, -limits[i], limits[i], where=active[:, i] > 0,
                        color="tab:red", alpha=0.15, lw=0)
        ax.set_ylabel(f"tau_{i} [{units[i]}]", fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle("Commanded torques and their bounds (dashed; shaded: at a bound)")
    fig.tight_layout()
    return fig


def save_figures(result: Record, directory: str | Path, transient: float = 10.0) -> list[Path]:
    """Write the PNG figures of :func:`figure_names` into ``directory``."""
    out = Path(directory)
    figures = [("paths.png", lambda: paths_figure(result))]
    figures += [(f"errors_{task['slug']}.png",  # a partial: mypy infers no lambda with defaults
                 functools.partial(error_figure, result, task, transient))
                for task in _tasks(result)]
    figures.append(("torques.png", lambda: torques_figure(result)))
    if "slip_lateral" in result.series:
        figures.append(("slip.png", lambda: slip_figure(result)))
    if _has_contact_forces(result):
        figures.append(("contacts.png", lambda: contacts_figure(result)))
    if _torque_limits(result) is not None:
        figures.append(("qp_bounds.png", lambda: qp_bounds_figure(result)))
    written = []
    for name, make in figures:
        fig = make()
        try:
            fig.savefig(out / name, format="png", dpi=110)
            written.append(out / name)
        finally:
            plt.close(fig)
    return written
