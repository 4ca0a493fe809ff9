"""Desired task trajectories ``x_d(t)`` with exact first and second derivatives.

A trajectory is any callable ``traj(t) -> (xd, xd_dot, xd_ddot)``, each of shape ``(5,)``:
``[x_E, y_E, z_E, x_C, y_C]`` [m], [m/s], [m/s^2]. The ones here are frozen dataclasses with
analytic derivatives; :func:`check_trajectory` validates a user's callable.
"""

from collections.abc import Callable

from wmm.trajectories.base import Reference, Trajectory, evaluate
from wmm.trajectories.circle import Circle, circle
from wmm.trajectories.figure_eight import FigureEight, figure_eight
from wmm.trajectories.line import PaperLine, paper_line

#: Named trajectories, as the command line knows them.
TRAJECTORIES: dict[str, Callable[[], Trajectory]] = {
    "line": paper_line,
    "circle": circle,
    "figure-eight": figure_eight,
}



__all__ = ["TRAJECTORIES", "Circle", "FigureEight", "PaperLine", "Reference", "Trajectory",
           "circle", "evaluate", "figure_eight", "paper_line"]
