"""Desired task trajectories ``x_d(t)`` with exact first and second derivatives.

A trajectory is any callable ``traj(t) -> (xd, xd_dot, xd_ddot)``, each of shape ``(5,)``:
``[x_E, y_E, z_E, x_C, y_C]`` [m], [m/s], [m/s^2]. The ones here are frozen dataclasses with
analytic derivatives; :class:`Spline` passes through waypoints (given, or read from a CSV
file, with any number of rows); :func:`evaluate` validates a user's callable's output.
"""

from collections.abc import Callable

from wmm.trajectories.base import Reference, Trajectory, evaluate
from wmm.trajectories.circle import Circle, circle
from wmm.trajectories.figure_eight import FigureEight, figure_eight
from wmm.trajectories.line import PaperLine, paper_line
from wmm.trajectories.spline import Spline

#: Named trajectories, as the command line knows them.
TRAJECTORIES: dict[str, Callable[[], Trajectory]] = {
    "line": paper_line,
    "circle": circle,
    "figure-eight": figure_eight,
}



__all__ = ["TRAJECTORIES", "Circle", "FigureEight", "PaperLine", "Reference", "Spline",
           "Trajectory", "circle", "evaluate", "figure_eight", "paper_line"]
