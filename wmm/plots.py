"""Figures of a recorded run: the paper's figures 2-4 and the torques.

Views read a :class:`~wmm.simulation.Result`; they never recompute the dynamics.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from wmm._io import atomic_write

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from wmm.simulation import Result

#: File names of the figures written by :func:`save_figures`.
FIGURES = ("paths.png", "errors_end_effector.png", "errors_platform.png", "torques.png")


def paths_figure(result: Result) -> Figure:
    """The paper's Fig. 2: 3-D paths of E and C against the desired ones."""
    fig = plt.figure(figsize=(7, 5.5))
    ax = fig.add_subplot(projection="3d")
    x, xd = result.x, result.xd
    ax.plot(xd[:, 0], xd[:, 1], xd[:, 2], "k--", lw=1, label="end effector, desired")
    ax.plot(x[:, 0], x[:, 1], x[:, 2], "C1", lw=1.5, label="end effector")
    ax.plot(xd[:, 3], xd[:, 4], 0 * xd[:, 3], "k:", lw=1, label="platform, desired")
    ax.plot(x[:, 3], x[:, 4], 0 * x[:, 3], "C0", lw=1.5, label="platform C")
    ax.scatter(*x[0, :3], color="C1", s=15)
    ax.scatter(x[0, 3], x[0, 4], 0, color="C0", s=15)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("Paths of the end effector and the platform (paper Fig. 2)")
    ax.legend(loc="upper left", fontsize=8)
    return fig


def _error_figure(result: Result, columns: tuple[int, ...], labels: tuple[str, ...],
                  title: str, bound: float, transient: float) -> Figure:
    fig, axes = plt.subplots(len(columns), 1, figsize=(7, 1.9 * len(columns) + 0.6),
                             sharex=True, squeeze=False)
    error = result.error
    late = result.t >= transient
    for ax, column, label in zip(axes[:, 0], columns, labels, strict=True):
        ax.plot(result.t, error[:, column], lw=1.2)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(f"{label} [m]")
        ax.grid(alpha=0.3)
        if late.sum() > 1:
            inset = ax.inset_axes([0.55, 0.42, 0.42, 0.5])
            inset.semilogy(result.t[late], np.abs(error[late, column]) + 1e-16, lw=1)
            inset.axhline(bound, color="r", ls="--", lw=1)
            inset.set_title(f"|e| for t >= {transient:g} s; red: paper bound {bound * 1e3:g} mm",
                            fontsize=7)
            inset.tick_params(labelsize=6)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def end_effector_errors_figure(result: Result, transient: float = 10.0) -> Figure:
    """The paper's Fig. 3: end-effector errors in x, y and z."""
    return _error_figure(result, (0, 1, 2), ("e x_E", "e y_E", "e z_E"),
                         "End-effector tracking errors (paper Fig. 3)", 0.02, transient)


def platform_errors_figure(result: Result, transient: float = 10.0) -> Figure:
    """The paper's Fig. 4: platform errors in x and y."""
    return _error_figure(result, (3, 4), ("e x_C", "e y_C"),
                         "Platform tracking errors (paper Fig. 4)", 0.001, transient)


def torques_figure(result: Result) -> Figure:
    """Wheel and joint torques over time."""
    fig, (wheels, joints) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    wheels.plot(result.t, result.tau[:, 0], label="tau_R")
    wheels.plot(result.t, result.tau[:, 1], label="tau_L")
    wheels.set_ylabel("wheel torque [N m]")
    for i in range(2, result.tau.shape[1]):
        joints.plot(result.t, result.tau[:, i], label=f"tau_{i - 1}")
    joints.set_ylabel("joint torque [N m]")
    joints.set_xlabel("t [s]")
    for ax in (wheels, joints):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, ncol=4)
    fig.suptitle("Torques")
    fig.tight_layout()
    return fig


def save_figures(result: Result, directory: str | Path, transient: float = 10.0) -> list[Path]:
    """Write the four PNG figures into ``directory`` (each through a temporary file)."""
    out = Path(directory)
    figures = (paths_figure(result), end_effector_errors_figure(result, transient),
               platform_errors_figure(result, transient), torques_figure(result))
    written = []
    for name, fig in zip(FIGURES, figures, strict=True):
        try:
            written.append(atomic_write(out / name, lambda f, fig=fig: fig.savefig(
                f, format="png", dpi=110)))
        finally:
            plt.close(fig)
    return written
